"""Logged MuJoCo runs (``progress.csv`` + ``config.json`` per run): reading, grouping and the verdict, no torch needed.

:func:`interval_curves` gives the learning curves as a mean over seeds with a
95% Student-t interval; :func:`compare_final_returns` and :func:`mujoco_verdict`
turn a results directory into per-task readings (``better`` / ``similar`` /
``worse`` / ``undecided``) of RKL-VIM against JS-VIM (GAIL) from a bootstrap
interval of the difference of final returns, checked against the paper's
statement (section 6.2); :func:`alpha_ablation` reads the alpha = 0 ablation
the same way (runs without the true reward against runs with it).
"""

from __future__ import annotations

import csv
import json
import math
from pathlib import Path
from typing import Any, Iterable

import numpy as np

from .errors import FdivError

__all__ = ["PROGRESS", "COLUMNS", "EXTRA_COLUMNS", "load_curves", "load_config", "find_runs", "group_curves",
           "interval_curves", "final_return", "compare_final_returns", "mujoco_verdict", "PAPER_MUJOCO",
           "PAPER_BUDGET", "REFERENCE_BUDGET", "IMITATION_SCALES", "DEFAULT_IMITATION_SCALE", "REWARD_TIMINGS",
           "DEFAULT_REWARD_TIMING", "RESUME_KEYS", "config_mismatch", "alpha_ablation", "welch_interval",
           "expert_references", "EXPERT_PROGRESS", "EXPERT_COLUMNS", "EXPERT_CHECKPOINT", "EXPERT_CONFIG",
           "EXPERT_RESUME_KEYS"]

PROGRESS = "progress.csv"
COLUMNS = ("steps", "mean_true_return", "discriminator_objective", "divergence_estimate")
#: Logged since the sweep (older logs lack them): the imitation term's divisor and the wall seconds so far.
EXTRA_COLUMNS = ("imitation_scale", "elapsed_s")
#: A PPO expert's learning curve, resumable state and settings under ``OUT/<task>/expert/``: names that
#: :func:`find_runs` (a ``config.json`` beside a ``progress.csv``) does not take for a VIM run.
EXPERT_PROGRESS = "expert-progress.csv"
EXPERT_COLUMNS = ("steps", "mean_true_return", "elapsed_s")
EXPERT_CHECKPOINT = "expert-checkpoint.zip"
EXPERT_CONFIG = "expert-config.json"
#: The settings an interrupted expert must be resumed with (its rollout length is its checkpoint's).
EXPERT_RESUME_KEYS: dict[str, Any] = {"env": None, "seed": None}

#: How the imitation term is scaled before mixing (see :mod:`tabular_fdiv.deep`): ``raw`` is the paper's
#: formula; ``running`` divides it by its running standard deviation, so one alpha means the same for every
#: divergence.
IMITATION_SCALES = ("raw", "running")
DEFAULT_IMITATION_SCALE = "running"
#: When the imitation term is computed: once per rollout over every environment and step (by the
#: discriminator just updated on it), or at each step over the environments (by the one before).
REWARD_TIMINGS = ("rollout", "step")
DEFAULT_REWARD_TIMING = "rollout"
#: The settings a run is started with and must be resumed with (config.json); missing keys in older
#: logs read as these values (those runs predate the options).
RESUME_KEYS = {"env": None, "divergence": None, "alpha": None, "seed": None, "shift": True,
               "imitation_scale": "raw", "n_envs": 1, "reward_timing": "step"}

#: Section 6.2: RKL-VIM "converges to a higher value" on Ant, Hopper, HalfCheetah; "similar" on the others.
PAPER_MUJOCO = {"Ant": "better", "Hopper": "better", "HalfCheetah": "better",
                "Humanoid": "similar", "Reacher": "similar", "Walker2d": "similar"}
#: The paper states no training budget (its figure's axis is "training iterations", without numbers).
PAPER_BUDGET: int | None = None
#: The budget the project measures against in its place: 1,000,000 environment steps per run
#: (the common MuJoCo benchmark length, and the issue's target).
REFERENCE_BUDGET = 1_000_000


def load_curves(run: str | Path) -> dict[str, np.ndarray]:
    """One run's ``progress.csv`` as arrays by column."""
    path = Path(run) / PROGRESS
    try:
        with open(path, newline="", encoding="utf-8") as fh:
            rows = list(csv.DictReader(fh))
    except OSError as e:
        raise FdivError(f"runs: cannot read {path}: {e.strerror}") from None
    except (UnicodeDecodeError, csv.Error) as e:
        raise FdivError(f"runs: malformed {path}: {type(e).__name__}") from None
    if not rows:
        raise FdivError(f"runs: {path} has no logged rows")
    try:
        cols = COLUMNS + tuple(c for c in EXTRA_COLUMNS if c in rows[0])
        return {c: np.array([float(r[c]) for r in rows]) for c in cols}
    except (KeyError, ValueError, TypeError) as e:
        raise FdivError(f"runs: malformed {path}: {e}") from None


def load_config(run: str | Path) -> dict:
    """One run's ``config.json`` (env, divergence, alpha, seed, timesteps)."""
    path = Path(run) / "config.json"
    try:
        cfg = json.loads(path.read_text(encoding="utf-8"))
    except (OSError, json.JSONDecodeError, UnicodeDecodeError, RecursionError) as e:
        raise FdivError(f"runs: cannot read {path}: {type(e).__name__}") from None
    if not isinstance(cfg, dict) or not isinstance(cfg.get("env"), str) or not isinstance(cfg.get("divergence"), str):
        raise FdivError(f"runs: {path} must be an object with string keys env and divergence")
    return cfg


def config_mismatch(old: dict, new: dict, keys: dict[str, Any] | None = None) -> tuple[str, Any, Any] | None:
    """The first setting of ``keys`` (default :data:`RESUME_KEYS`; an expert's:
    :data:`EXPERT_RESUME_KEYS`) on which a logged config and a requested one differ (a key the logged
    config lacks reads as its default there; a default of ``None`` is never compared)."""
    for key, missing in (RESUME_KEYS if keys is None else keys).items():
        was = old.get(key, missing)
        if was is not None and key in new and was != new[key]:
            return key, was, new[key]
    return None


def find_runs(root: str | Path) -> list[Path]:
    """Every run directory below ``root`` (those holding both files)."""
    root = Path(root)
    return sorted(p.parent for p in root.rglob("config.json") if (p.parent / PROGRESS).exists())


def group_curves(runs: list[str | Path]) -> dict[str, dict[str, tuple[np.ndarray, np.ndarray, np.ndarray]]]:
    """``{task: {divergence: (steps, mean return over seeds, std over seeds)}}`` on the first run's steps."""
    groups: dict[str, dict[str, list[dict[str, np.ndarray]]]] = {}
    for run in runs:
        cfg = load_config(run)
        groups.setdefault(cfg["env"], {}).setdefault(cfg["divergence"], []).append(load_curves(run))
    out = {}
    for task, by_div in groups.items():
        out[task] = {}
        for key, cs in by_div.items():
            grid = cs[0]["steps"]
            ys = np.stack([np.interp(grid, c["steps"], c["mean_true_return"]) for c in cs])
            out[task][key] = (grid, np.nanmean(ys, axis=0), np.nanstd(ys, axis=0))
    return out


def _task_key(task: str) -> str:
    """``Hopper-v5`` -> ``Hopper``: the paper names tasks without versions."""
    return task.split("-")[0]


def _t_quantile(level: float, dof: int) -> float:
    from scipy.stats import t

    return float(t.ppf(0.5 + level / 2.0, dof))


def interval_curves(runs: Iterable[str | Path], level: float = 0.95
                    ) -> dict[str, dict[str, tuple[np.ndarray, np.ndarray, np.ndarray]]]:
    """``{task: {divergence: (steps, mean over seeds, half-width of the interval)}}``.

    Each seed's curve is interpolated (over its finite points: a row before the
    first finished episode is nan) onto the first seed's steps up to the
    shortest seed's last step.  The half-width is Student's ``t`` for ``level``
    times the standard error; where fewer than two seeds have a value it is nan
    (no band), and the mean is nan where none has.
    """
    if not 0.0 < float(level) < 1.0:
        raise FdivError(f"level: must lie in (0, 1), got {level!r}")
    groups: dict[str, dict[str, list[dict[str, np.ndarray]]]] = {}
    for run in runs:
        cfg = load_config(run)
        groups.setdefault(cfg["env"], {}).setdefault(cfg["divergence"], []).append(load_curves(run))
    out: dict[str, dict[str, tuple[np.ndarray, np.ndarray, np.ndarray]]] = {}
    for task, by_div in groups.items():
        out[task] = {}
        for key, cs in by_div.items():
            last = min(float(c["steps"][-1]) for c in cs)
            grid = cs[0]["steps"][cs[0]["steps"] <= last]
            ys = np.full((len(cs), len(grid)), np.nan)
            for i, c in enumerate(cs):
                ok = np.isfinite(c["mean_true_return"])
                if ok.any():
                    x, y = c["steps"][ok], c["mean_true_return"][ok]
                    ys[i] = np.where(grid >= x[0], np.interp(grid, x, y), np.nan)
            fin = np.isfinite(ys)
            n = fin.sum(axis=0)
            total = np.where(fin, ys, 0.0).sum(axis=0)
            mean = np.divide(total, n, out=np.full(len(grid), np.nan), where=n > 0)
            dev = np.where(fin, ys - np.where(n > 0, mean, 0.0), 0.0)
            var = np.divide((dev ** 2).sum(axis=0), n - 1, out=np.full(len(grid), np.nan), where=n > 1)
            tq = np.array([_t_quantile(level, int(k) - 1) if k > 1 else np.nan for k in n])
            half = np.full(len(grid), np.nan)
            np.multiply(tq, np.sqrt(np.where(n > 1, var, 0.0) / np.maximum(n, 1)), out=half, where=n > 1)
            out[task][key] = (grid, mean, half)
    return out


def final_return(run: str | Path, fraction: float = 0.1) -> float:
    """A run's final return: the mean of its last ``fraction`` of logged points (at least one), over the
    finite ones; nan where none of them has a finished episode."""
    if not 0.0 < float(fraction) <= 1.0:
        raise FdivError(f"fraction: must lie in (0, 1], got {fraction!r}")
    y = load_curves(run)["mean_true_return"]
    tail = y[-max(1, math.ceil(float(fraction) * len(y))):]
    tail = tail[np.isfinite(tail)]
    return float(tail.mean()) if len(tail) else math.nan


def _rng(seed: int, *keys: str) -> np.random.Generator:
    """A generator per row, from the seed and the row's names: a row's interval does not depend on which
    other rows are there."""
    import zlib

    return np.random.default_rng([int(seed), *(zlib.crc32(k.encode()) for k in keys)])


def _bootstrap_difference(a: np.ndarray, b: np.ndarray, level: float, n_boot: int,
                          rng: np.random.Generator) -> tuple[float, float]:
    """Percentile bootstrap interval of ``mean(a) - mean(b)``, seeds resampled within each group."""
    ia = rng.integers(len(a), size=(n_boot, len(a)))
    ib = rng.integers(len(b), size=(n_boot, len(b)))
    diffs = a[ia].mean(axis=1) - b[ib].mean(axis=1)
    lo, hi = np.quantile(diffs, [0.5 - level / 2.0, 0.5 + level / 2.0])
    return float(lo), float(hi)


def welch_interval(a: np.ndarray, b: np.ndarray, level: float) -> tuple[float, float]:
    """Welch's t interval of ``mean(a) - mean(b)`` (Welch-Satterthwaite degrees of freedom; two or more
    values per side).  With three seeds a side the percentile bootstrap resamples only ten distinct means
    per side and its interval is too narrow; this is the classical interval beside it."""
    from scipy.stats import t

    if not 0.0 < float(level) < 1.0:
        raise FdivError(f"level: must lie in (0, 1), got {level!r}")
    a, b = np.asarray(a, dtype=float), np.asarray(b, dtype=float)
    for name, x in (("a", a), ("b", b)):
        if x.ndim != 1 or len(x) < 2 or not np.isfinite(x).all():
            raise FdivError(f"{name}: needs two or more finite values, got {x.tolist()!r}"[:300])
    va, vb = np.var(a, ddof=1) / len(a), np.var(b, ddof=1) / len(b)
    d, se = float(a.mean() - b.mean()), math.sqrt(va + vb)
    if se == 0.0:
        return d, d
    dof = (va + vb) ** 2 / (va ** 2 / (len(a) - 1) + vb ** 2 / (len(b) - 1))
    half = float(t.ppf(0.5 + level / 2.0, dof)) * se
    return d - half, d + half


def _reading(lo: float, hi: float, above: str, below: str, inside: str) -> str:
    return above if lo > 0 else (below if hi < 0 else inside)


def _intervals(a: np.ndarray, b: np.ndarray, level: float, n_boot: int, rng: np.random.Generator,
               words: tuple[str, str, str]) -> dict[str, Any]:
    """The bootstrap and Welch intervals of ``mean(a) - mean(b)`` and their readings (``words``: above 0,
    below 0, containing 0); ``undecided`` with fewer than two values on either side."""
    if len(a) < 2 or len(b) < 2:
        return {"interval": [math.nan, math.nan], "reading": "undecided",
                "welch_interval": [math.nan, math.nan], "welch_reading": "undecided"}
    lo, hi = _bootstrap_difference(a, b, float(level), int(n_boot), rng)
    wl, wh = welch_interval(a, b, float(level))
    return {"interval": [lo, hi], "reading": _reading(lo, hi, *words),
            "welch_interval": [wl, wh], "welch_reading": _reading(wl, wh, *words)}


def _readings_text(r: dict[str, Any], fmt: Any) -> str:
    """`` [lo, hi] reading; Welch t [lo, hi] reading`` of a row (:func:`_intervals`), for ``measured`` lines."""
    lo, hi = r["interval"]
    ci = f" [{fmt(lo)}, {fmt(hi)}]" if r["reading"] != "undecided" else ""
    wl, wh = r["welch_interval"]
    welch = f"; Welch t [{fmt(wl)}, {fmt(wh)}] {r['welch_reading']}" if r["welch_reading"] != "undecided" else ""
    return f"{ci} {r['reading']}{welch}"


#: Settings that must agree between the runs compared on one task.
_SAME = ("alpha", "imitation_scale", "shift")


def _run_dirs(runs: str | Path | Iterable[str | Path], name: str = "runs") -> list[Path]:
    """A results directory (every run below it) or a list of run directories, as run directories."""
    if isinstance(runs, (str, Path)):
        root = Path(runs)
        if not root.is_dir():
            raise FdivError(f"{name}: {str(root)!r} is not a directory")
        return find_runs(root)
    return [Path(r) for r in runs]


def _check_stats(level: float, n_boot: int) -> None:
    if not 0.0 < float(level) < 1.0:
        raise FdivError(f"level: must lie in (0, 1), got {level!r}")
    if isinstance(n_boot, bool) or not isinstance(n_boot, int) or n_boot < 100:
        raise FdivError(f"n_boot: must be an integer >= 100, got {n_boot!r}")


def _finals(runs: str | Path | Iterable[str | Path], fraction: float,
            name: str = "runs") -> dict[str, dict[str, list[tuple[int, float, float, dict]]]]:
    """``{task: {divergence: [(seed, final return, last logged step, config), ...]}}``; the runs of one task
    must share :data:`_SAME` (one results directory per setting)."""
    tasks: dict[str, dict[str, list[tuple[int, float, float, dict]]]] = {}
    for run in _run_dirs(runs, name):
        cfg = load_config(run)
        steps = float(load_curves(run)["steps"][-1])
        tasks.setdefault(cfg["env"], {}).setdefault(cfg["divergence"], []).append(
            (int(cfg.get("seed", 0)), final_return(run, fraction), steps, cfg))
    for task, by_div in tasks.items():
        cfgs = [c for rows in by_div.values() for *_, c in rows]
        for key in _SAME:
            values = {json.dumps(c.get(key, RESUME_KEYS.get(key))) for c in cfgs}
            if len(values) > 1:
                raise FdivError(f"{name}: the runs of {task} mix {key} = {', '.join(sorted(values))}; "
                                "compare runs of one setting (one results directory per setting)")
    return tasks


def compare_final_returns(runs: str | Path | Iterable[str | Path], *, a: str = "rkl", b: str = "js",
                          fraction: float = 0.1, level: float = 0.95, n_boot: int = 10_000,
                          seed: int = 0) -> list[dict[str, Any]]:
    """Per task: the final returns of ``a`` and ``b`` per seed and a bootstrap interval of ``mean a - mean b``.

    ``runs`` is a results directory (every run below it) or a list of run
    directories.  ``reading`` is ``better`` (interval above 0), ``worse``
    (below), ``similar`` (contains 0), or ``undecided`` where either side has
    fewer than two seeds with a finite final return: no verdict from one seed.
    ``paper`` is section 6.2's statement for the task (``None`` for tasks it
    did not run), ``agrees`` whether the reading matches it (``None`` when
    either is missing).  ``steps`` is the least last logged step over the
    task's runs, ``budget_fraction`` that over :data:`REFERENCE_BUDGET`
    (the paper states no budget: :data:`PAPER_BUDGET` is ``None``).
    ``welch_interval``, ``welch_reading`` and ``welch_agrees`` are the same
    from Welch's t interval (:func:`welch_interval`).
    The same ``seed`` gives the same intervals.
    """
    _check_stats(level, n_boot)
    tasks = _finals(runs, fraction)
    out = []
    for task in sorted(tasks):
        by_div = tasks[task]
        cfgs = [c for rows in by_div.values() for *_, c in rows]
        finals = {k: sorted((s, f) for s, f, *_ in by_div.get(k, [])) for k in (a, b)}
        xa = np.array([f for _, f in finals[a] if math.isfinite(f)])
        xb = np.array([f for _, f in finals[b] if math.isfinite(f)])
        paper = PAPER_MUJOCO.get(_task_key(task))
        entry: dict[str, Any] = {
            "task": task, "paper": paper,
            "seeds": {k: [s for s, _ in finals[k]] for k in (a, b)},
            "final": {k: [f for _, f in finals[k]] for k in (a, b)},
            "mean": {k: (float(x.mean()) if len(x) else math.nan) for k, x in ((a, xa), (b, xb))},
            "difference": float(xa.mean() - xb.mean()) if len(xa) and len(xb) else math.nan,
            "interval": [math.nan, math.nan], "level": float(level),
            "steps": int(min(st for rows in by_div.values() for _, _, st, _ in rows)),
            "alpha": cfgs[0].get("alpha"), "imitation_scale": cfgs[0].get("imitation_scale", "raw"),
        }
        entry["budget_fraction"] = entry["steps"] / REFERENCE_BUDGET
        entry.update(_intervals(xa, xb, level, n_boot, _rng(seed, task), ("better", "worse", "similar")))
        entry["agrees"] = None if paper is None or entry["reading"] == "undecided" else entry["reading"] == paper
        entry["welch_agrees"] = (None if paper is None or entry["welch_reading"] == "undecided"
                                 else entry["welch_reading"] == paper)
        out.append(entry)
    return out


def mujoco_verdict(runs: str | Path | Iterable[str | Path], **kw: Any) -> dict[str, Any]:
    """The paper's MuJoCo statement checked task by task (:func:`compare_final_returns`), one verdict.

    ``holds``: every one of the paper's six tasks decided and agreeing;
    ``partly``: some decided tasks agree (the others differ or are missing);
    ``does not hold``: every decided task differs; ``undecided``: no task of
    the paper's decided (one seed, or one divergence only); ``not run``: no runs.
    ``measured`` is one line per task; ``budget_fraction`` the least over tasks.
    The verdict is the bootstrap's (the issue's rule); ``welch`` holds the same verdict from Welch's t
    intervals (:func:`welch_interval`), which are wider with three seeds a side: where the two differ,
    the reading depends on the interval.
    """
    rows = [r for r in compare_final_returns(runs, **kw) if r["paper"] is not None]

    def judge(key: str) -> tuple[str, list[str], list[str]]:
        decided = [r for r in rows if r[key] is not None]
        agree = [r["task"] for r in decided if r[key]]
        differ = [r["task"] for r in decided if not r[key]]
        if not rows:
            return "not run", agree, differ
        if not decided:
            return "undecided", agree, differ
        if not agree:
            return "does not hold", agree, differ
        return ("holds" if len(agree) == len(PAPER_MUJOCO) else "partly"), agree, differ

    verdict, agree, differ = judge("agrees")
    welch_verdict, welch_agree, welch_differ = judge("welch_agrees")

    def fmt(x: float) -> str:
        return "nan" if not math.isfinite(x) else f"{x:+.1f}"

    parts = []
    for r in rows:
        n = min(len(r["seeds"][k]) for k in r["seeds"])
        parts.append(f"{r['task']} ({r['steps']:,} steps, {n} seed{'s' * (n != 1)}): RKL - JS {fmt(r['difference'])}"
                     f"{_readings_text(r, fmt)} (paper: {r['paper']})")
    return {"verdict": verdict, "tasks": rows, "holds_on": agree, "differs_on": differ,
            "welch": {"verdict": welch_verdict, "holds_on": welch_agree, "differs_on": welch_differ},
            "undecided_on": [r["task"] for r in rows if r["agrees"] is None],
            "missing": sorted(set(PAPER_MUJOCO) - {_task_key(r["task"]) for r in rows}),
            "budget": min((r["steps"] for r in rows), default=0),
            "budget_fraction": min((r["budget_fraction"] for r in rows), default=0.0),
            "reference_budget": REFERENCE_BUDGET, "paper_budget": PAPER_BUDGET,
            "measured": "; ".join(parts) if parts else "no logged runs of the paper's tasks"}


def expert_references(runs: Iterable[str | Path]) -> dict[str, tuple[float, float]]:
    """``{task: (expert return, random return)}`` from the ``expert/expert.json`` beside each run (a sweep's
    layout, ``OUT/<task>/expert/``); tasks without one are left out."""
    out: dict[str, tuple[float, float]] = {}
    for run in runs:
        task = load_config(run)["env"]
        doc = _expert_summary([Path(run).parent.parent], Path(run).parent.name)
        if task not in out and doc is not None and all(
                isinstance(doc.get(k), (int, float)) and not isinstance(doc.get(k), bool)
                for k in ("expert_return", "random_return")):
            out[task] = (float(doc["expert_return"]), float(doc["random_return"]))
    return out


def _expert_summary(roots: Iterable[str | Path | Iterable[str | Path]], task: str) -> dict[str, Any] | None:
    """``<root>/<task>/expert/expert.json`` of the first results directory that has one."""
    for root in roots:
        if isinstance(root, (str, Path)):
            p = Path(root) / task / "expert" / "expert.json"
            if p.is_file():
                try:
                    doc = json.loads(p.read_text())
                except (OSError, ValueError) as e:
                    raise FdivError(f"expert: cannot read {str(p)!r}: {e}"[:300]) from None
                if isinstance(doc, dict):
                    return doc
    return None


def alpha_ablation(ablation: str | Path | Iterable[str | Path], baseline: str | Path | Iterable[str | Path], *,
                   fraction: float = 0.1, level: float = 0.95, n_boot: int = 10_000, seed: int = 0) -> dict[str, Any]:
    """Section 6.2's ablation: without the true reward the learner "gets stuck" at saddle points, with
    ``alpha = 0.2`` it converges.

    Per task and divergence present in both, the final returns (:func:`final_return`) of the ``ablation``
    runs (the smaller alpha, 0 for the paper's) and the ``baseline`` runs (the larger, 0.2), and a
    percentile bootstrap interval (seeds resampled within each side) of mean baseline - mean ablation.
    ``reading``: ``stuck`` where the interval lies above 0 (the ablation ends lower, as the paper says),
    ``higher`` below 0, ``similar`` where it contains 0, ``undecided`` with fewer than two seeds on
    either side.  ``score`` is a mean final return as (R - random) / (expert - random), from the task's
    ``<results>/<task>/expert/expert.json`` where either directory has one (else ``None``).

    Each row also carries ``welch_interval`` / ``welch_reading`` (:func:`welch_interval`), and ``welch``
    the verdict from them.

    Returns ``{"verdict", "rows", "stuck_on", "welch", "measured", "budget"}``: ``holds`` where every decided pair reads
    ``stuck``, ``partly`` where some do, ``does not hold`` where none does, ``undecided`` where no pair
    is decided, ``not run`` where the two share no (task, divergence).

    Raises:
        FdivError: the ablation's alpha is not below the baseline's, or the two differ in another
            setting (imitation scale, shift), or either mixes settings on one task.
    """
    _check_stats(level, n_boot)
    low, high = _finals(ablation, fraction, "ablation"), _finals(baseline, fraction, "baseline")
    rows: list[dict[str, Any]] = []
    for task in sorted(set(low) & set(high)):
        cl = next(c for r in low[task].values() for *_, c in r)
        ch = next(c for r in high[task].values() for *_, c in r)
        for name, c in (("ablation", cl), ("baseline", ch)):
            x = c.get("alpha")
            if isinstance(x, bool) or not isinstance(x, (int, float)) or not math.isfinite(x):
                raise FdivError(f"{name}: alpha: {task}'s runs must log a number, got {x!r}")
        a_lo, a_hi = float(cl["alpha"]), float(ch["alpha"])
        if not a_lo < a_hi:
            raise FdivError(f"ablation: the ablation's alpha ({a_lo:g}) must be below the baseline's ({a_hi:g}) "
                            f"on {task}")
        for key in ("imitation_scale", "shift"):
            if cl.get(key, RESUME_KEYS[key]) != ch.get(key, RESUME_KEYS[key]):
                raise FdivError(f"ablation: {task}'s runs differ in {key} ({cl.get(key)!r} vs {ch.get(key)!r}) "
                                "as well as alpha; an ablation changes alpha only")
        expert = _expert_summary([ablation, baseline], task)
        for div in sorted(set(low[task]) & set(high[task])):
            side = {}
            for name, tab in (("ablation", low), ("baseline", high)):
                got = sorted((s, f) for s, f, *_ in tab[task][div])
                side[name] = (got, np.array([f for _, f in got if math.isfinite(f)]))
            xl, xh = side["ablation"][1], side["baseline"][1]
            mean = {k: (float(x.mean()) if len(x) else math.nan) for k, x in (("ablation", xl), ("baseline", xh))}
            row: dict[str, Any] = {
                "task": task, "divergence": div, "alpha": {"ablation": a_lo, "baseline": a_hi},
                "seeds": {k: [s for s, _ in v[0]] for k, v in side.items()},
                "final": {k: [f for _, f in v[0]] for k, v in side.items()}, "mean": mean,
                "difference": mean["baseline"] - mean["ablation"], "interval": [math.nan, math.nan],
                "level": float(level),
                "steps": int(min(st for tab in (low, high) for _, _, st, _ in tab[task][div])),
                "score": None, "expert_return": None, "random_return": None,
            }
            if expert is not None and all(isinstance(expert.get(k), (int, float)) for k in
                                          ("expert_return", "random_return")):
                e, r = float(expert["expert_return"]), float(expert["random_return"])
                row["expert_return"], row["random_return"] = e, r
                if e != r:
                    row["score"] = {k: (m - r) / (e - r) for k, m in mean.items()}
            row.update(_intervals(xh, xl, level, n_boot, _rng(seed, task, div), ("stuck", "higher", "similar")))
            rows.append(row)
    def judge(key: str) -> tuple[str, list[dict[str, Any]]]:
        decided = [r for r in rows if r[key] != "undecided"]
        stuck = [r for r in decided if r[key] == "stuck"]
        if not rows:
            return "not run", stuck
        if not decided:
            return "undecided", stuck
        if len(stuck) == len(decided):
            return "holds", stuck
        return ("partly" if stuck else "does not hold"), stuck

    verdict, stuck = judge("reading")
    welch_verdict, welch_stuck = judge("welch_reading")

    def fmt(x: float) -> str:
        return "nan" if not math.isfinite(x) else f"{x:+.3g}"

    parts = []
    for r in rows:
        n = min(len(v) for v in r["seeds"].values())
        parts.append(f"{r['task']} {r['divergence']} ({r['steps']:,} steps, {n} seed{'s' * (n != 1)}): "
                     f"alpha {r['alpha']['baseline']:g} - alpha {r['alpha']['ablation']:g} "
                     f"{fmt(r['difference'])}{_readings_text(r, fmt)}")
    return {"verdict": verdict, "rows": rows, "stuck_on": [f"{r['task']} {r['divergence']}" for r in stuck],
            "welch": {"verdict": welch_verdict, "stuck_on": [f"{r['task']} {r['divergence']}" for r in welch_stuck]},
            "budget": min((r["steps"] for r in rows), default=0),
            "measured": "; ".join(parts) if parts else "no (task, divergence) logged in both"}
