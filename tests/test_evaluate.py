"""Class enumeration (H1) and the eps0 sweep against straightforward loops."""

import numpy as np
import pytest

from tabular_fdiv import DIVERGENCES, bandit, enumerate_trajectories, gridworld, random_mdp, random_policies
from tabular_fdiv.problems.record import Problem
from tabular_fdiv.analysis.evaluate import evaluate_class
from tabular_fdiv.paper.h1 import sweep_bandit
from tabular_fdiv.occupancy import state_action_distribution, state_distribution
from tabular_fdiv.policy import PolicySet


@pytest.fixture
def small_problem(rng):
    mdp = random_mdp(rng, 3, 2, 3, sparsity=0.3)
    pols = random_policies(rng, mdp, 5, sparsity=0.3)
    expert = random_policies(rng, mdp, 1)[0]
    return Problem(mdp, expert, PolicySet(pols, tuple(f"p{i}" for i in range(5))))


@pytest.mark.parametrize("level", ["state_action", "state", "trajectory"])
def test_class_values_equal_a_per_policy_loop(small_problem, level):
    pb = small_problem
    r = evaluate_class(pb, level=level, chunk=2)
    for i, pi in enumerate(pb.policies.pi):
        if level == "state_action":
            p, q = state_action_distribution(pb.mdp, pb.expert), state_action_distribution(pb.mdp, pi)
        elif level == "state":
            p, q = state_distribution(pb.mdp, pb.expert), state_distribution(pb.mdp, pi)
        else:
            t = enumerate_trajectories(pb.mdp, np.stack([pb.expert, pi]))
            p, q = t.prob[0], t.prob[1]
        for key, d in DIVERGENCES.items():
            want = d(p, q, axis=None)
            assert r.values[key][i] == pytest.approx(want, rel=1e-12, abs=1e-14), (key, i)


def test_chunks_and_threads_do_not_change_the_result():
    g = gridworld()
    a = evaluate_class(g, divergences="kl,rkl,js", chunk=65536, threads=1)
    b = evaluate_class(g, divergences="kl,rkl,js", chunk=1000, threads=2)
    for key in a.values:
        assert np.allclose(a.values[key], b.values[key], rtol=1e-12, atol=0)
        assert a.optimal[key] == b.optimal[key]


def test_gridworld_h1_default_reading():
    """Pinned: under the default reading all three optima go round one side of the centre.

    RKL turns up at the centre, KL and JS point the centre back towards the other
    side (covering the other mode through control noise).  None starts "up"
    into the centre, unlike the paper's labels; see the README.
    """
    g = gridworld()
    r = evaluate_class(g, divergences="rkl,js,kl")
    start = g.policies.choices[:, g.layout.start]
    centre = g.policies.choices[:, 4]
    for key in ("rkl", "js", "kl"):
        assert len(r.ties[key]) == 2  # the left-right mirror
        assert set(start[r.ties[key]]) == {1, 3}
    assert r.names[r.optimal["rkl"]] == "RTL/UUU/URU"
    assert centre[r.optimal["rkl"]] == 0
    i = r.optimal["kl"]
    assert r.names[i] == "RTL/URU/ULU" and r.optimal["js"] == i
    assert (start[i], centre[i]) == (3, 1)  # left at S, right at the centre: the other side


def test_gridworld_h1_corner_reading_gives_the_papers_labels():
    """Pinned: S bottom-left, T top-right, T = 6: RKL starts Right, JS and KL start Up."""
    g = gridworld(start=(2, 0), terminal=(0, 2), horizon=6)
    r = evaluate_class(g, divergences="rkl,js,kl")
    start = g.policies.choices[:, g.layout.start]
    assert start[r.optimal["rkl"]] == 1
    assert start[r.optimal["js"]] == 0 and start[r.optimal["kl"]] == 0


def test_sweep_agrees_with_enumeration():
    eps = np.array([0.05, 0.28, 0.45])
    s = sweep_bandit(eps, divergences="rkl,kl")
    assert s.values["kl"].shape == (3, 3)
    r = evaluate_class(bandit(0.28), divergences="rkl,kl")
    assert np.array_equal(s.values["kl"][1], r.values["kl"])
    assert s.optimal["rkl"][1] == "A" and s.optimal["kl"][1] == "M"
