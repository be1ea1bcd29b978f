"""Trajectory-level divergences without enumeration.

The trajectory likelihood ratio is a product over time,
``rho*(tau) / rho(tau) = prod_t pi*(a_t | s_{t-1}) / pi(a_t | s_{t-1})`` (the
dynamics cancel), so some divergences factorise:

* ``kl`` and ``rkl`` by the chain rule: ``KL = T E_{s ~ rho*} KL(pi*(.|s) || pi(.|s))``
  and ``RKL = T E_{s ~ rho_pi} KL(pi(.|s) || pi*(.|s))``; ``jeffreys`` is their sum;
* the alpha family through ``S_a = sum_tau rho*(tau)^a rho(tau)^(1-a)``, a forward
  recursion over states in O(T S^2 A) per policy:
  ``D_alpha = (S_a - 1) / (a (a - 1))``; ``hellinger = 2 - 2 S_(1/2)``,
  ``pearson = S_2 - 1``, ``neyman = S_(-1) - 1``.  The recursion is rescaled at
  every step, so ``log S_a`` is exact where ``S_a`` itself would under- or
  overflow.

Where a divergence is infinite is decided on the supports (boolean
reachability), never from floating-point masses that may underflow.  Every
other divergence (``tv``, ``js``, ``gan``, ``js_weighted``) is exact by
enumeration up to the trajectory limit and, beyond it, estimated by Monte Carlo
with a 95% confidence interval (:func:`monte_carlo_divergence`).
"""

from __future__ import annotations

from dataclasses import dataclass
import math
from typing import Any

import numpy as np

from .divergences import DIVERGENCES, AlphaSum, ChainRule, Divergence, get_divergence
from .errors import FdivError
from .mdp import FiniteMDP
from .occupancy import trusted_state_distribution, propagate
from .policy import as_policy_batch
from .resources import FLOAT, require
from .sampling import categorical

__all__ = [
    "reachable", "ever_reachable", "DP_DIVERGENCES", "supports_dp", "alpha_of", "dp_divergence", "log_alpha_sum",
           "TrajectoryEstimate", "monte_carlo_divergence", "sample_trajectories"]

#: The built-in rows whose trajectory-level value has an exact recursion (their record's ``trajectory``).
DP_DIVERGENCES = tuple(k for k, d in DIVERGENCES.items() if d.trajectory is not None)


def alpha_of(div: Divergence) -> float | None:
    """The order a of the alpha-type sum behind ``div`` (its record's :class:`AlphaSum`; None otherwise)."""
    return div.trajectory.order if isinstance(div.trajectory, AlphaSum) else None


def supports_dp(div: str | Divergence) -> bool:
    """Whether :func:`dp_divergence` computes ``div`` exactly: its record has a ``trajectory`` recursion."""
    return get_divergence(div).trajectory is not None


def reachable(mdp: FiniteMDP, pi: np.ndarray) -> np.ndarray:
    """``R[n, t, s]``: s reachable at time t (t = 0..T-1) under ``pi[n, s, a]``, from the supports alone.

    This is the one rule that decides where a divergence is infinite (here, in
    :mod:`tabular_fdiv.analysis.optimize` and in the recursions): a state counts as
    visited when a positive-probability path reaches it, never by testing a
    float occupancy against zero (which underflows on long horizons).  Each
    step is one product of 0/1 floats with the support of ``P`` (exact: the
    counts are small integers, clipped back to 0/1 every step).
    """
    pi = np.asarray(pi)
    n, S, _ = pi.shape
    require("horizon", float(n) * mdp.horizon * S, f"the reachable sets of {n} policies over {mdp.horizon} steps")
    R = np.zeros((n, mdp.horizon, S), dtype=bool)
    R[:, 0] = mdp.rho0 > 0

    def clip(rows: slice, t: int, x: np.ndarray) -> np.ndarray:
        R[rows, t] = x > 0
        return R[rows, t].astype(float)

    propagate(mdp, (pi > 0).astype(float), R[:, 0].astype(float), mdp.horizon - 1, clip, support=True)
    return R


def ever_reachable(mdp: FiniteMDP, pi: np.ndarray) -> np.ndarray:
    """``E[n, s]``: s reachable at some time t < T under ``pi[n, s, a]`` (:func:`reachable`, any over t).

    Memory ``O(n S)``; stops early once the reachable set of a step repeats the
    previous one (it then stays fixed).
    """
    pi = np.asarray(pi)
    n, S, _ = pi.shape
    ever = np.broadcast_to(mdp.rho0 > 0, (n, S)).copy()
    last = ever.copy()

    def clip(rows: slice, t: int, x: np.ndarray) -> np.ndarray | None:
        now = x > 0
        if np.array_equal(now, last[rows]):
            return None  # the same set as the step before: it stays fixed
        ever[rows] |= now
        last[rows] = now
        return now.astype(float)

    propagate(mdp, (pi > 0).astype(float), ever.astype(float), mdp.horizon - 1, clip, support=True)
    return ever


def _missing(expert: np.ndarray, learner: np.ndarray) -> np.ndarray:
    """``M[n, s]``: some action has ``expert > 0 = learner`` at state s."""
    return ((expert > 0) & (learner == 0)).any(axis=-1)


def _infinite_kl(mdp: FiniteMDP, expert: np.ndarray, learner: np.ndarray,
                 mass: np.ndarray | None = None) -> np.ndarray:
    """``KL(rho*(tau) || rho(tau)) = inf``: the expert reaches a state where the learner lacks an action.

    ``mass[s]``, the expert's average state distribution where the caller has it,
    settles every state it gives positive mass (positive float mass proves a
    positive path); the support recursion runs only for learners whose missing
    actions all sit at zero mass (which may be underflow).
    """
    return _reaches(mdp, expert[None], _missing(expert[None], learner), None if mass is None else mass[None])


def _infinite_rkl(mdp: FiniteMDP, expert: np.ndarray, learner: np.ndarray,
                  mass: np.ndarray | None = None) -> np.ndarray:
    """``KL(rho(tau) || rho*(tau)) = inf``: the learner reaches a state where it does what the expert never does.

    ``mass[n, s]``: the learners' average state distributions, as in :func:`_infinite_kl`.
    """
    return _reaches(mdp, learner, _missing(learner, expert[None]), mass)


def _reaches(mdp: FiniteMDP, walkers: np.ndarray, missing: np.ndarray, mass: np.ndarray | None) -> np.ndarray:
    """``out[n]``: policy ``walkers[n]`` (or the one walker) reaches, at some t < T, a state where ``missing[n]``."""
    out = np.zeros(missing.shape[0], dtype=bool)
    todo = missing.any(axis=-1)
    if mass is not None:
        out = (missing & (np.broadcast_to(mass, missing.shape) > 0)).any(axis=-1)
        todo &= ~out
    if todo.any():
        reach = ever_reachable(mdp, walkers if walkers.shape[0] == 1 else walkers[todo])
        out[todo] = (missing[todo] & reach).any(axis=-1)
    return out


def log_alpha_sum(mdp: FiniteMDP, expert: np.ndarray, learner: np.ndarray, alpha: float) -> np.ndarray:
    """``log sum_tau rho*(tau)^a rho(tau)^(1-a)`` over every pair, shape (n,), by a rescaled recursion.

    Terms with a zero factor are dropped (they are zero, or make the divergence
    infinite, which the caller decides from the supports).

    Args:
        expert: ``pi*[s, a]``; learner: ``pi[n, s, a]``.
    """
    both = (expert[None] > 0) & (learner > 0)
    with np.errstate(divide="ignore"):
        log_k = np.where(both, alpha * np.log(np.where(both, expert[None], 1.0))
                         + (1 - alpha) * np.log(np.where(both, learner, 1.0)), -np.inf)
    n, S, A = learner.shape
    shift = np.where(np.isfinite(log_k), log_k, -np.inf).max(axis=(1, 2), keepdims=True)  # per policy
    shift = np.where(np.isfinite(shift), shift, 0.0)
    K = np.exp(log_k - shift)  # (n, S, A), entries <= 1
    log_scale = np.zeros(n)
    alive = np.ones(n, dtype=bool)

    def rescale(rows: slice, t: int, W: np.ndarray) -> np.ndarray:
        c = W.sum(axis=1)
        alive[rows] &= c > 0
        c = np.where(c > 0, c, 1.0)
        log_scale[rows] += np.log(c)
        return W / c[:, None]

    propagate(mdp, K, np.broadcast_to(mdp.rho0, (n, S)), mdp.horizon, rescale)
    out = log_scale + mdp.horizon * shift[:, 0, 0]
    return np.where(alive, out, -np.inf)


def dp_divergence(mdp: FiniteMDP, expert: np.ndarray, learner: np.ndarray, div: str | Divergence,
                  ) -> Any:  # an array over the learners, a float for one learner
    """Exact ``D_f(rho*(tau), rho_pi(tau))`` without enumerating trajectories.

    Args:
        mdp: the MDP.
        expert: ``pi*[s, a]``.
        learner: ``pi[s, a]`` or ``pi[n, s, a]``.
        div: a record with a ``trajectory`` recursion (:data:`DP_DIVERGENCES`, any ``alpha=a``).

    Returns:
        Values, shape (n,) (a float for one learner).

    Raises:
        FdivError: for a divergence without a recursion.
    """
    d = get_divergence(div)
    form = d.trajectory
    if form is None:
        exact = ", ".join(k for k, e in DIVERGENCES.items() if e.trajectory is not None)
        raise FdivError(f"divergence: {d.key!r} has no exact trajectory recursion "
                        f"(exact: {exact}); enumerate or use monte_carlo_divergence")
    single = np.ndim(learner) == 2
    pe = as_policy_batch(expert, mdp.n_states, mdp.n_actions, "expert")[0]
    pl = as_policy_batch(learner, mdp.n_states, mdp.n_actions, "learner")
    if isinstance(form, ChainRule):
        kl = DIVERGENCES["kl"]
        T = mdp.horizon
        out = np.zeros(pl.shape[0])
        if form.forward:
            rho_star = trusted_state_distribution(mdp, pe[None])[0]
            per = kl(pe[None], pl, axis=-1)  # (n, S): KL(pi*(.|s) || pi(.|s))
            finite = np.where(rho_star[None] > 0, np.where(np.isfinite(per), per, 0.0), 0.0)
            out += form.forward * np.where(_infinite_kl(mdp, pe, pl, rho_star), np.inf,
                                           T * np.einsum("ns,s->n", finite, rho_star))
        if form.reverse:
            rho = trusted_state_distribution(mdp, pl)  # (n, S)
            per = kl(pl, pe[None], axis=-1)  # KL(pi(.|s) || pi*(.|s))
            finite = np.where(rho > 0, np.where(np.isfinite(per), per, 0.0), 0.0)
            inf_rkl = _infinite_rkl(mdp, pe, pl, rho)
            out += form.reverse * np.where(inf_rkl, np.inf, T * np.einsum("ns,ns->n", finite, rho))
    else:
        a = form.order
        log_s = log_alpha_sum(mdp, pe, pl, a)
        with np.errstate(over="ignore"):
            out = np.expm1(log_s) / form.den  # hellinger: den -1/2, pearson and neyman: 1, alpha=a: a (a - 1)
        if a > 1:
            out = np.where(_infinite_kl(mdp, pe, pl), np.inf, out)
        elif a < 0:
            out = np.where(_infinite_rkl(mdp, pe, pl), np.inf, out)
    return float(out[0]) if single else out


# ------------------------------------------------------------ Monte Carlo
def sample_trajectories(mdp: FiniteMDP, pi: np.ndarray, n: int, rng: np.random.Generator,
                        ) -> tuple[np.ndarray, np.ndarray]:
    """``n`` trajectories of one policy: ``states[n, T + 1]``, ``actions[n, T]``."""
    require("samples", float(n) * (2 * mdp.horizon + 4 + 2 * mdp.n_actions) * FLOAT,
            f"{n} trajectories of {mdp.horizon} steps")
    pi = as_policy_batch(pi, mdp.n_states, mdp.n_actions)[0]
    states = np.empty((n, mdp.horizon + 1), dtype=int)
    actions = np.empty((n, mdp.horizon), dtype=int)
    # s_0 by the inverse CDF of rho0 (the draw categorical() makes for n equal rows, without building them)
    cdf0 = np.cumsum(mdp.rho0)
    states[:, 0] = np.minimum(np.searchsorted(cdf0, rng.random(n) * cdf0[-1], side="left"), mdp.n_states - 1)
    for t in range(mdp.horizon):
        actions[:, t] = categorical(rng, pi[states[:, t]])
        states[:, t + 1] = mdp.sample_next(rng, states[:, t], actions[:, t])
    return states, actions


@dataclass(frozen=True)
class TrajectoryEstimate:
    """A Monte Carlo estimate of a trajectory-level divergence.

    Attributes:
        value: the estimate; ci95: (lo, hi), a normal-approximation 95% interval;
        samples: trajectories drawn; exact: always ``False``.
    """

    value: float
    ci95: tuple[float, float]
    samples: int
    exact: bool = False


def monte_carlo_divergence(mdp: FiniteMDP, expert: np.ndarray, learner: np.ndarray, div: str | Divergence, *,
                           samples: int = 20_000, rng: np.random.Generator) -> TrajectoryEstimate:
    """Unbiased estimate of ``D_f(rho*(tau), rho(tau))`` from trajectories of the mixture ``m = (p + q)/2``.

    ``D_f = E_m[q f(p/q) / m] = E_m[2 f(u) / (1 + u)]`` with ``u`` the trajectory
    likelihood ratio, computed exactly from the policies (the dynamics cancel);
    ``u = inf`` contributes ``2 f'(inf)`` and ``u = 0`` contributes ``2 f(0)``.  The
    integrand is bounded when ``f(0)`` and ``f'(inf)`` are finite (tv, js, gan,
    js_weighted, hellinger), which is where this estimator is meant to be used.
    """
    d = get_divergence(div)
    if int(samples) < 2:
        raise FdivError(f"mc_samples: must be >= 2, got {samples!r}")
    require("mc_samples", float(samples) * (4 * mdp.horizon + 8 + 2 * mdp.n_actions) * FLOAT,
            f"{int(samples)} Monte Carlo trajectories of {mdp.horizon} steps")
    pe = as_policy_batch(expert, mdp.n_states, mdp.n_actions, "expert")[0]
    pl = as_policy_batch(learner, mdp.n_states, mdp.n_actions, "learner")[0]
    n_e = int(rng.binomial(int(samples), 0.5))
    parts = [sample_trajectories(mdp, pe, n_e, rng), sample_trajectories(mdp, pl, int(samples) - n_e, rng)]
    states = np.concatenate([p[0] for p in parts])
    actions = np.concatenate([p[1] for p in parts])
    s_prev = states[:, :-1]
    with np.errstate(divide="ignore"):
        log_e = np.log(pe[s_prev, actions]).sum(axis=1)
        log_l = np.log(pl[s_prev, actions]).sum(axis=1)
    g = np.empty(states.shape[0])
    only_e, only_l = np.isinf(log_l), np.isinf(log_e)
    both = ~(only_e | only_l)
    g[only_e] = 2.0 * d.f_prime_at_inf
    g[only_l] = 2.0 * d.f_at_zero
    with np.errstate(over="ignore"):
        u = np.exp(log_e[both] - log_l[both])
    big = ~np.isfinite(u)
    vals = np.empty(u.shape)
    vals[big] = 2.0 * d.f_prime_at_inf
    ub = u[~big]
    vals[~big] = 2.0 * d.terms(ub, np.ones_like(ub)) / (1.0 + ub)
    g[both] = vals
    mean = float(g.mean())
    half = 1.96 * float(g.std(ddof=1)) / math.sqrt(g.size) if np.all(np.isfinite(g)) else math.inf
    return TrajectoryEstimate(mean, (mean - half, mean + half), int(g.size))
