"""Exact distributions: invariants, enumeration against dynamic programming, batching."""

import numpy as np
import pytest
from hypothesis import given

from tabular_fdiv import FdivError, FiniteMDP, enumerate_trajectories, random_mdp, random_policies
from tabular_fdiv.occupancy import (
    count_trajectories,
    state_action_distribution,
    state_distribution,
    state_per_time,
)
from tabular_fdiv.testing import mdp_with_policies


@given(mdp_with_policies(n=3))
def test_every_distribution_sums_to_one(case):
    mdp, pi = case
    assert np.allclose(state_per_time(mdp, pi).sum(axis=-1), 1.0, atol=1e-12, rtol=0)
    assert np.allclose(state_distribution(mdp, pi).sum(axis=-1), 1.0, atol=1e-12, rtol=0)
    assert np.allclose(state_action_distribution(mdp, pi).sum(axis=(-2, -1)), 1.0, atol=1e-12, rtol=0)
    traj = enumerate_trajectories(mdp, pi)
    assert np.allclose(traj.prob.sum(axis=1), 1.0, atol=1e-12, rtol=0)
    assert traj.states.shape == (len(traj), mdp.horizon + 1)
    assert traj.actions.shape == (len(traj), mdp.horizon)


@given(mdp_with_policies(n=2))
def test_state_action_from_trajectories_equals_dp(case):
    """Tally of (s_{t-1}, a_t) over enumerated trajectories / T equals rho(s) pi(a|s)."""
    mdp, pi = case
    traj = enumerate_trajectories(mdp, pi)
    S, A, T = mdp.n_states, mdp.n_actions, mdp.horizon
    tally = np.zeros((pi.shape[0], S, A))
    tally_t = np.zeros((pi.shape[0], T + 1, S))
    for t in range(T):
        np.add.at(tally, (slice(None), traj.states[:, t], traj.actions[:, t]), traj.prob)
    for t in range(T + 1):
        np.add.at(tally_t, (slice(None), t, traj.states[:, t]), traj.prob)
    assert np.allclose(tally / T, state_action_distribution(mdp, pi), atol=1e-12, rtol=0)
    assert np.allclose(tally_t, state_per_time(mdp, pi), atol=1e-12, rtol=0)


@given(mdp_with_policies(n=1))
def test_trajectories_are_exactly_the_positive_ones(case):
    """Brute force over all (S A)^T S^... sequences: the same set, the same probabilities."""
    mdp, pi = case
    traj = enumerate_trajectories(mdp, pi[0])
    assert (traj.prob > 0).all()
    assert len(traj) == count_trajectories(mdp, pi[0])
    S, A, T = mdp.n_states, mdp.n_actions, mdp.horizon
    import itertools
    found = {}
    for s0 in range(S):
        for steps in itertools.product(range(A), range(S), repeat=T):
            prob, s = mdp.rho0[s0], s0
            for k in range(T):
                a, s2 = steps[2 * k], steps[2 * k + 1]
                prob *= pi[0, s, a] * mdp.P[s, a, s2]
                s = s2
            if prob > 0:
                found[(s0,) + steps] = prob
    ours = {}
    for st, ac, pr in zip(traj.states, traj.actions, traj.prob[0]):
        key = (int(st[0]),) + tuple(int(x) for pair in zip(ac, st[1:]) for x in pair)
        ours[key] = pr
    assert ours.keys() == found.keys()
    for k in ours:
        assert ours[k] == pytest.approx(found[k], rel=1e-12)


def test_batched_equals_loop(rng):
    mdp = random_mdp(rng, 4, 3, 5, sparsity=0.3)
    pi = random_policies(rng, mdp, 6, sparsity=0.2)
    batch = state_action_distribution(mdp, pi)
    for i in range(6):
        assert np.allclose(batch[i], state_action_distribution(mdp, pi[i]), atol=1e-15, rtol=0)
    assert state_per_time(mdp, pi[0]).shape == (6, 4)


def test_average_state_uses_times_before_the_last():
    """rho(s) averages s_0 .. s_{T-1}: a chain that moves 0 -> 1 -> 1 gives (1/2, 1/2) at T = 2."""
    P = np.zeros((2, 1, 2))
    P[:, 0, 1] = 1.0
    mdp = FiniteMDP(P, np.array([1.0, 0.0]), 2)
    pi = np.ones((2, 1))
    assert np.allclose(state_per_time(mdp, pi), [[1, 0], [0, 1], [0, 1]])
    assert np.allclose(state_distribution(mdp, pi), [0.5, 0.5])


def test_enumeration_limit_names_the_count(rng):
    mdp = random_mdp(rng, 3, 3, 6)
    pi = random_policies(rng, mdp, 1)[0]
    count = count_trajectories(mdp, pi)
    assert count == (3 * 3) ** 6 * 3
    with pytest.raises(FdivError, match=f"{count:.0f} trajectories exceed the limit 1000"):
        enumerate_trajectories(mdp, pi, limit=1000)


def test_same_seed_same_bytes():
    a = random_policies(np.random.default_rng(7), random_mdp(np.random.default_rng(3), 3, 2, 2), 4, sparsity=0.5)
    b = random_policies(np.random.default_rng(7), random_mdp(np.random.default_rng(3), 3, 2, 2), 4, sparsity=0.5)
    assert a.tobytes() == b.tobytes()
    m1, m2 = random_mdp(np.random.default_rng(3), 3, 2, 2), random_mdp(np.random.default_rng(3), 3, 2, 2)
    assert m1.P.tobytes() == m2.P.tobytes() and m1.rho0.tobytes() == m2.rho0.tobytes()
