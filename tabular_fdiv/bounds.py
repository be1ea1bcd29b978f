"""Every lemma, theorem and corollary of the paper's appendix, as both sides of its (in)equality.

Each function takes concrete inputs and returns :class:`Sides`: the left- and
right-hand side and the relation the paper claims between them.  Whether the
claim holds is then a comparison (:meth:`Sides.violation`), made by
:mod:`tabular_fdiv.check` over many random MDPs.  Nothing here assumes the
statement is true.

Notation follows the paper: ``p`` / ``pi*`` is the expert, ``q`` / ``pi`` the
learner, ``D_f(p, q) = sum q f(p/q)``, ``rho_pi(s)`` the average state
distribution over ``s_0 .. s_{T-1}``.
"""

from __future__ import annotations

from dataclasses import dataclass
import math

import numpy as np

from .divergences import DIVERGENCES, Divergence, get_divergence, variational_bound
from .errors import FdivError
from .mdp import FiniteMDP
from .occupancy import (
    DEFAULT_TRAJECTORY_LIMIT,
    Trajectories,
    enumerate_trajectories,
    state_action_distribution,
    state_distribution,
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
]

#: Relative tolerance of every comparison: float64 sums over a few thousand terms.
RTOL = 1e-10


@dataclass(frozen=True)
class Sides:
    """Both sides of a claimed relation ``lhs REL rhs`` (arrays compare elementwise).

    Attributes:
        lhs, rhs: floats or arrays of the same shape (``inf`` allowed).
        relation: ``"<="``, ``">="`` or ``"=="``.
        applicable: ``False`` where the statement's hypotheses fail for these
            inputs (e.g. an undefined conditional); such a case is not counted.
    """

    lhs: float | np.ndarray
    rhs: float | np.ndarray
    relation: str
    applicable: bool = True

    def _gap(self) -> np.ndarray:
        """Signed amount by which the relation fails (> 0: violated), elementwise."""
        lhs = np.atleast_1d(np.asarray(self.lhs, dtype=float))
        rhs = np.atleast_1d(np.asarray(self.rhs, dtype=float))
        both_inf = np.isinf(lhs) & np.isinf(rhs) & (np.sign(lhs) == np.sign(rhs))
        with np.errstate(invalid="ignore"):
            if self.relation == "<=":
                gap = lhs - rhs
            elif self.relation == ">=":
                gap = rhs - lhs
            else:
                gap = np.abs(lhs - rhs)
        gap = np.where(both_inf, 0.0, gap)
        scale = 1.0 + np.maximum(np.where(np.isfinite(lhs), np.abs(lhs), 0), np.where(np.isfinite(rhs), np.abs(rhs), 0))
        return gap / scale

    def violation(self) -> float:
        """Largest relative violation (0 when the relation holds exactly; may be inf)."""
        return float(max(0.0, np.max(self._gap())))

    def slack(self) -> float:
        """Smallest relative slack (how far from tight; 0 for equalities that hold)."""
        return float(max(0.0, np.min(-self._gap()))) if self.relation != "==" else 0.0

    def holds(self, rtol: float = RTOL) -> bool:
        """Whether the relation holds to ``rtol`` (relative to ``1 + |side|``)."""
        return self.violation() <= rtol


# ---------------------------------------------------------------- helpers
def _div(div: str | Divergence) -> Divergence:
    return get_divergence(div)


def _pair(mdp: FiniteMDP, expert: np.ndarray, learner: np.ndarray,
          traj: Trajectories | None, limit: int) -> Trajectories:
    return traj if traj is not None else enumerate_trajectories(mdp, np.stack([expert, learner]), limit=limit)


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
    d, t = _div(div), _pair(mdp, expert, learner, traj, limit)
    sa = state_action_distribution(mdp, np.stack([expert, learner]))
    return Sides(d(t.prob[0], t.prob[1]), d(sa[0], sa[1], axis=None), ">=")


def traj_ge_state(mdp: FiniteMDP, expert: np.ndarray, learner: np.ndarray, div: str | Divergence, *,
                  traj: Trajectories | None = None, limit: int = DEFAULT_TRAJECTORY_LIMIT) -> Sides:
    """Corollary of Theorem 1: ``D_f(rho*(tau), rho(tau)) >= D_f(rho*(s), rho(s))``."""
    d, t = _div(div), _pair(mdp, expert, learner, traj, limit)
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
    d, t = _div(div), _pair(mdp, expert, learner, traj, limit)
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
    d, t = _div(div), _pair(mdp, expert, learner, traj, limit)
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
    t = _pair(mdp, expert, learner, traj, limit)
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
    kl, t = DIVERGENCES["kl"], _pair(mdp, expert, learner, traj, limit)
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
    rkl, t = DIVERGENCES["rkl"], _pair(mdp, expert, learner, traj, limit)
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
