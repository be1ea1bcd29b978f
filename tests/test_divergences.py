"""The divergence registry: closed forms, boundary limits, conjugates, variational bound."""

import math

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st
from scipy.optimize import minimize_scalar
from scipy.spatial.distance import jensenshannon
from scipy.special import rel_entr

from tabular_fdiv import DIVERGENCES, FdivError, get_divergence, parse_divergences
from tabular_fdiv.divergences import Ratio, alpha_divergence, js_weighted
from tabular_fdiv.testing import distribution_pairs, distributions

ALL = list(DIVERGENCES.values()) + [alpha_divergence(2.0), alpha_divergence(-1.0), alpha_divergence(0.3),
                                    js_weighted(0.2), js_weighted(0.9)]
IDS = [d.key for d in ALL]
TOL = 1e-10


def test_registry_has_every_named_row():
    assert set(DIVERGENCES) == {"kl", "rkl", "js", "tv", "hellinger", "pearson", "neyman", "jeffreys",
                                "gan", "js_weighted", "alpha"}
    assert get_divergence("alpha=2").key == "alpha=2"
    assert get_divergence("js_weighted=0.3").params == (("pi", 0.3),)


@given(distribution_pairs())
def test_closed_forms(pq):
    """Each row against an independent formula (scipy where scipy has it)."""
    p, q = pq
    d = {k: DIVERGENCES[k](p, q) for k in DIVERGENCES}
    kl = rel_entr(p, q).sum()
    rkl = rel_entr(q, p).sum()
    assert d["kl"] == pytest.approx(kl, rel=TOL, abs=TOL)
    assert d["rkl"] == pytest.approx(rkl, rel=TOL, abs=TOL)
    js_textbook = jensenshannon(p, q) ** 2  # natural log by default
    assert d["js"] == pytest.approx(2 * js_textbook, rel=1e-9, abs=TOL)
    assert d["js_weighted"] == pytest.approx(js_textbook, rel=1e-9, abs=TOL)
    assert d["tv"] == pytest.approx(0.5 * np.abs(p - q).sum(), abs=TOL)
    assert d["hellinger"] == pytest.approx(((np.sqrt(p) - np.sqrt(q)) ** 2).sum(), abs=TOL)
    assert d["gan"] == pytest.approx(d["js"] - math.log(4), abs=TOL)
    assert d["alpha"] == pytest.approx(2 * d["hellinger"], abs=TOL)
    if np.all(q > 0):
        assert d["pearson"] == pytest.approx((((p - q) ** 2) / q).sum(), rel=TOL, abs=TOL)
        assert alpha_divergence(2.0)(p, q) == pytest.approx(d["pearson"] / 2, rel=TOL, abs=TOL)
    else:
        assert (d["pearson"] == math.inf) == bool(np.any((q == 0) & (p > 0)))
    if np.all(p > 0):
        assert d["neyman"] == pytest.approx((((p - q) ** 2) / p).sum(), rel=TOL, abs=TOL)
    if math.isfinite(kl) and math.isfinite(rkl):
        assert d["jeffreys"] == pytest.approx(kl + rkl, rel=TOL, abs=TOL)
    else:
        assert d["jeffreys"] == math.inf


def test_boundary_terms_explicit():
    kl, rkl, js, tv = (DIVERGENCES[k] for k in ("kl", "rkl", "js", "tv"))
    p = np.array([0.5, 0.5, 0.0, 0.0])
    q = np.array([1.0, 0.0, 0.0, 0.0])
    assert kl(p, q) == math.inf          # q = 0 < p: p f'(inf) = inf
    assert rkl(p, q) == pytest.approx(math.log(2))  # q log(q/p) on the support of q
    assert rkl(q, p) == math.inf
    assert js(p, q) == pytest.approx(1.0 * js.f(np.array([0.5]))[0] + 0.5 * math.log(2))
    assert tv(p, q) == pytest.approx(0.5)
    assert kl(np.zeros(3), np.zeros(3)) == 0.0  # p = q = 0 contributes nothing
    # p = 0 < q gives q f(0): f(0) = log 2 for js
    assert js(np.array([0.0, 1.0]), np.array([1.0, 0.0])) == pytest.approx(2 * math.log(2))


@pytest.mark.parametrize("d", ALL, ids=IDS)
@given(pq=distribution_pairs())
def test_nonnegative_and_zero_on_the_diagonal(d, pq):
    """D_f >= f(1) with equality at p = q (f(1) = 0 except for gan); never nan."""
    p, q = pq
    v = d(p, q)
    assert not math.isnan(v)
    assert v >= d.f_at_one - 1e-12
    assert d(p, p) == pytest.approx(d.f_at_one, abs=1e-12)


@pytest.mark.parametrize("d", ALL, ids=IDS)
def test_f_convex_with_f1_zero(d):
    u = np.logspace(-4, 4, 2001)
    fu = d.f(u)
    # convexity on a non-uniform grid: slopes increase
    slopes = np.diff(fu) / np.diff(u)
    assert np.all(np.diff(slopes) >= -1e-9 * (1 + np.abs(slopes[1:])))
    if d.name == "gan":
        assert d.f_at_one == pytest.approx(-math.log(4))
    else:
        assert d.f_at_one == pytest.approx(0.0, abs=1e-15)


@pytest.mark.parametrize("d", ALL, ids=IDS)
def test_boundary_limits_match_f(d):
    """f_at_zero, f_prime_at_zero and f_prime_at_inf are the limits of f, f' and f(u)/u."""
    small, large = 1e-300, 1e12
    one = np.array([1.0])
    f0 = d.terms(np.array([small]), one)[0]  # 1 * f(small)
    assert (f0 > 100) if math.isinf(d.f_at_zero) else f0 == pytest.approx(d.f_at_zero, abs=1e-10)
    df0 = d.optimal_estimator(np.array([small]), one)[0]  # f'(small)
    assert (df0 < -100) if math.isinf(d.f_prime_at_zero) else df0 == pytest.approx(d.f_prime_at_zero, abs=1e-10)
    slope = d.f(np.array([large]))[0] / large
    assert (slope > 10) if math.isinf(d.f_prime_at_inf) else slope == pytest.approx(d.f_prime_at_inf, abs=1e-4)


def _numeric_conjugate(d, t):
    """sup_{u >= 0} (t u - f(u)) by a log grid, then a bounded refinement."""
    u = np.concatenate([[0.0], np.logspace(-9, 9, 40001)])
    vals = t * u - np.concatenate([[d.f_at_zero], d.f(u[1:])])
    i = int(np.argmax(vals))
    if i == 0:
        return vals[0]
    lo, hi = u[i - 1], u[min(i + 1, u.size - 1)]
    res = minimize_scalar(lambda x: -(t * x - d.f(np.array([x]))[0]), bounds=(lo, hi), method="bounded",
                          options={"xatol": 1e-13 * max(1.0, hi)})
    return max(vals[i], -res.fun)


@pytest.mark.parametrize("d", ALL, ids=IDS)
def test_f_star_is_the_conjugate(d):
    ts = d.g_f(np.linspace(-3, 3, 13))
    assert d.f_star_domain.contains(ts).all()
    for t in ts:
        num = _numeric_conjugate(d, t)
        assert d.conjugate(np.array([t]))[0] == pytest.approx(num, rel=1e-7, abs=1e-7), t
    # outside the domain the conjugate is +inf
    if math.isfinite(d.f_star_domain.hi):
        assert d.conjugate(np.array([d.f_star_domain.hi + 0.5]))[0] == math.inf


@pytest.mark.parametrize("d", ALL, ids=IDS)
def test_activation_maps_into_the_domain(d):
    v = np.linspace(-20, 20, 401)
    assert d.f_star_domain.contains(d.g_f(v)).all()


@pytest.mark.parametrize("d", ALL, ids=IDS)
@given(pq=distribution_pairs(zeros=False), noise=st.lists(st.floats(-1, 1), min_size=6, max_size=6))
def test_optimal_estimator_attains_the_variational_bound(d, pq, noise):
    """E_p[phi*] - E_q[f*(phi*)] = D_f(p, q) at phi* = f'(p/q); any other phi gives less."""
    p, q = pq
    phi = d.optimal_estimator(p, q)
    bound = lambda ph: float(np.sum(p * ph) - np.sum(q * d.conjugate(ph)))  # noqa: E731
    assert bound(phi) == pytest.approx(d(p, q), rel=1e-9, abs=1e-9)
    other = d.g_f(np.asarray(noise[: p.size]) * 3)
    assert bound(other) <= d(p, q) + 1e-12


@pytest.mark.parametrize("d", ALL, ids=IDS)
def test_batched_equals_loop(d, rng):
    p = rng.dirichlet(np.ones(5))
    q = rng.dirichlet(np.ones(5), size=(4, 3))
    q[0, 0, :2] = 0.0
    q[0, 0] /= q[0, 0].sum()
    batched = d(p, q)
    loop = np.array([[d(p, q[i, j]) for j in range(3)] for i in range(4)])
    assert np.array_equal(batched, loop)
    r = Ratio.of(p, q)
    assert np.array_equal(d.of_ratio(r), batched)


def test_no_warnings_on_extreme_inputs():
    """Ratios that overflow, exact zeros and tiny masses: finite or inf, never nan or a warning."""
    p = np.array([1.0 - 1e-300, 1e-300, 0.0])
    q = np.array([1e-310, 1.0 - 1e-310, 0.0])
    for d in ALL:
        v = d(p, q)
        assert not math.isnan(v)


@given(distributions(4))
def test_distribution_strategy_is_normalised(p):
    assert p.sum() == pytest.approx(1.0, abs=1e-12)
    assert (p >= 0).all()


@pytest.mark.parametrize("spec, field", [("nope", "unknown name"), ("kl=2", "takes no parameter"),
                                         ("alpha=1", "must not be 0 or 1"), ("alpha=x", "must be a number"),
                                         ("js_weighted=1.5", "must lie in"), ("alpha=nan", "finite")])
def test_bad_names_raise_fdiverror(spec, field):
    with pytest.raises(FdivError, match=field):
        get_divergence(spec)


def test_parse_divergences_lists_and_dedupes():
    assert [d.key for d in parse_divergences("kl, rkl,kl")] == ["kl", "rkl"]
    assert len(parse_divergences(None)) == len(DIVERGENCES)
    with pytest.raises(FdivError):
        parse_divergences(",")


@pytest.mark.parametrize("d", ALL, ids=IDS)
def test_derivatives_match_finite_differences(d):
    """f*' (the inverse of f') and g_f' against central differences, inside the domain."""
    v = np.linspace(-2.5, 2.5, 41)
    h = 1e-6
    assert np.allclose(d.g_f_prime(v), (d.g_f(v + h) - d.g_f(v - h)) / (2 * h), rtol=1e-6, atol=1e-8)
    t = d.g_f(v)
    t = t[d.f_star_domain.contains(t + 2e-6) & d.f_star_domain.contains(t - 2e-6)]
    if math.isfinite(d.f_prime_at_zero):  # f* has a kink where u* reaches 0 (tv, pearson, alpha > 1)
        t = t[np.abs(t - d.f_prime_at_zero) > 1e-3]
    num = (d.conjugate(t + h) - d.conjugate(t - h)) / (2 * h)
    assert np.allclose(d.f_star_prime(t), num, rtol=1e-5, atol=1e-7)
    # f*' inverts f': f'(f*'(t)) = t where f*'(t) > 0
    u = d.f_star_prime(t)
    pos = u > 1e-9
    if d.name != "tv":
        assert np.allclose(d.f_prime(u[pos]), t[pos], rtol=1e-8, atol=1e-8)


@pytest.mark.parametrize("d", [x for x in ALL if x.f_star_cvx is not None], ids=lambda x: x.key)
def test_cvxpy_conjugate_equals_the_numpy_one(d):
    import cvxpy as cp
    t = d.g_f(np.linspace(-3, 3, 25))
    expr = d.f_star_cvx(cp.Constant(t))
    assert expr.is_convex()
    assert np.allclose(expr.value, d.conjugate(t), rtol=1e-10, atol=1e-12)
    var = cp.Variable(3)
    assert d.f_star_cvx(var).is_dcp()


def test_only_jeffreys_lacks_a_dcp_conjugate():
    assert [d.key for d in DIVERGENCES.values() if d.f_star_cvx is None] == ["jeffreys"]
