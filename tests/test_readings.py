"""Verdicts computed over the readings the paper leaves open: exact control-noise switch points, the
gridworld's start actions, the DAgger counterexample per objective, and Algorithm 3's bound."""

import itertools
import json
import math
from pathlib import Path

import numpy as np
import pytest
from typer.testing import CliRunner

from tabular_fdiv import bandit, gridworld
from tabular_fdiv.divergences import DIVERGENCES
from tabular_fdiv.analysis.learning import train
from tabular_fdiv.paper.experiments import DaggerSearch, dagger_counterexample, dagger_search
from tabular_fdiv.paper.h1 import (SWITCH_NOISES, SWITCH_TIE, bandit_switch_points, gridworld_reading,
                                   switch_points_markdown)
from tabular_fdiv.paper.readings import verdict
from tabular_fdiv.paper.reproduce import Settings, control_noise_switch_points
from tabular_fdiv.paper.studies import dagger_markdown, dagger_study
from tabular_fdiv.policy import get_noise
from tabular_fdiv_cli import app

ROOT = Path(__file__).resolve().parents[1]
runner = CliRunner()


@pytest.fixture(scope="module")
def switches():
    return bandit_switch_points()


# ------------------------------------------------------------------ control-noise switch points
def _direct(eps: np.ndarray, model: str, key: str) -> np.ndarray:
    """``values[k, n]`` of A, B, M at each eps, built here from the noise model (not the bandit factory)."""
    noise, d = get_noise(model), DIVERGENCES[key]
    p = np.stack([noise(np.array([[0.5, 0.5, 0.0]]), float(e))[0] for e in eps])
    ab = np.stack([noise(np.eye(3)[:2], float(e)) for e in eps])
    m = np.stack([eps, eps, 1.0 - 2.0 * eps], axis=1)
    q = np.concatenate([ab, m[:, None]], axis=1)  # (k, 3 policies, 3 actions)
    return np.asarray(d(np.broadcast_to(p[:, None], q.shape), q, axis=-1))


def _reps(v: np.ndarray) -> np.ndarray:
    best = v.min(axis=1, keepdims=True)
    tol = SWITCH_TIE * np.maximum(np.abs(best), 1.0)
    return np.argmax(v <= best + tol, axis=1)


def test_switch_points_are_roots(switches):
    names = switches.policies
    count = 0
    for model in SWITCH_NOISES:
        for key in DIVERGENCES:
            for s in switches.switch_points(model, key):
                e, i, j = s["eps"], names.index(s["from"]), names.index(s["to"])
                at = _direct(np.array([e - 1e-7, e, e + 1e-7]), model, key)
                diff = at[:, j] - at[:, i]
                assert abs(diff[1]) < 1e-10, (model, key, s)
                assert diff[0] > 0 > diff[2], (model, key, s)  # from is better before, to after
                count += 1
    assert count >= 40


def test_switch_points_agree_with_a_fine_grid(switches):
    grid = np.round(np.arange(1, 5000) * 1e-4, 12)
    names = switches.policies
    for model in SWITCH_NOISES:
        for key in DIVERGENCES:
            reps = _reps(_direct(grid, model, key))
            changes = np.flatnonzero(reps[1:] != reps[:-1])
            sw = switches.switch_points(model, key)
            assert len(changes) == len(sw), (model, key)
            for c, s in zip(changes, sw):
                assert grid[c] - 1e-12 <= s["eps"] <= grid[c + 1] + 1e-12, (model, key, s)
                assert (names[reps[c]], names[reps[c + 1]]) == (s["from"], s["to"])
            for iv in switches.intervals(model, key):  # the optimum on each interval, on the grid
                inside = (grid > iv["lo"] + 1e-9) & (grid < iv["hi"] - 1e-9)  # a grid point on a switch ties
                assert {names[r] for r in reps[inside]} <= {iv["optimum"]}


def test_switch_points_known_closed_forms(switches):
    assert switches.switch_points("uniform", "tv")[0]["eps"] == pytest.approx(3 / 11, abs=1e-12)
    assert switches.switch_points("uniform", "neyman")[0]["eps"] == pytest.approx(1 / 3, abs=1e-12)
    assert switches.switch_points("uniform_other", "tv")[0]["eps"] == pytest.approx(2 / 7, abs=1e-12)
    assert switches.switch_points("none", "js")[0]["eps"] == pytest.approx(0.25, abs=1e-12)


def test_levels_trajectory_equals_state_action_and_state_ties():
    sa = bandit_switch_points("rkl,kl", noises="uniform")
    assert bandit_switch_points("rkl,kl", noises="uniform", level="trajectory").result == sa.result
    st = bandit_switch_points("rkl,kl", noises="uniform", level="state")
    assert all(not r["switch_points"] and r["intervals"][0]["tied"] == ["A", "B", "M"]
               for r in st.result["uniform"].values())


def test_quick_and_full_settings_give_the_same_switch_points():
    full, quick = control_noise_switch_points(Settings()), control_noise_switch_points(Settings.quick())
    assert full.to_dict() == quick.to_dict()
    kl = full.first("uniform", "kl")
    assert 0.2088 < kl < 0.2089 and full.first("uniform", "js") < full.first("uniform", "rkl")


def test_readme_switch_point_table_is_generated(switches):
    from tabular_fdiv_cli.readme import documentation_text  # the README and docs/ pages

    assert switch_points_markdown(switches) in documentation_text()


def test_sweep_exact_cli():
    res = runner.invoke(app, ["sweep", "--env", "bandit", "--exact", "--noise", "none", "--divergence", "js", "--json"])
    assert res.exit_code == 0, res.stderr
    doc = json.loads(res.stdout)
    assert list(doc["noise"]) == ["none"]
    assert doc["noise"]["none"]["js"]["switch_points"] == [{"eps": pytest.approx(0.25, abs=1e-12), "from": "A",
                                                            "to": "M"}]
    table = runner.invoke(app, ["sweep", "--env", "bandit", "--exact", "--divergence", "kl"])
    assert table.exit_code == 0 and "0.208806047066" in table.stdout
    for args in (["--env", "gridworld"], ["--env", "bandit", "--steps", "3"]):
        bad = runner.invoke(app, ["sweep", "--exact", *args])
        assert bad.exit_code == 2 and "--exact" in bad.stderr and len(bad.stderr.strip().splitlines()) == 1


# ------------------------------------------------------------------ gridworld reading
def test_gridworld_verdict_changes_with_the_reading():
    centre = gridworld_reading(gridworld())
    assert centre["start_actions"] == {"rkl": "right", "js": "left", "kl": "left"}
    assert centre["verdict"] == "does not hold"
    corner = gridworld_reading(gridworld(start=(2, 0), terminal=(0, 2)))
    assert corner["start_actions"] == {"rkl": "right", "js": "up", "kl": "up"}
    assert corner["labels_match"] and not corner["enters_centre"]["js"]
    assert corner["verdict"] == "partly"


def test_gridworld_rule_holds_where_up_enters_the_centre():
    """A measurement with the paper's optima (made up: RKL right, JS and KL up from S into the centre)."""
    g = gridworld()
    start = g.policies.choices[:, g.layout.start]
    first = {a: int(np.flatnonzero(start == g.mdp.actions.index(a))[0]) for a in ("right", "up")}

    class Measured:
        optimal = {"rkl": first["right"], "js": first["up"], "kl": first["up"]}

    r = gridworld_reading(g, Measured())
    assert r["enters_centre"] == {"rkl": False, "js": True, "kl": True}
    assert r["verdict"] == "holds"


# ------------------------------------------------------------------ DAgger counterexample
def _brute_force(ex):
    """Every objective by enumerating action sequences (the track's moves are deterministic)."""
    mdp, expert, T = ex.mdp, ex.expert, ex.mdp.horizon
    nxt = mdp.P.argmax(axis=2)
    out = {k: {} for k in ("log_loss", "surrogate_tv", "trajectory_tv", "trajectory_rkl")}
    for name, pi in ex.learners.items():
        ll = stv = tv = rkl = 0.0
        for actions in itertools.product(range(mdp.n_actions), repeat=T):
            s, p, q, states = 0, 1.0, 1.0, []
            for a in actions:
                states.append(s)
                p *= expert[s, a]
                q *= pi[s, a]
                s = nxt[s, a]
            tv += 0.5 * abs(p - q)
            if q > 0:
                rkl += q * math.log(q / p)
                for s in states:
                    ll += q * -sum(expert[s, a] * math.log(pi[s, a]) for a in range(mdp.n_actions)) / T
                    stv += q * 0.5 * np.abs(expert[s] - pi[s]).sum()
        for k, v in zip(out, (ll, stv, tv, rkl)):
            out[k][name] = v
    return out


@pytest.fixture(scope="module")
def search():
    return dagger_search()


def test_dagger_objectives_match_direct_computation(search):
    for ex in (dagger_counterexample(), search.example):
        direct = _brute_force(ex)
        for k, by_learner in ex.objectives().items():
            for name, v in by_learner.items():
                assert v == pytest.approx(direct[k][name], rel=1e-9, abs=1e-12), (k, name)


def test_dagger_per_objective_preferences_and_verdict(search):
    default = dagger_counterexample()
    assert default.prefers_leaving() == {"log_loss": False, "surrogate_tv": True, "trajectory_tv": False,
                                         "trajectory_rkl": False}
    lo, hi = search.window
    assert 0.1 < lo < search.wobble < hi < 1
    assert search.example.prefers_leaving() == {"log_loss": True, "surrogate_tv": True, "trajectory_tv": False,
                                                "trajectory_rkl": False}
    for w in (lo - 1e-6, hi + 1e-6):  # just outside the window one of the two preferences is lost
        p = dagger_counterexample(sloppy_wobble=w).prefers_leaving()
        assert not (p["log_loss"] and not p["trajectory_rkl"])
    v = verdict(dagger_study(default, search))  # the default is appendix C's literal objective, the log-loss
    assert v["verdict"] == "partly" and v["readings"]["holds"] == 3 and v["readings"]["ties"] == 0
    assert v["default"] == "objective=log_loss, instance=appendix (wobble 0.5)"
    assert "objective=log_loss, instance=searched (wobble 0.6350)" in v["where"]
    none = DaggerSearch(search.wobbles, search.log_loss_gap, search.rkl_gap, None, None)
    assert verdict(dagger_study(default, none))["readings"] == {"total": 3, "holds": 1, "decided": 3, "ties": 0}
    md = dagger_markdown(default, search)  # the README's block: bold marks the preferred learner
    assert "| trajectory RKL | 6.788 vs **4.074** | 6.788 vs **6.733** |" in md
    assert f"w in [{search.window[0]:.4f}, {search.window[1]:.4f}]" in md and v["verdict"] in md
    assert "found no wobble" in dagger_markdown(default, none)


# ------------------------------------------------------------------ Algorithm 3's bound
def test_dre_bound_is_flagged_on_the_readme_example():
    r = train(bandit(), "dre", samples=100000, seed=0)
    ex = r.extras
    assert ex["bound_holds"] is False and ex["best_rkl"] > ex["bound"]
    assert ex["epsilon_class"] < 0 and ex["epsilon_class_sign"] == "negative"
    assert ex["regret_sublinear"] is False and len(ex["regret_per_round"]) == 20
    assert ex["best_rkl"] <= ex["bound_with_regret"]
    res = runner.invoke(app, ["train", "--env", "bandit", "--algo", "dre", "--samples", "100000", "--seed", "0"])
    assert res.exit_code == 0 and "warning: the bound is violated" in " ".join(res.stdout.split())
    doc = json.loads(runner.invoke(app, ["train", "--env", "bandit", "--algo", "dre", "--samples", "100000",
                                         "--seed", "0", "--json"]).stdout)
    assert doc["extras"]["bound_holds"] is False and doc["extras"]["epsilon_class_sign"] == "negative"
    # the README quotes this run: every number it gives, formatted from the run itself
    from tabular_fdiv_cli.readme import documentation_text  # the README and docs/ pages

    readme = " ".join(documentation_text().split())
    long = train(bandit(), "dre", samples=100000, seed=0, iterations=100).extras
    for quote in (f"`best_rkl` {ex['best_rkl']:.3f} above `bound` {ex['bound']:.3f}",
                  f"`epsilon_class` is negative (−{-ex['epsilon_class']:.3f};",
                  f"`epsilon_class_estimated` −{-ex['epsilon_class_estimated']:.3f} for",
                  f"exponent {ex['regret_exponent']:.2f} over the run's second half (`regret_exponent`; "
                  f"{long['regret_exponent']:.2f} over 100 iterations)",
                  f"(`bound_with_regret` {ex['bound_with_regret']:.3f})",
                  f"`min_n RKL = {ex['best_rkl']:.3f}` against `T((1 + 1/c) gamma + eps_class) = {ex['bound']:.3f}`"):
        assert quote in readme, quote
    assert 0.55 < min(ex["regret_per_round"][-6:]) and max(ex["regret_per_round"][-6:]) < 0.7  # "stays near 0.6"


# ------------------------------------------------------------------ readings as data
def test_verdict_over_readings_is_computed_from_the_outcomes():
    from tabular_fdiv.paper.readings import Outcome, verdict

    def v(*holds, default=0):
        return verdict([Outcome({"r": i}, i == default, h) for i, h in enumerate(holds)])

    assert v(True, True)["verdict"] == "holds"
    assert v(True, False)["verdict"] == "holds under the default reading"
    assert v(False, True)["verdict"] == "partly"
    assert v(False, False)["verdict"] == "does not hold"
    assert v(None, None)["verdict"] == "undecided"
    assert v(None, False)["verdict"] == "undecided"
    r = v(False, True, True)
    assert r["readings"] == {"total": 3, "holds": 2, "decided": 3, "ties": 0} and r["where"] == ["r=1", "r=2"]
    with pytest.raises(ValueError):
        verdict([Outcome({"r": 0}, False, True)])


def test_a_changed_reading_changes_the_verdict():
    """The control-noise claim per noise model and threshold: the default (uniform, 0.9) fails its rule, (uniform,
    0.5) holds, 'none' fails the high-noise clause everywhere; dropping the one reading where it holds turns
    'partly' into 'does not hold', making it the default 'holds under the default reading'."""
    from tabular_fdiv.paper.readings import Outcome, verdict
    from tabular_fdiv.paper.studies import control_noise_study

    out = control_noise_study(control_noise_switch_points())
    assert verdict(out)["verdict"] == "partly" and verdict(out)["where"] == ["noise=uniform, strongly=0.5"]
    assert verdict([o for o in out if o.reading["strongly"] != 0.5])["verdict"] == "does not hold"
    assert not any(o.holds for o in out if o.reading["noise"] == "none")  # RKL never leaves A: no exception
    flipped = [Outcome(o.reading, o.reading == {"noise": "uniform", "strongly": 0.5}, o.holds, o.measured) for o in out]
    assert verdict(flipped)["verdict"] == "holds under the default reading"


def test_h1_bandit_study_holds_under_every_reading_and_reads_the_optimum():
    from tabular_fdiv.paper.readings import verdict
    from tabular_fdiv.paper.studies import h1_bandit_study

    out = h1_bandit_study()
    assert verdict(out)["verdict"] == "holds" and len(out) == 4
    assert all(o.measured["optimum"]["js"] == "M" for o in out)
    low = h1_bandit_study(eps0=0.1)  # below every switch point: M is nobody's optimum
    assert verdict(low)["verdict"] == "does not hold"
