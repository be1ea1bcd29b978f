"""Re-fit the product cost model of :mod:`tabular_fdiv.occupancy` from timings of both paths.

Times ``state_per_time(..., product=path)`` for ``shared`` and ``per_policy``
on dense MDPs (S = 9..1,000, n = 1..1,024 policies) and sparse ones (S = 10^2..10^5,
10 successors, n = 1 and 8), interleaved, best of ``--repeat``, with BLAS pinned to
one thread (threadpoolctl), then fits each path's constants by non-negative least
squares on relative error over the features of :func:`~tabular_fdiv.occupancy.cost_features`
and prints them as the ``_COSTS`` literal to paste into ``occupancy.py``.

Run: ``python benchmarks/fit_costs.py [--repeat 3] [--quick]`` (about a minute; ``--quick`` seconds).
"""

from __future__ import annotations

import argparse
import time

import numpy as np
from scipy.optimize import nnls
from threadpoolctl import threadpool_limits

from tabular_fdiv.occupancy import cost_features, state_per_time
from tabular_fdiv.problems.random_mdps import random_mdp, random_sparse_mdp

PATHS = ("shared", "per_policy")


def grid(quick: bool) -> list[tuple[bool, int, int, int]]:
    """(sparse, S, n, T) cases; T shrinks with the work so every case runs in well under a second."""
    dense = [(False, S, n, T) for S in (9, 30, 100, 300, 1000) for n in (1, 16, 256, 1024)
             for T in ((10, 100) if S * n <= 10_000 else (10, 20)) if S * S * n <= 3e7]
    sparse = [(True, S, n, 100 if S <= 10_000 else 10) for S in (100, 1000, 10_000, 100_000) for n in (1, 8)
              if S * n <= 2e5]
    cases = dense + sparse
    return cases[::3] if quick else cases


def measure(cases: list[tuple[bool, int, int, int]], repeat: int) -> list[dict]:
    rng = np.random.default_rng(0)
    rows = []
    for sparse, S, n, T in cases:
        m = random_sparse_mdp(rng, S, 4, T, successors=10) if sparse else random_mdp(rng, S, 4, T)
        pis = rng.dirichlet(np.ones(4), (n, S))
        best = {p: float("inf") for p in PATHS}
        ref = state_per_time(m, pis, product="shared")
        assert np.abs(state_per_time(m, pis, product="per_policy") - ref).max() <= 1e-12
        for _ in range(repeat):  # interleaved
            for p in PATHS:
                t0 = time.perf_counter()
                state_per_time(m, pis, product=p)
                best[p] = min(best[p], time.perf_counter() - t0)
        rows.append({"sparse": sparse, "S": S, "n": n, "T": T, "mdp": m, "seconds": best})
    return rows


def fit(rows: list[dict]) -> dict[tuple[bool, str], tuple[float, ...]]:
    out = {}
    for sparse in sorted({r["sparse"] for r in rows}):
        for p in PATHS:
            sel = [r for r in rows if r["sparse"] == sparse]
            X = np.array([cost_features(r["mdp"], r["n"], r["T"])[p] for r in sel], dtype=float)
            y = np.array([r["seconds"][p] for r in sel])
            coef, _ = nnls(X / y[:, None], np.ones(len(sel)))  # relative error
            out[(sparse, p)] = tuple(float(c) for c in coef)
    return out


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeat", type=int, default=3)
    ap.add_argument("--quick", action="store_true")
    ap.add_argument("--only", choices=("dense", "sparse"), help="measure and fit one storage kind only")
    args = ap.parse_args()
    cases = [c for c in grid(args.quick) if args.only is None or c[0] == (args.only == "sparse")]
    with threadpool_limits(1, user_api="blas"):
        rows = measure(cases, args.repeat)
    for r in rows:
        s = r["seconds"]
        print(f"{'sparse' if r['sparse'] else 'dense '} S={r['S']:>6} n={r['n']:>5} T={r['T']:>3}: "
              f"shared {s['shared'] * 1e3:9.3f} ms, per_policy {s['per_policy'] * 1e3:9.3f} ms")
    print("_COSTS = {")
    for key, coef in fit(rows).items():
        print(f"    {key!r}: ({', '.join(f'{c:.3g}' for c in coef)}),")
    print("}")


if __name__ == "__main__":
    main()
