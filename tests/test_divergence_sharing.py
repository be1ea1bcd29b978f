"""Work shared between the divergences of one Ratio (issue 26 item 6) changes no value.

Sharing p - q, 1/u and js's logs across rows must give each divergence the value it has alone; a form that
returns one of the ratio's own arrays must not have the boundary limits written into the ratio; 0-d inputs
(including ratios that overflow or are subnormal) give the same values as 1-element arrays.
"""

from __future__ import annotations

import numpy as np

from tabular_fdiv.analysis.evaluate import divergence_table
from tabular_fdiv.divergences import Divergence, Ratio, parse_divergences

DIVS = parse_divergences(None) + parse_divergences("alpha=2,alpha=-1,js_weighted=0.3")


def _bits(x: np.ndarray) -> np.ndarray:
    return np.asarray(x, dtype=float).view(np.int64)


def test_shared_table_equals_each_divergence_alone() -> None:
    rng = np.random.default_rng(3)
    p = rng.dirichlet(np.ones(12))
    q = rng.dirichlet(np.ones(12), 9)
    p[0], q[1, 2], q[2, :3] = 0.0, 0.0, [1e-310, 1e-300, 3e-320]
    table = divergence_table(p, q, DIVS)
    for d in DIVS:
        np.testing.assert_array_equal(_bits(table[d.key]), _bits(d(p, q)), err_msg=d.key)


def test_a_form_returning_the_ratios_own_array_gets_a_copy() -> None:
    kl = parse_divergences("kl")[0]
    leaky = Divergence(**{**{f: getattr(kl, f) for f in kl.__dataclass_fields__}, "perspective": lambda r: r.log_u,
                          "name": "leaky", "key": "leaky"})
    p, q = np.array([0.0, 0.5, 0.5]), np.array([0.5, 0.0, 0.5])
    r = Ratio.of(p, q)
    before = r.log_u.copy()
    out = leaky.terms(r)
    assert out[1] == np.inf and out[0] == 0.0  # the limits written into the terms
    np.testing.assert_array_equal(r.log_u, before)  # not into the ratio
    assert kl.of_ratio(r) == kl(p, q)


def test_zero_dimensional_inputs_equal_one_element_arrays() -> None:
    pairs = [(1e-310, 0.7), (0.7, 1e-310), (0.5, 5e-324), (1e-300, 1e-5), (0.0, 0.3), (0.3, 0.0), (0.0, 0.0),
             (0.4, 0.4)]
    for d in DIVS:
        for p, q in pairs:
            a = d.terms(np.array(p), np.array(q))
            b = d.terms(np.array([p]), np.array([q]))[0]
            assert np.shape(a) == () and _bits(a) == _bits(b), (d.key, p, q, a, b)
            assert not np.isnan(a)
