"""``fdiv mujoco``: experts, RKL-VIM / JS-VIM training, sweeps on Ray, the learning-curve figure and the
verdict from the logs (optional extra).

Like every other command, each prints a rich table by default and one JSON
document on stdout with ``--json``; progress goes to stderr.
"""

from __future__ import annotations

import os
from pathlib import Path
from typing import Annotated, Any, Optional, cast

import typer

from tabular_fdiv.errors import FdivError

mujoco_app = typer.Typer(no_args_is_help=True, help="The MuJoCo comparison (needs the extra 'mujoco').")

JsonOpt = Annotated[bool, typer.Option("--json", help="Print one JSON document instead of a table.")]
ScaleOpt = Annotated[Optional[str], typer.Option(
    "--imitation-scale", help="raw (the paper's formula) or running (the imitation term over its running std, "
                              "so one alpha weighs the true reward alike for every divergence; the default).")]
TimingOpt = Annotated[Optional[str], typer.Option(
    "--reward-timing", help="rollout (one discriminator call per rollout, the default) or step (one per step).")]

#: The figure formats ``fdiv mujoco plot --out`` writes.
FIGURE_SUFFIXES = (".png", ".pdf", ".svg")

_STEPS = (1, 10 ** 12)  # a budget of at most 10**12 steps (runconfig.INT_FIELDS' timesteps)
#: Every integer option of the ``mujoco`` commands and its range, checked through the one input layer before any
#: work (typer takes any size of integer): a seed numpy and stable-baselines3 take, step budgets, sizes a run can
#: allocate (runconfig.INT_FIELDS' ranges for the fields a run's config logs).
INT_OPTIONS: dict[str, tuple[int, int]] = {
    "seed": (0, 2 ** 32 - 1), "seeds": (0, 2 ** 32 - 1), "timesteps": _STEPS, "expert-timesteps": _STEPS,
    "max-timesteps": _STEPS, "grow-timesteps": _STEPS, "eval-every": _STEPS, "expert-episodes": (1, 10 ** 6),
    "n-envs": (1, 4096), "num-cpus": (1, 4096), "cpus-per-run": (1, 4096), "phases": (1, 100)}


def _ints(**values: int | None) -> None:
    """Each given integer option (keyword ``n_envs`` for ``--n-envs``) in its :data:`INT_OPTIONS` range, refused
    in one line naming the option otherwise."""
    from tabular_fdiv import inputs

    for key, value in values.items():
        name = key.replace("_", "-")
        if value is not None:
            inputs.integer(name, value, *INT_OPTIONS[name])


def _deep() -> Any:
    try:
        from tabular_fdiv.mujoco import training as deep
    except ImportError as e:
        raise FdivError(f"mujoco: {e}") from None
    return deep


def _out_dir(out: str) -> Path:
    """``--out`` as a run or sweep folder, checked through the one writer before any work: not empty, its
    parent a folder that a file can really be created in, every name within the file system's limit."""
    from tabular_fdiv import outputs

    if os.path.isfile(out):  # an existing file: run_dir_state refuses it, or replaces it with --force
        return Path(out)
    return outputs.output_dir(out, "out").path


def _check_env_id(env: str, name: str = "env") -> None:
    """A supported MuJoCo task that gymnasium has, checked before torch is imported (seconds) or anything is
    written: a toy-text id is refused in one line."""
    from tabular_fdiv.mujoco.runlogs import check_task

    check_task(env, name)
    try:
        import gymnasium
    except ImportError as e:
        raise FdivError(f"mujoco: {e} (install the extra: pip install 'tabular-fdiv[mujoco]', "
                        "or pip install '.[mujoco]' in a checkout)") from None
    try:
        gymnasium.spec(env)
    except Exception as e:  # gymnasium raises several error types for unknown ids
        raise FdivError(f"{name}: gymnasium has no such id: {e} (got {env!r})"[:300]) from None


ForceOpt = Annotated[bool, typer.Option("--force", help="Replace what OUT holds (a file, or a run or expert of "
                                                        "other settings) instead of refusing.")]


def _show(doc: dict[str, Any], as_json: bool, title: str) -> None:
    """A flat summary as a table, or as JSON; a value that is not a number (``nan``: no episode
    finished yet) is ``null``, never ``NaN``."""
    import math

    from rich.console import Console

    from . import render

    doc = {k: None if isinstance(v, float) and math.isnan(v) else v for k, v in doc.items()}
    if as_json:
        render.emit_json(doc)
    else:
        render.render_summary(doc, Console(), title)


@mujoco_app.command("expert")
def expert_cmd(
    env: Annotated[str, typer.Option("--env", help="A gymnasium MuJoCo id, e.g. Hopper-v5.")],
    timesteps: Annotated[int, typer.Option("--timesteps", min=1, help="Training step budget.")],
    out: Annotated[str, typer.Option("--out", help="Directory for expert.zip and demos.npz.")],
    seed: Annotated[Optional[int], typer.Option("--seed", min=0, help="Seed (>= 0).")] = None,
    algo: Annotated[str, typer.Option("--algo", help="ppo or sac (stable-baselines3).")] = "ppo",
    stop_fraction: Annotated[Optional[float], typer.Option(
        "--stop-fraction", help="Stop once (R - random) / (reference - random) reaches this (default 0.8).")] = None,
    eval_every: Annotated[Optional[int], typer.Option(
        "--eval-every", min=1, help="Evaluate (and apply the stopping rule) every this many steps "
                                    "(default: once, at the budget).")] = None,
    force: ForceOpt = False,
    as_json: JsonOpt = False,
) -> None:
    """Train an expert and save it with a demonstration file; print its return, a random policy's, the public
    reference and why it stopped (reference fraction, plateau or budget).  Resumes an interrupted expert of
    the same settings from its checkpoint in OUT; refuses OUT holding anything else unless --force."""
    from tabular_fdiv.mujoco.runlogs import EXPERT_ALGOS, run_dir_state

    _ints(timesteps=timesteps, seed=seed, eval_every=eval_every)
    kw: dict[str, Any] = {} if seed is None else {"seed": seed}
    _check_env_id(env)
    if algo not in EXPERT_ALGOS:
        raise FdivError(f"algo: must be one of {', '.join(EXPERT_ALGOS)} (got {algo!r})")
    if stop_fraction is not None and not 0.0 < stop_fraction <= 1.0:
        raise FdivError(f"stop_fraction: must lie in (0, 1] (got {stop_fraction!r})")
    out_dir = _out_dir(out)
    run_dir_state(out_dir, {"env": env, "seed": kw.get("seed", 0), "algo": algo}, timesteps=timesteps, force=force,
                  expert=True)  # before torch is imported
    with _Bar(f"{algo.upper()} expert on {env}", timesteps) as bar:
        doc = _deep().train_expert(env, timesteps=timesteps, out=out_dir, on_chunk=bar, algo=algo,
                                   stop_fraction=stop_fraction, eval_every=eval_every, force=force, **kw)
    _show(doc, as_json, f"{algo.upper()} expert on {env}")


@mujoco_app.command("train")
def train_cmd(
    env: Annotated[str, typer.Option("--env", help="A gymnasium MuJoCo id.")],
    divergence: Annotated[str, typer.Option("--divergence", help="rkl (RKL-VIM), js (GAIL) or any registry row.")],
    demos: Annotated[Path, typer.Option("--demos", help="demos.npz from 'fdiv mujoco expert'.")],
    timesteps: Annotated[int, typer.Option("--timesteps", min=1, help="Environment steps in total (resumes).")],
    out: Annotated[str, typer.Option("--out", help="Run directory (progress.csv, checkpoints).")],
    alpha: Annotated[Optional[float], typer.Option("--alpha", min=0.0, max=1.0,
                                                   help="Share of the true reward in [0, 1] (paper: 0.2).")] = None,
    seed: Annotated[Optional[int], typer.Option("--seed", min=0, help="Seed (>= 0).")] = None,
    device: Annotated[Optional[str], typer.Option("--device", help="cpu or cuda.")] = None,
    no_shift: Annotated[bool, typer.Option("--no-shift",
                                           help="Do not shift the imitation reward to be nonnegative.")] = False,
    imitation_scale: ScaleOpt = None,
    n_envs: Annotated[Optional[int], typer.Option("--n-envs", min=1, help="Environments stepped together.")] = None,
    reward_timing: TimingOpt = None,
    force: ForceOpt = False,
    as_json: JsonOpt = False,
) -> None:
    """f-VIM with PPO; logs a CSV learning curve and the discriminator's weighting (weights.csv); resumes from
    the run directory's checkpoint when its settings match; refuses OUT holding anything else unless --force."""
    kw = {k: v for k, v in {"alpha": alpha, "seed": seed, "device": device, "imitation_scale": imitation_scale,
                            "n_envs": n_envs, "reward_timing": reward_timing}.items() if v is not None}
    kw["shift"] = not no_shift
    # what can be checked without torch is checked first: importing it takes seconds
    _ints(timesteps=timesteps, seed=seed, n_envs=n_envs)
    from tabular_fdiv import inputs
    from tabular_fdiv.divergences import get_divergence

    from tabular_fdiv.mujoco.demos import check_demo_sizes, check_device_name, load_demos
    from tabular_fdiv.mujoco.runconfig import check_task

    check_task(env)
    get_divergence(divergence)
    if device is not None:
        check_device_name(device)  # an unknown name, or a machine that can have no CUDA device
    _check_choices(imitation_scale, reward_timing)
    if not os.path.lexists(demos):
        raise FdivError(f"demos: no file {str(demos)!r} (write one with 'fdiv mujoco expert')")
    inputs.input_file("demos", demos)  # a FIFO, a directory, a device behind a link: refused unopened
    # with numpy alone: a demonstration file that cannot be trained on, or of another task's sizes, is refused here
    check_demo_sizes(load_demos(demos), env, demos)
    _check_env_id(env)
    from tabular_fdiv.mujoco.runlogs import (DEFAULT_ALPHA, DEFAULT_IMITATION_SCALE, DEFAULT_REWARD_TIMING,
                                             run_dir_state)

    cfg = {"env": env, "divergence": get_divergence(divergence).key,
           "alpha": float(DEFAULT_ALPHA if alpha is None else alpha), "seed": 0 if seed is None else seed,
           "shift": not no_shift, "imitation_scale": imitation_scale or DEFAULT_IMITATION_SCALE,
           "n_envs": n_envs or 1, "reward_timing": reward_timing or DEFAULT_REWARD_TIMING}
    out_dir = _out_dir(out)
    run_dir_state(out_dir, cfg, timesteps=timesteps, force=force)  # before torch is imported: seconds
    deep = _deep()
    deep.check_device(device or "cpu")
    with _Bar(f"{divergence}-VIM on {env}", timesteps) as bar:
        doc = deep.train_vim(env, divergence=divergence, demos=demos, timesteps=timesteps, out=out_dir,
                             on_chunk=bar, force=force, **kw)
    _show(doc, as_json, f"{divergence}-VIM on {env}")


class _Bar:
    """A progress bar on a terminal's stderr, fed one logged row (``steps``) per rollout; nothing elsewhere.
    The bar starts with the first rollout, so an error before it shows alone."""

    def __init__(self, title: str, total: int) -> None:
        from rich.console import Console

        self.title, self.total = title, total
        console = Console(stderr=True)
        self.bar: Any = None
        if console.is_terminal:
            from rich.progress import Progress

            self.bar = Progress(console=console, transient=True)
        self.task: Any = None

    def __enter__(self) -> "_Bar":
        return self

    def __call__(self, row: dict[str, Any]) -> None:
        if self.bar is None:
            return
        if self.task is None:
            self.bar.start()
            self.task = self.bar.add_task(self.title, total=self.total)
        self.bar.update(self.task, completed=row["steps"])

    def __exit__(self, *exc: Any) -> None:
        if self.bar is not None and self.task is not None:
            self.bar.stop()


def _check_choices(imitation_scale: str | None, reward_timing: str | None) -> None:
    from tabular_fdiv.mujoco.runlogs import IMITATION_SCALES, REWARD_TIMINGS

    if imitation_scale is not None and imitation_scale not in IMITATION_SCALES:
        raise FdivError(f"imitation_scale: must be one of {', '.join(IMITATION_SCALES)}, got {imitation_scale!r}")
    if reward_timing is not None and reward_timing not in REWARD_TIMINGS:
        raise FdivError(f"reward_timing: must be one of {', '.join(REWARD_TIMINGS)}, got {reward_timing!r}")


def _split(name: str, text: str) -> list[str]:
    """A comma-separated list option through the one list parser: no empty item, no item twice (any case)."""
    from tabular_fdiv import inputs

    return inputs.items(name, text)


def _seeds(text: str) -> list[int]:
    from tabular_fdiv import inputs

    seeds = [inputs.integer("seeds", p, *INT_OPTIONS["seeds"], text=True) for p in _split("seeds", text)]
    return inputs.distinct("seeds", seeds, got=text)  # "0,00" names seed 0 twice


class _SweepView:
    """Progress of a sweep on stderr: one line per finished chunk (and per finished run); on a terminal,
    a live table of every run and its state below them."""

    def __init__(self, budgets: dict[str, int], cap: int | None = None) -> None:
        from rich.console import Console

        self.console = Console(stderr=True, highlight=False, soft_wrap=True)
        self.rows: dict[str, dict[str, Any]] = {n: self._row(n, t) for n, t in budgets.items()}
        self.cap, self.lanes = cap, 1
        self.live: Any = None
        if self.console.is_terminal:
            from rich.live import Live

            self.live = Live(self.table(), console=self.console, refresh_per_second=2, transient=True)

    def table(self) -> Any:
        from rich.table import Table

        t = Table(title="sweep", title_justify="left")
        for c in ("run", "state", "steps", "mean true return", "steps/s"):
            t.add_column(c, justify="left" if c in ("run", "state") else "right")
        for name, r in self.rows.items():
            steps = "-" if r["steps"] is None else (f"{r['steps']:,}" + (f"/{r['timesteps']:,}" if r["timesteps"]
                                                                          else ""))
            t.add_row(name, r["state"], steps, _num(r["ret"]), _num(r["rate"], "{:.0f}"))
        return t

    def __enter__(self) -> "_SweepView":
        if self.live is not None:
            self.live.__enter__()
        return self

    def __exit__(self, *exc: Any) -> None:
        if self.live is not None:
            self.live.__exit__(*exc)

    @staticmethod
    def _row(name: str, timesteps: int | None = None) -> dict[str, Any]:
        return {"state": "pending", "steps": None, "timesteps": timesteps, "ret": None, "rate": None,
                "expert": name.endswith("/expert")}

    def eta(self) -> str:
        """The work left and its end from the rates measured so far (:func:`~tabular_fdiv.mujoco.ray_sweep.
        remaining_work`), the lanes being the most runs seen running at once."""
        import time

        from tabular_fdiv.mujoco.ray_sweep import remaining_work

        self.lanes = max(self.lanes, sum(r["state"] == "running" for r in self.rows.values()))
        w = remaining_work(list(self.rows.values()), lanes=self.lanes, cap=self.cap)
        if not w["runs_left"]:
            return "remaining: nothing"

        def when(s: float | None) -> str:
            if s is None:
                return "not yet measured"
            return f"about {s / 3600:.1f} h (ends near {time.strftime('%H:%M', time.gmtime(time.time() + s))} UTC)"

        text = (f"remaining: {w['runs_left']} run(s), {w['steps']:,} steps this round; at the measured "
                f"{_num(w['rate'], '{:.0f}')} steps/s a run, {w['lanes']} at a time: {when(w['eta_s'])}")
        if w["unmeasured"]:
            text += f" ({w['unmeasured']} not yet measured, left out)"
        if self.cap is not None:
            text += f"; to the {self.cap:,}-step cap at most {w['cap_steps']:,} steps, {when(w['cap_eta_s'])}"
        return text

    def __call__(self, ev: dict[str, Any]) -> None:
        row = self.rows.setdefault(ev["run"], self._row(ev["run"]))
        if ev["event"] == "chunk":
            first = row["steps"] is None
            row.update(steps=int(ev["steps"]), timesteps=int(ev["timesteps"]), ret=ev.get("mean_true_return"))
            elapsed = ev.get("elapsed_s")
            row["rate"] = ev["steps"] / elapsed if elapsed and elapsed > 0 else None
            self.console.print(f"{ev['run']}: {int(ev['steps']):,}/{int(ev['timesteps']):,} steps, "
                               f"mean true return {_num(row['ret'])}, {_num(row['rate'], '{:.0f}')} steps/s")
            if first:
                self.console.print(self.eta())
        elif ev["event"] == "state":
            if row["state"] in ("done", "failed") and ev["state"] == "running":
                return  # a late worker event after the driver's verdict
            row["state"] = ev["state"]
            if ev["state"] in ("done", "failed"):
                self.console.print(f"{ev['run']}: {ev['state']}" + (f" ({ev['error']})" if ev.get("error") else ""))
                self.console.print(self.eta())
        if self.live is not None:
            self.live.update(self.table())


def _num(x: Any, spec: str = "{:.6g}") -> str:
    import math

    if x is None or (isinstance(x, float) and not math.isfinite(x)):
        return "-"
    return spec.format(x)


def _nan_to_none(x: Any) -> Any:
    import math

    if isinstance(x, dict):
        return {k: _nan_to_none(v) for k, v in x.items()}
    if isinstance(x, (list, tuple)):
        return [_nan_to_none(v) for v in x]
    if isinstance(x, float) and math.isnan(x):
        return None
    return x


@mujoco_app.command("sweep")
def sweep_cmd(
    tasks: Annotated[str, typer.Option("--tasks", help="Comma-separated gymnasium ids, e.g. Hopper-v5,Ant-v5.")],
    timesteps: Annotated[int, typer.Option("--timesteps", min=1, help="Environment steps per VIM run.")],
    out: Annotated[str, typer.Option("--out", help="Sweep directory: OUT/<task>/<divergence>-seed<k>/.")],
    divergences: Annotated[str, typer.Option("--divergences", help="Comma-separated registry names.")] = "rkl,js",
    seeds: Annotated[str, typer.Option("--seeds", help="Comma-separated seeds.")] = "0,1,2",
    expert_timesteps: Annotated[Optional[int], typer.Option(
        "--expert-timesteps", min=1, help="PPO steps per expert (default: --timesteps).")] = None,
    expert_episodes: Annotated[int, typer.Option("--expert-episodes", min=1,
                                                 help="Demonstration episodes per expert.")] = 20,
    alpha: Annotated[float, typer.Option("--alpha", min=0.0, max=1.0,
                                         help="Share of the true reward (paper: 0.2; 0 for the ablation).")] = 0.2,
    imitation_scale: ScaleOpt = None,
    n_envs: Annotated[int, typer.Option("--n-envs", min=1, help="Environments per run.")] = 1,
    reward_timing: TimingOpt = None,
    address: Annotated[Optional[str], typer.Option(
        "--address", help="An existing Ray cluster (default: a local Ray on this machine's cores).")] = None,
    num_cpus: Annotated[Optional[int], typer.Option(
        "--num-cpus", min=1, help="CPUs of the local Ray (default: this machine's cores).")] = None,
    cpus_per_run: Annotated[int, typer.Option("--cpus-per-run", min=1,
                                              help="CPUs (and torch threads) per run.")] = 1,
    no_shift: Annotated[bool, typer.Option("--no-shift", help="Do not shift the imitation reward to be "
                                                              "nonnegative (the paper's vanilla α = 0: --alpha 0 "
                                                              "--no-shift --imitation-scale raw).")] = False,
    expert_algo: Annotated[str, typer.Option("--expert-algo", help="ppo or sac for the experts.")] = "ppo",
    until_converged: Annotated[bool, typer.Option(
        "--until-converged", help="Continue each run in place until it converges or reaches --max-timesteps.")] = False,
    max_timesteps: Annotated[Optional[int], typer.Option(
        "--max-timesteps", min=1, help="The cap with --until-converged (suggested 3000000).")] = None,
    grow_timesteps: Annotated[Optional[int], typer.Option(
        "--grow-timesteps", min=1, help="Steps added per round with --until-converged (default --timesteps).")] = None,
    as_json: JsonOpt = False,
) -> None:
    """Every (task, divergence, seed) as a Ray task, each task's expert first; finished runs are skipped,
    interrupted ones resume from their checkpoints."""
    from tabular_fdiv.mujoco.runlogs import DEFAULT_IMITATION_SCALE, DEFAULT_REWARD_TIMING
    from tabular_fdiv.mujoco.ray_sweep import plan_sweep, run_sweep

    _ints(timesteps=timesteps, expert_timesteps=expert_timesteps, expert_episodes=expert_episodes, n_envs=n_envs,
          num_cpus=num_cpus, cpus_per_run=cpus_per_run, max_timesteps=max_timesteps, grow_timesteps=grow_timesteps)
    _check_sweep_options(imitation_scale, reward_timing, address, num_cpus, until_converged, max_timesteps,
                         grow_timesteps)
    if num_cpus is not None and cpus_per_run > num_cpus:
        from tabular_fdiv import inputs

        raise inputs.fail("cpus-per-run", f"must be at most --num-cpus ({num_cpus}): a run cannot take more CPUs "
                                          "than the local Ray has", cpus_per_run)
    task_ids = _split("tasks", tasks)
    for t in task_ids:
        _check_env_id(t, "tasks")
    out_dir = _out_dir(out)
    plan = plan_sweep(task_ids, _split("divergences", divergences), _seeds(seeds), timesteps, out_dir,
                      expert_timesteps=expert_timesteps, expert_episodes=expert_episodes, alpha=alpha,
                      imitation_scale=imitation_scale or DEFAULT_IMITATION_SCALE, n_envs=n_envs,
                      reward_timing=reward_timing or DEFAULT_REWARD_TIMING, shift=not no_shift,
                      expert_algo=expert_algo)

    for t in dict.fromkeys(r.task for r in plan.runs):
        _check_env_id(t)
    _check_sweep_tree(plan)
    budgets = {**{e.name: e.timesteps for e in plan.experts}, **{r.name: r.timesteps for r in plan.runs}}
    with _SweepView(budgets, max_timesteps) as view:
        if until_converged:
            from tabular_fdiv.mujoco.ray_sweep import run_until_converged

            def said(ev: dict[str, Any]) -> None:
                for name, c in ev["checks"].items():
                    view.console.print(f"{name}: {c['steps']:,} steps, slope {_num(c['slope_per_100k'], '{:+.4g}')}"
                                       f"/100k: {c['stopped']} ({c['reason']})")

            summary = run_until_converged(plan, max_timesteps=cast(int, max_timesteps), grow=grow_timesteps,
                                          on_round=said, address=address, num_cpus=num_cpus,
                                          cpus_per_run=cpus_per_run, on_event=view)
        else:
            summary = run_sweep(plan, address=address, num_cpus=num_cpus, cpus_per_run=cpus_per_run, on_event=view)
    summary = _nan_to_none(summary)
    if not _emitted_json(summary, as_json):
        _print_sweep(summary)
    failed = [r["run"] for r in summary["experts"] + summary["runs"] if r["state"] == "failed"]
    if failed:
        import sys

        print(f"error: {len(failed)} failed: {', '.join(failed)}", file=sys.stderr)
        raise typer.Exit(1)


def _check_sweep_tree(plan: Any) -> None:
    """Every folder a sweep writes (``OUT/<task>``, its expert's and its runs') is a folder or absent, before Ray
    starts: a user's file in its place is refused in one line, not found failing in each worker."""
    from tabular_fdiv import inputs

    folders = [Path(plan.out) / t for t in dict.fromkeys(e.task for e in plan.experts)]
    for p in folders + [Path(x.out) for x in (*plan.experts, *plan.runs)]:
        if os.path.lexists(p) and not os.path.isdir(p):
            raise inputs.fail("out", "holds a file where the sweep needs a folder; move it or use another --out",
                              got=inputs.shown(str(p), 4096))  # the whole path: the user must find that file


def _check_sweep_options(imitation_scale: str | None, reward_timing: str | None, address: str | None,
                         num_cpus: int | None, until_converged: bool, max_timesteps: int | None,
                         grow_timesteps: int | None) -> None:
    """``fdiv mujoco sweep``'s options that go together, checked before anything starts."""
    _check_choices(imitation_scale, reward_timing)
    if address is not None and num_cpus is not None:
        raise FdivError("num_cpus: sets the local Ray's size; with --address the cluster's own CPUs are used")
    if until_converged != (max_timesteps is not None):
        alone = "--until-converged without --max-timesteps" if until_converged else "--max-timesteps alone"
        raise FdivError(f"max_timesteps: --until-converged and --max-timesteps go together (got {alone})")
    if grow_timesteps is not None and not until_converged:
        raise FdivError(f"grow_timesteps: only with --until-converged (got {grow_timesteps})")


def _emitted_json(doc: Any, as_json: bool) -> bool:
    """With ``--json``: ``doc`` printed as one JSON document, and ``True``; else ``False`` (a table follows)."""
    if as_json:
        from . import render

        render.emit_json(doc)
    return as_json


def _check_results(results: Path) -> None:
    if not results.is_dir():
        raise FdivError(f"results: not a directory (got {str(results)!r})")


def _print_sweep(summary: dict[str, Any]) -> None:
    """A sweep's summary as one table: every expert and run, its state, steps, return and a note."""
    from rich.console import Console
    from rich.table import Table

    table = Table(title=f"sweep under {summary['out']}", title_justify="left")
    for c in ("run", "state", "steps", "mean true return", "note"):
        table.add_column(c, justify="right" if c in ("steps", "mean true return") else "left")
    for e in summary["experts"]:
        note = ", ".join(([f"expert {_num(e.get('expert_return'))}, random {_num(e.get('random_return'))}"]
                          if e.get("expert_return") is not None else [])
                         + ([f"resumed from {e['resumed_from']:,}"] if e.get("resumed_from") else []))
        table.add_row(e["run"], e["state"], _num(e.get("trained_timesteps"), "{:,}"), "-", e.get("error") or note)
    for r in summary["runs"]:
        note = r["error"] or (f"resumed from {r['resumed_from']:,}" if r["resumed_from"] else "")
        table.add_row(r["run"], r["state"], f"{r['steps']:,}", _num(r["mean_true_return"]), note)
    Console().print(table)


def _runs_from(runs: Optional[list[Path]], more_runs: Optional[list[Path]], results: Optional[Path]) -> list[Path]:
    """The runs ``plot`` reads, each once (the same folder twice, however spelt, is refused)."""
    from tabular_fdiv import inputs

    every = _named_runs(runs, more_runs, results)
    return inputs.distinct("runs", every, key=lambda r: os.path.realpath(r), got=[str(r) for r in every])


def _named_runs(runs: Optional[list[Path]], more_runs: Optional[list[Path]], results: Optional[Path]) -> list[Path]:
    from tabular_fdiv.mujoco.runlogs import find_runs

    if results is not None:
        if not results.is_dir():
            raise FdivError(f"results: {str(results)!r} is not a directory")
        found = find_runs(results)
        if not found:
            raise FdivError("results: no logged runs (folders with config.json and progress.csv) under "
                            f"{str(results)!r}")
        return found + list(runs or []) + list(more_runs or [])
    if not runs:
        raise FdivError("runs: name the run directories after --runs, e.g. --runs runs/hopper-rkl runs/hopper-js, "
                        "or a sweep's directory with --results"
                        + (f" (got {' '.join(map(str, more_runs))} without --runs)" if more_runs else ""))
    return list(runs) + list(more_runs or [])


@mujoco_app.command("plot")
def plot_cmd(
    runs: Annotated[Optional[list[Path]], typer.Option(
        "--runs", help="Run directories: several after one --runs (--runs A B C), or --runs repeated.")] = None,
    more_runs: Annotated[Optional[list[Path]], typer.Argument(
        metavar="RUN", help="More run directories (those after the first one following --runs).",
        show_default=False)] = None,
    results: Annotated[Optional[Path], typer.Option(
        "--results", help="A results directory (a sweep's --out): every run below it.")] = None,
    out: Annotated[Path, typer.Option("--out", help="Figure file (png, pdf or svg).")] = Path("figures/mujoco.png"),
    force: Annotated[bool, typer.Option("--force", help="Replace an existing figure.")] = False,
    as_json: JsonOpt = False,
) -> None:
    """The paper's MuJoCo figure: mean true return over seeds against steps, with a 95% interval band.
    An existing figure is replaced only with --force."""
    from tabular_fdiv.mujoco.runlogs import run_dirs

    every = run_dirs(_runs_from(runs, more_runs, results))  # each one reportable: a finite return logged
    if out.suffix.lower() not in FIGURE_SUFFIXES:
        raise FdivError(f"out: the figure must end in {', '.join(FIGURE_SUFFIXES)}, got {str(out)!r}")
    from tabular_fdiv import outputs

    if out.parent.is_dir():  # the one writer's checks before any work: a real file created there, the name's length
        if os.path.isfile(out) and not force:
            raise FdivError(f"out: the figure exists; --force replaces it (got {str(out)!r})")
        outputs.output_file(out, "out", force=force)
    else:
        outputs.output_dir(out.parent, "out")
    from tabular_fdiv.paper.figures import mujoco_figure
    from tabular_fdiv.mujoco.runlogs import expert_references, interval_curves

    fig = mujoco_figure(interval_curves(every, level=0.95), expert_references(every))
    out.parent.mkdir(parents=True, exist_ok=True)
    import tempfile

    fd, tmp = tempfile.mkstemp(prefix=".fig-", suffix=out.suffix, dir=out.parent)
    os.close(fd)
    try:
        fig.savefig(tmp)
        os.replace(tmp, out)
    finally:
        if os.path.exists(tmp):
            os.unlink(tmp)
    _show({"figure": str(out), "runs": [str(r) for r in every]}, as_json, "MuJoCo learning curves")


@mujoco_app.command("compare")
def compare_cmd(
    results: Annotated[Path, typer.Option("--results", help="A results directory (a sweep's --out).")],
    seed: Annotated[int, typer.Option("--seed", min=0, help="Seed of the bootstrap.")] = 0,
    markdown: Annotated[bool, typer.Option("--markdown", help="Print the full tables as markdown (the README's).")]
    = False,
    references: Annotated[Optional[list[Path]], typer.Option(
        "--references", help="Another results directory whose <task>/expert/expert.json gives the expert and "
                             "random returns where --results has none (repeatable).")] = None,
    as_json: JsonOpt = False,
) -> None:
    """Final returns (mean of the last 10% of logged points per seed), a bootstrap 95% interval of RKL - JS per
    task, better / similar / worse / undecided, against the paper's statement; Welch's t interval beside it.
    better / worse only where the interval clears a margin of 5% of the task's |expert - random| (its
    expert.json, else --references', else the runs' convergence.json; 0 without any); inside it, similar.
    A task where either side has a run that has not converged reads "undecided (not converged)", and the
    runs are named; steps to 90% of each run's final gain per task and divergence, with intervals.  The
    terminal tables fit 80 columns (short task names and numbers); --json and --markdown hold the full text."""
    from tabular_fdiv.mujoco.runlogs import CONVERGENCE_SLOPE_FRACTION, CONVERGENCE_TAIL, GAIN_SHARE
    from tabular_fdiv.paper.mujoco import compare_markdown, mujoco_verdict

    _ints(seed=seed)
    _check_results(results)
    refs = list(references or [])
    for r in refs:
        if not r.is_dir():
            raise FdivError(f"references: not a directory (got {str(r)!r})")
    if as_json and markdown:
        raise FdivError("markdown: --json and --markdown each print the whole result; give one")
    if markdown:
        print("\n".join(compare_markdown(results, seed=seed, references=refs)))
        return
    doc = _nan_to_none(mujoco_verdict(results, seed=seed, references=refs))
    if _emitted_json(doc, as_json):
        return
    from rich.console import Console

    from .mujoco_tables import render_compare

    render_compare(doc, Console(), tail=CONVERGENCE_TAIL, fraction=CONVERGENCE_SLOPE_FRACTION, share=GAIN_SHARE)


@mujoco_app.command("weights")
def weights_cmd(
    results: Annotated[Path, typer.Option("--results", help="A results directory whose runs log weights.csv.")],
    phases: Annotated[int, typer.Option("--phases", min=1, max=100, help="Spans of training to compare.")] = 5,
    as_json: JsonOpt = False,
) -> None:
    """Section 6.2's "RKL heavily upweights states that the expert visits": per task and phase of training, the
    mean shifted imitation reward on expert pairs over that on learner pairs, RKL against JS, with 95%
    intervals over seeds and Welch's interval of the difference."""
    from tabular_fdiv.paper.mujoco import weighting_comparison

    _ints(phases=phases)
    _check_results(results)
    doc = _nan_to_none(weighting_comparison(results, phases=phases))
    if _emitted_json(doc, as_json):
        return
    from rich.console import Console

    from .mujoco_tables import render_weights

    render_weights(doc, Console())


@mujoco_app.command("ablation")
def ablation_cmd(
    results: Annotated[Path, typer.Option("--results", help="The ablation's results directory (alpha = 0).")],
    baseline: Annotated[Path, typer.Option("--baseline", help="The runs with the true reward (alpha = 0.2).")],
    seed: Annotated[int, typer.Option("--seed", min=0, help="Seed of the bootstrap.")] = 0,
    vanilla: Annotated[bool, typer.Option("--vanilla", help="The ablation is the paper's vanilla alpha = 0 (no shift, "
                                                            "raw scale): those settings may differ from the "
                                                            "baseline's too (each row says how).")] = False,
    as_json: JsonOpt = False,
) -> None:
    """Section 6.2's ablation: final returns without the true reward against with it, per task and divergence,
    a bootstrap 95% interval of baseline - ablation: stuck / similar / higher / undecided; Welch's t interval
    beside it.  stuck / higher only where the interval clears a margin of 5% of the task's |expert - random|
    (the ablation's expert.json, else the baseline's, else the runs' convergence.json; 0 without any)."""
    from tabular_fdiv.paper.mujoco import alpha_ablation

    _ints(seed=seed)
    for name, path in (("results", results), ("baseline", baseline)):
        if not path.is_dir():
            raise FdivError(f"{name}: {str(path)!r} is not a directory")
    from tabular_fdiv.paper.mujoco import VANILLA_VARY

    doc = _nan_to_none(alpha_ablation(results, baseline, seed=seed, vary=VANILLA_VARY if vanilla else ()))
    if _emitted_json(doc, as_json):
        return
    from rich.console import Console

    from .mujoco_tables import render_ablation

    render_ablation(doc, Console())
