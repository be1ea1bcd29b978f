"""H3's exact basins of attraction: against the flow integrated from a fine grid of initial angles and a
brute-force scan of the landscape; the three outcomes; Wilson intervals; a reading change flips a verdict."""

import math

import numpy as np
import pytest
from scipy.special import softmax

from tabular_fdiv import bandit, gridworld
from tabular_fdiv.errors import FdivError
from tabular_fdiv.parametric import gradient, objective
from tabular_fdiv.paper import figures as F
from tabular_fdiv.paper.h3 import (OUTCOMES, SLICE_LABEL, exact_basins, h3_basin_study, h3_experiment,
                                   landscape_slice, outcome, wilson_interval, with_learner)

# (problem, divergence, mapping, learner): three minima (acb, softmax executed, RKL), the literal reading,
# and the gridworld slice's four KL minima.
CASES = [(bandit, "rkl", "acb", "softmax"), (bandit, "kl", "abc", "softmax"), (gridworld, "kl", None, "noisy")]


def _wrap(x):
    return np.mod(np.asarray(x) + math.pi, 2 * math.pi) - math.pi


def _setup(make, mapping, learner):
    pb = with_learner(make(), learner)
    fam = pb.family(mapping=mapping)
    lift, k, label = landscape_slice(pb, fam)
    return pb, fam, lift, k, label


@pytest.mark.parametrize("make, key, mapping, learner", CASES)
def test_basins_match_the_flow_from_a_fine_grid(make, key, mapping, learner):
    """Gradient descent with a step below 1/max|J''| is a monotone map of the circle with the critical points as
    its only fixed points, so it ends where the flow ends: every initial angle must reach its basin's minimum."""
    b = exact_basins(make(), key, mapping=mapping, learner=learner)
    pb, fam, lift, k, _ = _setup(make, mapping, learner)
    fine = np.linspace(-math.pi, math.pi, 4001)
    g = gradient(pb, fam, lift(fine), key)[:, k]
    h = 0.8 / np.max(np.abs(np.diff(g) / np.diff(fine)))
    n = 300 if make is bandit else 120
    x0 = -math.pi + 2 * math.pi * (np.arange(n) + 0.31) / n
    x = x0.copy()
    for _ in range(6000):
        gx = gradient(pb, fam, lift(x), key)[:, k]
        x = x - h * gx
        if np.max(np.abs(gx)) < 1e-11:
            break
    ends = _wrap(x)
    predicted = b.basin_of(x0)
    assert np.all(predicted >= 0)
    targets = np.array([b.minima[i].theta for i in predicted])
    assert np.max(np.abs(_wrap(ends - targets))) < 1e-9
    for i, m in enumerate(b.minima):  # the grid's fractions approach the exact shares
        assert abs(np.mean(predicted == i) - m.share) <= 2.0 / n


@pytest.mark.parametrize("make, key, mapping, learner", CASES)
def test_critical_points_match_a_brute_force_scan(make, key, mapping, learner):
    b = exact_basins(make(), key, mapping=mapping, learner=learner)
    pb, fam, lift, k, _ = _setup(make, mapping, learner)
    fine = np.linspace(-math.pi, math.pi, 40000 if make is bandit else 8000, endpoint=False)
    step = fine[1] - fine[0]
    v = objective(pb, fam, lift(fine), key)
    brute_min = fine[(v < np.roll(v, 1)) & (v <= np.roll(v, -1))]
    brute_max = fine[(v > np.roll(v, 1)) & (v >= np.roll(v, -1))]
    assert len(brute_min) == len(b.minima) and len(brute_max) == len(b.maxima)
    for exact, brute in ((sorted(m.theta for m in b.minima), sorted(brute_min)), (sorted(b.maxima), sorted(brute_max))):
        assert np.max(np.abs(_wrap(np.array(exact) - np.array(brute)))) <= step
    crit = np.array([m.theta for m in b.minima] + list(b.maxima))
    assert np.max(np.abs(gradient(pb, fam, lift(crit), key)[:, k])) < 1e-10
    values = objective(pb, fam, lift(np.array([m.theta for m in b.minima])), key)
    assert np.allclose(values, [m.value for m in b.minima], rtol=0, atol=1e-15)
    assert min(m.value for m in b.minima) <= v.min() + 1e-12  # no grid point below the least minimum


def test_shares_sum_to_one_and_each_basin_is_the_arc_between_two_maxima():
    grid_readings = {"learner": ("softmax", "noisy"), "noise": ("uniform",), "eps": (0.14,)}
    for study in (h3_basin_study("bandit"), h3_basin_study("gridworld", readings=grid_readings)):
        for row in study["rows"]:
            for cell in row["divergences"].values():
                assert sum(cell[o] for o in OUTCOMES) == pytest.approx(1.0, abs=1e-12)
    b = exact_basins(bandit(), "rkl", mapping="acb", learner="softmax")
    assert sum(m.share for m in b.minima) == pytest.approx(1.0, abs=1e-12)
    for m in b.minima:
        assert m.lo in b.maxima and m.hi in b.maxima
        assert m.share == pytest.approx(((m.hi - m.lo) % (2 * math.pi)) / (2 * math.pi), abs=1e-15)


def test_outcome_classes_on_known_policies():
    pb = bandit()
    A, B, M = pb.policies.pi
    assert outcome(pb, A)["outcome"] == "collapsed" and outcome(pb, B)["mode"] == "b"
    assert outcome(pb, M)["outcome"] == "interpolating"
    assert outcome(pb, pb.expert)["outcome"] == "balanced"
    assert outcome(pb, np.array([[0.54, 0.38, 0.08]]))["outcome"] == "balanced"  # share > 1/2, plays both modes
    for pi in (A, M, pb.expert):
        assert outcome(pb, pi)["share"] == pytest.approx(pb.classify(pi)[2], abs=1e-15)
    g = gridworld()
    up = np.zeros((g.mdp.n_states, 4))
    up[:, 0] = 1.0  # straight up through the centre
    assert outcome(g, up)["outcome"] == "interpolating"
    # softmax executed, mapping acb: the minimum at theta = pi plays a and b equally (mirror symmetry) and
    # the two collapsed minima are mirror images with equal basins
    b = exact_basins(bandit(), "rkl", mapping="acb", learner="softmax")
    kinds = sorted((m.outcome, round(abs(m.theta), 9)) for m in b.minima)
    assert [k for k, _ in kinds] == ["balanced", "collapsed", "collapsed"]
    col = [m for m in b.minima if m.outcome == "collapsed"]
    assert col[0].share == pytest.approx(col[1].share, abs=1e-12)
    assert {col[0].mode, col[1].mode} == {"a", "b"}


def test_learner_reading_executes_the_softmax():
    pb = bandit()
    fam = with_learner(pb, "softmax").family(mapping="acb")
    th = np.array([0.3])
    assert np.array_equal(fam.policy(th)[0], softmax(fam.sharpness * (np.cos(fam.offsets[0] - th) + 1.0)))
    assert with_learner(pb, "noisy") is pb
    with pytest.raises(FdivError, match="learner: unknown reading"):
        with_learner(pb, "both")


def test_wilson_interval_closed_form():
    z = 1.959963984540054
    for k, n in ((0, 10), (5, 10), (3, 7), (20, 20)):
        c = (k + z * z / 2) / (n + z * z)
        h = z / (n + z * z) * math.sqrt(k * (n - k) / n + z * z / 4)
        assert wilson_interval(k, n) == (pytest.approx(max(0, c - h), abs=1e-15),
                                         pytest.approx(min(1, c + h), abs=1e-15))
    lo, hi = wilson_interval(5, 10)
    assert lo == pytest.approx(0.2365931, abs=1e-7) and hi == pytest.approx(0.7634069, abs=1e-7)
    assert wilson_interval(0, 10)[1] == pytest.approx(0.2775328, abs=1e-7)
    assert wilson_interval(0, 0) == (0.0, 1.0)


def test_the_wilson_example_the_h3_page_quotes():
    """docs/reproduce/h3.md: "with 50 seeds ... a collapsed share of 40% has an interval of about [28%, 54%]"."""
    from pathlib import Path

    page = " ".join((Path(__file__).parents[1] / "docs" / "reproduce" / "h3.md").read_text().split())
    n = 50
    k = round(0.4 * n)
    lo, hi = wilson_interval(k, n)
    assert (f"with {n} seeds on the bandit a collapsed share of {k / n:.0%} has an interval of about "
            f"[{lo:.0%}, {hi:.0%}]") in page


def test_a_reading_change_flips_the_verdict():
    base = {"mapping": ("acb",), "learner": ("softmax",), "noise": ("uniform",), "eps": (0.28,)}
    assert h3_basin_study("bandit", readings=base)["claims"]["h3-collapse"]["verdict"] == "holds"
    noisy = dict(base, learner=("noisy",))
    assert h3_basin_study("bandit", readings=noisy)["claims"]["h3-collapse"]["verdict"] == "does not hold"
    both = dict(base, learner=("softmax", "noisy"))
    v = h3_basin_study("bandit", readings=both)["claims"]["h3-collapse"]
    assert v["verdict"] == "holds under the default reading"
    assert v["readings"] == {"total": 2, "holds": 1, "decided": 2, "ties": 0}
    v = h3_basin_study("bandit", readings=dict(base, learner=("noisy", "softmax")))["claims"]["h3-collapse"]
    assert v["verdict"] == "partly"


def test_gridworld_study_is_labelled_a_slice():
    study = h3_basin_study("gridworld", readings={"learner": ("noisy",), "noise": ("uniform",), "eps": (0.14,)})
    assert study["slice"] == SLICE_LABEL
    assert exact_basins(bandit(), "kl").slice is None


def test_sampled_runs_report_wilson_intervals_and_the_graded_statistic():
    res = h3_experiment(bandit(), algos=("rkl-vim",), seeds=4, iterations=5, samples=40, exact=False,
                        learner="softmax", mapping="acb")
    r = res["rkl-vim"]
    k = sum(bool(f["collapsed"]) for f in r["final"])
    assert r["collapsed_ci"] == wilson_interval(k, 4)
    assert r["collapsed_ci"][0] <= r["collapsed"] <= r["collapsed_ci"][1]
    assert r["mean_share"] == pytest.approx(np.mean([f["share"] for f in r["final"]]), abs=1e-15)
    assert sum(r["outcomes"].values()) == pytest.approx(1.0)
    exact = h3_experiment(bandit(), algos=("kl-vim",), seeds=3, iterations=5)["kl-vim"]
    assert set(exact["outcomes"]) == set(OUTCOMES) and exact["mean_share_ci"][0] <= exact["mean_share"]


def test_basins_figure_draws_the_shares():
    study = h3_basin_study("bandit", readings={"mapping": ("abc", "acb"), "learner": ("softmax",),
                                               "noise": ("uniform",), "eps": (0.28,)})
    fig = F.h3_basins_figure([study])
    ax = fig.axes[0]
    heights = [p.get_height() for p in ax.patches]
    expected = [row["divergences"]["rkl"][o] for o in OUTCOMES for row in study["rows"]]
    assert heights == pytest.approx(expected, abs=1e-15)
    assert len(fig.axes) == 3


def test_exact_f_vim_ends_in_the_predicted_basins():
    """The algorithm itself (exact f-VIM, discriminator and policy steps) from a grid of angles ends at the minimum
    of the basin each angle lies in, except next to a maximum: its discriminator starts at V = 0, so its first
    steps are not the exact gradient (an angle 0.0025 past a maximum crosses it)."""
    from tabular_fdiv.analysis.learning import f_vim_exact_batch

    b = exact_basins(bandit(), "rkl", mapping="acb", learner="softmax")
    x0 = -math.pi + 2 * math.pi * (np.arange(60) + 0.31) / 60
    final, _, _ = f_vim_exact_batch(with_learner(bandit(), "softmax"), "rkl", x0[:, None], iterations=300,
                                    mapping="acb")
    targets = np.array([b.minima[i].theta for i in b.basin_of(x0)])
    far = np.min(np.abs(_wrap(x0[:, None] - np.array(b.maxima)[None])), axis=1) > 0.05
    assert far.sum() >= 55
    assert np.max(np.abs(_wrap(final[far, 0] - targets[far]))) < 1e-9
