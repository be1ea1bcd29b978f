"""The statements added to ``fdiv check`` (issue 13, item 3), each against a closed form or brute force."""

import math
from pathlib import Path

import numpy as np
import pytest

from tabular_fdiv.analysis import bounds
from tabular_fdiv.analysis.check import CLAIMS, evaluate_file, mismatch_cases, problem_cases, run_checks
from tabular_fdiv.divergences import get_divergence
from tabular_fdiv.problems.bandit import bandit
from tabular_fdiv.problems.random_mdps import random_mdp, random_policies
from tabular_fdiv.errors import FdivError
from tabular_fdiv.occupancy import enumerate_trajectories, state_distribution
from tabular_fdiv.trajectory import dp_divergence

CEX = Path(__file__).parent / "counterexamples"
LOG2 = math.log(2.0)


def _pqv(seed=0, n=6):
    rng = np.random.default_rng(seed)
    return rng.dirichlet(np.ones(n)), rng.dirichlet(np.ones(n)), rng.normal(scale=2.0, size=n)


# ------------------------------------------------------------ f-VIM objectives
def test_fil_objective_matches_table_fdiv_by_hand():
    p, q, V = _pqv()
    D = 1 / (1 + np.exp(-V))
    by_hand = {"kl": p @ V - q @ np.exp(V - 1),
               "rkl": p @ (-np.exp(V)) - q @ (-1 - np.log(np.exp(V))),
               "js": p @ (LOG2 - np.log1p(np.exp(-V))) - q @ (-np.log(2 - np.exp(LOG2 - np.log1p(np.exp(-V))))),
               "gan": p @ np.log(D) + q @ np.log(1 - D)}
    for k, v in by_hand.items():
        assert abs(bounds.vim_objective(p, q, V, k) - v) < 1e-10, k
        assert bounds.vim_derived(p, q, V, k).holds()


def test_printed_rkl_is_fil_in_minus_v_and_printed_js_has_the_sign_error():
    p, q, V = _pqv(1)
    assert abs(bounds.vim_objective_printed(p, q, V, "rklvim") - (bounds.vim_objective(p, q, -V, "rkl") - 1)) < 1e-10
    assert not bounds.vim_as_printed(p, q, V, 2 * V, "rkl").holds()
    assert bounds.vim_as_printed(p, q, V, 2 * V, "rkl", negate=True).holds()
    assert bounds.vim_as_printed(p, q, V, 2 * V, "kl").holds()
    # (jsvim) = (gail) = E_p log D - E_q log(1 - D): fil's E_q term with its sign flipped
    D = 1 / (1 + np.exp(-V))
    assert abs(bounds.vim_objective_printed(p, q, V, "jsvim") - (p @ np.log(D) - q @ np.log(1 - D))) < 1e-10
    assert not bounds.vim_as_printed(p, q, V, 2 * V, "js").holds()
    assert not bounds.gail_as_printed(p, q, V, 2 * V).holds()


def test_printed_js_objective_is_unbounded_while_js_is_at_most_2_log_2():
    p, q, _ = _pqv(2)
    js = get_divergence("js")(p, q)
    assert js <= 2 * LOG2
    for t in (10.0, 40.0, 400.0):  # log(1 + e^t) - log(1 + e^-t) -> t
        val = bounds.vim_objective_printed(p, q, np.full(p.size, t), "jsvim")
        assert abs(val - (math.log1p(math.exp(-t)) * -1 + t + math.log1p(math.exp(-t)))) < 1e-9
    s = bounds.vim_printed_lower_bound(p, q, np.outer([1.0, 40.0], np.ones(p.size)), "js")
    assert s.violation() > 0.5
    assert bounds.vim_printed_lower_bound(p, q, np.outer([1.0, 40.0, -40.0], np.ones(p.size)), "kl").holds()


def test_js_vim_is_gail_up_to_2_log_2():
    p, q, V = _pqv(3)
    gap = bounds.vim_objective(p, q, V, "js") - bounds.vim_objective(p, q, V, "gan")
    assert abs(gap - 2 * LOG2) < 1e-12
    assert bounds.js_vim_is_gail(p, q, V).holds()
    with pytest.raises(FdivError, match="objective"):
        bounds.vim_objective_printed(p, q, V, "fvim")


# ------------------------------------------------------------------ i-VIM
def test_ivim_optimum_against_pointwise_brute_force():
    rng = np.random.default_rng(4)
    mdp = random_mdp(rng, 3, 3, 3)
    expert, learner = random_policies(rng, mdp, 2)
    v_star = bounds.ivim_optimal_estimator(expert, learner)
    rho = state_distribution(mdp, learner)
    grid = np.linspace(-8, 8, 160001)
    for s in range(3):
        for a in range(3):  # argmax_v rho (-pi* e^v + pi v), on a grid of step 1e-4
            j = rho[s] * (-expert[s, a] * np.exp(grid) + learner[s, a] * grid)
            assert abs(grid[np.argmax(j)] - v_star[s, a]) < 2e-4
    assert bounds.ivim_optimum(mdp, expert, learner, rng.normal(size=(4, 3, 3))).holds()
    j_star = bounds.ivim_objective(mdp, expert, learner, v_star)
    assert abs(mdp.horizon * (j_star + 1) - dp_divergence(mdp, expert, learner, "rkl")) < 1e-10
    assert bounds.ivim_optimal_value(mdp, expert, learner).holds()


def test_ivim_with_learner_zeros_and_unbounded_case():
    b = bandit(noise="none")
    expert, learner = b.expert, b.policies.pi[0]  # A = (1, 0, 0): V* = -inf on b and c
    s = bounds.ivim_optimal_value(b.mdp, expert, learner)
    assert s.applicable and abs(s.lhs - LOG2) < 1e-12 and s.holds()
    M = b.policies.pi[2]  # M plays c, which the expert never does: sup J = inf
    assert not bounds.ivim_optimum(b.mdp, expert, M, np.zeros((1, 1, 3))).applicable


# ------------------------------------------------------------------ DAgger
def test_dagger_bound_by_hand():
    rng = np.random.default_rng(5)
    mdp = random_mdp(rng, 2, 2, 2)
    expert = random_policies(rng, mdp, 1)[0]
    its = random_policies(rng, mdp, 3)
    rho = state_distribution(mdp, its)
    loss = [sum(rho[i, s] * np.sum(expert[s] * np.log(expert[s] / its[i, s])) for s in range(2)) for i in range(3)]
    best = int(np.argmin(loss))
    s = bounds.dagger_no_regret_bound(mdp, expert, its)
    assert np.allclose(s.rhs, [2 * math.sqrt(np.mean(loss)), np.mean(loss)], atol=1e-12)
    assert abs(s.lhs[1] - loss[best]) < 1e-12
    t = enumerate_trajectories(mdp, np.stack([expert, its[best]]))
    assert abs(s.lhs[0] - 0.5 * np.abs(t.prob[0] - t.prob[1]).sum()) < 1e-12 and s.holds()


# -------------------------------------------------------------- Algorithm 3
def test_dre_guarantee_on_the_issues_run():
    case = next(c for c in problem_cases(0) if c.label.startswith("bandit") and c.run["samples"] == 100_000
                and c.rng_seed == 0)
    e = case.trained("dre").extras
    assert abs(e["best_rkl"] - 0.3278954811) < 1e-9 and abs(e["bound"] - 0.1804745866) < 1e-9
    limit = CLAIMS["dre-guarantee-limit"].evaluate(case, "rkl")
    assert limit.lhs == e["best_rkl"] and abs(limit.rhs - e["bound"]) < 1e-12 and not limit.holds()
    realised = CLAIMS["dre-guarantee"].evaluate(case, "rkl")
    assert abs(realised.rhs - e["bound_with_regret"]) < 1e-12 and realised.holds()
    assert not CLAIMS["dre-ftl-no-regret"].evaluate(case, "-").holds()
    assert not bounds.dre_guarantee(0.1, 1, 0.0, 0.0, 0.0, None).applicable


def test_no_regret_rule_on_known_rates():
    n = np.arange(1, 41)
    assert not bounds.no_regret(0.5 * n / n).holds()  # R_n = n / 2: linear
    assert bounds.no_regret(np.sqrt(n) / n).holds()
    assert bounds.no_regret(3.0 / n).holds()  # bounded regret
    assert bounds.no_regret(-1.0 / n).holds()
    assert not bounds.no_regret(n ** -0.1).holds()  # R_n = n^0.9
    assert not bounds.no_regret(np.ones(3)).applicable


# ----------------------------------------------------- uniform convergence
def test_uniform_convergence_range_is_1_over_c2_plus_2_over_c():
    c = np.array([0.05, 0.1, 0.5, 1.0])
    s = bounds.dre_v_range(c)
    assert np.allclose(s.lhs, 1 / c**2 + 2 / c, rtol=1e-12) and not s.holds()
    with pytest.raises(FdivError, match="c:"):
        bounds.dre_v_range(np.array([0.0]))


def test_uniform_convergence_deviation_by_brute_force():
    s = bounds.dre_uniform_convergence(np.random.default_rng(6), samples=50, class_size=4, repeats=20)
    rng = np.random.default_rng(6)  # the same draws, in the same order
    c, Z = 0.1, 5
    p = c + (1 - c * Z) * rng.dirichlet(np.ones(Z))
    q = c + (1 - c * Z) * rng.dirichlet(np.ones(Z))
    G = np.vstack([p / q, rng.uniform(-1 / c, 1 / c, size=(3, Z))])
    x, y = rng.choice(Z, size=(20, 50), p=q), rng.choice(Z, size=(20, 50), p=p)
    dev = [max(abs(np.mean(g[x[r]] ** 2 - 2 * g[y[r]]) - (q @ g**2 - 2 * p @ g)) for g in G) for r in range(20)]
    assert abs(s.lhs - np.quantile(dev, 0.9)) < 1e-10
    assert abs(s.rhs - (2 / c**2) * math.sqrt(math.log(2 * 4 / 0.1) / 50)) < 1e-12 and s.holds()


# ---------------------------------------------------------- support mismatch
def test_support_mismatch_on_the_bandit_without_noise():
    case = mismatch_cases(0)[0]  # expert (1/2, 1/2, 0) vs A = (1, 0, 0)
    p, q = case.sa()
    f = lambda u: -(u + 1) * math.log((1 + u) / 2) + u * math.log(u)  # noqa: E731 (table fdiv's JS)
    js = 1.0 * f(0.5) + 0.5 * LOG2  # q f(p/q) on a, plus p(b) f'(inf) with f'(inf) = log 2
    s = bounds.support_mismatch_estimator_gap(p, q, "js")
    assert abs(s.lhs - js) < 1e-12 and abs(s.rhs - js) < 1e-12
    assert not bounds.support_mismatch_infinite(p, q, "js").holds() and js <= 2 * LOG2
    assert bounds.support_mismatch_infinite(p, q, "kl").holds()
    assert not bounds.support_mismatch_infinite(q, q, "kl").applicable


# ------------------------------------------------------------- the records
def test_verdicts_come_from_the_sides():
    res = {(r.claim.id, r.divergence): r.holds for r in
           run_checks(["vim-objective-as-printed", "vim-printed-lower-bound", "js-vim-is-gail",
                       "support-mismatch-infinite", "support-mismatch-js-finite", "dre-uniform-convergence-range"],
                      cases=8, seed=0)}
    assert res[("vim-objective-as-printed", "kl")] and not res[("vim-objective-as-printed", "rkl")]
    assert not res[("vim-objective-as-printed", "js")] and not res[("vim-printed-lower-bound", "js")]
    assert res[("vim-printed-lower-bound", "rkl")] and res[("js-vim-is-gail", "js")]
    assert res[("support-mismatch-infinite", "kl")] and not res[("support-mismatch-infinite", "js")]
    assert res[("support-mismatch-js-finite", "js")] and not res[("support-mismatch-js-finite", "kl")]  # section 5
    assert CLAIMS["support-mismatch-infinite"].claimed_for == ("kl",)  # section 5 says JS stays finite
    assert "notation" in CLAIMS["vim-objective-as-printed"].remarks["rkl"]
    assert not res[("dre-uniform-convergence-range", "-")]


def test_problem_counterexample_file_reproduces_the_run():
    path = CEX / "dre-guarantee-limit--rkl.json"
    s = evaluate_file("dre-guarantee-limit", "rkl", path)
    case = next(c for c in problem_cases(0) if c.label.startswith("bandit") and c.run["samples"] == 100_000
                and c.rng_seed == 1)
    direct = CLAIMS["dre-guarantee-limit"].evaluate(case, "rkl")
    assert s.lhs == direct.lhs and s.rhs == direct.rhs and s.violation() > 0.1
