"""Global kl / rkl optima without enumeration, verified against enumeration and brute force."""

import itertools

import math

import numpy as np
import pytest
from scipy.optimize import minimize

from tabular_fdiv import FdivError, bandit, gridworld, random_mdp, random_policies
from tabular_fdiv.problems.record import Problem
from tabular_fdiv.analysis.evaluate import evaluate_class
from tabular_fdiv.analysis.optimize import _soft_box, optimize, rkl_backward, stationary_rkl
from tabular_fdiv.policy import ProductClass, noisy_choices
from tabular_fdiv.trajectory import dp_divergence


def _random_problem(rng, noise="uniform"):
    S, A, T = int(rng.integers(2, 5)), int(rng.integers(2, 4)), int(rng.integers(2, 6))
    mdp = random_mdp(rng, S, A, T, sparsity=0.3)
    expert = random_policies(rng, mdp, 1)[0]
    eps = float(rng.uniform(0.05, 0.5))
    opts = noisy_choices(A, noise, eps)
    pc = ProductClass(tuple(opts for _ in range(S)), tuple(tuple("abc"[:A]) for _ in range(S)))
    return Problem(mdp, expert, pc)


@pytest.mark.parametrize("seed", range(40))
def test_stationary_optima_equal_enumeration(seed):
    pb = _random_problem(np.random.default_rng(seed))
    r = evaluate_class(pb, level="trajectory", divergences="kl,rkl")
    for div in ("kl", "rkl"):
        o = optimize(pb, div)
        assert o.certified
        assert o.value == pytest.approx(r.values[div].min(), rel=1e-12, abs=1e-14)
        assert dp_divergence(pb.mdp, pb.expert, o.policy, div) == pytest.approx(o.value, rel=1e-12, abs=1e-14)
        assert o.time_indexed_value <= o.value + 1e-12


def test_gridworld_optima_equal_enumeration():
    for kwargs in ({}, {"start": (2, 0), "terminal": (0, 2)}, {"horizon": 10}):
        g = gridworld(**kwargs)
        r = evaluate_class(g, level="trajectory", divergences="kl,rkl")
        for div in ("kl", "rkl"):
            o = optimize(g, div)
            assert o.value == pytest.approx(r.values[div].min(), rel=1e-12)
            assert o.certified


def _time_indexed_rkl(pb, policy_t):
    """Direct forward evaluation of a time-indexed policy: sum_t E_{rho_t} KL(pi_t || pi*)."""
    from scipy.special import rel_entr
    rho = pb.mdp.rho0.copy()
    total = 0.0
    for t in range(pb.mdp.horizon):
        total += float(rho @ rel_entr(policy_t[t], pb.expert).sum(axis=1))
        rho = np.einsum("s,sa,sat->t", rho, policy_t[t], pb.mdp.P)
    return total


@pytest.mark.parametrize("seed", range(20))
def test_time_indexed_rkl_by_backward_induction(seed):
    """The backward-induction value is attained by its policy and beats every time-indexed deterministic one."""
    pb = _random_problem(np.random.default_rng(100 + seed))
    value, policy, choices, _ = rkl_backward(pb, "deterministic")
    assert _time_indexed_rkl(pb, policy) == pytest.approx(value, rel=1e-12, abs=1e-14)
    S, T = pb.mdp.n_states, pb.mdp.horizon
    K = pb.policy_class.sizes[0]
    if K ** (S * T) <= 4096:  # brute force over every time-indexed deterministic policy
        best = min(_time_indexed_rkl(pb, pb.policy_class.options[0][np.array(c).reshape(T, S)])
                   for c in itertools.product(range(K), repeat=S * T))
        assert value == pytest.approx(best, rel=1e-12, abs=1e-14)
    sv, sp, _, _ = rkl_backward(pb, "stochastic")
    assert _time_indexed_rkl(pb, sp) == pytest.approx(sv, rel=1e-10, abs=1e-12)
    assert sv <= value + 1e-12  # mixtures include the options


def test_soft_box_minimiser_against_a_numerical_solver(rng):
    """Per state: argmin_m sum m (log m/pi* + Q) on {lo <= m <= hi, sum m = 1} (KKT clip formula)."""
    A = 4
    expert = rng.dirichlet(np.ones(A), size=6)
    Q = rng.normal(scale=2.0, size=(6, A))
    lo, hi = np.full((6, A), 0.05), np.full((6, A), 0.85)
    m, val = _soft_box(expert, Q, lo, hi)
    assert np.allclose(m.sum(axis=1), 1.0, atol=1e-14)
    assert np.all(m >= lo - 1e-15) and np.all(m <= hi + 1e-15)
    for s in range(6):
        f = lambda x: float(np.sum(x * (np.log(x / expert[s]) + Q[s])))  # noqa: E731
        res = minimize(f, np.full(A, 0.25), method="SLSQP", bounds=[(0.05, 0.85)] * A,
                       constraints=[{"type": "eq", "fun": lambda x: x.sum() - 1}], options={"ftol": 1e-14})
        assert val[s] <= res.fun + 1e-9
        assert val[s] == pytest.approx(res.fun, abs=1e-7)


def test_soft_box_without_noise_is_the_soft_minimum(rng):
    """With the whole simplex: m ∝ pi* exp(-Q) and value -log sum pi* exp(-Q)."""
    expert = rng.dirichlet(np.ones(3), size=5)
    Q = rng.normal(size=(5, 3))
    m, val = _soft_box(expert, Q, np.zeros((5, 3)), np.ones((5, 3)))
    want = expert * np.exp(-Q)
    assert np.allclose(m, want / want.sum(axis=1, keepdims=True), atol=1e-12)
    assert np.allclose(val, -np.log(want.sum(axis=1)), atol=1e-12)


def test_kl_stochastic_optimum_is_the_expert_when_it_is_in_the_class():
    g = gridworld()
    o = optimize(g, "kl", klass="stochastic")
    assert o.value == pytest.approx(0.0, abs=1e-12)


def test_stationary_search_can_be_cut_short():
    rng = np.random.default_rng(7)
    searched = 0
    for _ in range(400):
        pb = _random_problem(rng)
        full = optimize(pb, "rkl")
        if full.nodes >= 2:
            cut = optimize(pb, "rkl", max_nodes=1)
            assert cut.lower_bound <= full.value + 1e-12 <= cut.value + 1e-12
            searched += 1
    assert searched > 0


def test_errors():
    g = gridworld()
    with pytest.raises(FdivError, match="optimize handles kl and rkl"):
        optimize(g, "js")
    with pytest.raises(FdivError, match="class: unknown class 'mixed'"):
        optimize(g, "kl", klass="mixed")
    with pytest.raises(FdivError, match="not a box"):
        optimize(bandit(), "rkl", klass="stochastic", time_indexed=True)


def test_large_grid_time_indexed_rkl_runs():
    g = gridworld(rows=12, cols=12, horizon=40, obstacles=[(5, 5), (5, 6)])
    o = optimize(g, "rkl", time_indexed=True)
    assert o.certified and np.isfinite(o.value) and o.policy.shape == (40, 144, 4)
    s = optimize(g, "rkl")
    assert s.value >= o.value - 1e-12 and stationary_rkl(g, s.policy) == pytest.approx(s.value)


def test_one_rule_decides_infinity_reachability_not_float_mass():
    """A state reached only through probabilities whose product underflows to 0.0 still counts as visited.

    State 0 moves to state 1 with probability 1e-200 per step (else stays); after two steps the float mass
    on state 2 is 1e-400 = 0.0, yet the learner's action there, which the expert never takes, makes trajectory
    rkl infinite.  stationary_rkl (the optimiser's evaluation) and dp_divergence agree on inf.
    """
    from tabular_fdiv import FiniteMDP

    tiny = 1e-200
    P = np.zeros((3, 2, 3))
    P[0, :, 0], P[0, :, 1] = 1 - tiny, tiny
    P[1, :, 1], P[1, :, 2] = 1 - tiny, tiny
    P[2, :, 2] = 1.0
    mdp = FiniteMDP(P, [1.0, 0.0, 0.0], 3)
    expert = np.array([[0.5, 0.5], [0.5, 0.5], [1.0, 0.0]])
    learner = np.array([[0.5, 0.5], [0.5, 0.5], [0.0, 1.0]])
    from tabular_fdiv.occupancy import state_distribution

    assert state_distribution(mdp, learner)[2] == 0.0  # the float mass underflows
    pc = ProductClass(tuple(np.array([row]) for row in learner), tuple(("x",) for _ in range(3)))
    prob = Problem(mdp, expert, pc)
    assert stationary_rkl(prob, learner) == math.inf == dp_divergence(mdp, expert, learner, "rkl")
