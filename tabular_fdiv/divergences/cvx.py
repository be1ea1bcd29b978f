"""Divergences as convex programs: ``D_f(p, q)`` as a DCP expression of the learner's ``q``, ``p`` constant.

``D_f(p, q)`` with the expert's ``p`` fixed is a convex function of the learner's
``q`` for every f (the perspective ``q f(p/q)`` is jointly convex).  Each record's
``cvx_perspective`` writes the terms with ``p > 0`` as a DCP expression of an
affine cvxpy expression ``q`` (constants included, so the value is the divergence
itself); the terms with ``p = 0`` are ``q f(0+)``: linear, or the constraint
``q = 0`` where ``f(0+) = inf``.  Where ``q -> 0 < p`` each form tends to
``p f'(inf)`` (``inf`` through the domain of ``log``, ``inv_pos`` or a negative
power).  Tested equal to the numpy formulas.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from ..errors import FdivError
from .backends import cvxpy_module
from .record import Array, Divergence
from .registry import DIVERGENCES, get_divergence

__all__ = ["perspective_cvx"]


def perspective_cvx(div: str | Divergence, p: Array, q: Any) -> tuple[Any, list[Any]]:
    """``D_f(p, q)`` as a DCP expression of the learner's ``q`` for a constant expert ``p``.

    Args:
        div: a registry name or record (parameterised rows included).
        p: the expert's distribution (any non-negative masses), 1-D, constant.
        q: an affine cvxpy expression of the same shape (the learner).

    Returns:
        ``(expression, constraints)``: the scalar convex expression equal to
        ``sum q f(p / q)`` (boundary limits included), and the constraints
        ``q = 0`` on the entries with ``p = 0`` where ``f(0+) = inf`` (``rkl``,
        ``neyman``, ``jeffreys``, ``alpha`` with ``alpha < 0``): add them to the program.

    Raises:
        FdivError: a record without a ``cvx_perspective``, or
            ``p`` not 1-D, negative or of another shape than ``q``.
    """
    d = get_divergence(div)
    form = d.cvx_perspective
    if form is None:
        known = ", ".join(k for k, e in DIVERGENCES.items() if e.cvx_perspective is not None)
        raise FdivError(f"divergence: {d.key!r} has no DCP perspective (no cvx_perspective; known: {known})")
    p = np.asarray(p, dtype=float)
    if p.ndim != 1 or tuple(q.shape) != p.shape:
        raise FdivError(f"perspective: p must be 1-D with the shape of q {tuple(q.shape)}, got {p.shape}")
    if not np.all(np.isfinite(p)) or np.any(p < 0):
        raise FdivError("perspective: p must be finite and non-negative")
    cp = cvxpy_module()
    on, off = np.flatnonzero(p > 0), np.flatnonzero(p == 0)
    expr: Any = cp.Constant(0.0)
    constraints: list[Any] = []
    if on.size:
        expr = expr + p[on] @ form(cp.multiply(1.0 / p[on], q[on]))
    if off.size:
        if math.isinf(d.f_at_zero):
            constraints.append(q[off] == 0)
        elif d.f_at_zero != 0.0:
            expr = expr + d.f_at_zero * cp.sum(q[off])
    return expr, constraints
