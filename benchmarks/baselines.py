"""The simple loops a user would write, shared by the benchmark scripts (run.py, kernel.py)."""

from __future__ import annotations

from typing import Any

import numpy as np


def numpy_ppi_loop(P: np.ndarray, rho0: np.ndarray, pi: np.ndarray, T: int) -> np.ndarray:
    """The strongest simple dense baseline: form ``P_pi`` once, then ``T`` vector-matrix products."""
    P_pi = np.einsum("sa,sat->st", pi, P)
    out = np.empty((T + 1, rho0.size))
    out[0] = rho0
    for t in range(T):
        out[t + 1] = out[t] @ P_pi
    return out


def scipy_ppi_loop(flat: Any, rho0: np.ndarray, pi: np.ndarray, T: int) -> np.ndarray:
    """The strongest simple sparse baseline: ``P_pi^T = (D_pi P)^T`` in scipy.sparse once, then ``T`` products."""
    import scipy.sparse as sparse

    S, A = pi.shape
    D = sparse.csr_array((pi.ravel(), (np.repeat(np.arange(S), A), np.arange(S * A))), shape=(S, S * A))
    P_piT = (D @ sparse.csr_array(flat)).T.tocsr()
    out = np.empty((T + 1, S))
    out[0] = rho0
    for t in range(T):
        out[t + 1] = P_piT @ out[t]
    return out
