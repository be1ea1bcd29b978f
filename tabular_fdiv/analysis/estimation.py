"""Divergence estimation from samples and density-ratio estimation.

The paper's H2 experiment (:mod:`tabular_fdiv.paper.h2`) builds on it.

Variational estimators of ``D_f(p, q) >= sup_phi E_p[phi] - E_q[f*(phi)]`` from
samples of ``p`` (expert) and ``q`` (learner), every formula from the registry:

* :func:`tabular_estimate`: one free value per outcome, solved exactly.  The
  supremum is attained outcome by outcome at ``phi = f'(p_hat / q_hat)`` and
  equals the plug-in ``D_f(p_hat, q_hat)`` *with its boundary terms*: an outcome
  seen only in the expert sample contributes ``p_hat f'(inf)`` (``inf`` for kl:
  the estimate is infinite), one seen only in the learner sample ``q_hat f(0)``
  (``inf`` for rkl).  Outcomes the learner never produces but the expert does
  with tiny probability are where the appendix's divide-by-zero bites: they are
  rarely sampled, so the estimate misses their (possibly infinite) contribution.
* :func:`linear_estimate` and :func:`bounded_table_estimate`: restricted classes
  (``phi = F theta`` linear in features of (s, a); a table with ``|phi| <= B``)
  as concave programs in cvxpy, solver Clarabel.  Cones: exponential for kl,
  rkl, js, gan, js_weighted; second-order for hellinger, pearson, neyman; power
  for alpha; linear for tv.  jeffreys' conjugate (Lambert W) is not DCP: it is
  solved by L-BFGS-B on the same objective with its exact gradient.
* :func:`fgan_estimate`: the f-GAN parameterisation ``phi = g_f(V)`` with a
  tabular ``V`` (the paper's Algorithm 1) trained by gradient ascent with
  hand-written gradients ``g_f'(V) (p_hat - q_hat f*'(g_f(V)))``.

Density-ratio estimation (appendix D): the least-squares estimator of eq.
(specific_DRE) in closed form (tabular, and kernel / uLSIF), as a cvxpy program
with the range constraint ``[c, 1/c]``, and the conditional trick of interactive
DRE, which estimates ``pi(a|s) / pi*(a|s)`` from a learner batch and an expert
batch queried on the same states.
"""

from __future__ import annotations

import math
import warnings
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any, cast

import numpy as np

from .. import inputs
from ..divergences import Divergence, get_divergence, variational_bound
from ..mdp import FiniteMDP
from ..occupancy import state_action_distribution
from ..policy import as_policy_batch
from ..problems.record import check_int
from ..registry import Registry, check_options
from ..trajectory import sample_trajectories

__all__ = [
    "SAMPLING_MODES", "ESTIMATORS",
    "sample_state_actions", "sample_counts",
    "tabular_estimate", "tabular_witness", "fixed_estimator_bound",
    "linear_estimate", "bounded_table_estimate", "fgan_estimate", "state_action_features",
    "BOX_LOCATIONS", "box_interval", "clipped_table_estimate",
    "lsq_ratio_tabular", "lsq_ratio_kernel", "lsq_ratio_cvx", "conditional_ratio",
    "Estimator", "ESTIMATOR_REGISTRY", "get_estimator", "check_positive", "discriminator_ascent", "V_CLIP",
]

#: How state-action samples are drawn: all T pairs of ceil(N / T) rollouts, or N independent pairs.
SAMPLING_MODES = ("rollouts", "iid")


def _needs(d: Divergence, attr: str) -> Callable[..., Any]:
    """The divergence's optional formula ``attr`` (``f_star_prime``, ``g_f_prime``, ``f_star_cvx``), refused
    naming the divergence where its row has none."""
    fn = getattr(d, attr)
    if fn is None:
        raise inputs.fail("divergence", f"has no {attr}, which this estimator needs", d.key)
    return cast(Callable[..., Any], fn)


def check_positive(name: str, value: int) -> int:
    """An integer >= 1 (:func:`~tabular_fdiv.problems.record.check_int`)."""
    return check_int(name, value, 1)


# ----------------------------------------------------------------- samples
def sample_state_actions(mdp: FiniteMDP, pi: np.ndarray, n: int, rng: np.random.Generator, *,
                         mode: str = "rollouts") -> tuple[np.ndarray, np.ndarray]:
    """``n`` state-action pairs of a policy: ``(states[n], actions[n])``.

    ``mode="rollouts"`` takes every pair ``(s_{t-1}, a_t)`` of ``ceil(n / T)``
    trajectories (the paper's samples; pairs of one trajectory are dependent);
    ``mode="iid"`` draws each pair from its own trajectory at a uniform time,
    i.e. i.i.d. from ``rho_pi(s, a)``.
    """
    n = check_positive("samples", n)
    mode = inputs.choice("mode", mode, SAMPLING_MODES, case_sensitive=True)
    T = mdp.horizon
    if mode == "rollouts":
        states, actions = sample_trajectories(mdp, pi, -(-n // T), rng)
        return states[:, :-1].ravel()[:n], actions.ravel()[:n]
    states, actions = sample_trajectories(mdp, pi, n, rng)
    t = rng.integers(T, size=n)
    return states[np.arange(n), t], actions[np.arange(n), t]


def sample_counts(mdp: FiniteMDP, pi: np.ndarray, n: int, repeats: int, rng: np.random.Generator, *,
                  mode: str = "rollouts") -> np.ndarray:
    """Counts of (s, a) in ``repeats`` independent samples of ``n`` pairs: ``counts[R, s * A + a]``.

    All repetitions are drawn in one vectorised pass.  I.i.d. pairs (and
    rollouts of horizon 1, which are the same thing) are drawn directly as
    multinomial counts of the exact ``rho_pi(s, a)``.
    """
    R = check_positive("repeats", repeats)
    n = check_positive("samples", n)
    mode = inputs.choice("mode", mode, SAMPLING_MODES, case_sensitive=True)
    if mode == "iid" or mdp.horizon == 1:
        rho = state_action_distribution(mdp, as_policy_batch(pi, mdp.n_states, mdp.n_actions)[0]).ravel()
        return rng.multinomial(n, rho / rho.sum(), size=R)
    s, a = sample_state_actions(mdp, pi, n * R if mode == "iid" else -(-n // mdp.horizon) * mdp.horizon * R,
                                rng, mode=mode)
    X = mdp.n_states * mdp.n_actions
    if mode == "rollouts":  # each repetition owns whole trajectories; keep its first n pairs
        per = -(-n // mdp.horizon) * mdp.horizon
        s, a = s.reshape(R, per)[:, :n].ravel(), a.reshape(R, per)[:, :n].ravel()
    rep = np.repeat(np.arange(R), n)
    return np.bincount(rep * X + s * mdp.n_actions + a, minlength=R * X).reshape(R, X)


def _empirical(name: str, counts: np.ndarray) -> np.ndarray:
    """Counts ``[..., x]`` (or weights) normalised over the last axis; an empty sample is an error.

    A repetition with no sample at all has no empirical distribution (``0 / 0``):
    it is refused, naming the argument, rather than turned into ``nan``.
    """
    c = np.asarray(counts, dtype=float)
    if c.ndim == 0 or c.shape[-1] == 0:
        raise inputs.fail(name, "must hold counts over at least one outcome", got=f"shape {c.shape}")
    bad = ~np.isfinite(c) | (c < 0)
    if bad.any():
        raise inputs.fail(f"{name}[{', '.join(map(str, np.argwhere(bad)[0]))}]", "counts must be finite and >= 0",
                          float(c[tuple(np.argwhere(bad)[0])]))
    total = c.sum(axis=-1, keepdims=True)
    if np.any(total == 0):
        raise inputs.fail(name, "every repetition needs at least one sample (a positive total)",
                          got="a repetition with a total of 0")
    return c / total


# -------------------------------------------------------------- estimators
def tabular_estimate(div: str | Divergence, p_counts: np.ndarray, q_counts: np.ndarray) -> np.ndarray:
    """The exact supremum over tabular estimators, per repetition: ``D_f(p_hat, q_hat)``.

    Args:
        p_counts, q_counts: counts ``[..., x]`` (or empirical distributions).
    """
    d = get_divergence(div)
    return d(_empirical("p_counts", p_counts), _empirical("q_counts", q_counts), axis=-1)


def tabular_witness(div: str | Divergence, p_hat: np.ndarray, q_hat: np.ndarray) -> np.ndarray:
    """The maximising tabular estimator ``phi(x) = f'(p_hat(x) / q_hat(x))`` (boundary limits included)."""
    return get_divergence(div).optimal_estimator(p_hat, q_hat)


def fixed_estimator_bound(div: str | Divergence, p_counts: np.ndarray, q_counts: np.ndarray,
                          phi: np.ndarray) -> np.ndarray:
    """``E_p_hat[phi] - E_q_hat[f*(phi)]`` for an estimator ``phi`` fixed in advance.

    Unbiased for ``E_p[phi] - E_q[f*(phi)] <= D_f(p, q)``: in expectation it
    never exceeds the true divergence.  The fitted estimators above can (they
    choose ``phi`` on the same samples): at ``p = q`` the plug-in is > 0 = D_f.
    """
    p_hat, q_hat = _empirical("p_counts", p_counts), _empirical("q_counts", q_counts)
    return variational_bound(div, p_hat, q_hat, phi, axis=-1)


def state_action_features(n_states: int, n_actions: int) -> np.ndarray:
    """Default features of (s, a): one-hot state, one-hot action, a bias: ``F[s * A + a, k]``.

    ``phi = F theta`` is then additive, ``phi(s, a) = w_s + v_a + b``.
    """
    S, A = n_states, n_actions
    F = np.zeros((S * A, S + A + 1))
    for s in range(S):
        for a in range(A):
            F[s * A + a, s] = 1.0
            F[s * A + a, S + a] = 1.0
    F[:, -1] = 1.0
    return F


def _variational_program(d: Divergence, F: np.ndarray, box: float | None) -> Any:
    """A parameterised cvxpy problem: max p.phi - q.f*(phi), phi = F theta (compiled once, DPP)."""
    import cvxpy as cp

    X, k = F.shape
    theta = cp.Variable(k)
    p = cp.Parameter(X, nonneg=True)
    q = cp.Parameter(X, nonneg=True)
    phi = F @ theta
    cons = []
    dom = d.f_star_domain
    if math.isfinite(dom.hi) and dom.hi_closed:
        cons.append(phi <= dom.hi)
    if box is not None:
        cons.append(cp.abs(phi) <= box)
    objective = cp.Maximize(p @ phi - q @ _needs(d, "f_star_cvx")(phi))
    return cp.Problem(objective, cons), theta, p, q


def _solve_restricted(d: Divergence, p_hat: np.ndarray, q_hat: np.ndarray, F: np.ndarray,
                      box: float | None, solver: str) -> tuple[np.ndarray, np.ndarray]:
    p_hat, q_hat = np.atleast_2d(p_hat), np.atleast_2d(q_hat)
    R = p_hat.shape[0]
    values, thetas = np.empty(R), np.empty((R, F.shape[1]))
    if d.f_star_cvx is None:
        for r in range(R):
            values[r], thetas[r] = _lbfgs(d, p_hat[r], q_hat[r], F, box)
        return values, thetas
    import cvxpy as cp

    prob, theta, p, q = _variational_program(d, F, box)
    for r in range(R):
        p.value, q.value = p_hat[r], q_hat[r]
        status = None
        for name in dict.fromkeys((solver, "SCS")):  # the requested solver, then SCS
            try:
                with warnings.catch_warnings(), np.errstate(invalid="ignore", divide="ignore", over="ignore"):
                    # (cvxpy evaluates exp at the iterates of an unbounded program: overflow is expected)
                    # "optimal_inaccurate" is accepted: the exact objective is re-evaluated at
                    # the solver's point below (and rejected if that point is infeasible)
                    warnings.simplefilter("ignore", UserWarning)
                    prob.solve(solver=name)
                status = prob.status
            except cp.SolverError:
                status = None
            if status in ("optimal", "optimal_inaccurate", "unbounded"):
                break
        if status == "unbounded":
            values[r], thetas[r] = math.inf, np.nan
            continue
        if status not in ("optimal", "optimal_inaccurate") or theta.value is None:
            values[r], thetas[r] = _lbfgs(d, p_hat[r], q_hat[r], F, box)  # last resort, same objective
            continue
        # the exact objective at the solver's point (not the solver's own rounding of it), pulled back into
        # the closure of dom f* along the segment to phi = 0 where the solver overshot it (an inaccurate point
        # beyond the boundary at an outcome only the expert has would score above the divergence)
        th = _into_domain(d, F, theta.value)
        value = _objective(d, p_hat[r], q_hat[r], F @ th)
        if not np.isfinite(value):  # an inaccurate point outside dom f*: solve again by L-BFGS-B
            values[r], thetas[r] = _lbfgs(d, p_hat[r], q_hat[r], F, box)
            continue
        values[r], thetas[r] = value, th
    return values, thetas


def _into_domain(d: Divergence, F: np.ndarray, theta: np.ndarray) -> np.ndarray:
    """``lam theta`` with the largest ``lam`` in (0, 1] keeping ``F lam theta`` in the closure of dom f*.

    Only where phi = 0 lies in the domain (then the segment from it stays in the class and the domain).
    """
    dom = d.f_star_domain
    phi = F @ theta
    if not dom.contains(np.zeros(1))[0] or phi.size == 0:
        return theta
    lam = 1.0
    if math.isfinite(dom.hi) and phi.max() > dom.hi:
        lam = min(lam, dom.hi / phi.max())
    if math.isfinite(dom.lo) and phi.min() < dom.lo:
        lam = min(lam, dom.lo / phi.min())
    return theta * lam


def _objective(d: Divergence, p: np.ndarray, q: np.ndarray, phi: np.ndarray) -> float:
    """``E_p[phi] - E_q[f*(phi)]``, the rule of :func:`~tabular_fdiv.divergences.variational_bound`."""
    return float(variational_bound(d, p, q, phi, axis=None))


def _lbfgs(d: Divergence, p: np.ndarray, q: np.ndarray, F: np.ndarray, box: float | None) -> tuple[float, np.ndarray]:
    """Maximise the variational objective by L-BFGS-B with its exact gradient.

    For conjugates with no DCP form (jeffreys) and as the last resort when the
    conic solvers fail.  A box applies to ``theta`` (exact for the tabular class).
    """
    dom = d.f_star_domain
    start = np.zeros(F.shape[1])
    if not dom.contains(np.zeros(1))[0]:  # phi = 0 is outside dom f*: start at the constant f'(1) if F spans it
        guess = np.linalg.lstsq(F, np.full(F.shape[0], d.phi_at_one), rcond=None)[0]
        start = guess if dom.contains(F @ guess).all() else start

    def neg(theta: np.ndarray) -> tuple[float, np.ndarray]:
        phi = F @ theta
        on = q > 0
        val = _objective(d, p, q, phi)
        if not np.isfinite(val):
            return 1e300, np.zeros_like(theta)
        grad_phi = p - np.where(on, q * _needs(d, "f_star_prime")(np.where(on, phi, d.phi_at_one)), 0.0)
        return -float(val), -(F.T @ grad_phi)

    from scipy.optimize import minimize  # here: importing scipy.optimize is most of this module's import time

    bounds = None if box is None else [(-box, box)] * F.shape[1]
    res = minimize(neg, start, jac=True, method="L-BFGS-B", bounds=bounds)
    return _objective(d, p, q, F @ res.x), res.x


def linear_estimate(div: str | Divergence, p_hat: np.ndarray, q_hat: np.ndarray, features: np.ndarray, *,
                    solver: str = "CLARABEL") -> tuple[np.ndarray, np.ndarray]:
    """Restricted class ``phi = F theta``: ``max_theta p_hat.F theta - q_hat.f*(F theta)``.

    Args:
        p_hat, q_hat: empirical distributions ``[R, X]`` (or ``[X]``).
        features: ``F[x, k]``.

    Returns:
        ``(values[R], theta[R, k])``; a lower bound on the tabular estimate.
    """
    d = get_divergence(div)
    return _solve_restricted(d, p_hat, q_hat, np.asarray(features, dtype=float), None, solver)


def bounded_table_estimate(div: str | Divergence, p_hat: np.ndarray, q_hat: np.ndarray, *, bound: float = 5.0,
                           solver: str = "CLARABEL", box: str = "phi") -> tuple[np.ndarray, np.ndarray]:
    """Norm-bounded tabular class ``|phi(x)| <= bound``: a bounded discriminator.

    Finite even where the tabular estimate is infinite (an outcome only the
    expert produced contributes at most ``p_hat * bound``).

    ``box`` says where the bound applies (:data:`BOX_LOCATIONS`): ``"phi"`` (the
    default, the cvxpy program above) or ``"V"``: ``|V(x)| <= bound`` with
    ``phi = g_f(V)``, the paper's construction, solved in closed form by
    :func:`clipped_table_estimate` (returns ``(values, phi)``).
    """
    bound = inputs.number("bound", bound, lo=0.0, lo_open=True)
    if box != "phi":
        return clipped_table_estimate(div, p_hat, q_hat, bound=bound, box=box)
    d = get_divergence(div)
    X = np.atleast_2d(p_hat).shape[1]
    return _solve_restricted(d, p_hat, q_hat, np.eye(X), float(bound), solver)


#: Where a bounded tabular estimator is boxed: on ``phi`` itself, or on ``V`` with ``phi = g_f(V)``.
BOX_LOCATIONS = ("phi", "V")


def box_interval(div: str | Divergence, bound: float, box: str = "phi") -> tuple[float, float]:
    """The interval ``[lo, hi]`` of values ``phi`` a boxed tabular estimator may take.

    * ``box="phi"``: ``|phi| <= bound`` within ``dom f*``; an open finite end of
      the domain (kl has none; rkl's 0, js's ``log 2``) is pulled in to the
      activation's value at ``+-V_CLIP`` (``g_f(+-30)``), so that every value
      is finite and inside ``dom f*`` (the in-sample supremum moves by less
      than ``1e-12`` per unit mass; held-out evaluation stays finite).
    * ``box="V"``: ``|V| <= bound`` and ``phi = g_f(V)``: ``[g_f(-bound), g_f(bound)]``
      (sorted: rkl's ``g_f = -exp`` decreases), the paper's construction (section 4).
    """
    bound = inputs.number("bound", bound, lo=0.0, lo_open=True)
    box = inputs.choice("box", box, BOX_LOCATIONS, case_sensitive=True)
    d = get_divergence(div)
    if box == "V":
        a, b = (float(v) for v in d.g_f(np.array([-float(bound), float(bound)])))
        return min(a, b), max(a, b)
    dom = d.f_star_domain
    ends = sorted(float(v) for v in d.g_f(np.array([-V_CLIP, V_CLIP])))
    lo = -float(bound) if dom.lo == -math.inf else max(-float(bound), dom.lo if dom.lo_closed else ends[0])
    hi = float(bound) if dom.hi == math.inf else min(float(bound), dom.hi if dom.hi_closed else ends[1])
    if not lo <= hi:
        raise inputs.fail("bound", f"the box [-bound, bound] misses the domain of {d.name}'s conjugate", bound)
    return lo, hi


def clipped_table_estimate(div: str | Divergence, p_hat: np.ndarray, q_hat: np.ndarray, *, bound: float = 5.0,
                           box: str = "phi", p_eval: np.ndarray | None = None,
                           q_eval: np.ndarray | None = None) -> tuple[np.ndarray, np.ndarray]:
    """The boxed tabular estimator in closed form, vectorised over any leading axes.

    The tabular objective separates by outcome, and each term
    ``p phi - q f*(phi)`` is concave in ``phi``: its maximum over the interval
    :func:`box_interval` is the unconstrained maximiser ``f'(p / q)`` (limits at
    the boundary) clipped to the interval.  Exact, no solver; with
    ``box="phi"`` it is :func:`bounded_table_estimate`'s program solved exactly.

    Args:
        p_hat, q_hat: empirical distributions ``[..., X]`` the estimator is fitted on.
        p_eval, q_eval: where to evaluate the fitted ``phi`` (default: in-sample,
            ``p_hat`` and ``q_hat``); an independent sample gives the held-out
            estimate, unbiased for a lower bound on the divergence.

    Returns:
        ``(values[...], phi[..., X])``.
    """
    d = get_divergence(div)
    lo, hi = box_interval(d, bound, box)
    p, q = np.asarray(p_hat, dtype=float), np.asarray(q_hat, dtype=float)
    phi = np.clip(d.optimal_estimator(p, q), lo, hi)
    pe = p if p_eval is None else np.asarray(p_eval, dtype=float)
    qe = q if q_eval is None else np.asarray(q_eval, dtype=float)
    return variational_bound(d, pe, qe, phi, axis=-1), phi


def fgan_estimate(div: str | Divergence, p_hat: np.ndarray, q_hat: np.ndarray, *, steps: int = 2000,
                  lr: float = 1.0, init: np.ndarray | None = None) -> tuple[np.ndarray, np.ndarray]:
    """f-GAN estimator ``phi = g_f(V)`` with a tabular ``V``, by gradient ascent (no autodiff).

    ``dJ/dV = g_f'(V) (p_hat - q_hat f*'(g_f(V)))`` for
    ``J(V) = p_hat.g_f(V) - q_hat.f*(g_f(V))``; vectorised over repetitions.
    The step is preconditioned per outcome by ``1 / (p_hat + q_hat)`` (a
    diagonal rescaling so rare outcomes move as fast as common ones).

    Returns:
        ``(J[R] after the last step, V[R, X])``.
    """
    d = get_divergence(div)
    steps = check_positive("steps", steps)
    p = np.atleast_2d(np.asarray(p_hat, dtype=float))
    q = np.atleast_2d(np.asarray(q_hat, dtype=float))
    V = discriminator_ascent(d, np.zeros(p.shape) if init is None else init, p, q, lr=lr, steps=steps)
    J = variational_bound(d, p, q, d.g_f(V), axis=-1)
    return J, V


#: Bound on the tabular estimator ``|V|`` in :func:`discriminator_ascent` (keeps ``g_f`` and ``f*`` finite;
#: the optimum may sit at infinity).
V_CLIP = 30.0


def discriminator_ascent(div: str | Divergence, V: np.ndarray, p_hat: np.ndarray, q_hat: np.ndarray, *,
                         lr: float, steps: int) -> np.ndarray:
    """``steps`` preconditioned gradient-ascent steps on ``J(V) = p_hat.g_f(V) - q_hat.f*(g_f(V))``.

    The one discriminator step of f-GAN estimation and of f-VIM (Algorithm 1):
    ``V <- clip(V + lr (p_hat + q_hat)^-1 g_f'(V) (p_hat - q_hat f*'(g_f(V))), +-V_CLIP)``,
    elementwise over any leading batch axes (a warm start is the ``V`` passed in, never modified).

    Returns:
        The new ``V``, same shape.
    """
    d = get_divergence(div)
    V = np.array(V, dtype=float, copy=True)
    scale = 1.0 / np.maximum(p_hat + q_hat, 1e-12)
    for _ in range(int(steps)):
        grad = _needs(d, "g_f_prime")(V) * (p_hat - q_hat * _needs(d, "f_star_prime")(d.g_f(V)))
        V += lr * scale * grad
        np.clip(V, -V_CLIP, V_CLIP, out=V)
    return V


# ---------------------------------------------------- density-ratio estimation
def lsq_ratio_tabular(p_hat: np.ndarray, q_hat: np.ndarray, *, ridge: float = 0.0) -> np.ndarray:
    """Least-squares DRE (eq. specific_DRE) over all tables: ``g = p_hat / (q_hat + ridge)``.

    Minimises ``E_q_hat[g^2] - 2 E_p_hat[g] + ridge |g|^2``.  Without a ridge,
    outcomes with ``q_hat = 0 < p_hat`` have no minimiser (``inf``) and those with
    ``p_hat = q_hat = 0`` any (0 is returned).
    """
    ridge = inputs.number("ridge", ridge, lo=0.0)
    p, q = np.asarray(p_hat, dtype=float), np.asarray(q_hat, dtype=float)
    den = q + ridge
    out = np.zeros(np.broadcast(p, q).shape)
    pos = den > 0
    out[pos] = (p * np.ones_like(q))[pos] / den[pos]
    out[(den == 0) & (p > 0)] = math.inf
    return out


def lsq_ratio_kernel(x_p: np.ndarray, x_q: np.ndarray, centres: np.ndarray, *, sigma: float = 1.0,
                     ridge: float = 1e-3) -> np.ndarray:
    """Kernel least-squares DRE (uLSIF, Kanamori et al.): ``g(x) = sum_l alpha_l k(x, c_l)``.

    ``alpha = (H + ridge I)^-1 h`` with ``H = mean_q k k^T`` and ``h = mean_p k``,
    Gaussian kernel of width ``sigma``; solved with a linear solve, no inverse.

    Args:
        x_p: features of the samples from p, shape (n_p, d); x_q: from q, (n_q, d).
        centres: kernel centres, shape (L, d).

    Returns:
        ``alpha[L]``; evaluate with :func:`_gauss` (see :func:`conditional_ratio`).
    """
    sigma = inputs.number("sigma", sigma, lo=0.0, lo_open=True)
    ridge = inputs.number("ridge", ridge, lo=0.0)
    Kq = _gauss(np.atleast_2d(x_q), centres, sigma)
    Kp = _gauss(np.atleast_2d(x_p), centres, sigma)
    H = Kq.T @ Kq / Kq.shape[0]
    h = Kp.mean(axis=0)
    return np.linalg.solve(H + ridge * np.eye(H.shape[0]), h)


def _gauss(x: np.ndarray, c: np.ndarray, sigma: float) -> np.ndarray:
    """Gaussian kernel matrix ``k(x_i, c_l)``."""
    d2 = ((x[:, None, :] - c[None, :, :]) ** 2).sum(axis=-1)
    return np.exp(-d2 / (2 * sigma**2))


def lsq_ratio_cvx(p_hat: np.ndarray, q_hat: np.ndarray, *, c: float | None = None, ridge: float = 0.0,
                  features: np.ndarray | None = None, solver: str = "CLARABEL") -> np.ndarray:
    """Least-squares DRE as a convex QP in cvxpy, optionally with the range ``c <= g <= 1/c``.

    ``g = F theta`` (tabular when ``features`` is None).  Returns ``g[x]``.
    """
    import cvxpy as cp

    p, q = np.asarray(p_hat, dtype=float), np.asarray(q_hat, dtype=float)
    F = np.eye(p.size) if features is None else np.asarray(features, dtype=float)
    theta = cp.Variable(F.shape[1])
    g = F @ theta
    cons = []
    if c is not None:
        c = inputs.number("c", c, lo=0.0, hi=1.0, lo_open=True)
        cons = [g >= c, g <= 1.0 / c]
    obj = cp.Minimize(q @ cp.square(g) - 2 * p @ g + ridge * cp.sum_squares(theta))
    cp.Problem(obj, cons).solve(solver=solver)
    if theta.value is None:
        raise inputs.fail("ridge", "the least-squares DRE has no bounded minimiser without a ridge or a range c; "
                                   "give a positive ridge or c", ridge)
    return F @ theta.value


#: The methods of :func:`conditional_ratio`.
DRE_METHODS = ("tabular", "cvx", "kernel")


def conditional_ratio(states: np.ndarray, learner_actions: np.ndarray, expert_actions: np.ndarray,
                      n_states: int, n_actions: int, *, method: str = "tabular", ridge: float = 0.0,
                      c: float | None = None, sigma: float = 0.5) -> np.ndarray:
    """Interactive DRE's conditional trick: ``r[s, a] ~ pi(a|s) / pi*(a|s)``.

    The learner batch ``(s, a)`` is a sample of ``rho_pi(s) pi(a|s)``; querying
    the expert on the same states gives ``(s, a*)`` from ``rho_pi(s) pi*(a|s)``;
    their density ratio is the conditional ratio.  ``method``: ``tabular``
    (closed form), ``cvx`` (with range ``[c, 1/c]``) or ``kernel`` (uLSIF on
    one-hot (s, a) features).
    """
    S, A = int(n_states), int(n_actions)
    method = inputs.choice("method", method, DRE_METHODS, case_sensitive=True)
    s, a, b = (np.asarray(x, dtype=int) for x in (states, learner_actions, expert_actions))
    if not (s.shape == a.shape == b.shape) or s.size == 0:
        raise inputs.fail("states", "states, learner and expert actions must have equal non-empty lengths",
                          got=f"lengths {s.shape}, {a.shape}, {b.shape}")
    p_hat = np.bincount(s * A + a, minlength=S * A) / s.size  # learner: numerator
    q_hat = np.bincount(s * A + b, minlength=S * A) / s.size  # expert on the same states
    if method == "tabular":
        r = lsq_ratio_tabular(p_hat, q_hat, ridge=ridge)
    elif method == "cvx":
        r = lsq_ratio_cvx(p_hat, q_hat, c=c, ridge=ridge)
    elif method == "kernel":
        onehot = np.eye(S * A)
        alpha = lsq_ratio_kernel(onehot[s * A + a], onehot[s * A + b], onehot, sigma=sigma, ridge=max(ridge, 1e-9))
        r = _gauss(onehot, onehot, sigma) @ alpha
    else:  # pragma: no cover - the choice above admits the three
        raise AssertionError(method)
    return r.reshape(S, A)


# ------------------------------------------------------------ registry
@dataclass(frozen=True)
class Estimator:
    """A divergence estimator from empirical distributions, as one record.

    Attributes:
        name: the registry name.
        run: ``run(d, p_hat[R, X], q_hat[n, R, X], features[X, k], **options) -> estimates[n, R]``.
        options: the keyword options ``run`` accepts.
        description: one line for the docs.
    """

    name: str
    run: Callable[..., np.ndarray]
    options: tuple[str, ...]
    description: str

    def __call__(self, d: Divergence, p_hat: np.ndarray, q_hat: np.ndarray, features: np.ndarray,
                 **options: Any) -> np.ndarray:
        """Estimates ``[n, R]`` (options it does not accept are refused)."""
        check_options(f"the {self.name} estimator", options, self.options)
        return self.run(d, p_hat, q_hat, features, **options)


def _per_policy(fn: Callable[..., tuple[np.ndarray, Any]]) -> Callable[..., np.ndarray]:
    def run(d: Divergence, p_hat: np.ndarray, q_hat: np.ndarray, features: np.ndarray, **kw: Any) -> np.ndarray:
        return np.stack([fn(d, p_hat, q_hat[i], features, **kw)[0] for i in range(q_hat.shape[0])])
    return run


#: The estimators of ``fdiv estimate``, by name (``ESTIMATOR_REGISTRY.register(Estimator(...))`` adds one).
ESTIMATOR_REGISTRY: Registry[Estimator] = Registry("estimator", "estimator", (
    Estimator("tabular", lambda d, p, q, F: tabular_estimate(d, p[None], q), (),
              "plug-in: the divergence between the empirical distributions"),
    Estimator("linear", _per_policy(lambda d, p, q, F: linear_estimate(d, p, q, F)), (),
              "the variational bound maximised over phi linear in state and action features (cvxpy)"),
    Estimator("bounded", _per_policy(lambda d, p, q, F, bound=5.0, box="phi":
                                     bounded_table_estimate(d, p, q, bound=bound, box=box)),
              ("bound", "box"), "the variational bound over tabular phi boxed to [-bound, bound] (cvxpy; "
              "box='V': |V| <= bound with phi = g_f(V), closed form)"),
    Estimator("fgan", _per_policy(lambda d, p, q, F, steps=500: fgan_estimate(d, p, q, steps=steps)), ("steps",),
              "f-GAN: gradient ascent on a tabular V with phi = g_f(V)"),
))


def get_estimator(name: str) -> Estimator:
    """Look up an estimator by name (a near miss says which one was meant)."""
    return ESTIMATOR_REGISTRY.lookup(name)


#: The built-in estimator names, in order (``ESTIMATOR_REGISTRY.names()`` includes registered ones).
ESTIMATORS = ESTIMATOR_REGISTRY.names()
