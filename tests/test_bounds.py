"""The paper's statements, one property test each, against brute-force enumeration at 1e-10.

Named after the statement they check.  Where a statement is claimed for every
f-divergence, every registry row is tested; where it is claimed for a subset,
the failures of the others are pinned through the counterexample files in
tests/counterexamples (written by ``fdiv check --out tests/counterexamples``).
"""

import math
from pathlib import Path

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

from tabular_fdiv import DIVERGENCES, enumerate_trajectories, load_mdp_json
from tabular_fdiv.analysis import bounds
from tabular_fdiv.analysis.check import CLAIM_IDS, CLAIMS, check_report, evaluate_file, find_counterexample
from tabular_fdiv.occupancy import state_action_distribution
from tabular_fdiv.testing import distribution_pairs, mdp_with_policies

ALL = list(DIVERGENCES)
CEX = Path(__file__).parent / "counterexamples"


def _holds(s):
    assert s.applicable
    assert s.holds(), (s.lhs, s.rhs, s.violation())


@pytest.mark.parametrize("d", ALL)
@given(case=mdp_with_policies(n=2))
def test_theorem_1_trajectory_divergence_bounds_state_action_divergence(d, case):
    mdp, pi = case
    _holds(bounds.traj_ge_state_action(mdp, pi[0], pi[1], d))


@pytest.mark.parametrize("d", ALL)
@given(case=mdp_with_policies(n=2))
def test_corollary_trajectory_divergence_bounds_state_divergence(d, case):
    mdp, pi = case
    _holds(bounds.traj_ge_state(mdp, pi[0], pi[1], d))


@pytest.mark.parametrize("d", ALL)
@given(pq=distribution_pairs(), scale=st.floats(0.1, 10))
def test_lemma_generalised_log_sum_inequality(d, pq, scale):
    p, q = pq
    _holds(bounds.log_sum(p * scale, q, d))


@pytest.mark.parametrize("d", ALL)
@given(case=mdp_with_policies(n=2), k=st.integers(1, 4), seed=st.integers(0, 2**31))
def test_lemma_information_loss(d, case, k, seed):
    mdp, pi = case
    sa = state_action_distribution(mdp, pi).reshape(2, -1)
    channel = np.random.default_rng(seed).dirichlet(np.ones(k), size=sa.shape[1])
    _holds(bounds.information_loss(sa[0], sa[1], channel, d))


@given(case=mdp_with_policies(n=2))
def test_gap_corollary_holds_for_kl(case):
    """The gap identity is KL's chain rule; it holds for kl (other rows: pinned counterexamples)."""
    mdp, pi = case
    s = bounds.gap_identity(mdp, pi[0], pi[1], "kl")
    if s.applicable:
        _holds(s)


@given(case=mdp_with_policies(n=2))
def test_gap_weighted_by_learner_mass_holds_for_rkl(case):
    """Our corrected gap for rkl: weights Q(z) (the chain rule of KL(Q || P))."""
    mdp, pi = case
    s = bounds.gap_identity(mdp, pi[0], pi[1], "rkl", weight="q")
    if s.applicable:
        _holds(s)


@given(case=mdp_with_policies(n=1), seed=st.integers(0, 2**31))
def test_lemma_frequency_counts(case, seed):
    mdp, pi = case
    phi = np.random.default_rng(seed).normal(size=(mdp.n_states, mdp.n_actions))
    _holds(bounds.frequency_counts(mdp, pi[0], phi))


@given(case=mdp_with_policies(n=1))
def test_theorem_average_state_tally(case):
    mdp, pi = case
    _holds(bounds.state_tally(mdp, pi[0]))


@given(case=mdp_with_policies(n=2))
def test_theorem_reverse_kl_equals_T_times_expected_action_rkl(case):
    mdp, pi = case
    _holds(bounds.rkl_equality(mdp, pi[0], pi[1], "rkl"))


@given(case=mdp_with_policies(n=2))
def test_theorem_upper_bound_for_total_variation(case):
    mdp, pi = case
    _holds(bounds.triangle_upper_bound(mdp, pi[0], pi[1], "tv"))


@given(case=mdp_with_policies(n=2))
def test_dagger_chain_tv_pinsker(case):
    mdp, pi = case
    _holds(bounds.dagger_tv_chain(mdp, pi[0], pi[1]))


@given(case=mdp_with_policies(n=2))
def test_behaviour_cloning_identity_with_factor_T(case):
    mdp, pi = case
    _holds(bounds.bc_kl_identity(mdp, pi[0], pi[1]))


@pytest.mark.parametrize("d", ALL)
@given(pq=distribution_pairs(), v=st.lists(st.floats(-5, 5), min_size=6, max_size=6))
def test_variational_lower_bound(d, pq, v):
    p, q = pq
    div = DIVERGENCES[d]
    _holds(bounds.variational_lower_bound(p, q, div.g_f(np.array(v[: p.size])), d))


@pytest.mark.parametrize("d", ALL)
@given(pq=distribution_pairs())
def test_variational_lower_bound_at_the_optimum_with_zeros(d, pq):
    """phi* = f'(p/q) with its boundary values (f'(inf) where q = 0 < p, f'(0+) = -inf possibly, where
    p = 0 < q): the registry's bound rule gives D_f itself (inf included), never nan."""
    p, q = pq
    div = DIVERGENCES[d]
    s = bounds.variational_lower_bound(p, q, div.optimal_estimator(p, q), d)
    _holds(s)
    assert not math.isnan(s.rhs)
    assert s.rhs == (s.lhs if math.isinf(s.lhs) else pytest.approx(s.lhs, rel=1e-9, abs=1e-9))


@pytest.mark.parametrize("d", ALL)
def test_variational_lower_bound_outside_the_domain_is_minus_inf(d):
    div = DIVERGENCES[d]
    hi = div.f_star_domain.hi
    p, q = np.array([0.3, 0.7, 0.0]), np.array([0.5, 0.5, 0.0])
    phi = np.array([hi + 1.0 if math.isfinite(hi) else math.inf, 0.0, 1e300])  # p = q = 0 at the last
    s = bounds.variational_lower_bound(p, q, phi, d)
    assert s.rhs == -math.inf and s.holds()


@pytest.mark.parametrize("d", ALL)
@given(pq=distribution_pairs(zeros=False))
def test_variational_bound_is_tight_at_f_prime_of_the_ratio(d, pq):
    _holds(bounds.variational_tightness(*pq, d))


@given(case=mdp_with_policies(n=2))
def test_reverse_kl_ratio_upper_bound(case):
    mdp, pi = case
    _holds(bounds.rkl_ratio_upper_bound(mdp, pi[0], pi[1]))


@given(pq=distribution_pairs(), g=st.lists(st.floats(-3, 3), min_size=6, max_size=6))
def test_dre_constant_shift_lemma(pq, g):
    p, q = pq
    s = bounds.dre_constant_shift(p, q, np.array(g[: p.size]))
    if s.applicable:
        _holds(s)


def test_dre_finite_sample_theorem_by_simulation():
    s = bounds.dre_finite_sample(np.random.default_rng(5), repeats=300)
    assert s.holds() and s.lhs <= 0.1


def test_sa_tally_kernel_recovers_the_state_action_distribution(rng):
    from tabular_fdiv import random_mdp, random_policies
    mdp = random_mdp(rng, 3, 2, 3)
    pi = random_policies(rng, mdp, 1)[0]
    t = enumerate_trajectories(mdp, pi)
    K = bounds.sa_tally(mdp, t)
    assert np.allclose(t.prob[0] @ K, state_action_distribution(mdp, pi).ravel(), atol=1e-12, rtol=0)


# ------------------------------------------------- pinned counterexamples
FILES = sorted(CEX.glob("*.json"))


def test_counterexample_files_are_present():
    names = {f.name for f in FILES}
    assert "triangle-upper-bound--hellinger.json" in names
    assert "bc-kl-identity-as-printed--kl.json" in names
    assert "gap-identity--tv.json" in names


@pytest.mark.parametrize("path", FILES, ids=[f.stem for f in FILES])
def test_pinned_counterexample_breaks_the_statement(path):
    claim, div = path.stem.split("--")
    load_mdp_json(path)  # loadable with the documented format
    s = evaluate_file(claim, div, path)
    assert s.applicable and s.violation() > 1e-6, (claim, div, s.lhs, s.rhs)


def test_squared_hellinger_counterexample_respects_tv():
    """The same MDP satisfies the bound for total variation, the metric it was proved for."""
    path = CEX / "triangle-upper-bound--hellinger.json"
    assert evaluate_file("triangle-upper-bound", "tv", path).holds()
    assert evaluate_file("triangle-upper-bound", "hellinger", path).violation() > 1e-3


def test_squared_hellinger_breaks_the_triangle_inequality():
    h = DIVERGENCES["hellinger"]
    p, r, q = np.array([1.0, 0.0]), np.array([0.5, 0.5]), np.array([0.0, 1.0])
    assert h(p, q) > h(p, r) + h(r, q)


def test_check_report_lists_every_claim_and_divergence(tmp_path):
    report = check_report(cases=6, seed=1, out=tmp_path)
    ids = {c["id"] for c in report["claims"]}
    assert ids == set(CLAIM_IDS)
    for cid in CLAIM_IDS:
        tested = {c["divergence"] for c in report["claims"] if c["id"] == cid}
        assert tested == {None if d == "-" else d for d in CLAIMS[cid].tested}
    failing = [c for c in report["claims"] if not c["holds"]]
    assert failing and all(c["counterexample"] and Path(c["counterexample"]).exists() for c in failing)
    for c in report["claims"]:
        assert set(c) >= {"id", "statement", "divergence", "cases", "holds", "max_violation", "min_slack",
                          "counterexample"}


def test_counterexample_search_is_seeded():
    a = find_counterexample(CLAIMS["bc-kl-identity-as-printed"], "kl", seed=3)
    b = find_counterexample(CLAIMS["bc-kl-identity-as-printed"], "kl", seed=3)
    assert a is not None and a.mdp.P.tobytes() == b.mdp.P.tobytes() and a.mdp.horizon >= 2
    assert find_counterexample(CLAIMS["traj-ge-state-action"], "kl", seed=3, tries_per_size=5) is None


def test_gap_identity_inf_minus_inf_is_not_applicable():
    import tabular_fdiv as tf
    P = np.ones((1, 2, 1))
    mdp = tf.FiniteMDP(P, np.ones(1), 2)
    s = bounds.gap_identity(mdp, np.array([[1.0, 0.0]]), np.array([[0.0, 1.0]]), "kl")
    assert not s.applicable
    assert math.isinf(DIVERGENCES["kl"](np.array([1.0, 0.0]), np.array([0.0, 1.0])))
