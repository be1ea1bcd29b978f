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
* :func:`h3_experiment`: many seeds and initialisations; the share that collapses.

Every gradient is hand-written (see :mod:`tabular_fdiv.parametric`); numpy and
scipy only.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field
import math
from typing import Any

import numpy as np
from scipy.optimize import minimize_scalar

from .divergences import DIVERGENCES, Divergence, get_divergence, parse_divergences
from .envs import ImitationProblem
from .errors import FdivError
from .estimation import conditional_ratio
from .occupancy import _state_per_time
from .parametric import CosineSoftmax, collapse, divergence_values, family_for, gradient, objective
from .policy import ProductClass
from .trajectory import _categorical, dp_divergence, sample_trajectories

__all__ = ["ALGORITHMS", "TrainResult", "train", "f_vim", "f_vim_exact_batch", "i_vim", "interactive_dre", "behaviour_cloning",
           "dagger", "landscape", "LandscapeResult", "h3_experiment"]

#: The algorithms of ``fdiv train``.
ALGORITHMS = ("kl-vim", "rkl-vim", "js-vim", "rkl-ivim", "dre", "bc", "dagger")
_CURVE = ("rkl", "js", "kl")


@dataclass
class TrainResult:
    """The outcome of one training run.

    Attributes:
        algo, env, seed: what ran.
        history: per iteration ``{"iteration", "divergences": {rkl, js, kl: exact state-action value}}``.
        policies: the executed policy after each iteration ``[N + 1, S, A]`` (iteration 0: the initial one).
        final_policy: ``pi[s, a]`` after the last iteration.
        theta: the final angles (parametric algorithms), else ``None``.
        collapsed, mode, share: see :func:`tabular_fdiv.parametric.collapse`.
        extras: algorithm-specific numbers (interactive DRE: gamma, epsilon_class, the bound).
    """

    algo: str
    env: str
    seed: int
    history: list[dict[str, Any]]
    policies: np.ndarray
    final_policy: np.ndarray
    theta: np.ndarray | None
    collapsed: bool
    mode: str | None
    share: float
    extras: dict[str, Any] = field(default_factory=dict)


def _record(problem: ImitationProblem, pis: list[np.ndarray]) -> list[dict[str, Any]]:
    return [{"iteration": i, "divergences": divergence_values(problem, pi, _CURVE)} for i, pi in enumerate(pis)]


def _finish(problem: ImitationProblem, algo: str, seed: int, pis: list[np.ndarray], theta: np.ndarray | None,
            extras: dict[str, Any] | None = None) -> TrainResult:
    final = pis[-1]
    c, mode, share = collapse(problem, final)
    return TrainResult(algo, str(problem.settings.get("env")), seed, _record(problem, pis), np.stack(pis), final,
                       theta, c, mode if c else None, share, extras or {})


def _init_theta(family: CosineSoftmax, rng: np.random.Generator, init: float | Sequence[float] | None) -> np.ndarray:
    if init is None:
        return rng.uniform(-math.pi, math.pi, size=family.dim)
    th = np.broadcast_to(np.asarray(init, dtype=float), (family.dim,)).copy()
    if not np.all(np.isfinite(th)):
        raise FdivError(f"init: must be finite angles, got {init!r}")
    return th


def _pairs(problem: ImitationProblem, pi: np.ndarray, n: int, rng: np.random.Generator) -> tuple[np.ndarray, np.ndarray]:
    """ceil(n / T) learner trajectories: states[m, T + 1], actions[m, T]."""
    return sample_trajectories(problem.mdp, pi, max(1, -(-n // problem.mdp.horizon)), rng)


def _score_pg(problem: ImitationProblem, family: CosineSoftmax, theta: np.ndarray, states: np.ndarray,
              actions: np.ndarray, cost: np.ndarray) -> np.ndarray:
    """Sampled policy gradient ``mean_traj sum_t dlog pi(a_t|s_{t-1}) Q_hat_t / T`` with cost-to-go ``Q_hat``.

    ``cost[s, a]`` is the per-step cost; ``Q_hat_t = sum_{i >= t} cost(s_{i-1}, a_i)``.
    """
    pi = family.policy(theta)
    dpi = family.policy_jacobian(theta)  # (k, A)
    T = problem.mdp.horizon
    s_prev = states[:, :-1]
    c = cost[s_prev, actions]  # (m, T)
    q_hat = np.cumsum(c[:, ::-1], axis=1)[:, ::-1]
    where = np.full(problem.mdp.n_states, -1)
    where[family.free] = np.arange(family.dim)
    k = where[s_prev]
    g = np.zeros(family.dim)
    on = k >= 0
    score = np.zeros(s_prev.shape)
    score[on] = dpi[k[on], actions[on]] / pi[s_prev[on], actions[on]]
    np.add.at(g, k[on], (score * q_hat)[on])
    return g / (T * states.shape[0])


def _exact_pg(problem: ImitationProblem, family: CosineSoftmax, theta: np.ndarray, cost: np.ndarray) -> np.ndarray:
    """Exact gradient of ``(1/T) E sum_t cost(s_{t-1}, a_t)`` (policy-gradient theorem, exact occupancies)."""
    from .parametric import _q_values

    pi = family.policy(theta[None])
    dpi = family.policy_jacobian(theta[None])
    T = problem.mdp.horizon
    rho_t = _state_per_time(problem.mdp, pi)[:, :-1]
    Q = _q_values(problem, pi, np.broadcast_to(cost, (1, T) + cost.shape))
    free = family.free
    return np.einsum("ntk,ntka,nka->nk", rho_t[:, :, free], Q[:, :, free], dpi)[0] / T


def _sa_counts(problem: ImitationProblem, states: np.ndarray, actions: np.ndarray) -> np.ndarray:
    A = problem.mdp.n_actions
    X = problem.mdp.n_states * A
    return np.bincount((states[:, :-1] * A + actions).ravel(), minlength=X) / actions.size


def _exact_sa(problem: ImitationProblem, pi: np.ndarray) -> np.ndarray:
    rho = _state_per_time(problem.mdp, pi[None])[0, :-1].mean(axis=0)
    return (rho[:, None] * pi).ravel()


# -------------------------------------------------------------- f-VIM
def f_vim(problem: ImitationProblem, div: str | Divergence, *, iterations: int = 200, samples: int = 500,
          lr: float = 0.5, lr_w: float = 0.5, w_steps: int = 20, seed: int = 0,
          init: float | Sequence[float] | None = None, exact: bool = False, mapping: str = "abc") -> TrainResult:
    """Algorithm 1 (f-VIM) on the paper's parameterised class.

    Each iteration: ``w_steps`` preconditioned gradient-ascent steps on the
    tabular estimator ``V`` (as :func:`~tabular_fdiv.estimation.fgan_estimate`,
    warm-started), then one policy-gradient step with cost ``-f*(g_f(V))``.
    ``exact=True`` replaces the samples by the exact state-action distributions
    and the sampled policy gradient by the exact one.
    """
    d = get_divergence(div)
    rng = np.random.default_rng(int(seed))
    family = family_for(problem, mapping=mapping)
    theta = _init_theta(family, rng, init)
    if exact:  # one row of the batched exact run
        _, _, path = f_vim_exact_batch(problem, d, theta[None], iterations=iterations, lr=lr, lr_w=lr_w,
                                       w_steps=w_steps, mapping=mapping)
        pis = [family.policy(th[0]) for th in path]
        return _finish(problem, f"{d.key}-vim", int(seed), pis, path[-1][0])
    X = problem.mdp.n_states * problem.mdp.n_actions
    es, ea = _pairs(problem, problem.expert, samples, rng)
    p_hat = _sa_counts(problem, es, ea)
    V = np.zeros(X)
    pis = [family.policy(theta)]
    for _ in range(int(iterations)):
        ls, la = _pairs(problem, pis[-1], samples, rng)
        q_hat = _sa_counts(problem, ls, la)
        V = _estimator_steps(d, V, p_hat, q_hat, lr_w, w_steps)
        cost = _vim_cost(d, V, problem.mdp.n_states, problem.mdp.n_actions)
        theta = theta - lr * _score_pg(problem, family, theta, ls, la, cost)
        pis.append(family.policy(theta))
    return _finish(problem, f"{d.key}-vim", int(seed), pis, theta)


def _estimator_steps(d: Divergence, V: np.ndarray, p_hat: np.ndarray, q_hat: np.ndarray, lr_w: float,
                     steps: int) -> np.ndarray:
    """Preconditioned gradient ascent on the tabular estimator (as in ``fgan_estimate``), warm-started."""
    scale = 1.0 / np.maximum(p_hat + q_hat, 1e-12)
    for _ in range(int(steps)):
        t = d.g_f(V)
        V = np.clip(V + lr_w * scale * d.g_f_prime(V) * (p_hat - q_hat * d.f_star_prime(t)), -30.0, 30.0)
    return V


def _vim_cost(d: Divergence, V: np.ndarray, S: int, A: int) -> np.ndarray:
    """Algorithm 1's per-step cost ``-f*(g_f(V))`` as ``cost[..., s, a]``."""
    cost = -d.conjugate(d.g_f(V)).reshape(V.shape[:-1] + (S, A))
    return np.where(np.isfinite(cost), cost, 0.0)


def f_vim_exact_batch(problem: ImitationProblem, div: str | Divergence, thetas: np.ndarray, *,
                      iterations: int = 200, lr: float = 0.5, lr_w: float = 0.5, w_steps: int = 20,
                      mapping: str = "abc") -> tuple[np.ndarray, np.ndarray]:
    """Exact f-VIM for many initial angles at once (the H3 experiment vectorised over seeds).

    The same updates as :func:`f_vim` with ``exact=True``, on a leading batch axis.

    Returns:
        ``(theta[n, k] final, curve[N + 1, n]`` the exact state-action divergence per
        iteration, ``path``: the angles ``[n, k]`` after each iteration, N + 1 of them).
    """
    from .parametric import _q_values

    d = get_divergence(div)
    family = family_for(problem, mapping=mapping)
    theta = np.array(thetas, dtype=float, copy=True).reshape(-1, family.dim)
    n = theta.shape[0]
    S, A, T = problem.mdp.n_states, problem.mdp.n_actions, problem.mdp.horizon
    p_hat = _exact_sa(problem, problem.expert)
    V = np.zeros((n, S * A))
    free = family.free
    curve, path = [], []
    for it in range(int(iterations) + 1):
        path.append(theta.copy())
        pi = family.policy(theta)
        rho_t = _state_per_time(problem.mdp, pi)[:, :-1]
        q_hat = (rho_t.mean(axis=1)[:, :, None] * pi).reshape(n, -1)
        curve.append(d(p_hat[None], q_hat, axis=-1))
        if it == int(iterations):
            break
        V = _estimator_steps(d, V, p_hat[None], q_hat, lr_w, w_steps)
        cost = _vim_cost(d, V, S, A)
        Q = _q_values(problem, pi, np.broadcast_to(cost[:, None], (n, T, S, A)))
        dpi = family.policy_jacobian(theta)
        g = np.einsum("ntk,ntka,nka->nk", rho_t[:, :, free], Q[:, :, free], dpi) / T
        theta = theta - lr * g
    return theta, np.stack(curve), path


def i_vim(problem: ImitationProblem, *, iterations: int = 200, samples: int = 500, lr: float = 0.5,
          lr_w: float = 0.5, w_steps: int = 20, seed: int = 0, init: float | Sequence[float] | None = None,
          exact: bool = False, mapping: str = "abc") -> TrainResult:
    """Algorithm 2 (RKL-iVIM): the estimator learns ``log(pi / pi*)`` from a learner batch and
    expert actions queried at the learner's states; the policy follows ``Q^{V}``."""
    rng = np.random.default_rng(int(seed))
    family = family_for(problem, mapping=mapping)
    theta = _init_theta(family, rng, init)
    S, A = problem.mdp.n_states, problem.mdp.n_actions
    V = np.zeros(S * A)
    pis = [family.policy(theta)]
    for _ in range(int(iterations)):
        pi = pis[-1]
        if exact:
            rho = _state_per_time(problem.mdp, pi[None])[0, :-1].mean(axis=0)
            q_hat, p_hat = (rho[:, None] * pi).ravel(), (rho[:, None] * problem.expert).ravel()
        else:
            ls, la = _pairs(problem, pi, samples, rng)
            q_hat = _sa_counts(problem, ls, la)
            s_prev = ls[:, :-1].ravel()
            a_star = _categorical(rng, problem.expert[s_prev])  # the interactive expert's answers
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
def _fit_loglik(family: CosineSoftmax, theta: np.ndarray, counts: np.ndarray, steps: int, lr: float) -> np.ndarray:
    """Gradient ascent on ``sum_{s, a} counts[s, a] log pi_theta(a|s)`` (normalised), hand-written gradient."""
    w = counts / max(counts.sum(), 1e-300)
    for _ in range(int(steps)):
        pi = family.policy(theta)
        dpi = family.policy_jacobian(theta)
        wf = w[family.free]
        g = np.sum(np.where(wf > 0, wf * dpi / pi[family.free], 0.0), axis=-1)
        theta = theta + lr * g
    return theta


def behaviour_cloning(problem: ImitationProblem, *, iterations: int = 200, samples: int = 500, lr: float = 0.5,
                      seed: int = 0, init: float | Sequence[float] | None = None, exact: bool = False,
                      mapping: str = "abc") -> TrainResult:
    """Behaviour cloning: maximum likelihood of the expert's actions (KL, M-projection)."""
    rng = np.random.default_rng(int(seed))
    family = family_for(problem, mapping=mapping)
    theta = _init_theta(family, rng, init)
    S, A = problem.mdp.n_states, problem.mdp.n_actions
    if exact:
        counts = _exact_sa(problem, problem.expert).reshape(S, A)
    else:
        es, ea = _pairs(problem, problem.expert, samples, rng)
        counts = _sa_counts(problem, es, ea).reshape(S, A)
    pis = [family.policy(theta)]
    for _ in range(int(iterations)):
        theta = _fit_loglik(family, theta, counts, 1, lr)
        pis.append(family.policy(theta))
    return _finish(problem, "bc", int(seed), pis, theta)


def dagger(problem: ImitationProblem, *, iterations: int = 50, samples: int = 500, lr: float = 0.5,
           fit_steps: int = 20, seed: int = 0, init: float | Sequence[float] | None = None,
           mapping: str = "abc") -> TrainResult:
    """DAgger: roll out, label the visited states with expert actions, aggregate, refit by likelihood."""
    rng = np.random.default_rng(int(seed))
    family = family_for(problem, mapping=mapping)
    theta = _init_theta(family, rng, init)
    S, A = problem.mdp.n_states, problem.mdp.n_actions
    data = np.zeros((S, A))
    pis = [family.policy(theta)]
    for _ in range(int(iterations)):
        ls, _ = _pairs(problem, pis[-1], samples, rng)
        s_prev = ls[:, :-1].ravel()
        a_star = _categorical(rng, problem.expert[s_prev])
        np.add.at(data, (s_prev, a_star), 1.0)
        theta = _fit_loglik(family, theta, data, fit_steps, lr)
        pis.append(family.policy(theta))
    return _finish(problem, "dagger", int(seed), pis, theta)


# ---------------------------------------------------- interactive DRE
def interactive_dre(problem: ImitationProblem, *, iterations: int = 20, samples: int = 500, ridge: float = 1e-3,
                    seed: int = 0, init: int | None = None) -> TrainResult:
    """Algorithm 3 over the deterministic class: DRE, data aggregation, cost-sensitive classification.

    The cost of option k at a state is ``sum_a option_k(a) (r_hat(s, a) - 1)``
    (the executed distribution of the chosen action); the classifier picks, per
    state, the option with the least aggregated cost (follow-the-leader).
    Extras: ``gamma = max_n E_{rho_n} E_{pi*} |r_hat_n - r_n|``, ``epsilon_class``
    (the best per-state option in hindsight, exact), ``c = min pi*``, the best
    exact trajectory rkl among the iterates and the bound
    ``T ((1 + 1/c) gamma + epsilon_class)`` (the theorem's, without its o(N)/N).
    """
    pc = problem.policy_class
    if not isinstance(pc, ProductClass):
        raise FdivError("policy class: interactive DRE needs a per-state class")
    rng = np.random.default_rng(int(seed))
    S, A, T = problem.mdp.n_states, problem.mdp.n_actions, problem.mdp.horizon
    choice = pc.choices(int(rng.integers(pc.size)) if init is None else int(init))
    agg = [np.zeros(k) for k in pc.sizes]  # aggregated cost per state and option
    pis, gammas, losses = [pc.policies(choice)[0]], [], []
    c_min = float(problem.expert.min())
    for _ in range(int(iterations)):
        pi = pis[-1]
        ls, la = _pairs(problem, pi, samples, rng)
        s_prev = ls[:, :-1].ravel()
        a_star = _categorical(rng, problem.expert[s_prev])
        r_hat = conditional_ratio(s_prev, la.ravel(), a_star, S, A, method="tabular", ridge=ridge)
        r_hat = np.where(np.isfinite(r_hat), r_hat, 1.0 / max(ridge, 1e-12))
        rho = _state_per_time(problem.mdp, pi[None])[0, :-1].mean(axis=0)
        with np.errstate(divide="ignore"):
            r_true = np.where(problem.expert > 0, pi / np.where(problem.expert > 0, problem.expert, 1.0), np.inf)
        gammas.append(float(np.sum(rho[:, None] * problem.expert * np.abs(r_hat - r_true))))
        losses.append((rho, r_true - 1.0))
        visits = np.bincount(s_prev, minlength=S)
        for s in np.flatnonzero(visits):
            agg[s] += visits[s] * (pc.options[s] @ (r_hat[s] - 1.0))
        choice = np.array([int(np.argmin(agg[s])) if visits_any else choice[s]
                           for s, visits_any in enumerate(np.array([a.any() for a in agg]))])
        pis.append(pc.policies(choice)[0])
    eps_class = float(sum(min(sum(float(rho[s] * (o @ cost[s])) for rho, cost in losses) for o in pc.options[s])
                          for s in range(S)) / len(losses))
    rkls = [float(dp_divergence(problem.mdp, problem.expert, p, "rkl")) for p in pis[:-1]]
    gamma = max(gammas)
    extras = {"gamma": gamma, "epsilon_class": eps_class, "c": c_min, "best_rkl": min(rkls),
              "bound": T * ((1 + 1 / c_min) * gamma + eps_class) if c_min > 0 else math.inf,
              "rkl_per_iteration": rkls, "final_policy_name": pc.name(choice)}
    return _finish(problem, "dre", int(seed), pis, None, extras)


def train(problem: ImitationProblem, algo: str, **kwargs: Any) -> TrainResult:
    """Run one of :data:`ALGORITHMS` (keyword options as in the function it calls)."""
    key = str(algo).strip().lower()
    if key not in ALGORITHMS:
        raise FdivError(f"algo: unknown algorithm {algo!r} (known: {', '.join(ALGORITHMS)})")
    for name in ("iterations", "samples"):
        if name in kwargs and (int(kwargs[name]) < 1):
            raise FdivError(f"{name}: must be >= 1, got {kwargs[name]!r}")
    if key.endswith("-vim"):
        return f_vim(problem, key[:-4], **kwargs)
    if key == "rkl-ivim":
        return i_vim(problem, **kwargs)
    if key == "bc":
        return behaviour_cloning(problem, **kwargs)
    if key == "dagger":
        kwargs.pop("exact", None)
        return dagger(problem, **kwargs)
    for unused in ("init", "lr", "exact", "mapping"):
        kwargs.pop(unused, None)
    return interactive_dre(problem, **kwargs)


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


def _reference_angles(problem: ImitationProblem, family: CosineSoftmax) -> np.ndarray:
    """Angles pointing at the expert's most likely action at each free state."""
    angles = np.array([0.0, math.pi / 2, math.pi, -math.pi / 2])
    return angles[np.argmax(problem.expert[family.free], axis=1)]


def landscape(problem: ImitationProblem, *, divergences: str | Sequence[str] | None = "rkl,js,kl", points: int = 721,
              mapping: str = "abc", level: str = "state_action") -> LandscapeResult:
    """The exact objective on ``points`` angles in [-pi, pi); every local minimum, refined and classified.

    Grid points below both neighbours (the circle wraps) are refined by a
    bounded scalar minimisation between the neighbours; each minimum's policy
    is classified by :func:`~tabular_fdiv.parametric.collapse`.
    """
    if int(points) < 8:
        raise FdivError(f"points: must be >= 8, got {points!r}")
    divs = parse_divergences(divergences)
    family = family_for(problem, mapping=mapping)
    theta = np.linspace(-math.pi, math.pi, int(points), endpoint=False)
    if family.dim == 1:
        ref = None
        grid = theta[:, None]

        def lift(x: float) -> np.ndarray:
            return np.array([x])
    else:
        ref = _reference_angles(problem, family)
        k0 = int(np.flatnonzero(family.free == problem.start)[0])
        grid = np.broadcast_to(ref, (theta.size, family.dim)).copy()
        grid[:, k0] = theta

        def lift(x: float) -> np.ndarray:
            v = ref.copy()
            v[k0] = x
            return v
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
            c, mode, share = collapse(problem, family.policy(lift(x)))
            found.append({"theta": x, "value": float(res.fun), "kind": "collapsed" if c else "covering",
                          "mode": mode if c else None, "share": share})
        minima[d.key] = found
    return LandscapeResult(theta, values, minima, ref)


# ------------------------------------------------------------------ H3
def h3_experiment(problem: ImitationProblem, *, algos: Sequence[str] = ("rkl-vim", "js-vim", "kl-vim"),
                  seeds: int = 20, iterations: int = 200, samples: int = 500, exact: bool = True,
                  mapping: str = "abc", lr: float = 0.5, vectorise: bool = True) -> dict[str, dict[str, Any]]:
    """Many seeds (each a random initial angle and its own samples) per algorithm: how many collapse.

    Exact f-VIM runs are vectorised over seeds (:func:`f_vim_exact_batch`, the
    same initial angles as the per-seed runs); ``vectorise=False`` loops.

    Returns:
        ``{algo: {"collapsed": fraction, "modes": {mode: count}, "runs": n,
        "final": [{"seed", "collapsed", "mode", "share", "divergences"}]}}``.
    """
    out: dict[str, dict[str, Any]] = {}
    for algo in algos:
        runs = []
        if exact and algo in ("kl-vim", "rkl-vim", "js-vim") and vectorise:
            family = family_for(problem, mapping=mapping)
            inits = np.stack([np.random.default_rng(s).uniform(-math.pi, math.pi, size=family.dim)
                              for s in range(int(seeds))])
            final, _, _ = f_vim_exact_batch(problem, algo[:-4], inits, iterations=iterations, lr=lr, mapping=mapping)
            for seed, th in enumerate(final):
                pi = family.policy(th)
                c, mode, share = collapse(problem, pi)
                runs.append({"seed": seed, "collapsed": c, "mode": mode if c else None, "share": share,
                             "divergences": divergence_values(problem, pi, _CURVE)})
            out[algo] = _h3_summary(runs)
            continue
        for seed in range(int(seeds)):
            kw: dict[str, Any] = {"iterations": iterations, "samples": samples, "seed": seed}
            if algo != "dre":
                kw.update(exact=exact, mapping=mapping, lr=lr)
            r = train(problem, algo, **kw)
            runs.append({"seed": seed, "collapsed": r.collapsed, "mode": r.mode, "share": r.share,
                         "divergences": r.history[-1]["divergences"]})
        out[algo] = _h3_summary(runs)
    return out


def _h3_summary(runs: list[dict[str, Any]]) -> dict[str, Any]:
    modes: dict[str, int] = {}
    for r in runs:
        if r["mode"]:
            modes[r["mode"]] = modes.get(r["mode"], 0) + 1
    return {"collapsed": float(np.mean([r["collapsed"] for r in runs])), "modes": modes, "runs": len(runs),
            "final": runs}
