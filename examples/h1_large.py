"""H1 beyond enumeration: the certified state-action optimum of every divergence on large problems.

For FrozenLake8x8-v1 (slippery, T = 50, 4^64 noisy deterministic policies) and a
10x10 gridworld with obstacles (T = 30, 4^96 policies), run the branch and bound
of :func:`tabular_fdiv.analysis.certify.certified_optimum` for each divergence within a
time budget and print one markdown row per (problem, divergence): the value,
the proven lower bound, whether the gap closed, the nodes and seconds, and what
the optimum does — the share of its state-action mass on actions the expert
takes (``on expert support``; mode-seeking optima keep it near the expert's 1 -
eps (A-1)/A, interpolating ones put mass where the expert never acts) and, where
the problem has modes (the gridworld's left/right routes), the busier mode and
its share (``> 0.5``: collapsed).

Run: ``python examples/h1_large.py [--time-limit S] [--divergences kl,rkl,...] [--json]``.
Timings are one run on the machine it runs on; the README quotes one run.
"""

from __future__ import annotations

import argparse
import json
import time

import numpy as np

from tabular_fdiv import gridworld, make_problem
from tabular_fdiv.analysis.certify import certified_optimum
from tabular_fdiv.divergences import DIVERGENCES
from tabular_fdiv.occupancy import state_action_distribution

PROBLEMS = {
    "FrozenLake8x8-v1 slippery, T = 50": lambda: make_problem("FrozenLake8x8-v1", horizon=50),
    "gridworld 10x10, 5 obstacles, T = 30": lambda: gridworld(
        rows=10, cols=10, horizon=30, obstacles=[(3, 3), (3, 6), (6, 3), (6, 6), (4, 4)]),
}


def on_support(problem, pi: np.ndarray) -> float:
    """Share of the average state-action mass of ``pi`` on pairs where the expert acts (pi*(a|s) > eps/A)."""
    sa = state_action_distribution(problem.mdp, pi)
    eps = problem.class_spec.eps if problem.class_spec is not None else 0.0
    support = problem.expert > eps / problem.mdp.n_actions + 1e-12
    return float(sa[support].sum() / sa.sum())


def rows(time_limit: float, divergences: list[str]):
    for name, make in PROBLEMS.items():
        p = make()
        yield {"problem": name, "divergence": "(expert)", "on_support": on_support(p, p.expert),
               **_modes(p, p.expert)}
        for d in divergences:
            t0 = time.perf_counter()
            c = certified_optimum(p, d, time_limit=time_limit)
            yield {"problem": name, "divergence": d, "value": c.value, "lower_bound": c.lower_bound,
                   "relaxed": c.relaxed_value, "certified": c.certified, "stopped": c.stopped, "nodes": c.nodes,
                   "seconds": time.perf_counter() - t0, "on_support": on_support(p, c.policy), **_modes(p, c.policy)}


def _modes(p, pi: np.ndarray) -> dict:
    collapsed, mode, share = p.classify(pi)
    return {} if mode is None else {"mode": mode, "share": share, "collapsed": collapsed}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--time-limit", type=float, default=60.0, help="seconds per (problem, divergence)")
    ap.add_argument("--divergences", default=",".join(DIVERGENCES), help="comma-separated registry keys")
    ap.add_argument("--json", action="store_true", help="one JSON object per row (as they finish)")
    ap.add_argument("--from-jsonl", metavar="FILE", help="print the table of a saved --json run instead of running")
    args = ap.parse_args()
    divs = [d for d in args.divergences.split(",") if d]
    if not args.json:
        print("| problem | divergence | value | lower bound | certified | nodes | seconds | on expert support "
              "| busier mode (share) |")
        print("|---|---|---|---|---|---|---|---|---|")
    source = (json.loads(line) for line in open(args.from_jsonl)) if args.from_jsonl else rows(args.time_limit, divs)
    for r in source:
        if args.json:
            print(json.dumps(r), flush=True)
            continue
        mode = f"{r['mode']} ({r['share']:.3f})" if "mode" in r else "–"
        if r["divergence"] == "(expert)":
            print(f"| {r['problem']} | (expert) | | | | | | {r['on_support']:.3f} | {mode} |", flush=True)
            continue
        cert = "yes" if r["certified"] else f"no ({r['stopped']})"
        print(f"| {r['problem']} | {r['divergence']} | {r['value']:.6g} | {r['lower_bound']:.6g} | {cert} "
              f"| {r['nodes']} | {r['seconds']:.1f} | {r['on_support']:.3f} | {mode} |", flush=True)


if __name__ == "__main__":
    main()
