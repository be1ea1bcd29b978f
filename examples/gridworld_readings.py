"""H1 on the gridworld under every reading of the paper's open choices we tried.

For each layout, horizon, slip model and control-noise model: the optimum of
rkl, js and kl over the 65,536 deterministic-with-noise policies (state-action
level), its action at S, and its average mass on the undesirable centre
(against the expert's).  Prints a markdown table (the README's).

Run: ``python examples/gridworld_readings.py [--quick]``.
"""

from __future__ import annotations

import argparse
import itertools

from tabular_fdiv import gridworld
from tabular_fdiv.problems.gridworld import GRID_ACTIONS
from tabular_fdiv.analysis.evaluate import evaluate_class
from tabular_fdiv.occupancy import state_distribution

LAYOUTS = {"centre (S 2,1 -> T 0,1)": ((2, 1), (0, 1)), "corner (S 2,0 -> T 0,2)": ((2, 0), (0, 2))}


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--quick", action="store_true", help="one setting per layout (for the tests)")
    args = ap.parse_args()
    horizons = [6] if args.quick else [4, 6, 8, 10]
    slips = ["random"] if args.quick else ["random", "perpendicular", "stay"]
    noises = ["uniform"] if args.quick else ["uniform", "uniform_other"]
    print("| layout | T | slip | control noise | expert centre mass | rkl: start, centre mass | "
          "js: start, centre mass | kl: start, centre mass |")
    print("|---|---|---|---|---|---|---|---|")
    gap, labels, alike = 0.0, {name: [] for name in LAYOUTS}, {name: [0, 0] for name in LAYOUTS}
    for (layout, (s, t)), T, slip, noise in itertools.product(LAYOUTS.items(), horizons, slips, noises):
        g = gridworld(horizon=T, transition_noise=slip, noise=noise, start=s, terminal=t)
        r = evaluate_class(g, divergences="rkl,js,kl")
        centre = g.layout.centre
        expert_mass = state_distribution(g.mdp, g.expert)[centre]
        cells, starts = [], {}
        for key in ("rkl", "js", "kl"):
            i = r.optimal[key]
            mass = state_distribution(g.mdp, g.policies.pi[i])[centre]
            gap = max(gap, abs(mass - expert_mass))
            starts[key] = {GRID_ACTIONS[g.policies.choices[j, g.layout.start]] for j in r.ties[key]}
            start = GRID_ACTIONS[g.policies.choices[i, g.layout.start]]
            tie = f" (tied x{len(r.ties[key])})" if len(r.ties[key]) > 1 else ""
            cells.append(f"{start}{tie}, {mass:.3f}")
        if starts["rkl"] == {"right"} and starts["js"] == starts["kl"] == {"up"}:
            labels[layout].append(f"T = {T} {slip} {noise}")
        if T == 4:
            alike[layout][0] += len({frozenset(v) for v in starts.values()}) == 1
            alike[layout][1] += 1
        print(f"| {layout} | {T} | {slip} | {noise} | {expert_mass:.3f} | " + " | ".join(cells) + " |")
    n = len(horizons) * len(slips) * len(noises)
    print()
    print(f"Largest |optimum's centre mass - expert's| over the {n * len(LAYOUTS)} readings and the three "
          f"divergences: {gap:.4f}.")
    for layout, hits in labels.items():
        print(f"The paper's labels (rkl starts right, js and kl start up, counting ties) in {len(hits)} of the "
              f"{n} {layout.split()[0]} readings" + (f": {'; '.join(hits)}." if hits else "."))
    for layout, (k, m) in alike.items():
        if m:
            print(f"At T = 4 the three optima start alike (the same start actions, ties included) in {k} of the "
                  f"{m} {layout.split()[0]} readings.")


if __name__ == "__main__":
    main()
