"""Exact distributions induced by policies in a :class:`~tabular_fdiv.mdp.FiniteMDP`.

Everything is batched over a leading policy axis: pass ``pi[s, a]`` for one
policy or ``pi[n, s, a]`` for n of them; a batch in gives a batch out.

Definitions (paper, section 3), with trajectories
``tau = (s_0, a_1, s_1, ..., a_T, s_T)``:

* per-time state distribution ``rho_t(s)`` for ``t = 0..T`` (``T + 1`` rows),
  ``rho_t(s') = sum_{s, a} rho_{t-1}(s) pi(a | s) P(s' | s, a)``;
* average state distribution ``rho_pi(s) = (1/T) sum_{t=1..T} rho_{t-1}(s)``
  (the states at which actions are taken, ``s_0 .. s_{T-1}``);
* average state-action distribution ``rho_pi(s, a) = rho_pi(s) pi(a | s)``;
* the trajectory distribution
  ``rho_pi(tau) = rho0(s_0) prod_t pi(a_t | s_{t-1}) P(s_t | s_{t-1}, a_t)``
  by exact enumeration of the positive-probability trajectories.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .errors import FdivError
from .mdp import FiniteMDP
from .policy import as_policy_batch
from .resources import FLOAT, require

__all__ = [
    "DEFAULT_TRAJECTORY_LIMIT",
    "state_per_time",
    "average_state",
    "state_distribution",
    "cost_to_go",
    "state_action_distribution",
    "Trajectories",
    "count_trajectories",
    "enumerate_trajectories",
]

#: Default cap on the number of trajectories :func:`enumerate_trajectories` builds.
DEFAULT_TRAJECTORY_LIMIT = 1_000_000
#: Cap on (policies x trajectories) probability entries held at once (8 bytes each).
MAX_PROBABILITY_ENTRIES = 50_000_000


def _batch(mdp: FiniteMDP, pi: object) -> tuple[np.ndarray, bool]:
    batched = np.ndim(pi) == 3
    return as_policy_batch(pi, mdp.n_states, mdp.n_actions), batched


def _out(x: np.ndarray, batched: bool) -> np.ndarray:
    return x if batched else x[0]


def state_per_time(mdp: FiniteMDP, pi: object) -> np.ndarray:
    """Per-time state distributions ``rho_t[n, t, s]``, shape (n, T + 1, S) (or (T + 1, S)).

    ``rho_t(s') = sum_{s, a} rho_{t-1}(s) pi(a | s) P(s' | s, a)``, one GEMM per step
    over the shared ``P[(s, a), s']``.
    """
    pib, batched = _batch(mdp, pi)
    n, S, A = pib.shape
    require("horizon" if n == 1 else "policies, horizon", float(n) * ((mdp.horizon + 1) * S + 2 * S * A) * FLOAT,
            f"the per-time state distributions of {n} policies over {mdp.horizon + 1} steps and {S} states")
    P_flat = mdp.P.reshape(S * A, S)  # P[(s, a), s']
    rho = np.empty((n, mdp.horizon + 1, S))
    rho[:, 0] = mdp.rho0
    for t in range(1, mdp.horizon + 1):
        joint = (rho[:, t - 1, :, None] * pib).reshape(n, S * A)  # rho_{t-1}[n, s] pi[n, s, a]
        rho[:, t] = joint @ P_flat
    return _out(rho, batched)


def average_state(per_time: np.ndarray) -> np.ndarray:
    """``rho[..., s] = (1/T) sum_{t<T} rho_t[..., t, s]`` from per-time distributions ``[..., T + 1, S]``."""
    return per_time[..., :-1, :].mean(axis=-2)


def state_distribution(mdp: FiniteMDP, pi: object) -> np.ndarray:
    """Average state distribution ``rho[n, s] = (1/T) sum_{t<T} rho_t[n, s]``, shape (n, S) (or (S,))."""
    return average_state(state_per_time(mdp, pi))


def state_action_distribution(mdp: FiniteMDP, pi: object) -> np.ndarray:
    """Average state-action distribution ``rho[n, s, a] = rho[n, s] pi[n, s, a]``, shape (n, S, A) (or (S, A))."""
    pib, batched = _batch(mdp, pi)
    rho = average_state(state_per_time(mdp, pib))
    return _out(np.einsum("ns,nsa->nsa", rho, pib), batched)


def cost_to_go(mdp: FiniteMDP, pi: object, cost: np.ndarray) -> np.ndarray:
    """``Q[n, t, s, a] = cost[n, t, s, a] + sum_s' P(s'|s, a) V_{t+1}(s')`` by backward induction.

    ``V_t(s) = sum_a pi(a|s) Q_t(s, a)``, ``V_T = 0``; ``t = 0..T-1`` indexes the
    T decisions (``Q_t`` is the cost-to-go of the action taken at ``s_t``).

    Args:
        mdp: the MDP.
        pi: ``pi[n, s, a]`` (or ``pi[s, a]``).
        cost: per-step costs broadcastable to ``[n, T, S, A]``.

    Returns:
        ``Q[n, t, s, a]``, shape (n, T, S, A) (or (T, S, A) for one policy).
    """
    pib, batched = _batch(mdp, pi)
    n, S, A = pib.shape
    T = mdp.horizon
    require("horizon" if n == 1 else "policies, horizon", float(n) * (T + 2) * S * A * FLOAT,
            f"the cost-to-go of {n} policies over {T} steps, {S} states and {A} actions")
    cost = np.broadcast_to(np.asarray(cost, dtype=float), (n, T, S, A))
    Q = np.empty((n, T, S, A))
    V = np.zeros((n, S))
    P_flat = mdp.P.reshape(S * A, S)
    for t in range(T - 1, -1, -1):
        Q[:, t] = cost[:, t] + (V @ P_flat.T).reshape(n, S, A)  # sum_s' P[s, a, s'] V[n, s']
        V = np.sum(pib * Q[:, t], axis=-1)
    return _out(Q, batched)


@dataclass(frozen=True)
class Trajectories:
    """Enumerated trajectories over the union of the supports of a policy batch.

    Attributes:
        states: ``states[m, t] = s_t``, shape (m, T + 1).
        actions: ``actions[m, t - 1] = a_t``, shape (m, T).
        prob: ``prob[n, m] = rho_{pi_n}(tau_m)``, shape (n, m); each row sums to one.
    """

    states: np.ndarray
    actions: np.ndarray
    prob: np.ndarray

    def __len__(self) -> int:
        return self.states.shape[0]


def _support_edges(mdp: FiniteMDP, pib: np.ndarray) -> np.ndarray:
    """``edge[s, a, s']``: positive probability under at least one policy of the batch."""
    return (pib.max(axis=0) > 0)[:, :, None] & (mdp.P > 0)


def count_trajectories(mdp: FiniteMDP, pi: object) -> float:
    """Number of paths along edges ``(s, a, s')`` that some policy of the batch takes.

    For one policy this is exactly the number of positive-probability
    trajectories; for a batch it bounds the number positive under at least one
    policy.  Returned as a float so that counts beyond int64 still compare
    (saturating near 1e300 rather than overflowing).
    """
    pib, _ = _batch(mdp, pi)
    E = _support_edges(mdp, pib).sum(axis=1).astype(float)  # E[s, s'] = number of actions
    count = (mdp.rho0 > 0).astype(float)
    cap = 1e300 / max(1.0, float(E.sum()))  # beyond any limit: saturate instead of overflowing to inf (and nan)
    for _ in range(mdp.horizon):
        count = np.minimum(count, cap) @ E
    return float(count.sum())


def enumerate_trajectories(mdp: FiniteMDP, pi: object, *,
                           limit: int = DEFAULT_TRAJECTORY_LIMIT) -> Trajectories:
    """Every trajectory with positive probability under some policy of the batch.

    Args:
        mdp: the MDP.
        pi: ``pi[s, a]`` or ``pi[n, s, a]``.
        limit: refuse (raise) when more than this many trajectories would be built.

    Returns:
        :class:`Trajectories`; ``prob`` has a row per policy (one row for one policy).

    Raises:
        FdivError: the count (of paths along edges that some policy of the
            batch takes, an upper bound on the positive-probability ones)
            exceeds ``limit``, or the probability table would exceed
            :data:`MAX_PROBABILITY_ENTRIES`; the message names the count.
    """
    pib, _ = _batch(mdp, pi)
    n = pib.shape[0]
    count = count_trajectories(mdp, pib)
    if count > limit:
        raise FdivError(f"trajectory limit: {count:.0f} trajectories exceed the limit {limit}")
    if count * n > MAX_PROBABILITY_ENTRIES:
        raise FdivError(f"trajectory limit: {count:.0f} trajectories x {n} policies exceed "
                        f"{MAX_PROBABILITY_ENTRIES} probability entries")
    edge_s, edge_a, edge_t = np.nonzero(_support_edges(mdp, pib))  # sorted by s
    n_edges = np.bincount(edge_s, minlength=mdp.n_states)
    first_edge = np.concatenate(([0], np.cumsum(n_edges)[:-1]))
    edge_w = pib[:, edge_s, edge_a] * mdp.P[edge_s, edge_a, edge_t]  # (n, edges)

    states = np.flatnonzero(mdp.rho0 > 0)[:, None]
    actions = np.zeros((states.shape[0], 0), dtype=int)
    prob = np.broadcast_to(mdp.rho0[states[:, 0]], (n, states.shape[0])).copy()
    for _ in range(mdp.horizon):
        last = states[:, -1]
        k = n_edges[last]
        parent = np.repeat(np.arange(states.shape[0]), k)
        offset = np.arange(parent.size) - np.repeat(np.cumsum(k) - k, k)
        e = first_edge[last][parent] + offset
        states = np.column_stack((states[parent], edge_t[e]))
        actions = np.column_stack((actions[parent], edge_a[e]))
        prob = prob[:, parent] * edge_w[:, e]
        # Edges from different policies can chain into paths no policy takes.
        keep = prob.max(axis=0) > 0
        states, actions, prob = states[keep], actions[keep], prob[:, keep]
    return Trajectories(states, actions, prob)
