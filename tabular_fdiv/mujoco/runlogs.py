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
import os
from pathlib import Path
from typing import Any, Iterable

import numpy as np

from tabular_fdiv import inputs
from tabular_fdiv.errors import FdivError
from tabular_fdiv.margins import Margin, compare_interval
from tabular_fdiv.mujoco.runconfig import (CONFIG_MAX_BYTES, IMITATION_SCALES, MUJOCO_TASKS, MUJOCO_VERSIONS,
                                           REWARD_TIMINGS, check_folders, check_task, load_config)

__all__ = ["PROGRESS", "COLUMNS", "EXTRA_COLUMNS", "load_curves", "load_config", "find_runs", "group_curves",
           "interval_curves", "final_return", "IMITATION_SCALES", "DEFAULT_IMITATION_SCALE", "REWARD_TIMINGS",
           "DEFAULT_REWARD_TIMING", "RESUME_KEYS", "config_mismatch", "welch_interval", "bootstrap_difference",
           "difference_intervals", "readings_text", "reading_of", "row_rng", "run_dirs", "check_stats",
           "final_returns_by_task", "SAME_SETTINGS", "task_key", "expert_references", "expert_summary",
           "EXPERT_PROGRESS", "EXPERT_COLUMNS", "EXPERT_CHECKPOINT", "EXPERT_CONFIG", "EXPERT_RESUME_KEYS",
           "MUJOCO_TASKS", "MUJOCO_VERSIONS", "check_task", "RUN_FILES", "EXPERT_FILES", "run_dir_state",
           "CONVERGENCE_SLOPE_FRACTION", "CONVERGENCE_TAIL", "GAIN_SHARE", "slope_interval", "convergence",
           "steps_to_gain", "mean_interval", "WEIGHTS", "WEIGHT_STATS", "WEIGHT_COLUMNS", "load_weights",
           "weighting_ratio", "weighting_phases", "DEFAULT_ALPHA", "check_reported",
           "EXPERT_ALGOS", "EXPERT_EVAL", "EXPERT_EVAL_COLUMNS", "REFERENCE_SOURCE", "EXPERT_REFERENCES",
           "EXPERT_STOP_FRACTION", "PLATEAU_EVALS", "PLATEAU_GAIN", "expert_stop", "LOG_MAX_BYTES",
           "CONFIG_MAX_BYTES", "read_log_text", "check_folders", "RESULT_MARGIN_SHARE",
           "CROSSES_MARGIN", "is_decided"]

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
EXPERT_RESUME_KEYS: dict[str, Any] = {"env": None, "seed": None, "algo": "ppo"}
#: The algorithms ``fdiv mujoco expert --algo`` trains (stable-baselines3's).
EXPERT_ALGOS = ("ppo", "sac")
#: A stable-baselines3 expert's evaluations (deterministic episodes every ``eval_every`` steps).
EXPERT_EVAL = "expert-eval.csv"
EXPERT_EVAL_COLUMNS = ("steps", "eval_return", "eval_return_std", "score", "elapsed_s")
#: Public reference returns per task: tianshou's MuJoCo benchmark, SAC column (thu-ml/tianshou,
#: examples/mujoco/README.md at commit 0a0177a1b7f9f0ecd2c458f9ba5ebd79ec45f99e: "max average return over
#: 10 trials (different seeds)" within the first 1M steps, gym 0.17.3 / mujoco 2.0: the -v3 tasks, Reacher
#: and the pendulums -v2; our tasks are -v5, whose dynamics differ slightly).  Tasks without a row there
#: (Pusher, HumanoidStandup) have no reference.
REFERENCE_SOURCE = ("tianshou MuJoCo benchmark, SAC (github.com/thu-ml/tianshou examples/mujoco/README.md, "
                    "commit 0a0177a; max average return in 1M steps over 10 seeds; gym -v3 tasks, Reacher -v2)")
EXPERT_REFERENCES: dict[str, float] = {"Ant": 5850.2, "HalfCheetah": 12138.8, "Hopper": 3542.2,
                                       "Walker2d": 5007.0, "Swimmer": 44.4, "Humanoid": 5488.5, "Reacher": -2.6,
                                       "InvertedPendulum": 1000.0, "InvertedDoublePendulum": 9359.5}
#: The expert stops once its deterministic evaluation return reaches this share of the way from a random
#: policy to the reference, (R - random) / (reference - random) >= 0.8 (the issue's 80%) ...
EXPERT_STOP_FRACTION = 0.8
#: ... or on a plateau: this many evaluations in a row without the best return improving by more than
#: :data:`PLATEAU_GAIN` of (reference - random) (of (best - random) without a reference) ...
PLATEAU_EVALS = 5
PLATEAU_GAIN = 0.02
#: ... or at its step budget.  ``expert.json`` says which (``stopped``).

#: The imitation term's scale and the reward timing (:data:`~tabular_fdiv.mujoco.runconfig.IMITATION_SCALES`,
#: :data:`~tabular_fdiv.mujoco.runconfig.REWARD_TIMINGS`) a run gets unless told otherwise.
DEFAULT_IMITATION_SCALE = "running"
DEFAULT_REWARD_TIMING = "rollout"
#: The share of the true reward in the generator's reward (section 6.2's alpha).
DEFAULT_ALPHA = 0.2
#: The settings a run is started with and must be resumed with (config.json); missing keys in older
#: logs read as these values (those runs predate the options).
RESUME_KEYS = {"env": None, "divergence": None, "alpha": None, "seed": None, "shift": True,
               "imitation_scale": "raw", "n_envs": 1, "reward_timing": "step"}

def load_curves(run: str | Path) -> dict[str, np.ndarray]:
    """One run's ``progress.csv`` as arrays by column, validated: steps finite, positive and strictly
    increasing; returns never infinite, and nan only before the first finished episode (leading rows)."""
    path = Path(run) / PROGRESS
    return _validate_curve(path, _read_csv(path, COLUMNS, EXTRA_COLUMNS))


#: The most bytes a run's logged CSV (``progress.csv``, ``weights.csv``) may hold (``config.json``:
#: :data:`~tabular_fdiv.mujoco.runconfig.CONFIG_MAX_BYTES`): a run of 3M steps logs a few MB; a larger file is
#: refused before it is read.
LOG_MAX_BYTES = 256 * 2 ** 20


def read_log_text(name: str, path: Path, max_bytes: int | None = None) -> str:
    """A run's logged file as text, through the one input layer (:func:`~tabular_fdiv.inputs.read_input`): a
    regular file of at most ``max_bytes`` (default :data:`LOG_MAX_BYTES`; a FIFO, a directory, a device behind
    a link refused unopened), UTF-8; errors read ``NAME: what is wrong (got PATH)``."""
    data = inputs.read_input(name, path, max_bytes=LOG_MAX_BYTES if max_bytes is None else max_bytes)
    try:
        return data.decode("utf-8")
    except UnicodeDecodeError:
        raise inputs.fail(name, "is not UTF-8 text", str(path)) from None


def _read_csv(path: Path, required: tuple[str, ...], optional: tuple[str, ...] = ()) -> dict[str, np.ndarray]:
    """A logged CSV's ``required`` columns (and those of ``optional`` it has) as float arrays."""
    import io

    try:
        rows = list(csv.DictReader(io.StringIO(read_log_text(f"runs: {path}", path), newline="")))
    except (UnicodeDecodeError, csv.Error) as e:
        raise FdivError(f"runs: malformed {path}: {type(e).__name__}") from None
    if not rows:
        raise FdivError(f"runs: {path} has no logged rows")
    try:
        cols = required + tuple(c for c in optional if c in rows[0])
        return {c: np.array([float(r[c]) for r in rows]) for c in cols}
    except (KeyError, ValueError, TypeError, OverflowError) as e:
        raise FdivError(f"runs: malformed {path}: {e}"[:300]) from None


def _validate_curve(path: Path, c: dict[str, np.ndarray]) -> dict[str, np.ndarray]:
    steps, ret = c["steps"], c["mean_true_return"]
    bad = np.flatnonzero(~np.isfinite(steps) | (steps <= 0))
    if len(bad):
        raise FdivError(f"runs: {path}: steps must be finite and positive (got {steps[bad[0]]!r} in row {bad[0] + 1})")
    down = np.flatnonzero(np.diff(steps) <= 0)
    if len(down):
        i = int(down[0]) + 1
        raise FdivError(f"runs: {path}: steps must increase from row to row (got {steps[i - 1]:g} then "
                        f"{steps[i]:g} in row {i + 1})")
    inf = np.flatnonzero(np.isinf(ret))
    if len(inf):
        raise FdivError(f"runs: {path}: mean_true_return must be finite (got {ret[inf[0]]!r} in row {inf[0] + 1})")
    fin = np.flatnonzero(np.isfinite(ret))
    if len(fin):
        gap = np.flatnonzero(np.isnan(ret[fin[0]:]))
        if len(gap):
            raise FdivError(f"runs: {path}: mean_true_return is nan after a finished episode "
                            f"(got nan in row {int(fin[0] + gap[0]) + 1})")
    return c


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


def _curves_by_task(runs: Iterable[str | Path]) -> dict[str, dict[str, list[dict[str, np.ndarray]]]]:
    """``{task: {divergence: [each run's curves, in order]}}``."""
    groups: dict[str, dict[str, list[dict[str, np.ndarray]]]] = {}
    for run in runs:
        cfg = load_config(run)
        groups.setdefault(cfg["env"], {}).setdefault(cfg["divergence"], []).append(load_curves(run))
    return groups


def group_curves(runs: list[str | Path]) -> dict[str, dict[str, tuple[np.ndarray, np.ndarray, np.ndarray]]]:
    """``{task: {divergence: (steps, mean return over seeds, std over seeds)}}`` on the first run's steps."""
    groups = _curves_by_task(runs)
    out: dict[str, dict[str, tuple[np.ndarray, np.ndarray, np.ndarray]]] = {}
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
    groups = _curves_by_task(runs)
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


#: The readings' margin (compare's better / worse, the ablation's stuck / higher): a difference of mean final
#: returns within this share of the task's |expert - random| is a tie (margin 0 without references).  The same
#: 5% as :data:`CONVERGENCE_SLOPE_FRACTION` (a run still moving by 5% of the range per 100k steps counts as
#: converged: a gap that size between converged sides is within what that rule leaves open); not tuned.
RESULT_MARGIN_SHARE = 0.05


#: The reading of an interval that reaches across an edge of the margin: neither beyond it nor inside it.
CROSSES_MARGIN = "undecided (crosses the margin)"


def reading_of(lo: float, hi: float, above: str, below: str, inside: str, margin: Margin | None = None) -> str:
    """``above`` where ``[lo, hi]`` lies above ``+margin`` (its ``abs``; ``None``: 0), ``below`` where it lies
    below ``-margin``, ``inside`` where it lies within ``[-margin, +margin]`` (a tie, shown: the difference is
    within the margin at the interval's level, two one-sided tests), else :data:`CROSSES_MARGIN`: the
    interval reaches across an edge of the margin, so the data tell neither a difference nor a tie.  With no
    margin (0) ``inside`` needs an interval of width 0: without a scale no tie is ever shown."""
    m = 0.0 if margin is None else margin.abs
    if compare_interval((lo, hi), m).order == "greater":
        return above
    if compare_interval((lo, hi), -m).order == "less":
        return below
    return inside if -m <= lo and hi <= m else CROSSES_MARGIN


def is_decided(reading: str) -> bool:
    """Whether a reading decides anything: every ``undecided ...`` reading (too few seeds, not converged, an
    interval across the margin's edge) does not."""
    return not str(reading).startswith("undecided")


def difference_intervals(a: np.ndarray, b: np.ndarray, level: float, n_boot: int, rng: np.random.Generator,
                         words: tuple[str, str, str], margin: Margin | None = None) -> dict[str, Any]:
    """The bootstrap and Welch intervals of ``mean(a) - mean(b)`` and their readings against ``margin``
    (:func:`reading_of`; ``words``: above ``+margin``, below ``-margin``, within: a tie); ``undecided`` with
    fewer than two values on either side.  ``margin`` and ``margin_why`` say the margin used (``None``: 0,
    "no expert reference: margin 0")."""
    margin = Margin(0.0, 0.0, "no expert reference: margin 0") if margin is None else margin
    out: dict[str, Any] = {"margin": margin.abs, "margin_why": margin.why}
    if len(a) < 2 or len(b) < 2:
        return {"interval": [math.nan, math.nan], "reading": "undecided",
                "welch_interval": [math.nan, math.nan], "welch_reading": "undecided", **out}
    lo, hi = bootstrap_difference(a, b, float(level), int(n_boot), rng)
    wl, wh = welch_interval(a, b, float(level))
    return {"interval": [lo, hi], "reading": reading_of(lo, hi, *words, margin=margin),
            "welch_interval": [wl, wh], "welch_reading": reading_of(wl, wh, *words, margin=margin), **out}


def readings_text(r: dict[str, Any], fmt: Any) -> str:
    """``, margin ±m: [lo, hi] reading; Welch t [lo, hi] reading`` of a row (:func:`difference_intervals`), for
    ``measured`` lines."""
    lo, hi = r["interval"]
    ci = f" [{fmt(lo)}, {fmt(hi)}]" if math.isfinite(lo) else ""
    wl, wh = r["welch_interval"]
    welch = f"; Welch t [{fmt(wl)}, {fmt(wh)}] {r['welch_reading']}" if math.isfinite(wl) else ""
    m = r.get("margin") if ci else None
    margin = "" if m is None else ", margin 0 (no expert reference):" if m == 0 else f", margin ±{m:.3g}:"
    return f"{margin}{ci} {r['reading']}{welch}"


#: Settings that must agree between the runs compared on one task.
SAME_SETTINGS = ("alpha", "imitation_scale", "shift")


def run_dirs(runs: str | Path | Iterable[str | Path], name: str = "runs") -> list[Path]:
    """A results directory (every run below it) or a list of run directories, as run directories, each one
    reportable (:func:`check_reported`): what every report reads its runs through."""
    if isinstance(runs, (str, Path)):
        root = Path(runs)
        if not root.is_dir():
            raise FdivError(f"{name}: not a directory (got {str(root)!r})")
        found = find_runs(root)
        if not found:
            raise FdivError(f"{name}: no logged runs (folders with config.json and progress.csv) under it "
                            f"(got {str(root)!r})")
    else:
        found = [Path(r) for r in runs]
    for run in found:
        check_reported(run)
    return found


def check_reported(run: str | Path) -> dict[str, np.ndarray]:
    """A run's curves (:func:`load_curves`, after its config: :func:`load_config`), refused where no row
    holds a finite return: a log of nan only (no episode ever finished) has nothing to report.  A nan row
    before the first finished episode is the log's rule and stays.  The config must agree with the run's
    folders (:func:`check_folders`)."""
    check_folders(run, load_config(run))
    c = load_curves(run)
    if not np.isfinite(c["mean_true_return"]).any():
        raise FdivError(f"runs: {Path(run) / PROGRESS}: mean_true_return has no finite value in its "
                        f"{len(c['steps'])} rows (no finished episode logged); a run is reported once one has")
    return c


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
            if os.path.lexists(p):  # a FIFO or a link to a device is refused in the read, not skipped
                try:
                    doc = inputs.json_text(read_log_text(f"expert: {p}", p, CONFIG_MAX_BYTES), f"expert: {p}")
                except (OSError, ValueError) as e:
                    raise FdivError(f"expert: cannot read {str(p)!r}: {e}"[:300]) from None
                if isinstance(doc, dict):
                    return doc
    return None


# ------------------------------------------------------------------ run directories: resume, refuse or replace
#: The files a VIM run writes in its directory (``--force`` removes these, and only these).
RUN_FILES = ("config.json", PROGRESS, "weights.csv", "convergence.json", "checkpoint.zip", "discriminator.pt",
             "checkpoint.tmp.zip", "discriminator.tmp.pt", "config.json.tmp", "progress.csv.tmp", "weights.csv.tmp")
RUN_CHECKPOINTS = ("checkpoint.zip", "discriminator.pt")
#: The files an expert writes in its directory.
EXPERT_FILES = (EXPERT_CONFIG, EXPERT_PROGRESS, EXPERT_CHECKPOINT, "expert.json", "expert.zip", "demos.npz",
                "expert-eval.csv", "expert-config.json.tmp", "expert.json.tmp", "expert-checkpoint.tmp.zip")


def _logged_steps(path: Path) -> int:
    """The last logged step of a CSV log whose first column is ``steps`` (0 for a header only)."""
    import io

    try:
        rows = [r for r in csv.reader(io.StringIO(read_log_text(f"out: {path}", path), newline=""))][1:]
        return int(float(rows[-1][0])) if rows and rows[-1] else 0
    except (OSError, ValueError, UnicodeDecodeError, IndexError, csv.Error, OverflowError) as e:
        if isinstance(e, FdivError):
            raise
        raise FdivError(f"out: cannot read {path}: {type(e).__name__}") from None


def _clear(out: Path, names: tuple[str, ...]) -> None:
    for n in names:
        (out / n).unlink(missing_ok=True)


def run_dir_state(out: str | Path, config: dict[str, Any], *, timesteps: int, force: bool = False,
                  expert: bool = False) -> tuple[str, int]:
    """What a ``train`` (or, with ``expert=True``, an ``expert``) call may do with ``out``, before any work:
    ``("new", 0)``, ``("resume", logged steps)`` (same settings, checkpoint there) or ``("done", logged
    steps)`` (same settings, budget reached: nothing to train).

    Refused (:class:`FdivError`) unless ``force``: ``out`` is an existing file; a directory that holds a
    run (or expert) started with other settings (:func:`config_mismatch` on :data:`RESUME_KEYS` or
    :data:`EXPERT_RESUME_KEYS`), finished runs without a checkpoint included; a logged run short of
    ``timesteps`` without a checkpoint to continue from (it would be started over); a non-empty directory
    that is not a run.  With ``force`` the run's own files (:data:`RUN_FILES` / :data:`EXPERT_FILES`) are
    removed (an existing file at ``out`` too) and the state is ``new``.
    """
    out = Path(out)
    names = EXPERT_FILES if expert else RUN_FILES
    kind = "an expert" if expert else "a run"
    if out.exists() and not out.is_dir():
        if not force:
            raise FdivError(f"out: an existing file, not a run directory; --force replaces it (got {str(out)!r})")
        out.unlink()
        return "new", 0
    if not out.is_dir():
        return "new", 0
    cfg_path = out / (EXPERT_CONFIG if expert else "config.json")
    log = out / (EXPERT_PROGRESS if expert else PROGRESS)
    if not cfg_path.is_file():
        if any(out.iterdir()) and not force:
            raise FdivError(f"out: a non-empty directory that holds no {kind.split()[1]}'s {cfg_path.name}; "
                            f"--force writes into it (got {str(out)!r})")
        if force:
            _clear(out, names)
        return "new", 0
    try:
        old = inputs.json_text(read_log_text(f"out: {cfg_path}", cfg_path, CONFIG_MAX_BYTES), f"out: {cfg_path}")
    except (OSError, ValueError, UnicodeDecodeError, RecursionError) as e:
        if not force:
            if isinstance(e, FdivError):  # a key given twice: its own message
                raise
            raise FdivError(f"out: cannot read {cfg_path}: {type(e).__name__}; --force replaces the run") from None
        old = None
    if not isinstance(old, dict):  # JSON null, a list, a number: not a config (None also after --force)
        if not force:
            raise FdivError(f"out: {cfg_path} is not {kind}'s config; --force replaces it")
        old = None
    if old is not None and not expert:
        load_config(out)  # its types (a "seed": "zero" is refused here)
    bad = None if old is None else config_mismatch(old, config, EXPERT_RESUME_KEYS if expert else RESUME_KEYS)
    if old is None or bad is not None:
        if not force and bad is not None:  # (old is None only after --force)
            raise FdivError(f"out: {str(out)!r} holds {kind} started with {bad[0]}={bad[1]!r}, not {bad[2]!r}; "
                            "use another directory, or --force to replace it")
        _clear(out, names)
        return "new", 0
    if expert and (out / "expert.json").is_file() and (out / "demos.npz").is_file():
        return "done", _logged_steps(log) if os.path.lexists(log) else 0
    steps = _logged_steps(log) if os.path.lexists(log) else 0  # a FIFO or a link to a device: refused there
    ckpts = (EXPERT_CHECKPOINT,) if expert else RUN_CHECKPOINTS
    has_ckpt = all((out / c).is_file() for c in ckpts)
    if steps >= int(timesteps) and not expert:  # nothing to train: only the budget it was run with is done
        budget = old.get("timesteps")  # with a checkpoint a larger budget resumes (the log may run ahead of it)
        if budget is not None and (budget > int(timesteps) if has_ckpt else budget != int(timesteps)):
            if not force:
                raise FdivError(f"out: {str(out)!r} holds a run of timesteps={budget} logged to {steps:,} steps, "
                                f"not timesteps={int(timesteps)}; use another directory, or --force to replace it")
            _clear(out, names)
            return "new", 0
        return ("resume" if has_ckpt else "done"), steps
    if has_ckpt:
        return "resume", steps
    if steps > 0 and not force:
        raise FdivError(f"out: {str(out)!r} holds {kind} logged to {steps:,} steps without a checkpoint to "
                        f"continue from (below the {int(timesteps):,} asked); --force starts it over")
    _clear(out, names)
    return "new", 0


# ------------------------------------------------------------------ convergence and speed
#: A run has converged when the slope of its return over the last :data:`CONVERGENCE_TAIL` of its steps has a
#: 95% interval containing 0, or when that slope's magnitude is below this fraction of the task's
#: expert - random range per 100,000 steps (5%: at that rate a further 1M steps would add at most half the
#: range, and within the last 20% of a 500k run at most 1% of it).
CONVERGENCE_SLOPE_FRACTION = 0.05
#: The share of a run's last steps over which the slope is fitted.
CONVERGENCE_TAIL = 0.2
#: Steps to reach this share of the run's own final gain (final return - first logged return).
GAIN_SHARE = 0.9


def slope_interval(steps: np.ndarray, y: np.ndarray, level: float = 0.95) -> tuple[float, float, float, int]:
    """Least-squares slope of ``y`` against ``steps`` per 100,000 steps, its Student-t interval (n - 2
    degrees of freedom; nan with fewer than 3 points) and the number of points.  The logged returns are
    means over the last ten episodes, so neighbouring points are correlated: the interval is narrower than
    an independent-sample one would be (it errs towards "not converged")."""
    x = np.asarray(steps, dtype=float) / 1e5
    y = np.asarray(y, dtype=float)
    ok = np.isfinite(x) & np.isfinite(y)
    x, y = x[ok], y[ok]
    n = len(x)
    if n < 2 or np.ptp(x) == 0:
        return math.nan, math.nan, math.nan, n
    xc = x - x.mean()
    b = float((xc * (y - y.mean())).sum() / (xc ** 2).sum())
    if n < 3:
        return b, math.nan, math.nan, n
    resid = y - y.mean() - b * xc
    se = math.sqrt(float((resid ** 2).sum()) / (n - 2) / float((xc ** 2).sum()))
    half = _t_quantile(level, n - 2) * se
    return b, b - half, b + half, n


def convergence(run: str | Path, *, expert_return: float | None = None, random_return: float | None = None,
                tail: float = CONVERGENCE_TAIL, fraction: float = CONVERGENCE_SLOPE_FRACTION,
                level: float = 0.95, span: float | None = None) -> dict[str, Any]:
    """Whether a run has converged (the rule of :data:`CONVERGENCE_SLOPE_FRACTION`).

    ``slope_per_100k`` and ``interval`` over the points in the last ``tail`` of the run's steps;
    ``tolerance`` is ``fraction * |expert - random|`` per 100k steps (``span``, where given, stands for
    ``|expert - random|``: a reference known by its range only; ``None`` without either);
    ``converged`` is ``True`` when the interval contains 0 or ``|slope| <= tolerance``, ``False`` otherwise,
    ``None`` where fewer than three finite points lie in the tail; ``reason`` says which; ``expert_return``
    and ``random_return`` the references used (the sweep records them in ``convergence.json``).
    """
    if not 0.0 < float(tail) <= 1.0:
        raise FdivError(f"tail: must lie in (0, 1] (got {tail!r})")
    c = load_curves(run)
    last = float(c["steps"][-1])
    keep = c["steps"] >= (1.0 - float(tail)) * last
    b, lo, hi, n = slope_interval(c["steps"][keep], c["mean_true_return"][keep], level)
    tol = None
    if span is None and expert_return is not None and random_return is not None:
        span = abs(float(expert_return) - float(random_return))
    if span is not None and math.isfinite(span):
        tol = float(fraction) * abs(float(span))
    if not math.isfinite(lo):
        converged, reason = None, f"fewer than 3 finite points in the last {tail:.0%} of the steps"
    elif lo <= 0.0 <= hi:
        converged, reason = True, "slope interval contains 0"
    elif tol is not None and abs(b) <= tol:
        converged, reason = True, f"|slope| within {fraction:.0%} of expert - random per 100k steps"
    else:
        converged, reason = False, ("still rising" if lo > 0 else "still falling")
    return {"run": str(run), "steps": int(last), "slope_per_100k": b, "interval": [lo, hi], "points": n,
            "tolerance_per_100k": tol, "converged": converged, "reason": reason, "tail": float(tail),
            "fraction": float(fraction), "expert_return": expert_return, "random_return": random_return}


def steps_to_gain(run: str | Path, share: float = GAIN_SHARE, fraction: float = 0.1) -> dict[str, Any]:
    """Steps at which a run's logged return first reaches ``start + share * (final - start)``: ``start`` the
    first finite logged return, ``final`` :func:`final_return`; ``steps`` is ``None`` where the run gained
    nothing (final <= start)."""
    c = load_curves(run)
    y, st = c["mean_true_return"], c["steps"]
    ok = np.isfinite(y)
    final = final_return(run, fraction)
    if not ok.any() or not math.isfinite(final):
        return {"start": math.nan, "final": final, "steps": None}
    start = float(y[ok][0])
    if final <= start:
        return {"start": start, "final": final, "steps": None}
    target = start + float(share) * (final - start)
    hit = np.flatnonzero(ok & (np.where(ok, y, -np.inf) >= target))
    return {"start": start, "final": final, "target": target, "steps": int(st[hit[0]]) if len(hit) else None}


def mean_interval(x: Iterable[float], level: float = 0.95) -> tuple[float, float, float]:
    """Mean of the finite values and its Student-t interval (nan bounds with fewer than two)."""
    a = np.array([v for v in x if v is not None and math.isfinite(v)], dtype=float)
    if not len(a):
        return math.nan, math.nan, math.nan
    m = float(a.mean())
    if len(a) < 2:
        return m, math.nan, math.nan
    half = _t_quantile(level, len(a) - 1) * float(a.std(ddof=1)) / math.sqrt(len(a))
    return m, m - half, m + half


# ------------------------------------------------------------------ the discriminator's weighting (weights.csv)
WEIGHTS = "weights.csv"
#: One row per discriminator batch: the step, the rollout's update index, the batch index, the batch's
#: loss (the negated variational objective), the reward offset, and for each side (expert pairs, learner
#: pairs) the mean and 10/50/90% quantiles of g_f(V) and of the imitation reward f*(g_f(V)).
WEIGHT_STATS = ("mean", "q10", "q50", "q90")
WEIGHT_COLUMNS = ("steps", "update", "batch", "loss", "offset") + tuple(
    f"{side}_{q}_{s}" for side in ("expert", "learner") for q in ("g", "reward") for s in WEIGHT_STATS)


def load_weights(run: str | Path) -> dict[str, np.ndarray]:
    """A run's ``weights.csv`` (:data:`WEIGHT_COLUMNS`) as arrays, every value finite, steps not decreasing."""
    path = Path(run) / WEIGHTS
    c = _read_csv(path, WEIGHT_COLUMNS)
    for k, v in c.items():
        bad = np.flatnonzero(~np.isfinite(v))
        if len(bad):
            raise FdivError(f"runs: {path}: {k} must be finite (got {v[bad[0]]!r} in row {bad[0] + 1})")
    if len(c["steps"]) > 1 and (np.diff(c["steps"]) < 0).any():
        raise FdivError(f"runs: {path}: steps must not decrease from row to row")
    return c


def weighting_ratio(run: str | Path) -> tuple[np.ndarray, np.ndarray]:
    """``(steps, ratio)`` per discriminator batch: the mean shifted imitation reward on expert pairs over
    that on learner pairs, ``(mean f*(g_f(V_expert)) - offset) / (mean f*(g_f(V_learner)) - offset)``: how
    much more the expert's pairs are rewarded (weighted) than the learner's.  The shift makes both
    nonnegative; a batch whose learner mean is 0 gives nan."""
    w = load_weights(run)
    num = w["expert_reward_mean"] - w["offset"]
    den = w["learner_reward_mean"] - w["offset"]
    return w["steps"], np.divide(num, den, out=np.full(len(num), np.nan), where=den > 0)


def weighting_phases(run: str | Path, phases: int) -> np.ndarray:
    """The mean :func:`weighting_ratio` of a run in each of ``phases`` equal spans of its logged steps
    (nan for a span without a finite ratio)."""
    steps, ratio = weighting_ratio(run)
    if not len(steps):
        return np.full(phases, np.nan)
    edges = np.linspace(0.0, float(steps[-1]), phases + 1)
    out = np.full(phases, np.nan)
    for p in range(phases):
        sel = (steps > edges[p]) & (steps <= edges[p + 1]) & np.isfinite(ratio)
        if p == 0:
            sel |= (steps <= edges[1]) & np.isfinite(ratio)
        if sel.any():
            out[p] = float(ratio[sel].mean())
    return out


def expert_stop(evals: list[float], random_return: float, reference: float | None, *,
                fraction: float = EXPERT_STOP_FRACTION, plateau: int = PLATEAU_EVALS,
                gain: float = PLATEAU_GAIN) -> str | None:
    """Why an expert's training stops after these evaluation returns (in order): ``"reference"`` (the last
    one reached ``fraction`` of the way from random to ``reference``), ``"plateau"`` (the best of the last
    ``plateau`` did not beat the best before them by more than ``gain`` of the range), or ``None``."""
    if not evals:
        return None
    if reference is not None and reference != random_return and \
            (evals[-1] - random_return) / (reference - random_return) >= fraction:
        return "reference"
    if len(evals) > plateau:
        before = max(evals[:-plateau])
        span = abs(reference - random_return) if reference is not None else abs(before - random_return)
        if max(evals[-plateau:]) <= before + gain * span:
            return "plateau"
    return None
