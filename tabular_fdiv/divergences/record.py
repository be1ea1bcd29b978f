"""The divergence record: :class:`Divergence`, its :class:`Interval` domains and the :class:`Ratio` it is evaluated on.

A record's required fields are the formulas every divergence has (``f``,
``f_star``, ``f_prime``, ``g_f``, the domain and the boundary limits); its
optional fields are *capabilities* that code asks for instead of branching on
names: an exact ``perspective``, a DCP form of the conjugate (``f_star_cvx``)
and of the perspective (``cvx_perspective``), a trajectory recursion
(``trajectory``: :class:`ChainRule` or :class:`AlphaSum`) and a hand-derived
f-VIM objective (``vim_closed_form``).
"""

from __future__ import annotations

import math
from collections.abc import Callable, Iterator
from dataclasses import dataclass, field
from functools import cached_property
from typing import Any

import numpy as np

__all__ = ["Interval", "Divergence", "Ratio", "ChainRule", "AlphaSum", "Array", "Formula"]

Array = np.ndarray
Formula = Callable[[Array], Array]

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
class ChainRule:
    """A trajectory recursion by the chain rule: the value is ``forward * KL + reverse * RKL``.

    ``KL(rho*(tau) || rho(tau)) = T E_{s ~ rho*} KL(pi*(.|s) || pi(.|s))`` and
    ``KL(rho(tau) || rho*(tau)) = T E_{s ~ rho_pi} KL(pi(.|s) || pi*(.|s))``:
    ``kl`` is ``(1, 0)``, ``rkl`` ``(0, 1)``, ``jeffreys`` ``(1, 1)``.

    Attributes:
        forward: the weight (>= 0) of the expert-weighted KL(expert || learner).
        reverse: the weight (>= 0) of the learner-weighted KL(learner || expert).
    """

    forward: float = 0.0
    reverse: float = 0.0


@dataclass(frozen=True)
class AlphaSum:
    """A trajectory recursion through ``S_a = sum_tau rho*(tau)^a rho(tau)^(1-a)``: the value is ``(S_a - 1) / den``.

    ``S_a`` is a forward recursion over states (:func:`tabular_fdiv.trajectory.log_alpha_sum`);
    ``hellinger`` is ``AlphaSum(0.5, -0.5)``, ``pearson`` ``AlphaSum(2, 1)``,
    ``neyman`` ``AlphaSum(-1, 1)``, ``alpha=a`` ``AlphaSum(a, a (a - 1))``.

    Attributes:
        order: ``a``, not 0 or 1.
        den: the divisor of ``S_a - 1`` (its sign is that of ``a (a - 1)``).
    """

    order: float
    den: float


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
        cvx_perspective: ``h(v) = v f(1 / v)`` as an elementwise DCP expression of
            a cvxpy expression ``v = q / p`` (for ``p > 0``: the term ``q f(p/q)`` is
            ``p h(q/p)``, O(1) near the optimum, which keeps the conic programs
            well scaled); ``None``: no convex program
            (:func:`~tabular_fdiv.divergences.perspective_cvx` refuses it).
        trajectory: the exact trajectory-level recursion (:class:`ChainRule` or
            :class:`AlphaSum`); ``None``: enumeration or Monte Carlo only.
        vim_closed_form: ``J(p, q, V)``, f-VIM's objective ``E_p[g_f(V)] -
            E_q[f*(g_f(V))]`` worked out by hand from the paper's table (shapes
            (n,)), checked against the registry's ``g_f`` and ``f*`` by
            :func:`tabular_fdiv.analysis.bounds.vim_derived`; ``None``: not derived.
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
    perspective: Callable[[Ratio], Array] | None = field(default=None, compare=False)
    f_prime_log: Formula | None = field(default=None, compare=False)
    cvx_perspective: Callable[[Any], Any] | None = field(default=None, compare=False)
    trajectory: ChainRule | AlphaSum | None = None
    vim_closed_form: Callable[[Array, Array, Array], float] | None = field(default=None, compare=False)
    params: tuple[tuple[str, float], ...] = ()
    key: str = ""

    def __post_init__(self) -> None:
        if not self.key:
            object.__setattr__(self, "key", self.name)

    # ------------------------------------------------------------------ values
    def terms(self, p: Array | Ratio, q: Array | None = None) -> Array:
        """Elementwise ``q f(p / q)`` with the boundary limits, broadcast shape of p, q.

        ``p = q = 0`` gives 0; ``q = 0 < p`` gives ``p * f'(inf)``; ``p = 0 < q``
        gives ``q * f(0+)``.  Where both are positive the term is exact even when
        ``p / q`` overflows float64 or is subnormal (``q = 1e-310``, say): it is
        ``inf`` only where its value is beyond float64.  Never ``nan``, never a
        numpy warning.  Pass a :class:`Ratio` instead of ``(p, q)`` to share the
        ratio between several divergences.
        """
        if isinstance(p, Ratio):
            r = p
        elif q is None:
            raise TypeError("terms: q is required unless p is a Ratio")
        else:
            r = Ratio.of(p, q)
        with _limits():
            if self.perspective is not None:
                out = r.own(self.perspective(r))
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

    def of_ratio(self, r: Ratio, axis: int | tuple[int, ...] | None = -1) -> Array:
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
    def of(cls, p: Array, q: Array) -> Ratio:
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
    def diff(self) -> Array:
        """``ps - qs`` (``p - q`` off the boundary), shared by tv, hellinger, jeffreys, the chi-squares, alpha."""
        return self.ps - self.qs

    @cached_property
    def inv_u(self) -> Array:
        """``1 / u`` (``u`` is a normal float there: no overflow), shared by js, gan and js_weighted."""
        return 1.0 / self.u

    @cached_property
    def sqrt_ps(self) -> Array:
        """``sqrt(ps)``; a broadcast expert ``p`` takes its roots once, not once per learner."""
        return _on_base(np.sqrt, self.ps)

    @cached_property
    def sqrt_qs(self) -> Array:
        """``sqrt(qs)``."""
        return _on_base(np.sqrt, self.qs)

    def log1p_inv(self, c: float) -> Array:
        """``log1p(c (1/u - 1))``, computed once per ``c`` (js's ``c = 1/2`` is js_weighted's at ``pi = 1/2``)."""
        return self._shared(("log1p_inv", c), lambda: np.log1p(c * (self.inv_u - 1.0)))

    def log1p_dir(self, c: float) -> Array:
        """``log1p(c (u - 1))``, computed once per ``c``."""
        return self._shared(("log1p_dir", c), lambda: np.log1p(c * (self.u - 1.0)))

    def _shared(self, key: tuple[str, float], make: Callable[[], Array]) -> Array:
        memo = self.__dict__.setdefault("_memo", {})
        if key not in memo:
            memo[key] = make()
        return memo[key]

    def own(self, x: Array) -> Array:
        """``x`` as a float64 array the caller may write into: ``x`` itself when it is a fresh result, else a copy.

        A form that returns one of this ratio's own arrays (``p``, ``u``, a shared log) gets a copy, so that the
        limits written into a divergence's terms never reach the ratio the next divergence reads.
        """
        if (isinstance(x, np.ndarray) and x.dtype == np.float64 and x.flags.owndata and x.flags.writeable
                and not any(x is v for v in self._arrays())):
            return x
        return np.array(x, dtype=float)

    def _arrays(self) -> Iterator[Any]:
        """Every array this ratio holds: its fields, its cached properties, its shared logs."""
        for v in vars(self).values():
            if isinstance(v, dict):
                yield from v.values()
            else:
                yield v

    @cached_property
    def log_u(self) -> Array:
        """``log(p / q)`` where both are positive, exact also where ``u`` is not (0 at the boundary)."""
        out = np.asarray(np.log(self.u))  # an array also for 0-d inputs (a ufunc gives those a scalar)
        if self.wide is not None:  # the ratio is beyond float64: its log is not
            w = self.wide
            out[w] = np.log(self.p[w]) - np.log(self.q[w])
        return out

    def patch_wide(self, out: Array, form: Callable[[Array, Array, Array], Array]) -> Array:
        """Overwrite ``out`` on the :attr:`wide` entries with ``form(p, q, log(p/q))`` there."""
        if self.wide is not None:
            w = self.wide
            out = np.asarray(out)  # 0-d inputs: a scalar becomes an array to write into
            out[w] = form(self.p[w], self.q[w], self.log_u[w])
        return out


def _on_base(fn: Callable[[Array], Array], x: Array) -> Array:
    """``fn(x)`` for an elementwise ``fn``, on the distinct entries of a broadcast ``x`` only (a read-only view)."""
    if x.size and 0 in x.strides:
        base = x[tuple(slice(0, 1) if st == 0 else slice(None) for st in x.strides)]
        return np.broadcast_to(fn(base), x.shape)
    return fn(x)


def _sum(x: Array, axis: int | tuple[int, ...] | None) -> Array:
    """``np.sum`` whose overflow to ``inf`` (a sum beyond float64) is not a warning."""
    with np.errstate(over="ignore"):
        return np.sum(x, axis=axis)


#: Overflow to +-inf (and 1/0 after an underflow) is the right limiting value of
#: a formula at extreme but valid arguments (u = 1e-300 in 1/u^2, say); nothing
#: else is silenced.
def _limits() -> np.errstate:
    return np.errstate(over="ignore", divide="ignore")


def _times(x: Array, c: float) -> Array:
    """``x * c`` for ``x > 0`` without ``0 * inf`` trouble (x is positive here)."""
    return np.full(x.shape, c) if math.isinf(c) else x * c
