"""Sampling primitives shared by the core modules (no imports from the rest of the package).

:func:`categorical` lives here so that :mod:`~tabular_fdiv.mdp` (next states)
and :mod:`~tabular_fdiv.trajectory` (actions) both draw with it without an
import loop.
"""

from __future__ import annotations

import numpy as np

__all__ = ["categorical"]


def categorical(rng: np.random.Generator, probs: np.ndarray) -> np.ndarray:
    """One draw per row of ``probs[n, k]`` (inverse CDF, vectorised).

    Args:
        rng: the random generator (one uniform per row).
        probs: ``probs[n, k]``, non-negative rows (normalised by their sums).

    Returns:
        ``k_i``, shape (n,), int64.
    """
    cdf = np.cumsum(probs, axis=1)
    u = rng.random(probs.shape[0]) * cdf[:, -1]
    return np.minimum((cdf < u[:, None]).sum(axis=1), probs.shape[1] - 1)
