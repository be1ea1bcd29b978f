"""The divergence registry: closed forms, boundary limits, conjugates, variational bound."""

import math

import numpy as np
import pytest
from hypothesis import example, given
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


# ------------------------------------------- exactness at extreme ratios (mpmath)
import mpmath  # noqa: E402
from hypothesis import settings  # noqa: E402

from tabular_fdiv.divergences import variational_bound, variational_bound_samples  # noqa: E402

#: Every registry row, and the families at several parameters (alpha on both sides of 0 and 1).
EXTREME = list(DIVERGENCES.values()) + [alpha_divergence(a) for a in (-1.0, 0.3, 2.0, 3.0)] + [
    js_weighted(0.2), js_weighted(0.9)]
EXTREME_IDS = [d.key for d in EXTREME]
MAX = np.finfo(float).max
mpmath.mp.dps = 60


def _mp_f(d):
    """The generator in mpmath, from its defining formula (not from the registry's code)."""
    log, sqrt = mpmath.log, mpmath.sqrt
    a = dict(d.params).get("alpha")
    pi = dict(d.params).get("pi")
    return {
        "kl": lambda u: u * log(u),
        "rkl": lambda u: -log(u),
        "js": lambda u: u * log(u) - (u + 1) * log((1 + u) / 2),
        "tv": lambda u: abs(u - 1) / 2,
        "hellinger": lambda u: (sqrt(u) - 1) ** 2,
        "pearson": lambda u: (u - 1) ** 2,
        "neyman": lambda u: (1 - u) ** 2 / u,
        "jeffreys": lambda u: (u - 1) * log(u),
        "gan": lambda u: u * log(u) - (u + 1) * log(1 + u),
        "js_weighted": lambda u: pi * u * log(u) - (pi * u + 1 - pi) * log(pi * u + 1 - pi),
        "alpha": lambda u: (u ** a - 1 - a * (u - 1)) / (a * (a - 1)),
    }[d.name]


def _mp_fprime(d):
    log, sqrt = mpmath.log, mpmath.sqrt
    a = dict(d.params).get("alpha")
    pi = dict(d.params).get("pi")
    return {
        "kl": lambda u: 1 + log(u),
        "rkl": lambda u: -1 / u,
        "js": lambda u: log(2) + log(u) - log(1 + u),
        "tv": lambda u: mpmath.sign(u - 1) / 2,
        "hellinger": lambda u: 1 - 1 / sqrt(u),
        "pearson": lambda u: 2 * (u - 1),
        "neyman": lambda u: 1 - 1 / u ** 2,
        "jeffreys": lambda u: 1 + log(u) - 1 / u,
        "gan": lambda u: log(u) - log(1 + u),
        "js_weighted": lambda u: pi * (log(u) - log(pi * u + 1 - pi)),
        "alpha": lambda u: (u ** (a - 1) - 1) / (a - 1),
    }[d.name]


def _mp_terms(d, p, q):
    """``q f(p / q)`` per entry (p, q > 0), in 60 digits from the float inputs' exact values."""
    f = _mp_f(d)
    return [mpmath.mpf(float(y)) * f(mpmath.mpf(float(x)) / mpmath.mpf(float(y))) for x, y in zip(p, q)]


def _as_float(x) -> float:
    """The float nearest an mpmath value, ``+-inf`` beyond float64's range."""
    return math.copysign(math.inf, x) if abs(x) > MAX else float(x)


def _close(got: float, want, rel: float = 1e-12, abs_: float = 0.0) -> bool:
    w = _as_float(want)
    if math.isinf(w):
        return got == w
    return abs(got - w) <= rel * abs(w) + abs_


#: q down to 1e-300, subnormal and the smallest subnormal; ratios that overflow and that underflow.
TINY_MASSES = [1e-10, 1e-100, 1e-200, 1e-300, 1e-305, 1e-310, 1e-320, 5e-324]
EXTREME_PAIRS = (
    [((0.5, 0.5), (x, 1.0 - x)) for x in TINY_MASSES]
    + [((x, 1.0 - x), (0.5, 0.5)) for x in TINY_MASSES]
    + [((0.5, 0.5), (1.0 - x, x)) for x in TINY_MASSES]
    + [((1e-300, 0.3, 0.7 - 1e-300), (1e-20, 1e-310, 1.0 - 1e-20)),
       ((1e-310, 2e-310, 1.0), (3e-320, 1e-308, 1.0)),
       ((0.2, 0.3, 0.5), (0.5, 0.3, 0.2))]
)


@pytest.mark.parametrize("d", EXTREME, ids=EXTREME_IDS)
@pytest.mark.parametrize("pq", EXTREME_PAIRS, ids=lambda pq: f"p={pq[0]},q={pq[1]}")
def test_exact_at_extreme_ratios(d, pq):
    """D_f within 1e-12 (relative) of a 60-digit reference for q down to the smallest subnormal;
    ``inf`` exactly where the value is beyond float64."""
    p, q = (np.array(x, dtype=float) for x in pq)
    want = mpmath.fsum(_mp_terms(d, p, q))
    got = float(d(p, q))
    assert _close(got, want), (got, want)
    # the shared-ratio path gives the same numbers
    assert float(d.of_ratio(Ratio.of(p, q))) == got


@pytest.mark.parametrize("d", EXTREME, ids=EXTREME_IDS)
@settings(max_examples=150, deadline=None)
@given(p=st.floats(5e-324, 1.0), q=st.floats(5e-324, 1.0))
@example(p=0.75, q=2.225073858507203e-309)  # alpha=2: 1.26e308 fits a float, p^2/q does not (found by CI)
def test_every_term_matches_high_precision(d, p, q):
    """Each term ``q f(p/q)`` of two positive floats, subnormals included: relative 1e-12, up to the
    rounding that the inputs themselves carry near ``p = q`` (a few ulps of ``p + q``)."""
    got = float(d.terms(np.array([p]), np.array([q]))[0])
    want = _mp_terms(d, [p], [q])[0]
    assert _close(got, want, abs_=1e-14 * (p + q) + 1e-321), (got, want)


def test_reported_overflows_are_gone():
    neyman, kl = DIVERGENCES["neyman"], DIVERGENCES["kl"]
    half = np.array([0.5, 0.5])
    for x in (1e-200, 1e-300, 1e-310):
        q = np.array([x, 1.0 - x])
        want = float(mpmath.fsum(_mp_terms(neyman, half, q)))
        assert neyman(half, q) == pytest.approx(want, rel=1e-14)
        assert want == pytest.approx(1.0, rel=1e-12)
    v = kl(half, np.array([1.0 - 1e-310, 1e-310]))
    assert v == pytest.approx(356.2075422335172, rel=1e-14)
    assert v == pytest.approx(float(mpmath.fsum(_mp_terms(kl, half, np.array([1.0 - 1e-310, 1e-310])))), rel=1e-14)
    # true overflow stays inf: (1/2)^2 / 1e-310 is beyond float64
    assert DIVERGENCES["pearson"](half, np.array([1e-310, 1.0 - 1e-310])) == math.inf


@pytest.mark.parametrize("d", EXTREME, ids=EXTREME_IDS)
def test_shared_ratio_with_edges_and_wide_entries_equals_the_loop(d):
    """Zeros, overflowing and subnormal ratios in one batch: the shared Ratio path, the batched call
    and the row-by-row loop agree bit for bit (the engine's path is elementwise)."""
    p = np.array([0.5, 0.5 - 1e-300, 1e-300, 0.0])
    q = np.array([[1e-310, 0.5, 0.5, 0.0], [0.25, 0.25, 0.25, 0.25], [0.0, 1.0, 5e-324, 0.0],
                  [1.0 - 1e-320, 1e-320, 0.0, 0.0]])
    r = Ratio.of(p, q)
    assert r.wide is not None and r.edge is not None
    batched = d(p, q)
    assert np.array_equal(d.of_ratio(r), batched)
    assert np.array_equal(batched, np.array([d(p, row) for row in q]))
    assert not np.isnan(batched).any()


@pytest.mark.parametrize("d", EXTREME, ids=EXTREME_IDS)
@pytest.mark.parametrize("pq", EXTREME_PAIRS[:-1], ids=lambda pq: f"p={pq[0]},q={pq[1]}")
def test_optimal_estimator_exact_at_extreme_ratios(d, pq):
    p, q = (np.array(x, dtype=float) for x in pq)
    got = d.optimal_estimator(p, q)
    fp = _mp_fprime(d)
    for g, x, y in zip(got, p, q):
        want = fp(mpmath.mpf(float(x)) / mpmath.mpf(float(y)))
        assert _close(float(g), want, rel=1e-12, abs_=1e-15), (float(g), want, x, y)


# ---------------------------------------------------------- variational bound
@pytest.mark.parametrize("d", EXTREME, ids=EXTREME_IDS)
@given(pq=distribution_pairs())
def test_variational_bound_at_the_optimum_is_the_divergence(d, pq):
    """With phi* = f'(p/q) the bound equals D_f term by term, boundary terms (and inf) included."""
    p, q = pq
    v = variational_bound(d, p, q, d.optimal_estimator(p, q))
    want = d(p, q)
    assert not math.isnan(v)
    if math.isinf(want):
        assert v == want
    else:
        assert v == pytest.approx(want, rel=1e-9, abs=1e-9)


@pytest.mark.parametrize("d", EXTREME, ids=EXTREME_IDS)
@pytest.mark.parametrize("pq", EXTREME_PAIRS, ids=lambda pq: f"p={pq[0]},q={pq[1]}")
def test_variational_bound_at_the_optimum_at_extreme_ratios(d, pq):
    """Where phi* and f*(phi*) are floats the bound is D_f; where phi* rounds onto the edge of
    dom f* (js at p/q = 1e100: f'(u) = log 2 - 2e-100 is log 2) or f*(phi*) overflows, it is -inf:
    a true (trivial) lower bound, never nan."""
    p, q = (np.array(x, dtype=float) for x in pq)
    phi = d.optimal_estimator(p, q)
    v = float(variational_bound(d, p, q, phi))
    want = float(d(p, q))
    assert not math.isnan(v)
    if np.isfinite(d.conjugate(phi[q > 0])).all() and (phi[p > 0] > -math.inf).all():
        assert v == (want if math.isinf(want) else pytest.approx(want, rel=1e-9, abs=1e-12))
    else:
        assert v == -math.inf


@pytest.mark.parametrize("d", EXTREME, ids=EXTREME_IDS)
def test_variational_bound_boundary_rule(d):
    """q = 0: no E_q contribution (even outside dom f*); p = 0: no E_p contribution (even phi = +-inf);
    q > 0 with phi outside dom f*, or p > 0 with phi = -inf: -inf.  Never nan, never a warning."""
    hi = d.f_star_domain.hi
    outside = hi + 1.0 if math.isfinite(hi) else math.inf  # f*(outside) = +inf
    inside = d.phi_at_one
    p = np.array([0.6, 0.4, 0.0])
    q = np.array([0.5, 0.5, 0.0])
    base = float(variational_bound(d, p, q, np.array([inside, inside, inside])))
    assert base == pytest.approx(d.f_at_one)
    # the p = q = 0 outcome: anything there contributes nothing
    for junk in (outside, math.inf, -math.inf):
        assert variational_bound(d, p, q, np.array([inside, inside, junk])) == base
    # q = 0 < p: only E_p counts, whatever f*(phi) is
    p2, q2 = np.array([0.5, 0.5]), np.array([1.0, 0.0])
    assert variational_bound(d, p2, q2, np.array([inside, outside])) == (
        math.inf if math.isinf(outside)
        else pytest.approx(0.5 * inside + 0.5 * outside - d.conjugate(np.array([inside]))[0]))
    # p = 0 < q with phi = +inf: E_p ignores it, E_q sees f*(+inf) = +inf -> -inf
    assert variational_bound(d, q2, p2, np.array([inside, math.inf])) == -math.inf
    # q > 0 outside the domain -> -inf, even against an infinite E_p
    assert variational_bound(d, p, q, np.array([math.inf, outside, inside])) == -math.inf
    # p > 0 with phi = -inf -> -inf, even where f*(-inf) = -inf makes -E_q infinite
    assert variational_bound(d, p, q, np.array([-math.inf, inside, inside])) == -math.inf
    # p = 0 < q with phi = -inf is the optimal estimator there: it contributes q f(0+)
    v = variational_bound(d, np.array([1.0, 0.0]), np.array([0.5, 0.5]), np.array([d.phi_at_one, -math.inf]))
    assert not math.isnan(v)
    assert v == (math.inf if math.isinf(d.f_at_zero) else pytest.approx(
        d.phi_at_one - 0.5 * d.conjugate(np.array([d.phi_at_one]))[0] + 0.5 * d.f_at_zero))


def test_variational_bound_broadcasts_and_sums_over_axis(rng):
    d = DIVERGENCES["js"]
    p = rng.dirichlet(np.ones(4), size=3)
    q = rng.dirichlet(np.ones(4))
    phi = d.g_f(rng.normal(size=4))
    v = variational_bound(d, p, q, phi)
    assert v.shape == (3,)
    assert np.allclose(v, [np.sum(row * phi) - np.sum(q * d.conjugate(phi)) for row in p], rtol=1e-14)
    assert float(variational_bound("js", p[0], q, phi, axis=None)) == pytest.approx(v[0], rel=1e-14)


@pytest.mark.parametrize("d", EXTREME, ids=EXTREME_IDS)
def test_sample_bound_is_the_weighted_bound_with_equal_weights(d, rng):
    phi_p = d.g_f(rng.normal(size=7))
    phi_q = d.g_f(rng.normal(size=5))
    want = phi_p.mean() - d.conjugate(phi_q).mean()
    assert variational_bound_samples(d, phi_p, phi_q) == pytest.approx(want, rel=1e-12, abs=1e-12)
    assert variational_bound_samples(d, phi_p, np.array([])) == pytest.approx(phi_p.mean(), rel=1e-12)
    assert variational_bound_samples(d, np.array([]), np.array([])) == 0.0
    if math.isfinite(d.f_star_domain.hi):
        assert variational_bound_samples(d, phi_p, np.append(phi_q, d.f_star_domain.hi + 1)) == -math.inf


@pytest.mark.parametrize("name", ["kl", "rkl", "js", "gan", "neyman", "tv", "alpha"])
def test_sample_bound_on_torch_carries_gradients(name):
    torch = pytest.importorskip("torch")
    pytest.importorskip("array_api_compat")
    d = DIVERGENCES[name]
    v = torch.linspace(-2, 2, 5, dtype=torch.float64, requires_grad=True)
    w = torch.linspace(-1, 3, 4, dtype=torch.float64, requires_grad=True)
    out = variational_bound_samples(d, d.g_f(v), d.g_f(w))
    out.backward()
    want = variational_bound_samples(d, d.g_f(v.detach().numpy()), d.g_f(w.detach().numpy()))
    assert float(out.detach()) == pytest.approx(want, rel=1e-12)
    assert torch.isfinite(v.grad).all() and torch.isfinite(w.grad).all()
    if math.isfinite(d.f_star_domain.hi):  # outside the domain: -inf, and still no nan gradient
        w2 = torch.tensor([d.f_star_domain.hi + 1.0, 0.0], dtype=torch.float64, requires_grad=True)
        out2 = variational_bound_samples(d, d.g_f(v), w2)
        assert float(out2.detach()) == -math.inf
        out2.backward()
        assert not torch.isnan(w2.grad).any()


def test_conjugate_at_minus_infinity_is_minus_f_at_zero():
    for d in EXTREME:
        assert d.conjugate(np.array([-math.inf]))[0] == -d.f_at_zero


def test_a_record_without_an_exact_perspective_falls_back_to_the_limits():
    """A Divergence built outside the registry (no ``perspective``): q f(p/q) as written, a ratio
    that is not a normal float taken at its limit; still no nan and no warning."""
    import dataclasses

    plain = dataclasses.replace(DIVERGENCES["kl"], perspective=None, f_prime_log=None, name="plain", key="plain")
    p, q = np.array([0.2, 0.3, 0.5]), np.array([0.5, 0.3, 0.2])
    assert plain(p, q) == pytest.approx(DIVERGENCES["kl"](p, q), rel=1e-14)
    half = np.array([0.5, 0.5])
    assert plain(half, np.array([1.0 - 1e-310, 1e-310])) == math.inf  # the q = 0 limit, p f'(inf)
    assert plain(np.array([1e-320, 1.0]), half) == pytest.approx(math.log(2.0))  # the p = 0 limit, q f(0) = 0
    assert plain.optimal_estimator(half, np.array([1.0, 1e-320]))[1] == math.inf


# ------------------------------------------- capabilities are fields of the record, tied to its formulas
from tabular_fdiv.divergences import FAMILIES, AlphaSum, ChainRule  # noqa: E402
from tabular_fdiv.registry import Registry, UnknownName, check_options  # noqa: E402

CHAIN = [d for d in ALL if isinstance(d.trajectory, ChainRule)]
ALPHA_SUMS = [d for d in ALL if isinstance(d.trajectory, AlphaSum)]


def test_the_recursions_are_the_rows_the_paper_factorises():
    assert {d.key for d in CHAIN} == {"kl", "rkl", "jeffreys"}
    assert {d.key for d in ALPHA_SUMS} == {"hellinger", "pearson", "neyman", "alpha", "alpha=2", "alpha=-1",
                                           "alpha=0.3"}
    assert all(d.trajectory is None for d in ALL if d.name in ("js", "tv", "gan", "js_weighted"))


@pytest.mark.parametrize("d", CHAIN, ids=lambda d: d.key)
@given(pq=distribution_pairs())
def test_a_chain_rule_record_is_its_weighted_kl_and_rkl(d, pq):
    """On one step the chain rule is the definition: D = forward KL(p || q) + reverse KL(q || p)."""
    p, q = pq
    form, kl = d.trajectory, DIVERGENCES["kl"]
    want = sum(w * v for w, v in ((form.forward, kl(p, q)), (form.reverse, kl(q, p))) if w)  # a 0 weight: no term
    assert d(p, q) == pytest.approx(want, rel=1e-12, abs=1e-15) or (math.isinf(d(p, q)) and math.isinf(want))


@pytest.mark.parametrize("d", ALPHA_SUMS, ids=lambda d: d.key)
@given(pq=distribution_pairs())
def test_an_alpha_sum_record_is_its_sum_less_one_over_den(d, pq):
    """On one step ``S_a = sum p^a q^(1-a)`` and ``D = (S_a - 1) / den``.

    Infinite off the support where a > 1 or a < 0.
    """
    p, q = pq
    a, den = d.trajectory.order, d.trajectory.den
    both = (p > 0) & (q > 0)
    if (a > 1 and np.any((p > 0) & (q == 0))) or (a < 0 and np.any((q > 0) & (p == 0))):
        assert d(p, q) == math.inf
        return
    s = float(np.sum(p[both] ** a * q[both] ** (1.0 - a)))
    assert d(p, q) == pytest.approx((s - 1.0) / den, rel=1e-10, abs=1e-12)


@pytest.mark.parametrize("d", [d for d in ALL if d.vim_closed_form is not None], ids=lambda d: d.key)
def test_the_hand_derived_vim_objective_is_the_registry_one(d, rng):
    assert {e.key for e in ALL if e.vim_closed_form is not None} == {"kl", "rkl", "js", "gan"}
    for _ in range(10):
        p, q, V = rng.dirichlet(np.ones(5)), rng.dirichlet(np.ones(5)), rng.normal(0, 2, 5)
        assert d.vim_closed_form(p, q, V) == pytest.approx(float(variational_bound(d, p, q, d.g_f(V), axis=None)),
                                                           rel=1e-12, abs=1e-12)


def test_every_row_and_family_has_a_convex_program():
    assert all(d.cvx_perspective is not None for d in ALL)
    assert [f.name for f in FAMILIES.values()] == ["js_weighted", "alpha"]
    assert all(DIVERGENCES[f.name].key == f.name for f in FAMILIES.values())  # the default row of each family


# ------------------------------------------------------------ the generic registry
def test_the_registry_registers_looks_up_and_says_what_was_meant():
    from dataclasses import dataclass

    @dataclass(frozen=True)
    class Rec:
        name: str

    reg: Registry[Rec] = Registry("colour", "colour", (Rec("red"), Rec("green")))
    assert list(reg) == ["red", "green"] and reg.names() == ("red", "green") and len(reg) == 2
    assert reg.lookup(" RED ") is reg["red"] and "red" in reg and "RED" not in reg
    with pytest.raises(UnknownName, match=r"colour: unknown colour 'gren' \(did you mean 'green'\?\) "
                                          r"\(known: red, green\)"):
        reg.lookup("gren")
    with pytest.raises(KeyError):  # a mapping: a miss is a KeyError too
        reg["blue"]
    assert reg.get("blue") is None
    for bad in ("", "Blue", "a=b", "a,b", "two words"):
        with pytest.raises(FdivError, match="registered name must be"):
            reg.register(Rec(bad))
    with pytest.raises(FdivError, match="already registered"):
        reg.register(Rec("red"))
    other = Rec("red")
    assert reg.register(other, replace=True) is other and reg["red"] is other
    reg.add_resolver(lambda name: Rec(name) if name.startswith("#") else None, "hex codes such as #ff0000")
    assert reg.lookup("#00ff00") == Rec("#00ff00") and "#00ff00" not in reg
    with pytest.raises(UnknownName, match="; hex codes such as #ff0000\\)"):
        reg.lookup("mauve")
    assert reg.unregister("green") == Rec("green") and list(reg) == ["red"]
    with pytest.raises(UnknownName):
        reg.unregister("green")


def test_one_option_rule_for_every_record():
    check_options("dre", ["seed"], ("iterations", "seed"))
    with pytest.raises(FdivError, match=r"^itrations: does not apply to dre \(did you mean 'iterations'\?\) "
                                        r"\(options: iterations, seed\)$"):
        check_options("dre", ["itrations"], ("iterations", "seed"))
    with pytest.raises(FdivError, match=r"\(options: none\)"):
        check_options("the tabular estimator", ["steps"], ())
