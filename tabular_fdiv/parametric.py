"""The appendix's continuously parameterised policies and exact gradients of every objective.

Cosine-softmax classes ("Experimental Details"):

* bandit: one angle ``theta``, ``V = [cos(-theta - pi/4), cos(theta), cos(-theta + pi/4)]``,
  probabilities ``softmax(A (V + 1))`` with ``A = 2.5``.  The paper does not say
  which entry of V belongs to which action; ``mapping`` gives the action of
  each entry: ``"abc"`` (literal: V[0] -> a, V[1] -> b, V[2] -> c; b lies between
  a and c on the circle) or ``"acb"`` (c, the interpolating action, between the
  two expert modes a and b);
* gridworld: one angle per state, ``V_i = [cos(0 - theta_i), cos(pi/2 - theta_i),
  cos(pi - theta_i), cos(-pi/2 - theta_i)]`` for up, right, down, left.

The chosen distribution is then executed under the environment's control noise
(the same model as the expert's and the H1 classes'); states with a single
option (the terminal, obstacles) keep it.

Exact gradients without autodiff: an objective ``J(theta)`` of the policy is
differentiated by the policy-gradient theorem with exact occupancies and exact
``Q_t`` from backward induction, ``dJ = sum_t sum_s rho_t(s) sum_a dpi(a|s) Q_t(s, a)``
(plus the direct dependence of the cost on pi where there is one), and
``dpi`` by the chain rule through softmax and the cosines.  Every gradient is
checked against central finite differences in the tests.
"""

from __future__ import annotations

from dataclasses import dataclass
import math

import numpy as np
from scipy.special import softmax

from .divergences import DIVERGENCES, Divergence, get_divergence
from .envs import GRID_ACTIONS, ImitationProblem
from .errors import FdivError
from .occupancy import _state_per_time
from .policy import ProductClass, get_noise

__all__ = ["CosineSoftmax", "bandit_family", "gridworld_family", "family_for", "objective", "gradient",
           "OBJECTIVE_LEVELS", "collapse"]

#: Levels of the objectives with exact gradients.
OBJECTIVE_LEVELS = ("state_action", "trajectory")


@dataclass(frozen=True)
class CosineSoftmax:
    """A cosine-softmax family: ``pi_theta(a | s) = noise(softmax(A (cos(offsets[s, a] - theta_s) + 1)))``.

    ``theta`` has one entry per *free* state; fixed states keep ``fixed[s]``.

    Attributes:
        offsets: ``offsets[s, a]``: the angle at which action a's score peaks.
        free: the states with an angle, shape (k,).
        fixed: ``fixed[s, a]`` for the other states.
        sharpness: the paper's A (2.5).
        noise, eps: the control noise applied to the chosen distribution.
    """

    offsets: np.ndarray
    free: np.ndarray
    fixed: np.ndarray
    sharpness: float = 2.5
    noise: str = "uniform"
    eps: float = 0.0

    @property
    def dim(self) -> int:
        """Number of parameters."""
        return int(self.free.size)

    def _check(self, theta: np.ndarray) -> np.ndarray:
        th = np.asarray(theta, dtype=float)
        if th.shape[-1:] != (self.dim,) or not np.all(np.isfinite(th)):
            raise FdivError(f"theta: expected {self.dim} finite angles (last axis), got shape {th.shape}")
        return th

    def chosen(self, theta: np.ndarray) -> np.ndarray:
        """``sigma[..., k, a]``: the softmax distributions at the free states."""
        th = self._check(theta)
        V = np.cos(self.offsets[self.free] - th[..., :, None])
        return softmax(self.sharpness * (V + 1.0), axis=-1)

    def policy(self, theta: np.ndarray) -> np.ndarray:
        """The executed policy ``pi[..., s, a]`` for ``theta[..., k]``."""
        th = self._check(theta)
        sig = self.chosen(th)
        pi = np.broadcast_to(self.fixed, th.shape[:-1] + self.fixed.shape).copy()
        pi[..., self.free, :] = get_noise(self.noise)(sig, self.eps)
        return pi

    def policy_jacobian(self, theta: np.ndarray) -> np.ndarray:
        """``dpi[..., k, a] = d pi(a | free[k]) / d theta_k`` (each angle moves only its own state)."""
        th = self._check(theta)
        sig = self.chosen(th)
        dV = np.sin(self.offsets[self.free] - th[..., :, None])  # d cos(o - theta)/d theta
        g = self.sharpness * dV
        dsig = sig * (g - np.sum(sig * g, axis=-1, keepdims=True))
        A = sig.shape[-1]
        # the noise models are affine in the chosen distribution: apply their linear part
        lin = get_noise(self.noise)(np.eye(A), self.eps) - get_noise(self.noise)(np.zeros((A, A)), self.eps)
        return dsig @ lin


def bandit_family(problem: ImitationProblem, *, mapping: str = "abc", sharpness: float = 2.5) -> CosineSoftmax:
    """The bandit's one-angle family; ``mapping`` names the action of V[0], V[1], V[2]."""
    if sorted(mapping) != ["a", "b", "c"]:
        raise FdivError(f"mapping: must be a permutation of 'abc', got {mapping!r}")
    base = np.array([-math.pi / 4, 0.0, math.pi / 4])  # cos(-theta - pi/4) = cos(theta - (-pi/4)), ...
    offsets = np.empty(3)
    for entry, action in enumerate(mapping):
        offsets["abc".index(action)] = base[entry]
    s = problem.settings
    return CosineSoftmax(offsets[None], np.array([0]), np.zeros((1, 3)), sharpness, s.get("noise", "uniform"),
                         float(s.get("eps", 0.0)))


def gridworld_family(problem: ImitationProblem, *, sharpness: float = 2.5) -> CosineSoftmax:
    """The gridworld's one-angle-per-state family (terminal and obstacles fixed)."""
    pc = problem.policy_class
    if not isinstance(pc, ProductClass):
        raise FdivError("policy class: the gridworld family needs the gridworld's product class")
    S = problem.mdp.n_states
    angles = np.array([0.0, math.pi / 2, math.pi, -math.pi / 2])  # up, right, down, left
    offsets = np.broadcast_to(angles, (S, 4)).copy()
    free = np.array([s for s in range(S) if pc.sizes[s] == len(GRID_ACTIONS)])
    fixed = np.stack([o[0] for o in pc.options])
    s = problem.settings
    return CosineSoftmax(offsets, free, fixed, sharpness, s.get("noise", "uniform"), float(s.get("eps1", 0.0)))


def family_for(problem: ImitationProblem, **kwargs: object) -> CosineSoftmax:
    """The paper's family for the bandit or the gridworld."""
    env = problem.settings.get("env")
    if env == "bandit":
        return bandit_family(problem, **kwargs)  # type: ignore[arg-type]
    if env == "gridworld":
        return gridworld_family(problem, **{k: v for k, v in kwargs.items() if k != "mapping"})  # type: ignore[arg-type]
    raise FdivError(f"env: no parameterised family for {env!r}")


# ------------------------------------------------------------- objectives
def _sa(problem: ImitationProblem, pi: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(rho_t[n, t, s] for t < T, q[n, s, a] the average state-action distribution)."""
    rho_t = _state_per_time(problem.mdp, pi)[:, :-1]
    return rho_t, np.einsum("ns,nsa->nsa", rho_t.mean(axis=1), pi)


def objective(problem: ImitationProblem, family: CosineSoftmax, theta: np.ndarray, div: str | Divergence, *,
              level: str = "state_action") -> np.ndarray:
    """``J(theta) = D_f(expert, pi_theta)`` at the state-action level (or trajectory kl / rkl), shape (...)."""
    d = get_divergence(div)
    th = np.asarray(theta, dtype=float)
    batch = th.reshape(-1, family.dim)
    pi = family.policy(batch)
    if level == "state_action":
        _, q = _sa(problem, pi)
        _, p = _sa(problem, problem.expert[None])
        out = d(p, q, axis=(-2, -1))
    elif level == "trajectory":
        from .trajectory import dp_divergence

        out = dp_divergence(problem.mdp, problem.expert, pi, d)
    else:
        raise FdivError(f"level: unknown level {level!r} (known: {', '.join(OBJECTIVE_LEVELS)})")
    return np.asarray(out).reshape(th.shape[:-1])


def _q_values(problem: ImitationProblem, pi: np.ndarray, cost: np.ndarray) -> np.ndarray:
    """``Q[n, t, s, a] = cost[n, t, s, a] + sum_s' P(s'|s,a) V_{t+1}(s')`` by backward induction."""
    n, S, A = pi.shape
    T = problem.mdp.horizon
    Q = np.empty((n, T, S, A))
    V = np.zeros((n, S))
    for t in range(T - 1, -1, -1):
        Q[:, t] = cost[:, t] + np.einsum("sat,nt->nsa", problem.mdp.P, V)
        V = np.sum(pi * Q[:, t], axis=-1)
    return Q


def gradient(problem: ImitationProblem, family: CosineSoftmax, theta: np.ndarray, div: str | Divergence, *,
             level: str = "state_action") -> np.ndarray:
    """Exact ``dJ/dtheta`` of :func:`objective`, same shape as ``theta``.

    State-action level: ``dD/dq(s, a) = f(u) - u f'(u)`` (``u = p/q``) is a fixed
    cost ``c``; ``d sum q c = (1/T) sum_t sum_s rho_t(s) sum_a dpi(a|s) Q_t(s, a)``
    with ``Q_t`` the cost-to-go of ``c``.  Trajectory rkl: the cost
    ``log(pi / pi*)``, whose own derivative averages to zero under pi.
    Trajectory kl: ``-T sum_s rho*(s) sum_a pi*(a|s) dlog pi(a|s)``.

    Raises:
        FdivError: where the objective is infinite (no gradient).
    """
    d = get_divergence(div)
    th = np.asarray(theta, dtype=float)
    batch = th.reshape(-1, family.dim)
    pi = family.policy(batch)
    dpi = family.policy_jacobian(batch)  # (n, k, A)
    n, S, A = pi.shape
    T = problem.mdp.horizon
    free = family.free
    if level == "state_action":
        rho_t, q = _sa(problem, pi)
        _, p = _sa(problem, problem.expert[None])
        p = np.broadcast_to(p, q.shape)
        if not np.all(np.isfinite(d(p, q, axis=(-2, -1)))):
            raise FdivError(f"gradient: {d.key} is infinite at this theta")
        u = np.ones_like(q)
        np.divide(p, q, out=u, where=(q > 0) & (p > 0))
        with np.errstate(divide="ignore", invalid="ignore"):
            c = np.where((q > 0) & (p > 0), d.f(u) - u * d.f_prime(u), np.where(q > 0, d.f_at_zero, 0.0))
        c = np.where(np.isfinite(c), c, 0.0)
        Q = _q_values(problem, pi, np.broadcast_to(c[:, None], (n, T, S, A)))
        g = np.einsum("ntk,ntka,nka->nk", rho_t[:, :, free], Q[:, :, free], dpi) / T
    elif level == "trajectory" and d.name == "rkl":
        exp = np.broadcast_to(problem.expert, pi.shape)
        if np.any((pi > 0) & (exp == 0)):
            raise FdivError("gradient: trajectory rkl is infinite at this theta")
        with np.errstate(divide="ignore"):
            cost = np.where(pi > 0, np.log(np.where(pi > 0, pi, 1.0)) - np.log(np.where(exp > 0, exp, 1.0)), 0.0)
        rho_t = _state_per_time(problem.mdp, pi)[:, :-1]
        Q = _q_values(problem, pi, np.broadcast_to(cost[:, None], (n, T, S, A)))
        g = np.einsum("ntk,ntka,nka->nk", rho_t[:, :, free], Q[:, :, free], dpi)
    elif level == "trajectory" and d.name == "kl":
        rho_star = _state_per_time(problem.mdp, problem.expert[None])[0, :-1].mean(axis=0)
        star = problem.expert[free]
        g = -T * np.einsum("k,ka,nka->nk", rho_star[free], np.where(star > 0, star, 0.0),
                           np.where(star[None] > 0, dpi / pi[:, free], 0.0))
    else:
        raise FdivError(f"gradient: exact gradients for levels {', '.join(OBJECTIVE_LEVELS)} "
                        "(trajectory: kl and rkl only)")
    return g.reshape(th.shape)


# -------------------------------------------------------------- collapse
def collapse(problem: ImitationProblem, pi: np.ndarray) -> tuple[bool, str | None, float]:
    """Whether a policy collapses onto one expert mode: ``(collapsed, mode, share)``.

    Bandit: the mass of the most likely expert mode (a or b) over all mass;
    gridworld: the average state mass of the busier side column over the mass on
    the two side columns and the centre column (start and terminal excluded).
    Collapsed when the share exceeds 1/2: one mode outweighs the other mode and
    the interpolation together.
    """
    pi = np.asarray(pi, dtype=float)
    env = problem.settings.get("env")
    if env == "bandit":
        a, b, c = pi[0]
        share = max(a, b) / (a + b + c)
        return bool(share > 0.5), ("a" if a >= b else "b"), float(share)
    if env == "gridworld":
        rows, cols = problem.grid_shape
        rho = _state_per_time(problem.mdp, pi[None])[0, :-1].mean(axis=0).reshape(rows, cols)
        s_r, s_c = problem.settings["start"]
        t_r, t_c = problem.settings["terminal"]
        mask = np.ones((rows, cols), dtype=bool)
        mask[s_r, s_c] = mask[t_r, t_c] = False
        mid = s_c
        left = float((rho * mask)[:, :mid].sum())
        right = float((rho * mask)[:, mid + 1:].sum())
        centre = float((rho * mask)[:, mid].sum())
        total = left + right + centre
        share = max(left, right) / total if total > 0 else 0.0
        return bool(share > 0.5), ("left" if left >= right else "right"), float(share)
    raise FdivError(f"env: collapse is defined for the bandit and the gridworld, got {env!r}")


def divergence_values(problem: ImitationProblem, pi: np.ndarray, keys: tuple[str, ...] = ("rkl", "js", "kl")) -> dict[str, float]:
    """Exact state-action divergences of one policy, for learning curves."""
    _, q = _sa(problem, pi[None])
    _, p = _sa(problem, problem.expert[None])
    return {k: float(DIVERGENCES[k](p[0], q[0], axis=None)) for k in keys}
