"""H3 across readings: the share of policy-gradient runs that collapse onto one expert mode.

For the bandit under both readings of the action mapping and for the gridworld,
every algorithm from random initial angles (one per seed), exact and sampled
updates; plus the landscape's local minima (how many, and the kind of the global
one).  Prints markdown tables (the README's).

Run: ``python examples/h3_table.py [--quick]``.
"""

from __future__ import annotations

import argparse

from tabular_fdiv import bandit, gridworld
from tabular_fdiv.learning import landscape
from tabular_fdiv.paper.h3 import h3_experiment

ALGOS = ("rkl-vim", "js-vim", "kl-vim", "rkl-ivim", "bc", "dagger", "dre")


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--quick", action="store_true")
    args = ap.parse_args()
    seeds = 4 if args.quick else 50
    iters = 40 if args.quick else 300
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
    print("| env | mapping | updates | " + " | ".join(ALGOS) + " |")
    print("|---|---|---|" + "---|" * len(ALGOS))
    for env, mapping, pb in settings:
        for exact in (True, False):
            if env == "gridworld" and not exact and args.quick:
                continue
            res = h3_experiment(pb, algos=ALGOS, seeds=seeds if env == "bandit" else max(2, seeds // 2),
                                iterations=iters, exact=exact, mapping=mapping if env == "bandit" else None)
            cells = [f"{res[a]['collapsed']:.0%}" for a in ALGOS]
            print(f"| {env} | {mapping} | {'exact' if exact else 'sampled'} | " + " | ".join(cells) + " |")


if __name__ == "__main__":
    main()
