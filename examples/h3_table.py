"""H3 across readings: exact basins of attraction, and the share of policy-gradient runs that collapse.

First the exact basins (:func:`~tabular_fdiv.paper.h3.h3_basin_study`): for the bandit and the
gridworld's one-dimensional slice, under every reading of :data:`~tabular_fdiv.paper.h3.H3_READINGS`,
the share of initial angles whose exact gradient flow ends collapsed / interpolating / balanced, per
divergence, and the verdict of each H3 statement computed from them.  Then the landscape's local
minima, and every algorithm from random initial angles (one per seed), exact and sampled updates (the
toolkit's family: the softmax executed under control noise), with Wilson 95% intervals on the
collapsed share and the mean share on the busier mode.  Prints markdown tables (the README's).

Run: ``python examples/h3_table.py [--quick]`` (the basin tables are the same in both).
"""

from __future__ import annotations

import argparse

from tabular_fdiv import bandit, gridworld
from tabular_fdiv.analysis.learning import landscape
from tabular_fdiv.paper.h3 import OUTCOME_RULE, basins_markdown, h3_basin_study, h3_experiment

ALGOS = ("rkl-vim", "js-vim", "kl-vim", "rkl-ivim", "bc", "dagger", "dre")


def _cell(r: dict) -> str:
    lo, hi = r["collapsed_ci"]
    return f"{r['collapsed']:.0%} [{lo:.0%}, {hi:.0%}] · {r['mean_share']:.2f}"


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--quick", action="store_true")
    ap.add_argument("--basins", action="store_true", help="only the exact basin tables (the README's; about 1 s)")
    args = ap.parse_args()
    seeds = 4 if args.quick else 50
    iters = 40 if args.quick else 300
    for env in ("bandit", "gridworld"):
        print(f"#### {env}: exact basins of the gradient flow\n")
        print(basins_markdown(h3_basin_study(env)))
        print()
    print(f"Outcome rule: {OUTCOME_RULE}.")
    if args.basins:
        return
    print()
    settings = [("bandit", "abc", bandit()), ("bandit", "acb", bandit()), ("gridworld", "-", gridworld())]
    print("| env | mapping | landscape minima rkl / js / kl (global kind) |")
    print("|---|---|---|")
    for env, mapping, pb in settings:
        res = landscape(pb, mapping=mapping if env == "bandit" else None, points=181 if args.quick else 721)
        cells = []
        for k in ("rkl", "js", "kl"):
            mins = sorted(res.local_minima[k], key=lambda m: m["value"])
            cells.append(f"{len(mins)} ({mins[0]['kind']})")
        print(f"| {env} | {mapping} | {' / '.join(cells)} |")
    print()
    print("Runs: collapsed share [Wilson 95%] · mean share on the busier mode.\n")
    print("| env | mapping | updates | " + " | ".join(ALGOS) + " |")
    print("|---|---|---|" + "---|" * len(ALGOS))
    for env, mapping, pb in settings:
        for exact in (True, False):
            if env == "gridworld" and not exact and args.quick:
                continue
            res = h3_experiment(pb, algos=ALGOS, seeds=seeds if env == "bandit" else max(2, seeds // 2),
                                iterations=iters, exact=exact, mapping=mapping if env == "bandit" else None)
            cells = [_cell(res[a]) for a in ALGOS]
            print(f"| {env} | {mapping} | {'exact' if exact else 'sampled'} | " + " | ".join(cells) + " |")


if __name__ == "__main__":
    main()
