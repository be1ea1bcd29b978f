"""Global optima of trajectory-level kl and rkl without enumerating the class.

* **kl** is an expectation under the expert:
  ``KL(rho*(tau) || rho(tau)) = sum_t E_{s ~ rho*_t} KL(pi*(.|s) || pi_t(.|s))``.
  The learner enters only through its per-state action distributions, weighted
  by the *expert's* occupancy, so the optimum separates by state (behaviour
  cloning) and is stationary even among time-indexed policies.
* **rkl** is a finite-horizon control cost:
  ``KL(rho(tau) || rho*(tau)) = sum_t E_{s ~ rho_t} KL(pi_t(.|s) || pi*(.|s))``.
  Over time-indexed policies backward induction is exact:
  ``V_T = 0``, ``Q_t(s, a) = sum_s' P(s'|s, a) V_{t+1}(s')``,
  ``V_t(s) = min_m sum_a m(a) [log(m(a) / pi*(a|s)) + Q_t(s, a)]`` over the
  class's choices ``m`` at s.  Over stationary policies (the paper's class) the
  time-indexed value with some states pinned is a lower bound, used inside a
  best-first branch and bound that returns the certified stationary optimum.

Two classes are supported, per state: the *deterministic* class (one of the
options, e.g. a noisy one-hot move) and the *stochastic* class (any mixture of
the options, e.g. any action distribution executed under the control noise).
For the stochastic class the per-state minimiser is explicit: with the mixtures
forming the box ``lo <= m <= hi`` on the simplex (true for the noise models of
:mod:`tabular_fdiv.policy`), ``m(a) = clip(pi*(a|s) exp(-Q_t(s, a) - 1 - lam), lo, hi)``
with ``lam`` set by bisection so that ``m`` sums to one (the KKT conditions of
the strictly convex problem).
"""

from __future__ import annotations

import heapq
import math
from dataclasses import dataclass, field, replace
from typing import Any

import numpy as np

from ..divergences import DIVERGENCES, ChainRule, Divergence, get_divergence
from ..errors import FdivError
from ..occupancy import state_distribution, state_per_time
from ..policy import ProductClass
from ..problems.record import Problem
from ..resources import FLOAT, require
from ..trajectory import dp_divergence, reachable

__all__ = ["Optimum", "CLASSES", "optimize", "optimizable", "stationary_rkl", "kl_cost", "rkl_backward"]

#: The policy classes :func:`optimize` searches.
CLASSES = ("deterministic", "stochastic")

#: The trajectory recursions :func:`optimize` has exact methods for: the chain rule's one-sided terms.
_METHODS = {ChainRule(forward=1.0): "kl", ChainRule(reverse=1.0): "rkl"}


def optimizable(div: str | Divergence) -> str | None:
    """Which exact method :func:`optimize` uses for ``div`` (asked of its record): ``kl``, ``rkl`` or ``None``.

    ``kl`` for a record whose trajectory recursion is the expert-weighted chain
    rule alone (:class:`~tabular_fdiv.divergences.ChainRule` ``(1, 0)``),
    ``rkl`` for the learner-weighted one ``(0, 1)``; ``None`` for every other.
    """
    rule = get_divergence(div).trajectory
    return _METHODS.get(rule) if isinstance(rule, ChainRule) else None


@dataclass(frozen=True)
class Optimum:
    """A global optimum of a trajectory-level divergence over a policy class.

    Attributes:
        divergence: ``kl`` or ``rkl``.
        policy_class: ``deterministic`` or ``stochastic``.
        time_indexed: whether the policy may depend on time.
        value: the optimal divergence (nats).
        policy: ``pi[s, a]`` (stationary) or ``pi[t, s, a]`` for t = 0..T-1.
        choices: the option picked per state (``[s]`` or ``[t, s]``), deterministic class only.
        certified: whether ``value`` is proved optimal (always, except a
            stationary search stopped by its node limit).
        lower_bound: the best proved lower bound (equal to ``value`` when certified).
        time_indexed_value: the time-indexed optimum (a lower bound for stationary policies).
        nodes: branch-and-bound nodes expanded (0 where no search is needed).
    """

    divergence: str
    policy_class: str
    time_indexed: bool
    value: float
    policy: np.ndarray
    choices: np.ndarray | None
    certified: bool
    lower_bound: float
    time_indexed_value: float
    nodes: int = 0
    notes: dict[str, Any] = field(default_factory=dict)

    def to_dict(self) -> dict[str, Any]:
        """The certificate as plain data: ``{"divergence", "class", "time_indexed", "value", "certified",
        "lower_bound", "time_indexed_value", "nodes"}`` (the policy is shaped by the caller, who knows the labels)."""
        return {"divergence": self.divergence, "class": self.policy_class, "time_indexed": self.time_indexed,
                "value": self.value, "certified": self.certified, "lower_bound": self.lower_bound,
                "time_indexed_value": self.time_indexed_value, "nodes": self.nodes}


def _options(problem: Problem) -> ProductClass:
    pc = problem.policy_class
    if not isinstance(pc, ProductClass):
        raise FdivError("policy class: optimisation needs a per-state (product) class, not an explicit list")
    return pc


def _box(pc: ProductClass) -> tuple[np.ndarray, np.ndarray]:
    """``lo[s, a]``, ``hi[s, a]``: the mixtures of the options, when they form a box on the simplex."""
    lo = np.stack([o.min(axis=0) for o in pc.options])
    hi = np.stack([o.max(axis=0) for o in pc.options])
    for s, o in enumerate(pc.options):
        if o.shape[0] == 1:
            continue
        A = o.shape[1]
        # vertices of {lo <= m <= hi, sum m = 1} when sum(lo) + (hi - lo)_a = 1: one coordinate high
        ok = o.shape[0] == A and np.allclose(np.sort(o, axis=0)[:-1], lo[s][None], atol=1e-12) and \
            np.allclose(lo[s].sum() + (hi[s] - lo[s]), 1.0, atol=1e-12)
        if not ok:
            raise FdivError(f"policy class: the mixtures of the options at state {s} are not a box on the simplex; "
                            "the stochastic class needs options that are one action each under linear noise")
    return lo, hi


def _kl_terms(m: np.ndarray, expert: np.ndarray) -> np.ndarray:
    """``KL(m || pi*) = sum_a m(a) log(m(a)/pi*(a))`` over the last axis, from the registry (``inf`` where
    ``pi* = 0 < m``)."""
    return DIVERGENCES["kl"](m, expert, axis=-1)


def kl_cost(problem: Problem) -> tuple[list[np.ndarray], np.ndarray]:
    """Per state and option: ``KL(pi*(.|s) || option)``, and the expert's average occupancy.

    Returns:
        ``(cost[s][k] as a ragged list of arrays, rho*[s])``.
    """
    pc = _options(problem)
    rho_star = state_distribution(problem.mdp, problem.expert)
    kl = DIVERGENCES["kl"]
    cost = [kl(problem.expert[s][None], o, axis=-1) for s, o in enumerate(pc.options)]
    return cost, rho_star


def _kl_optimum(problem: Problem, klass: str, time_indexed: bool) -> Optimum:
    pc = _options(problem)
    T = problem.mdp.horizon
    cost, rho_star = kl_cost(problem)
    visited = reachable(problem.mdp, problem.expert[None])[0].any(axis=0)  # the one rule for inf
    if klass == "deterministic":
        choices = np.array([int(np.argmin(c)) for c in cost])
        per = np.array([c[k] for c, k in zip(cost, choices)])
        policy = pc.policies(choices)[0]
    else:
        lo, hi = _box(pc)
        # the expert's own distribution, projected on the box, is the KL minimiser when it lies inside
        policy = np.stack([_kl_projection(problem.expert[s], lo[s], hi[s]) for s in range(len(pc.options))])
        per = DIVERGENCES["kl"](problem.expert, policy, axis=-1)
        choices = None
    value = float(T * np.sum(np.where(visited, rho_star * np.where(visited, per, 0.0), 0.0)))
    if np.any(visited & np.isinf(per)):
        value = math.inf
    if time_indexed:
        policy = np.broadcast_to(policy, (T,) + policy.shape).copy()
        choices = None if choices is None else np.broadcast_to(choices, (T, choices.size)).copy()
    return Optimum("kl", klass, time_indexed, value, policy, choices, True, value, value, 0,
                   {"note": "kl separates by state: the stationary optimum is also time-indexed optimal"})


def _kl_projection(p: np.ndarray, lo: np.ndarray, hi: np.ndarray) -> np.ndarray:
    """``argmin_m KL(p || m)`` over ``{lo <= m <= hi, sum m = 1}``: ``m = clip(p / mu, lo, hi)``."""
    if np.all(p >= lo - 1e-15) and np.all(p <= hi + 1e-15):
        return p.copy()

    def total(mu: float) -> float:
        return float(np.clip(p / mu, lo, hi).sum())

    a, b = 1e-12, 1e12  # total decreases in mu
    for _ in range(200):
        mid = math.sqrt(a * b)
        if total(mid) > 1.0:
            a = mid
        else:
            b = mid
    m = np.clip(p / math.sqrt(a * b), lo, hi)
    return m / m.sum()


def _soft_box(expert: np.ndarray, Q: np.ndarray, lo: np.ndarray, hi: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Per state: ``argmin_m sum_a m (log(m / pi*) + Q)`` over the box simplex, and its value.

    ``m(a) = clip(pi*(a) exp(-Q(a) - 1 - lam), lo, hi)``, ``lam`` by bisection
    (vectorised over states).  Entries with ``pi* = 0`` are held at ``lo``
    (the value is ``inf`` when ``lo > 0`` there).
    """
    S, A = expert.shape
    with np.errstate(divide="ignore"):
        # the log of the unclipped m at lam = 0
        base = np.where(expert > 0, np.log(np.where(expert > 0, expert, 1.0)) - Q - 1.0, -np.inf)
    lo_lam = np.full(S, -800.0)
    hi_lam = np.full(S, 800.0)
    finite_base = np.where(np.isfinite(base), base, 0.0)
    shift = finite_base.max(axis=1)  # centre the bracket
    lo_lam += shift
    hi_lam += shift

    def m_of(lam: np.ndarray) -> np.ndarray:
        with np.errstate(over="ignore", under="ignore"):
            raw = np.exp(np.clip(base - lam[:, None], -745.0, 700.0))
        raw = np.where(np.isfinite(base), raw, 0.0)
        return np.clip(raw, lo, hi)

    for _ in range(120):
        mid = 0.5 * (lo_lam + hi_lam)
        over = m_of(mid).sum(axis=1) > 1.0
        lo_lam = np.where(over, mid, lo_lam)
        hi_lam = np.where(over, hi_lam, mid)
    m = m_of(0.5 * (lo_lam + hi_lam))
    m = m / m.sum(axis=1, keepdims=True)
    value = _kl_terms(m, expert) + np.sum(m * Q, axis=1)
    return m, value


def rkl_backward(problem: Problem, klass: str = "deterministic",
                 pinned: np.ndarray | None = None) -> tuple[float, np.ndarray, np.ndarray | None, np.ndarray]:
    """Backward induction for trajectory rkl over time-indexed policies.

    Args:
        problem: MDP, expert, per-state class.
        klass: ``deterministic`` (one option per state and time) or ``stochastic``.
        pinned: for the deterministic class, ``pinned[s] = k`` fixes state s to
            option k at every time (-1: free per time).  Used as the bound of the
            stationary search.

    Returns:
        ``(value, policy[t, s, a], choices[t, s] or None, V[t, s])`` for t = 0..T-1.
    """
    pc = _options(problem)
    mdp, expert = problem.mdp, problem.expert
    S, A, T = mdp.n_states, mdp.n_actions, mdp.horizon
    K = max(pc.sizes)
    require("horizon", (float(T) * S * (A + 3) + 4.0 * S * K * A) * FLOAT,
            f"backward induction over {T} steps, {S} states and {A} actions")
    V = np.zeros(S)
    values = np.zeros((T, S))
    policy = np.empty((T, S, A))
    choices = np.empty((T, S) if klass == "deterministic" else (0, S), dtype=np.int64)
    if klass == "deterministic":
        sizes = np.array(pc.sizes)
        K = int(sizes.max())
        opts = np.zeros((S, K, A))
        valid = np.zeros((S, K), dtype=bool)
        for s, o in enumerate(pc.options):
            opts[s, : o.shape[0]] = o
            valid[s, : o.shape[0]] = True
        if pinned is not None:
            pin = np.asarray(pinned)
            fixed = pin >= 0
            valid[fixed] = False
            valid[fixed, pin[fixed]] = True
        own = _kl_terms(opts, expert[:, None, :])  # (S, K): KL(option || pi*)
    else:
        lo, hi = _box(pc)
    for t in range(T - 1, -1, -1):
        Q = mdp.expect(V).reshape(S, A)  # sum_s' P[s, a, s'] V[s']
        if klass == "deterministic":
            cost = own + np.einsum("ska,sa->sk", opts, Q)
            cost = np.where(valid, cost, np.inf)
            k = np.argmin(cost, axis=1)
            V = cost[np.arange(S), k]
            choices[t] = k
            policy[t] = opts[np.arange(S), k]
        else:
            m, V = _soft_box(expert, Q, lo, hi)
            policy[t] = m
        values[t] = V
    return float(mdp.rho0 @ values[0]), policy, choices if klass == "deterministic" else None, values


def _rkl_pinned(problem: Problem, pinned: np.ndarray) -> tuple[float, np.ndarray, np.ndarray]:
    """:func:`rkl_backward` over deterministic time-indexed policies with ``pinned`` states: (value,
    policy[t, s, a], choices[t, s])."""
    value, policy, choices, _ = rkl_backward(problem, "deterministic", pinned)
    return value, policy, np.zeros((0, 0), dtype=np.int64) if choices is None else choices


def stationary_rkl(problem: Problem, policy: np.ndarray) -> float:
    """Exact trajectory rkl of one stationary policy: ``T E_{s ~ rho_pi} KL(pi(.|s) || pi*(.|s))``.

    The recursion of :func:`~tabular_fdiv.trajectory.dp_divergence`, whose
    reachability rule decides ``inf``.
    """
    return float(dp_divergence(problem.mdp, problem.expert, policy, "rkl"))


def _stationary_rkl_search(problem: Problem, max_nodes: int, progress: Any = None) -> Optimum:
    pc = _options(problem)
    free0 = np.array([-1 if k > 1 else 0 for k in pc.sizes])
    ti_value, ti_policy, ti_choices = _rkl_pinned(problem, free0)

    def complete(pin: np.ndarray, choices: np.ndarray) -> np.ndarray:
        """A stationary completion: pinned states keep their option, free ones take the t = 0 choice."""
        return np.where(pin >= 0, pin, choices[0])

    best_choice = complete(free0, ti_choices)
    best = stationary_rkl(problem, pc.policies(best_choice)[0])
    rho_relaxed = state_distribution(problem.mdp, ti_policy[0])
    heap: list[tuple[float, int, np.ndarray, np.ndarray]] = [(ti_value, 0, free0, ti_choices)]
    counter, nodes, lower = 1, 0, ti_value

    def tol() -> float:
        return 1e-12 * max(1.0, abs(best))

    gap0 = best - ti_value

    def report(lower_now: float) -> None:
        """Progress as the closed share of the initial gap between the best policy and the bound."""
        if progress is not None:
            closed = 1.0 if not gap0 > 0 or not math.isfinite(gap0) else 1.0 - max(best - lower_now, 0.0) / gap0
            progress(round(1000 * min(max(closed, 0.0), 1.0)), 1000, "search")

    while heap:
        bound, _, pin, choices = heapq.heappop(heap)
        lower = bound
        if bound >= best - tol():
            lower = best
            heap.clear()
            break
        if nodes >= max_nodes:
            heapq.heappush(heap, (bound, counter, pin, choices))
            break
        nodes += 1
        report(bound)
        cand = complete(pin, choices)
        v = stationary_rkl(problem, pc.policies(cand)[0])
        if v < best:
            best, best_choice = v, cand
        if v <= bound + tol():
            continue  # the stationary completion attains this subtree's bound
        # branch on a free state whose relaxed choice changes over time, most visited first
        varying = [s for s in np.flatnonzero(pin < 0) if np.any(choices[:, s] != choices[0, s])]
        if not varying:
            continue
        s = max(varying, key=lambda x: rho_relaxed[x])
        for k in range(pc.sizes[s]):
            child = pin.copy()
            child[s] = k
            cb, _, cc = _rkl_pinned(problem, child)
            if cb < best - tol():
                heapq.heappush(heap, (cb, counter, child, cc))
                counter += 1
    certified = not heap
    lower_bound = best if certified else min(lower, best)
    report(lower_bound)
    return Optimum("rkl", "deterministic", False, best, pc.policies(best_choice)[0], best_choice, certified,
                   lower_bound, ti_value, nodes, {"gap_to_time_indexed": best - ti_value})


def optimize(problem: Problem, divergence: str, *, klass: str = "deterministic",
             time_indexed: bool = False, max_nodes: int = 100_000, progress: Any = None) -> Optimum:
    """The global optimum of trajectory-level ``kl`` or ``rkl`` over the class.

    Args:
        problem: MDP, expert and a per-state class.
        divergence: ``kl`` or ``rkl``, or any record whose trajectory recursion is
            theirs (:func:`optimizable`).
        klass: ``deterministic`` (one option per state) or ``stochastic`` (mixtures).
        time_indexed: optimise over policies that may depend on time.
        max_nodes: node limit of the stationary rkl search (then ``certified`` is
            False and ``lower_bound`` says how far the optimum can be).
        progress: ``progress(done, 1000, "search")`` as the search closes the gap
            between its best policy and its bound.
    """
    if klass not in CLASSES:
        raise FdivError(f"class: unknown class {klass!r} (known: {', '.join(CLASSES)})")
    method = optimizable(divergence)
    if method is None:
        raise FdivError(f"divergence: optimize handles kl and rkl (records with a one-sided chain-rule "
                        f"recursion), got {divergence!r}")
    result = _optimum(problem, method, klass, time_indexed, max_nodes, progress)
    key = get_divergence(divergence).key  # the record's key, where a registered record has the method's recursion
    return result if result.divergence == key else replace(result, divergence=key)


def _optimum(problem: Problem, method: str, klass: str, time_indexed: bool, max_nodes: int,
             progress: Any) -> Optimum:
    """The optimum by ``method`` (``kl`` or ``rkl``) over the class."""
    if method == "kl":
        return _kl_optimum(problem, klass, time_indexed)
    if time_indexed:
        value, policy, choices, _ = rkl_backward(problem, klass)
        return Optimum("rkl", klass, True, value, policy, choices, True, value, value, 0)
    if klass == "deterministic":
        return _stationary_rkl_search(problem, int(max_nodes), progress)
    # stochastic stationary: no exact method here; report the time-indexed bound and a stationary candidate
    value, policy, _, _ = rkl_backward(problem, "stochastic")
    rho_t = state_per_time(problem.mdp, policy[0])
    cand = policy[0]
    v = stationary_rkl(problem, cand)
    return Optimum("rkl", "stochastic", False, v, cand, None, math.isclose(v, value, rel_tol=1e-12, abs_tol=1e-15),
                   value, value, 0, {"note": "stationary stochastic rkl: the t = 0 time-indexed minimiser, "
                                             "certified only when it attains the time-indexed bound",
                                     "visited_at_t0": rho_t.tolist()})
