"""The paper's learning algorithms and the H3 experiments, without autodiff.

* :func:`landscape`: exact divergence as a function of the policy angle(s), every
  local minimum located (grid, then bounded refinement) and classified;
* :func:`f_vim`: Algorithm 1 (f-VIM) for any registry divergence: a tabular
  estimator ``V_w`` by gradient ascent on the variational objective, the policy by
  policy gradient with ``Q^{f*(g_f(V_w))}``; sampled (expert and learner
  state-action pairs) or exact (exact occupancies in both updates);
* :func:`i_vim`: Algorithm 2 for reverse KL with an interactive expert;
* :func:`interactive_dre`: Algorithm 3 (least-squares DRE, cost-sensitive
  classification, data aggregation) with the theorem's gamma and epsilon_class;
* :func:`behaviour_cloning` and :func:`dagger`;

The H3 experiment over many seeds lives in :mod:`tabular_fdiv.paper.h3`.

Every gradient is hand-written (see :mod:`tabular_fdiv.parametric`); numpy and
scipy only.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Iterator, Sequence
from dataclasses import dataclass, field
from functools import partial
from typing import Any

import numpy as np
from scipy.optimize import minimize_scalar

from ..divergences import Divergence, get_divergence, parse_divergences
from ..errors import FdivError
from ..occupancy import (
    cost_to_go,
    state_action_distribution,
    state_distribution,
    state_per_time,
)
from ..parametric import PolicyFamily, divergence_values, objective, policy_gradient
from ..policy import ProductClass
from ..problems.record import Problem
from ..registry import Registry, check_options
from ..resources import FLOAT, PY_FLOAT, require
from ..sampling import categorical
from ..trajectory import dp_divergence, sample_trajectories
from .estimation import conditional_ratio, discriminator_ascent

__all__ = ["ALGORITHMS", "TrainResult", "train", "f_vim", "f_vim_exact_batch", "i_vim", "interactive_dre",
           "behaviour_cloning", "dagger", "landscape", "LandscapeResult",
           "Algorithm", "get_algorithm"]

#: ``progress(done, total, stage)``: called as work finishes (``stage`` names a part, or ``None``).
Progress = Callable[[int, int, "str | None"], None]


def _ticks(iterations: int, progress: Progress | None) -> Iterator[int]:
    """``range(iterations)``, calling ``progress(i + 1, iterations, None)`` after each step."""
    n = int(iterations)
    for i in range(n):
        yield i
        if progress is not None:
            progress(i + 1, n, None)


#: The divergences recorded after every iteration (exact, state-action level).
CURVE = ("rkl", "js", "kl")


@dataclass
class TrainResult:
    """The outcome of one training run.

    Attributes:
        algo, env, seed: what ran.
        history: per iteration ``{"iteration", "divergences": {rkl, js, kl: exact state-action value}}``.
        policies: the executed policy after each iteration ``[N + 1, S, A]`` (iteration 0: the initial one).
        final_policy: ``pi[s, a]`` after the last iteration.
        theta: the final angles (parametric algorithms), else ``None``.
        collapsed, mode, share: the problem's mode classifier on the final policy
            (:meth:`~tabular_fdiv.problems.record.Problem.classify`; ``None`` without one).
        extras: algorithm-specific numbers (interactive DRE: gamma, epsilon_class, the bound).
    """

    algo: str
    env: str
    seed: int
    history: list[dict[str, Any]]
    policies: np.ndarray
    final_policy: np.ndarray
    theta: np.ndarray | None
    collapsed: bool | None
    mode: str | None
    share: float | None
    extras: dict[str, Any] = field(default_factory=dict)

    def to_dict(self) -> dict[str, Any]:
        """``{"algo", "seed", "iterations", "final_policy", "collapsed", "mode", "share", "theta", "extras"}``."""
        return {"algo": self.algo, "seed": self.seed, "iterations": self.history,
                "final_policy": self.final_policy.tolist(), "collapsed": self.collapsed, "mode": self.mode,
                "share": self.share, "theta": None if self.theta is None else self.theta.tolist(),
                "extras": dict(self.extras)}


def _record(problem: Problem, pis: list[np.ndarray]) -> list[dict[str, Any]]:
    return [{"iteration": i, "divergences": divergence_values(problem, pi, CURVE)} for i, pi in enumerate(pis)]


def _finish(problem: Problem, algo: str, seed: int, pis: list[np.ndarray], theta: np.ndarray | None,
            extras: dict[str, Any] | None = None) -> TrainResult:
    final = pis[-1]
    c, mode, share = problem.classify(final)
    return TrainResult(algo, problem.kind, seed, _record(problem, pis), np.stack(pis), final,
                       theta, c, mode if c else None, share, extras or {})


def _init_theta(family: PolicyFamily, rng: np.random.Generator, init: float | Sequence[float] | None) -> np.ndarray:
    if init is None:
        return rng.uniform(-math.pi, math.pi, size=family.dim)
    th = np.broadcast_to(np.asarray(init, dtype=float), (family.dim,)).copy()
    if not np.all(np.isfinite(th)):
        raise FdivError(f"init: must be finite angles, got {init!r}")
    return th


def _pairs(problem: Problem, pi: np.ndarray, n: int, rng: np.random.Generator) -> tuple[np.ndarray, np.ndarray]:
    """ceil(n / T) learner trajectories: states[m, T + 1], actions[m, T]."""
    return sample_trajectories(problem.mdp, pi, max(1, -(-n // problem.mdp.horizon)), rng)


def _score_pg(problem: Problem, family: PolicyFamily, theta: np.ndarray, states: np.ndarray,
              actions: np.ndarray, cost: np.ndarray) -> np.ndarray:
    """Sampled policy gradient ``mean_traj sum_t dlog pi(a_t|s_{t-1}) Q_hat_t / T`` with cost-to-go ``Q_hat``.

    ``cost[s, a]`` is the per-step cost; ``Q_hat_t = sum_{i >= t} cost(s_{i-1}, a_i)``.
    """
    pi = family.policy(theta)
    dpi = family.policy_jacobian(theta)  # (k, J, A)
    T = problem.mdp.horizon
    s_prev = states[:, :-1]
    c = cost[s_prev, actions]  # (m, T)
    q_hat = np.cumsum(c[:, ::-1], axis=1)[:, ::-1]
    where = np.full(problem.mdp.n_states, -1)
    where[family.free] = np.arange(family.free.size)
    k = where[s_prev]
    on = k >= 0
    g = np.zeros(dpi.shape[:2])
    score = dpi[k[on], :, actions[on]] / pi[s_prev[on], actions[on]][:, None]  # (visits, J)
    np.add.at(g, k[on], score * q_hat[on][:, None])
    return g.reshape(-1) / (T * states.shape[0])


def _exact_pg(problem: Problem, family: PolicyFamily, theta: np.ndarray, cost: np.ndarray) -> np.ndarray:
    """Exact gradient of ``(1/T) E sum_t cost(s_{t-1}, a_t)`` (policy-gradient theorem, exact occupancies)."""
    pi = family.policy(theta[None])
    rho_t = state_per_time(problem.mdp, pi)[:, :-1]
    Q = cost_to_go(problem.mdp, pi, cost)
    return policy_gradient(rho_t, Q, family.policy_jacobian(theta[None]), family.free)[0] / problem.mdp.horizon


def _sa_counts(problem: Problem, states: np.ndarray, actions: np.ndarray) -> np.ndarray:
    A = problem.mdp.n_actions
    X = problem.mdp.n_states * A
    return np.bincount((states[:, :-1] * A + actions).ravel(), minlength=X) / actions.size


def _exact_sa(problem: Problem, pi: np.ndarray) -> np.ndarray:
    return state_action_distribution(problem.mdp, pi).ravel()


# -------------------------------------------------------------- f-VIM
def f_vim(problem: Problem, div: str | Divergence, *, iterations: int = 200, samples: int = 500,
          lr: float = 0.5, lr_w: float = 0.5, w_steps: int = 20, seed: int = 0,
          init: float | Sequence[float] | None = None, exact: bool = False, mapping: str | None = None,
          progress: Progress | None = None) -> TrainResult:
    """Algorithm 1 (f-VIM) on the paper's parameterised class.

    Each iteration: ``w_steps`` preconditioned gradient-ascent steps on the
    tabular estimator ``V`` (as :func:`~tabular_fdiv.analysis.estimation.fgan_estimate`,
    warm-started), then one policy-gradient step with cost ``-f*(g_f(V))``.
    ``exact=True`` replaces the samples by the exact state-action distributions
    and the sampled policy gradient by the exact one.
    """
    d = get_divergence(div)
    rng = np.random.default_rng(int(seed))
    family = problem.family(mapping=mapping)
    theta = _init_theta(family, rng, init)
    if exact:  # one row of the batched exact run
        _, _, path = f_vim_exact_batch(problem, d, theta[None], iterations=iterations, lr=lr, lr_w=lr_w,
                                       w_steps=w_steps, mapping=mapping, progress=progress)
        pis = [family.policy(th[0]) for th in path]
        return _finish(problem, f"{d.key}-vim", int(seed), pis, path[-1][0])
    X = problem.mdp.n_states * problem.mdp.n_actions
    es, ea = _pairs(problem, problem.expert, samples, rng)
    p_hat = _sa_counts(problem, es, ea)
    V = np.zeros(X)
    pis = [family.policy(theta)]
    for _ in _ticks(iterations, progress):
        ls, la = _pairs(problem, pis[-1], samples, rng)
        q_hat = _sa_counts(problem, ls, la)
        V = discriminator_ascent(d, V, p_hat, q_hat, lr=lr_w, steps=w_steps)
        cost = _vim_cost(d, V, problem.mdp.n_states, problem.mdp.n_actions)
        theta = theta - lr * _score_pg(problem, family, theta, ls, la, cost)
        pis.append(family.policy(theta))
    return _finish(problem, f"{d.key}-vim", int(seed), pis, theta)


def _vim_cost(d: Divergence, V: np.ndarray, S: int, A: int) -> np.ndarray:
    """Algorithm 1's per-step cost ``-f*(g_f(V))`` as ``cost[..., s, a]``."""
    cost = -d.conjugate(d.g_f(V)).reshape(V.shape[:-1] + (S, A))
    return np.where(np.isfinite(cost), cost, 0.0)


def f_vim_exact_batch(problem: Problem, div: str | Divergence, thetas: np.ndarray, *,
                      iterations: int = 200, lr: float = 0.5, lr_w: float = 0.5, w_steps: int = 20,
                      mapping: str | None = None,
                      progress: Progress | None = None) -> tuple[np.ndarray, np.ndarray, list[np.ndarray]]:
    """Exact f-VIM for many initial angles at once (the H3 experiment vectorised over seeds).

    The same updates as :func:`f_vim` with ``exact=True``, on a leading batch axis.

    Returns:
        ``(theta[n, k] final, curve[N + 1, n]`` the exact state-action divergence per
        iteration, ``path``: the angles ``[n, k]`` after each iteration, N + 1 of them).
    """
    d = get_divergence(div)
    family = problem.family(mapping=mapping)
    n = int(np.size(thetas)) // max(family.dim, 1)
    S, A, T = problem.mdp.n_states, problem.mdp.n_actions, problem.mdp.horizon
    require("seeds", float(n) * (int(iterations) + 1) * family.dim * FLOAT
            + float(n) * (4 * T * S * A + (T + 1) * S + 6 * S * A) * FLOAT,  # Q[n, T, S, A], the gradient's product
            f"exact f-VIM for {n} initial parameters over {T} steps, {S} states and {A} actions")
    theta = np.array(thetas, dtype=float, copy=True).reshape(-1, family.dim)
    p_hat = _exact_sa(problem, problem.expert)
    V = np.zeros((n, S * A))
    free = family.free
    curve, path = [], []
    for it in range(int(iterations) + 1):
        if progress is not None and it:
            progress(it, int(iterations), None)
        path.append(theta.copy())
        pi = family.policy(theta)
        per_time = state_per_time(problem.mdp, pi)
        rho_t = per_time[:, :-1]
        q_hat = (rho_t.mean(axis=1)[:, :, None] * pi).reshape(n, -1)
        curve.append(d(p_hat[None], q_hat, axis=-1))
        if it == int(iterations):
            break
        V = discriminator_ascent(d, V, p_hat[None], q_hat, lr=lr_w, steps=w_steps)
        cost = _vim_cost(d, V, S, A)
        Q = cost_to_go(problem.mdp, pi, cost[:, None])
        g = policy_gradient(rho_t, Q, family.policy_jacobian(theta), free) / T
        theta = theta - lr * g
    return theta, np.stack(curve), path


def i_vim(problem: Problem, *, iterations: int = 200, samples: int = 500, lr: float = 0.5,
          lr_w: float = 0.5, w_steps: int = 20, seed: int = 0, init: float | Sequence[float] | None = None,
          exact: bool = False, mapping: str | None = None, progress: Progress | None = None) -> TrainResult:
    """Algorithm 2 (RKL-iVIM): the estimator learns ``log(pi / pi*)`` from a learner batch and
    expert actions queried at the learner's states; the policy follows ``Q^{V}``."""
    rng = np.random.default_rng(int(seed))
    family = problem.family(mapping=mapping)
    theta = _init_theta(family, rng, init)
    S, A = problem.mdp.n_states, problem.mdp.n_actions
    V = np.zeros(S * A)
    pis = [family.policy(theta)]
    for _ in _ticks(iterations, progress):
        pi = pis[-1]
        if exact:
            rho = state_distribution(problem.mdp, pi)
            q_hat, p_hat = (rho[:, None] * pi).ravel(), (rho[:, None] * problem.expert).ravel()
        else:
            ls, la = _pairs(problem, pi, samples, rng)
            q_hat = _sa_counts(problem, ls, la)
            s_prev = ls[:, :-1].ravel()
            a_star = categorical(rng, problem.expert[s_prev])  # the interactive expert's answers
            p_hat = np.bincount(s_prev * A + a_star, minlength=S * A) / s_prev.size
        scale = 1.0 / np.maximum(p_hat + q_hat, 1e-12)
        for _ in range(int(w_steps)):  # maximise q.V - p.exp(V): V* = log(q / p) = log(pi / pi*)
            V = np.clip(V + lr_w * scale * (q_hat - p_hat * np.exp(V)), -30.0, 30.0)
        cost = V.reshape(S, A)
        g = _exact_pg(problem, family, theta, cost) if exact else _score_pg(problem, family, theta, ls, la, cost)
        theta = theta - lr * g
        pis.append(family.policy(theta))
    return _finish(problem, "rkl-ivim", int(seed), pis, theta)


# ------------------------------------------------------ BC and DAgger
def _fit_loglik(family: PolicyFamily, theta: np.ndarray, counts: np.ndarray, steps: int, lr: float) -> np.ndarray:
    """Gradient ascent on ``sum_{s, a} counts[s, a] log pi_theta(a|s)`` (normalised), hand-written gradient."""
    w = counts / max(counts.sum(), 1e-300)
    for _ in range(int(steps)):
        pi = family.policy(theta)
        dpi = family.policy_jacobian(theta)
        wf = w[family.free][:, None, :]  # (k, 1, A)
        pf = pi[family.free][:, None, :]
        g = np.sum(np.where(wf > 0, wf * dpi / np.where(wf > 0, pf, 1.0), 0.0), axis=-1).reshape(-1)
        theta = theta + lr * g
    return theta


def behaviour_cloning(problem: Problem, *, iterations: int = 200, samples: int = 500, lr: float = 0.5,
                      seed: int = 0, init: float | Sequence[float] | None = None, exact: bool = False,
                      mapping: str | None = None, progress: Progress | None = None) -> TrainResult:
    """Behaviour cloning: maximum likelihood of the expert's actions (KL, M-projection)."""
    rng = np.random.default_rng(int(seed))
    family = problem.family(mapping=mapping)
    theta = _init_theta(family, rng, init)
    S, A = problem.mdp.n_states, problem.mdp.n_actions
    if exact:
        counts = _exact_sa(problem, problem.expert).reshape(S, A)
    else:
        es, ea = _pairs(problem, problem.expert, samples, rng)
        counts = _sa_counts(problem, es, ea).reshape(S, A)
    pis = [family.policy(theta)]
    for _ in _ticks(iterations, progress):
        theta = _fit_loglik(family, theta, counts, 1, lr)
        pis.append(family.policy(theta))
    return _finish(problem, "bc", int(seed), pis, theta)


def dagger(problem: Problem, *, iterations: int = 50, samples: int = 500, lr: float = 0.5,
           fit_steps: int = 20, seed: int = 0, init: float | Sequence[float] | None = None,
           mapping: str | None = None, progress: Progress | None = None) -> TrainResult:
    """DAgger: roll out, label the visited states with expert actions, aggregate, refit by likelihood."""
    rng = np.random.default_rng(int(seed))
    family = problem.family(mapping=mapping)
    theta = _init_theta(family, rng, init)
    S, A = problem.mdp.n_states, problem.mdp.n_actions
    data = np.zeros((S, A))
    pis = [family.policy(theta)]
    for _ in _ticks(iterations, progress):
        ls, _ = _pairs(problem, pis[-1], samples, rng)
        s_prev = ls[:, :-1].ravel()
        a_star = categorical(rng, problem.expert[s_prev])
        np.add.at(data, (s_prev, a_star), 1.0)
        theta = _fit_loglik(family, theta, data, fit_steps, lr)
        pis.append(family.policy(theta))
    return _finish(problem, "dagger", int(seed), pis, theta)


# ---------------------------------------------------- interactive DRE
def interactive_dre(problem: Problem, *, iterations: int = 20, samples: int = 500, ridge: float = 1e-3,
                    seed: int = 0, init: int | None = None, progress: Progress | None = None) -> TrainResult:
    """Algorithm 3 over the deterministic class: DRE, data aggregation, cost-sensitive classification.

    The cost of option k at a state is ``sum_a option_k(a) (r_hat(s, a) - 1)``
    (the executed distribution of the chosen action); the classifier picks, per
    state, the option with the least aggregated cost (follow-the-leader).
    Extras: ``gamma = max_n E_{rho_n} E_{pi*} |r_hat_n - r_n|``, ``epsilon_class``
    (the best per-state option in hindsight, exact), ``c = min pi*``, the best
    exact trajectory rkl among the iterates and the bound
    ``T ((1 + 1/c) gamma + epsilon_class)`` (the theorem's, without its o(N)/N), and
    what says whether that bound can be trusted on this run:

    * ``bound_holds``: ``best_rkl <= bound``.  It need not: the bound drops the theorem's
      ``o(N)/N``, which assumes follow-the-leader has sublinear regret.
    * ``epsilon_class_sign`` (``"negative"``, ``"zero"``, ``"positive"``) and
      ``epsilon_class_estimated``.  ``epsilon_class`` is the in-hindsight best of the *exact*
      losses ``l_n(pi) = E_{rho_n} E_{a ~ pi} [pi_n(a|s) / pi*(a|s) - 1]``, while follow-the-leader
      chose its iterates with the *estimated* costs ``r_hat_n - 1`` (``epsilon_class_estimated``
      is that in-hindsight best, with the empirical state frequencies it aggregated).  Both come
      out negative: each ``l_n`` is linear in ``pi`` with ``l_n(pi*) = 0``, so a policy that puts
      its mass where the iterate ``pi_n`` under-plays the expert (``pi_n / pi* < 1``, e.g. A
      against an iterate B on the bandit) has a negative loss, and the minimum over the class
      is below zero unless every iterate equals the expert.  (The paper's "``epsilon_class = 0``
      if ``pi*`` is in the class" is then "``<= 0``".)
    * ``regret_per_round``: follow-the-leader's realised regret per round on the exact losses,
      ``R_n / n = (1/n) sum_{i<n} l_i(pi_i) - min_pi (1/n) sum_{i<n} l_i(pi)`` for ``n = 1..N``;
      ``regret_exponent``: the growth exponent of ``R_n`` over the run's second half,
      ``log(R_N / R_m) / log(N / m)`` with ``m = ceil(N / 2)`` (1 for linear regret, 1/2 for
      ``sqrt(N)``; ``None`` where ``R_m <= 0`` or ``N < 4``); ``regret_sublinear``: ``R_N <= 0`` or
      an exponent below 0.75 (``None`` for ``N < 4``).  A finite run cannot prove o(N); on the bandit the
      iterates alternate A, B, A, ... (each round's leader is the mode the last iterate
      under-played), every round pays ``l_n(pi_n) > 0`` against a hindsight best near
      ``epsilon_class``, the regret grows linearly and the bound without ``o(N)/N`` fails.
    * ``bound_with_regret``: ``T ((1 + 1/c) gamma + epsilon_class + R_N / N)``, the theorem's bound
      with the realised regret per round in place of ``o(N)/N``; it always holds, since
      ``best_rkl <= T min_n l_n(pi_n) <= T (epsilon_class + R_N / N)`` (``log x <= x - 1``).
    """
    pc = problem.policy_class
    if not isinstance(pc, ProductClass):
        raise FdivError("policy class: interactive DRE needs a per-state class")
    rng = np.random.default_rng(int(seed))
    S, A = problem.mdp.n_states, problem.mdp.n_actions
    choice = pc.choices(int(rng.integers(pc.size)) if init is None else int(init))
    agg = [np.zeros(k) for k in pc.sizes]  # aggregated cost per state and option
    pis, gammas, losses, estimated = [pc.policies(choice)[0]], [], [], []
    for _ in _ticks(iterations, progress):
        pi = pis[-1]
        ls, la = _pairs(problem, pi, samples, rng)
        s_prev = ls[:, :-1].ravel()
        a_star = categorical(rng, problem.expert[s_prev])
        r_hat = conditional_ratio(s_prev, la.ravel(), a_star, S, A, method="tabular", ridge=ridge)
        r_hat = np.where(np.isfinite(r_hat), r_hat, 1.0 / max(ridge, 1e-12))
        rho = state_distribution(problem.mdp, pi)
        with np.errstate(divide="ignore"):
            r_true = np.where(problem.expert > 0, pi / np.where(problem.expert > 0, problem.expert, 1.0), np.inf)
        gammas.append(float(np.sum(rho[:, None] * problem.expert * np.abs(r_hat - r_true))))
        losses.append((rho, r_true - 1.0))
        visits = np.bincount(s_prev, minlength=S)
        estimated.append((visits / max(int(visits.sum()), 1), r_hat - 1.0))
        for s in np.flatnonzero(visits):
            agg[s] += visits[s] * (pc.options[s] @ (r_hat[s] - 1.0))
        choice = np.array([int(np.argmin(agg[s])) if visits_any else choice[s]
                           for s, visits_any in enumerate(np.array([a.any() for a in agg]))])
        pis.append(pc.policies(choice)[0])

    extras = _dre_guarantees(problem, pc, pis, gammas, losses, estimated)
    extras["final_policy_name"] = pc.name(choice)
    return _finish(problem, "dre", int(seed), pis, None, extras)


def _linear(p: np.ndarray, cost: np.ndarray) -> float:
    """``sum_a p(a) cost(a)``, 0 where ``p`` is 0 (the cost may be inf there)."""
    with np.errstate(invalid="ignore"):
        return float(np.sum(np.where(p > 0, p * np.where(p > 0, cost, 0.0), 0.0)))


def _hindsight(pc: ProductClass, ls: list[tuple[np.ndarray, np.ndarray]]) -> float:
    """``min_pi (1/n) sum_i l_i(pi)`` over the class (per state: the class is a product)."""
    return float(sum(min(sum(_linear(o, rho[s] * cost[s]) for rho, cost in ls) for o in pc.options[s])
                     for s in range(len(pc.options))) / len(ls))


def _dre_guarantees(problem: Problem, pc: ProductClass, pis: list[np.ndarray], gammas: list[float],
                    losses: list[tuple[np.ndarray, np.ndarray]],
                    estimated: list[tuple[np.ndarray, np.ndarray]]) -> dict[str, Any]:
    """The theorem's quantities for a run of :func:`interactive_dre` (its docstring says what each one is)."""
    S, T = problem.mdp.n_states, problem.mdp.horizon
    c_min = float(problem.expert.min())
    eps_class = _hindsight(pc, losses)
    paid = np.cumsum([sum(_linear(p[s], rho[s] * cost[s]) for s in range(S)) for p, (rho, cost) in zip(pis, losses)])
    regret = [float(paid[n - 1] / n - _hindsight(pc, losses[:n])) for n in range(1, len(losses) + 1)]
    N, m = len(regret), -(-len(regret) // 2)
    R_N, R_m = regret[-1] * N, regret[m - 1] * m
    exponent = math.log(R_N / R_m) / math.log(N / m) if N >= 4 and R_m > 0 and R_N > 0 else None
    sublinear = None if N < 4 else bool(R_N <= 0 or (exponent is not None and exponent < 0.75))
    rkls = [float(dp_divergence(problem.mdp, problem.expert, p, "rkl")) for p in pis[:-1]]
    gamma = max(gammas)
    bound = T * ((1 + 1 / c_min) * gamma + eps_class) if c_min > 0 else math.inf
    return {"gamma": gamma, "epsilon_class": eps_class, "c": c_min, "best_rkl": min(rkls), "bound": bound,
            "bound_holds": bool(min(rkls) <= bound),
            "epsilon_class_sign": "negative" if eps_class < 0 else ("zero" if eps_class == 0 else "positive"),
            "epsilon_class_estimated": _hindsight(pc, estimated),
            "regret_per_round": regret,
            "regret_exponent": exponent,
            "regret_sublinear": sublinear,
            "bound_with_regret": T * ((1 + 1 / c_min) * gamma + eps_class + regret[-1]) if c_min > 0 else math.inf,
            "rkl_per_iteration": rkls}


@dataclass(frozen=True)
class Algorithm:
    """One algorithm of ``fdiv train``: its name, the options it accepts and the function.

    Attributes:
        name: the registry name (``rkl-vim``, ``dre``, ...).
        run: ``run(problem, **options) -> TrainResult``.
        options: the keyword options ``run`` accepts (anything else is refused).
    """

    name: str
    run: Any
    options: tuple[str, ...]


_PG = ("iterations", "samples", "lr", "seed", "init", "exact", "mapping")

#: The algorithms of ``fdiv train``, by name (``ALGORITHMS.register(Algorithm(...))`` adds one).
ALGORITHMS: Registry[Algorithm] = Registry("algo", "algorithm", (
    *(Algorithm(f"{k}-vim", partial(lambda problem, _k, **kw: f_vim(problem, _k, **kw), _k=k),
                _PG + ("lr_w", "w_steps"))
      for k in ("kl", "rkl", "js")),
    Algorithm("rkl-ivim", i_vim, _PG + ("lr_w", "w_steps")),
    Algorithm("bc", behaviour_cloning, _PG),
    Algorithm("dagger", dagger, ("iterations", "samples", "lr", "fit_steps", "seed", "init", "mapping")),
    Algorithm("dre", interactive_dre, ("iterations", "samples", "ridge", "seed", "init")),
))


def get_algorithm(name: str) -> Algorithm:
    """Look up an algorithm by name (a near miss says which one was meant)."""
    return ALGORITHMS.lookup(name)


def train(problem: Problem, algo: str, *, progress: Progress | None = None, **options: Any) -> TrainResult:
    """Run one of :data:`ALGORITHMS`; options it does not accept are refused (``None`` values dropped).

    ``progress(done, total, stage)`` is called after every iteration.
    """
    a = get_algorithm(algo)
    given = {k: v for k, v in options.items() if v is not None and not (k == "exact" and v is False)}
    check_options(a.name, given, a.options)
    for name in ("iterations", "samples"):
        if name in given and (isinstance(given[name], bool) or int(given[name]) < 1):
            raise FdivError(f"{name}: must be >= 1, got {given[name]!r}")
    if "seed" in given and int(given["seed"]) < 0:
        raise FdivError(f"seed: must be >= 0, got {given['seed']!r}")
    S, A, T = problem.mdp.n_states, problem.mdp.n_actions, problem.mdp.horizon
    iterations = int(given.get("iterations", 200))
    require("iterations", (iterations + 1.0) * (2 * S * A * FLOAT + len(CURVE) * PY_FLOAT) + 2.0 * T * S * A * FLOAT,
            f"{iterations} iterations of {a.name} (every iterate and its exact divergences are kept)")
    return a.run(problem, progress=progress, **given)


# ------------------------------------------------------------ landscape
@dataclass(frozen=True)
class LandscapeResult:
    """Exact divergence along the policy angle (bandit) or a slice (gridworld: the start state's angle).

    Attributes:
        theta: the grid, shape (K,).
        values: ``{key: values[K]}``.
        local_minima: ``{key: [{"theta", "value", "kind", "mode", "share"}]}``.
        reference: the other angles (gridworld slice), else ``None``.
    """

    theta: np.ndarray
    values: dict[str, np.ndarray]
    local_minima: dict[str, list[dict[str, Any]]]
    reference: np.ndarray | None
    dim: int = 1

    def to_dict(self) -> dict[str, Any]:
        """``{"dim", "theta", "values", "local_minima", "reference"}`` as plain data."""
        return {"dim": self.dim, "theta": self.theta.tolist(),
                "values": {k: v.tolist() for k, v in self.values.items()},
                "local_minima": self.local_minima,
                "reference": None if self.reference is None else self.reference.tolist()}


def landscape(problem: Problem, *, divergences: str | Sequence[str] | None = "rkl,js,kl", points: int = 721,
              mapping: str | None = None, level: str = "state_action") -> LandscapeResult:
    """The exact objective on ``points`` angles in [-pi, pi); every local minimum, refined and classified.

    One-parameter families are evaluated at every angle; larger ones along a
    one-dimensional slice (:meth:`~tabular_fdiv.parametric.CosineSoftmax.slice`):
    every free state at the family's reference (pointing at the expert's most
    likely action), the state with the most initial mass moved through the
    angle.  Grid points below both neighbours (the circle wraps) are refined by
    a bounded scalar minimisation between the neighbours; each minimum's policy
    is classified by the problem's mode classifier (``kind`` ``collapsed`` or
    ``covering``; ``None`` without one).
    """
    if isinstance(points, bool) or int(points) < 8:
        raise FdivError(f"points: must be >= 8, got {points!r}")
    divs = parse_divergences(divergences)
    family = problem.family(mapping=mapping)
    S, A, T = problem.mdp.n_states, problem.mdp.n_actions, problem.mdp.horizon
    require("points", float(points) * (family.dim + 4 * S * A + (T + 1) * S) * FLOAT,
            f"the landscape at {int(points)} angles")
    theta = np.linspace(-math.pi, math.pi, int(points), endpoint=False)
    if family.dim == 1:
        ref = None
        grid = theta[:, None]

        def lift(x: float) -> np.ndarray:
            return np.array([x])
    else:
        ref = family.reference(problem.expert)
        k0 = int(np.argmax(problem.mdp.rho0[family.free]))
        grid = family.slice(theta, ref, k0)

        def lift(x: float) -> np.ndarray:
            return family.slice(np.array([x]), ref, k0)[0]
    values, minima = {}, {}
    step = theta[1] - theta[0]
    for d in divs:
        v = objective(problem, family, grid, d, level=level)
        values[d.key] = v
        found = []
        for i in np.flatnonzero((v < np.roll(v, 1)) & (v <= np.roll(v, -1))):
            res = minimize_scalar(lambda x: float(objective(problem, family, lift(x), d, level=level)),
                                  bounds=(theta[i] - step, theta[i] + step), method="bounded",
                                  options={"xatol": 1e-10})
            x = float((res.x + math.pi) % (2 * math.pi) - math.pi)
            c, mode, share = problem.classify(family.policy(lift(x)))
            kind = None if c is None else ("collapsed" if c else "covering")
            found.append({"theta": x, "value": float(res.fun), "kind": kind,
                          "mode": mode if c else None, "share": share})
        minima[d.key] = found
    return LandscapeResult(theta, values, minima, ref, family.dim)
