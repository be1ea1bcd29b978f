"""The MuJoCo comparison (section 6.2) as the README's tables, read from the committed run logs.

``results/mujoco`` holds one results directory per setting (:data:`SETTINGS`): ``main`` (running
imitation scale, alpha = 0.2, the default), ``raw`` (the paper's formula as printed) and ``alpha0``
(the ablation without the true reward).  :func:`mujoco_markdown` prints, from the logs alone (no
torch): the experts against a random policy, every run's budget and measured speed, RKL-VIM against
JS-VIM per task in each setting (:func:`mujoco_verdict`), and the ablation
against the main sweep (:func:`alpha_ablation`).
"""

from __future__ import annotations

from .. import inputs
import math
import os
from pathlib import Path
from typing import Any, Iterable

import numpy as np

from ..errors import FdivError
from ..margins import Margin
from ..mujoco.references import TaskReference, result_margin, task_references
from ..mujoco.runlogs import (CONVERGENCE_SLOPE_FRACTION, CONVERGENCE_TAIL, GAIN_SHARE, RESULT_MARGIN_SHARE,
                              RESUME_KEYS, check_stats, convergence, difference_intervals, final_returns_by_task,
                              find_runs, is_decided, load_config, load_curves, mean_interval, readings_text, row_rng,
                              reading_of, run_dirs, steps_to_gain, task_key, welch_interval)

__all__ = ["SETTINGS", "committed_results", "RESULTS_PACKAGE_DIR", "mujoco_markdown", "run_speeds", "expert_speeds",
           "PAPER_MUJOCO", "PAPER_BUDGET", "REFERENCE_BUDGET", "compare_final_returns", "compare_markdown",
           "mujoco_verdict", "alpha_ablation", "UNCONVERGED", "weighting_comparison", "VANILLA_VARY",
           "THRESHOLD_SHARE"]

#: Section 6.2: RKL-VIM "converges to a higher value" on Ant, Hopper, HalfCheetah; "similar" on the others.
PAPER_MUJOCO = {"Ant": "better", "Hopper": "better", "HalfCheetah": "better",
                "Humanoid": "similar", "Reacher": "similar", "Walker2d": "similar"}
#: The paper states no training budget (its figure's axis is "training iterations", without numbers).
PAPER_BUDGET: int | None = None
#: The budget the project measures against in its place: 1,000,000 environment steps per run
#: (the common MuJoCo benchmark length, and the issue's target).
REFERENCE_BUDGET = 1_000_000

#: The reading of a task where either side has a run that has not converged.
UNCONVERGED = "undecided (not converged)"

#: Where the committed logs lie inside an installed package (the wheel's package data: ``results/mujoco`` of
#: the checkout, its logs and expert summaries, mapped to ``tabular_fdiv/paper/mujoco_results``).
RESULTS_PACKAGE_DIR = "mujoco_results"


def committed_results() -> Path:
    """The committed MuJoCo logs, found relative to the package, never the working folder: the package data
    of an installed wheel (:data:`RESULTS_PACKAGE_DIR` beside this module), else the checkout's
    ``results/mujoco`` beside the package (an editable install, or the source tree on the path)."""
    here = Path(__file__).resolve().parent
    shipped = here / RESULTS_PACKAGE_DIR
    return shipped if shipped.is_dir() else here.parents[1] / "results" / "mujoco"


#: The results directories under the root, and what each one is.
SETTINGS = {
    "main": "running imitation scale, alpha = 0.2: the default",
    "raw": "raw imitation scale, the paper's formula as printed, alpha = 0.2",
    "alpha0": "the ablation: alpha = 0, no true reward, running scale",
    "alpha0-vanilla": "the paper's vanilla alpha = 0: no true reward, no shift, raw scale (--alpha 0 --no-shift "
                      "--imitation-scale raw)",
}


def compare_final_returns(runs: str | Path | Iterable[str | Path], *, a: str = "rkl", b: str = "js",
                          fraction: float = 0.1, level: float = 0.95, n_boot: int = 10_000,
                          seed: int = 0, references: Iterable[str | Path] = ()) -> list[dict[str, Any]]:
    """Per task: the final returns of ``a`` and ``b`` per seed and a bootstrap interval of ``mean a - mean b``.

    ``runs`` is a results directory (every run below it) or a list of run
    directories.  ``reading`` is ``better`` (interval above ``+margin``),
    ``worse`` (below ``-margin``), ``similar`` (inside ``[-margin, +margin]``:
    a tie, shown), ``undecided (crosses the margin)`` (across an edge of the
    margin: neither), or ``undecided`` where either side has fewer than
    two seeds with a finite final return: no verdict from one seed.
    ``margin`` is :data:`~tabular_fdiv.mujoco.runlogs.RESULT_MARGIN_SHARE` of
    the task's ``|expert - random|`` (0 without references), ``margin_why``
    says which, ``references`` where they came from
    (:func:`~tabular_fdiv.mujoco.references.task_references`: the runs' own results directory's
    ``expert.json``, else that of the results directories in ``references``, else the runs'
    ``convergence.json``).
    ``paper`` is section 6.2's statement for the task (``None`` for tasks it
    did not run), ``agrees`` whether the reading matches it (``None`` when
    either is missing).  ``steps`` is the least last logged step over the
    task's runs, ``budget_fraction`` that over :data:`REFERENCE_BUDGET`
    (the paper states no budget: :data:`PAPER_BUDGET` is ``None``).
    ``welch_interval``, ``welch_reading`` and ``welch_agrees`` are the same
    from Welch's t interval (:func:`welch_interval`).
    The same ``seed`` gives the same intervals.

    Convergence (:func:`~tabular_fdiv.mujoco.runlogs.convergence`, the task's expert and random returns
    from ``references`` above): ``convergence`` per divergence and seed;
    where any run of either side has not converged, ``reading`` and ``welch_reading`` are
    ``undecided (not converged)`` and ``unconverged`` names the runs (the interval's reading at the budget
    stays in ``reading_at_budget``).  ``steps_to_gain``: per divergence, the steps each seed took to reach
    :data:`~tabular_fdiv.mujoco.runlogs.GAIN_SHARE` of its own final gain, with the mean's interval over
    seeds; ``steps_to_gain_difference`` Welch's interval of ``a - b`` (above 0: ``a`` slower).
    Raises :class:`FdivError` for a task with runs of one side only.
    """
    check_stats(level, n_boot)
    dirs = run_dirs(runs)
    tasks = final_returns_by_task(dirs, fraction)
    refs = task_references(dirs, others=references)
    by_run: dict[str, dict[str, list[tuple[int, Path]]]] = {}
    for run in dirs:
        cfg = load_config(run)
        by_run.setdefault(cfg["env"], {}).setdefault(cfg["divergence"], []).append((int(cfg.get("seed", 0)), run))
    out = []
    for task in sorted(tasks):
        by_div = tasks[task]
        missing = [k for k in (a, b) if k not in by_div]
        if missing:
            raise FdivError(f"runs: {task} has runs of {', '.join(sorted(by_div))} only; the comparison needs both "
                            f"{a} and {b} (got no {' or '.join(missing)} runs)")
        cfgs = [c for rows in by_div.values() for *_, c in rows]
        finals = {k: sorted((s, f) for s, f, *_ in by_div.get(k, [])) for k in (a, b)}
        xa = np.array([f for _, f in finals[a] if math.isfinite(f)])
        xb = np.array([f for _, f in finals[b] if math.isfinite(f)])
        paper = PAPER_MUJOCO.get(task_key(task))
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
        ref = refs.get(task)
        entry["references"] = None if ref is None else ref.to_dict()
        entry.update(difference_intervals(xa, xb, level, n_boot, row_rng(seed, task), ("better", "worse", "similar"),
                                          result_margin(ref)))
        runs_of = {k: sorted(by_run[task].get(k, [])) for k in (a, b)}
        _add_convergence(entry, runs_of, (a, b), ref)
        _add_steps_to_gain(entry, runs_of, a, b, fraction, level)
        decided = is_decided(entry["reading"])
        entry["agrees"] = None if paper is None or not decided else entry["reading"] == paper
        entry["welch_agrees"] = (None if paper is None or not is_decided(entry["welch_reading"])
                                 else entry["welch_reading"] == paper)
        out.append(entry)
    return out


def _add_convergence(entry: dict[str, Any], runs_of: dict[str, list[tuple[int, Path]]], sides: tuple[str, str],
                     ref: TaskReference | None) -> None:
    """``convergence`` per side and seed into a task's row (its tolerance from ``ref``); where any run has not
    converged, the readings become :data:`UNCONVERGED` (the budget's stay in ``reading_at_budget`` and
    ``welch_reading_at_budget``)."""
    kw: dict[str, Any] = {} if ref is None else {"expert_return": ref.expert_return,
                                                 "random_return": ref.random_return, "span": ref.span}
    conv = {k: [dict(convergence(r, **kw), seed=sd) for sd, r in runs] for k, runs in runs_of.items()}
    unconverged = [c["run"] for k in sides for c in conv[k] if c["converged"] is not True]
    entry["convergence"] = conv
    entry["unconverged"] = unconverged
    entry["converged"] = not unconverged
    entry["reading_at_budget"], entry["welch_reading_at_budget"] = entry["reading"], entry["welch_reading"]
    if unconverged:  # a difference at a budget where either side still moves decides nothing
        entry["reading"] = entry["welch_reading"] = UNCONVERGED


#: Two mean weighting ratios within this share of the larger one are a tie (``weighting_comparison``).
WEIGHTING_MARGIN_SHARE = 0.05
#: Two mean steps-to-gain within this share of the task's least logged steps are a tie (the same 5% as
#: :data:`~tabular_fdiv.mujoco.runlogs.RESULT_MARGIN_SHARE`; not tuned).
STEPS_MARGIN_SHARE = 0.05


def _add_steps_to_gain(entry: dict[str, Any], runs_of: dict[str, list[tuple[int, Path]]], a: str, b: str,
                       fraction: float, level: float) -> None:
    """``steps_to_gain`` per side (each seed's, the mean's interval) and ``steps_to_gain_difference`` (Welch's
    interval of ``a - b``) into a task's row."""
    speed = {k: [steps_to_gain(r, fraction=fraction)["steps"] for _, r in runs] for k, runs in runs_of.items()}
    entry["steps_to_gain"] = {k: {"per_seed": v, "mean_interval": list(mean_interval(
        [float(x) for x in v if x is not None], level))} for k, v in speed.items()}
    sa = np.array([x for x in speed[a] if x is not None], dtype=float)
    sb = np.array([x for x in speed[b] if x is not None], dtype=float)
    entry["steps_to_gain_margin"] = STEPS_MARGIN_SHARE * float(entry["steps"])
    entry["steps_to_gain_difference"] = (list(welch_interval(sa, sb, level)) if len(sa) > 1 and len(sb) > 1
                                         and (sa.std() + sb.std()) > 0 else [math.nan, math.nan])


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
                     f"{readings_text(r, fmt)} (paper: {r['paper']})")
    return {"verdict": verdict, "tasks": rows, "holds_on": agree, "differs_on": differ,
            "welch": {"verdict": welch_verdict, "holds_on": welch_agree, "differs_on": welch_differ},
            "undecided_on": [r["task"] for r in rows if r["agrees"] is None],
            "unconverged_on": [r["task"] for r in rows if r["unconverged"]],
            "missing": sorted(set(PAPER_MUJOCO) - {task_key(r["task"]) for r in rows}),
            "budget": min((r["steps"] for r in rows), default=0),
            "budget_fraction": min((r["budget_fraction"] for r in rows), default=0.0),
            "reference_budget": REFERENCE_BUDGET, "paper_budget": PAPER_BUDGET,
            "measured": "; ".join(parts) if parts else "no logged runs of the paper's tasks"}


def weighting_comparison(runs: str | Path | Iterable[str | Path], *, a: str = "rkl", b: str = "js",
                         phases: int = 5, level: float = 0.95) -> dict[str, Any]:
    """Section 6.2's explanation, "RKL heavily upweights states that the expert visits over the states that
    the learner visits", measured from each run's ``weights.csv``.

    Per task and training phase (the run's logged steps cut into ``phases`` equal spans), each seed's
    mean weighting ratio (:func:`~tabular_fdiv.mujoco.runlogs.weighting_ratio`: mean shifted imitation
    reward on expert pairs over that on learner pairs), the mean over seeds with a Student-t interval per
    divergence, and Welch's interval of ``a - b`` (``a`` upweights the expert's pairs more where it lies
    above ``+margin``: ``reading`` ``higher``; ``lower`` below ``-margin``; ``similar`` within the margin;
    ``undecided (crosses the margin)`` across an edge of it; ``undecided`` with fewer than two seeds a
    side).  ``margin`` is :data:`WEIGHTING_MARGIN_SHARE` of the larger of the two mean ratios.  Runs without
    ``weights.csv`` (logged before it existed) are left out and
    counted in ``without_weights``.  Raises :class:`FdivError` where no run has the log or a task lacks
    either side.
    """
    from ..mujoco.runlogs import WEIGHTS, weighting_phases

    if isinstance(phases, bool) or not isinstance(phases, int) or not 1 <= phases <= 100:
        raise FdivError(f"phases: must be an integer in [1, 100] (got {phases!r})")
    dirs = run_dirs(runs)
    have = [r for r in dirs if os.path.lexists(Path(r) / WEIGHTS)]  # a FIFO or a link to a device: refused on read
    if not have:
        raise FdivError(f"runs: none of the {len(dirs)} runs has a {WEIGHTS} (runs logged before the weighting "
                        "log existed)")
    per: dict[str, dict[str, list[tuple[int, np.ndarray]]]] = {}
    for run in have:
        cfg = load_config(run)
        per.setdefault(cfg["env"], {}).setdefault(cfg["divergence"], []).append(
            (int(cfg.get("seed", 0)), weighting_phases(run, phases)))
    rows = []
    for task in sorted(per):
        missing = [k for k in (a, b) if k not in per[task]]
        if missing:
            raise FdivError(f"runs: {task} has weighting logs of {', '.join(sorted(per[task]))} only; the comparison "
                            f"needs both {a} and {b} (got no {' or '.join(missing)} runs with {WEIGHTS})")
        for p in range(phases):
            row: dict[str, Any] = {"task": task, "phase": p + 1, "phases": phases}
            xs = {}
            for k in (a, b):
                seeds = sorted(per[task][k], key=lambda t: t[0])
                xs[k] = np.array([v[p] for _, v in seeds if math.isfinite(v[p])])
                m, lo, hi = mean_interval(xs[k].tolist(), level)
                row[k] = {"seeds": [sd for sd, _ in seeds], "per_seed": [float(v[p]) for _, v in seeds],
                          "mean": m, "interval": [lo, hi]}
            row["margin"] = WEIGHTING_MARGIN_SHARE * max(abs(row[a]["mean"]), abs(row[b]["mean"]))
            if len(xs[a]) > 1 and len(xs[b]) > 1 and (xs[a].std() + xs[b].std()) > 0:
                lo, hi = welch_interval(xs[a], xs[b], level)
                row["difference_interval"] = [lo, hi]
                row["reading"] = reading_of(lo, hi, "higher", "lower", "similar",
                                            Margin(0.0, row["margin"], "5% of the larger mean ratio"))
            else:
                row["difference_interval"] = [math.nan, math.nan]
                row["reading"] = "undecided"
            row["difference"] = row[a]["mean"] - row[b]["mean"]
            rows.append(row)
    return {"rows": rows, "a": a, "b": b, "level": float(level), "runs": [str(r) for r in have],
            "without_weights": len(dirs) - len(have)}


#: The paper's vanilla alpha = 0 (section 6.2): no true reward, no shift, the raw imitation term; against the
#: toolkit's default reading it differs in these settings as well as alpha (``alpha_ablation(vary=...)``).
VANILLA_VARY = ("shift", "imitation_scale")
#: "Time to threshold" of the ablation: steps until a run's logged return first reaches this share of the way
#: from the random policy to the task's expert.
THRESHOLD_SHARE = 0.5


def _threshold_steps(run: Path, target: float) -> int | None:
    c = load_curves(run)
    y = c["mean_true_return"]
    hit = np.flatnonzero(np.isfinite(y) & (np.where(np.isfinite(y), y, -np.inf) >= target))
    return int(c["steps"][hit[0]]) if len(hit) else None


def _ablation_alphas(task: str, cl: dict[str, Any], ch: dict[str, Any], vary: tuple[str, ...]) -> tuple[float, float]:
    """The ablation's and the baseline's alpha on ``task`` (from one run's config each), checked: numbers, the
    ablation's below, and no other setting differing unless named in ``vary``."""
    for name, c in (("ablation", cl), ("baseline", ch)):
        x = c.get("alpha")
        if isinstance(x, bool) or not isinstance(x, (int, float)) or not math.isfinite(x):
            raise FdivError(f"{name}: alpha: {task}'s runs must log a number, got {x!r}")
    a_lo, a_hi = float(cl["alpha"]), float(ch["alpha"])
    if not a_lo < a_hi:
        raise FdivError(f"ablation: the ablation's alpha ({a_lo:g}) must be below the baseline's ({a_hi:g}) "
                        f"on {task}")
    for key in ("imitation_scale", "shift"):
        if key not in vary and cl.get(key, RESUME_KEYS[key]) != ch.get(key, RESUME_KEYS[key]):
            raise FdivError(f"ablation: {task}'s runs differ in {key} ({cl.get(key)!r} vs {ch.get(key)!r}) "
                            "as well as alpha; an ablation changes alpha only")
    return a_lo, a_hi


def _ablation_row(task: str, div: str, low: dict[str, Any], high: dict[str, Any], alphas: tuple[float, float],
                  level: float) -> dict[str, Any]:
    """One (task, divergence) of the ablation: seeds, final returns and their means on each side, before the
    intervals, scores and thresholds are added."""
    side = {}
    for name, tab in (("ablation", low), ("baseline", high)):
        got = sorted((s, f) for s, f, *_ in tab[task][div])
        side[name] = (got, np.array([f for _, f in got if math.isfinite(f)]))
    mean = {k: (float(x.mean()) if len(x) else math.nan) for k, (_, x) in side.items()}
    return {
        "task": task, "divergence": div, "alpha": {"ablation": alphas[0], "baseline": alphas[1]},
        "seeds": {k: [s for s, _ in v[0]] for k, v in side.items()},
        "final": {k: [f for _, f in v[0]] for k, v in side.items()}, "mean": mean,
        "difference": mean["baseline"] - mean["ablation"], "interval": [math.nan, math.nan],
        "level": float(level),
        "steps": int(min(st for tab in (low, high) for _, _, st, _ in tab[task][div])),
        "score": None, "expert_return": None, "random_return": None,
    }


def _add_scores(row: dict[str, Any], ref: TaskReference | None) -> None:
    """The task's references into ``row``, and each side's mean as (R - random) / (expert - random) where the
    two differ; no score without both returns (none, or a range only)."""
    row["references"] = None if ref is None else ref.to_dict()
    if ref is not None and ref.expert_return is not None and ref.random_return is not None:
        e, r = ref.expert_return, ref.random_return
        row["expert_return"], row["random_return"] = e, r
        if e != r:
            row["score"] = {k: (m - r) / (e - r) for k, m in row["mean"].items()}


def _thresholds(row: dict[str, Any], dirs: dict[str, list[Path]], task: str, div: str) -> dict[str, Any]:
    """Per side, the steps each run of (``task``, ``div``) took to reach :data:`THRESHOLD_SHARE` of the way from
    random to the expert (``None``: never), and how many did."""
    target = row["random_return"] + THRESHOLD_SHARE * (row["expert_return"] - row["random_return"])
    out: dict[str, Any] = {"return": target, "share": THRESHOLD_SHARE}
    for name in ("ablation", "baseline"):
        steps = [_threshold_steps(r, target) for r in sorted(dirs[name], key=str)
                 if load_config(r)["env"] == task and load_config(r)["divergence"] == div]
        out[name] = {"steps": steps, "reached": sum(x is not None for x in steps)}
    return out


def _judge_ablation(rows: list[dict[str, Any]], key: str) -> tuple[str, list[dict[str, Any]]]:
    """The ablation's verdict from the rows' ``key`` readings, and the rows that read ``stuck``; a row with an
    unconverged run on either side (:data:`UNCONVERGED`) decides nothing."""
    decided = [r for r in rows if is_decided(r[key])]
    stuck = [r for r in decided if r[key] == "stuck"]
    if not rows:
        return "not run", stuck
    if not decided:
        return "undecided", stuck
    if len(stuck) == len(decided):
        return "holds", stuck
    return ("partly" if stuck else "does not hold"), stuck


def _signed(x: float) -> str:
    return "nan" if not math.isfinite(x) else f"{x:+.3g}"


def _ablation_measured(r: dict[str, Any]) -> str:
    """One row of the ablation as a ``measured`` line."""
    n = min(len(v) for v in r["seeds"].values())
    return (f"{r['task']} {r['divergence']} ({r['steps']:,} steps, {n} seed{'s' * (n != 1)}): "
            f"alpha {r['alpha']['baseline']:g} - alpha {r['alpha']['ablation']:g} "
            f"{_signed(r['difference'])}{readings_text(r, _signed)}")


def alpha_ablation(ablation: str | Path | Iterable[str | Path], baseline: str | Path | Iterable[str | Path], *,
                   fraction: float = 0.1, level: float = 0.95, n_boot: int = 10_000, seed: int = 0,
                   vary: Iterable[str] = ()) -> dict[str, Any]:
    """Section 6.2's ablation: without the true reward the learner "gets stuck" at saddle points, with
    ``alpha = 0.2`` it converges.

    Per task and divergence present in both, the final returns (:func:`final_return`) of the ``ablation``
    runs (the smaller alpha, 0 for the paper's) and the ``baseline`` runs (the larger, 0.2), and a
    percentile bootstrap interval (seeds resampled within each side) of mean baseline - mean ablation.
    ``reading``: ``stuck`` where the interval lies above ``+margin`` (the ablation ends lower, as the paper
    says), ``higher`` below ``-margin``, ``similar`` where it lies inside the margin (a tie, shown),
    ``undecided (crosses the margin)`` across an edge of it,
    ``undecided`` with fewer than two seeds on either side, and ``undecided (not converged)`` where any run
    of either side has not converged (the
    same test as :func:`compare_final_returns`'; the budget's readings stay in ``reading_at_budget`` and
    ``welch_reading_at_budget``, the test per run in ``convergence``).  ``margin`` is
    :data:`~tabular_fdiv.mujoco.runlogs.RESULT_MARGIN_SHARE` of the task's ``|expert - random|`` (0 without
    references; ``margin_why`` says which).  The references
    (:func:`~tabular_fdiv.mujoco.references.task_references`, ``others`` the baseline's results directories):
    the ablation's own ``<results>/<task>/expert/expert.json``, else the baseline's, else the ablation runs'
    ``convergence.json``.  ``score`` is a mean final return as (R - random) / (expert - random) where both
    returns are known (else ``None``).

    Each row also carries ``welch_interval`` / ``welch_reading`` (:func:`welch_interval`), and ``welch``
    the verdict from them.

    Returns ``{"verdict", "rows", "stuck_on", "welch", "measured", "budget"}``: ``holds`` where every decided pair reads
    ``stuck``, ``partly`` where some do, ``does not hold`` where none does, ``undecided`` where no pair
    is decided, ``not run`` where the two share no (task, divergence).

    Raises:
        FdivError: the ablation's alpha is not below the baseline's, or the two differ in another
            setting (imitation scale, shift), or either mixes settings on one task.
    """
    check_stats(level, n_boot)
    vary = tuple(vary)
    bad = [k for k in vary if k not in VANILLA_VARY]
    if bad:
        raise FdivError(f"vary: only {', '.join(VANILLA_VARY)} may differ besides alpha (got {', '.join(bad)})")
    low = final_returns_by_task(ablation, fraction, "ablation")
    high = final_returns_by_task(baseline, fraction, "baseline")
    dirs = {name: run_dirs(x, name) for name, x in (("ablation", ablation), ("baseline", baseline))}
    refs = task_references(dirs["ablation"], others=dict.fromkeys(r.parent.parent for r in dirs["baseline"]))
    rows: list[dict[str, Any]] = []
    for task in sorted(set(low) & set(high)):
        cl = next(c for r in low[task].values() for *_, c in r)
        ch = next(c for r in high[task].values() for *_, c in r)
        alphas = _ablation_alphas(task, cl, ch, vary)
        ref = refs.get(task)
        for div in sorted(set(low[task]) & set(high[task])):
            row = _ablation_row(task, div, low, high, alphas, level)
            _add_scores(row, ref)
            xl, xh = (np.array([f for f in row["final"][k] if math.isfinite(f)]) for k in ("ablation", "baseline"))
            row.update(difference_intervals(xh, xl, level, n_boot, row_rng(seed, task, div),
                                            ("stuck", "higher", "similar"), result_margin(ref)))
            row["settings"] = {k: {"ablation": cl.get(k, RESUME_KEYS[k]), "baseline": ch.get(k, RESUME_KEYS[k])}
                               for k in ("shift", "imitation_scale")}
            row["threshold"] = None if row["expert_return"] is None else _thresholds(row, dirs, task, div)
            runs_of = {name: sorted((int(load_config(r).get("seed", 0)), r) for r in dirs[name]
                                    if load_config(r)["env"] == task and load_config(r)["divergence"] == div)
                       for name in ("ablation", "baseline")}
            _add_convergence(row, runs_of, ("ablation", "baseline"), ref)
            rows.append(row)
    if not rows:
        raise FdivError("ablation: the ablation and the baseline share no (task, divergence) with runs on both sides "
                        f"(got ablation tasks {', '.join(sorted(low)) or 'none'}; baseline tasks "
                        f"{', '.join(sorted(high)) or 'none'})")
    verdict, stuck = _judge_ablation(rows, "reading")
    welch_verdict, welch_stuck = _judge_ablation(rows, "welch_reading")
    parts = [_ablation_measured(r) for r in rows]
    return {"verdict": verdict, "rows": rows, "stuck_on": [f"{r['task']} {r['divergence']}" for r in stuck],
            "welch": {"verdict": welch_verdict, "stuck_on": [f"{r['task']} {r['divergence']}" for r in welch_stuck]},
            "budget": min((r["steps"] for r in rows), default=0),
            "measured": "; ".join(parts) if parts else "no (task, divergence) logged in both"}


def _fmt(x: Any, spec: str = "{:.4g}") -> str:
    return "-" if x is None or (isinstance(x, float) and not math.isfinite(x)) else spec.format(x)


def run_speeds(root: str | Path) -> list[dict[str, Any]]:
    """Per (task, divergence) of a results directory: the runs, their last logged step, and the median over
    seeds of steps per second (last step over the logged ``elapsed_s``; ``None`` for logs without it)."""
    groups: dict[tuple[str, str], list[tuple[float, float]]] = {}
    for run in find_runs(root):
        cfg, c = load_config(run), load_curves(run)
        el = c.get("elapsed_s")
        rate = float(c["steps"][-1] / el[-1]) if el is not None and len(el) and el[-1] > 0 else math.nan
        groups.setdefault((cfg["env"], cfg["divergence"]), []).append((float(c["steps"][-1]), rate))
    out = []
    for (task, div), rows in sorted(groups.items()):
        rates = [r for _, r in rows if math.isfinite(r)]
        out.append({"task": task, "divergence": div, "runs": len(rows), "steps": int(min(s for s, _ in rows)),
                    "steps_per_s": float(np.median(rates)) if rates else None,
                    "hours": float(sum(s / r for s, r in rows if math.isfinite(r)) / 3600.0) if rates else None})
    return out


def expert_speeds(root: str | Path) -> list[dict[str, Any]]:
    """Per task of a results directory with experts (``<task>/expert/expert.json``): the algorithm, its steps,
    steps per second over its logged training seconds (all calls' ``elapsed_s``, else ``learn_s``; ``None``
    without either) and the hours."""
    out = []
    for p in sorted(Path(root).glob("*/expert/expert.json")):
        e = inputs.json_text(p.read_text(), f"expert: {p}")
        seconds, steps = e.get("elapsed_s", e.get("learn_s")), e.get("timesteps")
        ok = isinstance(seconds, (int, float)) and seconds > 0 and isinstance(steps, int) and steps > 0
        out.append({"task": e.get("env", p.parts[-3]), "algo": str(e.get("algo", "ppo")), "steps": steps,
                    "steps_per_s": steps / seconds if ok else None, "hours": seconds / 3600.0 if ok else None})
    return out


def _speed_lines(root: Path) -> list[str]:
    """The run-time table: per setting, task and algorithm (each expert's, RKL-VIM, JS-VIM) the measured rate."""
    rows = [(name, s["task"], f"{s['algo'].upper()} expert", 1, s["steps"], s["steps_per_s"], s["hours"])
            for name in SETTINGS if (root / name).is_dir() for s in expert_speeds(root / name)]
    rows += [(name, s["task"], f"{s['divergence'].upper()}-VIM", s["runs"], s["steps"], s["steps_per_s"],
              s["hours"]) for name in SETTINGS if (root / name).is_dir() for s in run_speeds(root / name)]
    if not rows:
        return []
    out = ["**Run time** (steps/s: an expert's logged steps over its training seconds; for VIM the median over "
           "seeds of the last logged step over `elapsed_s`; this machine's two cores, shared with other runs and "
           "work):", "", "| setting | task | algorithm | runs | steps | steps/s | run hours (sum) |",
           "|---|---|---|---|---|---|---|"]
    for name, task, algo, n, steps, rate, hours in rows:
        out.append(f"| {name} | {task} | {algo} | {n} | {_fmt(steps, '{:,}')} | {_fmt(rate, '{:.0f}')} | "
                   f"{_fmt(hours, '{:.2f}')} |")
    return out


def _experts(root: Path) -> list[str]:
    from ..mujoco.runlogs import EXPERT_REFERENCES, EXPERT_STOP_FRACTION, REFERENCE_SOURCE

    lines = ["| task | algorithm | expert steps | expert return (± std over episodes) | random policy | reference | "
             "(expert − random) / (reference − random) | demo pairs | minutes |",
             "|---|---|---|---|---|---|---|---|---|"]
    for p in sorted(root.glob("*/expert/expert.json")):
        e = inputs.json_text(p.read_text(), f"expert: {p}")
        seconds = e.get("elapsed_s", e.get("learn_s"))  # all calls' training time (older experts never resumed)
        task = e.get("env", p.parts[-3])
        ref = EXPERT_REFERENCES.get(str(task).rpartition("-")[0])
        ex, rnd = e.get("expert_return"), e.get("random_return")
        frac = None if ref is None or ex is None or rnd is None or ref == rnd else (ex - rnd) / (ref - rnd)
        lines.append(f"| {task} | {e.get('algo', 'ppo').upper()} | {e.get('timesteps', 0):,} | "
                     f"{_fmt(ex, '{:.2f}')} ± {_fmt(e.get('expert_return_std'), '{:.2f}')} | "
                     f"{_fmt(rnd, '{:.2f}')} | {'no reference' if ref is None else f'{ref:g}'} | "
                     f"{_fmt(frac, '{:.2f}')}{'' if frac is None or frac >= EXPERT_STOP_FRACTION else ' (short)'} | "
                     f"{e.get('demo_pairs', '-')} | {_fmt(None if seconds is None else seconds / 60.0, '{:.0f}')} |")
    lines += ["", f"Reference: {REFERENCE_SOURCE}. An expert is at strength when the fraction reaches "
                  f"{EXPERT_STOP_FRACTION:g} (`fdiv mujoco expert --stop-fraction`); (short) marks those below it."]
    return lines


def compare_markdown(root: str | Path, *, seed: int = 0, references: Iterable[str | Path] = ()) -> list[str]:
    """``fdiv mujoco compare --markdown``: the README's tables of one results directory, every column in full
    (task ids, each seed's final return, exact steps), as markdown lines (``references``:
    :func:`compare_final_returns`')."""
    v = mujoco_verdict(root, seed=seed, references=list(references))
    lines = ["| task | steps | seeds RKL/JS | converged RKL/JS | RKL final (per seed) | JS final (per seed) "
             "| RKL − JS | margin ± | bootstrap 95% CI: reading | Welch t 95% CI: reading | paper |",
             "|---|---|---|---|---|---|---|---|---|---|---|"]
    for r in v["tasks"]:
        per = {k: " / ".join(_fmt(x, "{:.4g}") for x in r["final"][k]) or "no run" for k in ("rkl", "js")}
        conv = "/".join(str(sum(c["converged"] is True for c in r["convergence"][k])) for k in ("rkl", "js"))
        lines.append(f"| {r['task']} | {r['steps']:,} | {len(r['seeds']['rkl'])}/{len(r['seeds']['js'])} | {conv} | "
                     f"{_fmt(r['mean']['rkl'])} ({per['rkl']}) | {_fmt(r['mean']['js'])} ({per['js']}) | "
                     f"{_fmt(r['difference'], '{:+.3g}')} | {_margin_cell(r)} | {_ci(r['interval'], r['reading'])} | "
                     f"{_ci(r['welch_interval'], r['welch_reading'])} | {r['paper'] or '-'} |")
    lines += ["", _MARGIN_NOTE.format(share=RESULT_MARGIN_SHARE, above="better", below="worse"),
              "", f"Converged: the slope of a run's return over the last {CONVERGENCE_TAIL:.0%} of its steps has a 95% "
                  f"interval containing 0, or lies within {CONVERGENCE_SLOPE_FRACTION:.0%} of expert − random per "
                  "100k steps; a task with an unconverged run on either side reads undecided (not converged) "
                  "whatever its interval at the budget. Steps to "
                  f"{GAIN_SHARE:.0%} of each run's own final gain (mean over seeds [95% t interval]):", "",
              "| task | RKL | JS | RKL − JS (Welch 95%) |", "|---|---|---|---|"]
    for r in v["tasks"]:
        g = r["steps_to_gain"]
        cells = []
        for k in ("rkl", "js"):
            m, lo, hi = g[k]["mean_interval"]
            cells.append("-" if not math.isfinite(m) else f"{m:,.0f}" + (
                f" [{lo:,.0f}, {hi:,.0f}]" if math.isfinite(lo) else ""))
        dl, dh = r["steps_to_gain_difference"]
        lines.append(f"| {r['task']} | {cells[0]} | {cells[1]} | "
                     f"{'-' if not math.isfinite(dl) else f'[{dl:+,.0f}, {dh:+,.0f}]'} |")
    missing = ", ".join(v["missing"]) or "none"
    w = v["welch"]
    lines += ["", f"Verdict against the paper (bootstrap, the claims row): **{v['verdict']}** (agrees on "
                  f"{', '.join(v['holds_on']) or 'none'}; differs on {', '.join(v['differs_on']) or 'none'}; not run: "
                  f"{missing}); from Welch's intervals: **{w['verdict']}** (agrees on "
                  f"{', '.join(w['holds_on']) or 'none'}; "
                  f"differs on {', '.join(w['differs_on']) or 'none'}); budget {v['budget']:,} steps = "
                  f"{v['budget_fraction']:.0%} of a {v['reference_budget']:,}-step reference (the paper states none)."]
    return lines


#: The tables' note on the readings' margin.
_MARGIN_NOTE = ("Margin: {share:.0%} of the task's |expert − random| (the convergence rule's {share:.0%}; 0 where the "
                "task has no expert reference: its expert.json, else the baseline's, else the runs' "
                "convergence.json). A reading is {above} only where the interval lies above +margin, {below} only "
                "where it lies below −margin, similar (a tie) only where it lies within ±margin; an interval "
                "across an edge of the margin is undecided.")


def _margin_cell(r: dict[str, Any]) -> str:
    m = r.get("margin")
    return "-" if m is None else ("0 (no expert reference)" if m == 0 else f"{m:.3g}")


def _ci(interval: list[float], reading: str) -> str:
    if reading == "undecided":
        return "undecided"
    lo, hi = interval
    return f"[{_fmt(lo, '{:+.3g}')}, {_fmt(hi, '{:+.3g}')}]: {reading}"


def _time_to_threshold(r: dict[str, Any]) -> str:
    """``reached/seeds (median steps of those reached)`` per side, ablation / baseline; ``-`` without an expert."""
    th = r.get("threshold")
    if not th:
        return "-"
    cells = []
    for side in ("ablation", "baseline"):
        got = sorted(s for s in th[side]["steps"] if s is not None)
        cells.append(f"{len(got)}/{len(th[side]['steps'])}" + (f" ({int(np.median(got)):,})" if got else ""))
    return " / ".join(cells)


def _ablation(root: Path, baseline: Path, vary: tuple[str, ...] = ()) -> list[str]:
    v = alpha_ablation(root, baseline, vary=vary)
    lines = ["| task | divergence | steps | seeds α=0/α=0.2 | α = 0 final | α = 0.2 final | α=0.2 − α=0 | margin ± | "
             "bootstrap 95% CI: reading | Welch t 95% CI: reading | time to threshold α=0 / α=0.2 | "
             "score α=0 / α=0.2 |",
             "|---|---|---|---|---|---|---|---|---|---|---|---|"]
    for r in v["rows"]:
        sc = r["score"]
        score = "-" if sc is None else f"{_fmt(sc['ablation'], '{:.2f}')} / {_fmt(sc['baseline'], '{:.2f}')}"
        lines.append(f"| {r['task']} | {r['divergence']} | {r['steps']:,} | {len(r['seeds']['ablation'])}/"
                     f"{len(r['seeds']['baseline'])} | {_fmt(r['mean']['ablation'])} | {_fmt(r['mean']['baseline'])} | "
                     f"{_fmt(r['difference'], '{:+.3g}')} | {_margin_cell(r)} | {_ci(r['interval'], r['reading'])} | "
                     f"{_ci(r['welch_interval'], r['welch_reading'])} | {_time_to_threshold(r)} | {score} |")
    w = v["welch"]
    lines += ["", f"Verdict on \"alpha = 0 gets stuck, alpha = 0.2 converges\": **{v['verdict']}** (bootstrap; "
                  f"stuck on {', '.join(v['stuck_on']) or 'none'}); from Welch's intervals: **{w['verdict']}** "
                  f"(stuck on {', '.join(w['stuck_on']) or 'none'}). Score: (R − random) / (expert − random). Time to "
                  f"threshold: seeds whose logged return reached {THRESHOLD_SHARE:.0%} of the way from random to the "
                  "expert, and the median steps it took them.",
              "", _MARGIN_NOTE.format(share=RESULT_MARGIN_SHARE, above="stuck", below="higher")]
    return lines


def mujoco_markdown(root: str | Path | None = None) -> str:
    """Every MuJoCo table of the README from the logs under ``root`` (one directory per :data:`SETTINGS`);
    settings with no logged runs are named as not run.  ``root`` defaults to :func:`committed_results`."""
    root = committed_results() if root is None else Path(root)
    out: list[str] = []
    main = root / "main"
    if main.is_dir():
        out += ["**Experts** (`OUT/<task>/expert/expert.json`; demonstrations: deterministic episodes of the expert):",
                ""]
        out += _experts(main) + [""]
    for name, what in SETTINGS.items():
        d = root / name
        runs = find_runs(d) if d.is_dir() else []
        if not runs:
            out += [f"**{name}** ({what}): not run.", ""]
            continue
        refs = [main] if name != "main" and main.is_dir() else []  # the sweep's experts serve every setting
        more = "".join(f" --references {r.as_posix()}" for r in refs)
        out += [f"**{name}** ({what}; `fdiv mujoco compare --results {d.as_posix()}{more}`):", ""]
        try:
            out += compare_markdown(d, references=refs) + [""]
        except FdivError as e:  # a sweep under way: one side of a task not logged yet
            out += [f"Not compared yet: {e}.", ""]
        if name in ("alpha0", "alpha0-vanilla") and main.is_dir() and find_runs(main):
            vanilla = name == "alpha0-vanilla"
            out += [f"**The ablation against main** (`fdiv mujoco ablation --results {d.as_posix()} --baseline "
                    f"{main.as_posix()}{' --vanilla' if vanilla else ''}`):", ""] + _ablation(
                        d, main, VANILLA_VARY if vanilla else ()) + [""]
    out += _speed_lines(root)
    return "\n".join(out).rstrip("\n") + "\n"
