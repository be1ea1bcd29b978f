"""The H2 study over readings: bootstrap intervals, closed-form estimators, verdicts computed, determinism."""

from __future__ import annotations

import itertools
import math

import numpy as np
import pytest

from tabular_fdiv.errors import FdivError
from tabular_fdiv.analysis.estimation import (
    bounded_table_estimate,
    box_interval,
    clipped_table_estimate,
    tabular_estimate,
)
from tabular_fdiv.divergences import get_divergence
from tabular_fdiv.paper import h2 as H
from tabular_fdiv.paper.readings import VERDICTS

BANDIT = {"env": ("bandit",), "box": ("phi",), "evaluation": ("in-sample",), "policies": ("all",),
          "statistic": ("normalised",)}


def small(**readings):
    space = dict(BANDIT)
    space.update(readings)
    return H.h2_study(readings=space, seeds=(0, 1, 2), repeats=40, resamples=100, tie=None)


def test_closed_form_matches_the_cvxpy_program_and_the_v_box():
    rng = np.random.default_rng(3)
    p = rng.multinomial(40, [0.5, 0.3, 0.15, 0.05, 0.0], size=2) / 40
    q = rng.multinomial(40, [0.1, 0.2, 0.3, 0.1, 0.3], size=2) / 40
    for key, B in itertools.product(("kl", "rkl", "js"), (1.0, 5.0)):
        a = clipped_table_estimate(key, p, q, bound=B)[0]
        b = bounded_table_estimate(key, p, q, bound=B)[0]
        assert np.allclose(a, b, atol=1e-6)
        v, phi = bounded_table_estimate(key, p, q, bound=B, box="V")
        lo, hi = box_interval(key, B, "V")
        assert np.all((phi >= lo) & (phi <= hi)) and np.all(v <= tabular_estimate(key, p, q) + 1e-12)
        grid = np.linspace(lo, hi, 20001)  # brute force, outcome by outcome, over the V box
        d = get_divergence(key)
        brute = sum(np.max(p[:, [x]] * grid - np.where(q[:, [x]] > 0, q[:, [x]] * d.conjugate(grid), 0.0), axis=1)
                    for x in range(p.shape[1]))
        assert np.allclose(v, brute, atol=1e-6)
    assert box_interval("rkl", 2.0, "V") == pytest.approx((-math.exp(2.0), -math.exp(-2.0)))
    with pytest.raises(FdivError, match="box"):
        box_interval("kl", 1.0, "W")


def test_table_lookup_estimates_equal_the_closed_form():
    rng = np.random.default_rng(5)
    n, R, m = 30, 4, 3
    cp = rng.multinomial(n, [0.4, 0.3, 0.2, 0.1, 0.0], size=R)
    cq = rng.multinomial(n, [0.2, 0.2, 0.2, 0.2, 0.2], size=(m, R))
    cqx = np.ascontiguousarray(np.moveaxis(cq, -1, 0))
    keys = H._keys(cp, cqx)
    for key in ("kl", "rkl", "js"):
        d = get_divergence(key)
        lo, hi = box_interval(d, 5.0, "V")
        e_in = H._estimates(d, n, cp, cqx, keys, lo, hi, pairs=False)
        assert np.allclose(e_in, clipped_table_estimate(d, cp[None] / n, cq / n, bound=5.0, box="V")[0])
        e_out = H._estimates(d, n, cp, cqx, keys, lo, hi, pairs=True)
        ref = clipped_table_estimate(d, cp[None, 0::2] / n, cq[:, 0::2] / n, bound=5.0, box="V",
                                     p_eval=cp[None, 1::2] / n, q_eval=cq[:, 1::2] / n)[0]
        assert np.allclose(e_out, ref)


def test_bootstrap_statistics_brute_force_and_closed_form():
    rng = np.random.default_rng(0)
    m, R, B = 7, 5, 40
    est, true = rng.uniform(0.5, 2.0, (m, R)), rng.uniform(0.5, 2.0, m)
    W = rng.multinomial(R, np.full(R, 1 / R), size=B)
    got = H._statistics(est, true, 0.0, W, k_pref=2, block=7)
    for b, w in enumerate(np.vstack([np.ones(R, dtype=int), W])):
        M = (est * w).sum(axis=1) / R
        sel = np.argsort(M)[:2]
        rb, gap = (M - true) / true, M / M.max() - true / true.max()
        assert got["all", "relative"][b] == pytest.approx(rb.mean())
        assert got["all", "normalised"][b] == pytest.approx(gap.mean())
        assert got["preferred", "relative"][b] == pytest.approx(rb[sel].mean())
        assert got["preferred", "normalised"][b] == pytest.approx(gap[sel].mean())
    # the bootstrap law of a mean, in closed form: mean = the sample mean, variance = plug-in variance / R
    one = rng.normal(0.0, 1.0, (1, 12)) + 3.0
    W = rng.multinomial(12, np.full(12, 1 / 12), size=20000)
    draws = H._statistics(one, np.ones(1), 0.0, W, k_pref=1)["all", "relative"][1:]
    rb = one[0] - 1.0
    assert draws.mean() == pytest.approx(rb.mean(), abs=0.01)
    assert draws.std() == pytest.approx(rb.std(ddof=0) / math.sqrt(12), rel=0.03)


def test_a_reading_change_flips_the_outcome_and_the_verdict():
    s = small(bound=(5.0, 1.0))
    assert [o.holds for o in s.outcomes] == [True, False]  # the box size decides it
    assert s.verdict["verdict"] == "holds under the default reading"
    t = small(bound=(1.0, 5.0))
    assert [o.holds for o in t.outcomes] == [False, True] and t.verdict["verdict"] == "partly"
    assert t.verdict["where"] == ["env=bandit, box=phi, bound=5.0, evaluation=in-sample, policies=all, "
                                  "statistic=normalised"]
    assert s.verdict["verdict"] in VERDICTS


def test_held_out_differs_and_is_decided_from_intervals():
    s = small(bound=(5.0,), statistic=("relative",), evaluation=("in-sample", "held-out"))
    for o in s.outcomes:
        for d in H.H2_CLAIMED:
            lo, hi = o.measured["diff"][d]["ci"]
            assert lo <= hi  # (percentile intervals of selection / max statistics need not contain the point)
            assert o.measured["cells"][d] == (True if hi < 0 else (False if lo > 0 else None))  # 0 inside: a tie


def test_deterministic_for_a_seed_and_matrix_shape():
    a, b = small(bound=(5.0, 1.0), box=("phi", "V")), small(bound=(5.0, 1.0), box=("phi", "V"))
    assert a.markdown() == b.markdown() and a.to_dict() == b.to_dict()
    mat = a.matrix()
    assert len(mat["rows"]) == 4 and mat["columns"] == ["kl", "js", "h2"]
    assert np.array(mat["cells"], dtype=object).shape == (4, 3)
    assert a.verdict["readings"]["total"] == 4 and sum(o.default for o in a.outcomes) == 1
    assert a.markdown().count("\n| bandit") == 4
    c = H.h2_study(readings=dict(BANDIT, bound=(5.0, 1.0), box=("phi", "V")), seeds=(1, 2, 3), repeats=40,
                   resamples=100, tie=None)
    assert c.markdown() != a.markdown()  # another seed list, other numbers


def test_full_space_size_and_figure():
    assert math.prod(len(v) for v in H.H2_READINGS.values()) == 64
    s = small(bound=(5.0, 1.0), box=("phi", "V"))
    from matplotlib.figure import Figure

    fig = H.h2_matrix_figure(s)
    assert isinstance(fig, Figure) and len(fig.axes) == 1
    assert fig.axes[0].images[0].get_array().shape == (4, 1)


def test_bad_readings_are_refused():
    with pytest.raises(FdivError, match="readings"):
        H.h2_study(readings={"colour": ("red",)})
    with pytest.raises(FdivError, match="repeats"):
        H.h2_study(readings=BANDIT | {"evaluation": ("held-out",)}, repeats=2, seeds=(0,))
