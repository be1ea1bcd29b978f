"""Every figure function on small data (Agg, no pyplot): it draws the library's numbers; reproduce --quick."""

from pathlib import Path

import numpy as np

from tabular_fdiv import bandit, gridworld
from tabular_fdiv.analysis.evaluate import evaluate_class
from tabular_fdiv.analysis.learning import landscape
from tabular_fdiv.paper import figures as F
from tabular_fdiv.paper.experiments import dagger_counterexample, steering_fits
from tabular_fdiv.paper.h1 import sweep_bandit
from tabular_fdiv.paper.readings import VERDICTS
from tabular_fdiv.paper.h2 import h2_experiment
from tabular_fdiv.paper.reproduce import FIGURE_IDS


def _lines(fig):
    return [line for ax in fig.axes for line in ax.get_lines()]


def test_steering_and_cartoon_plot_the_fits():
    fit = steering_fits()
    fig = F.steering_figure(fit)
    ys = [line.get_ydata() for line in _lines(fig)]
    assert any(np.array_equal(y, fit.expert) for y in ys)
    for q in fit.learners.values():
        assert any(np.array_equal(y, q) for y in ys)
    assert fit.crash["kl"] > fit.crash["rkl"]  # KL's learner sits on the obstacle
    fig2 = F.cartoon_figure(fit)
    assert len(fig2.axes) == 3


def test_control_noise_plots_the_sweep():
    sw = sweep_bandit(np.linspace(0.05, 0.45, 5), divergences="rkl,js,kl")
    values = {k: {name: sw.values[k][:, j] for j, name in enumerate(sw.names)} for k in sw.values}
    fig = F.control_noise_figure(sw.eps, values, sw.optimal)
    assert len(fig.axes) == 3
    ax = fig.axes[0]
    assert np.array_equal(ax.get_lines()[0].get_ydata(), sw.values["rkl"][:, 0])
    optimum = ax.collections[0].get_offsets()[:, 1]
    assert np.allclose(optimum, sw.values["rkl"].min(axis=1))


def test_h2_figure_plots_normalised_values_and_highlights_preferred():
    res = h2_experiment(bandit(), samples=200, repeats=5, seed=0)
    fig = F.h2_figure(res.true, {k: res.mean(k) for k in res.divergences}, res.preferred)
    ax = fig.axes[0]
    pts = np.concatenate([c.get_offsets() for c in ax.collections])
    t = res.true["kl"]
    assert np.allclose(np.sort(pts[:, 0]), np.sort(t / t.max()))
    assert len(ax.collections[1].get_offsets()) == len(res.preferred["kl"])


def test_grid_figures_and_table1():
    g = gridworld()
    b = bandit()
    r = evaluate_class(g, divergences="rkl,js,kl")
    rb = evaluate_class(b, divergences="rkl,js,kl")
    h1 = {"bandit": {k: b.policies.pi[rb.optimal[k]] for k in rb.optimal},
          "gridworld": {k: g.policies.pi[r.optimal[k]] for k in r.optimal}}
    fig = F.table1_figure(h1, h1, g.settings.to_dict())
    assert len(fig.axes) == 12
    bars = [p.get_height() for p in fig.axes[0].patches]
    assert np.allclose(bars, h1["bandit"]["rkl"][0])
    assert F.gridworld_figure(g.settings.to_dict()).axes and F.grid_policy_figure(g.expert, g.settings.to_dict()).axes
    from tabular_fdiv.trajectory import sample_trajectories
    states, _ = sample_trajectories(g.mdp, g.expert, 5, np.random.default_rng(0))
    fig = F.rollouts_figure(list(states), g.settings.to_dict())
    assert len(fig.axes[0].get_lines()) == 5
    assert F.bandit_expert_figure(np.array([0.5, 0.5, 0]), b.expert[0]).axes


def test_dagger_and_landscape_figures():
    ex = dagger_counterexample()
    fig = F.dagger_figure(ex)
    heights = [p.get_height() for p in fig.axes[0].patches]
    assert np.allclose(heights, [ex.dagger_tv["leaves"], ex.dagger_tv["stays"], ex.rkl["leaves"], ex.rkl["stays"]])
    L = landscape(bandit(), points=90)
    fig = F.landscape_figure(L.theta, L.values, L.local_minima)
    assert np.array_equal(fig.axes[0].get_lines()[0].get_ydata(), L.values["rkl"])
    curves = {"Hopper-v5": {"rkl": (np.arange(3), np.ones(3), np.zeros(3))}}
    fig = F.mujoco_figure(curves, {"Hopper-v5": (3.0, 0.5)})
    titles = [ax.get_title() for ax in fig.axes]
    assert titles == ["Ant", "Hopper-v5", "HalfCheetah", "Humanoid", "Reacher", "Walker2d"]  # the paper's six
    hopper = fig.axes[1]
    assert [ln.get_label() for ln in hopper.get_lines()] == ["RKL-VIM", "expert", "random"]
    assert hopper.get_lines()[1].get_ydata()[0] == 3.0
    assert fig.axes[0].texts[0].get_text() == "not run"
    other = F.mujoco_figure({"InvertedPendulum-v5": curves["Hopper-v5"]})  # none of the paper's: one panel
    assert [ax.get_title() for ax in other.axes] == ["InvertedPendulum-v5"]


def test_reproduce_quick_writes_every_figure_and_claim(quick_reproduction):
    doc, out = quick_reproduction
    runs = Path(__file__).resolve().parents[1] / "results" / "mujoco" / "main"
    assert [f["id"] for f in doc["figures"]] == [f for f in FIGURE_IDS if f != "mujoco" or runs.is_dir()]
    for f in doc["figures"]:
        assert len(f["paths"]) == 2 and all(Path(p).stat().st_size > 1000 for p in f["paths"])
    ids = [c["id"] for c in doc["claims"]]
    assert ids == ["h1-bandit", "h1-gridworld", "control-noise", "h2", "h3-bandit", "h3-gridworld", "h3-local-minima",
                   "h3", "appendix", "dagger-counterexample", "dagger-identity", "intro-bc-crashes", "js-covers-modes",
                   "epsilon-class", "ivim-easier", "mujoco", "mujoco-alpha", "mujoco-weighting", "mujoco-sluggish"]
    for c in doc["claims"]:
        assert set(c) >= {"id", "paper", "measured", "verdict", "command", "readings", "where_holds", "rule", "stage",
                          "figures", "readme"}
        assert c["verdict"] in VERDICTS + ("not run", "undecided", "undecided (not converged)")
        r = c["readings"]
        assert 0 <= r["holds"] <= r["decided"] <= r["total"] and 0 <= r["ties"] <= r["total"] - r["decided"]
        assert (c["verdict"] == "not run") == c["measured"].startswith("not run: ")
    crash = next(c for c in doc["claims"] if c["id"] == "intro-bc-crashes")
    assert crash["readings"] == {"total": 9, "holds": 6, "decided": 6, "ties": 3}  # ties decide nothing
    assert not list(out.glob(".tmp-*"))  # nothing half-written
