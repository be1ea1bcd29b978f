"""Parameterised policies, exact gradients against finite differences, landscapes and the algorithms."""

import math
from pathlib import Path

import numpy as np
import pytest

from tabular_fdiv import DIVERGENCES, FdivError, bandit, gridworld
from tabular_fdiv.analysis.learning import ALGORITHMS, landscape, train
from tabular_fdiv.paper.h3 import h3_experiment
from tabular_fdiv.parametric import gradient, objective

SMOOTH = [k for k in DIVERGENCES if k != "tv"]  # tv has kinks where p = q


def central(f, x, i, h=1e-4):
    """Five-point central difference along coordinate i: error O(h^4), about 1e-12 here."""
    e = np.zeros(x.shape[-1])
    e[i] = h
    return (-f(x + 2 * e) + 8 * f(x + e) - 8 * f(x - e) + f(x - 2 * e)) / (12 * h)


def test_bandit_family_is_the_papers_formula():
    b = bandit(eps=0.0, noise="none")
    fam = b.family()
    th = 0.3
    V = np.array([math.cos(-th - math.pi / 4), math.cos(th), math.cos(-th + math.pi / 4)])
    want = np.exp(2.5 * (V + 1)) / np.exp(2.5 * (V + 1)).sum()
    assert np.allclose(fam.policy(np.array([th]))[0], want, atol=1e-15)
    # the other reading puts the interpolating action c between the two modes
    alt = b.family(mapping="acb").policy(np.array([th]))[0]
    assert np.allclose(alt, want[[0, 2, 1]], atol=1e-15)


def test_gridworld_family_is_the_papers_formula():
    g = gridworld(eps=0.0, noise="none")
    fam = g.family()
    th = np.linspace(-1, 1, fam.dim)
    pi = fam.policy(th)
    k = 3
    V = np.cos(np.array([0, math.pi / 2, math.pi, -math.pi / 2]) - th[k])
    want = np.exp(2.5 * (V + 1)) / np.exp(2.5 * (V + 1)).sum()
    assert np.allclose(pi[fam.free[k]], want, atol=1e-15)
    assert np.allclose(pi[1], 0.25)  # terminal fixed


def _two_paths():
    """The example file with a full-support expert (so every divergence is finite), under uniform noise 0.1."""
    import json

    from tabular_fdiv import load_problem

    doc = json.loads((Path(__file__).resolve().parents[1] / "examples" / "two_paths.json").read_text())
    doc["policies"]["expert"] = [[0.5, 0.5], [0.8, 0.2], [0.5, 0.5]]
    return load_problem(doc, eps=0.1)


@pytest.mark.parametrize("env", ["bandit", "gridworld", "file"])
@pytest.mark.parametrize("d", SMOOTH)
def test_state_action_gradient_matches_central_differences(env, d):
    """The cosine families and the per-state softmax family (a JSON file) against finite differences."""
    pb = bandit() if env == "bandit" else gridworld(horizon=4) if env == "gridworld" else _two_paths()
    fam = pb.family()
    th = np.random.default_rng(3).uniform(-3, 3, size=(2, fam.dim))
    g = gradient(pb, fam, th, d)
    for i in range(fam.dim):
        num = central(lambda x: objective(pb, fam, x, d), th, i)
        assert np.allclose(g[:, i], num, rtol=1e-7, atol=1e-10)


@pytest.mark.parametrize("env", ["gridworld", "file"])
@pytest.mark.parametrize("d", ["kl", "rkl", "jeffreys"])  # every record with a chain-rule recursion
def test_trajectory_gradient_matches_central_differences(env, d):
    pb = gridworld(horizon=5) if env == "gridworld" else _two_paths()
    fam = pb.family()
    th = np.random.default_rng(4).uniform(-3, 3, size=fam.dim)
    g = gradient(pb, fam, th, d, level="trajectory")
    for i in range(fam.dim):
        num = central(lambda x: objective(pb, fam, x, d, level="trajectory"), th, i)
        assert g[i] == pytest.approx(num, rel=1e-7, abs=1e-10)


def test_landscape_minima_are_local_minima():
    res = landscape(bandit(), points=360)
    fam = bandit().family()
    for key, mins in res.local_minima.items():
        assert mins
        for m in mins:
            x = m["theta"]
            v = float(objective(bandit(), fam, np.array([x]), key))
            assert v == pytest.approx(m["value"], abs=1e-12)
            for dx in (1e-3, -1e-3):
                assert float(objective(bandit(), fam, np.array([x + dx]), key)) >= v - 1e-12
            assert abs(float(gradient(bandit(), fam, np.array([x]), key)[0])) < 1e-5
            assert m["kind"] in ("collapsed", "covering")


def test_collapse_definition():
    b = bandit()
    assert b.classify(np.array([[0.6, 0.3, 0.1]]))[:2] == (True, "a")
    assert b.classify(np.array([[0.4, 0.4, 0.2]]))[0] is False
    g = gridworld()
    right = g.policies.pi[g.policies.index("RTL/UUU/URU")]
    c, mode, share = g.classify(right)
    assert c and mode == "right" and share > 0.8


@pytest.mark.parametrize("algo", ALGORITHMS)
@pytest.mark.parametrize("env", ["bandit", "gridworld"])
def test_every_algorithm_runs_seeded_and_records_exact_curves(algo, env):
    pb = bandit() if env == "bandit" else gridworld()
    a = train(pb, algo, iterations=15, samples=200, seed=7)
    b = train(pb, algo, iterations=15, samples=200, seed=7)
    assert len(a.history) == 16 and a.policies.shape[0] == 16
    assert np.array_equal(a.final_policy, b.final_policy)
    assert np.allclose(a.final_policy.sum(axis=-1), 1.0)
    assert all(math.isfinite(v) for h in a.history for v in h["divergences"].values())


@pytest.mark.parametrize("algo", ["kl-vim", "rkl-vim", "js-vim"])
def test_exact_f_vim_decreases_its_divergence(algo):
    b = bandit()
    r = train(b, algo, iterations=150, seed=2, exact=True, init=1.0)
    key = algo.split("-")[0]
    start, end = r.history[0]["divergences"][key], r.history[-1]["divergences"][key]
    assert end < start


def test_exact_rkl_ivim_reaches_a_stationary_point_of_trajectory_rkl():
    b = bandit()
    r = train(b, "rkl-ivim", iterations=400, seed=0, exact=True, init=2.0)
    fam = b.family()
    g = gradient(b, fam, r.theta, "rkl", level="trajectory")
    assert abs(float(g[0])) < 1e-3


def test_bc_converges_to_the_likelihood_maximiser():
    g = gridworld()
    r = train(g, "bc", iterations=2000, seed=0, exact=True)
    fam = g.family()
    assert np.max(np.abs(gradient(g, fam, r.theta, "kl", level="trajectory"))) < 1e-3


def test_interactive_dre_reports_the_theorem_quantities():
    g = gridworld()
    r = train(g, "dre", iterations=8, samples=2000, seed=1)
    ex = r.extras
    assert ex["gamma"] >= 0 and ex["c"] > 0
    assert ex["best_rkl"] <= ex["bound"]
    assert len(ex["rkl_per_iteration"]) == 8


def test_h3_experiment_counts_collapses():
    res = h3_experiment(bandit(), algos=("rkl-vim", "kl-vim"), seeds=4, iterations=50)
    for algo, r in res.items():
        assert r["runs"] == 4 and 0 <= r["collapsed"] <= 1
        assert sum(r["modes"].values()) == round(r["collapsed"] * 4)


@pytest.mark.parametrize("kwargs, match", [({"algo": "gail"}, "unknown algorithm 'gail'"),
                                           ({"algo": "bc", "iterations": 0}, "iterations: must be >= 1")])
def test_train_bad_input(kwargs, match):
    algo = kwargs.pop("algo")
    with pytest.raises(FdivError, match=match):
        train(bandit(), algo, **kwargs)


def test_mapping_must_be_a_permutation():
    with pytest.raises(FdivError, match="mapping: must be a permutation"):
        bandit().family(mapping="abd")
