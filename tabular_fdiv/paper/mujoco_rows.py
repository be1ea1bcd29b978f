"""The claims table's MuJoCo rows, from the logged runs (the verdicts are :mod:`tabular_fdiv.paper.mujoco`'s).

Each function returns a row's verdict fields (``measured``, ``verdict``, ``readings``, ``where_holds``,
``default_reading``, ``outcomes``), or :func:`~tabular_fdiv.paper.claims.not_run` with the reason.
"""

from __future__ import annotations

import math
from pathlib import Path
from typing import Any

from ..errors import FdivError
from ..margins import Margin
from .claims import not_run

__all__ = ["mujoco_row", "alpha_row", "weighting_row", "sluggish_row"]


def mujoco_row(runs: list[Path]) -> dict[str, Any]:
    """Per task a bootstrap interval of the final-return difference RKL - JS over seeds, better / similar / worse
    against the paper's statement (:func:`~tabular_fdiv.paper.mujoco.mujoco_verdict`; better / worse only beyond
    the task's margin, 5% of |expert - random|); undecided with one seed or unconverged runs.  The raw setting
    beside it takes the main sweep's experts as its references."""
    if not runs:
        return not_run("no logged runs found")
    from .mujoco import mujoco_verdict

    v = mujoco_verdict(runs)
    frac = v.get("budget_fraction")
    budget = "" if frac is None else f"; budget {v['budget']:,} steps = {frac:.0%} of a 1M-step reference"
    raw_root = Path(runs[0]).parents[1].parent / "raw"
    if raw_root.is_dir():
        from ..mujoco.runlogs import find_runs

        raw = find_runs(raw_root)
        if raw:
            main = Path(runs[0]).parents[1]  # the sweep's experts give the raw runs' references
            budget += ("; the raw imitation scale (the paper's formula): "
                       f"{mujoco_verdict(raw, references=[main])['measured']}")
    tasks = v.get("tasks", [])
    decided = len(tasks) - len(v.get("undecided_on", []))
    return {"measured": v["measured"] + budget, "verdict": v["verdict"],
            "readings": {"total": 6, "holds": len(v.get("holds_on", [])), "decided": decided, "ties": 0},
            "where_holds": ", ".join(v.get("holds_on", [])) or "none", "default_reading": "imitation scale as run",
            "outcomes": []}


def alpha_row(root: Path | None) -> dict[str, Any]:
    """Section 6.2's ablation: ``<root>/../alpha0`` (alpha = 0) against ``root`` (alpha = 0.2); stuck only where
    the interval clears the task's margin (:func:`~tabular_fdiv.paper.mujoco.alpha_ablation`)."""
    from ..mujoco.runlogs import find_runs
    from ..mujoco.runlogs import is_decided
    from .mujoco import alpha_ablation

    abl = None if root is None else Path(root).parent / "alpha0"
    if root is None or abl is None or not abl.is_dir() or not find_runs(abl) or not Path(root).is_dir():
        return not_run("no logged alpha = 0 runs beside the main sweep")
    v = alpha_ablation(abl, root)
    decided = sum(is_decided(r["reading"]) for r in v["rows"])
    return {"measured": v["measured"] + f"; budget {v['budget']:,} steps", "verdict": v["verdict"],
            "readings": {"total": len(v["rows"]), "holds": len(v["stuck_on"]), "decided": decided, "ties": 0},
            "where_holds": ", ".join(v["stuck_on"]) or "none", "default_reading": "imitation scale as run",
            "outcomes": []}


def _tally(rows: list[tuple[str, bool | None, bool]], default: str) -> dict[str, Any]:
    """``rows``: (task, holds, tie); the verdict over them (:func:`~tabular_fdiv.paper.readings.verdict`)."""
    from .readings import Outcome, verdict

    v = verdict([Outcome({"task": t}, t == default, h, tie=tie) for t, h, tie in rows])
    return {"verdict": v["verdict"], "readings": v["readings"],
            "where_holds": ", ".join(w.split("=", 1)[1] for w in v["where"]) or "none", "default_reading": default,
            "outcomes": v["outcomes"]}


def _decide(lo: float, hi: float, margin: float) -> tuple[bool | None, bool]:
    """(holds, tie) of "above ``+margin``" from a difference interval
    (:func:`~tabular_fdiv.mujoco.runlogs.reading_of`): within ``[-margin, +margin]`` a tie, across an edge
    of it or non-finite undecided (neither holding nor a tie)."""
    if not (math.isfinite(lo) and math.isfinite(hi)):
        return None, False
    from ..mujoco.runlogs import reading_of

    r = reading_of(lo, hi, "above", "below", "inside", Margin(0.0, margin, "declared by the row"))
    return {"above": True, "below": False}.get(r), r == "inside"


def weighting_row(runs: list[Path]) -> dict[str, Any]:
    """Section 6.2's weighting explanation from each run's ``weights.csv``
    (:func:`~tabular_fdiv.paper.mujoco.weighting_comparison`, last training phase): RKL's ratio above JS's."""
    if not runs:
        return not_run("no logged runs found")
    try:
        from .mujoco import weighting_comparison
    except ImportError:
        return not_run("the MuJoCo runs do not log the imitation weights yet (weights.csv)")
    try:
        w = weighting_comparison(runs)
    except FdivError as e:
        return not_run(f"{e}"[:200])
    last = [r for r in w["rows"] if r["phase"] == r["phases"]]
    rows = []
    for r in last:
        lo, hi = r["difference_interval"]
        rows.append((r["task"], *_decide(lo, hi, r["margin"])))
    if not rows:
        return not_run("no task has weighting logs of both divergences")
    cells = "; ".join(f"{r['task']}: RKL {r['rkl']['mean']:.3g} vs JS {r['js']['mean']:.3g}, difference "
                      f"[{r['difference_interval'][0]:+.3g}, {r['difference_interval'][1]:+.3g}]" for r in last)
    return {"measured": "mean expert-over-learner weighting ratio in the last fifth of training "
                        f"({len(w['runs'])} runs with weights.csv, {w['without_weights']} without): {cells}",
            **_tally(rows, rows[0][0])}


def sluggish_row(runs: list[Path]) -> dict[str, Any]:
    """"slightly more sluggish (e.g. Ant)": per task, Welch's interval of RKL's minus JS's steps to reach 90% of
    the run's own final gain (:func:`~tabular_fdiv.paper.mujoco.compare_final_returns`), above its margin
    (:data:`~tabular_fdiv.paper.mujoco.STEPS_MARGIN_SHARE` of the task's steps): slower."""
    if not runs:
        return not_run("no logged runs found")
    from .mujoco import compare_final_returns

    entries = compare_final_returns(runs)
    if not entries or "steps_to_gain_difference" not in entries[0]:
        return not_run("the MuJoCo comparison does not report steps to 90% of the final gain yet")
    rows, cells = [], []
    for e in entries:
        lo, hi = e["steps_to_gain_difference"]
        ok = math.isfinite(lo) and math.isfinite(hi)
        rows.append((e["task"], *_decide(lo, hi, e["steps_to_gain_margin"])))
        cells.append(f"{e['task']} RKL - JS [{lo:+,.0f}, {hi:+,.0f}] steps (margin ±{e['steps_to_gain_margin']:,.0f})"
                     if ok else f"{e['task']} undecided")
    default = next((t for t, _, _ in rows if t.startswith("Ant")), rows[0][0])
    return {"measured": "steps to 90% of each run's own final gain, Welch 95% over seeds: " + "; ".join(cells),
            **_tally(rows, default)}
