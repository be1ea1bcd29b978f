"""``fdiv mujoco compare``'s terminal tables, within 80 columns: task names without versions, returns and
steps in short forms, long cells wrapped; the full text is in ``--json`` and ``--markdown``."""

from __future__ import annotations

import math
from pathlib import Path
from typing import Any

from rich import box
from rich.console import Console
from rich.table import Table

__all__ = ["render_compare", "short", "ksteps"]


def short(x: Any) -> str:
    """A return in at most six characters or so: whole numbers from 100 up, three digits below; ``-`` for none."""
    if x is None or (isinstance(x, float) and not math.isfinite(x)):
        return "-"
    return f"{x:.0f}" if abs(x) >= 100 else f"{x:.3g}"


def ksteps(x: Any, sign: bool = False) -> str:
    """Steps in thousands (``123k``), or millions from 1M up (``1.5M``); ``-`` for none."""
    if x is None or (isinstance(x, float) and not math.isfinite(x)):
        return "-"
    plus = "+" if sign else ""
    return f"{x / 1e6:{plus}.3g}M" if abs(x) >= 1e6 else f"{x / 1e3:{plus},.0f}k"


def _interval(lo: Any, hi: Any, fmt: Any = short) -> str:
    return "-" if lo is None or hi is None else f"[{fmt(lo)}, {fmt(hi)}]"


def _table(title: str, columns: tuple[str, ...], left: tuple[str, ...], lines: bool = False) -> Table:
    """A table of ``columns`` (those in ``left`` left-aligned), cells folded where they must; ``lines``: with
    vertical rules between the columns."""
    t = Table(title=title, title_justify="left", box=box.SQUARE if lines else box.SIMPLE_HEAD, pad_edge=lines,
              collapse_padding=not lines)
    for c in columns:
        t.add_column(c, justify="left" if c in left else "right", overflow="fold")
    return t


def _task(name: str) -> str:
    return name.rpartition("-")[0] or name


def render_compare(doc: dict[str, Any], con: Console, *, tail: float, fraction: float, share: float) -> None:
    """The verdict per task, the Welch intervals with each side's convergence, every run's convergence check
    and the steps to ``share`` of the final gain, each table within the console's width."""
    t = _table(f"RKL-VIM against JS-VIM (GAIL): verdict {doc['verdict']}",
               ("task", "seeds", "RKL", "JS", "RKL-JS", "95% CI", "reading", "paper"), ("task", "reading", "paper"))
    for r in doc["tasks"]:
        t.add_row(_task(r["task"]), f"{len(r['seeds']['rkl'])}/{len(r['seeds']['js'])}", short(r["mean"]["rkl"]),
                  short(r["mean"]["js"]), short(r["difference"]), _interval(*r["interval"]), r["reading"],
                  r["paper"] or "-")
    con.print(t)
    con.print(_margins(doc["tasks"], "better", "worse"))
    t = _table("Welch t 95% interval of RKL - JS, and each side's runs", ("task", "steps", "Welch 95%", "reading",
                                                                        "converged RKL/JS"), ("task", "reading"))
    for r in doc["tasks"]:
        conv = "/".join(f"{sum(c['converged'] is True for c in r['convergence'][k])} of {len(r['convergence'][k])}"
                        for k in ("rkl", "js"))
        t.add_row(_task(r["task"]), ksteps(r["steps"]), _interval(*r["welch_interval"]), r["welch_reading"], conv)
    con.print(t)
    t = _table(f"convergence: slope of the return over the last {tail:.0%} of each run's steps, per 100k steps "
               f"(95% interval); converged if it holds 0 or |slope| <= {fraction:.0%} of expert - random",
               ("task", "run", "steps", "slope", "95% interval", "tol.", "conv.", "why"),
               ("task", "run", "conv.", "why"))
    for r in doc["tasks"]:
        for div in ("rkl", "js"):
            for c in r["convergence"][div]:
                t.add_row(_task(r["task"]), f"{div}-s{c['seed']}", ksteps(c["steps"]),
                          _signed(c["slope_per_100k"]), _interval(c["interval"][0], c["interval"][1], _signed),
                          short(c["tolerance_per_100k"]), {True: "yes", False: "no", None: "-"}[c["converged"]],
                          _reason(c["reason"]))
    con.print(t)
    t = _table(f"steps to {share:.0%} of each run's own final gain (mean over seeds, 95% interval)",
               ("task", "RKL", "RKL 95%", "JS", "JS 95%", "RKL-JS Welch 95%"), ("task",))
    for r in doc["tasks"]:
        cells = []
        for div in ("rkl", "js"):
            m, lo, hi = r["steps_to_gain"][div]["mean_interval"]
            cells += [ksteps(m), _interval(lo, hi, ksteps)]
        dl, dh = r["steps_to_gain_difference"]
        t.add_row(_task(r["task"]), *cells, _interval(dl, dh, lambda x: ksteps(x, sign=True)))
    con.print(t)
    for r in doc["tasks"]:
        if r["unconverged"]:
            con.print(f"{r['task']}: undecided (not converged): " + ", ".join(Path(x).name for x in r["unconverged"]))
    con.print(f"from Welch's intervals: {doc['welch']['verdict']}")
    con.print(f"budget {doc['budget']:,} steps = {doc['budget_fraction']:.0%} of the "
              f"{doc['reference_budget']:,}-step reference (the paper states none)")
    con.print("full text in --json or --markdown (task ids, each seed's final return, exact steps)")


#: The convergence reasons (:func:`tabular_fdiv.mujoco.runlogs.convergence`) in a few words; the full text is in
#: --json.
REASONS = {"slope interval contains 0": "interval holds 0"}


def _margins(rows: list[dict[str, Any]], above: str, below: str) -> str:
    """One line: each task's margin (a reading is ``above`` / ``below`` only beyond it; within it, similar)."""
    seen: dict[str, str] = {}
    for r in rows:
        m = r.get("margin")
        seen.setdefault(_task(r["task"]), "-" if m is None else "0 (no expert reference)" if m == 0 else f"±{short(m)}")
    return (f"margin (5% of |expert - random|): {above} / {below} only beyond it, similar within: "
            + ", ".join(f"{k} {v}" for k, v in seen.items()))


def _reason(text: str) -> str:
    if text.startswith("|slope| within"):
        return "within tol."
    if text.startswith("fewer than 3"):
        return "under 3 points"
    return REASONS.get(text, text)


def _num2(x: Any) -> str:
    return "-" if x is None or (isinstance(x, float) and not math.isfinite(x)) else f"{x:.2f}"


def _signed(x: Any) -> str:
    if x is None or (isinstance(x, float) and not math.isfinite(x)):
        return "-"
    return f"{x:+.0f}" if abs(x) >= 100 else f"{x:+.3g}"


def render_weights(doc: dict[str, Any], con: Console) -> None:
    """``fdiv mujoco weights``: per task and phase RKL's and JS's weighting ratio with their intervals over seeds
    and Welch's interval of the difference, within the console's width."""
    t = _table("expert/learner weighting ratio: mean (f*(g_f(V)) - offset) on expert pairs over learner pairs",
               ("task", "phase", "seeds", "RKL [95%]", "JS [95%]", "RKL-JS Welch 95%", "reading"),
               ("task", "reading"))
    for r in doc["rows"]:
        cells = [f"{short(r[div]['mean'])} {_interval(*r[div]['interval'])}" for div in ("rkl", "js")]
        t.add_row(_task(r["task"]), f"{r['phase']}/{r['phases']}",
                  f"{len(r['rkl']['seeds'])}/{len(r['js']['seeds'])}", *cells,
                  _interval(r["difference_interval"][0], r["difference_interval"][1], _signed), r["reading"])
    con.print(t)
    if doc["without_weights"]:
        con.print(f"{doc['without_weights']} run(s) without weights.csv left out (logged before it existed)")
    con.print("full text in --json")


def render_ablation(doc: dict[str, Any], con: Console) -> None:
    """``fdiv mujoco ablation``: the final returns without and with the true reward and their interval per task
    and divergence, then the scores, the time to threshold and Welch's interval, each table within the
    console's width."""
    t = _table(f"alpha ablation: verdict {doc['verdict']} (diff: baseline - ablation)",
               ("task", "div.", "seeds", "ablation", "baseline", "diff", "95% CI", "reading"),
               ("task", "div.", "reading"), lines=True)
    for r in doc["rows"]:
        t.add_row(_task(r["task"]), r["divergence"], f"{len(r['seeds']['ablation'])}/{len(r['seeds']['baseline'])}",
                  short(r["mean"]["ablation"]), short(r["mean"]["baseline"]), _signed(r["difference"]),
                  _interval(*r["interval"]), r["reading"])
    con.print(t)
    con.print(_margins(doc["rows"], "stuck", "higher"))
    t = _table("scores, time to threshold and Welch's t interval", ("task", "div.", "steps", "score abl. / base.",
                                                                   "reached threshold", "Welch 95%", "reading"),
               ("task", "div.", "reading"), lines=True)
    for r in doc["rows"]:
        sc, th = r["score"], r.get("threshold")
        t.add_row(_task(r["task"]), r["divergence"], ksteps(r["steps"]),
                  "-" if sc is None else f"{_num2(sc['ablation'])} / {_num2(sc['baseline'])}",
                  "-" if not th else f"{th['ablation']['reached']}/{len(th['ablation']['steps'])} vs "
                                     f"{th['baseline']['reached']}/{len(th['baseline']['steps'])}",
                  _interval(*r["welch_interval"]), r["welch_reading"])
    con.print(t)
    con.print(f"from Welch's intervals: {doc['welch']['verdict']}")
    con.print("reached threshold: seeds whose return reached half the way from random to the expert (ablation vs "
              "baseline); full text in --json")
