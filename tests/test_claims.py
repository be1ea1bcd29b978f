"""The paper's claims as typed records (issue 22): each one record with its study, stage, figures, README block
and rule; adding one is one record (the extension guide's test); the new rows of issue 24, each against an
independent computation."""

import importlib.util
import math
import sys
import textwrap

import numpy as np
import pytest

from tabular_fdiv.analysis.check import run_checks
from tabular_fdiv.errors import FdivError
from tabular_fdiv.occupancy import state_distribution
from tabular_fdiv.paper import claims as C
from tabular_fdiv.paper.appendix_studies import (dagger_identity_study, dagger_objectives, epsilon_class_study,
                                                 ivim_variance_study)
from tabular_fdiv.paper.h3 import h3_basin_study, h3_both_outcomes, local_minima_outcomes
from tabular_fdiv.paper.readings import VERDICTS, verdict
from tabular_fdiv.paper.reproduce import FIGURE_IDS, STAGES
from tabular_fdiv.paper.rows import statement_tally
from tabular_fdiv.problems.random_mdps import random_mdp, random_policies
from tabular_fdiv_cli.readme import SECTIONS

NEW_ROWS = {"h3", "dagger-identity", "js-covers-modes", "epsilon-class", "ivim-easier", "mujoco-weighting",
            "mujoco-sluggish"}


# ------------------------------------------------------------------ the records
def test_every_claim_is_one_record_with_declared_fields():
    rows = C.registered()
    ids = [c.id for c in rows]
    assert len(ids) == len(set(ids)) and NEW_ROWS <= set(ids)
    stages = {name for name, _ in STAGES}
    for c in rows:
        assert c.stage in stages, c.id
        assert set(c.figures) <= set(FIGURE_IDS), c.id
        assert c.readme in SECTIONS, c.id
        assert c.rule and c.paper and c.where, c.id
        assert (c.study is None) != (c.row is None), c.id
    assert C.get_claim("intro-bc-crashes").figures == ("intro-steering",)
    with pytest.raises(FdivError, match="did you mean 'h1-bandit'"):
        C.get_claim("h1-bandti")


def test_records_are_checked_on_registration():
    with pytest.raises(FdivError, match="exactly one of study or row"):
        C.PaperClaim("x", "w", "p", "r")
    with pytest.raises(FdivError, match="unknown stage"):
        C.register(C.PaperClaim("x", "w", "p", "r", study=lambda ctx: [], measured=lambda ctx, v: "", stage="lunch"))
    with pytest.raises(FdivError, match="already registered"):
        C.register(C.get_claim("h1-bandit"))


EXTENSION = '''
"""A reproduced claim added in one record (the extension guide's example)."""
from tabular_fdiv.margins import less
from tabular_fdiv.paper.claims import PaperClaim, register
from tabular_fdiv.paper.readings import Outcome, grid


def study(ctx):
    out = []
    for r in grid(n=[3, 2, 1]):
        half = 1.0 / r["n"]
        out.append(Outcome.of(r, r["n"] == 3, less(half, 0.4)))  # n = 2 and n = 1 fail
    return out


CLAIM = register(PaperClaim(
    "toy-halves", "nowhere", "1/n is below 0.4", "1/n < 0.4 (exact margin)", study=study,
    measured=lambda ctx, v: f"{v['readings']['holds']} of {v['readings']['total']}", command="python -m toy",
    stage="other readings", figures=("table1",), readme="claims"))
'''


def test_add_a_reproduced_claim_in_one_record(tmp_path):
    """The extension guide, done: a claim registered through the public API from a temporary module, run alone
    (``run_claim``), and listed in the table's order after the paper's rows."""
    path = tmp_path / "toy_claim.py"
    path.write_text(textwrap.dedent(EXTENSION))
    spec = importlib.util.spec_from_file_location("toy_claim", path)
    mod = importlib.util.module_from_spec(spec)
    sys.modules["toy_claim"] = mod
    try:
        spec.loader.exec_module(mod)
        assert C.registered()[-1].id == "toy-halves"
        row = C.run_claim("toy-halves")
        assert row["verdict"] == "holds under the default reading" and row["readings"] == {
            "total": 3, "holds": 1, "decided": 3, "ties": 0}
        assert row["measured"] == "1 of 3" and row["command"] == "python -m toy" and row["figures"] == ["table1"]
        assert row["stage"] == "other readings" and row["where_holds"] == "n=3"
    finally:
        C.unregister("toy-halves")
        sys.modules.pop("toy_claim", None)
    assert "toy-halves" not in {c.id for c in C.registered()}


# ------------------------------------------------------------------ H3: margins and both halves
@pytest.fixture(scope="module")
def basins():
    return h3_basin_study("bandit"), h3_basin_study("gridworld")


def test_h3_local_minima_margins_and_both_halves(basins):
    bandit_study, grid_study = basins
    out = local_minima_outcomes(bandit_study)
    d = next(o for o in out if o.default)
    assert d.reading["margin"] == "exact" and d.holds is True
    assert 0 < d.measured["js_minus_rkl"] < 0.01  # a real difference, inside a 0.01 margin
    coarse = next(o for o in out if o.reading["margin"] == "0.01" and o.reading | {"margin": "exact"} == d.reading)
    assert coarse.tie
    both = h3_both_outcomes([bandit_study, grid_study])
    assert len(both) == 24 and not any(o.holds for o in both)
    acb = next(o for o in both if o.reading.get("mapping") == "acb" and o.reading["learner"] == "softmax"
               and o.reading["noise"] == "uniform" and o.reading["eps"] == 0.28)
    assert acb.measured == {"collapse": True, "local_minima": False}  # where RKL collapses it has the most local minima
    row = next(r for r in bandit_study["rows"] if r["reading"] == {k: v for k, v in acb.reading.items() if k != "env"})
    loc = {k: row["divergences"][k]["local"] for k in ("rkl", "js", "kl")}
    assert loc["rkl"] > max(loc["js"], loc["kl"])
    assert verdict(both)["verdict"] == "does not hold"


# ------------------------------------------------------------------ the appendix row
def test_appendix_counts_statements_and_errors_once():
    ids = ["gap-identity", "vim-objective-as-printed", "vim-printed-lower-bound", "gail-as-printed",
           "support-mismatch-infinite", "support-mismatch-js-finite", "log-sum"]
    results = run_checks(ids, cases=6, seed=0)
    t = statement_tally(results)
    assert t["statements"] == len(ids)
    assert set(t["failing_statements"]) == {"gap-identity", "vim-objective-as-printed", "vim-printed-lower-bound",
                                            "gail-as-printed"}
    assert t["remarks"] == ["vim-objective-as-printed (rkl)"]  # the -V notation: a remark, not a failure
    assert sorted(t["errors"]["jsvim-sign"]) == ["gail-as-printed (js)", "vim-objective-as-printed (js)",
                                                 "vim-printed-lower-bound (js)"]
    assert len(t["errors"]["gap-identity"]) >= 5  # one statement, many divergences: one error
    js = {(r.claim.id, r.divergence): r.holds for r in results}
    assert js[("support-mismatch-js-finite", "js")] and not js[("support-mismatch-js-finite", "kl")]
    assert js[("support-mismatch-infinite", "kl")]


# ------------------------------------------------------------------ the new rows
def test_dagger_identity_counterexample_by_brute_force():
    out = dagger_identity_study(instances=200)
    own = next(o for o in out if o.default)
    assert own.holds is False and own.measured["argmins_differ"] >= 1
    assert all(o.holds for o in out if o.reading["states"] == "fixed")
    assert all(o.holds for o in out if o.reading["instances"] in ("bandit", "equal expert entropy"))
    # the counterexample again by enumerating its trajectories: the learner's own states, both objectives
    from tabular_fdiv.occupancy import enumerate_trajectories
    from tabular_fdiv.paper.appendix_studies import _identity_instances

    cx = own.measured["counterexample"]
    mdp, expert, pis = _identity_instances("random", cx["instance"] + 1, 0)[cx["instance"]]
    t = enumerate_trajectories(mdp, pis)
    ll, kl = [], []
    for n, pi in enumerate(pis):
        visits = np.zeros(mdp.n_states)
        for m in range(len(t)):
            for s in t.states[m, :-1]:
                visits[s] += t.prob[n, m] / mdp.horizon
        ll.append(sum(visits[s] * expert[s, a] * -math.log(pi[s, a]) for s in range(mdp.n_states)
                      for a in range(mdp.n_actions)))
        kl.append(sum(visits[s] * expert[s, a] * math.log(expert[s, a] / pi[s, a]) for s in range(mdp.n_states)
                      for a in range(mdp.n_actions)))
    assert np.allclose(ll, cx["log_loss"], rtol=0, atol=1e-12) and np.allclose(kl, cx["kl"], rtol=0, atol=1e-12)
    assert int(np.argmin(ll)) == cx["argmin_log_loss"][0] != int(np.argmin(kl)) == cx["argmin_kl"][0]
    # the identity gap is the expert's entropy under the learner's states, checked by explicit sums
    rng = np.random.default_rng(3)
    mdp = random_mdp(rng, 3, 2, 3)
    expert, *pis = random_policies(rng, mdp, 3)
    pis = np.stack(pis)
    obj = dagger_objectives(mdp, expert, pis)
    for n, pi in enumerate(pis):
        rho = state_distribution(mdp, pi)
        ll = sum(rho[s] * expert[s, a] * -math.log(pi[s, a]) for s in range(3) for a in range(2))
        kl = sum(rho[s] * expert[s, a] * math.log(expert[s, a] / pi[s, a]) for s in range(3) for a in range(2))
        assert abs(obj["log_loss"][n] - ll) < 1e-12 and abs(obj["kl"][n] - kl) < 1e-12


def test_epsilon_class_is_at_most_zero_on_the_bandit():
    out = epsilon_class_study(runs=((100_000, 0),))
    eq, le = out
    assert eq.reading["statement"] == "equals 0" and eq.holds is False and le.holds is True
    assert abs(eq.measured["epsilon_class"] - (-0.0285882352941176)) < 1e-12


def test_ivim_spread_from_the_same_samples_has_intervals():
    out = ivim_variance_study(sizes=(200, 2000), repeats=80, boots=200)
    bandit = [o for o in out if o.reading["env"] == "bandit"]
    assert all(o.tie for o in bandit)  # one state: the two estimators are the same estimator
    for o in out:
        m = o.measured
        assert m["ratio_ci"][0] <= m["ratio"] * 1.5
        assert m["rkl_vim_ci"][0] <= m["rkl_vim_rel_sd"] <= m["rkl_vim_ci"][1] * 1.2
    small, big = (o for o in out if o.reading["env"] == "gridworld")
    assert big.measured["ivim_rel_sd"] < small.measured["ivim_rel_sd"] / 2  # about 1/sqrt(10)
    assert verdict(out)["verdict"] in VERDICTS


def test_mujoco_rows_say_why_they_did_not_run():
    from tabular_fdiv.paper.mujoco_rows import sluggish_row, weighting_row

    for row in (weighting_row([]), sluggish_row([])):
        assert row["verdict"] == "not run" and row["measured"].startswith("not run: ")
        assert row["readings"] == {"total": 0, "holds": 0, "decided": 0, "ties": 0}
