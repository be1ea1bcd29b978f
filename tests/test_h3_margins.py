"""H3's outcome rule compares through tabular_fdiv.margins: a policy within the margin of a collapse threshold
ties, and a tied minimum that could flip a claim makes that reading a tie (never holding, never failing)."""

import numpy as np
import pytest

from tabular_fdiv import bandit
from tabular_fdiv.margins import Margin
from tabular_fdiv.paper.h3 import COLLAPSE_SHARE, H3_CLAIMS, Basins, Minimum, outcome
from tabular_fdiv.paper.readings import Outcome, verdict


def test_share_within_the_margin_of_the_threshold_is_a_tie():
    pb = bandit()
    # a: 1/2 + 1e-12, b: 1/4, c: 1/4 -- exact 'share > 1/2' says collapsed; within 1e-9 it decides nothing,
    # and x = m2 ties interpolating against balanced too
    o = outcome(pb, np.array([[0.5 + 1e-12, 0.25 - 1e-12, 0.25]]))
    assert o["share"] == pytest.approx(COLLAPSE_SHARE, abs=1e-11)
    assert o["outcome"] == "collapsed"  # the label read without margins (what the tables add up)
    assert o["tied"] == ("collapsed", "interpolating", "balanced")
    # beyond the margin: decided, on either side
    assert outcome(pb, np.array([[0.5 + 1e-6, 0.2, 0.3 - 1e-6]]))["tied"] == ()
    assert outcome(pb, np.array([[0.5 - 1e-6, 0.2, 0.3 + 1e-6]]))["outcome"] == "interpolating"
    assert outcome(pb, np.array([[0.54, 0.38, 0.08]]))["tied"] == ()
    # a wider declared margin turns the same policy into a tie
    wide = outcome(pb, np.array([[0.5 + 1e-6, 0.2, 0.3 - 1e-6]]), tol=Margin(rel=0.0, abs=1e-4, why="test"))
    assert "collapsed" in wide["tied"] and "interpolating" in wide["tied"]


def test_ratio_within_the_margin_is_a_tie():
    pb = bandit()
    o = outcome(pb, np.array([[0.6, 0.3 + 1e-12, 0.1 - 1e-12]]))  # m1 = 2 m2 up to 1e-12
    assert set(o["tied"]) >= {"collapsed", "balanced"}


def _basins(key, parts):
    """Basins from (share, outcome, tied) triples (every minimum global)."""
    ms = tuple(Minimum(0.0, 0.0, 0.0, s, 0.0, True, o, "a", 0.9, 0.0, 0.0, tuple(t)) for s, o, t in parts)
    return Basins(key, ms, (0.0,))


def test_a_tied_minimum_that_could_flip_the_claim_makes_the_reading_a_tie():
    rule = H3_CLAIMS["h3-collapse"].holds
    rkl = _basins("rkl", [(0.7, "collapsed", ()), (0.3, "interpolating", ())])
    kl = _basins("kl", [(1.0, "interpolating", ())])
    # JS: 0.3 collapsed for sure, 0.3 tied between collapsed and interpolating: 0.3 or 0.6 collapsed
    js_flip = _basins("js", [(0.3, "collapsed", ()), (0.3, "collapsed", ("collapsed", "interpolating")),
                             (0.4, "interpolating", ())])
    assert js_flip.collapsed_range() == pytest.approx((0.3, 0.6))
    assert js_flip.tied == pytest.approx(0.3)
    assert rule({"rkl": rkl, "js": js_flip, "kl": kl}) is None
    # the same tie on a smaller basin cannot flip it: the reading is decided
    js_small = _basins("js", [(0.3, "collapsed", ()), (0.1, "collapsed", ("collapsed", "interpolating")),
                              (0.6, "interpolating", ())])
    assert rule({"rkl": rkl, "js": js_small, "kl": kl}) is True
    # a decided JS basin above 1/2 fails the claim
    js_big = _basins("js", [(0.6, "collapsed", ()), (0.4, "interpolating", ())])
    assert rule({"rkl": rkl, "js": js_big, "kl": kl}) is False
    # the tied reading counts as a tie, not as holding
    outs = [Outcome.of({"r": 0}, True, rule({"rkl": rkl, "js": js_small, "kl": kl})),
            Outcome.of({"r": 1}, False, rule({"rkl": rkl, "js": js_flip, "kl": kl}))]
    v = verdict(outs)
    assert v["readings"] == {"total": 2, "holds": 1, "decided": 1, "ties": 1}
    assert v["verdict"] == "holds under the default reading" and v["ties"] == ["r=1"]


def test_collapse_more_over_ties():
    rule = H3_CLAIMS["h3-collapse-more"].holds
    rkl = _basins("rkl", [(0.5, "collapsed", ()), (0.5, "interpolating", ())])
    js = _basins("js", [(0.4, "collapsed", ()), (0.2, "interpolating", ("collapsed", "interpolating")),
                        (0.4, "balanced", ())])
    kl = _basins("kl", [(1.0, "balanced", ())])
    assert js.collapsed_range() == pytest.approx((0.4, 0.6))
    assert rule({"rkl": rkl, "js": js, "kl": kl}) is None


def test_no_current_reading_has_a_tied_minimum():
    """docs/reproduce/h3.md says so: the tables' shares are decided beyond the margin everywhere."""
    from tabular_fdiv.paper.h3 import h3_basin_study

    for env in ("bandit", "gridworld"):
        st = h3_basin_study(env)
        assert all(c["tied"] == 0.0 for row in st["rows"] for c in row["divergences"].values())
