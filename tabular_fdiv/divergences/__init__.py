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

The package, by role: :mod:`.record` (the :class:`Divergence` record, its
:class:`Interval` domains, the :class:`Ratio` it is evaluated on, the
trajectory recursions :class:`ChainRule` and :class:`AlphaSum`),
:mod:`.rows` (the fixed rows), :mod:`.families` (``js_weighted``, ``alpha``),
:mod:`.registry` (:data:`DIVERGENCES`, :data:`FAMILIES`, the lookups),
:mod:`.cvx` (the convex-program form), :mod:`.variational` (the bound) and
:mod:`.backends` (numpy, the array API, cvxpy).  Add a divergence with
``DIVERGENCES.register(Divergence(...))`` (docs/extending.md).
"""

from .cvx import perspective_cvx
from .families import Family, alpha_divergence, js_weighted
from .record import AlphaSum, ChainRule, Divergence, Interval, Ratio
from .registry import (
    DIVERGENCES,
    FAMILIES,
    NAMES,
    divergence,
    get_divergence,
    parse_divergences,
)
from .variational import variational_bound, variational_bound_samples

__all__ = [
    "Interval",
    "Divergence",
    "Ratio",
    "ChainRule",
    "AlphaSum",
    "Family",
    "DIVERGENCES",
    "FAMILIES",
    "NAMES",
    "alpha_divergence",
    "js_weighted",
    "get_divergence",
    "parse_divergences",
    "divergence",
    "variational_bound",
    "variational_bound_samples",
    "perspective_cvx",
]
