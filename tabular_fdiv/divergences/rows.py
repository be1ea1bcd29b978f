"""The registry's fixed rows (kl, rkl, js, tv, hellinger, pearson, neyman, jeffreys, gan), each one record.

Each row carries its exact perspective ``q f(p / q)`` (in ``p``, ``q`` and the
log ratio, so that it overflows or underflows only where the value does), its
cvxpy forms, and where they exist its trajectory recursion and its f-VIM
objective derived by hand.
"""

from __future__ import annotations

import math

import numpy as np

from ..errors import FdivError
from .backends import NUMPY_NS, LOG2, cvxpy_module, expit, log_expit, namespace_of, wrightomega
from .record import AlphaSum, Array, ChainRule, Divergence, Interval, Ratio

__all__ = ["KL", "RKL", "JS", "TV", "HELLINGER", "PEARSON", "NEYMAN", "JEFFREYS", "GAN", "ROWS"]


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


def _kl_terms(r: Ratio) -> Array:  # q (u log u) = p log(p / q)
    return r.ps * r.log_u


def _rkl_terms(r: Ratio) -> Array:  # q (-log u) = -q log(p / q)
    return -(r.qs * r.log_u)


def _jeffreys_terms(r: Ratio) -> Array:  # q (u - 1) log u = (p - q) log(p / q)
    return r.diff * r.log_u


def _tv_terms(r: Ratio) -> Array:  # q |u - 1| / 2 = |p - q| / 2
    return 0.5 * np.abs(r.diff)


def _hellinger_terms(r: Ratio) -> Array:  # q (sqrt u - 1)^2 = (p - q)^2 / (sqrt p + sqrt q)^2, no cancellation
    return (r.diff / (r.sqrt_ps + r.sqrt_qs)) ** 2


def _square_over(d: Array, w: Array) -> Array:
    """``d^2 / w`` (w > 0) as ``d * (d / w)``: no underflow of ``d^2``; ``d^2 / w`` where ``d / w`` overflows."""
    out = np.asarray(d / w)  # an array also for 0-d inputs
    big = np.isinf(out)
    out *= d
    if big.any():  # |d| > w * 1.8e308 >= 1e-15 here: d^2 neither under- nor spuriously overflows
        out[big] = d[big] ** 2 / w[big]
    return out


def _pearson_terms(r: Ratio) -> Array:  # q (u - 1)^2 = (p - q)^2 / q
    return _square_over(r.diff, r.qs)


def _neyman_terms(r: Ratio) -> Array:  # q (1 - u)^2 / u = (p - q)^2 / p
    return _square_over(r.diff, r.ps)


def _js_terms(r: Ratio) -> Array:
    # q f(u) = p log(2p / (p + q)) + q log(2q / (p + q)), each log as log1p of a small argument (shared with
    # js_weighted at pi = 1/2)
    out = -(r.ps * r.log1p_inv(0.5) + r.qs * r.log1p_dir(0.5))
    return r.patch_wide(out, lambda p, q, L: p * (LOG2 + log_expit(L)) + q * (LOG2 + log_expit(-L)))


def _gan_terms(r: Ratio) -> Array:  # q f(u) = p log(p / (p + q)) + q log(q / (p + q))
    out = -(r.ps * np.log1p(r.inv_u) + r.qs * np.log1p(r.u))
    return r.patch_wide(out, lambda p, q, L: p * log_expit(L) + q * log_expit(-L))


# ------------------------------------ f-VIM's objective, eq. (fil), derived by hand
# ``E_p[g_f(V)] - E_q[f*(g_f(V))]`` worked out from the paper's table (fdiv) for the rows
# the paper trains with, written without the registry's g_f and f* (the check is theirs):
def _sigmoid_logs(V: Array) -> tuple[Array, Array]:
    """``(log D, log(1 - D))`` for ``D = 1 / (1 + exp(-V))``, without overflow."""
    V = np.asarray(V, dtype=float)
    return -np.logaddexp(0.0, -V), -np.logaddexp(0.0, V)


def _vim_kl(p: Array, q: Array, V: Array) -> float:  # g_f(v) = v, f*(t) = exp(t - 1)
    return float(p @ V - q @ np.exp(V - 1.0))


def _vim_rkl(p: Array, q: Array, V: Array) -> float:  # g_f(v) = -exp(v), f*(t) = -1 - log(-t)
    return float(-p @ np.exp(V) + q @ (1.0 + V))


def _vim_js(p: Array, q: Array, V: Array) -> float:  # g_f = log 2 + log D, f*(g_f) = -log 2 - log(1 - D)
    log_d, log_1md = _sigmoid_logs(V)
    return float(p @ log_d + q @ log_1md + 2.0 * math.log(2.0))


def _vim_gan(p: Array, q: Array, V: Array) -> float:  # g_f = log D, f*(g_f) = -log(1 - D): GAIL's
    log_d, log_1md = _sigmoid_logs(V)
    return float(p @ log_d + q @ log_1md)


KL = Divergence(
    name="kl",
    title="Kullback-Leibler KL(p || q)",
    f=lambda u: u * np.log(u),
    f_star=lambda t: namespace_of(t).exp(t - 1.0),
    f_star_prime=lambda t: np.exp(t - 1.0),
    g_f_prime=lambda v: np.ones_like(np.asarray(v, dtype=float)),
    f_star_cvx=lambda t: cvxpy_module().exp(t - 1.0),
    f_prime=lambda u: 1.0 + np.log(u),
    g_f=lambda v: namespace_of(v).identity(v),
    f_star_domain=Interval(-math.inf, math.inf),
    f_at_zero=0.0,
    f_prime_at_zero=-math.inf,
    f_prime_at_inf=math.inf,
    perspective=_kl_terms,
    cvx_perspective=lambda v: -cvxpy_module().log(v),
    trajectory=ChainRule(forward=1.0),
    vim_closed_form=_vim_kl,
    f_prime_log=lambda L: 1.0 + L,
)

RKL = Divergence(
    name="rkl",
    title="reverse Kullback-Leibler KL(q || p)",
    f=lambda u: -np.log(u),
    f_star=lambda t: -1.0 - namespace_of(t).log(-t),
    f_star_prime=lambda t: -1.0 / t,
    g_f_prime=lambda v: -np.exp(v),
    f_star_cvx=lambda t: -1.0 - cvxpy_module().log(-t),
    f_prime=lambda u: -1.0 / u,
    g_f=lambda v: -namespace_of(v).exp(v),
    f_star_domain=Interval(-math.inf, 0.0),
    f_at_zero=math.inf,
    f_prime_at_zero=-math.inf,
    f_prime_at_inf=0.0,
    perspective=_rkl_terms,
    cvx_perspective=lambda v: cvxpy_module().rel_entr(v, 1.0),
    trajectory=ChainRule(reverse=1.0),
    vim_closed_form=_vim_rkl,
    f_prime_log=lambda L: -np.exp(-L),
)

JS = Divergence(
    name="js",
    title="Jensen-Shannon (paper's Table 2: twice the textbook value)",
    f=lambda u: u * np.log(u) - (u + 1.0) * (np.log1p(u) - LOG2),
    f_star=lambda t: -LOG2 - namespace_of(t).log1p(-0.5 * namespace_of(t).exp(t)),
    f_star_prime=lambda t: np.exp(t) / (2.0 - np.exp(t)),
    g_f_prime=lambda v: expit(-np.asarray(v, dtype=float)),
    f_star_cvx=lambda t: -cvxpy_module().log(2.0 - cvxpy_module().exp(t)),
    f_prime=lambda u: LOG2 + _log_u_over_1pu(u),
    g_f=lambda v: LOG2 + namespace_of(v).log_expit(v),
    f_star_domain=Interval(-math.inf, LOG2),
    f_at_zero=LOG2,
    f_prime_at_zero=-math.inf,
    f_prime_at_inf=LOG2,
    perspective=_js_terms,
    cvx_perspective=lambda v: (cvxpy_module().rel_entr(1.0, (1.0 + v) / 2.0)
                               + cvxpy_module().rel_entr(v, (1.0 + v) / 2.0)),
    vim_closed_form=_vim_js,
    f_prime_log=lambda L: LOG2 + log_expit(L),
)

TV = Divergence(
    name="tv",
    title="total variation",
    f=lambda u: 0.5 * np.abs(u - 1.0),
    f_star=lambda t: namespace_of(t).maximum(t, -0.5),
    f_star_prime=lambda t: (np.asarray(t) > -0.5).astype(float),
    g_f_prime=lambda v: 0.5 / np.cosh(v) ** 2,
    f_star_cvx=lambda t: cvxpy_module().maximum(t, -0.5),
    f_prime=_sign_half,
    g_f=lambda v: 0.5 * namespace_of(v).tanh(v),
    f_star_domain=Interval(-math.inf, 0.5, hi_closed=True),
    f_at_zero=0.5,
    f_prime_at_zero=-0.5,
    f_prime_at_inf=0.5,
    perspective=_tv_terms,
    cvx_perspective=lambda v: 0.5 * cvxpy_module().abs(1.0 - v),
    f_prime_log=lambda L: 0.5 * np.sign(L),
)

HELLINGER = Divergence(
    name="hellinger",
    title="squared Hellinger sum (sqrt p - sqrt q)^2",
    f=lambda u: (np.sqrt(u) - 1.0) ** 2,
    f_star=lambda t: t / (1.0 - t),
    f_star_prime=lambda t: 1.0 / (1.0 - t) ** 2,
    g_f_prime=lambda v: np.exp(-np.asarray(v, dtype=float)),
    f_star_cvx=lambda t: cvxpy_module().inv_pos(1.0 - t) - 1.0,
    f_prime=lambda u: 1.0 - 1.0 / np.sqrt(u),
    g_f=lambda v: -namespace_of(v).expm1(-v),
    f_star_domain=Interval(-math.inf, 1.0),
    f_at_zero=1.0,
    f_prime_at_zero=-math.inf,
    f_prime_at_inf=1.0,
    perspective=_hellinger_terms,
    cvx_perspective=lambda v: 1.0 + v - 2.0 * cvxpy_module().sqrt(v),
    trajectory=AlphaSum(0.5, -0.5),
    f_prime_log=lambda L: -np.expm1(-0.5 * L),
)

PEARSON = Divergence(
    name="pearson",
    title="Pearson chi-squared",
    f=lambda u: (u - 1.0) ** 2,
    f_star=lambda t: namespace_of(t).where(t >= -2.0, t + 0.25 * t * t, -1.0),
    f_star_prime=lambda t: np.maximum(0.5 * t + 1.0, 0.0),
    g_f_prime=lambda v: np.ones_like(np.asarray(v, dtype=float)),
    f_star_cvx=lambda t: cvxpy_module().square(cvxpy_module().pos(0.5 * t + 1.0)) - 1.0,
    f_prime=lambda u: 2.0 * (u - 1.0),
    g_f=lambda v: namespace_of(v).identity(v),
    f_star_domain=Interval(-math.inf, math.inf),
    f_at_zero=1.0,
    f_prime_at_zero=-2.0,
    f_prime_at_inf=math.inf,
    perspective=_pearson_terms,
    cvx_perspective=lambda v: cvxpy_module().inv_pos(v) + v - 2.0,
    trajectory=AlphaSum(2.0, 1.0),
    f_prime_log=lambda L: 2.0 * np.expm1(L),
)

NEYMAN = Divergence(
    name="neyman",
    title="Neyman chi-squared",
    f=lambda u: (1.0 - u) ** 2 / u,
    f_star=lambda t: 2.0 - 2.0 * namespace_of(t).sqrt(1.0 - t),
    f_star_prime=lambda t: 1.0 / np.sqrt(1.0 - t),
    g_f_prime=lambda v: np.exp(-np.asarray(v, dtype=float)),
    f_star_cvx=lambda t: 2.0 - 2.0 * cvxpy_module().sqrt(1.0 - t),
    f_prime=lambda u: 1.0 - 1.0 / (u * u),
    g_f=lambda v: -namespace_of(v).expm1(-v),
    f_star_domain=Interval(-math.inf, 1.0, hi_closed=True),
    f_at_zero=math.inf,
    f_prime_at_zero=-math.inf,
    f_prime_at_inf=1.0,
    perspective=_neyman_terms,
    cvx_perspective=lambda v: cvxpy_module().square(1.0 - v),
    trajectory=AlphaSum(-1.0, 1.0),
    f_prime_log=lambda L: -np.expm1(-2.0 * L),
)


def _jeffreys_star(t: Array) -> Array:
    if namespace_of(t) is not NUMPY_NS:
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
    g_f=lambda v: namespace_of(v).identity(v),
    f_star_domain=Interval(-math.inf, math.inf),
    f_at_zero=math.inf,
    f_prime_at_zero=-math.inf,
    f_prime_at_inf=math.inf,
    perspective=_jeffreys_terms,
    # (p - q) log(p / q) = p log(p / q) + q log(q / p): kl's form plus rkl's
    cvx_perspective=lambda v: -cvxpy_module().log(v) + cvxpy_module().rel_entr(v, 1.0),
    trajectory=ChainRule(forward=1.0, reverse=1.0),
    f_prime_log=lambda L: 1.0 + L - np.exp(-L),
)

GAN = Divergence(
    name="gan",
    title="GAN (f(1) = -log 4; equals js - log 4)",
    f=lambda u: u * np.log(u) - (u + 1.0) * np.log1p(u),
    f_star=lambda t: -namespace_of(t).log(-namespace_of(t).expm1(t)),
    f_star_prime=lambda t: np.exp(t) / (-np.expm1(t)),
    g_f_prime=lambda v: expit(-np.asarray(v, dtype=float)),
    f_star_cvx=lambda t: -cvxpy_module().log(1.0 - cvxpy_module().exp(t)),
    f_prime=_log_u_over_1pu,
    g_f=lambda v: namespace_of(v).log_expit(v),
    f_star_domain=Interval(-math.inf, 0.0),
    f_at_zero=0.0,
    f_prime_at_zero=-math.inf,
    f_prime_at_inf=0.0,
    perspective=_gan_terms,
    cvx_perspective=lambda v: cvxpy_module().rel_entr(1.0, 1.0 + v) + cvxpy_module().rel_entr(v, 1.0 + v),
    vim_closed_form=_vim_gan,
    f_prime_log=lambda L: log_expit(L),
)


#: The fixed rows, in display order.
ROWS = (KL, RKL, JS, TV, HELLINGER, PEARSON, NEYMAN, JEFFREYS, GAN)
