"""Random MDPs and random policies, dense or sparse, drawn from a numpy Generator."""


from __future__ import annotations

from typing import TYPE_CHECKING

from ..resources import FLOAT, require
from .record import check_eps, check_json_int

if TYPE_CHECKING:  # numpy loads with the first MDP drawn (the problems package is imported by fdiv --help)
    import numpy as np

    from ..mdp import FiniteMDP


def _random_simplex(rng: np.random.Generator, shape: tuple[int, ...], n: int, sparsity: float) -> np.ndarray:
    """Dirichlet(1) rows of length n with entries dropped at rate ``sparsity`` (one always kept)."""
    import numpy as np

    x = rng.dirichlet(np.ones(n), size=shape)
    if sparsity > 0:
        drop = rng.random(x.shape) < sparsity
        np.put_along_axis(drop, rng.integers(n, size=shape)[..., None], False, axis=-1)
        x = np.where(drop, 0.0, x)
        x /= x.sum(axis=-1, keepdims=True)
    return x


def random_mdp(rng: np.random.Generator, n_states: int, n_actions: int, horizon: int, *,
               sparsity: float = 0.0) -> FiniteMDP:
    """A random MDP: Dirichlet(1) transition rows and initial distribution.

    Args:
        rng: the random generator (the only source of randomness).
        n_states, n_actions, horizon: sizes, each >= 1.
        sparsity: probability that an entry is set to zero (one entry per row
            is always kept), in [0, 1).
    """
    for nm, v in (("n_states", n_states), ("n_actions", n_actions), ("horizon", horizon)):
        check_json_int(nm, v, 1)
    sparsity = check_eps("sparsity", sparsity, 0.0, 1.0)
    from ..mdp import FiniteMDP

    P = _random_simplex(rng, (n_states, n_actions), n_states, sparsity)
    rho0 = _random_simplex(rng, (1,), n_states, sparsity)[0]
    return FiniteMDP(P, rho0, horizon, name="random")


def random_sparse_mdp(rng: np.random.Generator, n_states: int, n_actions: int, horizon: int, *,
                      successors: int = 10) -> FiniteMDP:
    """A random sparse MDP: each ``(s, a)`` moves to ``successors`` uniform random states (Dirichlet(1) weights).

    Transitions are CSR ``(S·A, S)`` (draws of the same successor are summed),
    built without a dense array; the start is uniform over the states.
    """
    for nm, v in (("n_states", n_states), ("n_actions", n_actions), ("horizon", horizon),
                  ("successors", successors)):
        check_json_int(nm, v, 1)
    import numpy as np
    import scipy.sparse as sp

    from ..mdp import FiniteMDP

    S, A, k = int(n_states), int(n_actions), int(successors)
    require("n_states", 3.0 * S * A * k * (FLOAT + 8), f"a sparse MDP of {S} x {A} x {k} transitions")
    rows = np.repeat(np.arange(S * A), k)
    cols = rng.integers(0, S, size=S * A * k)
    p = rng.dirichlet(np.ones(k), size=S * A).ravel()
    P = sp.csr_array((p, (rows, cols)), shape=(S * A, S))
    return FiniteMDP(P, np.full(S, 1.0 / S), horizon, name="random-sparse")


def random_policies(rng: np.random.Generator, mdp: FiniteMDP, n: int, *, sparsity: float = 0.0) -> np.ndarray:
    """``n`` random stochastic policies ``pi[n, s, a]`` (Dirichlet(1) rows, optional zeros)."""
    return _random_simplex(rng, (n, mdp.n_states), mdp.n_actions, check_eps("sparsity", sparsity, 0.0, 1.0))


