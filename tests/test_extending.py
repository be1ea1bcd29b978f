"""docs/extending.md, done: a user's module registers a divergence, a problem factory and an estimator.

The extension lives in a temporary module written by the test (as a user's
would live in their own package), registers through the public API only
(``DIVERGENCES.register``, ``ENVIRONMENTS.register``,
``ESTIMATOR_REGISTRY.register``), and real commands then run on it: ``fdiv
enumerate``, ``fdiv optimize`` (the convex program comes from the record's
``cvx_perspective``) and ``fdiv estimate``, checked against brute force.
"""

import dataclasses
import importlib
import itertools
import json
import sys
import textwrap

import numpy as np
import pytest
from tabular_fdiv_cli.app import build_app
from typer.testing import CliRunner

from tabular_fdiv import FdivError, get_divergence, make_problem, parse_divergences
from tabular_fdiv.analysis.estimation import ESTIMATOR_REGISTRY, get_estimator
from tabular_fdiv.analysis.evaluate import evaluate_class, level_distributions, trajectory_table
from tabular_fdiv.divergences import DIVERGENCES, alpha_divergence, perspective_cvx, variational_bound
from tabular_fdiv.problems import ENVIRONMENTS
from tabular_fdiv.trajectory import supports_dp

#: The user's module: what docs/extending.md tells them to write, nothing more.
EXTENSION = textwrap.dedent('''
    """My extension: the triangular discrimination, a ring of states, a smoothed plug-in estimator."""

    import math
    from dataclasses import dataclass
    from typing import ClassVar

    import numpy as np

    from tabular_fdiv.analysis.estimation import ESTIMATOR_REGISTRY, Estimator
    from tabular_fdiv.divergences import DIVERGENCES, Divergence, Interval
    from tabular_fdiv.errors import FdivError
    from tabular_fdiv.mdp import FiniteMDP
    from tabular_fdiv.policy import get_noise
    from tabular_fdiv.problems import ENVIRONMENTS, Factory, Problem, Settings
    from tabular_fdiv.problems.record import ClassSpec, check_eps, deterministic_class, option


    def _cvx_h(v):  # v f(1/v) = (1 - v)^2 / (1 + v) = v - 3 + 4 / (1 + v), convex
        import cvxpy as cp

        return v - 3.0 + 4.0 * cp.inv_pos(1.0 + v)


    TRIANGULAR = DIVERGENCES.register(Divergence(
        name="triangular",
        title="triangular discrimination sum (p - q)^2 / (p + q)",
        f=lambda u: (u - 1.0) ** 2 / (u + 1.0),
        f_star=lambda t: np.where(t >= -3.0, 4.0 - t - 4.0 * np.sqrt(np.maximum(1.0 - t, 0.0)), -1.0),
        f_prime=lambda u: (u - 1.0) * (u + 3.0) / (u + 1.0) ** 2,
        g_f=lambda v: -np.expm1(-np.asarray(v, dtype=float)),
        f_star_domain=Interval(-math.inf, 1.0, hi_closed=True),
        f_at_zero=1.0,
        f_prime_at_zero=-3.0,
        f_prime_at_inf=1.0,
        perspective=lambda r: (r.ps - r.qs) ** 2 / (r.ps + r.qs),
        cvx_perspective=_cvx_h,
    ))


    @dataclass(frozen=True)
    class RingSettings(Settings):
        """A ring of states: ``stay`` or ``step`` to the next state; the expert steps.

        Attributes:
            ring_states: the number of states, in [2, 8].
            eps: control noise of the class and the expert, in [0, 1].
        """

        kind: ClassVar[str] = "ring"
        ring_states: int = option(3, type=int, help="Ring only: the number of states, in [2, 8].")
        eps: float = option(0.1, type=float, help="Control noise of the class.")

        def __post_init__(self):
            if isinstance(self.ring_states, bool) or not 2 <= int(self.ring_states) <= 8:
                raise FdivError(f"ring_states: must be an integer in [2, 8], got {self.ring_states!r}")
            object.__setattr__(self, "ring_states", int(self.ring_states))
            object.__setattr__(self, "eps", check_eps("eps", self.eps))

        def build(self):
            S = self.ring_states
            P = np.zeros((S, 2, S))
            P[np.arange(S), 0, np.arange(S)] = 1.0  # stay
            P[np.arange(S), 1, (np.arange(S) + 1) % S] = 1.0  # step
            mdp = FiniteMDP(P, np.eye(S)[0], 3, states=tuple(f"s{i}" for i in range(S)),
                            actions=("stay", "step"), name="ring")
            spec = ClassSpec("deterministic", "uniform", self.eps)
            expert = get_noise("uniform")(np.tile([0.0, 1.0], (S, 1)), self.eps)
            return Problem(mdp, expert, deterministic_class(mdp, spec), self, spec)


    RING = ENVIRONMENTS.register(Factory("ring", RingSettings, "a ring of states; the expert steps"))


    def _smoothed(d, p_hat, q_hat, features, smoothing=0.05):
        """Plug-in on both empirical distributions mixed with the uniform one: estimates[n, R]."""
        if not 0.0 < float(smoothing) < 1.0:
            raise FdivError(f"smoothing: must lie in (0, 1), got {smoothing!r}")
        X = p_hat.shape[-1]
        mix = lambda x: (1.0 - smoothing) * x + smoothing / X
        return d(mix(p_hat)[None], mix(q_hat), axis=-1)


    SMOOTHED = ESTIMATOR_REGISTRY.register(Estimator(
        "smoothed", _smoothed, ("smoothing",), "plug-in on add-uniform smoothed empirical distributions"))
''')


@pytest.fixture
def extension(tmp_path, monkeypatch):
    """The user's module, imported (its import registers), and unregistered afterwards."""
    (tmp_path / "my_extension.py").write_text(EXTENSION)
    monkeypatch.syspath_prepend(str(tmp_path))
    try:
        yield importlib.import_module("my_extension")
    finally:
        for registry, name in ((DIVERGENCES, "triangular"), (ENVIRONMENTS, "ring"), (ESTIMATOR_REGISTRY, "smoothed")):
            if name in registry:
                registry.unregister(name)
        sys.modules.pop("my_extension", None)
    assert "triangular" not in DIVERGENCES and "ring" not in ENVIRONMENTS and "smoothed" not in ESTIMATOR_REGISTRY


def invoke(*args):
    """A real ``fdiv`` command on an application built now (so it reads the registries as they are)."""
    result = CliRunner().invoke(build_app(), [str(a) for a in args])
    assert result.exit_code == 0, result.output
    return json.loads(result.stdout)


def _brute_force(problem):
    """Every policy of the class as a choice tuple and its average state-action distribution, by a plain loop."""
    mdp, pc = problem.mdp, problem.policy_class
    P = np.asarray(mdp.P.toarray() if hasattr(mdp.P, "toarray") else mdp.P).reshape(mdp.n_states, mdp.n_actions, -1)

    def occupancy(pi):
        rho, total = np.asarray(mdp.rho0, dtype=float), np.zeros((mdp.n_states, mdp.n_actions))
        for _ in range(mdp.horizon):
            total += rho[:, None] * pi
            rho = np.einsum("s,sa,sat->t", rho, pi, P)
        return total / mdp.horizon

    out = {}
    for k in itertools.product(*(range(n) for n in pc.sizes)):
        pi = np.stack([pc.options[s][c] for s, c in enumerate(k)])
        out[pc.name(np.array(k))] = occupancy(pi)
    return occupancy(problem.expert), out


def _triangular(p, q):
    """The triangular discrimination written out: sum (p - q)^2 / (p + q) over the support of p + q."""
    p, q = np.ravel(p), np.ravel(q)
    on = (p + q) > 0
    return float(np.sum((p[on] - q[on]) ** 2 / (p[on] + q[on])))


# ------------------------------------------------------------ add a divergence
def test_a_registered_divergence_is_a_registry_row(extension, rng):
    d = get_divergence("Triangular ")
    assert d is extension.TRIANGULAR and d in parse_divergences("all")
    assert [e.key for e in parse_divergences("kl,triangular")] == ["kl", "triangular"]
    with pytest.raises(FdivError, match="did you mean 'triangular'"):
        get_divergence("triangulr")
    with pytest.raises(FdivError, match="already registered"):
        DIVERGENCES.register(d)
    for _ in range(20):
        p, q = rng.dirichlet(np.ones(6)), rng.dirichlet(np.ones(6))
        p[rng.integers(6)], q[rng.integers(6)] = 0.0, 0.0
        p, q = p / p.sum(), q / q.sum()
        assert float(d(p, q)) == pytest.approx(_triangular(p, q), rel=1e-12, abs=1e-15)  # boundary terms included
        phi = d.optimal_estimator(p, q)  # f'(p/q) with its limits: the variational bound is attained
        assert float(variational_bound(d, p, q, phi)) == pytest.approx(_triangular(p, q), rel=1e-10, abs=1e-12)
    # f* is the conjugate: sup_u (t u - f(u)) on a fine grid, at points of the domain
    u = np.concatenate([[0.0], np.logspace(-8, 8, 200_001)])
    f = np.concatenate([[d.f_at_zero], d.f(u[1:])])
    for t in (-5.0, -3.0, -1.0, 0.0, 0.5, 0.9):
        assert float(d.conjugate(np.array([t]))[0]) == pytest.approx(np.max(t * u - f), abs=1e-6)


def test_a_registered_divergence_has_its_convex_program(extension, rng):
    import cvxpy as cp

    d = get_divergence("triangular")
    p = rng.dirichlet(np.ones(5))
    p[1] = 0.0
    q = cp.Variable(5, nonneg=True)
    expr, cons = perspective_cvx(d, p / p.sum(), q)
    assert expr.is_dcp() and cons == []  # f(0+) = 1 is finite: no support constraint
    q.value = rng.dirichlet(np.ones(5))
    assert expr.value == pytest.approx(_triangular(p / p.sum(), q.value), rel=1e-12)


# ------------------------------------------------------- add a problem factory
def test_a_registered_factory_is_an_environment(extension):
    problem = make_problem("ring", ring_states=4, eps=0.2)
    assert problem.settings == extension.RingSettings(4, 0.2) and problem.policy_class.size == 2 ** 4
    with pytest.raises(FdivError, match="did you mean 'ring'"):
        make_problem("rng")
    with pytest.raises(FdivError, match="horizon: does not apply to ring problems"):
        make_problem("ring", horizon=3)


def test_enumerate_runs_on_the_new_factory_and_divergence(extension):
    doc = invoke("enumerate", "--env", "ring", "--ring-states", 3, "--eps", 0.1,
                 "--divergence", "triangular,kl", "--json")
    expert, learners = _brute_force(make_problem("ring", ring_states=3, eps=0.1))
    assert doc["n_policies"] == len(learners) == 8
    for row in doc["policies"]:
        q = learners[row["name"]]
        assert row["divergences"]["triangular"] == pytest.approx(_triangular(expert, q), rel=1e-12, abs=1e-15)
    best = min(learners, key=lambda k: _triangular(expert, learners[k]))
    assert doc["optimal"]["triangular"]["policy"] == best


def test_optimize_certifies_the_new_divergence_by_its_convex_program(extension):
    doc = invoke("optimize", "--env", "ring", "--ring-states", 3, "--divergence", "triangular", "--json")
    expert, learners = _brute_force(make_problem("ring", ring_states=3))
    truth = min(_triangular(expert, q) for q in learners.values())
    opt = doc["optima"]["triangular"]
    best = min(learners, key=lambda k: _triangular(expert, learners[k]))
    assert opt["certified"] is True and opt["policy_name"] == best
    assert opt["value"] == pytest.approx(truth, rel=1e-12, abs=1e-15)  # the engine's exact value of the optimum
    assert opt["lower_bound"] <= opt["value"] and opt["value"] - opt["lower_bound"] <= 1e-9 * max(1.0, opt["value"])


def test_the_trajectory_level_enumerates_a_divergence_without_a_recursion(extension):
    problem = make_problem("ring", ring_states=3)
    res = evaluate_class(problem, level="trajectory", divergences="triangular")
    assert get_divergence("triangular").trajectory is None
    assert np.all(np.isfinite(res.values["triangular"])) and res.values["triangular"].shape == (8,)


def test_a_registered_recursion_is_asked_of_the_record(extension):
    """A user's record with an AlphaSum recursion is exact at the trajectory level without enumeration."""
    cubic = DIVERGENCES.register(dataclasses.replace(alpha_divergence(3.0), name="cubic", key="cubic"))
    try:
        problem = make_problem("ring", ring_states=3, eps=0.2)
        pi = problem.policies.pi
        assert supports_dp("cubic") and not supports_dp("triangular")
        by_recursion = trajectory_table(problem.mdp, problem.expert, pi, [cubic])["cubic"]
        p, q = level_distributions(problem.mdp, problem.expert, pi, "trajectory")  # every trajectory, enumerated
        assert np.allclose(by_recursion, cubic(p, q), rtol=1e-10, atol=1e-14)
    finally:
        DIVERGENCES.unregister("cubic")


# ------------------------------------------------------------ add an estimator
def test_a_registered_estimator_runs_in_fdiv_estimate(extension):
    est = get_estimator("smoothed")
    assert est is extension.SMOOTHED
    with pytest.raises(FdivError, match="did you mean 'smoothed'"):
        get_estimator("smoothd")
    with pytest.raises(FdivError, match="bound: does not apply to the smoothed estimator"):
        est(get_divergence("kl"), np.full((1, 2), 0.5), np.full((1, 1, 2), 0.5), np.eye(2), bound=3.0)
    d = get_divergence("triangular")
    p_hat, q_hat = np.array([[1.0, 0.0]]), np.array([[[0.0, 1.0]]])
    mixed_p, mixed_q = np.array([0.975, 0.025]), np.array([0.025, 0.975])  # smoothing 0.05, X = 2
    assert est(d, p_hat, q_hat, np.eye(2))[0, 0] == pytest.approx(_triangular(mixed_p, mixed_q), rel=1e-12)
    doc = invoke("estimate", "--env", "ring", "--estimator", "smoothed", "--divergence", "triangular",
                 "--samples", 60, "--repeats", 3, "--json")
    assert doc["estimator"] == "smoothed" and doc["n_policies"] == 8
    assert all(np.isfinite(r["estimate_mean"]) and r["divergence"] == "triangular" for r in doc["results"])
