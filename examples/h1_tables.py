"""H1's two tables of the README under the defaults: the bandit's A, B, M at eps0 = 0.28 and the gridworld's
optima, by enumeration (state-action level, the paper's objective), what ``fdiv enumerate`` prints.

For the bandit: every divergence of A, B and M, the optimum (with its ties) and the paper's label, and the
optima under the other control-noise models.  For the gridworld: each optimum's name (grid rows of the
chosen actions' first letters), its ties, its action at the start and at the centre, and its average mass
on the centre against the expert's.

Run: ``python examples/h1_tables.py bandit|gridworld``.
"""

from __future__ import annotations

import argparse

from tabular_fdiv import bandit, gridworld
from tabular_fdiv.problems.gridworld import GRID_ACTIONS
from tabular_fdiv.analysis.evaluate import evaluate_class
from tabular_fdiv.occupancy import state_distribution

#: Table 1 (a) and (b): the paper's optima.
PAPER = {"bandit": {"rkl": "A", "js": "M", "kl": "M"}, "gridworld": {"rkl": "right", "js": "up", "kl": "up"}}
KEYS = ("rkl", "js", "kl")


def _optimum(r, key: str) -> str:
    names = r.names
    first = names[r.optimal[key]]
    others = [names[i] for i in r.ties[key] if names[i] != first]
    return f"**{first}**" + (f" (tied with {', '.join(others)})" if others else "")


def bandit_table(eps: float = 0.28) -> list[str]:
    b = bandit(eps=eps)
    r = evaluate_class(b, divergences=",".join(KEYS))
    lines = [f"| eps0 = {eps:g} | " + " | ".join(r.names) + " | optimum | paper |",
             "|---|" + "---|" * (len(r.names) + 2)]
    for k in KEYS:
        lines.append(f"| {k} | " + " | ".join(f"{v:.6f}" for v in r.values[k]) +
                     f" | {_optimum(r, k)} | {PAPER['bandit'][k]} |")
    others = []
    for noise in ("uniform_other", "none"):
        ro = evaluate_class(bandit(eps=eps, noise=noise), divergences=",".join(KEYS))
        others.append(f"`--noise {noise}`: " + ", ".join(
            f"{k} {'/'.join(ro.names[i] for i in ro.ties[k])}" for k in KEYS))
    lines += ["", "Optima under the other noise models (ties joined by /): " + "; ".join(others) + "."]
    return lines


def gridworld_table() -> list[str]:
    g = gridworld()
    r = evaluate_class(g, divergences=",".join(KEYS))
    centre, start = g.layout.centre, g.layout.start
    lines = ["| | optimum | start action | centre action | centre mass (expert: "
             f"{state_distribution(g.mdp, g.expert)[centre]:.3f}) | paper |", "|---|---|---|---|---|---|"]
    for k in KEYS:
        i = r.optimal[k]
        mass = state_distribution(g.mdp, g.policies.pi[i])[centre]
        lines.append(f"| {k} | {_optimum(r, k)} | {GRID_ACTIONS[g.policies.choices[i, start]]} | "
                     f"{GRID_ACTIONS[g.policies.choices[i, centre]]} | {mass:.3f} | {PAPER['gridworld'][k]} |")
    return lines


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("table", choices=("bandit", "gridworld"), help="which table")
    print("\n".join(bandit_table() if ap.parse_args().table == "bandit" else gridworld_table()))


if __name__ == "__main__":
    main()
