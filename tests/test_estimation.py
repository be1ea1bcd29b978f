"""Divergence estimators (tabular, restricted, f-GAN), sampling, density-ratio estimation, H2."""

import math

import numpy as np
import pytest

from tabular_fdiv import DIVERGENCES, FdivError, bandit, gridworld
from tabular_fdiv.estimation import (
    bounded_table_estimate,
    conditional_ratio,
    fgan_estimate,
    fixed_estimator_bound,
    h2_experiment,
    h2_summary,
    linear_estimate,
    lsq_ratio_cvx,
    lsq_ratio_kernel,
    lsq_ratio_tabular,
    sample_counts,
    sample_state_actions,
    state_action_features,
    tabular_estimate,
    tabular_witness,
)
from tabular_fdiv.occupancy import state_action_distribution

ALL = list(DIVERGENCES)


def test_samples_follow_the_state_action_distribution(rng):
    g = gridworld(horizon=4)
    pi = g.policies.pi[321]
    true = state_action_distribution(g.mdp, pi).ravel()
    for mode in ("rollouts", "iid"):
        counts = sample_counts(g.mdp, pi, 4000, 50, rng, mode=mode)
        assert counts.shape == (50, 36) and np.all(counts.sum(axis=1) == 4000)
        freq = counts.sum(axis=0) / counts.sum()
        # 200,000 pairs: every frequency within 5 binomial standard deviations (pairs of a rollout are
        # dependent; its variance is at most T times the iid one, hence the sqrt(T) factor)
        sd = np.sqrt(true * (1 - true) / counts.sum() * (g.mdp.horizon if mode == "rollouts" else 1))
        assert np.all(np.abs(freq - true) <= 5 * sd + 1e-12)
    s, a = sample_state_actions(g.mdp, pi, 10, rng)
    assert s.shape == a.shape == (10,)


def test_sampling_is_seeded():
    g = gridworld(horizon=3)
    a = sample_counts(g.mdp, g.expert, 100, 3, np.random.default_rng(4))
    b = sample_counts(g.mdp, g.expert, 100, 3, np.random.default_rng(4))
    assert a.tobytes() == b.tobytes()


@pytest.mark.parametrize("d", ALL)
def test_tabular_estimate_is_the_supremum_over_tables(d, rng):
    """The plug-in value is attained by f'(p_hat/q_hat) and no random table beats it."""
    div = DIVERGENCES[d]
    p = rng.dirichlet(np.ones(6))
    q = rng.dirichlet(np.ones(6))
    est = tabular_estimate(div, p, q)
    phi = tabular_witness(div, p, q)
    assert fixed_estimator_bound(div, p, q, phi) == pytest.approx(est, rel=1e-10, abs=1e-12)
    for _ in range(20):
        other = div.g_f(rng.normal(scale=2, size=6))
        assert fixed_estimator_bound(div, p, q, other) <= est + 1e-12


def test_zero_counts_are_handled_explicitly():
    p = np.array([5, 5, 0])
    q = np.array([10, 0, 0])
    assert tabular_estimate("kl", p, q) == math.inf          # the learner never did what the expert did
    assert tabular_estimate("rkl", q, p) == math.inf
    assert tabular_estimate("js", p, q) == pytest.approx(DIVERGENCES["js"](p / 10, q / 10))
    assert math.isfinite(tabular_estimate("tv", p, q))


@pytest.fixture(scope="module")
def large_samples():
    b = bandit()
    rng = np.random.default_rng(11)
    N, R = 200_000, 40
    return b, sample_counts(b.mdp, b.expert, N, R, rng), sample_counts(b.mdp, b.policies.pi[2], N, R, rng), R


@pytest.mark.parametrize("d", ["kl", "rkl", "js", "tv", "hellinger", "pearson"])
def test_tabular_estimate_is_consistent(d, large_samples):
    """At N = 200,000 the mean over R = 40 repetitions is within 5 standard errors of the truth.

    The standard error is the measured spread / sqrt(R); the plug-in bias is O(1/N), about 1e-5 here,
    two orders below it.
    """
    b, pc, qc, R = large_samples
    est = tabular_estimate(d, pc, qc)
    truth = DIVERGENCES[d](b.expert[0], b.policies.pi[2, 0])
    se = est.std(ddof=1) / math.sqrt(R)
    assert abs(est.mean() - truth) <= 5 * se + 1e-9


def test_fixed_estimator_never_exceeds_the_truth_in_expectation_but_the_fitted_one_can():
    """A phi fixed in advance is unbiased for a lower bound; the plug-in at p = q is > 0 = D_f."""
    b = bandit()
    rng = np.random.default_rng(2)
    phi = DIVERGENCES["kl"].optimal_estimator(b.expert[0], b.policies.pi[0, 0])
    pc = sample_counts(b.mdp, b.expert, 50, 4000, rng)
    qc = sample_counts(b.mdp, b.policies.pi[0], 50, 4000, rng)
    vals = fixed_estimator_bound("kl", pc, qc, phi)
    truth = DIVERGENCES["kl"](b.expert[0], b.policies.pi[0, 0])
    assert vals.mean() <= truth + 5 * vals.std() / math.sqrt(vals.size)
    same = sample_counts(b.mdp, b.expert, 50, 4000, rng)
    assert tabular_estimate("kl", pc, same).mean() > 0.005  # truth is 0


@pytest.mark.parametrize("d", ["kl", "rkl", "js", "tv", "hellinger", "pearson", "neyman", "gan", "js_weighted",
                               "alpha", "jeffreys"])
def test_restricted_classes_bound_the_tabular_estimate(d, rng):
    g = gridworld(horizon=3)
    p = state_action_distribution(g.mdp, g.expert).ravel()
    q = state_action_distribution(g.mdp, g.policies.pi[99]).ravel()
    full = DIVERGENCES[d](p, q)
    F = state_action_features(9, 4)
    lin, theta = linear_estimate(d, p, q, F)
    assert lin[0] <= full + 1e-7 and lin[0] >= -1e-7 + min(0.0, DIVERGENCES[d].f_at_one)
    witness = tabular_witness(d, p, q)
    box = 1.5 * np.max(np.abs(witness)) + 1.0  # holds the optimum phi* = f'(p/q) strictly inside
    big, _ = bounded_table_estimate(d, p, q, bound=box)
    assert big[0] <= full + 1e-7
    assert big[0] == pytest.approx(full, rel=2e-4, abs=2e-5)
    small, _ = bounded_table_estimate(d, p, q, bound=0.1)
    assert small[0] <= big[0] + 1e-9


def test_linear_class_with_one_hot_features_is_the_tabular_class():
    p, q = np.array([0.2, 0.3, 0.5]), np.array([0.4, 0.4, 0.2])
    lin, _ = linear_estimate("kl", p, q, np.eye(3))
    assert lin[0] == pytest.approx(DIVERGENCES["kl"](p, q), rel=1e-6)


@pytest.mark.parametrize("d", ["kl", "rkl", "js", "hellinger", "gan"])
def test_fgan_gradient_ascent_reaches_the_tabular_optimum(d, rng):
    p = rng.dirichlet(np.ones(5), size=3)
    q = rng.dirichlet(np.ones(5), size=3)
    J, V = fgan_estimate(d, p, q, steps=3000, lr=0.5)
    assert np.allclose(J, tabular_estimate(d, p, q), rtol=1e-6, atol=1e-8)
    assert np.all(J <= tabular_estimate(d, p, q) + 1e-12)


def test_bounded_table_is_finite_where_the_tabular_estimate_is_not():
    p, q = np.array([0.5, 0.5, 0.0]), np.array([1.0, 0.0, 0.0])
    v, _ = bounded_table_estimate("kl", p, q, bound=5.0)
    assert math.isfinite(v[0]) and v[0] > 0


# --------------------------------------------------------------- DRE
def test_tabular_dre_recovers_the_ratio(rng):
    p, q = rng.dirichlet(np.ones(4)), rng.dirichlet(np.ones(4))
    assert np.allclose(lsq_ratio_tabular(p, q), p / q, rtol=1e-14)
    assert lsq_ratio_tabular(np.array([0.5, 0.5]), np.array([1.0, 0.0]))[1] == math.inf


def test_cvxpy_dre_agrees_with_the_closed_form(rng):
    p, q = rng.dirichlet(np.ones(5)), rng.dirichlet(np.ones(5))
    assert np.allclose(lsq_ratio_cvx(p, q), p / q, rtol=1e-6, atol=1e-7)
    assert np.allclose(lsq_ratio_cvx(p, q, ridge=0.1), lsq_ratio_tabular(p, q, ridge=0.1), rtol=1e-6, atol=1e-7)
    c = 0.5
    assert np.allclose(lsq_ratio_cvx(p, q, c=c), np.clip(p / q, c, 1 / c), rtol=1e-6, atol=1e-7)


def test_kernel_dre_with_a_narrow_kernel_is_the_tabular_one(rng):
    X = 4
    onehot = np.eye(X)
    xp = onehot[rng.integers(X, size=4000)]
    xq = onehot[rng.choice(X, size=4000, p=[0.1, 0.2, 0.3, 0.4])]
    alpha = lsq_ratio_kernel(xp, xq, onehot, sigma=0.05, ridge=1e-12)
    p_hat, q_hat = xp.mean(axis=0), xq.mean(axis=0)
    assert np.allclose(alpha, p_hat / q_hat, rtol=1e-6)


def test_conditional_ratio_estimates_pi_over_expert(rng):
    S, A, n = 3, 2, 200_000
    pi = np.array([[0.7, 0.3], [0.2, 0.8], [0.5, 0.5]])
    star = np.array([[0.4, 0.6], [0.5, 0.5], [0.9, 0.1]])
    s = rng.choice(S, size=n, p=[0.5, 0.3, 0.2])
    a = (rng.random(n) > pi[s, 0]).astype(int)
    b = (rng.random(n) > star[s, 0]).astype(int)
    for method in ("tabular", "cvx", "kernel"):
        r = conditional_ratio(s, a, b, S, A, method=method, c=0.05, ridge=0.0)
        assert np.allclose(r, pi / star, rtol=0.05), method
    with pytest.raises(FdivError, match="unknown DRE method"):
        conditional_ratio(s, a, b, S, A, method="nope")


# ---------------------------------------------------------------- H2
def test_h2_experiment_structure_and_preferred_policies():
    res = h2_experiment(bandit(), samples=500, repeats=30, seed=1)
    assert res.names == ("A", "B", "M")
    for k in ("kl", "rkl", "js"):
        assert res.estimates[k].shape == (3, 30)
        assert np.allclose(res.true[k], DIVERGENCES[k](bandit().expert[0], bandit().policies.pi[:, 0]))
    # 1 percentile of 90 estimates: the single lowest estimate's policy
    assert [res.names[i] for i in res.preferred["kl"]] == ["M"]
    assert set(h2_summary(res)) == {"kl", "rkl", "js"}


def test_h2_subsamples_large_classes_and_is_seeded():
    a = h2_experiment(gridworld(), samples=200, repeats=3, seed=5, max_policies=10)
    b = h2_experiment(gridworld(), samples=200, repeats=3, seed=5, max_policies=10)
    assert len(a.names) == 10 and a.names == b.names
    assert all(np.array_equal(a.estimates[k], b.estimates[k]) for k in a.divergences)


@pytest.mark.parametrize("kwargs, match", [({"estimator": "mle"}, "unknown estimator"),
                                           ({"samples": 0}, "samples: must be an integer >= 1"),
                                           ({"percentile": 0}, "percentile: must lie in")])
def test_h2_bad_input(kwargs, match):
    with pytest.raises(FdivError, match=match):
        h2_experiment(bandit(), **kwargs)
