"""Logged MuJoCo runs (``progress.csv`` + ``config.json`` per run): reading, grouping and intervals, no torch needed.

:func:`interval_curves` gives the learning curves as a mean over seeds with a
95% Student-t interval; :func:`final_returns_by_task` groups a results
directory's final returns by task and divergence, and
:func:`difference_intervals` gives the bootstrap and Welch intervals of a
difference of means.  The paper's verdicts built on these live in
:mod:`tabular_fdiv.paper.mujoco` (this module never imports the paper).
"""

from __future__ import annotations

import csv
import json
import math
from pathlib import Path
from typing import Any, Iterable

import numpy as np

from tabular_fdiv.errors import FdivError

__all__ = ["PROGRESS", "COLUMNS", "EXTRA_COLUMNS", "load_curves", "load_config", "find_runs", "group_curves",
           "interval_curves", "final_return", "IMITATION_SCALES", "DEFAULT_IMITATION_SCALE", "REWARD_TIMINGS",
           "DEFAULT_REWARD_TIMING", "RESUME_KEYS", "config_mismatch", "welch_interval", "bootstrap_difference",
           "difference_intervals", "readings_text", "reading_of", "row_rng", "run_dirs", "check_stats",
           "final_returns_by_task", "SAME_SETTINGS", "task_key", "expert_references", "expert_summary",
           "EXPERT_PROGRESS", "EXPERT_COLUMNS", "EXPERT_CHECKPOINT", "EXPERT_CONFIG", "EXPERT_RESUME_KEYS"]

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

#: How the imitation term is scaled before mixing (see :mod:`tabular_fdiv.mujoco.training`): ``raw`` is the paper's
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


def task_key(task: str) -> str:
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


def row_rng(seed: int, *keys: str) -> np.random.Generator:
    """A generator per row, from the seed and the row's names: a row's interval does not depend on which
    other rows are there."""
    import zlib

    return np.random.default_rng([int(seed), *(zlib.crc32(k.encode()) for k in keys)])


def bootstrap_difference(a: np.ndarray, b: np.ndarray, level: float, n_boot: int,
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


def reading_of(lo: float, hi: float, above: str, below: str, inside: str) -> str:
    return above if lo > 0 else (below if hi < 0 else inside)


def difference_intervals(a: np.ndarray, b: np.ndarray, level: float, n_boot: int, rng: np.random.Generator,
               words: tuple[str, str, str]) -> dict[str, Any]:
    """The bootstrap and Welch intervals of ``mean(a) - mean(b)`` and their readings (``words``: above 0,
    below 0, containing 0); ``undecided`` with fewer than two values on either side."""
    if len(a) < 2 or len(b) < 2:
        return {"interval": [math.nan, math.nan], "reading": "undecided",
                "welch_interval": [math.nan, math.nan], "welch_reading": "undecided"}
    lo, hi = bootstrap_difference(a, b, float(level), int(n_boot), rng)
    wl, wh = welch_interval(a, b, float(level))
    return {"interval": [lo, hi], "reading": reading_of(lo, hi, *words),
            "welch_interval": [wl, wh], "welch_reading": reading_of(wl, wh, *words)}


def readings_text(r: dict[str, Any], fmt: Any) -> str:
    """`` [lo, hi] reading; Welch t [lo, hi] reading`` of a row (:func:`difference_intervals`), for ``measured`` lines."""
    lo, hi = r["interval"]
    ci = f" [{fmt(lo)}, {fmt(hi)}]" if r["reading"] != "undecided" else ""
    wl, wh = r["welch_interval"]
    welch = f"; Welch t [{fmt(wl)}, {fmt(wh)}] {r['welch_reading']}" if r["welch_reading"] != "undecided" else ""
    return f"{ci} {r['reading']}{welch}"


#: Settings that must agree between the runs compared on one task.
SAME_SETTINGS = ("alpha", "imitation_scale", "shift")


def run_dirs(runs: str | Path | Iterable[str | Path], name: str = "runs") -> list[Path]:
    """A results directory (every run below it) or a list of run directories, as run directories."""
    if isinstance(runs, (str, Path)):
        root = Path(runs)
        if not root.is_dir():
            raise FdivError(f"{name}: {str(root)!r} is not a directory")
        return find_runs(root)
    return [Path(r) for r in runs]


def check_stats(level: float, n_boot: int) -> None:
    if not 0.0 < float(level) < 1.0:
        raise FdivError(f"level: must lie in (0, 1), got {level!r}")
    if isinstance(n_boot, bool) or not isinstance(n_boot, int) or n_boot < 100:
        raise FdivError(f"n_boot: must be an integer >= 100, got {n_boot!r}")


def final_returns_by_task(runs: str | Path | Iterable[str | Path], fraction: float,
            name: str = "runs") -> dict[str, dict[str, list[tuple[int, float, float, dict]]]]:
    """``{task: {divergence: [(seed, final return, last logged step, config), ...]}}``; the runs of one task
    must share :data:`SAME_SETTINGS` (one results directory per setting)."""
    tasks: dict[str, dict[str, list[tuple[int, float, float, dict]]]] = {}
    for run in run_dirs(runs, name):
        cfg = load_config(run)
        steps = float(load_curves(run)["steps"][-1])
        tasks.setdefault(cfg["env"], {}).setdefault(cfg["divergence"], []).append(
            (int(cfg.get("seed", 0)), final_return(run, fraction), steps, cfg))
    for task, by_div in tasks.items():
        cfgs = [c for rows in by_div.values() for *_, c in rows]
        for key in SAME_SETTINGS:
            values = {json.dumps(c.get(key, RESUME_KEYS.get(key))) for c in cfgs}
            if len(values) > 1:
                raise FdivError(f"{name}: the runs of {task} mix {key} = {', '.join(sorted(values))}; "
                                "compare runs of one setting (one results directory per setting)")
    return tasks


def expert_references(runs: Iterable[str | Path]) -> dict[str, tuple[float, float]]:
    """``{task: (expert return, random return)}`` from the ``expert/expert.json`` beside each run (a sweep's
    layout, ``OUT/<task>/expert/``); tasks without one are left out."""
    out: dict[str, tuple[float, float]] = {}
    for run in runs:
        task = load_config(run)["env"]
        doc = expert_summary([Path(run).parent.parent], Path(run).parent.name)
        if task not in out and doc is not None and all(
                isinstance(doc.get(k), (int, float)) and not isinstance(doc.get(k), bool)
                for k in ("expert_return", "random_return")):
            out[task] = (float(doc["expert_return"]), float(doc["random_return"]))
    return out


def expert_summary(roots: Iterable[str | Path | Iterable[str | Path]], task: str) -> dict[str, Any] | None:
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
