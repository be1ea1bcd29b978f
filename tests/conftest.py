"""Shared fixtures: one seeded generator per test, and the hypothesis profile."""

import os

import numpy as np
import pytest
from hypothesis import HealthCheck, settings

settings.register_profile("default", max_examples=60, deadline=None,
                          suppress_health_check=[HealthCheck.too_slow])
# CI (CI=true) draws the same examples every run, so that a landing never hinges on a new random draw;
# local runs keep exploring new ones (and a failure they find is pinned with @example).
settings.register_profile("ci", parent=settings.get_profile("default"), derandomize=True)
settings.load_profile("ci" if os.environ.get("CI") == "true" else "default")


@pytest.fixture
def rng() -> np.random.Generator:
    """A generator seeded once per test: same seed, same draws."""
    return np.random.default_rng(20201213)


@pytest.fixture(scope="session")
def quick_reproduction(tmp_path_factory):
    """One ``fdiv reproduce --quick --json`` (with the committed MuJoCo runs) shared by the tests that read it.

    Returns ``(doc, out)``: the JSON document and the output folder.  It takes minutes, so the suite
    runs it once, not once per test.
    """
    import json
    from pathlib import Path

    from typer.testing import CliRunner

    from tabular_fdiv_cli import app

    out = tmp_path_factory.mktemp("reproduction") / "figs"
    runs = Path(__file__).resolve().parents[1] / "results" / "mujoco" / "main"
    res = CliRunner().invoke(app, ["reproduce", "--quick", "--out", str(out), "--json", "--mujoco-runs", str(runs)])
    assert res.exit_code == 0, res.stderr
    return json.loads(res.stdout), out
