"""The array libraries behind the formulas: numpy/scipy, the array API (torch), and cvxpy (imported lazily)."""

from __future__ import annotations

import math
from typing import Any

import numpy as np

__all__ = ["LOG2", "NUMPY_NS", "namespace_of", "cvxpy_module", "cvx_power", "expit", "log_expit", "softmax",
           "wrightomega"]

LOG2 = math.log(2.0)


# scipy.special costs a large part of a second to import and most evaluations never reach it (the rows call
# it only where a ratio is too wide for the direct formula, in conjugates and in activations): these are
# scipy's own functions, imported on their first call.
def expit(x: Any) -> Any:
    """:func:`scipy.special.expit`, scipy imported on first use."""
    from scipy.special import expit as f

    return f(x)


def log_expit(x: Any) -> Any:
    """:func:`scipy.special.log_expit`, scipy imported on first use."""
    from scipy.special import log_expit as f

    return f(x)


def softmax(x: Any, axis: Any = None) -> Any:
    """:func:`scipy.special.softmax`, scipy imported on first use."""
    from scipy.special import softmax as f

    return f(x, axis=axis)


def wrightomega(x: Any) -> Any:
    """:func:`scipy.special.wrightomega`, scipy imported on first use."""
    from scipy.special import wrightomega as f

    return f(x)


class _NumpyNS:
    """The numpy/scipy versions of the elementary functions the formulas use (warning-free)."""

    log, exp, log1p, expm1, sqrt, tanh = np.log, np.exp, np.log1p, np.expm1, np.sqrt, np.tanh
    maximum, where, pow = staticmethod(np.maximum), staticmethod(np.where), staticmethod(np.power)
    log_expit = staticmethod(log_expit)

    @staticmethod
    def identity(v: Any) -> Any:
        return np.asarray(v, dtype=float) * 1.0


class _ArrayAPINS:
    """The same functions for any array-API namespace (torch through array_api_compat)."""

    def __init__(self, xp: Any) -> None:
        self.xp = xp
        for name in ("log", "exp", "log1p", "expm1", "sqrt", "tanh", "pow"):
            setattr(self, name, getattr(xp, name))

    def maximum(self, x: Any, c: float) -> Any:
        return self.xp.where(x > c, x, self.xp.full_like(x, c))

    def where(self, cond: Any, x: Any, y: Any) -> Any:
        xp = self.xp
        ref = x if not isinstance(x, (int, float)) else y
        as_arr = lambda z: z if not isinstance(z, (int, float)) else xp.full_like(ref, z)
        return xp.where(cond, as_arr(x), as_arr(y))

    def log_expit(self, v: Any) -> Any:  # log(1 / (1 + e^-v)) = -log(1 + e^-v), stable
        return -self.xp.logaddexp(self.xp.zeros_like(v), -v)

    @staticmethod
    def identity(v: Any) -> Any:
        return v


NUMPY_NS = _NumpyNS()


def namespace_of(x: Any) -> Any:
    """The elementary functions for ``x``'s array library: numpy/scipy, or the array API (torch).

    The registry's ``f_star`` and ``g_f`` go through this, so the same formula
    serves the tabular code (numpy) and the torch discriminator of
    :mod:`tabular_fdiv.mujoco.training`; array_api_compat is imported only for non-numpy input.
    """
    if isinstance(x, (np.ndarray, np.generic, float, int)):
        return NUMPY_NS
    from array_api_compat import array_namespace

    return _ArrayAPINS(array_namespace(x))


def cvxpy_module() -> Any:
    """cvxpy, imported on first use (it is a dependency, but slow to import)."""
    import cvxpy

    return cvxpy


def cvx_power(v: Any, e: float) -> Any:
    """``v ** e`` as an exact cone (no rational approximation of the exponent)."""
    cp = cvxpy_module()
    if e == 0.5:
        return cp.sqrt(v)
    if e == 2.0:
        return cp.square(v)
    if e == -1.0:
        return cp.inv_pos(v)
    return cp.power(v, e, approx=False)
