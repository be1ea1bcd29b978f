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

Problems without a paper-specific family (JSON files, gymnasium) get the
per-state softmax family :class:`Softmax`, ``pi(a|s) = noise(softmax(theta[s, :]))``,
one logit per free state and action.  Both families share one interface:
``theta[..., dim]`` with ``dim = k * per_state`` for the ``k`` free states,
``policy(theta) -> pi[..., s, a]`` and ``policy_jacobian(theta) -> dpi[..., k, j, a]``
(``d pi(a | free[k]) / d theta[k, j]``: a parameter moves only its own state).

Exact gradients without autodiff: an objective ``J(theta)`` of the policy is
differentiated by the policy-gradient theorem with exact occupancies and exact
``Q_t`` from backward induction, ``dJ = sum_t sum_s rho_t(s) sum_a dpi(a|s) Q_t(s, a)``
(plus the direct dependence of the cost on pi where there is one), and
``dpi`` by the chain rule through softmax and the cosines.  Every gradient is
checked against central finite differences in the tests.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any, Protocol

import numpy as np

from .divergences import DIVERGENCES, ChainRule, Divergence, get_divergence
from .divergences.backends import softmax  # scipy.special, imported on first call
from .errors import FdivError
from .mdp import FiniteMDP
from .occupancy import average_state, cost_to_go, state_distribution, state_per_time
from .policy import PolicySet, ProductClass, get_noise

__all__ = ["PolicyFamily", "CosineSoftmax", "check_cosine_fields", "SHARPNESS_MAX",
           "Softmax", "bandit_family", "gridworld_family", "softmax_family",
           "objective", "gradient", "policy_gradient", "OBJECTIVE_LEVELS", "divergence_values"]

#: Levels of the objectives with exact gradients.
OBJECTIVE_LEVELS = ("state_action", "trajectory")


class PolicyFamily(Protocol):
    """A parameterised policy class with per-state parameters (see the module docstring)."""

    free: np.ndarray
    per_state: int

    @property
    def dim(self) -> int: ...
    def policy(self, theta: np.ndarray) -> np.ndarray: ...
    def policy_jacobian(self, theta: np.ndarray) -> np.ndarray: ...
    def reference(self, expert: np.ndarray) -> np.ndarray: ...
    def slice(self, x: np.ndarray, reference: np.ndarray, k: int) -> np.ndarray: ...


def _noise_linear(noise: str, eps: float, A: int) -> np.ndarray:
    """The linear part ``L[j, a]`` of an (affine) control-noise model: ``d executed / d chosen``."""
    model = get_noise(noise)
    return model(np.eye(A), eps) - model(np.zeros((A, A)), eps)


def _check_theta(theta: np.ndarray, dim: int) -> np.ndarray:
    th = np.asarray(theta, dtype=float)
    if th.shape[-1:] != (dim,) or not np.all(np.isfinite(th)):
        raise FdivError(f"theta: expected {dim} finite parameters (last axis), got shape {th.shape}")
    return th


def _execute(fixed: np.ndarray, free: np.ndarray, sig: np.ndarray, noise: str, eps: float) -> np.ndarray:
    pi = np.broadcast_to(fixed, sig.shape[:-2] + fixed.shape).copy()
    pi[..., free, :] = get_noise(noise)(sig, eps)
    return pi


#: The domain of a cosine-softmax family's ``sharpness`` A: positive (A = 0 makes every angle give the
#: uniform policy, a negative A points each angle away from its action) and at most this, so that
#: ``A (V + 1)`` and its derivatives stay far inside float range.
SHARPNESS_MAX = 1e6


def check_cosine_fields(offsets: Any, free: Any, fixed: Any, sharpness: Any, noise: Any, eps: Any,
                        field: str = "family") -> None:
    """Raise unless the fields of a cosine-softmax family are in their domains: ``offsets[s, a]`` finite,
    ``free`` distinct state indices (at least one), ``fixed[s, a]`` of the offsets' shape, ``sharpness`` in
    ``(0, SHARPNESS_MAX]``, ``noise`` a known model, ``eps`` in [0, 1]; messages name ``field.NAME``."""
    from .inputs import choice, distinct, fail, index, number, probability

    off, fx, fr = np.asarray(offsets), np.asarray(fixed), np.asarray(free)
    if off.ndim != 2 or off.dtype.kind not in "fiu" or not np.all(np.isfinite(off)):
        raise fail(f"{field}.offsets", "must be a finite [S][A] array", got=f"shape {off.shape}")
    S = off.shape[0]
    if fr.ndim != 1 or fr.size == 0 or fr.dtype.kind not in "iu":
        raise fail(f"{field}.free", "must list at least one state index", got=f"shape {fr.shape}")
    for s in fr.tolist():
        index(f"{field}.free", s, S)
    distinct(f"{field}.free", fr.tolist())
    if fx.shape != off.shape:
        raise fail(f"{field}.fixed", f"must have the offsets' shape {off.shape}", got=f"shape {fx.shape}")
    number(f"{field}.sharpness", sharpness, lo=0.0, hi=SHARPNESS_MAX, lo_open=True)
    choice(f"{field}.noise", noise, tuple(_noise_names()), case_sensitive=True)
    probability(f"{field}.eps", eps)


def _noise_names() -> tuple[str, ...]:
    from .noise import NOISE_MODELS

    return tuple(NOISE_MODELS)


@dataclass(frozen=True)
class CosineSoftmax:
    """A cosine-softmax family: ``pi_theta(a | s) = noise(softmax(A (cos(offsets[s, a] - theta_s) + 1)))``.

    ``theta`` has one angle per *free* state; fixed states keep ``fixed[s]``.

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
    per_state = 1

    def __post_init__(self) -> None:
        """Each field in its domain (:func:`check_cosine_fields`): a record built by hand meets the file's rules."""
        check_cosine_fields(self.offsets, self.free, self.fixed, self.sharpness, self.noise, self.eps)

    @property
    def dim(self) -> int:
        """Number of parameters (one angle per free state)."""
        return int(self.free.size)

    def chosen(self, theta: np.ndarray) -> np.ndarray:
        """``sigma[..., k, a]``: the softmax distributions at the free states."""
        th = _check_theta(theta, self.dim)
        V = np.cos(self.offsets[self.free] - th[..., :, None])
        return softmax(self.sharpness * (V + 1.0), axis=-1)

    def policy(self, theta: np.ndarray) -> np.ndarray:
        """The executed policy ``pi[..., s, a]`` for ``theta[..., k]``."""
        return _execute(self.fixed, self.free, self.chosen(theta), self.noise, self.eps)

    def policy_jacobian(self, theta: np.ndarray) -> np.ndarray:
        """``dpi[..., k, 1, a] = d pi(a | free[k]) / d theta_k`` (each angle moves only its own state)."""
        th = _check_theta(theta, self.dim)
        sig = self.chosen(th)
        g = self.sharpness * np.sin(self.offsets[self.free] - th[..., :, None])  # d A cos(o - theta)/d theta
        dsig = sig * (g - np.sum(sig * g, axis=-1, keepdims=True))
        return (dsig @ _noise_linear(self.noise, self.eps, sig.shape[-1]))[..., None, :]

    def reference(self, expert: np.ndarray) -> np.ndarray:
        """Angles pointing at the expert's most likely action at each free state, ``theta[k]``."""
        return self.offsets[self.free, np.argmax(expert[self.free], axis=1)]

    def slice(self, x: np.ndarray, reference: np.ndarray, k: int) -> np.ndarray:
        """``theta[K, dim]``: ``reference`` with free state ``k``'s angle set to each ``x``."""
        grid = np.broadcast_to(reference, (np.size(x), self.dim)).copy()
        grid[:, k] = x
        return grid


@dataclass(frozen=True)
class Softmax:
    """The per-state softmax family ``pi(a|s) = noise(softmax(theta[s, :]))`` at the free states.

    ``theta[..., k * A]`` holds the logits ``theta[k, a]`` of the free states
    (row-major); fixed states keep ``fixed[s]``.

    Attributes:
        free: the states with logits, shape (k,).
        fixed: ``fixed[s, a]`` for the other states.
        noise, eps: the control noise applied to the chosen distribution.
        sharpness: the logit amplitude of :meth:`reference` and :meth:`slice`.
    """

    free: np.ndarray
    fixed: np.ndarray
    noise: str = "uniform"
    eps: float = 0.0
    sharpness: float = 2.5

    @property
    def per_state(self) -> int:
        """Parameters per free state: one logit per action."""
        return int(self.fixed.shape[1])

    @property
    def dim(self) -> int:
        """Number of parameters, ``k * A``."""
        return int(self.free.size) * self.per_state

    def chosen(self, theta: np.ndarray) -> np.ndarray:
        """``sigma[..., k, a] = softmax(theta[..., k, :])``."""
        th = _check_theta(theta, self.dim)
        return softmax(th.reshape(th.shape[:-1] + (self.free.size, self.per_state)), axis=-1)

    def policy(self, theta: np.ndarray) -> np.ndarray:
        """The executed policy ``pi[..., s, a]``."""
        return _execute(self.fixed, self.free, self.chosen(theta), self.noise, self.eps)

    def policy_jacobian(self, theta: np.ndarray) -> np.ndarray:
        """``dpi[..., k, j, a] = d pi(a | free[k]) / d theta[k, j] = (sigma_a (delta_ja - sigma_j)) L``."""
        sig = self.chosen(theta)
        A = sig.shape[-1]
        dsig = sig[..., None, :] * (np.eye(A) - sig[..., :, None])
        return dsig @ _noise_linear(self.noise, self.eps, A)

    def _wheel(self, angle: np.ndarray) -> np.ndarray:
        """Logits ``sharpness * cos(angle - 2 pi a / A)``: a cosine wheel over the actions, ``[..., A]``."""
        A = self.per_state
        return self.sharpness * np.cos(np.asarray(angle, dtype=float)[..., None] - 2 * math.pi * np.arange(A) / A)

    def reference(self, expert: np.ndarray) -> np.ndarray:
        """Logits pointing at the expert's most likely action at each free state (a wheel at its angle)."""
        a = np.argmax(expert[self.free], axis=1)
        return self._wheel(2 * math.pi * a / self.per_state).reshape(-1)

    def slice(self, x: np.ndarray, reference: np.ndarray, k: int) -> np.ndarray:
        """``theta[K, dim]``: ``reference`` with free state ``k``'s logits a wheel at each angle ``x``."""
        grid = np.broadcast_to(reference, (np.size(x), self.dim)).copy().reshape(np.size(x), -1, self.per_state)
        grid[:, k] = self._wheel(np.asarray(x, dtype=float).reshape(-1))
        return grid.reshape(np.size(x), self.dim)


def bandit_family(mapping: str = "abc", *, noise: str = "uniform", eps: float = 0.0,
                  sharpness: float = 2.5) -> CosineSoftmax:
    """The bandit's one-angle family; ``mapping`` names the action of V[0], V[1], V[2]."""
    if not isinstance(mapping, str) or sorted(mapping) != ["a", "b", "c"]:
        raise FdivError(f"mapping: must be a permutation of 'abc', got {mapping!r}")
    base = np.array([-math.pi / 4, 0.0, math.pi / 4])  # cos(-theta - pi/4) = cos(theta - (-pi/4)), ...
    offsets = np.empty(3)
    for entry, action in enumerate(mapping):
        offsets["abc".index(action)] = base[entry]
    return CosineSoftmax(offsets[None], np.array([0]), np.zeros((1, 3)), sharpness, noise, float(eps))


def _free_and_fixed(pc: ProductClass | PolicySet, S: int, A: int) -> tuple[np.ndarray, np.ndarray]:
    """The states with a choice, and the single option of the others (uniform placeholders at free states)."""
    if isinstance(pc, PolicySet):
        return np.arange(S), np.full((S, A), 1.0 / A)
    free = np.array([s for s in range(S) if pc.sizes[s] > 1], dtype=int)
    fixed = np.stack([o[0] if o.shape[0] == 1 else np.full(A, 1.0 / A) for o in pc.options])
    return free, fixed


def gridworld_family(mdp: FiniteMDP, policy_class: ProductClass, noise: str, eps: float, *,
                     sharpness: float = 2.5) -> CosineSoftmax:
    """The gridworld's one-angle-per-state family (single-option states fixed)."""
    S = mdp.n_states
    angles = np.array([0.0, math.pi / 2, math.pi, -math.pi / 2])  # up, right, down, left
    free, fixed = _free_and_fixed(policy_class, S, 4)
    return CosineSoftmax(np.broadcast_to(angles, (S, 4)).copy(), free, fixed, sharpness, noise, float(eps))


def softmax_family(problem: Any) -> Softmax:
    """The per-state softmax family of a problem: its class's free states, under the class's noise."""
    S, A = problem.mdp.n_states, problem.mdp.n_actions
    free, fixed = _free_and_fixed(problem.policy_class, S, A)
    spec = problem.class_spec
    noise, eps = ("none", 0.0) if spec is None else (spec.noise, spec.eps)
    if free.size == 0:
        raise FdivError("family: the problem's class has no state with a choice")
    return Softmax(free, fixed, noise, eps)


def policy_gradient(rho_t: np.ndarray, Q: np.ndarray, dpi: np.ndarray, free: np.ndarray) -> np.ndarray:
    """The policy-gradient contraction ``g[n, k * J] = sum_t sum_k rho_t(s_k) sum_a dpi[k, j, a] Q_t(s_k, a)``.

    Args:
        rho_t: per-time state distributions of the decisions, ``rho_t[n, t, s]`` (t < T).
        Q: the cost-to-go ``Q[n, t, s, a]``.
        dpi: the family's ``dpi[n, k, j, a]``.
        free: the family's free states ``[k]``.
    """
    g = np.einsum("ntk,ntka,nkja->nkj", rho_t[:, :, free], Q[:, :, free], dpi)
    return g.reshape(g.shape[0], -1)


# ------------------------------------------------------------- objectives
def _sa(mdp: FiniteMDP, pi: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(rho_t[n, t, s] for t < T, q[n, s, a] the average state-action distribution)."""
    per_time = state_per_time(mdp, pi)
    return per_time[:, :-1], np.einsum("ns,nsa->nsa", average_state(per_time), pi)


def objective(problem: Any, family: PolicyFamily, theta: np.ndarray, div: str | Divergence, *,
              level: str = "state_action") -> np.ndarray:
    """``J(theta) = D_f(expert, pi_theta)`` at the state-action level (or trajectory kl / rkl), shape (...)."""
    d = get_divergence(div)
    th = np.asarray(theta, dtype=float)
    batch = th.reshape(-1, family.dim)
    pi = family.policy(batch)
    if level == "state_action":
        _, q = _sa(problem.mdp, pi)
        _, p = _sa(problem.mdp, problem.expert[None])
        out = d(p, q, axis=(-2, -1))
    elif level == "trajectory":
        from .trajectory import dp_divergence

        out = dp_divergence(problem.mdp, problem.expert, pi, d)
    else:
        raise FdivError(f"level: unknown level {level!r} (known: {', '.join(OBJECTIVE_LEVELS)})")
    return np.asarray(out).reshape(th.shape[:-1])


def gradient(problem: Any, family: PolicyFamily, theta: np.ndarray, div: str | Divergence, *,
             level: str = "state_action") -> np.ndarray:
    """Exact ``dJ/dtheta`` of :func:`objective`, same shape as ``theta``.

    State-action level: ``dD/dq(s, a) = f(u) - u f'(u)`` (``u = p/q``) is a fixed
    cost ``c``; ``d sum q c = (1/T) sum_t sum_s rho_t(s) sum_a dpi(a|s) Q_t(s, a)``
    with ``Q_t`` the cost-to-go of ``c``.  Trajectory level: for a record whose
    trajectory recursion is the chain rule (:class:`~tabular_fdiv.divergences.ChainRule`:
    kl, rkl, jeffreys), its weights times the two one-sided gradients: rkl's
    from the cost ``log(pi / pi*)``, whose own derivative averages to zero
    under pi; kl's ``-T sum_s rho*(s) sum_a pi*(a|s) dlog pi(a|s)``.

    Raises:
        FdivError: where the objective is infinite (no gradient), or a level or
            record without an exact gradient.
    """
    d = get_divergence(div)
    th = np.asarray(theta, dtype=float)
    batch = th.reshape(-1, family.dim)
    pi = family.policy(batch)
    dpi = family.policy_jacobian(batch)  # (n, k, J, A)
    chain = d.trajectory if isinstance(d.trajectory, ChainRule) else None
    if level == "state_action":
        g = _state_action_gradient(problem, family, d, pi, dpi)
    elif level == "trajectory" and chain is not None:
        parts = ((chain.reverse, _rkl_gradient), (chain.forward, _kl_gradient))
        terms = [w * part(problem, family, pi, dpi) for w, part in parts if w]  # 1.0 * x is exact
        g = sum(terms[1:], terms[0])
    else:
        raise FdivError(f"gradient: exact gradients for levels {', '.join(OBJECTIVE_LEVELS)} "
                        "(trajectory: records with a chain-rule recursion, kl, rkl and jeffreys)")
    return g.reshape(th.shape)


def _state_action_gradient(problem: Any, family: PolicyFamily, d: Divergence, pi: np.ndarray,
                           dpi: np.ndarray) -> np.ndarray:
    """The state-action level's gradient: the cost ``f(u) - u f'(u)`` through the policy-gradient theorem."""
    mdp = problem.mdp
    rho_t, q = _sa(mdp, pi)
    _, p = _sa(mdp, problem.expert[None])
    p = np.broadcast_to(p, q.shape)
    if not np.all(np.isfinite(d(p, q, axis=(-2, -1)))):
        raise FdivError(f"gradient: {d.key} is infinite at this theta")
    u = np.ones_like(q)
    np.divide(p, q, out=u, where=(q > 0) & (p > 0))
    with np.errstate(divide="ignore", invalid="ignore"):
        c = np.where((q > 0) & (p > 0), d.f(u) - u * d.f_prime(u), np.where(q > 0, d.f_at_zero, 0.0))
    c = np.where(np.isfinite(c), c, 0.0)
    Q = cost_to_go(mdp, pi, c[:, None])
    return policy_gradient(rho_t, Q, dpi, family.free) / mdp.horizon


def _rkl_gradient(problem: Any, family: PolicyFamily, pi: np.ndarray, dpi: np.ndarray) -> np.ndarray:
    """Trajectory rkl's gradient: the cost ``log(pi / pi*)`` (its own derivative averages to zero under pi)."""
    mdp = problem.mdp
    exp = np.broadcast_to(problem.expert, pi.shape)
    if np.any((pi > 0) & (exp == 0)):
        raise FdivError("gradient: trajectory rkl is infinite at this theta")
    with np.errstate(divide="ignore"):
        cost = np.where(pi > 0, np.log(np.where(pi > 0, pi, 1.0)) - np.log(np.where(exp > 0, exp, 1.0)), 0.0)
    rho_t = state_per_time(mdp, pi)[:, :-1]
    Q = cost_to_go(mdp, pi, cost[:, None])
    return policy_gradient(rho_t, Q, dpi, family.free)


def _kl_gradient(problem: Any, family: PolicyFamily, pi: np.ndarray, dpi: np.ndarray) -> np.ndarray:
    """Trajectory kl's gradient: ``-T sum_s rho*(s) sum_a pi*(a|s) dlog pi(a|s)``."""
    free = family.free
    rho_star = state_distribution(problem.mdp, problem.expert)
    star = problem.expert[free]
    score = np.where(star[None, :, None, :] > 0, dpi / pi[:, free, None, :], 0.0)  # (n, k, J, A)
    g = np.einsum("k,ka,nkja->nkj", rho_star[free], np.where(star > 0, star, 0.0), score)
    return -problem.mdp.horizon * g.reshape(pi.shape[0], -1)


def divergence_values(problem: Any, pi: np.ndarray, keys: tuple[str, ...] = ("rkl", "js", "kl")) -> dict[str, float]:
    """Exact state-action divergences of one policy, for learning curves."""
    _, q = _sa(problem.mdp, pi[None])
    _, p = _sa(problem.mdp, problem.expert[None])
    return {k: float(DIVERGENCES[k](p[0], q[0], axis=None)) for k in keys}
