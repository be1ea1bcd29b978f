"""Every lemma, theorem and corollary of the paper's appendix, as both sides of its (in)equality.

Each function takes concrete inputs and returns :class:`Sides`: the left- and
right-hand side and the relation the paper claims between them.  Whether the
claim holds is then a comparison (:meth:`Sides.violation`), made by
:mod:`tabular_fdiv.analysis.check` over many random MDPs.  Nothing here assumes the
statement is true.

The f-VIM and i-VIM objectives (section 4.1, appendix D) are :mod:`.vim`, and
:class:`Sides` is :mod:`.sides`; both are re-exported here.

Notation follows the paper: ``p`` / ``pi*`` is the expert, ``q`` / ``pi`` the
learner, ``D_f(p, q) = sum q f(p/q)``, ``rho_pi(s)`` the average state
distribution over ``s_0 .. s_{T-1}``.
"""

from __future__ import annotations

import math

import numpy as np

from ..divergences import DIVERGENCES, Divergence, get_divergence, variational_bound
from ..errors import FdivError
from ..mdp import FiniteMDP
from ..occupancy import (
    DEFAULT_TRAJECTORY_LIMIT,
    Trajectories,
    enumerate_trajectories,
    state_action_distribution,
    state_distribution,
)
from . import vim as _vim
from .sides import RTOL, Sides, pair_trajectories
from .vim import (  # the f-VIM and i-VIM relations, re-exported (X as X)
    PRINTED_VIM as PRINTED_VIM,
    gail_as_printed as gail_as_printed,
    gail_objective as gail_objective,
    ivim_objective as ivim_objective,
    ivim_optimal_estimator as ivim_optimal_estimator,
    ivim_optimal_value as ivim_optimal_value,
    ivim_optimum as ivim_optimum,
    js_vim_is_gail as js_vim_is_gail,
    vim_as_printed as vim_as_printed,
    vim_derived as vim_derived,
    vim_objective as vim_objective,
    vim_objective_derived as vim_objective_derived,
    vim_objective_printed as vim_objective_printed,
    vim_printed_lower_bound as vim_printed_lower_bound,
)

__all__ = [
    "Sides",
    "RTOL",
    "log_sum",
    "information_loss",
    "traj_ge_state_action",
    "traj_ge_state",
    "gap_identity",
    "frequency_counts",
    "state_tally",
    "rkl_equality",
    "triangle_upper_bound",
    "dagger_tv_chain",
    "bc_kl_identity",
    "variational_lower_bound",
    "variational_tightness",
    "rkl_ratio_upper_bound",
    "dre_constant_shift",
    "dre_finite_sample",
    "sa_tally",
    "dagger_no_regret_bound",
    "dre_guarantee",
    "NO_REGRET_EXPONENT",
    "no_regret",
    "dre_uniform_convergence",
    "dre_v_range",
    "support_mismatch_infinite",
    "support_mismatch_estimator_gap",
]
__all__ += _vim.__all__  # the f-VIM and i-VIM relations, re-exported

# ---------------------------------------------------------------- helpers
def _div(div: str | Divergence) -> Divergence:
    return get_divergence(div)


def sa_tally(mdp: FiniteMDP, traj: Trajectories) -> np.ndarray:
    """``K[m, s * A + a] = (1/T) #{t : (s_{t-1}, a_t) = (s, a)}`` for each trajectory m.

    The kernel from trajectories to state-action pairs behind Theorem 1: the
    same for every policy, so ``P(z | tau) = Q(z | tau)``.
    """
    T, A = mdp.horizon, mdp.n_actions
    K = np.zeros((len(traj), mdp.n_states * A))
    rows = np.repeat(np.arange(len(traj)), T)
    cols = (traj.states[:, :-1] * A + traj.actions).ravel()
    np.add.at(K, (rows, cols), 1.0 / T)
    return K


def _per_state(div: Divergence, expert: np.ndarray, learner: np.ndarray, weight: np.ndarray) -> float:
    """``sum_s weight(s) D(expert(.|s), learner(.|s))``, unvisited states contributing 0."""
    per = div(expert, learner, axis=-1)
    visited = weight > 0
    return float(np.sum(weight[visited] * per[visited]))


# ------------------------------------------------ appendix A: lower bounds
def log_sum(p: np.ndarray, q: np.ndarray, div: str | Divergence) -> Sides:
    """Generalised log-sum inequality: ``sum_i q_i f(p_i/q_i) >= q f(p/q)``, ``p = sum p_i``.

    Args:
        p, q: non-negative numbers ``p[..., i]``, ``q[..., i]`` (not normalised;
            leading axes are independent instances).
    """
    d = _div(div)
    p, q = np.asarray(p, dtype=float), np.asarray(q, dtype=float)
    return Sides(d.terms(p, q).sum(axis=-1), d.terms(p.sum(axis=-1), q.sum(axis=-1)), ">=")


def information_loss(pa: np.ndarray, qa: np.ndarray, channel: np.ndarray, div: str | Divergence) -> Sides:
    """Information-loss lemma: ``D_f(P(a), Q(a)) >= D_f(P(b), Q(b))`` when ``P(b|a) = Q(b|a)``.

    Args:
        pa, qa: distributions over a, shape (n,).
        channel: the shared conditional ``channel[a, b] = P(b | a)``, shape (n, k).
    """
    d = _div(div)
    return Sides(d(pa, qa), d(pa @ channel, qa @ channel), ">=")


def traj_ge_state_action(mdp: FiniteMDP, expert: np.ndarray, learner: np.ndarray, div: str | Divergence, *,
                         traj: Trajectories | None = None, limit: int = DEFAULT_TRAJECTORY_LIMIT) -> Sides:
    """Theorem 1: ``D_f(rho*(tau), rho(tau)) >= D_f(rho*(s, a), rho(s, a))``."""
    d, t = _div(div), pair_trajectories(mdp, expert, learner, traj, limit)
    sa = state_action_distribution(mdp, np.stack([expert, learner]))
    return Sides(d(t.prob[0], t.prob[1]), d(sa[0], sa[1], axis=None), ">=")


def traj_ge_state(mdp: FiniteMDP, expert: np.ndarray, learner: np.ndarray, div: str | Divergence, *,
                  traj: Trajectories | None = None, limit: int = DEFAULT_TRAJECTORY_LIMIT) -> Sides:
    """Corollary of Theorem 1: ``D_f(rho*(tau), rho(tau)) >= D_f(rho*(s), rho(s))``."""
    d, t = _div(div), pair_trajectories(mdp, expert, learner, traj, limit)
    st = state_distribution(mdp, np.stack([expert, learner]))
    return Sides(d(t.prob[0], t.prob[1]), d(st[0], st[1]), ">=")


def gap_identity(mdp: FiniteMDP, expert: np.ndarray, learner: np.ndarray, div: str | Divergence, *,
                 weight: str = "p", traj: Trajectories | None = None,
                 limit: int = DEFAULT_TRAJECTORY_LIMIT) -> Sides:
    """The appendix's gap corollary, as written:
    ``D_f(P(tau), Q(tau)) - D_f(P(z), Q(z)) = sum_z P(z) D_f(P(tau|z), Q(tau|z))``.

    ``z = (s, a)`` is drawn from the trajectory by the tally kernel
    :func:`sa_tally`, so ``P(tau, z) = P(tau) K(z | tau)``.  Not applicable
    where a conditional is undefined (``Q(z) = 0 < P(z)``) or the left side is
    ``inf - inf``.

    ``weight="q"`` weighs the conditional divergences by ``Q(z)`` instead: our
    corrected statement for ``rkl`` (the chain rule of KL(Q || P)); the paper's
    ``P(z)`` weighting is the chain rule of ``kl``.
    """
    if weight not in ("p", "q"):
        raise FdivError(f"weight: must be 'p' or 'q', got {weight!r}")
    d, t = _div(div), pair_trajectories(mdp, expert, learner, traj, limit)
    K = sa_tally(mdp, t)
    joint_p, joint_q = t.prob[0][:, None] * K, t.prob[1][:, None] * K  # (m, z)
    pz, qz = joint_p.sum(axis=0), joint_q.sum(axis=0)
    d_traj, d_z = d(t.prob[0], t.prob[1]), d(pz, qz)
    if np.any((pz > 0) & (qz == 0)) or (math.isinf(d_traj) and math.isinf(d_z)):
        return Sides(0.0, 0.0, "==", applicable=False)
    if weight == "q" and np.any((qz > 0) & (pz == 0)):
        return Sides(0.0, 0.0, "==", applicable=False)
    w = pz if weight == "p" else qz
    rhs = 0.0
    for z in np.flatnonzero(w > 0):
        rhs += w[z] * d(joint_p[:, z] / pz[z], joint_q[:, z] / qz[z])
    return Sides(d_traj - d_z, rhs, "==")


# --------------------------------------- appendix B: action distributions
def frequency_counts(mdp: FiniteMDP, policy: np.ndarray, phi: np.ndarray, *,
                     traj: Trajectories | None = None, limit: int = DEFAULT_TRAJECTORY_LIMIT) -> Sides:
    """Frequency-count lemma: ``E_tau sum_t phi(s_{t-1}, a_t) = T sum_s rho(s) sum_a pi(a|s) phi(s, a)``.

    Args:
        phi: a feature ``phi[s, a]``, shape (S, A).
    """
    t = traj if traj is not None else enumerate_trajectories(mdp, policy, limit=limit)
    lhs = float(t.prob[0] @ phi[t.states[:, :-1], t.actions].sum(axis=1))
    rhs = mdp.horizon * float(np.sum(state_action_distribution(mdp, policy) * phi))
    return Sides(lhs, rhs, "==")


def state_tally(mdp: FiniteMDP, policy: np.ndarray, *, traj: Trajectories | None = None,
                limit: int = DEFAULT_TRAJECTORY_LIMIT) -> Sides:
    """Average-state-tally theorem: ``E_tau (1/T) sum_t 1(s_{t-1} = z) = rho(z)`` for every z."""
    t = traj if traj is not None else enumerate_trajectories(mdp, policy, limit=limit)
    tally = np.zeros(mdp.n_states)
    for k in range(mdp.horizon):
        np.add.at(tally, t.states[:, k], t.prob[0] / mdp.horizon)
    return Sides(tally, state_distribution(mdp, policy), "==")


def rkl_equality(mdp: FiniteMDP, expert: np.ndarray, learner: np.ndarray, div: str | Divergence = "rkl", *,
                 traj: Trajectories | None = None, limit: int = DEFAULT_TRAJECTORY_LIMIT) -> Sides:
    """``D_f(rho*(tau), rho(tau)) = T E_{s ~ rho_pi} D_f(pi*(.|s), pi(.|s))`` (claimed for rkl)."""
    d, t = _div(div), pair_trajectories(mdp, expert, learner, traj, limit)
    rho = state_distribution(mdp, learner)
    return Sides(d(t.prob[0], t.prob[1]), mdp.horizon * _per_state(d, expert, learner, rho), "==")


def triangle_upper_bound(mdp: FiniteMDP, expert: np.ndarray, learner: np.ndarray, div: str | Divergence, *,
                         traj: Trajectories | None = None, limit: int = DEFAULT_TRAJECTORY_LIMIT) -> Sides:
    """Upper-bound theorem: ``D_f(rho*(tau), rho(tau)) <= T E_{s ~ rho_pi} D_f(pi*(.|s), pi(.|s))``.

    Claimed for f-divergences that satisfy the triangle inequality, "such as
    total variation or squared Hellinger" (the latter does not satisfy it).
    """
    s = rkl_equality(mdp, expert, learner, div, traj=traj, limit=limit)
    return Sides(s.lhs, s.rhs, "<=")


def dagger_tv_chain(mdp: FiniteMDP, expert: np.ndarray, learner: np.ndarray, *,
                    traj: Trajectories | None = None, limit: int = DEFAULT_TRAJECTORY_LIMIT) -> Sides:
    """DAgger chain: ``TV(tau) <= T E_{rho_pi}[TV(pi*, pi)] <= T sqrt(E_{rho_pi}[KL(pi*, pi)])``.

    Returned as two elementwise relations ``[TV(tau), T E TV] <= [T E TV, T sqrt(E KL)]``.
    """
    tv, kl = DIVERGENCES["tv"], DIVERGENCES["kl"]
    t = pair_trajectories(mdp, expert, learner, traj, limit)
    rho = state_distribution(mdp, learner)
    T = mdp.horizon
    middle = T * _per_state(tv, expert, learner, rho)
    right = T * math.sqrt(max(0.0, _per_state(kl, expert, learner, rho)))  # rounding can dip below 0
    return Sides(np.array([tv(t.prob[0], t.prob[1]), middle]), np.array([middle, right]), "<=")


def bc_kl_identity(mdp: FiniteMDP, expert: np.ndarray, learner: np.ndarray, *, as_printed: bool = False,
                   traj: Trajectories | None = None, limit: int = DEFAULT_TRAJECTORY_LIMIT) -> Sides:
    """Behaviour cloning: ``KL(rho*(tau), rho(tau)) = T E_{s ~ rho*, a ~ pi*}[log pi* - log pi]``.

    ``as_printed=True`` drops the factor T, as the paper's display (eq. bc) does.
    """
    kl, t = DIVERGENCES["kl"], pair_trajectories(mdp, expert, learner, traj, limit)
    rho_star = state_distribution(mdp, expert)
    factor = 1 if as_printed else mdp.horizon
    return Sides(kl(t.prob[0], t.prob[1]), factor * _per_state(kl, expert, learner, rho_star), "==")


# ------------------------------------------------- section 4: estimators
def variational_lower_bound(p: np.ndarray, q: np.ndarray, phi: np.ndarray, div: str | Divergence) -> Sides:
    """Eq. (fdiv_lb): ``D_f(p, q) >= E_p[phi] - E_q[f*(phi)]`` for any estimator ``phi``."""
    d = _div(div)
    # the registry's bound: q = 0 adds nothing to E_q, p = 0 nothing to E_p (divergences.variational_bound)
    return Sides(d(p, q, axis=None), float(variational_bound(d, p, q, phi, axis=None)), ">=")


def variational_tightness(p: np.ndarray, q: np.ndarray, div: str | Divergence) -> Sides:
    """Equality in eq. (fdiv_lb) at ``phi* = f'(p/q)``; applicable where p and q are positive."""
    d = _div(div)
    if not (np.all(p > 0) and np.all(q > 0)):
        return Sides(0.0, 0.0, "==", applicable=False)
    phi = d.optimal_estimator(p, q)
    return Sides(d(p, q, axis=None), float(variational_bound(d, p, q, phi, axis=None)), "==")


def rkl_ratio_upper_bound(mdp: FiniteMDP, expert: np.ndarray, learner: np.ndarray, *,
                          traj: Trajectories | None = None, limit: int = DEFAULT_TRAJECTORY_LIMIT) -> Sides:
    """Interactive DRE's bound: ``D_RKL(tau) / T <= E_{s ~ rho_pi} E_{a ~ pi}[pi/pi* - 1]`` (log x <= x - 1)."""
    rkl, t = DIVERGENCES["rkl"], pair_trajectories(mdp, expert, learner, traj, limit)
    rho = state_distribution(mdp, learner)
    ratio_term = np.zeros(mdp.n_states)
    for s in np.flatnonzero(rho > 0):
        a = learner[s] > 0
        ratio_term[s] = math.inf if np.any(expert[s][a] == 0) else float(
            np.sum(learner[s][a] ** 2 / expert[s][a]) - 1.0)
    visited = rho > 0
    rhs = float(np.sum(rho[visited] * ratio_term[visited]))
    return Sides(rkl(t.prob[0], t.prob[1]) / mdp.horizon, rhs, "<=")


# ---------------------------------------------- appendix D: density ratios
def dre_constant_shift(p: np.ndarray, q: np.ndarray, g: np.ndarray) -> Sides:
    """Constant-shift lemma: ``E_q (g - r)^2 = E_q g^2 - 2 E_p g + E_p r`` with ``r = p/q``.

    Applicable where ``q(z) = 0`` implies ``p(z) = 0`` (so r is defined on p's support).
    """
    if np.any((q == 0) & (p > 0)):
        return Sides(0.0, 0.0, "==", applicable=False)
    on = q > 0
    r = np.zeros_like(p)
    r[on] = p[on] / q[on]
    lhs = float(np.sum(q[on] * (g[on] - r[on]) ** 2))
    rhs = float(np.sum(q * g**2) - 2 * np.sum(p * g) + np.sum(p[on] * r[on]))
    return Sides(lhs, rhs, "==")


def dre_finite_sample(rng: np.random.Generator, *, outcomes: int = 5, c: float = 0.1, samples: int = 200,
                      class_size: int = 50, delta: float = 0.1, repeats: int = 200) -> Sides:
    """Finite-sample DRE theorem, by simulation: ``P[E_q |g_hat - r| > bound] <= delta``.

    ``bound = (2/c) sqrt(log(2 |G| / delta)) N^(-1/4)``.  Draws ``p, q`` with
    every mass at least ``c`` (assumption Boundness; needs ``c * outcomes <= 1``),
    a finite class ``G`` holding the true ratio and ``class_size - 1`` random
    functions with values in ``[c, 1/c]`` (Realizability), then repeats the
    least-squares fit of eq. (specific_DRE) on ``samples`` draws from each.

    Returns:
        ``Sides(fraction of repetitions breaking the bound, delta, "<=")``.
    """
    if not 0 < c * outcomes <= 1:
        raise FdivError(f"c: need 0 < c * outcomes <= 1, got c={c!r}, outcomes={outcomes!r}")
    if not 0 < delta < 1:
        raise FdivError(f"delta: must lie in (0, 1), got {delta!r}")

    def bounded_simplex() -> np.ndarray:
        return c + (1 - c * outcomes) * rng.dirichlet(np.ones(outcomes))

    p, q = bounded_simplex(), bounded_simplex()
    r = p / q
    G = np.vstack([r, rng.uniform(c, 1 / c, size=(class_size - 1, outcomes))])  # (|G|, Z)
    bound = (2 / c) * math.sqrt(math.log(2 * class_size / delta)) * samples ** -0.25
    x = rng.choice(outcomes, size=(repeats, samples), p=q)  # from q
    y = rng.choice(outcomes, size=(repeats, samples), p=p)  # from p
    cx = np.stack([np.bincount(row, minlength=outcomes) for row in x]) / samples  # empirical q
    cy = np.stack([np.bincount(row, minlength=outcomes) for row in y]) / samples
    loss = cx @ (G**2).T - 2 * cy @ G.T  # (repeats, |G|)
    g_hat = G[np.argmin(loss, axis=1)]
    risk = np.abs(g_hat - r) @ q
    return Sides(float(np.mean(risk > bound)), delta, "<=")


# ------------------------------------------------------ appendix C: DAgger
def dagger_no_regret_bound(mdp: FiniteMDP, expert: np.ndarray, iterates: np.ndarray, *,
                           limit: int = DEFAULT_TRAJECTORY_LIMIT) -> Sides:
    """Theorem (DAgger) with the realised average regret: some iterate ``pi`` has
    ``E_{rho_pi} KL(pi*, pi) <= eps_N + gamma_N`` and so ``TV(tau) <= T sqrt(eps_N + gamma_N)``.

    ``eps_N + gamma_N = (1/N) sum_i l_i(pi_i)`` with ``l_i(pi) = E_{s ~ rho_{pi_i}} KL(pi*(.|s), pi(.|s))``
    (``gamma_N`` is by definition the realised average regret against the in-hindsight best
    ``eps_N``); the ``O(log T / N)`` term is dropped (it is >= 0).  The iterate taken is the one
    with the least ``l_i(pi_i)``.

    Args:
        iterates: the policies DAgger rolled out, ``pi[N, s, a]``.

    Returns:
        ``Sides([TV(rho*(tau), rho_hat(tau)), l(pi_hat)], [T sqrt(mean l), mean l], "<=")``.
    """
    kl, tv = DIVERGENCES["kl"], DIVERGENCES["tv"]
    its = np.asarray(iterates, dtype=float)
    rho = state_distribution(mdp, its)  # (N, S)
    losses = np.array([_per_state(kl, expert, its[i], rho[i]) for i in range(its.shape[0])])
    best = int(np.argmin(losses))
    mean = float(np.mean(losses))
    t = enumerate_trajectories(mdp, np.stack([expert, its[best]]), limit=limit)
    return Sides(np.array([tv(t.prob[0], t.prob[1]), losses[best]]),
                 np.array([mdp.horizon * math.sqrt(mean) if math.isfinite(mean) else math.inf, mean]), "<=")


# -------------------------------------------- appendix E: Algorithm 3 (DRE)
def dre_guarantee(best_rkl: float, horizon: int, c: float, gamma: float, epsilon_class: float,
                  regret_per_round: float | None) -> Sides:
    """Theorem (Algorithm 3): ``min_n D_RKL(pi_n) <= T ((1 + 1/c) gamma + eps_class + o(N)/N)``.

    ``regret_per_round`` stands for ``o(N)/N``: the realised regret ``R_N / N`` of the run's
    follow-the-leader; ``None`` drops the term (the theorem's limit ``N -> inf``, where a
    no-regret learner's ``o(N)/N`` vanishes).  Not applicable where ``c = 0`` (the theorem
    assumes ``min pi* >= c > 0``).
    """
    if not c > 0:
        return Sides(0.0, 0.0, "<=", applicable=False)
    extra = 0.0 if regret_per_round is None else float(regret_per_round)
    return Sides(float(best_rkl), horizon * ((1.0 + 1.0 / c) * gamma + epsilon_class + extra), "<=")


#: The growth exponent of the regret the no-regret check allows over a run's second half
#: (the toolkit's ``regret_sublinear`` rule, :func:`tabular_fdiv.analysis.learning.interactive_dre`).
NO_REGRET_EXPONENT = 0.75


def no_regret(regret_per_round: np.ndarray, exponent: float = NO_REGRET_EXPONENT) -> Sides:
    """The premise "follow-the-leader is no-regret" (``R_n = o(n)``) on one finite run.

    With ``m = ceil(N / 2)``: ``R_N^+ / N <= (R_m^+ / m) (m / N)^(1 - exponent)``, i.e. the
    regret grows no faster than ``n^exponent`` over the second half (``R^+ = max(R, 0)``:
    negative regret is no regret).  Linear regret (a cycling leader) breaks it.

    Args:
        regret_per_round: ``R_n / n`` for ``n = 1..N``, shape (N,); not applicable for ``N < 4``.
    """
    r = np.asarray(regret_per_round, dtype=float)
    N = r.size
    if N < 4:
        return Sides(0.0, 0.0, "<=", applicable=False)
    m = -(-N // 2)
    return Sides(max(r[-1], 0.0), max(r[m - 1], 0.0) * (m / N) ** (1.0 - exponent), "<=")


def dre_uniform_convergence(rng: np.random.Generator, *, outcomes: int = 5, c: float = 0.1, samples: int = 200,
                            class_size: int = 50, delta: float = 0.1, repeats: int = 200) -> Sides:
    """Lemma (uniform convergence), by simulation: with probability ``>= 1 - delta``,
    ``sup_g |(1/N) sum_i v_i(g) - l(g)| <= (2/c^2) sqrt(log(2|G|/delta) / N)``.

    ``v_i(g) = g(x_i)^2 - 2 g(y_i)``, ``x_i ~ q``, ``y_i ~ p``; ``l(g) = E_q g^2 - 2 E_p g`` exact.
    ``p, q`` have every mass at least ``c``; ``G`` holds the ratio ``p/q`` and ``class_size - 1``
    functions with values uniform in ``[-1/c, 1/c]`` (the lemma's class).

    Returns:
        ``Sides(the (1 - delta)-quantile of the realised sup deviation over the repetitions,
        the bound, "<=")``.
    """
    if not 0 < c * outcomes <= 1:
        raise FdivError(f"c: need 0 < c * outcomes <= 1, got c={c!r}, outcomes={outcomes!r}")
    if not 0 < delta < 1:
        raise FdivError(f"delta: must lie in (0, 1), got {delta!r}")
    p = c + (1 - c * outcomes) * rng.dirichlet(np.ones(outcomes))
    q = c + (1 - c * outcomes) * rng.dirichlet(np.ones(outcomes))
    G = np.vstack([p / q, rng.uniform(-1 / c, 1 / c, size=(class_size - 1, outcomes))])  # (|G|, Z)
    exact = (G**2) @ q - 2 * G @ p  # (|G|,)
    x = rng.choice(outcomes, size=(repeats, samples), p=q)
    y = rng.choice(outcomes, size=(repeats, samples), p=p)
    cx = np.stack([np.bincount(row, minlength=outcomes) for row in x]) / samples
    cy = np.stack([np.bincount(row, minlength=outcomes) for row in y]) / samples
    dev = np.abs(cx @ (G**2).T - 2 * cy @ G.T - exact).max(axis=1)  # (repeats,)
    bound = (2 / c**2) * math.sqrt(math.log(2 * class_size / delta) / samples)
    return Sides(float(np.quantile(dev, 1 - delta)), bound, "<=")


def dre_v_range(c: np.ndarray, grid: int = 201) -> Sides:
    """The step behind the lemma's constant: ``|v(g)| = |g(x)^2 - 2 g(y)| <= 1/c^2`` for ``g`` with
    values in ``[-1/c, 1/c]``; brute force over ``grid`` values of ``g(x)`` and ``g(y)`` each.

    Args:
        c: the constants, shape (k,), each in (0, 1].

    Returns:
        ``Sides(max |v| per c, 1/c^2, "<=")``; the maximum is ``1/c^2 + 2/c`` (``g(x) = +-1/c``, ``g(y) = -1/c``).
    """
    c = np.atleast_1d(np.asarray(c, dtype=float))
    if np.any(~(c > 0) | (c > 1)):
        raise FdivError(f"c: each constant must lie in (0, 1], got {c.tolist()!r}")
    worst = []
    for ci in c:
        g = np.linspace(-1 / ci, 1 / ci, int(grid))
        worst.append(float(np.max(np.abs(g[:, None] ** 2 - 2 * g[None, :]))))
    return Sides(np.array(worst), 1 / c**2, "<=")


# ------------------------------------------- appendix F: support mismatch
def _mismatch(p: np.ndarray, q: np.ndarray) -> np.ndarray:
    return (np.asarray(p) > 0) & (np.asarray(q) == 0)


def support_mismatch_infinite(p: np.ndarray, q: np.ndarray, div: str | Divergence) -> Sides:
    """Appendix F: where ``p(x) > 0 = q(x)`` for some x, "this divergence may be infinite"
    (claimed as the issue of KL and JS): ``D_f(p, q) = inf``.

    Applicable only where the supports mismatch that way.  Shapes (n,).
    """
    if not np.any(_mismatch(p, q)):
        return Sides(0.0, 0.0, "==", applicable=False)
    return Sides(float(_div(div)(p, q, axis=None)), math.inf, "==")


def support_mismatch_estimator_gap(p: np.ndarray, q: np.ndarray, div: str | Divergence) -> Sides:
    """Appendix F's estimator ``E_{x ~ q} f(p(x)/q(x))`` never sees ``q = 0``: it misses exactly
    ``p(q = 0) f'(inf)``, i.e. ``D_f(p, q) = E_{x ~ q} f(p/q) + p(q = 0) f'(inf)``.

    Applicable only where ``p > 0 = q`` somewhere.  Shapes (n,).
    """
    d = _div(div)
    p, q = np.asarray(p, dtype=float), np.asarray(q, dtype=float)
    miss = _mismatch(p, q)
    if not np.any(miss):
        return Sides(0.0, 0.0, "==", applicable=False)
    on = q > 0
    naive = float(np.sum(d.terms(p[on], q[on])))
    missed = float(p[miss].sum()) * d.f_prime_at_inf
    return Sides(float(d(p, q, axis=None)), naive + missed, "==")
