"""Verdicts that respect margins (issue 24): one comparison helper with declared margins, ties that decide
nothing, and the fixed verdicts (the cartoon, control noise, DAgger's objective, H3, the gridworld's last step)."""

import math

import numpy as np
import pytest

from tabular_fdiv import gridworld
from tabular_fdiv.margins import (EXACT, Margin, all_of, any_of, argmin, compare, compare_interval, greater, less,
                                  negate)
from tabular_fdiv.paper import studies
from tabular_fdiv.paper.experiments import dagger_counterexample, dagger_search, steering_fits
from tabular_fdiv.paper.h1 import gridworld_reading
from tabular_fdiv.paper.readings import Outcome, verdict
from tabular_fdiv.paper.reproduce import control_noise_switch_points


# ------------------------------------------------------------------ the helper
def test_compare_ties_within_the_declared_margin_only():
    a = 0.31177033045497954
    assert compare(a, a + 2e-16).order == "tie"  # rounding: the old rule read this as "less"
    assert compare(a, a * (1 + 2e-9)).order == "less" and compare(a * (1 + 2e-9), a).order == "greater"
    assert compare(a, a * (1 + 0.5e-9)).order == "tie"
    m = Margin(rel=0.0, abs=0.01, why="a share of 0.01")
    assert compare(0.505, 0.5, m).order == "tie" and compare(0.52, 0.5, m).order == "greater"
    assert compare(math.inf, math.inf).order == "tie" and compare(1e300, math.inf).order == "less"
    assert compare(0.0, 1e-300).order == "less"  # no absolute floor by default: exact zeros stay ordered
    with pytest.raises(ValueError):
        compare(math.nan, 0.0)
    with pytest.raises(ValueError):
        Margin(rel=-1.0)
    assert EXACT.rel == 1e-9 and EXACT.abs == 0.0


def test_interval_comparisons_and_three_valued_rules():
    assert compare_interval((-0.3, -0.1)).order == "less" and compare_interval((0.1, 0.2)).order == "greater"
    assert compare_interval((-0.1, 0.2)).tie and compare_interval((0.0, 0.2)).tie  # touching 0: a tie
    assert compare_interval((0.5, 0.9), 1.0).order == "less"
    with pytest.raises(ValueError):
        compare_interval((0.2, 0.1))
    assert less(1.0, 2.0) is True and less(2.0, 1.0) is False and less(1.0, 1.0 + 1e-15) is None
    assert greater(2.0, 1.0) is True and greater(1.0, 1.0) is None
    assert all_of([True, True]) is True and all_of([True, None]) is None and all_of([None, False]) is False
    assert any_of([False, None]) is None and any_of([None, True]) is True and any_of([False]) is False
    assert negate(None) is None and negate(True) is False
    assert argmin([1.0, 1.0 + 1e-12, 2.0]) == (0, 1) and argmin([2.0, 1.0]) == (1,)


def test_a_tie_is_not_counted_as_holding():
    """A reading whose rule comes out a tie is counted in ``ties``, never in ``holds``; a claim with a tied
    reading is not "holds", and a tied default reading with nothing holding is "undecided (tie)"."""
    def v(*holds, default=0):
        return verdict([Outcome.of({"r": i}, i == default, h) for i, h in enumerate(holds)])

    r = v(True, None, True)
    assert r["readings"] == {"total": 3, "holds": 2, "decided": 2, "ties": 1}
    assert r["verdict"] == "holds under the default reading" and r["ties"] == ["r=1"] and "r=1" not in r["where"]
    assert v(True, True)["verdict"] == "holds"
    assert v(None, False)["verdict"] == "undecided (tie)" and v(None, None)["readings"]["holds"] == 0
    assert v(None, True)["verdict"] == "partly"
    # the helper makes the tie: two fits that crash alike do not order
    tie = Outcome.of({"width": 0.5}, True, all_of([greater(0.3117703304549797, 0.3),
                                                    less(0.3117703304549796, 0.3117703304549797)]))
    assert tie.tie and tie.holds is None and verdict([tie])["verdict"] == "undecided (tie)"
    assert Outcome({"r": 0}, True, None).tie is False  # a quick run's undecided reading is not a tie
    with pytest.raises(ValueError):
        Outcome({"r": 0}, True, True, tie=True)


# ------------------------------------------------------------------ the fixed verdicts
def test_intro_bc_crashes_holds_under_six_and_ties_at_width_half():
    out = studies.steering_study()
    v = verdict(out)
    assert v["readings"] == {"total": 9, "holds": 6, "decided": 6, "ties": 3}
    assert v["verdict"] == "holds under the default reading"
    assert sorted({o.reading["width"] for o in out if o.tie}) == [0.5]
    wide = steering_fits(("rkl", "kl"), width=0.5)
    assert abs(wide.crash["rkl"] - wide.crash["kl"]) < 1e-12 and abs(wide.means["rkl"]) < 1e-6  # all at the middle
    narrow = next(o for o in out if o.default).measured["crash"]
    assert narrow["kl"] > 0.3 and narrow["rkl"] < narrow["kl"] - 0.2


def test_control_noise_tests_the_high_noise_clause_and_the_threshold():
    out = studies.control_noise_study(control_noise_switch_points())
    by = {(o.reading["noise"], o.reading["strongly"]): o for o in out}
    assert len(out) == 9 and by[("uniform", 0.9)].default
    for t in studies.STRONG_SHARES:  # RKL never leaves A without noise: the exception does not exist
        assert by[("none", t)].measured["parts"]["rkl_leaves_A_at_high_noise"] is False and not by[("none", t)].holds
    assert by[("uniform", 0.5)].holds and not by[("uniform", 0.75)].holds and not by[("uniform", 0.9)].holds
    m = by[("uniform", 0.9)].measured
    ivs = control_noise_switch_points().intervals("uniform", "rkl")  # A below RKL's switch, and again next to 0.5
    assert [iv["optimum"] for iv in ivs] == ["A", "M", "A"] and ivs[0]["hi"] == m["first_eps_M"]["rkl"]
    assert abs(m["rkl_share_A"] - (ivs[0]["hi"] + 0.5 - ivs[2]["lo"]) / 0.5) < 1e-12
    v = verdict(out)
    assert v["verdict"] == "partly" and v["where"] == ["noise=uniform, strongly=0.5"]


def test_dagger_default_reading_is_the_log_loss():
    out = studies.dagger_study(dagger_counterexample(), dagger_search())
    d = next(o for o in out if o.default)
    assert d.reading["objective"] == "log_loss" and d.reading["instance"].startswith("appendix")
    assert d.holds is False  # at wobble 0.5 the log-loss prefers the learner that stays
    found = next(o for o in out
                 if o.reading["objective"] == "log_loss" and o.reading["instance"].startswith("searched"))
    assert found.holds is True
    v = verdict(out)
    assert v["verdict"] == "partly" and v["readings"]["holds"] == 3


def test_gridworld_last_step_is_a_reading_and_changes_the_optimum():
    g = gridworld()
    up = studies.with_last_step(g, "up")
    changed = np.flatnonzero(np.any(np.abs(up.expert - g.expert) > 0, axis=1))
    assert [g.mdp.states[s] for s in changed] == ["0,0", "0,2"]  # the cells the modes enter T from
    assert np.all(np.argmax(up.expert[changed], axis=1) == g.mdp.actions.index("up"))
    a, b = gridworld_reading(g)["optima"], gridworld_reading(up)["optima"]
    assert a["rkl"] != b["rkl"]
    quick = studies.h1_gridworld_study(quick=True)
    assert {"last_step": "up"}.items() <= quick[-1].reading.items()
    assert all(o.reading["last_step"] == "into T" for o in quick[:-1])


def test_h1_bandit_optima_are_tied_sets():
    out = studies.h1_bandit_study()
    d = next(o for o in out if o.default)
    assert d.measured["optimum"] == {"rkl": "A=B", "js": "M", "kl": "M"} and verdict(out)["verdict"] == "holds"
