"""The f-VIM and i-VIM objectives (section 4.1, appendices C and D) as both sides of the paper's relations.

Eq. (fil) from the registry's ``g_f`` and ``f*`` (:func:`vim_objective`), the
same worked out by hand (the record's ``vim_closed_form``), the objectives as
printed (klvim, rklvim, jsvim, gail) and i-VIM's estimator optimum.  Each
relation returns :class:`~tabular_fdiv.analysis.sides.Sides`; the rest of the
appendix is :mod:`tabular_fdiv.analysis.bounds` (which re-exports these).
"""

from __future__ import annotations

import math

import numpy as np

from ..divergences import DIVERGENCES, Divergence, get_divergence, variational_bound
from ..errors import FdivError
from ..mdp import FiniteMDP
from ..occupancy import DEFAULT_TRAJECTORY_LIMIT, Trajectories, state_distribution
from .sides import Sides, pair_trajectories

__all__ = [
    "PRINTED_VIM",
    "vim_objective",
    "vim_objective_derived",
    "vim_objective_printed",
    "gail_objective",
    "vim_derived",
    "vim_as_printed",
    "vim_printed_lower_bound",
    "js_vim_is_gail",
    "gail_as_printed",
    "ivim_objective",
    "ivim_optimal_estimator",
    "ivim_optimum",
    "ivim_optimal_value",
]

_div = get_divergence


# ----------------------------------------- section 4.1: the f-VIM objectives
#: The objectives of section 4.1 and appendix C as the paper prints them (its ``D_w = sigmoid(V_w)``).
PRINTED_VIM = ("klvim", "rklvim", "jsvim", "gail")


def _sigmoid_logs(V: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """``(log D, log(1 - D))`` for ``D = 1 / (1 + exp(-V))``, without overflow."""
    V = np.asarray(V, dtype=float)
    return -np.logaddexp(0.0, -V), -np.logaddexp(0.0, V)


def vim_objective(p: np.ndarray, q: np.ndarray, V: np.ndarray, div: str | Divergence) -> float:
    """f-VIM's objective, eq. (fil): ``E_p[g_f(V)] - E_q[f*(g_f(V))]`` from the registry's ``g_f`` and ``f*``.

    Args:
        p, q: expert and learner distributions, shape (n,).
        V: the unconstrained discriminator's values, shape (n,).
    """
    d = _div(div)
    return float(variational_bound(d, p, q, d.g_f(np.asarray(V, dtype=float)), axis=None))


def vim_objective_derived(p: np.ndarray, q: np.ndarray, V: np.ndarray, div: str | Divergence) -> float:
    """Eq. (fil) worked out by hand from table (fdiv): the record's ``vim_closed_form`` (shapes (n,)).

    The registry's rows carry it for ``kl``, ``rkl``, ``js`` and ``gan``:

    * kl: ``g_f(v) = v``, ``f*(t) = exp(t - 1)``: ``E_p[V] - E_q[exp(V - 1)]``;
    * rkl: ``g_f(v) = -exp(v)``, ``f*(t) = -1 - log(-t)``: ``-E_p[exp(V)] + E_q[1 + V]``;
    * js: ``g_f(v) = log 2 + log D``, ``f*(g_f(v)) = -log 2 - log(1 - D)``:
      ``E_p[log D] + E_q[log(1 - D)] + 2 log 2``;
    * gan: ``g_f(v) = log D``, ``f*(g_f(v)) = -log(1 - D)``: ``E_p[log D] + E_q[log(1 - D)]``, GAIL's.
    """
    d = _div(div)
    if d.vim_closed_form is None:
        known = ", ".join(k for k, e in DIVERGENCES.items() if e.vim_closed_form is not None)
        raise FdivError(f"divergence: no derived f-VIM objective (vim_closed_form) for {d.key!r} (derived: {known})")
    p, q, V = (np.asarray(x, dtype=float) for x in (p, q, V))
    return float(d.vim_closed_form(p, q, V))


def vim_objective_printed(p: np.ndarray, q: np.ndarray, V: np.ndarray, name: str) -> float:
    """The objective as printed: ``klvim``, ``rklvim``, ``jsvim`` (section 4.1) or ``gail`` (appendix C).

    * (klvim): ``E_p[V] - E_q[exp(V - 1)]``;
    * (rklvim): ``E_p[-exp(-V)] + E_q[-V]`` ("removing constant factors");
    * (jsvim) and (gail), the same display: ``E_p[log D] - E_q[log(1 - D)]``, ``D = sigmoid(V)``.

    Shapes (n,).
    """
    if name not in PRINTED_VIM:
        raise FdivError(f"objective: unknown printed objective {name!r} (known: {', '.join(PRINTED_VIM)})")
    p, q, V = (np.asarray(x, dtype=float) for x in (p, q, V))
    if name == "klvim":
        return float(p @ V - q @ np.exp(V - 1.0))
    if name == "rklvim":
        return float(-p @ np.exp(-V) - q @ V)
    log_d, log_1md = _sigmoid_logs(V)
    return float(p @ log_d - q @ log_1md)


def gail_objective(p: np.ndarray, q: np.ndarray, V: np.ndarray) -> float:
    """GAIL's discriminator objective (Ho and Ermon, entropy term dropped), ``D = sigmoid(V)`` the
    probability of "expert": ``E_p[log D] + E_q[log(1 - D)]``.  Shapes (n,)."""
    log_d, log_1md = _sigmoid_logs(V)
    return float(np.asarray(p, dtype=float) @ log_d + np.asarray(q, dtype=float) @ log_1md)


_PRINTED_FOR = {"kl": "klvim", "rkl": "rklvim", "js": "jsvim"}


def vim_derived(p: np.ndarray, q: np.ndarray, V: np.ndarray, div: str | Divergence) -> Sides:
    """The hand derivation against the registry: ``vim_objective_derived == vim_objective`` (shapes (n,))."""
    return Sides(vim_objective_derived(p, q, V, div), vim_objective(p, q, V, div), "==")


def vim_as_printed(p: np.ndarray, q: np.ndarray, V1: np.ndarray, V2: np.ndarray, div: str | Divergence, *,
                   printed: str | None = None, negate: bool = False) -> Sides:
    """The printed objective equals eq. (fil) up to an additive constant: the difference
    ``printed(V) - fil(s V)`` is the same at two discriminators ``V1``, ``V2`` (shapes (n,)).

    ``printed`` defaults to the divergence's display (kl: klvim, rkl: rklvim, js: jsvim);
    ``negate=True`` compares with ``fil(-V)`` (``s = -1``), the reading under which
    (rklvim)'s ``V`` is the registry's ``-V``.  ``gan``'s general objective is GAIL's.
    """
    d = _div(div)
    name = printed if printed is not None else _PRINTED_FOR.get(d.key)
    if name is None:
        raise FdivError(f"divergence: no printed f-VIM objective for {d.key!r} (known: kl, rkl, js)")
    s = -1.0 if negate else 1.0
    diff = [vim_objective_printed(p, q, V, name) - vim_objective(p, q, s * np.asarray(V, dtype=float), d)
            for V in (V1, V2)]
    return Sides(diff[0], diff[1], "==")


def vim_printed_lower_bound(p: np.ndarray, q: np.ndarray, Vs: np.ndarray, div: str | Divergence, *,
                            printed: str | None = None) -> Sides:
    """The printed objective is a lower bound of ``D_f(p, q)`` (as eq. (fdiv_lb) is) at every ``V``.

    Args:
        Vs: discriminators ``Vs[k, n]`` (random ones and rays ``V = t * 1`` with growing t).

    Returns:
        ``Sides(D_f(p, q), [printed(V_k)], ">=")`` (a printed objective that grows without bound
        along a ray breaks it, however large the tolerance).
    """
    d = _div(div)
    name = printed if printed is not None else _PRINTED_FOR.get(d.key)
    if name is None:
        raise FdivError(f"divergence: no printed f-VIM objective for {d.key!r} (known: kl, rkl, js)")
    vals = np.array([vim_objective_printed(p, q, V, name) for V in np.atleast_2d(Vs)])
    return Sides(float(d(p, q, axis=None)), vals, ">=")


def js_vim_is_gail(p: np.ndarray, q: np.ndarray, V: np.ndarray) -> Sides:
    """"JS-VIM is exactly GAIL": ``fil_js(V) = gail(V) + 2 log 2`` at every ``V`` (shapes (n,))."""
    return Sides(vim_objective(p, q, V, "js"), gail_objective(p, q, V) + 2.0 * math.log(2.0), "==")


def gail_as_printed(p: np.ndarray, q: np.ndarray, V1: np.ndarray, V2: np.ndarray) -> Sides:
    """(gail) as printed equals GAIL's objective up to a constant: ``printed(V) - gail(V)`` equal at ``V1``, ``V2``."""
    diff = [vim_objective_printed(p, q, V, "gail") - gail_objective(p, q, V) for V in (V1, V2)]
    return Sides(diff[0], diff[1], "==")


# ------------------------------------------------ appendix D: i-VIM's optimum
def ivim_objective(mdp: FiniteMDP, expert: np.ndarray, learner: np.ndarray, V: np.ndarray) -> float:
    """Eq. (rkl:action): ``J(V) = E_{s ~ rho_pi}[E_{a ~ pi*}[-exp V(s, a)] + E_{a ~ pi}[V(s, a)]]``.

    Args:
        V: the estimator ``V[s, a]``, shape (S, A); ``-inf`` allowed where ``pi(a|s) = 0``
            (a term with zero weight contributes 0).
    """
    rho = state_distribution(mdp, learner)
    on = rho > 0  # unvisited states contribute nothing, whatever V is there
    V = np.asarray(V, dtype=float)[on]
    pe, pl = expert[on], learner[on]
    with np.errstate(over="ignore"):
        e = np.exp(np.where(pe > 0, V, 0.0))
    a = np.where(pe > 0, pe * e, 0.0)
    b = np.where(pl > 0, pl * np.where(pl > 0, V, 0.0), 0.0)
    return float(rho[on] @ (b - a).sum(axis=1))


def ivim_optimal_estimator(expert: np.ndarray, learner: np.ndarray) -> np.ndarray:
    """The paper's optimum ``V*(s, a) = log(pi(a|s) / pi*(a|s))``, shape (S, A): ``-inf`` where ``pi = 0``,
    ``+inf`` where ``pi > 0 = pi*``."""
    with np.errstate(divide="ignore"):
        log_pi, log_star = np.log(learner), np.log(expert)
    return np.where(learner > 0, log_pi - np.where(learner > 0, log_star, 0.0), -np.inf)


def _ivim_applicable(mdp: FiniteMDP, expert: np.ndarray, learner: np.ndarray) -> bool:
    """Whether ``sup_V J`` is finite: no visited state where ``pi > 0 = pi*``."""
    rho = state_distribution(mdp, learner)
    return not np.any((rho[:, None] > 0) & (learner > 0) & (expert == 0))


def ivim_optimum(mdp: FiniteMDP, expert: np.ndarray, learner: np.ndarray, deltas: np.ndarray) -> Sides:
    """i-VIM's estimator optimum: ``J(V*) >= J(V)`` for ``V* = log(pi/pi*)`` and every ``V``.

    Args:
        deltas: perturbations ``deltas[k, s, a]``; ``V_k = V* + deltas[k]`` where ``V*`` is finite,
            ``deltas[k]`` itself where it is ``-inf`` (for odd k; even k leave those at ``-inf``).

    Not applicable where ``sup_V J = inf`` (a visited state with ``pi > 0 = pi*``).
    """
    if not _ivim_applicable(mdp, expert, learner):
        return Sides(0.0, 0.0, ">=", applicable=False)
    v_star = ivim_optimal_estimator(expert, learner)
    finite = np.isfinite(v_star)
    others = []
    for k, dlt in enumerate(np.asarray(deltas, dtype=float)):
        others.append(ivim_objective(mdp, expert, learner,
                                     np.where(finite, np.where(finite, v_star, 0.0) + dlt, dlt if k % 2 else -np.inf)))
    return Sides(ivim_objective(mdp, expert, learner, v_star), np.array(others), ">=")


def ivim_optimal_value(mdp: FiniteMDP, expert: np.ndarray, learner: np.ndarray, *,
                       traj: Trajectories | None = None, limit: int = DEFAULT_TRAJECTORY_LIMIT) -> Sides:
    """At ``V* = log(pi/pi*)``: ``T (J(V*) + 1) = D_RKL(rho*(tau), rho(tau))`` (the estimator is exact)."""
    if not _ivim_applicable(mdp, expert, learner):
        return Sides(0.0, 0.0, "==", applicable=False)
    t = pair_trajectories(mdp, expert, learner, traj, limit)
    j = ivim_objective(mdp, expert, learner, ivim_optimal_estimator(expert, learner))
    return Sides(mdp.horizon * (j + 1.0), DIVERGENCES["rkl"](t.prob[0], t.prob[1]), "==")
