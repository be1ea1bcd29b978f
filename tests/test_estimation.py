"""Divergence estimators (tabular, restricted, f-GAN), sampling, density-ratio estimation, H2."""

import math

import numpy as np
import pytest

from tabular_fdiv import DIVERGENCES, FdivError, bandit, gridworld
from tabular_fdiv.analysis.estimation import ESTIMATOR_REGISTRY, get_estimator
from tabular_fdiv.analysis.estimation import (
    bounded_table_estimate,
    conditional_ratio,
    fgan_estimate,
    fixed_estimator_bound,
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
from tabular_fdiv.paper.h2 import h2_experiment, h2_summary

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
    with pytest.raises(FdivError, match=r"method: must be one of tabular, cvx, kernel \(got "):
        conditional_ratio(s, a, b, S, A, method="nope")


# ---------------------------------------------------------------- the registry
#: The registry's variational estimators: each maximises E_p[phi] - E_q[f*(phi)] over a restricted class, so
#: it is at most the tabular estimate (the supremum over every phi) on the same empirical distributions.
VARIATIONAL = ("linear", "bounded", "fgan")


@pytest.mark.parametrize("name", list(ESTIMATOR_REGISTRY))
@pytest.mark.parametrize("key", ["kl", "rkl", "js", "tv"])
def test_every_registered_estimator_gives_n_by_r_estimates(name, key, rng):
    """A row added to ESTIMATOR_REGISTRY is checked here: shape [n, R], never nan, the variational ones bounded."""
    d = DIVERGENCES[key]
    X, R, n = 6, 2, 3
    p_hat = rng.dirichlet(np.ones(X), size=R)
    q_hat = rng.dirichlet(np.ones(X), size=(n, R))
    p_hat[0, 1], q_hat[1, 0, 2] = 0.0, 0.0  # an outcome one sample never saw
    p_hat /= p_hat.sum(axis=-1, keepdims=True)
    q_hat /= q_hat.sum(axis=-1, keepdims=True)
    est = get_estimator(name)(d, p_hat, q_hat, state_action_features(3, 2))
    assert est.shape == (n, R) and not np.any(np.isnan(est))
    tab = get_estimator("tabular")(d, p_hat, q_hat, state_action_features(3, 2))
    if name in VARIATIONAL:
        assert np.all(est <= tab + 1e-6 * (1.0 + np.abs(np.where(np.isfinite(tab), tab, 0.0))))
    assert get_estimator(name.upper()) is get_estimator(name)


def test_estimator_lookups_say_which_one_was_meant():
    with pytest.raises(FdivError, match="estimator: unknown estimator 'fgna' \\(did you mean 'fgan'\\?\\)"):
        get_estimator("fgna")
    with pytest.raises(FdivError, match="steps: does not apply to the tabular estimator"):
        get_estimator("tabular")(DIVERGENCES["kl"], np.ones((1, 2)) / 2, np.ones((1, 1, 2)) / 2, np.eye(2), steps=3)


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


# ------------------------------------------- never nan: empty cells, one outcome, disjoint supports
from hypothesis import given, settings  # noqa: E402
from hypothesis import strategies as st  # noqa: E402

from tabular_fdiv.divergences import alpha_divergence, js_weighted  # noqa: E402
from tabular_fdiv.paper.h2 import H2Result  # noqa: E402

#: every registry row, and the families at a couple of other parameters
ROWS = list(DIVERGENCES.values()) + [alpha_divergence(-1.0), alpha_divergence(2.0), js_weighted(0.2)]
ROW_IDS = [d.key for d in ROWS]


@st.composite
def count_pairs(draw):
    """Expert and learner counts ``[R, X]`` (R = 1 or 2, X = 1..4): empty cells, a single outcome,
    disjoint supports; every repetition has at least one sample."""
    kind = draw(st.sampled_from(["any", "single", "disjoint"]))
    X = 1 if kind == "single" else draw(st.integers(2 if kind == "disjoint" else 1, 4))
    R = draw(st.integers(1, 2))
    cells = st.lists(st.integers(0, 6), min_size=X, max_size=X)
    p = np.array([draw(cells) for _ in range(R)])
    q = np.array([draw(cells) for _ in range(R)])
    if kind == "disjoint":
        split = draw(st.integers(1, X - 1))
        p[:, split:] = 0
        q[:, :split] = 0
        p[:, 0] = np.maximum(p[:, 0], 1)
        q[:, -1] = np.maximum(q[:, -1], 1)
    p[p.sum(axis=1) == 0, 0] = 1
    q[q.sum(axis=1) == 0, -1] = 1
    return p, q


def _no_nan(v):
    v = np.asarray(v, dtype=float)
    assert not np.isnan(v).any(), v
    return v


def _check_every_estimator(d, pc, qc):
    """Every estimator: finite or inf, never nan; each restricted one at most the tabular supremum."""
    p_hat, q_hat = pc / pc.sum(axis=1, keepdims=True), qc / qc.sum(axis=1, keepdims=True)
    X = pc.shape[1]
    tab = _no_nan(tabular_estimate(d, pc, qc))
    assert np.all(tab > -math.inf)
    slack = 1e-9 * (1.0 + np.abs(np.where(np.isfinite(tab), tab, 0.0)))
    # the fixed bound at the witness is the tabular value; at any phi it is below it (or -inf)
    witness = tabular_witness(d, p_hat, q_hat)
    fixed = _no_nan(fixed_estimator_bound(d, pc, qc, witness))
    assert np.all((fixed == tab) | np.isclose(fixed, tab, rtol=1e-9, atol=1e-12)), (fixed, tab)
    # any phi: never nan.  phi in the closure of dom f* (the variational class): below the supremum
    # (outside it, at an outcome only the expert has, p * phi may exceed p * f'(inf))
    line = np.linspace(-3.0, 3.0, X)
    _no_nan(fixed_estimator_bound(d, pc, qc, line))
    for phi in (np.zeros(X), np.minimum(line, d.f_star_domain.hi), d.g_f(np.linspace(-2.0, 2.0, X))):
        assert np.all(_no_nan(fixed_estimator_bound(d, pc, qc, phi)) <= tab + slack)
    F = np.column_stack([np.ones(X), np.arange(X, dtype=float)])
    for est in (linear_estimate(d, p_hat, q_hat, F)[0], bounded_table_estimate(d, p_hat, q_hat, bound=3.0)[0],
                fgan_estimate(d, p_hat, q_hat, steps=40)[0]):
        est = _no_nan(est)
        assert np.all(est > -math.inf) and np.all(est <= tab + slack), (est, tab)


@pytest.mark.parametrize("d", ROWS, ids=ROW_IDS)
@settings(max_examples=25, deadline=None)
@given(pq=count_pairs())
def test_every_estimator_is_finite_or_inf_on_edge_counts(d, pq):
    _check_every_estimator(d, *pq)


EDGE_COUNTS = {
    "empty_cells": (np.array([[3, 0, 2, 0]]), np.array([[1, 0, 0, 4]])),
    "single_outcome": (np.array([[5]]), np.array([[2]])),
    "disjoint": (np.array([[4, 1, 0, 0]]), np.array([[0, 0, 2, 3]])),
    "one_sample_each": (np.array([[0, 1, 0]]), np.array([[1, 0, 0]])),
    # found by hypothesis in a fresh-clone run: the linear program is unbounded and cvxpy's exp overflowed
    "disjoint_two_cells": (np.array([[0, 1]]), np.array([[1, 0]])),
    # found the same way: the solver's point overshot hellinger's domain boundary phi < 1 at the outcome only
    # the expert has, and the linear estimate exceeded the divergence (2.0004 > 2)
    "hellinger_overshoot": (np.array([[1, 0, 0], [1, 0, 0]]), np.array([[0, 0, 1], [0, 6, 1]])),
}


@pytest.mark.parametrize("case", EDGE_COUNTS)
@pytest.mark.parametrize("d", ROWS, ids=ROW_IDS)
def test_every_estimator_on_the_named_edge_cases(d, case):
    _check_every_estimator(d, *EDGE_COUNTS[case])


def test_fixed_bound_boundary_rule():
    """phi* = f'(0+) = -inf where the expert has no sample: 0 * -inf used to give nan."""
    kl = DIVERGENCES["kl"]
    pc, qc = np.array([2, 0, 0]), np.array([1, 1, 0])
    phi = tabular_witness(kl, pc / 2, qc / 2)
    assert phi[1] == -math.inf
    assert fixed_estimator_bound(kl, pc, qc, phi) == pytest.approx(tabular_estimate(kl, pc, qc), rel=1e-12)
    # rkl there is inf: f*(-inf) = -f(0+) = -inf and the bound reaches the divergence
    assert fixed_estimator_bound("rkl", pc, qc, tabular_witness("rkl", pc / 2, qc / 2)) == math.inf
    # outside dom f* where the learner has samples: -inf; where it has none: no contribution
    assert fixed_estimator_bound("gan", pc, qc, np.array([-1.0, 0.5, -1.0])) == -math.inf
    assert math.isfinite(fixed_estimator_bound("gan", pc, qc, np.array([-1.0, -1.0, 0.5])))


@pytest.mark.parametrize("fn", [tabular_estimate, lambda d, p, q: fixed_estimator_bound(d, p, q, np.zeros(3))])
def test_an_empty_sample_is_refused_not_nan(fn):
    with pytest.raises(FdivError, match="p_counts: every repetition needs at least one sample"):
        fn("kl", np.array([[1, 2, 0], [0, 0, 0]]), np.array([[1, 1, 1], [1, 1, 1]]))
    with pytest.raises(FdivError, match=r"q_counts\[[\d, ]+\]: counts must be finite and >= 0 \(got "):
        fn("kl", np.array([1, 2, 0]), np.array([1, -1, 1]))


# --------------------------------------------------- H2 summaries: never nan
def _walk_nan(obj, path=""):
    if isinstance(obj, dict):
        return [p for k, v in obj.items() for p in _walk_nan(v, f"{path}.{k}")]
    if isinstance(obj, (list, tuple)):
        return [p for i, v in enumerate(obj) for p in _walk_nan(v, f"{path}[{i}]")]
    if isinstance(obj, (float, np.floating)) and math.isnan(obj):
        return [path]
    return []


def test_estimate_report_for_gan_has_no_nan():
    """`fdiv estimate --env bandit --divergence gan`: D_gan = js - log 4 < 0 left no policy with
    truth > 0 for the relative bias, and the summary was nan."""
    from tabular_fdiv_cli.reports import estimate_report

    rep = estimate_report("bandit", divergences="gan", repeats=5)
    assert _walk_nan(rep) == []
    s = rep["summary"]["gan"]
    # relative to D - f(1): gan's relative bias is js's (same samples, D_gan = js - log 4)
    js = estimate_report("bandit", divergences="js", repeats=5)["summary"]["js"]
    assert s["mean_relative_bias"] == pytest.approx(js["mean_relative_bias"], rel=1e-9, abs=1e-12)
    assert s["normalised_gap"] == pytest.approx(js["normalised_gap"], rel=1e-9, abs=1e-12)


def test_estimate_report_with_every_estimate_infinite_has_no_nan():
    """`fdiv estimate --env gridworld --samples 100`: every kl / rkl estimate is inf (an outcome only
    one sample has) while the truth is finite; the summary averaged over an empty set."""
    from tabular_fdiv_cli.reports import estimate_report

    rep = estimate_report("gridworld", samples=100, repeats=3, max_policies=10)
    assert _walk_nan(rep) == []
    assert rep["summary"]["kl"]["infinite_estimates"] == 30
    assert rep["summary"]["kl"]["mean_relative_bias"] == math.inf  # infinitely over the finite truth
    assert rep["summary"]["kl"]["share_underestimated"] == 0.0


def _result(true, est, key="kl"):
    est = np.asarray(est, dtype=float)
    return H2Result(tuple(f"p{i}" for i in range(len(true))), (key,), {key: np.asarray(true, dtype=float)},
                    {key: est}, {key: np.arange(len(true))}, 10, est.shape[1], "tabular", "iid", 0, 1.0)


def test_relative_bias_limits():
    inf = math.inf
    res = _result([1.0, 1.0, inf, inf, 0.0, 0.0, 2.0, 1.0],
                  [[1.5], [inf], [3.0], [inf], [0.0], [0.5], [-inf], [0.5]])
    assert res.relative_bias("kl").tolist() == [0.5, inf, -1.0, 0.0, 0.0, inf, -inf, -0.5]
    gan = _result([-math.log(4) + 0.5], [[-math.log(4) + 0.25]], key="gan")
    assert gan.relative_bias("gan")[0] == pytest.approx(-0.5)


@given(true=st.lists(st.sampled_from([0.0, 0.3, 1.0, math.inf]), min_size=1, max_size=4),
       est=st.lists(st.sampled_from([0.0, 0.2, 2.0, math.inf, -math.inf]), min_size=8, max_size=8),
       key=st.sampled_from(["kl", "gan", "tv"]))
@settings(max_examples=60, deadline=None)
def test_h2_summary_is_never_nan(true, est, key):
    f1 = DIVERGENCES[key].f_at_one
    n = len(true)
    res = _result(np.array(true) + f1, (np.array(est[: 2 * n]) + f1).reshape(n, 2), key=key)
    assert _walk_nan(h2_summary(res)) == []
    assert not np.isnan(res.relative_bias(key)).any()
    assert not np.isnan(res.mean(key)).any()
