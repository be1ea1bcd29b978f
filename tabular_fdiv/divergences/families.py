"""The registry's parameterised families: ``js_weighted`` (weight ``pi``) and Amari's ``alpha`` (order ``a``).

Each family is a function of its parameter returning a :class:`Divergence`,
registered in :data:`~tabular_fdiv.divergences.FAMILIES` so that
``alpha=2`` and ``js_weighted=0.3`` are registry names.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import numpy as np

from ..errors import FdivError
from ..inputs import number
from .backends import cvxpy_module, cvx_power, expit, namespace_of
from .record import AlphaSum, Array, Divergence, Formula, Interval, Ratio

__all__ = ["Family", "js_weighted", "alpha_divergence", "check_param"]


@dataclass(frozen=True)
class Family:
    """A parameterised row: ``name=value`` in a divergence spec calls ``make(value)``.

    Attributes:
        name: the family's registry name (also the ``name`` of every record it makes).
        make: ``make(value) -> Divergence``; raises :class:`FdivError` for a bad value.
        parameter: the parameter's name (``alpha``, ``pi``).
        default: the parameter of the family's default row (registered under ``name``).
    """

    name: str
    make: Callable[[float], Divergence]
    parameter: str
    default: float


def js_weighted(pi: float = 0.5) -> Divergence:
    """The pi-weighted Jensen-Shannon divergence ``pi KL(p||m) + (1-pi) KL(q||m)``.

    ``m = pi p + (1 - pi) q`` and ``f(u) = pi u log u - m(u) log m(u)`` with
    ``m(u) = pi u + 1 - pi``; ``pi = 1/2`` is the textbook JS (``js / 2``).

    Args:
        pi: the weight of ``p``, strictly between 0 and 1.
    """
    pi = check_param("js_weighted", "pi", pi, lo=0.0, hi=1.0)
    c = 1.0 - pi
    top = -pi * math.log(pi)  # sup of the range of f'

    def f(u: Array) -> Array:
        m = pi * u + c
        return pi * u * np.log(u) - m * np.log(m)

    log_pi, log_c = math.log(pi), math.log(c)

    def terms(r: Ratio) -> Array:
        # q f(u) = pi p log(p / M) + c q log(q / M), M = pi p + c q; the logs as log1p of small arguments
        out = -(pi * r.ps * r.log1p_inv(c) + c * r.qs * r.log1p_dir(pi))
        return r.patch_wide(out, lambda p, q, L: -(pi * p * np.logaddexp(log_pi, log_c - L)
                                                   + c * q * np.logaddexp(log_pi + L, log_c)))

    def cvx_perspective(v: Any) -> Any:  # v f(1/v) = pi KL(1 || m) + c KL(v || m), m = pi + c v
        cp = cvxpy_module()
        m = pi + c * v
        return pi * cp.rel_entr(1.0, m) + c * cp.rel_entr(v, m)

    return Divergence(
        name="js_weighted",
        key="js_weighted" if pi == 0.5 else f"js_weighted={pi:g}",
        title=f"weighted Jensen-Shannon (pi = {pi:g})",
        f=f,
        f_star=lambda t: c * (math.log(c) - namespace_of(t).log1p(-pi * namespace_of(t).exp(t / pi))),
        f_star_prime=lambda t: c * np.exp(t / pi) / (1.0 - pi * np.exp(t / pi)),
        g_f_prime=lambda v: pi * expit(-np.asarray(v, dtype=float)),
        f_star_cvx=lambda t: c * math.log(c) - c * cvxpy_module().log(1.0 - pi * cvxpy_module().exp(t / pi)),
        f_prime=lambda u: np.where(u < 1.0, pi * (np.log(u) - np.log(pi * u + c)),
                                   -pi * np.log1p(c * (1.0 / np.maximum(u, 1.0) - 1.0))),
        g_f=lambda v: top + pi * namespace_of(v).log_expit(v),
        f_star_domain=Interval(-math.inf, top),
        f_at_zero=-c * math.log(c),
        f_prime_at_zero=-math.inf,
        f_prime_at_inf=top,
        perspective=terms,
        f_prime_log=lambda L: -pi * np.logaddexp(log_pi, log_c - L),
        cvx_perspective=cvx_perspective,
        params=(("pi", pi),),
    )


#: The alpha family's domain: ``|alpha| <= ALPHA_MAX`` (``alpha=1e300`` is refused, not computed as 0).
ALPHA_MAX = 1e6


def alpha_divergence(alpha: float = 0.5) -> Divergence:
    """Amari's alpha-divergence, ``f(u) = (u^a - 1 - a (u - 1)) / (a (a - 1))``.

    ``a -> 1`` is ``kl`` and ``a -> 0`` is ``rkl`` (both excluded: use those rows);
    ``a = 1/2`` is ``2 * hellinger``, ``a = 2`` is ``pearson / 2``.

    Args:
        alpha: the order ``a``, finite, not 0 or 1.
    """
    a = check_param("alpha", "alpha", alpha)
    # the parameter's domain, |a| <= ALPHA_MAX: beyond it a (a - 1) and u^a leave float range (0 or nan, not D_f)
    number("alpha", a, lo=-ALPHA_MAX, hi=ALPHA_MAX)
    if a in (0.0, 1.0):
        raise FdivError(f"alpha: the order must not be 0 or 1 (use rkl or kl), got {float(alpha)!r}")
    den = a * (a - 1.0)
    f_star, star_cvx = _alpha_conjugate(a)
    if a > 1:
        domain = Interval(-math.inf, math.inf)
        g_f: Formula = lambda v: namespace_of(v).identity(v)
        g_prime: Formula = lambda v: np.ones_like(np.asarray(v, dtype=float))
        at_zero, slope_zero, slope_inf = 1.0 / a, -1.0 / (a - 1.0), math.inf
    else:
        top = 1.0 / (1.0 - a)
        domain = Interval(-math.inf, top, hi_closed=a < 0)
        g_f = lambda v: -top * namespace_of(v).expm1(-v)
        g_prime = lambda v: top * np.exp(-np.asarray(v, dtype=float))
        at_zero = 1.0 / a if a > 0 else math.inf
        slope_zero, slope_inf = -math.inf, top

    return Divergence(
        name="alpha",
        key="alpha" if a == 0.5 else f"alpha={a:g}",
        title=f"alpha-divergence (alpha = {a:g})",
        f=lambda u: (np.power(u, a) - 1.0 - a * (u - 1.0)) / den,
        f_star=f_star,
        f_star_prime=lambda t: np.power(np.maximum(1.0 + (a - 1.0) * t, 0.0), 1.0 / (a - 1.0)) if a > 1
        else np.power(1.0 + (a - 1.0) * t, 1.0 / (a - 1.0)),
        g_f_prime=g_prime,
        f_star_cvx=star_cvx,
        f_prime=lambda u: (np.power(u, a - 1.0) - 1.0) / (a - 1.0),
        g_f=g_f,
        f_star_domain=domain,
        f_at_zero=at_zero,
        f_prime_at_zero=slope_zero,
        f_prime_at_inf=slope_inf,
        perspective=_alpha_terms(a),
        f_prime_log=lambda L: np.expm1((a - 1.0) * L) / (a - 1.0),
        # v^(1-a) is concave for 0 < a < 1 (divided by a (a - 1) < 0), convex for a < 0 or a > 1
        cvx_perspective=lambda v: (cvx_power(v, 1.0 - a) - (1.0 - a) * v - a) / den,
        trajectory=AlphaSum(a, den),
        params=(("alpha", a),),
    )


def _alpha_conjugate(a: float) -> tuple[Formula, Callable[[Any], Any]]:
    """The alpha family's conjugate ``f*(t) = ((1 + (a - 1) t)_+^(a / (a - 1)) - 1) / a``: numpy/array API, cvxpy."""
    expo = a / (a - 1.0)

    def f_star(t: Array) -> Array:
        xp = namespace_of(t)
        y = 1.0 + (a - 1.0) * t
        val = (xp.pow(xp.maximum(y, 0.0), a / (a - 1.0)) - 1.0) / a
        return xp.where(y > 0, val, -1.0 / a) if a > 1 else val

    def star_cvx(t: Any) -> Any:
        cp = cvxpy_module()
        y = 1.0 + (a - 1.0) * t
        if a > 1:  # convex power of the positive part
            return (cp.power(cp.pos(y), expo) - 1.0) / a
        if a > 0:  # negative exponent: convex on y > 0
            return (cp.power(y, expo) - 1.0) / a
        return (cp.power(y, expo) - 1.0) / a  # exponent in (0, 1), concave, divided by a < 0

    return f_star, star_cvx


def _alpha_terms(a: float) -> Callable[[Ratio], Array]:
    """The alpha family's exact perspective ``q f(p / q)`` on a :class:`Ratio`."""
    den = a * (a - 1.0)

    def far(p: Array, q: Array, L: Array) -> Array:
        # (p^a q^(1-a) - a p - (1-a) q) / den with p^a q^(1-a) / |den| from logs: divided before the exp, so
        # a term that fits a float (e.g. a = 2, p = 0.75, q = 2.2e-309: 1.26e308) does not overflow on the way
        with np.errstate(over="ignore"):
            big = np.exp(np.log(q) + a * L - math.log(abs(den)))
        return math.copysign(1.0, den) * big - (a * p + (1.0 - a) * q) / den

    def terms(r: Ratio) -> Array:
        # q f(u) = (q (u^a - 1) - a (p - q)) / den with q (u^a - 1) = q expm1(a L): one order less
        # cancellation near u = 1 than u^a - 1 - a (u - 1), and exact on the wide entries (L is);
        # where expm1(a L) alone overflows, q e^(aL) = p^a q^(1-a) from logs.
        P, Q = r.ps, r.qs
        L = r.log_u
        e = np.expm1(a * L)
        out = np.asarray(Q * e)  # an array also for 0-d inputs
        out -= a * r.diff
        out /= den
        big = np.isinf(e)
        if big.any():
            out[big] = far(P[big], Q[big], L[big])
        return out

    return terms


def check_param(family: str, pname: str, value: float, lo: float | None = None,
                hi: float | None = None) -> float:
    """``value`` as a finite float (in ``(lo, hi)`` where both are given), else ``FAMILY: parameter ...`` errors."""
    shown = value.item() if isinstance(value, np.generic) else value  # 0.9, not np.float64(0.9)
    if isinstance(value, bool):
        raise FdivError(f"{family}: parameter {pname} must be a number, got {shown!r}")
    try:
        v = float(value)
    except (TypeError, ValueError):
        raise FdivError(f"{family}: parameter {pname} must be a number, got {shown!r}") from None
    if not math.isfinite(v):
        raise FdivError(f"{family}: parameter {pname} must be finite, got {shown!r}")
    if lo is not None and hi is not None and not lo < v < hi:
        raise FdivError(f"{family}: parameter {pname} must lie in ({lo:g}, {hi:g}), got {shown!r}")
    return v


#: The families, by name.
FAMILY_ROWS = (Family("js_weighted", js_weighted, "pi", 0.5), Family("alpha", alpha_divergence, "alpha", 0.5))
