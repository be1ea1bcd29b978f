"""Certified optima by convex programs over occupancy measures, verified against enumeration and grids."""

import json
import math

import cvxpy as cp
import numpy as np
import pytest

from tabular_fdiv import DIVERGENCES, FdivError, bandit, gridworld, random_mdp, random_policies
from tabular_fdiv.analysis.certify import hull_kind, certified_optimum, occupancy_program, time_indexed_occupancy
from tabular_fdiv.divergences import alpha_divergence, js_weighted, perspective_cvx
from tabular_fdiv.analysis.evaluate import divergence_table, evaluate_class, level_distributions
from tabular_fdiv.occupancy import state_per_time
from tabular_fdiv.policy import noisy_choices
from tabular_fdiv.problems.record import ClassSpec, Problem, deterministic_class

NAMES = list(DIVERGENCES)
FAMILY = [alpha_divergence(2.0), alpha_divergence(-1.0), alpha_divergence(0.3), js_weighted(0.2)]
RTOL = 1e-9


def _close(a, b, rtol=RTOL):
    return a == b or abs(a - b) <= rtol * max(1.0, abs(b))


def _random_problem(rng, S, A, T, noise="uniform", eps=None, expert_sparsity=0.0, sparsity=0.0):
    mdp = random_mdp(rng, S, A, T, sparsity=sparsity)
    eps = float(rng.uniform(0.02, 0.3)) if eps is None else eps
    spec = ClassSpec("deterministic", noise, eps)
    expert = random_policies(rng, mdp, 1, sparsity=expert_sparsity)[0]
    return Problem(mdp, expert, deterministic_class(mdp, spec), class_spec=spec)


def _check_against_enumeration(problem, keys):
    e = evaluate_class(problem, divergences=keys)
    for key in keys:
        c = certified_optimum(problem, key)
        best = e.values[key][e.optimal[key]]
        assert c.certified, key
        assert _close(c.value, best), (key, c.value, best)
        assert c.lower_bound <= c.value
        assert math.isinf(best) or c.value - c.lower_bound <= RTOL * max(1.0, abs(c.value))
        index = int(problem.policy_class.index(np.array(c.choices))[0])
        assert index == e.optimal[key] or index in e.ties[key], (key, c.name, e.name(e.optimal[key]))
        assert _close(e.values[key][index], c.value, 1e-12)  # the engine's own value of that policy
        # the relaxation (time-indexed, stochastic) is below every deterministic policy
        assert c.relaxed_value <= np.min(e.values[key]) + 1e-9 * max(1.0, abs(best))
    return e


# ------------------------------------------------------------ DCP perspectives
@pytest.mark.parametrize("d", list(DIVERGENCES.values()) + FAMILY, ids=lambda d: d.key)
def test_perspective_cvx_equals_the_numpy_formula(d, rng):
    assert all(e.cvx_perspective is not None for e in DIVERGENCES.values())  # every row has a convex program
    for _ in range(5):
        p = rng.dirichlet(np.ones(7))
        q = rng.dirichlet(np.ones(7))
        p[rng.integers(7)] = 0.0  # an entry the expert never visits
        q_var = cp.Variable(7, nonneg=True)
        expr, cons = perspective_cvx(d, p, q_var)
        assert expr.is_dcp() and expr.is_convex()
        assert len(cons) == (1 if math.isinf(d.f_at_zero) else 0)
        if cons:  # the program needs q = 0 where p = 0: evaluate on such a q
            q = np.where(p == 0, 0.0, q)
            q /= q.sum()
        q_var.value = q
        with np.errstate(divide="ignore"):
            value = float(expr.value)
        assert value == pytest.approx(float(d(p, q)), rel=1e-12, abs=1e-13)


def test_perspective_cvx_minimises_to_zero_and_refuses_bad_input():
    p = np.array([0.2, 0.3, 0.5])
    for key in NAMES:
        q = cp.Variable(3, nonneg=True)
        expr, cons = perspective_cvx(key, p, q)
        prob = cp.Problem(cp.Minimize(expr), [cp.sum(q) == 1] + cons)
        prob.solve(solver="CLARABEL")
        assert prob.value == pytest.approx(DIVERGENCES[key].f_at_one, abs=1e-7)
    with pytest.raises(FdivError, match="shape"):
        perspective_cvx("kl", p, cp.Variable(4))
    with pytest.raises(FdivError, match="non-negative"):
        perspective_cvx("kl", -p, cp.Variable(3))
    import dataclasses
    custom = dataclasses.replace(DIVERGENCES["kl"], name="mine", cvx_perspective=None)
    with pytest.raises(FdivError, match="no DCP perspective"):
        perspective_cvx(custom, p, cp.Variable(3))
    # the capability is a field of the record: a renamed copy keeps it, whatever its name
    renamed = dataclasses.replace(DIVERGENCES["kl"], name="mine")
    q = cp.Variable(3, nonneg=True)
    expr, cons = perspective_cvx(renamed, p, q)
    cp.Problem(cp.Minimize(expr), [cp.sum(q) == 1] + cons).solve(solver="CLARABEL")
    assert expr.value == pytest.approx(0.0, abs=1e-7)


# ------------------------------------------------------------------ the hulls
@pytest.mark.parametrize("noise,A,eps,kind", [("uniform", 3, 0.2, "low"), ("uniform", 2, 1.0, "low"),
                                              ("uniform_other", 3, 0.3, "low"), ("uniform_other", 3, 0.9, "high"),
                                              ("uniform_other", 2, 0.5, "low"), ("none", 4, 0.0, "low")])
def test_noise_hulls_are_boxes(noise, A, eps, kind, rng):
    """The box constraints are the convex hull of the noisy one-hot options, exactly."""
    opts = noisy_choices(A, noise, eps)
    k, lo, hi = hull_kind(opts)
    assert k == kind
    # every point of the box simplex is a convex combination of the options, with the weights of the proof
    for _ in range(20):
        if kind == "low":
            beta = 1.0 - lo.sum()
            m = lo + beta * rng.dirichlet(np.ones(A))
            w = (m - lo) / beta if beta > 0 else np.full(A, 1.0 / A)
            assert np.all(m <= hi + 1e-12)
        else:
            beta = hi.sum() - 1.0
            m = hi - beta * rng.dirichlet(np.ones(A))
            w = (hi - m) / beta
            assert np.all(m >= lo - 1e-12)
        order = np.argmax(opts - lo, axis=1) if kind == "low" else np.argmax(hi - opts, axis=1)
        assert np.all(w >= -1e-12) and w.sum() == pytest.approx(1.0)
        assert w[order] @ opts == pytest.approx(m, abs=1e-12)
    assert hull_kind(bandit().policy_class.options[0])[0] == "hull"
    assert hull_kind(np.array([[0.3, 0.7]]))[0] == "low"


def test_time_indexed_occupancy_is_the_engine_recursion(rng):
    mdp = random_mdp(rng, 4, 3, 5)
    pi = random_policies(rng, mdp, 1)[0]
    pb = Problem(mdp, pi, deterministic_class(mdp, ClassSpec()))
    x = time_indexed_occupancy(pb, pi)
    assert np.allclose(x.sum(axis=-1), state_per_time(mdp, pi)[:-1], atol=1e-15)
    with pytest.raises(FdivError, match="policy"):
        time_indexed_occupancy(pb, np.ones((2, 4, 3)) / 3)


# ------------------------------------------------------------ (a) gridworld
def test_gridworld_certified_optima_equal_enumeration():
    """The paper's 3x3 gridworld, 65,536 policies: every registry row."""
    g = gridworld()
    e = _check_against_enumeration(g, NAMES)
    assert e.size == 65_536


# ------------------------------------------------------------ (b) random MDPs
def test_random_mdps_certified_optima_equal_enumeration():
    rng = np.random.default_rng(7)
    for i in range(10):
        S, A, T = int(rng.integers(2, 5)), int(rng.integers(2, 4)), int(rng.integers(1, 4))
        noise = ("uniform", "uniform", "uniform_other", "none")[i % 4]
        pb = _random_problem(rng, S, A, T, noise=noise, eps=0.0 if noise == "none" else None,
                             sparsity=0.3 if i % 3 == 2 else 0.0)
        _check_against_enumeration(pb, NAMES)


def test_family_members_and_infinite_values():
    """Parameterised rows; an expert with zeros, where every policy of a noisy class is infinite for some rows."""
    rng = np.random.default_rng(3)
    _check_against_enumeration(_random_problem(rng, 3, 2, 2), [d.key for d in FAMILY])
    pb = _random_problem(rng, 3, 3, 2, eps=0.1, expert_sparsity=0.5)
    e = _check_against_enumeration(pb, NAMES)
    assert np.isinf(e.values["rkl"]).all()  # the noise visits every action, the expert does not
    assert occupancy_program(pb, "rkl").status == "infinite"
    pb = _random_problem(rng, 3, 3, 2, noise="none", eps=0.0, expert_sparsity=0.3, sparsity=0.4)
    _check_against_enumeration(pb, NAMES)


def test_general_options_and_the_bandit():
    """Options that are not a noise box: the hull written with weights."""
    _check_against_enumeration(bandit(), NAMES)
    rng = np.random.default_rng(11)
    from tabular_fdiv.policy import ProductClass

    for _ in range(3):
        mdp = random_mdp(rng, 3, 3, 2)
        opts = tuple(rng.dirichlet(np.ones(3), size=int(rng.integers(1, 4))) for _ in range(3))
        pc = ProductClass(opts, tuple(tuple(str(k) for k in range(len(o))) for o in opts))
        _check_against_enumeration(Problem(mdp, random_policies(rng, mdp, 1)[0], pc), ["kl", "rkl", "tv", "pearson"])
    # a class of one policy: the root is a leaf
    mdp = random_mdp(rng, 2, 2, 2)
    pc = ProductClass((np.array([[0.3, 0.7]]), np.array([[0.5, 0.5]])), (("a",), ("b",)))
    _check_against_enumeration(Problem(mdp, random_policies(rng, mdp, 1)[0], pc), NAMES)


# ----------------------------------------- (c) the stochastic program, T = 1
def _grid_minimum(pb, key, zooms=7, n=61):
    """Brute force over the class's stochastic policies with two free coordinates, zooming in on the best cell.

    The policies at T = 1: one state with A = 3 (weights on the simplex), or two states with A = 2.
    """
    S = pb.mdp.n_states
    opts = pb.policy_class.options
    d = DIVERGENCES[key]
    box = np.array([[0.0, 1.0], [0.0, 1.0]])
    best = math.inf
    for _ in range(zooms):
        u, v = (np.linspace(lo, hi, n) for lo, hi in box)
        U, V = (z.ravel() for z in np.meshgrid(u, v, indexing="ij"))
        if S == 1:
            keep = U + V <= 1.0 + 1e-15
            U, V = U[keep], V[keep]
            w = np.stack([U, V, np.maximum(1.0 - U - V, 0.0)], axis=1)
            pi = (w @ opts[0])[:, None, :]
        else:
            pi = np.stack([np.stack([U, 1.0 - U], 1) @ opts[0], np.stack([V, 1.0 - V], 1) @ opts[1]], axis=1)
        p, q = level_distributions(pb.mdp, pb.expert, pi, "state_action")
        vals = divergence_table(p, q, [d])[key]
        j = int(np.argmin(vals))
        best = min(best, float(vals[j]))
        h = np.array([(hi - lo) / (n - 1) for lo, hi in box])
        centre = np.array([U[j], V[j]])
        box = np.stack([np.maximum(centre - 2 * h, 0.0), np.minimum(centre + 2 * h, 1.0)], axis=1)
    return best


@pytest.mark.parametrize("S,A", [(1, 3), (2, 2)])
def test_stochastic_program_equals_grid_search_at_horizon_one(S, A):
    """At T = 1 time-indexed and stationary policies coincide: the program is the stochastic optimum."""
    rng = np.random.default_rng(100 + S)
    for trial in range(2):
        pb = _random_problem(rng, S, A, 1, eps=float(rng.uniform(0.05, 0.3)))
        e = evaluate_class(pb, divergences=NAMES)
        for key in NAMES:
            r = occupancy_program(pb, key)
            assert r.status in ("optimal", "optimal_inaccurate"), key
            grid = _grid_minimum(pb, key)
            assert r.value <= grid + 1e-9, key
            assert grid - r.value <= 1e-7 * max(1.0, abs(grid)), (key, grid, r.value)
            assert r.value <= np.min(e.values[key]) + 1e-9
            # (d) the solver's duality gap, and the exact value of the extracted policy
            assert r.gap_source == "solver" and abs(r.duality_gap) < 1e-7, (key, r.duality_gap)
            assert r.lower_bound <= r.value
            assert _close(r.exact_value, r.value, 1e-7), (key, r.exact_value, r.value)


def test_program_occupancy_is_the_extracted_policy_recursion():
    rng = np.random.default_rng(5)
    g = gridworld()
    pin = np.full(g.mdp.n_states, -1)
    pin[[0, 4]] = [0, 2]
    for pb, pinned in ((g, pin), (_random_problem(rng, 4, 3, 3), None)):
        for key in ("kl", "rkl", "js", "tv", "hellinger"):
            r = occupancy_program(pb, key, pinned=pinned)
            assert r.status in ("optimal", "optimal_inaccurate")
            assert np.allclose(time_indexed_occupancy(pb, r.policy), r.occupancy, atol=1e-7)
            assert np.allclose(r.policy.sum(axis=-1), 1.0)
            assert abs(r.duality_gap) < 1e-7
            assert _close(r.exact_value, r.value, 1e-7), (key, r.exact_value, r.value)
            if pinned is not None:  # pinned states execute their option at every time
                for s in (0, 4):
                    assert np.allclose(r.policy[:, s], pb.policy_class.options[s][pin[s]])
            d = r.to_dict()
            assert set(d) >= {"value", "policy", "status", "duality_gap", "seconds"}
            json.dumps(d)


# ------------------------------------------------------------ (e) budgets
def test_budget_exceeded_is_not_certified():
    g = gridworld()
    for kwargs, why in (({"max_nodes": 3}, "max_nodes"), ({"time_limit": 1e-6}, "time_limit")):
        c = certified_optimum(g, "kl", **kwargs)
        assert not c.certified and c.stopped == why
        assert c.lower_bound <= c.value
        assert c.value - c.lower_bound > RTOL
        # the value is the engine's exact value of the policy returned
        p, q = level_distributions(g.mdp, g.expert, c.policy[None], "state_action")
        assert divergence_table(p, q, [DIVERGENCES["kl"]])["kl"][0] == pytest.approx(c.value, rel=1e-14)
        d = c.to_dict()
        assert d["certified"] is False and d["stopped"] == why
        json.dumps(d)


def test_bad_input_is_refused():
    g = gridworld()
    with pytest.raises(FdivError, match="pinned"):
        occupancy_program(g, "kl", pinned=np.zeros(3, dtype=int))
    with pytest.raises(FdivError, match="pinned"):
        occupancy_program(g, "kl", pinned=np.full(9, 7))
    with pytest.raises(FdivError, match="solver"):
        occupancy_program(g, "kl", solver="gurobi-ish")
    with pytest.raises(FdivError, match="rtol"):
        certified_optimum(g, "kl", rtol=-1.0)
    with pytest.raises(FdivError, match="max_nodes"):
        certified_optimum(g, "kl", max_nodes=0)
    with pytest.raises(FdivError, match="divergence"):
        certified_optimum(g, "klx")
    from tabular_fdiv.policy import PolicySet

    listed = Problem(g.mdp, g.expert, PolicySet(g.expert[None], ("expert",)))
    with pytest.raises(FdivError, match="product"):
        certified_optimum(listed, "kl")
