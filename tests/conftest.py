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
