"""The variational lower bound ``E_p[phi] - E_q[f*(phi)] <= D_f(p, q)``: one implementation, one rule at the boundary.

:func:`variational_bound` takes tables of probabilities (numpy);
:func:`variational_bound_samples` is its sample-mean twin (numpy or torch).
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from .backends import NUMPY_NS, namespace_of
from .record import Array, Divergence
from .registry import get_divergence

__all__ = ["variational_bound", "variational_bound_samples"]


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
    xp = namespace_of(phi_q)
    if xp is NUMPY_NS:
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
