"""MuJoCo sweeps (tasks x divergences x seeds) as Ray Core tasks: the plan, each run's state, the execution.

Importing this module needs neither torch, gymnasium nor ray: ray is imported
when a sweep has work to do, torch and gymnasium only inside the Ray workers.

Layout under the sweep's directory ``out``::

    out/<task>/expert/                 expert.zip, demos.npz, expert.json (written last),
                                       expert-progress.csv, expert-config.json, expert-checkpoint.zip
                                       (removed once expert.json is written)
    out/<task>/<divergence>-seed<k>/   config.json, progress.csv, checkpoint.zip, discriminator.pt

Each task's expert runs first (one Ray task); its runs are Ray tasks that take
the expert's result as an argument, so Ray starts them once it is there, and
they share its ``demos.npz``.  Resumable at two levels: a run whose
``progress.csv`` reached the budget is skipped (so is an expert whose
``expert.json`` is there), and an interrupted run or expert resumes from
its checkpoint (:func:`tabular_fdiv.mujoco.training.train_vim`,
:func:`tabular_fdiv.mujoco.training.train_expert`).  Experts and runs alike send one
progress event per rollout.  On a cluster
(``address``), ``out`` must be a path every node sees (a shared filesystem)
and the package must be installed on every node.
"""

from __future__ import annotations

import math
import os
import time
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any, Callable, Iterable

from tabular_fdiv.divergences import get_divergence
from tabular_fdiv.errors import FdivError
from tabular_fdiv.mujoco.references import CONVERGENCE_LOG, task_references
from tabular_fdiv.mujoco.runlogs import (DEFAULT_IMITATION_SCALE, DEFAULT_REWARD_TIMING, EXPERT_ALGOS,
                                         EXPERT_CHECKPOINT, EXPERT_CONFIG, EXPERT_PROGRESS, EXPERT_RESUME_KEYS,
                                         IMITATION_SCALES, PROGRESS, REWARD_TIMINGS, check_task, config_mismatch,
                                         convergence, load_config, load_curves)

__all__ = ["ExpertSpec", "RunSpec", "SweepPlan", "plan_sweep", "expert_state", "run_state", "run_sweep",
           "STATES", "run_until_converged", "CONVERGENCE_LOG", "remaining_work"]

#: A run's states as a sweep reports them.
STATES = ("pending", "running", "done", "skipped", "failed")


@dataclass(frozen=True)
class ExpertSpec:
    """One task's PPO expert: trained once, its demonstrations shared by the task's runs."""

    task: str
    timesteps: int
    out: str
    seed: int = 0
    episodes: int = 20
    threads: int = 1
    algo: str = "ppo"
    stop_fraction: float | None = None
    eval_every: int | None = None

    @property
    def name(self) -> str:
        return f"{self.task}/expert"


@dataclass(frozen=True)
class RunSpec:
    """One (task, divergence, seed) f-VIM run and the settings it is started (and resumed) with."""

    task: str
    divergence: str
    seed: int
    timesteps: int
    out: str
    demos: str
    alpha: float = 0.2
    imitation_scale: str = DEFAULT_IMITATION_SCALE
    shift: bool = True
    n_envs: int = 1
    reward_timing: str = DEFAULT_REWARD_TIMING
    threads: int = 1

    @property
    def name(self) -> str:
        return f"{self.task}/{self.divergence}-seed{self.seed}"

    def config(self) -> dict[str, Any]:
        """The keys of ``config.json`` that a resumed run must match."""
        return {"env": self.task, "divergence": self.divergence, "seed": self.seed, "alpha": self.alpha,
                "imitation_scale": self.imitation_scale, "shift": self.shift, "n_envs": self.n_envs,
                "reward_timing": self.reward_timing}


@dataclass(frozen=True)
class SweepPlan:
    out: str
    experts: tuple[ExpertSpec, ...]
    runs: tuple[RunSpec, ...] = field(default_factory=tuple)

    def to_dict(self) -> dict[str, Any]:
        return {"out": self.out, "experts": [asdict(e) for e in self.experts], "runs": [asdict(r) for r in self.runs]}


def _int(name: str, v: Any, lo: int) -> int:
    if isinstance(v, bool) or not isinstance(v, int) or v < lo:
        raise FdivError(f"{name}: must be an integer >= {lo}, got {v!r}")
    return int(v)


def _unique(name: str, xs: Iterable[Any]) -> list[Any]:
    xs = list(xs)
    if not xs:
        raise FdivError(f"{name}: name at least one")
    dup = sorted({str(x) for x in xs if xs.count(x) > 1})
    if dup:
        raise FdivError(f"{name}: given twice: {', '.join(dup)}")
    return xs


def plan_sweep(tasks: Iterable[str], divergences: Iterable[str], seeds: Iterable[int], timesteps: int,
               out: str | Path, *, expert_timesteps: int | None = None, expert_episodes: int = 20,
               expert_seed: int = 0, alpha: float = 0.2, imitation_scale: str = DEFAULT_IMITATION_SCALE,
               shift: bool = True, n_envs: int = 1, reward_timing: str = DEFAULT_REWARD_TIMING,
               threads: int = 1, expert_algo: str = "ppo") -> SweepPlan:
    """Every (task, divergence, seed) run and each task's expert, validated (no file is touched).

    ``expert_timesteps`` defaults to ``timesteps``.  Task ids are not checked
    here (that needs gymnasium); a run with an unknown id fails in its worker.
    """
    tasks = _unique("tasks", tasks)
    for t in tasks:
        if not isinstance(t, str) or not t or "/" in t or t.startswith("."):
            raise FdivError(f"tasks: not a task id: {t!r}")
    divs = [get_divergence(d).key for d in _unique("divergences", divergences)]
    seeds = [_int("seeds", s, 0) for s in _unique("seeds", seeds)]
    timesteps = _int("timesteps", timesteps, 1)
    expert_timesteps = timesteps if expert_timesteps is None else _int("expert_timesteps", expert_timesteps, 1)
    _int("expert_episodes", expert_episodes, 1)
    _int("expert_seed", expert_seed, 0)
    _int("n_envs", n_envs, 1)
    _int("threads", threads, 1)
    if isinstance(alpha, bool) or not isinstance(alpha, (int, float)) or not 0.0 <= float(alpha) <= 1.0:
        raise FdivError(f"alpha: must be a number in [0, 1], got {alpha!r}")
    if imitation_scale not in IMITATION_SCALES:
        raise FdivError(f"imitation_scale: must be one of {', '.join(IMITATION_SCALES)}, got {imitation_scale!r}")
    if reward_timing not in REWARD_TIMINGS:
        raise FdivError(f"reward_timing: must be one of {', '.join(REWARD_TIMINGS)}, got {reward_timing!r}")
    root = Path(out)
    if expert_algo not in EXPERT_ALGOS:
        raise FdivError(f"expert_algo: must be one of {', '.join(EXPERT_ALGOS)} (got {expert_algo!r})")
    for t in tasks:
        check_task(t, "tasks")
    experts = tuple(ExpertSpec(t, expert_timesteps, str(root / t / "expert"), expert_seed, expert_episodes, threads,
                               expert_algo) for t in tasks)
    runs = tuple(RunSpec(t, d, s, timesteps, str(root / t / f"{d}-seed{s}"), str(root / t / "expert" / "demos.npz"),
                         float(alpha), imitation_scale, bool(shift), n_envs, reward_timing, threads)
                 for t in tasks for d in divs for s in seeds)
    return SweepPlan(str(root), experts, runs)


def expert_state(spec: ExpertSpec) -> tuple[str, int]:
    """``(state, logged steps)``: ``done`` where ``expert.json`` and ``demos.npz`` are there (whatever budget
    trained it), ``resume`` where an interrupted expert left its checkpoint, else ``new``.  An expert
    directory started with another env or seed (``expert-config.json``) is refused (:class:`FdivError`)."""
    import csv
    import io

    from tabular_fdiv import inputs
    from tabular_fdiv.mujoco.runlogs import CONFIG_MAX_BYTES, read_log_text

    out = Path(spec.out)
    if (out / "expert.json").is_file() and (out / "demos.npz").is_file():
        return "done", spec.timesteps
    cfg, log = out / EXPERT_CONFIG, out / EXPERT_PROGRESS
    for p in (cfg, log):  # a FIFO or a link to a device is refused in the read, never taken for "new"
        if os.path.lexists(p) and not p.is_file():
            read_log_text(f"out: {p}", p, CONFIG_MAX_BYTES if p == cfg else None)
    if not ((out / EXPERT_CHECKPOINT).is_file() and cfg.is_file() and log.is_file()):
        return "new", 0
    try:
        old = inputs.json_text(read_log_text(f"out: {cfg}", cfg, CONFIG_MAX_BYTES), f"out: {cfg}")
        rows = [r for r in csv.reader(io.StringIO(read_log_text(f"out: {log}", log), newline=""))][1:]
        steps = int(float(rows[-1][0])) if rows and rows[-1] else 0
    except (OSError, ValueError, UnicodeDecodeError, IndexError) as e:
        if isinstance(e, FdivError):  # a FIFO, a link to a device, a file over the size limit: its own line
            raise
        raise FdivError(f"out: cannot read the expert in {str(out)!r}: {type(e).__name__}") from None
    if not isinstance(old, dict):
        raise FdivError(f"out: {cfg} is not an expert's config")
    bad = config_mismatch(old, {"env": spec.task, "seed": spec.seed, "algo": spec.algo}, EXPERT_RESUME_KEYS)
    if bad is not None:
        raise FdivError(f"out: {str(out)!r} holds an expert started with {bad[0]}={bad[1]!r}, not {bad[2]!r}; "
                        "use another --out or delete that expert")
    return "resume", steps


def run_state(spec: RunSpec) -> tuple[str, int]:
    """``(state, logged steps)``: ``done`` (the log reached the budget), ``resume`` (a checkpoint is there)
    or ``new``.  A run directory started with other settings is refused (:class:`FdivError`)."""
    from tabular_fdiv import inputs
    from tabular_fdiv.mujoco.runlogs import CONFIG_MAX_BYTES, read_log_text

    out = Path(spec.out)
    cfg_path = out / "config.json"
    if not os.path.lexists(cfg_path):  # a FIFO or a link to a device is refused in the read, not taken as new
        return "new", 0
    try:
        old = inputs.json_text(read_log_text(f"out: {cfg_path}", cfg_path, CONFIG_MAX_BYTES), f"out: {cfg_path}")
    except FdivError:  # a key given twice: its own message
        raise
    except (OSError, ValueError, UnicodeDecodeError) as e:
        raise FdivError(f"out: cannot read {cfg_path}: {type(e).__name__}") from None
    if not isinstance(old, dict):
        raise FdivError(f"out: {cfg_path} is not a run's config")
    load_config(out)  # every field's type and range, in one line naming the file and the field
    bad = config_mismatch(old, spec.config())
    if bad is not None:
        raise FdivError(f"out: {str(out)!r} holds a run started with {bad[0]}={bad[1]!r}, not {bad[2]!r}; "
                        "use another --out or delete that run")
    steps = 0
    if (out / PROGRESS).is_file():
        try:
            logged = load_curves(out)["steps"]
            steps = int(logged[-1]) if len(logged) else 0
        except FdivError:  # a log with a header only: nothing finished yet
            steps = 0
    if steps >= spec.timesteps:
        return "done", steps
    if (out / "checkpoint.zip").is_file() and (out / "discriminator.pt").is_file():
        return "resume", steps
    if steps > 0:  # a logged run without its checkpoint (a committed log): starting over would replace it
        raise FdivError(f"out: {str(out)!r} holds a run logged to {steps:,} steps without a checkpoint to continue "
                        f"from (below the {spec.timesteps:,} asked); use another --out or delete that run")
    return "new", 0


# ------------------------------------------------------------------ what runs inside the Ray workers
class _EventBox:
    """A Ray actor: the workers put progress events, the driver drains them.

    Workers put without waiting (calls from one worker run in order) and wait
    once, at their end: Ray lends a task's CPUs to another task while the task
    blocks in ``ray.get``, so a wait per chunk let more runs than CPUs run at
    once (six on two CPUs).
    """

    def __init__(self) -> None:
        self.events: list[dict[str, Any]] = []

    def put(self, event: dict[str, Any]) -> None:
        self.events.append(event)

    def drain(self) -> list[dict[str, Any]]:
        out, self.events = self.events, []
        return out


def _expert_job(spec: dict[str, Any], box: Any) -> dict[str, Any]:
    import ray

    name = f"{spec['task']}/expert"
    box.put.remote({"event": "state", "run": name, "state": "running", "time": time.time()})
    from tabular_fdiv.mujoco.training import train_expert

    def chunk(row: dict[str, Any]) -> None:
        box.put.remote({"event": "chunk", "run": name, "time": time.time(), **row})

    try:
        return train_expert(spec["task"], timesteps=spec["timesteps"], out=spec["out"], seed=spec["seed"],
                            episodes=spec["episodes"], threads=spec["threads"], algo=spec.get("algo", "ppo"),
                            stop_fraction=spec.get("stop_fraction"), eval_every=spec.get("eval_every"),
                            on_chunk=chunk)
    finally:  # waited for, failed or not: every event of the job is in before the driver sees its end
        ray.get(box.put.remote({"event": "end", "run": name, "time": time.time()}))


def _vim_job(spec: dict[str, Any], expert: Any, box: Any) -> dict[str, Any]:
    del expert  # an argument only so that Ray starts this run once its task's expert is there
    import ray

    name = f"{spec['task']}/{spec['divergence']}-seed{spec['seed']}"
    box.put.remote({"event": "state", "run": name, "state": "running", "time": time.time()})
    from tabular_fdiv.mujoco.training import train_vim

    def chunk(row: dict[str, Any]) -> None:
        box.put.remote({"event": "chunk", "run": name, "time": time.time(), **row})

    try:
        return train_vim(spec["task"], divergence=spec["divergence"], demos=spec["demos"],
                         timesteps=spec["timesteps"], out=spec["out"], alpha=spec["alpha"], seed=spec["seed"],
                         threads=spec["threads"], shift=spec["shift"], imitation_scale=spec["imitation_scale"],
                         n_envs=spec["n_envs"], reward_timing=spec["reward_timing"], on_chunk=chunk)
    finally:  # waited for, failed or not: every event of the job is in before the driver sees its end
        ray.get(box.put.remote({"event": "end", "run": name, "time": time.time()}))


def _error_line(e: BaseException) -> str:
    """The innermost cause of a Ray task's failure, in one line."""
    cause: Any = getattr(e, "cause", None) or e
    while getattr(cause, "cause", None) is not None and cause.cause is not cause:  # an expert's error under a run's
        cause = cause.cause
    text = str(cause).strip().splitlines()
    last = text[-1] if text else ""
    return f"{type(cause).__name__}: {last}"[:300]


def run_sweep(plan: SweepPlan, *, address: str | None = None, num_cpus: int | None = None, cpus_per_run: int = 1,
              on_event: Callable[[dict[str, Any]], None] | None = None, poll_s: float = 0.5) -> dict[str, Any]:
    """Run every unfinished expert and run of ``plan`` as Ray tasks; the summary of every run.

    ``address`` names an existing Ray cluster; without it a local Ray is
    started with ``num_cpus`` CPUs (default: this machine's cores) and shut
    down at the end.  If Ray is already initialised in this process it is
    used as it is (and left running).  Each task asks Ray for
    ``cpus_per_run`` CPUs and trains with as many torch threads.
    ``on_event`` gets, in the driver, dicts with ``event`` = ``state``
    (``run``, ``state`` in :data:`STATES`), ``chunk`` (``run`` and one
    logged row: ``steps``, ``timesteps``, ``mean_true_return``, ...) or
    ``end`` (``run``, the worker's ``time`` as its job ends, failed or not).
    Each carries ``time``; a worker's ``running`` and ``end`` are its own
    clock.  A state the driver has set (``done``, ``failed``) is never
    overwritten by a worker's late event.  A
    failed run does not stop the others; it is ``failed`` in the summary
    with its error.  Nothing starts (not even Ray) when every run is done.
    """
    cpus_per_run = _int("cpus_per_run", cpus_per_run, 1)
    if num_cpus is not None:
        num_cpus = _int("num_cpus", num_cpus, 1)
    if address is not None and (not isinstance(address, str) or not address):
        raise FdivError(f"address: must be a Ray address such as ray://host:10001 or host:6379, got {address!r}")
    emit = on_event or (lambda ev: None)
    plan = SweepPlan(plan.out, tuple(_with_threads(e, cpus_per_run) for e in plan.experts),
                     tuple(_with_threads(r, cpus_per_run) for r in plan.runs))
    rows: dict[str, dict[str, Any]] = {}
    todo_runs, steps0 = [], {}
    for r in plan.runs:  # every state first: a directory started with other settings is refused before any work
        state, steps = run_state(r)
        steps0[r.name] = steps
        rows[r.name] = {"run": r.name, "task": r.task, "divergence": r.divergence, "seed": r.seed,
                        "out": r.out, "state": "skipped" if state == "done" else "pending",
                        "resumed_from": steps if state == "resume" else 0, "steps": steps,
                        "timesteps": r.timesteps, "mean_true_return": None, "error": None}
        if state != "done":
            todo_runs.append(r)
    need = {r.task for r in todo_runs}
    # an expert no unfinished run needs is not looked at; a directory of other settings is refused here
    expert_states = {e.task: expert_state(e) if e.task in need else ("done", e.timesteps) for e in plan.experts}
    todo_experts = [e for e in plan.experts if expert_states[e.task][0] != "done"]
    experts: dict[str, dict[str, Any]] = {
        e.task: {"run": e.name, "task": e.task, "out": e.out, "timesteps": e.timesteps,
                 "state": "pending" if e in todo_experts else "skipped", "error": None,
                 "resumed_from": expert_states[e.task][1] if expert_states[e.task][0] == "resume" else 0}
        for e in plan.experts}
    for row in list(experts.values()) + list(rows.values()):
        emit({"event": "state", "run": row["run"], "state": row["state"], "time": time.time()})
    if todo_runs or todo_experts:
        _execute(plan, todo_experts, todo_runs, experts, rows, address, num_cpus, cpus_per_run, emit, poll_s)
    for e in experts.values():
        summary = Path(e["out"]) / "expert.json"
        if summary.is_file():
            from tabular_fdiv import inputs

            try:
                doc = inputs.json_text(summary.read_text(encoding="utf-8"), f"expert: {summary}")
                e.update({k: doc.get(k) for k in ("expert_return", "random_return", "demo_pairs")},
                         trained_timesteps=doc.get("timesteps"))
            except (OSError, ValueError):
                pass
    for r in plan.runs:
        row = rows[r.name]
        if (Path(r.out) / PROGRESS).is_file():
            try:
                c = load_curves(r.out)
                row["steps"] = int(c["steps"][-1])
                y = float(c["mean_true_return"][-1])
                row["mean_true_return"] = y if math.isfinite(y) else None
            except FdivError:
                pass
    counts = {s: sum(row["state"] == s for row in rows.values()) for s in STATES}
    return {"out": plan.out, "experts": list(experts.values()), "runs": [rows[r.name] for r in plan.runs],
            "counts": counts}


def _with_threads(spec: Any, threads: int) -> Any:
    from dataclasses import replace

    return replace(spec, threads=threads)


def _execute(plan: SweepPlan, todo_experts: list[ExpertSpec], todo_runs: list[RunSpec],
             experts: dict[str, dict[str, Any]], rows: dict[str, dict[str, Any]], address: str | None,
             num_cpus: int | None, cpus_per_run: int, emit: Callable[[dict[str, Any]], None],
             poll_s: float) -> None:
    try:
        import ray
    except ImportError as e:
        raise FdivError(f"sweep: {e} (install the extra: pip install 'tabular-fdiv[mujoco]', "
                        "or pip install '.[mujoco]' in a checkout)") from None
    own = not ray.is_initialized()
    if own:
        kw: dict[str, Any] = {"include_dashboard": False, "log_to_driver": False, "configure_logging": True,
                              "logging_level": "warning"}
        if address is None:
            kw.update(address="local", num_cpus=num_cpus or os.cpu_count() or 1)
        else:
            kw.update(address=address)
        try:
            ray.init(**kw)
        except (ConnectionError, ValueError, RuntimeError) as e:
            raise FdivError(f"address: cannot start or reach Ray at {address or 'local'}: {e}"[:300]) from None
    try:
        total = float(ray.cluster_resources().get("CPU", 0.0))
        if cpus_per_run > total:
            raise FdivError(f"cpus_per_run: {cpus_per_run} CPUs per run, but the Ray cluster has {total:g}")
        expert_fn = ray.remote(_expert_job)
        vim_fn = ray.remote(_vim_job)
        box: Any = ray.remote(_EventBox).options(num_cpus=0).remote()
        pending: dict[Any, tuple[str, dict[str, Any]]] = {}
        expert_refs: dict[str, Any] = {}
        for spec in todo_experts:
            ref = expert_fn.options(num_cpus=cpus_per_run, max_retries=0).remote(asdict(spec), box)
            expert_refs[spec.task] = ref
            pending[ref] = ("expert", experts[spec.task])
        for r in todo_runs:
            ref = vim_fn.options(num_cpus=cpus_per_run, max_retries=0).remote(asdict(r), expert_refs.get(r.task), box)
            pending[ref] = ("run", rows[r.name])

        def drain() -> None:
            for ev in ray.get(box.drain.remote()):
                row = rows.get(ev["run"]) or next((x for x in experts.values() if x["run"] == ev["run"]), None)
                if row is not None:
                    if ev["event"] == "state" and row["state"] not in ("done", "failed"):  # the driver's word is last
                        row["state"] = ev["state"]
                    elif ev["event"] == "chunk":
                        row["steps"] = int(ev["steps"])
                emit(ev)

        while pending:
            ready, _ = ray.wait(list(pending), num_returns=1, timeout=poll_s)
            drain()
            for ref in ready:
                kind, row = pending.pop(ref)
                try:
                    result = ray.get(ref)
                    row["state"] = "done"  # where it resumed, as the worker found it (the log can run ahead)
                    row["resumed_from"] = int(result.get("resumed_from", row["resumed_from"]))
                except Exception as exc:  # a worker's error, re-raised by Ray; the sweep goes on
                    row["state"], row["error"] = "failed", _error_line(exc)
                emit({"event": "state", "run": row["run"], "state": row["state"], "error": row["error"],
                      "time": time.time()})
        drain()
    finally:
        if own:
            ray.shutdown()


def run_until_converged(plan: SweepPlan, *, max_timesteps: int, grow: int | None = None,
                        on_round: Callable[[dict[str, Any]], None] | None = None, **kw: Any) -> dict[str, Any]:
    """:func:`run_sweep`, then each run continued in place (resumed from its checkpoint) by ``grow`` steps
    (default: the plan's budget) at a time until it has converged
    (:func:`~tabular_fdiv.mujoco.runlogs.convergence`, the task's expert and random returns from its
    ``expert.json``, else from the run's earlier ``convergence.json``:
    :func:`~tabular_fdiv.mujoco.references.task_references`) or reached ``max_timesteps``.  Each run's
    ``convergence.json`` (:data:`CONVERGENCE_LOG`) says which (``stopped``: ``converged``, ``cap`` or
    ``pending``) and records the references it used (``expert_return``, ``random_return``, ``span``,
    ``reference_source``); ``on_round`` gets each round's checks.  The
    summary is the last round's, with ``rounds`` and ``convergence`` (per run) added."""
    max_timesteps = _int("max_timesteps", max_timesteps, 1)
    budget = max(r.timesteps for r in plan.runs) if plan.runs else 1
    if max_timesteps < budget:
        raise FdivError(f"max_timesteps: must be at least --timesteps ({budget:,}) (got {max_timesteps:,})")
    grow = budget if grow is None else _int("grow", grow, 1)
    import json
    from dataclasses import replace

    current = plan
    checks: dict[str, dict[str, Any]] = {}
    rounds = 0
    while True:
        summary = run_sweep(current, **kw)
        rounds += 1
        runs = [Path(r.out) for r in current.runs if (Path(r.out) / PROGRESS).is_file()]
        refs = task_references(runs) if runs else {}
        more = []
        for r in current.runs:
            if not (Path(r.out) / PROGRESS).is_file():
                continue
            ref = refs.get(r.task)
            c = convergence(r.out) if ref is None else convergence(
                r.out, expert_return=ref.expert_return, random_return=ref.random_return, span=ref.span)
            c["span"], c["reference_source"] = (None, None) if ref is None else (ref.span, ref.source)
            stopped = ("converged" if c["converged"] else "cap" if c["steps"] >= max_timesteps else "pending")
            c["stopped"], c["max_timesteps"] = stopped, max_timesteps
            checks[r.name] = c
            tmp = Path(r.out) / (CONVERGENCE_LOG + ".tmp")
            tmp.write_text(json.dumps(c, indent=2))
            os.replace(tmp, Path(r.out) / CONVERGENCE_LOG)
            if stopped == "pending":
                more.append(replace(r, timesteps=min(max_timesteps, c["steps"] + grow)))
        if on_round is not None:
            on_round({"round": rounds, "checks": dict(checks), "continuing": [r.name for r in more]})
        failed = [x for x in summary["runs"] if x["state"] == "failed"]
        if not more or failed:
            break
        current = SweepPlan(plan.out, plan.experts, tuple(more))
    summary["rounds"], summary["convergence"] = rounds, checks
    return summary


def remaining_work(rows: Iterable[dict[str, Any]], *, lanes: int, cap: int | None = None) -> dict[str, Any]:
    """The work a sweep has left and when it ends, from the rates measured so far.

    ``rows``: one per expert and run, with ``state`` (:data:`STATES`), ``steps`` and ``timesteps`` (``None``
    before its first report) and ``rate`` (its measured steps per second, ``None`` before one), and ``expert``
    (true for experts).  A run or expert not yet measured is priced at the median measured rate of its kind
    (experts and VIM runs train at different speeds); ``unmeasured`` counts those left without any.  The
    work is shared by ``lanes`` runs at a time (at least one), so ``eta_s`` is the larger of the total
    seconds over ``lanes`` and the longest single remainder; ``None`` while nothing is measured.  With
    ``cap`` (``--until-converged``'s ``--max-timesteps``) ``cap_steps`` and ``cap_eta_s`` bound the work if
    every run went on to the cap (a run's round ends where it converges, so the true work lies between).
    """
    lanes = max(1, int(lanes))
    left = [r for r in rows if r.get("state") not in ("done", "skipped", "failed")]
    median: dict[bool, float | None] = {}
    for kind in (False, True):
        rates = sorted(float(r["rate"]) for r in rows if bool(r.get("expert")) == kind
                       and r.get("rate") is not None and math.isfinite(r["rate"]) and r["rate"] > 0)
        median[kind] = rates[len(rates) // 2] if rates else None

    def seconds(steps: float, r: dict[str, Any]) -> float | None:
        rate = r.get("rate") if r.get("rate") and math.isfinite(r["rate"]) and r["rate"] > 0 else \
            median[bool(r.get("expert"))]
        return None if rate is None else steps / float(rate)

    def total(target: Any) -> tuple[int, float | None, int]:
        steps, secs, longest, unknown = 0, 0.0, 0.0, 0
        for r in left:
            todo = max(0, int(target(r)) - int(r.get("steps") or 0))
            s = seconds(todo, r)
            steps += todo
            if s is None:
                unknown += 1
            else:
                secs += s
                longest = max(longest, s)
        measured = unknown < len(left) or not left
        return steps, (max(secs / lanes, longest) if measured else None), unknown

    steps, eta, unknown = total(lambda r: r.get("timesteps") or 0)
    out: dict[str, Any] = {"runs_left": len(left), "steps": steps, "eta_s": eta, "lanes": lanes,
                           "unmeasured": unknown, "rate": median[False], "expert_rate": median[True]}
    if cap is not None:
        out["cap_steps"], out["cap_eta_s"], _ = total(lambda r: cap if not r.get("expert") else r.get("timesteps") or 0)
    return out

