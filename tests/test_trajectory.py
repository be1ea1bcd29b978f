"""Trajectory-level divergences by recursion against brute-force enumeration, and Monte Carlo."""

import math

import numpy as np
import pytest
from hypothesis import given

from tabular_fdiv import DIVERGENCES, FdivError, enumerate_trajectories, get_divergence, gridworld
from tabular_fdiv.analysis.evaluate import evaluate_class
from tabular_fdiv.testing import mdp_with_policies
from tabular_fdiv.trajectory import DP_DIVERGENCES, dp_divergence, log_alpha_sum, monte_carlo_divergence

NAMES = list(DP_DIVERGENCES) + ["alpha=2", "alpha=-1", "alpha=0.3", "alpha=3.5"]


@pytest.mark.parametrize("name", NAMES)
@given(case=mdp_with_policies(n=3))
def test_recursion_equals_enumeration(name, case):
    mdp, pi = case
    d = get_divergence(name)
    t = enumerate_trajectories(mdp, pi)
    want = d(t.prob[0], t.prob[1:])
    got = dp_divergence(mdp, pi[0], pi[1:], d)
    assert np.array_equal(np.isinf(want), np.isinf(got))
    fin = np.isfinite(want)
    assert np.allclose(got[fin], want[fin], rtol=1e-10, atol=1e-12)


def test_single_learner_gives_a_float(rng):
    g = gridworld(horizon=3)
    v = dp_divergence(g.mdp, g.expert, g.policies.pi[5], "kl")
    assert isinstance(v, float)


def test_long_horizon_has_no_underflow():
    """At T = 400 the Bhattacharyya sum is far below 1e-308; log space keeps hellinger, pearson finite and exact."""
    g = gridworld(horizon=400)
    pi = g.policies.pi[[0, 12345]]
    log_s = log_alpha_sum(g.mdp, g.expert, pi, 0.5)
    assert np.all(np.isfinite(log_s))
    h = dp_divergence(g.mdp, g.expert, pi, "hellinger")
    assert np.all((h > 0) & (h <= 2))
    p2 = dp_divergence(g.mdp, g.expert, pi, "pearson")  # grows like exp(c T): may be inf only past 1e308
    assert np.all(p2 > 0)
    kl = dp_divergence(g.mdp, g.expert, pi, "kl")
    assert np.all(np.isfinite(kl))
    # T is absorbing and every policy is uniform there: nothing accrues once both have arrived
    kl200 = dp_divergence(gridworld(horizon=200).mdp, g.expert, pi, "kl")
    assert np.allclose(kl, kl200, rtol=1e-9)


def test_no_recursion_for_tv():
    g = gridworld(horizon=2)
    with pytest.raises(FdivError, match="no exact trajectory recursion"):
        dp_divergence(g.mdp, g.expert, g.policies.pi[0], "tv")


def test_class_enumeration_at_trajectory_level_uses_the_recursion():
    g = gridworld()  # T = 6: too many trajectories to enumerate for the whole class
    r = evaluate_class(g, level="trajectory", divergences="kl,rkl,hellinger")
    assert set(r.values) == {"kl", "rkl", "hellinger"} and r.values["kl"].shape == (65536,)
    with pytest.raises(FdivError, match="need enumeration at the trajectory level"):
        evaluate_class(g, level="trajectory", divergences="kl,tv")


@pytest.mark.parametrize("name", ["tv", "js", "gan", "js_weighted", "hellinger"])
def test_monte_carlo_interval_covers_the_truth(name, rng):
    """Over 40 seeded repetitions the 95% interval covers the exact value at least 85% of the time."""
    g = gridworld(horizon=3)
    pe, pl = g.expert, g.policies.pi[777]
    t = enumerate_trajectories(g.mdp, np.stack([pe, pl]))
    truth = DIVERGENCES[name](t.prob[0], t.prob[1])
    hits = 0
    for k in range(40):
        e = monte_carlo_divergence(g.mdp, pe, pl, name, samples=2000, rng=np.random.default_rng(k))
        hits += e.ci95[0] <= truth <= e.ci95[1]
        assert e.exact is False and e.samples == 2000
    assert hits >= 34


def test_monte_carlo_is_seeded():
    g = gridworld(horizon=3)
    a = monte_carlo_divergence(g.mdp, g.expert, g.policies.pi[1], "tv", samples=500, rng=np.random.default_rng(9))
    b = monte_carlo_divergence(g.mdp, g.expert, g.policies.pi[1], "tv", samples=500, rng=np.random.default_rng(9))
    assert a == b and not math.isnan(a.value)
