"""Hypothesis strategies for distributions, MDPs and policies (needs the ``test`` extra).

Shipped inside the package, as dit does, so that users' own property tests can
draw the same objects.  Floats are drawn with ``allow_subnormal=False``:
subnormal probabilities make ratios overflow and test float64 rounding rather
than the mathematics.  Exact zeros are drawn on purpose (``zeros=True``): they
are where divergences hit their boundary cases.
"""

from __future__ import annotations

import numpy as np
from hypothesis import strategies as st

from .mdp import FiniteMDP

__all__ = ["distributions", "distribution_pairs", "mdps", "policies", "mdp_with_policies"]

_WEIGHT = st.floats(min_value=1e-3, max_value=1.0, allow_nan=False, allow_infinity=False, allow_subnormal=False)


@st.composite
def _simplex(draw: st.DrawFn, n: int, zeros: bool) -> np.ndarray:
    w = np.array(draw(st.lists(_WEIGHT, min_size=n, max_size=n)))
    if zeros and n > 1:
        mask = np.array(draw(st.lists(st.booleans(), min_size=n, max_size=n)))
        if mask.all():
            mask[draw(st.integers(0, n - 1))] = False
        w = np.where(mask, 0.0, w)
    return w / w.sum()


def distributions(n: int, *, zeros: bool = True) -> st.SearchStrategy[np.ndarray]:
    """Probability vectors of length ``n`` (entries may be exactly zero if ``zeros``)."""
    return _simplex(n, zeros)


@st.composite
def distribution_pairs(draw: st.DrawFn, max_size: int = 6, *, zeros: bool = True) -> tuple[np.ndarray, np.ndarray]:
    """Two probability vectors ``(p, q)`` over the same outcomes."""
    n = draw(st.integers(1, max_size))
    return draw(distributions(n, zeros=zeros)), draw(distributions(n, zeros=zeros))


@st.composite
def mdps(draw: st.DrawFn, max_states: int = 3, max_actions: int = 3, max_horizon: int = 3,
         *, zeros: bool = True) -> FiniteMDP:
    """Small random MDPs (sizes from 1 up to the bounds), sparse transitions if ``zeros``."""
    S = draw(st.integers(1, max_states))
    A = draw(st.integers(1, max_actions))
    T = draw(st.integers(1, max_horizon))
    P = np.array([[draw(distributions(S, zeros=zeros)) for _ in range(A)] for _ in range(S)])
    rho0 = draw(distributions(S, zeros=zeros))
    return FiniteMDP(P, rho0, T, name="hypothesis")


@st.composite
def policies(draw: st.DrawFn, mdp: FiniteMDP, n: int | None = None, *, zeros: bool = True) -> np.ndarray:
    """A policy ``pi[s, a]`` (``n is None``) or a batch ``pi[n, s, a]`` for ``mdp``."""
    def one() -> np.ndarray:
        return np.array([draw(distributions(mdp.n_actions, zeros=zeros)) for _ in range(mdp.n_states)])
    return one() if n is None else np.stack([one() for _ in range(n)])


@st.composite
def mdp_with_policies(draw: st.DrawFn, n: int = 2, max_states: int = 3, max_actions: int = 3,
                      max_horizon: int = 3, *, zeros: bool = True) -> tuple[FiniteMDP, np.ndarray]:
    """An MDP and a batch of ``n`` policies for it."""
    mdp = draw(mdps(max_states, max_actions, max_horizon, zeros=zeros))
    return mdp, draw(policies(mdp, n, zeros=zeros))
