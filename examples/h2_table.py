"""H2 across settings: mean relative bias of the estimates for kl, rkl and js.

The paper's H2: "the sample-based estimator for KL and JS underestimates the
divergence more than RKL".  For each environment, estimator and sample size N
this prints the mean relative bias (estimate mean - truth) / truth over the
policies evaluated, for all of them and for the preferred ones (an estimate in
the lowest 1% of estimates), the mean gap between normalised estimate and
normalised truth (each divided by its largest value over the policies, as in
the paper's figure), and the verdict: H2 holds when both kl's and js's mean
relative bias are more negative than rkl's.  Infinite estimates (zero counts under the tabular
class) are counted separately.

Run: ``python examples/h2_table.py [--quick]`` (prints a markdown table).
"""

from __future__ import annotations

import argparse
import itertools
import math

from tabular_fdiv import bandit, gridworld
from tabular_fdiv.paper.h2 import h2_experiment, h2_summary


def fmt(x: float) -> str:
    return "n/a" if math.isnan(x) else f"{x:+.3f}"


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--quick", action="store_true")
    args = ap.parse_args()
    envs = {"bandit": bandit(), "gridworld": gridworld()}
    Ns = [100] if args.quick else [100, 1000, 10000]
    estimators = ["tabular", "bounded"] if args.quick else ["tabular", "bounded", "fgan"]
    R = 5 if args.quick else 20
    print("| env | estimator | N | kl bias (all / preferred) | rkl bias | js bias | normalised gap kl / rkl / js "
          "| infinite kl / rkl / js | H2 (all) |")
    print("|---|---|---|---|---|---|---|---|---|")
    for (env, pb), est, N in itertools.product(envs.items(), estimators, Ns):
        if env == "gridworld" and est != "tabular" and N > 1000 and args.quick:
            continue
        res = h2_experiment(pb, samples=N, repeats=R, estimator=est, seed=0,
                            max_policies=20 if args.quick else 60, **({"steps": 300} if est == "fgan" else {}))
        s = h2_summary(res)
        b = {k: s[k]["mean_relative_bias"] for k in ("kl", "rkl", "js")}
        holds = "holds" if b["kl"] < b["rkl"] and b["js"] < b["rkl"] else "does not hold"  # never nan: limits
        cell = {k: f"{fmt(s[k]['mean_relative_bias'])} / {fmt(s[k]['preferred_mean_relative_bias'])}"
                for k in ("kl", "rkl", "js")}
        inf = " / ".join(str(s[k]["infinite_estimates"]) for k in ("kl", "rkl", "js"))
        gap = " / ".join(fmt(s[k]["normalised_gap"]) for k in ("kl", "rkl", "js"))
        print(f"| {env} | {est} | {N} | {cell['kl']} | {cell['rkl']} | {cell['js']} | {gap} | {inf} | {holds} |")


if __name__ == "__main__":
    main()
