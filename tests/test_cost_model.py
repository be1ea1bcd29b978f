"""The product cost model (issue 26 item 2): on a grid of sizes, the path it chooses is within 10% of the faster.

Each case times both paths of :func:`~tabular_fdiv.occupancy.state_per_time` (``shared`` and ``per_policy``)
interleaved, best of several rounds, with BLAS on one thread (the setting the constants were fitted in).  On a
shared machine a round can be slowed by another process: a case that misses the 10% is measured again (more
rounds, best of all: a best-of time only falls with more rounds) before it fails.  Timing, so marked ``slow``
(``pytest -m slow tests/test_cost_model.py``), kept out of the default suite with the benchmark runner.
"""

from __future__ import annotations

import time

import numpy as np
import pytest
from threadpoolctl import threadpool_limits

from tabular_fdiv.occupancy import choose_product, state_per_time
from tabular_fdiv.problems.random_mdps import random_mdp, random_sparse_mdp

#: The chosen path may take at most this much longer than the faster one.
WITHIN = 1.10
PATHS = ("shared", "per_policy")

#: (sparse, S, n policies, T): dense S = 9..300 and sparse S = 10^2..10^4, one policy and batches; T keeps
#: every case's call within tens of milliseconds.
GRID = [(False, 9, 1, 100), (False, 9, 256, 100), (False, 30, 16, 100), (False, 100, 1, 100),
        (False, 100, 256, 20), (False, 300, 1, 50), (False, 300, 16, 10),
        (True, 100, 1, 100), (True, 1000, 1, 100), (True, 1000, 8, 50), (True, 10_000, 1, 20)]


def _best(mdp, pis, rounds: int, best: dict[str, float]) -> dict[str, float]:
    for _ in range(rounds):
        for path in PATHS:
            t0 = time.perf_counter()
            state_per_time(mdp, pis, product=path)
            best[path] = min(best[path], time.perf_counter() - t0)
    return best


@pytest.mark.slow
@pytest.mark.parametrize("sparse, S, n, T", GRID, ids=[f"{'sparse' if c[0] else 'dense'}-S{c[1]}-n{c[2]}"
                                                        for c in GRID])
def test_chosen_path_is_within_10_percent_of_the_faster(rng, sparse: bool, S: int, n: int, T: int) -> None:
    m = random_sparse_mdp(rng, S, 4, T, successors=10) if sparse else random_mdp(rng, S, 4, T)
    pis = rng.dirichlet(np.ones(4), (n, S))
    chosen = choose_product(m, n, T)
    np.testing.assert_allclose(state_per_time(m, pis, product="shared"), state_per_time(m, pis, product="per_policy"),
                               rtol=1e-12, atol=1e-12)
    best = {p: float("inf") for p in PATHS}
    with threadpool_limits(1, user_api="blas"):
        for rounds in (5, 10, 20, 40):
            best = _best(m, pis, rounds, best)
            if best[chosen] <= WITHIN * min(best.values()):
                break
    assert best[chosen] <= WITHIN * min(best.values()), (
        f"chose {chosen}: {best[chosen] * 1e3:.3f} ms, the other path "
        f"{min(v for k, v in best.items() if k != chosen) * 1e3:.3f} ms")
