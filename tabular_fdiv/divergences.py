"""The f-divergence registry: one frozen record per divergence, one place per formula.

Argument order follows the paper, ``D_f(p, q) = sum_x q(x) f(p(x) / q(x))`` with
``p`` the expert and ``q`` the learner.  So ``kl`` is KL(expert || learner)
(mode covering, the M-projection) and ``rkl`` is KL(learner || expert) (mode
seeking, the I-projection).  Natural logarithms: every value is in nats.

Each :class:`Divergence` carries

* ``f``: the generator, called only on finite ``u > 0`` (so ``u log u`` needs no
  ``xlogy``);
* ``f_star``: its convex conjugate ``f*(t) = sup_{u >= 0} (t u - f(u))``, called
  only on ``f_star_domain`` (use :meth:`Divergence.conjugate` for the extended
  value, ``+inf`` outside the domain);
* ``f_prime``: the derivative (a subgradient where ``f`` has a kink), ``u > 0``;
* ``g_f``: the output activation of Nowozin et al. (2016), a map from the real
  line into ``f_star_domain``;
* the boundary limits ``f(0+)``, ``f'(0+)`` and ``f'(inf) = lim f(u) / u``, which
  give the exact value where one distribution vanishes;
* ``perspective``: the term ``q f(p / q)`` written in ``p``, ``q`` and the log
  ratio so that it cannot overflow or underflow where the value itself is a
  float (``p log(p/q)``, ``(p - q)^2 / q``, ``p^a q^(1-a)`` as an exponential of
  logs, ...): ``D_f`` is exact for ``q`` down to the subnormals, where
  ``q f(p / q)`` evaluated as written returns ``inf`` once ``p / q`` overflows;
* ``f_prime_log``: ``f'(e^L)`` as a function of the log ratio ``L``, for the
  optimal estimator where ``p / q`` is not a normal float.

The variational lower bound ``E_p[phi] - E_q[f*(phi)]`` has one implementation,
:func:`variational_bound` (tables of probabilities) and its sample-mean twin
:func:`variational_bound_samples` (numpy or torch), with one rule at the boundary.

The conjugates are taken over ``u >= 0`` (the paper's ``f: R+ -> R``).  Where the
f-GAN table writes the conjugate of ``f`` extended to the whole line (``pearson``:
``t + t^2/4`` for every ``t``; ``tv``: domain ``|t| <= 1/2``) the record holds the
exact conjugate over ``u >= 0`` (``pearson``: ``-1`` below ``t = -2``; ``tv``:
``max(t, -1/2)`` for ``t <= 1/2``); the two agree on the range of ``f'`` and so
on the variational optimum.

Conventions fixed by the issue tracker:

* ``js`` is the paper's Table 2 row, ``f(u) = u log u - (u + 1) log((1 + u) / 2)``,
  which is **twice** the textbook Jensen-Shannon divergence;
  ``js_weighted`` with ``pi = 1/2`` is the textbook one (``js / 2``).
* ``gan`` has ``f(1) = -log 4 != 0``: ``D_gan(p, p) = -log 4`` and
  ``D_gan = js - log 4``.
* ``hellinger`` is the *squared* Hellinger distance without the 1/2 factor,
  ``sum (sqrt(p) - sqrt(q))^2`` (range [0, 2]).
* ``alpha`` is Amari's alpha family
  ``f(u) = (u^a - 1 - a (u - 1)) / (a (a - 1))`` for ``a`` not in {0, 1}
  (default ``a = 1/2``, where it equals ``2 * hellinger``).
"""

from __future__ import annotations

from collections.abc import Callable, Iterable
from typing import Any
from dataclasses import dataclass, field
from functools import cached_property
import math

import numpy as np
from scipy.special import expit, log_expit, wrightomega

from .errors import FdivError

__all__ = [
    "Interval",
    "Divergence",
    "Ratio",
    "DIVERGENCES",
    "NAMES",
    "alpha_divergence",
    "js_weighted",
    "get_divergence",
    "parse_divergences",
    "divergence",
    "variational_bound",
    "variational_bound_samples",
    "perspective_cvx",
    "CVX_PERSPECTIVES",
]

Array = np.ndarray
Formula = Callable[[Array], Array]

LOG2 = math.log(2.0)
#: The smallest positive normal float64: a ratio below it has lost precision.
_TINY = float(np.finfo(float).tiny)


@dataclass(frozen=True)
class Interval:
    """A real interval ``lo < t < hi`` with each end open or closed (``inf`` ends are open)."""

    lo: float
    hi: float
    lo_closed: bool = False
    hi_closed: bool = False

    def contains(self, t: Array) -> Array:
        """Boolean mask, same shape as ``t``: which entries lie in the interval."""
        t = np.asarray(t, dtype=float)
        above = (t >= self.lo) if self.lo_closed else (t > self.lo)
        below = (t <= self.hi) if self.hi_closed else (t < self.hi)
        return above & below

    def __str__(self) -> str:
        left = "[" if self.lo_closed else "("
        right = "]" if self.hi_closed else ")"
        return f"{left}{self.lo:g}, {self.hi:g}{right}"


@dataclass(frozen=True)
class Divergence:
    """One f-divergence ``D_f(p, q) = sum q f(p / q)``: its formulas and limits.

    Attributes:
        name: registry name (``kl``, ``rkl``, ``js``, ...).
        f: generator on finite ``u > 0``.
        f_star: convex conjugate, evaluated only inside ``f_star_domain``.
        f_prime: derivative of ``f`` on ``u > 0`` (a subgradient at kinks).
        g_f: activation, real line -> ``f_star_domain``.
        f_star_domain: where ``f_star`` is finite.
        f_at_zero: ``lim_{u -> 0+} f(u)`` (may be ``inf``); the value of a term
            with ``p = 0 < q`` is ``q * f_at_zero``.
        f_prime_at_zero: ``lim_{u -> 0+} f'(u)`` (may be ``-inf``).
        f_prime_at_inf: ``lim_{u -> inf} f(u) / u = lim f'(u)`` (may be ``inf``);
            the value of a term with ``q = 0 < p`` is ``p * f_prime_at_inf``.
        f_star_prime: derivative of ``f*`` inside its domain (the inverse of
            ``f'``): the gradients of the variational objective, no autodiff.
        g_f_prime: derivative of ``g_f``.
        f_star_cvx: ``f*`` as a DCP expression of a cvxpy expression ``t`` (for
            the concave programs of :mod:`tabular_fdiv.analysis.estimation`); ``None``
            where f* has no DCP form (jeffreys).  Tested equal to ``f_star``.
        perspective: ``q f(p / q)`` on the entries of a :class:`Ratio` where
            ``p, q > 0``, in a form that overflows or underflows only where the
            value does (any finite value at the boundary entries, which are
            replaced by the limits).  ``None``: ``q * f(p / q)`` as written, a
            ratio that is not a normal float taken at its limit (a record built
            outside the registry).
        f_prime_log: ``f'(e^L)`` for any real log ratio ``L`` (used where
            ``p / q`` overflows or is subnormal); ``None``: the limits.
        params: the family parameters, e.g. ``(("alpha", 0.5),)``.
        key: the name used in tables and JSON: ``name`` at the default
            parameters, ``name=value`` otherwise.
        title: a human-readable name.
    """

    name: str
    f: Formula
    f_star: Formula
    f_prime: Formula
    g_f: Formula
    f_star_domain: Interval
    f_at_zero: float
    f_prime_at_zero: float
    f_prime_at_inf: float
    title: str
    f_star_prime: Formula | None = None
    g_f_prime: Formula | None = None
    f_star_cvx: Callable[[Any], Any] | None = None
    perspective: Callable[["Ratio"], Array] | None = field(default=None, compare=False)
    f_prime_log: Formula | None = field(default=None, compare=False)
    params: tuple[tuple[str, float], ...] = ()
    key: str = ""
    notes: str = field(default="", compare=False)

    def __post_init__(self) -> None:
        if not self.key:
            object.__setattr__(self, "key", self.name)

    # ------------------------------------------------------------------ values
    def terms(self, p: Array | "Ratio", q: Array | None = None) -> Array:
        """Elementwise ``q f(p / q)`` with the boundary limits, broadcast shape of p, q.

        ``p = q = 0`` gives 0; ``q = 0 < p`` gives ``p * f'(inf)``; ``p = 0 < q``
        gives ``q * f(0+)``.  Where both are positive the term is exact even when
        ``p / q`` overflows float64 or is subnormal (``q = 1e-310``, say): it is
        ``inf`` only where its value is beyond float64.  Never ``nan``, never a
        numpy warning.  Pass a :class:`Ratio` instead of ``(p, q)`` to share the
        ratio between several divergences.
        """
        r = p if isinstance(p, Ratio) else Ratio.of(p, q)
        with _limits():
            if self.perspective is not None:
                out = np.array(self.perspective(r), dtype=float)
            else:
                out = r.q * self.f(r.u)
        if self.perspective is None and r.wide is not None:  # no exact form: the limits
            big = r.wide & (r.p > r.q)
            out[big] = _times(r.p[big], self.f_prime_at_inf)
            small = r.wide & ~big
            out[small] = _times(r.q[small], self.f_at_zero)
        if r.edge is not None:
            out[r.edge] = 0.0
            out[r.only_q] = _times(r.q[r.only_q], self.f_at_zero)
            out[r.only_p] = _times(r.p[r.only_p], self.f_prime_at_inf)
        return out

    def __call__(self, p: Array, q: Array, axis: int | tuple[int, ...] | None = -1) -> Array:
        """``D_f(p, q)`` summed over ``axis`` (``None``: over everything).

        ``p`` is the expert, ``q`` the learner; both broadcast.  Returns ``inf``
        where the divergence is infinite, never ``nan``.
        """
        return _sum(self.terms(p, q), axis)

    def of_ratio(self, r: "Ratio", axis: int | tuple[int, ...] | None = -1) -> Array:
        """``D_f`` from a precomputed :class:`Ratio`, summed over ``axis``."""
        return _sum(self.terms(r), axis)

    def conjugate(self, t: Array) -> Array:
        """Extended-value conjugate: ``f*(t)`` inside the domain, ``+inf`` outside.

        At ``t = -inf`` it is the limit ``-f(0+)`` (which is ``-inf`` where
        ``f(0+) = inf``), the value of ``f*`` at the optimal estimator
        ``f'(0+) = -inf`` of an outcome with ``p = 0``.
        """
        t = np.asarray(t, dtype=float)
        out = np.full(t.shape, np.inf)
        inside = self.f_star_domain.contains(t)
        with _limits():
            out[inside] = self.f_star(t[inside])
        if self.f_star_domain.lo == -math.inf:
            out[t == -math.inf] = -self.f_at_zero
        return out

    def optimal_estimator(self, p: Array, q: Array) -> Array:
        """``phi*(x) = f'(p(x) / q(x))``, the maximiser of the variational bound.

        Limits at the boundary: ``q = 0 < p`` gives ``f'(inf)``, ``p = 0 < q``
        gives ``f'(0+)``; where ``p = q = 0`` any value is optimal and ``f'(1)``
        is returned.  A ratio that overflows or is subnormal is taken through
        its logarithm (``f_prime_log``), so ``phi*`` is exact there too.
        """
        r = Ratio.of(p, q)
        with _limits():
            out = np.array(self.f_prime(r.u), dtype=float)  # f'(1) at the boundary entries
            if r.wide is not None:
                w = r.wide
                if self.f_prime_log is not None:
                    out[w] = self.f_prime_log(r.log_u[w])
                else:
                    out[w] = np.where(r.p[w] > r.q[w], self.f_prime_at_inf, self.f_prime_at_zero)
        if r.edge is not None:
            out[r.only_p] = self.f_prime_at_inf
            out[r.only_q] = self.f_prime_at_zero
        return out

    @property
    def f_at_one(self) -> float:
        """``f(1)``: the value of ``D_f(p, p)`` (0 for every row but ``gan``)."""
        return float(self.f(np.array([1.0]))[0])

    @property
    def phi_at_one(self) -> float:
        """``f'(1)``: the optimal estimator where ``p = q``, a point inside ``f_star_domain``."""
        return float(self.f_prime(np.array([1.0]))[0])


@dataclass(frozen=True)
class Ratio:
    """The likelihood ratio ``u = p / q`` of two broadcast arrays, with its edge cases.

    Attributes:
        p, q: the broadcast inputs (float64).
        u: ``p / q`` where both are positive and the ratio is a normal float, 1
            elsewhere (so that every formula can be evaluated on all of ``u``).
        edge: mask of the boundary entries (``p = 0`` or ``q = 0``), or ``None``.
        only_q: ``p = 0 < q``; only_p: ``p > 0 = q``.
        wide: mask of the entries with ``p, q > 0`` whose ratio overflows float64
            or is subnormal (``u`` holds 1 there; :attr:`log_u` the exact log), or
            ``None``.
    """

    p: Array
    q: Array
    u: Array
    edge: Array | None
    only_q: Array | None
    only_p: Array | None
    wide: Array | None = None

    @classmethod
    def of(cls, p: Array, q: Array) -> "Ratio":
        """Build the ratio of ``p`` (expert) to ``q`` (learner)."""
        p, q = np.broadcast_arrays(np.asarray(p, dtype=float), np.asarray(q, dtype=float))
        if p.size and p.min() > 0 and q.min() > 0:
            with np.errstate(over="ignore", under="ignore"):
                u = p / q
            if u.max() < math.inf and u.min() >= _TINY:  # the common case: nothing to patch
                return cls(p, q, u, None, None, None)
        u = np.ones(p.shape)
        inner = (p > 0) & (q > 0)
        with np.errstate(over="ignore", under="ignore"):
            np.divide(p, q, out=u, where=inner)
        wide = inner & ~((u >= _TINY) & (u < math.inf))
        u[wide] = 1.0
        edge = (p == 0) | (q == 0)
        return cls(p, q, u,
                   edge if edge.any() else None,
                   (p == 0) & (q > 0) if edge.any() else None,
                   (p > 0) & (q == 0) if edge.any() else None,
                   wide if wide.any() else None)

    @cached_property
    def ps(self) -> Array:
        """``p`` with 1 at the boundary entries (safe to divide by, to take logs of)."""
        return self.p if self.edge is None else np.where(self.edge, 1.0, self.p)

    @cached_property
    def qs(self) -> Array:
        """``q`` with 1 at the boundary entries (safe to divide by, to take logs of)."""
        return self.q if self.edge is None else np.where(self.edge, 1.0, self.q)

    @cached_property
    def log_u(self) -> Array:
        """``log(p / q)`` where both are positive, exact also where ``u`` is not (0 at the boundary)."""
        out = np.log(self.u)
        if self.wide is not None:  # the ratio is beyond float64: its log is not
            w = self.wide
            out[w] = np.log(self.p[w]) - np.log(self.q[w])
        return out

    def patch_wide(self, out: Array, form: Callable[[Array, Array, Array], Array]) -> Array:
        """Overwrite ``out`` on the :attr:`wide` entries with ``form(p, q, log(p/q))`` there."""
        if self.wide is not None:
            w = self.wide
            out[w] = form(self.p[w], self.q[w], self.log_u[w])
        return out


def _sum(x: Array, axis: int | tuple[int, ...] | None) -> Array:
    """``np.sum`` whose overflow to ``inf`` (a sum beyond float64) is not a warning."""
    with np.errstate(over="ignore"):
        return np.sum(x, axis=axis)


#: Overflow to +-inf (and 1/0 after an underflow) is the right limiting value of
#: a formula at extreme but valid arguments (u = 1e-300 in 1/u^2, say); nothing
#: else is silenced.
def _limits() -> np.errstate:
    return np.errstate(over="ignore", divide="ignore")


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
        as_arr = lambda z: z if not isinstance(z, (int, float)) else xp.full_like(ref, z)  # noqa: E731
        return xp.where(cond, as_arr(x), as_arr(y))

    def log_expit(self, v: Any) -> Any:  # log(1 / (1 + e^-v)) = -log(1 + e^-v), stable
        return -self.xp.logaddexp(self.xp.zeros_like(v), -v)

    @staticmethod
    def identity(v: Any) -> Any:
        return v


_NUMPY = _NumpyNS()


def _ns(x: Any) -> Any:
    """The elementary functions for ``x``'s array library: numpy/scipy, or the array API (torch).

    The registry's ``f_star`` and ``g_f`` go through this, so the same formula
    serves the tabular code (numpy) and the torch discriminator of
    :mod:`tabular_fdiv.deep`; array_api_compat is imported only for non-numpy input.
    """
    if isinstance(x, (np.ndarray, np.generic, float, int)):
        return _NUMPY
    from array_api_compat import array_namespace

    return _ArrayAPINS(array_namespace(x))


def _cp() -> Any:
    """cvxpy, imported on first use (it is a dependency, but slow to import)."""
    import cvxpy

    return cvxpy


def _times(x: Array, c: float) -> Array:
    """``x * c`` for ``x > 0`` without ``0 * inf`` trouble (x is positive here)."""
    return np.full(x.shape, c) if math.isinf(c) else x * c


# ------------------------------------------- exact perspectives q f(p / q)
# Each takes a Ratio and is evaluated on every entry (the boundary ones hold p = q = 1
# in ``ps``, ``qs`` and are overwritten by the limits afterwards).  The forms never
# build p / q beyond float64: logs of the ratio (exact, from ``Ratio.log_u``), or
# algebraic rewrites in p and q.  A form written in ``u`` patches the ``wide``
# entries (ratio not a normal float) from the logs.
def _sign_half(u: Array) -> Array:
    return 0.5 * np.sign(u - 1.0)


def _log_u_over_1pu(u: Array) -> Array:
    """``log(u / (1 + u))`` without the cancellation of ``log u - log1p(u)`` at large ``u``."""
    u = np.asarray(u, dtype=float)
    return np.where(u < 1.0, np.log(u) - np.log1p(u), -np.log1p(1.0 / np.maximum(u, 1.0)))


def _kl_terms(r: "Ratio") -> Array:  # q (u log u) = p log(p / q)
    return r.ps * r.log_u


def _rkl_terms(r: "Ratio") -> Array:  # q (-log u) = -q log(p / q)
    return -(r.qs * r.log_u)


def _jeffreys_terms(r: "Ratio") -> Array:  # q (u - 1) log u = (p - q) log(p / q)
    return (r.ps - r.qs) * r.log_u


def _tv_terms(r: "Ratio") -> Array:  # q |u - 1| / 2 = |p - q| / 2
    return 0.5 * np.abs(r.ps - r.qs)


def _hellinger_terms(r: "Ratio") -> Array:  # q (sqrt u - 1)^2 = (p - q)^2 / (sqrt p + sqrt q)^2, no cancellation
    P, Q = r.ps, r.qs
    return ((P - Q) / (np.sqrt(P) + np.sqrt(Q))) ** 2


def _square_over(d: Array, w: Array) -> Array:
    """``d^2 / w`` (w > 0) as ``d * (d / w)``: no underflow of ``d^2``; ``d^2 / w`` where ``d / w`` overflows."""
    t = d / w
    out = d * t
    big = np.isinf(t)
    if big.any():  # |d| > w * 1.8e308 >= 1e-15 here: d^2 neither under- nor spuriously overflows
        out[big] = d[big] ** 2 / w[big]
    return out


def _pearson_terms(r: "Ratio") -> Array:  # q (u - 1)^2 = (p - q)^2 / q
    return _square_over(r.ps - r.qs, r.qs)


def _neyman_terms(r: "Ratio") -> Array:  # q (1 - u)^2 / u = (p - q)^2 / p
    return _square_over(r.ps - r.qs, r.ps)


def _js_terms(r: "Ratio") -> Array:
    # q f(u) = p log(2p / (p + q)) + q log(2q / (p + q)), each log as log1p of a small argument
    u = r.u
    out = -(r.ps * np.log1p(0.5 * (1.0 / u - 1.0)) + r.qs * np.log1p(0.5 * (u - 1.0)))
    return r.patch_wide(out, lambda p, q, L: p * (LOG2 + log_expit(L)) + q * (LOG2 + log_expit(-L)))


def _gan_terms(r: "Ratio") -> Array:  # q f(u) = p log(p / (p + q)) + q log(q / (p + q))
    u = r.u
    out = -(r.ps * np.log1p(1.0 / u) + r.qs * np.log1p(u))
    return r.patch_wide(out, lambda p, q, L: p * log_expit(L) + q * log_expit(-L))




KL = Divergence(
    name="kl",
    title="Kullback-Leibler KL(p || q)",
    f=lambda u: u * np.log(u),
    f_star=lambda t: _ns(t).exp(t - 1.0),
    f_star_prime=lambda t: np.exp(t - 1.0),
    g_f_prime=lambda v: np.ones_like(np.asarray(v, dtype=float)),
    f_star_cvx=lambda t: _cp().exp(t - 1.0),
    f_prime=lambda u: 1.0 + np.log(u),
    g_f=lambda v: _ns(v).identity(v),
    f_star_domain=Interval(-math.inf, math.inf),
    f_at_zero=0.0,
    f_prime_at_zero=-math.inf,
    f_prime_at_inf=math.inf,
    perspective=_kl_terms,
    f_prime_log=lambda L: 1.0 + L,
)

RKL = Divergence(
    name="rkl",
    title="reverse Kullback-Leibler KL(q || p)",
    f=lambda u: -np.log(u),
    f_star=lambda t: -1.0 - _ns(t).log(-t),
    f_star_prime=lambda t: -1.0 / t,
    g_f_prime=lambda v: -np.exp(v),
    f_star_cvx=lambda t: -1.0 - _cp().log(-t),
    f_prime=lambda u: -1.0 / u,
    g_f=lambda v: -_ns(v).exp(v),
    f_star_domain=Interval(-math.inf, 0.0),
    f_at_zero=math.inf,
    f_prime_at_zero=-math.inf,
    f_prime_at_inf=0.0,
    perspective=_rkl_terms,
    f_prime_log=lambda L: -np.exp(-L),
)

JS = Divergence(
    name="js",
    title="Jensen-Shannon (paper's Table 2: twice the textbook value)",
    f=lambda u: u * np.log(u) - (u + 1.0) * (np.log1p(u) - LOG2),
    f_star=lambda t: -LOG2 - _ns(t).log1p(-0.5 * _ns(t).exp(t)),
    f_star_prime=lambda t: np.exp(t) / (2.0 - np.exp(t)),
    g_f_prime=lambda v: expit(-np.asarray(v, dtype=float)),
    f_star_cvx=lambda t: -_cp().log(2.0 - _cp().exp(t)),
    f_prime=lambda u: LOG2 + _log_u_over_1pu(u),
    g_f=lambda v: LOG2 + _ns(v).log_expit(v),
    f_star_domain=Interval(-math.inf, LOG2),
    f_at_zero=LOG2,
    f_prime_at_zero=-math.inf,
    f_prime_at_inf=LOG2,
    perspective=_js_terms,
    f_prime_log=lambda L: LOG2 + log_expit(L),
)

TV = Divergence(
    name="tv",
    title="total variation",
    f=lambda u: 0.5 * np.abs(u - 1.0),
    f_star=lambda t: _ns(t).maximum(t, -0.5),
    f_star_prime=lambda t: (np.asarray(t) > -0.5).astype(float),
    g_f_prime=lambda v: 0.5 / np.cosh(v) ** 2,
    f_star_cvx=lambda t: _cp().maximum(t, -0.5),
    f_prime=_sign_half,
    g_f=lambda v: 0.5 * _ns(v).tanh(v),
    f_star_domain=Interval(-math.inf, 0.5, hi_closed=True),
    f_at_zero=0.5,
    f_prime_at_zero=-0.5,
    f_prime_at_inf=0.5,
    perspective=_tv_terms,
    f_prime_log=lambda L: 0.5 * np.sign(L),
)

HELLINGER = Divergence(
    name="hellinger",
    title="squared Hellinger sum (sqrt p - sqrt q)^2",
    f=lambda u: (np.sqrt(u) - 1.0) ** 2,
    f_star=lambda t: t / (1.0 - t),
    f_star_prime=lambda t: 1.0 / (1.0 - t) ** 2,
    g_f_prime=lambda v: np.exp(-np.asarray(v, dtype=float)),
    f_star_cvx=lambda t: _cp().inv_pos(1.0 - t) - 1.0,
    f_prime=lambda u: 1.0 - 1.0 / np.sqrt(u),
    g_f=lambda v: -_ns(v).expm1(-v),
    f_star_domain=Interval(-math.inf, 1.0),
    f_at_zero=1.0,
    f_prime_at_zero=-math.inf,
    f_prime_at_inf=1.0,
    perspective=_hellinger_terms,
    f_prime_log=lambda L: -np.expm1(-0.5 * L),
)

PEARSON = Divergence(
    name="pearson",
    title="Pearson chi-squared",
    f=lambda u: (u - 1.0) ** 2,
    f_star=lambda t: _ns(t).where(t >= -2.0, t + 0.25 * t * t, -1.0),
    f_star_prime=lambda t: np.maximum(0.5 * t + 1.0, 0.0),
    g_f_prime=lambda v: np.ones_like(np.asarray(v, dtype=float)),
    f_star_cvx=lambda t: _cp().square(_cp().pos(0.5 * t + 1.0)) - 1.0,
    f_prime=lambda u: 2.0 * (u - 1.0),
    g_f=lambda v: _ns(v).identity(v),
    f_star_domain=Interval(-math.inf, math.inf),
    f_at_zero=1.0,
    f_prime_at_zero=-2.0,
    f_prime_at_inf=math.inf,
    perspective=_pearson_terms,
    f_prime_log=lambda L: 2.0 * np.expm1(L),
)

NEYMAN = Divergence(
    name="neyman",
    title="Neyman chi-squared",
    f=lambda u: (1.0 - u) ** 2 / u,
    f_star=lambda t: 2.0 - 2.0 * _ns(t).sqrt(1.0 - t),
    f_star_prime=lambda t: 1.0 / np.sqrt(1.0 - t),
    g_f_prime=lambda v: np.exp(-np.asarray(v, dtype=float)),
    f_star_cvx=lambda t: 2.0 - 2.0 * _cp().sqrt(1.0 - t),
    f_prime=lambda u: 1.0 - 1.0 / (u * u),
    g_f=lambda v: -_ns(v).expm1(-v),
    f_star_domain=Interval(-math.inf, 1.0, hi_closed=True),
    f_at_zero=math.inf,
    f_prime_at_zero=-math.inf,
    f_prime_at_inf=1.0,
    perspective=_neyman_terms,
    f_prime_log=lambda L: -np.expm1(-2.0 * L),
)


def _jeffreys_star(t: Array) -> Array:
    if _ns(t) is not _NUMPY:
        raise FdivError("jeffreys: its conjugate needs scipy's Wright omega, numpy arrays only")
    w = wrightomega(1.0 - t).real  # W(e^(1 - t)), computed without overflow
    # w + 1/w + t - 2 with w + t = 1 - log w (w + log w = 1 - t): no cancellation of w against t
    return 1.0 / w - np.log(w) - 1.0


JEFFREYS = Divergence(
    name="jeffreys",
    title="Jeffreys KL(p||q) + KL(q||p)",
    f=lambda u: (u - 1.0) * np.log(u),
    f_star=_jeffreys_star,
    f_star_prime=lambda t: 1.0 / wrightomega(1.0 - t).real,
    g_f_prime=lambda v: np.ones_like(np.asarray(v, dtype=float)),
    f_prime=lambda u: 1.0 + np.log(u) - 1.0 / u,
    g_f=lambda v: _ns(v).identity(v),
    f_star_domain=Interval(-math.inf, math.inf),
    f_at_zero=math.inf,
    f_prime_at_zero=-math.inf,
    f_prime_at_inf=math.inf,
    perspective=_jeffreys_terms,
    f_prime_log=lambda L: 1.0 + L - np.exp(-L),
)

GAN = Divergence(
    name="gan",
    title="GAN (f(1) = -log 4; equals js - log 4)",
    f=lambda u: u * np.log(u) - (u + 1.0) * np.log1p(u),
    f_star=lambda t: -_ns(t).log(-_ns(t).expm1(t)),
    f_star_prime=lambda t: np.exp(t) / (-np.expm1(t)),
    g_f_prime=lambda v: expit(-np.asarray(v, dtype=float)),
    f_star_cvx=lambda t: -_cp().log(1.0 - _cp().exp(t)),
    f_prime=_log_u_over_1pu,
    g_f=lambda v: _ns(v).log_expit(v),
    f_star_domain=Interval(-math.inf, 0.0),
    f_at_zero=0.0,
    f_prime_at_zero=-math.inf,
    f_prime_at_inf=0.0,
    perspective=_gan_terms,
    f_prime_log=lambda L: log_expit(L),
)


def js_weighted(pi: float = 0.5) -> Divergence:
    """The pi-weighted Jensen-Shannon divergence ``pi KL(p||m) + (1-pi) KL(q||m)``.

    ``m = pi p + (1 - pi) q`` and ``f(u) = pi u log u - m(u) log m(u)`` with
    ``m(u) = pi u + 1 - pi``; ``pi = 1/2`` is the textbook JS (``js / 2``).

    Args:
        pi: the weight of ``p``, strictly between 0 and 1.
    """
    pi = _check_param("js_weighted", "pi", pi, lo=0.0, hi=1.0)
    c = 1.0 - pi
    top = -pi * math.log(pi)  # sup of the range of f'

    def f(u: Array) -> Array:
        m = pi * u + c
        return pi * u * np.log(u) - m * np.log(m)

    log_pi, log_c = math.log(pi), math.log(c)

    def terms(r: Ratio) -> Array:
        # q f(u) = pi p log(p / M) + c q log(q / M), M = pi p + c q; the logs as log1p of small arguments
        u = r.u
        out = -(pi * r.ps * np.log1p(c * (1.0 / u - 1.0)) + c * r.qs * np.log1p(pi * (u - 1.0)))
        return r.patch_wide(out, lambda p, q, L: -(pi * p * np.logaddexp(log_pi, log_c - L)
                                                   + c * q * np.logaddexp(log_pi + L, log_c)))

    return Divergence(
        name="js_weighted",
        key="js_weighted" if pi == 0.5 else f"js_weighted={pi:g}",
        title=f"weighted Jensen-Shannon (pi = {pi:g})",
        f=f,
        f_star=lambda t: c * (math.log(c) - _ns(t).log1p(-pi * _ns(t).exp(t / pi))),
        f_star_prime=lambda t: c * np.exp(t / pi) / (1.0 - pi * np.exp(t / pi)),
        g_f_prime=lambda v: pi * expit(-np.asarray(v, dtype=float)),
        f_star_cvx=lambda t: c * math.log(c) - c * _cp().log(1.0 - pi * _cp().exp(t / pi)),
        f_prime=lambda u: np.where(u < 1.0, pi * (np.log(u) - np.log(pi * u + c)),
                                   -pi * np.log1p(c * (1.0 / np.maximum(u, 1.0) - 1.0))),
        g_f=lambda v: top + pi * _ns(v).log_expit(v),
        f_star_domain=Interval(-math.inf, top),
        f_at_zero=-c * math.log(c),
        f_prime_at_zero=-math.inf,
        f_prime_at_inf=top,
        perspective=terms,
        f_prime_log=lambda L: -pi * np.logaddexp(log_pi, log_c - L),
        params=(("pi", pi),),
    )


def alpha_divergence(alpha: float = 0.5) -> Divergence:
    """Amari's alpha-divergence, ``f(u) = (u^a - 1 - a (u - 1)) / (a (a - 1))``.

    ``a -> 1`` is ``kl`` and ``a -> 0`` is ``rkl`` (both excluded: use those rows);
    ``a = 1/2`` is ``2 * hellinger``, ``a = 2`` is ``pearson / 2``.

    Args:
        alpha: the order ``a``, finite, not 0 or 1.
    """
    a = _check_param("alpha", "alpha", alpha)
    if a in (0.0, 1.0):
        raise FdivError(f"alpha: the order must not be 0 or 1 (use rkl or kl), got {float(alpha)!r}")
    den = a * (a - 1.0)

    def f_star(t: Array) -> Array:
        xp = _ns(t)
        y = 1.0 + (a - 1.0) * t
        val = (xp.pow(xp.maximum(y, 0.0), a / (a - 1.0)) - 1.0) / a
        return xp.where(y > 0, val, -1.0 / a) if a > 1 else val

    expo = a / (a - 1.0)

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
        out = (Q * e - a * (P - Q)) / den
        big = np.isinf(e)
        if big.any():
            out[big] = far(P[big], Q[big], L[big])
        return out

    def star_cvx(t: Any) -> Any:
        cp = _cp()
        y = 1.0 + (a - 1.0) * t
        if a > 1:  # convex power of the positive part
            return (cp.power(cp.pos(y), expo) - 1.0) / a
        if a > 0:  # negative exponent: convex on y > 0
            return (cp.power(y, expo) - 1.0) / a
        return (cp.power(y, expo) - 1.0) / a  # exponent in (0, 1), concave, divided by a < 0

    if a > 1:
        domain = Interval(-math.inf, math.inf)
        g_f: Formula = lambda v: _ns(v).identity(v)  # noqa: E731
        g_prime: Formula = lambda v: np.ones_like(np.asarray(v, dtype=float))  # noqa: E731
        at_zero, slope_zero, slope_inf = 1.0 / a, -1.0 / (a - 1.0), math.inf
    else:
        top = 1.0 / (1.0 - a)
        domain = Interval(-math.inf, top, hi_closed=a < 0)
        g_f = lambda v: -top * _ns(v).expm1(-v)  # noqa: E731
        g_prime = lambda v: top * np.exp(-np.asarray(v, dtype=float))  # noqa: E731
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
        perspective=terms,
        f_prime_log=lambda L: np.expm1((a - 1.0) * L) / (a - 1.0),
        params=(("alpha", a),),
    )


def _check_param(family: str, pname: str, value: float, lo: float | None = None,
                 hi: float | None = None) -> float:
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


_FAMILIES: dict[str, Callable[[float], Divergence]] = {
    "js_weighted": js_weighted,
    "alpha": alpha_divergence,
}

#: Every registry row at its default parameters, in display order.
DIVERGENCES: dict[str, Divergence] = {
    d.name: d
    for d in (KL, RKL, JS, TV, HELLINGER, PEARSON, NEYMAN, JEFFREYS, GAN, js_weighted(), alpha_divergence())
}

#: The registry names, in display order.
NAMES: tuple[str, ...] = tuple(DIVERGENCES)


def get_divergence(spec: str | Divergence) -> Divergence:
    """Look up a divergence by name, ``name=value`` for a family (``alpha=2``).

    Raises:
        FdivError: unknown or empty name, or a bad parameter; the message
            starts ``divergence:`` and shows the value as given.
    """
    if isinstance(spec, Divergence):
        return spec
    if not isinstance(spec, str):
        raise FdivError(f"divergence: must be a registry name such as 'kl' or 'alpha=2', got {spec!r}"[:200])
    text = spec.strip().lower()
    if not text:
        raise FdivError(f"divergence: empty name {spec!r} (known: {', '.join(NAMES)})")
    name, sep, value = text.partition("=")
    name, value = name.strip(), value.strip()
    if sep:
        if name not in _FAMILIES:
            raise FdivError(f"divergence: {name!r} takes no parameter (families: "
                            f"{', '.join(_FAMILIES)}), got {spec!r}")
        try:
            number = float(value)
        except ValueError:
            raise FdivError(f"divergence: parameter of {name!r} must be a number, got {spec!r}") from None
        try:
            return _FAMILIES[name](number)
        except FdivError as e:
            raise FdivError(f"divergence: {spec!r}: {e}") from None
    if name not in DIVERGENCES:
        raise FdivError(f"divergence: unknown name {spec!r} (known: {', '.join(NAMES)})")
    return DIVERGENCES[name]


def parse_divergences(specs: str | Iterable[str | Divergence] | None) -> list[Divergence]:
    """A list of divergences from a comma-separated string or an iterable.

    ``None`` and ``"all"`` give every registry row.  An empty string, an
    empty item (``"kl,,rkl"``, a trailing comma) or an empty list is an
    error.  Duplicates are dropped, order kept.
    """
    if specs is None:
        return list(DIVERGENCES.values())
    if isinstance(specs, str):
        if specs.strip().lower() == "all":
            return list(DIVERGENCES.values())
        items = specs.split(",")
        if not specs.strip() or any(not s.strip() for s in items):
            raise FdivError(f"divergence: must be a comma-separated list of names without empty items "
                            f"(known: {', '.join(NAMES)}), got {specs!r}")
        specs = items
    elif isinstance(specs, Divergence):
        specs = [specs]
    out: list[Divergence] = []
    for s in specs:
        d = get_divergence(s)
        if d.key not in {e.key for e in out}:
            out.append(d)
    if not out:
        raise FdivError("divergence: no divergence named")
    return out


def divergence(spec: str | Divergence, p: Array, q: Array,
               axis: int | tuple[int, ...] | None = -1) -> Array:
    """``D_f(p, q)`` for a registry name or record; ``p`` expert, ``q`` learner."""
    return get_divergence(spec)(p, q, axis=axis)



# ------------------------------------------ DCP perspectives q f(p / q), p constant
# ``D_f(p, q)`` with the expert's ``p`` fixed is a convex function of the learner's
# ``q`` for every f (the perspective ``q f(p/q)`` is jointly convex).  Each form below
# writes the terms with ``p > 0`` as a DCP expression of an affine cvxpy expression
# ``q`` (constants included, so the value is the divergence itself); the terms with
# ``p = 0`` are ``q f(0+)``: linear, or the constraint ``q = 0`` where ``f(0+) = inf``.
# Where ``q -> 0 < p`` each form tends to ``p f'(inf)`` (``inf`` through the domain of
# ``log``, ``inv_pos`` or a negative power).  Tested equal to the numpy formulas.
def _cvx_power(v: Any, e: float) -> Any:
    """``v ** e`` as an exact cone (no rational approximation of the exponent)."""
    cp = _cp()
    if e == 0.5:
        return cp.sqrt(v)
    if e == 2.0:
        return cp.square(v)
    if e == -1.0:
        return cp.inv_pos(v)
    return cp.power(v, e, approx=False)


def _cvx_alpha(v: Any, d: Divergence) -> Any:
    # v^(1-a) is concave for 0 < a < 1 (divided by a (a - 1) < 0), convex for a < 0 or a > 1
    a = dict(d.params)["alpha"]
    den = a * (a - 1.0)
    return (_cvx_power(v, 1.0 - a) - (1.0 - a) * v - a) / den


def _cvx_js_weighted(v: Any, d: Divergence) -> Any:
    cp = _cp()
    pi = dict(d.params)["pi"]
    m = pi + (1.0 - pi) * v
    return pi * cp.rel_entr(1.0, m) + (1.0 - pi) * cp.rel_entr(v, m)


#: ``name -> h(v, record)``: each registry row's term ``q f(p / q) = p h(q / p)`` for ``p > 0``,
#: with ``h(v) = v f(1 / v)``, as an elementwise DCP expression of ``v = q / p`` (O(1) near the
#: optimum, which keeps the conic programs well scaled where ``p`` is small).
CVX_PERSPECTIVES: dict[str, Callable[[Any, Divergence], Any]] = {
    "kl": lambda v, d: -_cp().log(v),
    "rkl": lambda v, d: _cp().rel_entr(v, 1.0),
    "js": lambda v, d: _cp().rel_entr(1.0, (1.0 + v) / 2.0) + _cp().rel_entr(v, (1.0 + v) / 2.0),
    "tv": lambda v, d: 0.5 * _cp().abs(1.0 - v),
    "hellinger": lambda v, d: 1.0 + v - 2.0 * _cp().sqrt(v),
    "pearson": lambda v, d: _cp().inv_pos(v) + v - 2.0,
    "neyman": lambda v, d: _cp().square(1.0 - v),
    # (p - q) log(p / q) = p log(p / q) + q log(q / p): kl's form plus rkl's
    "jeffreys": lambda v, d: -_cp().log(v) + _cp().rel_entr(v, 1.0),
    "gan": lambda v, d: _cp().rel_entr(1.0, 1.0 + v) + _cp().rel_entr(v, 1.0 + v),
    "js_weighted": _cvx_js_weighted,
    "alpha": _cvx_alpha,
}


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
        FdivError: a record built outside the registry (no DCP form known), or
            ``p`` not 1-D, negative or of another shape than ``q``.
    """
    d = get_divergence(div)
    form = CVX_PERSPECTIVES.get(d.name)
    if form is None:
        raise FdivError(f"divergence: {d.key!r} has no DCP perspective (known: {', '.join(CVX_PERSPECTIVES)})")
    p = np.asarray(p, dtype=float)
    if p.ndim != 1 or tuple(q.shape) != p.shape:
        raise FdivError(f"perspective: p must be 1-D with the shape of q {tuple(q.shape)}, got {p.shape}")
    if not np.all(np.isfinite(p)) or np.any(p < 0):
        raise FdivError("perspective: p must be finite and non-negative")
    cp = _cp()
    on, off = np.flatnonzero(p > 0), np.flatnonzero(p == 0)
    expr: Any = cp.Constant(0.0)
    constraints: list[Any] = []
    if on.size:
        expr = expr + p[on] @ form(cp.multiply(1.0 / p[on], q[on]), d)
    if off.size:
        if math.isinf(d.f_at_zero):
            constraints.append(q[off] == 0)
        elif d.f_at_zero != 0.0:
            expr = expr + d.f_at_zero * cp.sum(q[off])
    return expr, constraints

# ------------------------------------------------------ the variational bound
def variational_bound(div: str | Divergence, p: Array, q: Array, phi: Array,
                      axis: int | tuple[int, ...] | None = -1) -> Array:
    """The variational lower bound ``E_p[phi] - E_q[f*(phi)] <= D_f(p, q)``, summed over ``axis``.

    ``p`` (expert) and ``q`` (learner) are weights (probabilities, or any
    non-negative masses), ``phi`` the estimator's values; all three broadcast.
    The one rule at the boundary, for every caller:

    * an outcome with ``q = 0`` contributes nothing to ``E_q``, whatever
      ``f*(phi)`` is there (``+inf``, or ``phi`` outside ``dom f*``);
    * an outcome with ``p = 0`` contributes nothing to ``E_p``, whatever ``phi``
      is there (``+-inf`` included);
    * an outcome with ``q > 0`` and ``phi`` outside ``dom f*`` (``f*(phi) =
      +inf``), or with ``p > 0`` and ``phi = -inf``, makes the bound ``-inf``:
      the objective is an extended-real concave function and ``+inf - inf`` is
      ``-inf`` (inf-addition), so it never gives ``nan``.

    ``phi = -inf`` with ``p = 0 < q`` is the optimal estimator ``f'(0+)`` of such
    an outcome: ``f*(-inf) = -f(0+)``, so it contributes ``q f(0+)``.  With
    ``phi = optimal_estimator(p, q)`` the bound equals ``D_f(p, q)`` term by term,
    boundary terms included.

    The inequality ``<= D_f(p, q)`` is Fenchel-Young outcome by outcome and holds
    for every ``phi`` with values in the closure of ``dom f*`` (the variational
    class; ``g_f`` maps into it, and the cvxpy programs impose it through the
    atoms' domains).  Where ``q = 0 < p`` the rule above counts ``p phi`` alone,
    so a ``phi`` above ``sup dom f* = f'(inf)`` there is outside the class and
    may exceed ``p f'(inf)``.  ``f*(phi)`` is evaluated in float64 before the
    weighting: where it overflows (``kl`` at ``phi > 710``, reached by
    ``optimal_estimator`` only at ratios beyond ``e^709``) the bound is ``-inf``.
    Numpy only (tables); for sample means, numpy or torch, see
    :func:`variational_bound_samples`.
    """
    d = get_divergence(div)
    p, q, phi = np.broadcast_arrays(np.asarray(p, dtype=float), np.asarray(q, dtype=float),
                                    np.asarray(phi, dtype=float))
    on_p, on_q = p > 0, q > 0
    fstar = d.conjugate(np.where(on_q, phi, d.phi_at_one))  # finite off q's support
    bad = (on_q & (fstar == math.inf)) | (on_p & (phi == -math.inf))
    with np.errstate(over="ignore"):
        gain = np.where(on_p & ~bad, p * np.where(on_p & ~bad, phi, 0.0), 0.0)
        cost = np.where(on_q & ~bad, q * np.where(on_q & ~bad, fstar, 0.0), 0.0)
        # gain is finite or +inf, cost finite or -inf here: their difference is never inf - inf
        total = np.sum(gain - cost, axis=axis)
    return np.where(np.any(bad, axis=axis), -math.inf, total)[()]


def variational_bound_samples(div: str | Divergence, phi_p: Any, phi_q: Any) -> Any:
    """The sample form ``mean phi(x_p) - mean f*(phi(x_q))``: samples ``x_p ~ p``, ``x_q ~ q``.

    ``phi_p``, ``phi_q``: the estimator's values on the expert and the learner
    samples (any shapes; every entry is one sample).  The rule of
    :func:`variational_bound` with weights ``1/n`` on each sample: an empty
    sample contributes nothing, a learner value outside ``dom f*`` makes the
    bound ``-inf``.  numpy input gives a float; torch (any array-API) input a
    0-d tensor that carries gradients (``f*`` is evaluated only inside its
    domain, so an out-of-domain value makes the value ``-inf`` but never a
    ``nan`` gradient; values are taken finite there, as a discriminator's are).
    """
    d = get_divergence(div)
    xp = _ns(phi_q)
    if xp is _NUMPY:
        a = np.asarray(phi_p, dtype=float).ravel()
        b = np.asarray(phi_q, dtype=float).ravel()
        w_p = np.full(a.size, 1.0 / max(a.size, 1))
        w_q = np.full(b.size, 1.0 / max(b.size, 1))
        return float(variational_bound(d, np.concatenate([w_p, np.zeros(b.size)]),
                                       np.concatenate([np.zeros(a.size), w_q]), np.concatenate([a, b]), axis=None))
    x = xp.xp
    dom = d.f_star_domain
    above = (phi_q >= dom.lo) if dom.lo_closed else (phi_q > dom.lo)
    below = (phi_q <= dom.hi) if dom.hi_closed else (phi_q < dom.hi)
    inside = above & below
    safe = xp.where(inside, phi_q, d.phi_at_one)
    n_p, n_q = math.prod(phi_p.shape), math.prod(phi_q.shape)
    value = x.sum(phi_p) / max(n_p, 1) - x.sum(d.f_star(safe)) / max(n_q, 1)
    return xp.where(x.all(inside), value, -math.inf)
