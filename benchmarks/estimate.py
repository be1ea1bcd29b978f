"""Benchmark: H2 estimation on the bandit, kl/rkl/js, N = 10,000, R = 100 (tabular estimator).

Against a per-repetition loop (draw both samples, estimate, repeat) in the same run.
Run: ``python benchmarks/estimate.py [--json]``.
"""

from __future__ import annotations

import argparse
import json
import time

import numpy as np

from tabular_fdiv import bandit
from tabular_fdiv.analysis.estimation import sample_state_actions, tabular_estimate
from tabular_fdiv.paper.h2 import h2_experiment


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--samples", type=int, default=10_000)
    ap.add_argument("--repeats", type=int, default=100)
    ap.add_argument("--json", action="store_true")
    args = ap.parse_args()
    b = bandit()
    N, R = args.samples, args.repeats
    t0 = time.perf_counter()
    h2_experiment(b, samples=N, repeats=R, seed=0)
    t_vec = time.perf_counter() - t0

    def loop() -> None:
        rng = np.random.default_rng(0)
        X = b.mdp.n_states * b.mdp.n_actions
        for _ in range(R):
            s, a = sample_state_actions(b.mdp, b.expert, N, rng)
            pc = np.bincount(s * 3 + a, minlength=X)
            for pi in b.policies.pi:
                s2, a2 = sample_state_actions(b.mdp, pi, N, rng)
                qc = np.bincount(s2 * 3 + a2, minlength=X)
                for d in ("kl", "rkl", "js"):
                    tabular_estimate(d, pc, qc)

    t0 = time.perf_counter()
    loop()
    t_loop = time.perf_counter() - t0
    out = {"samples": N, "repeats": R, "vectorised_s": t_vec, "loop_s": t_loop, "ratio": t_loop / t_vec}
    if args.json:
        print(json.dumps(out, indent=2))
    else:
        print(f"H2 on the bandit, kl/rkl/js, N = {N}, R = {R}: vectorised {t_vec:.3f} s, "
              f"per-repetition loop {t_loop:.3f} s, ratio {t_loop / t_vec:.1f}x")


if __name__ == "__main__":
    main()
