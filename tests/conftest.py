"""Shared fixtures: one seeded generator per test, and the hypothesis profile."""

import numpy as np
import pytest
from hypothesis import HealthCheck, settings

settings.register_profile("default", max_examples=60, deadline=None,
                          suppress_health_check=[HealthCheck.too_slow])
settings.load_profile("default")


@pytest.fixture
def rng() -> np.random.Generator:
    """A generator seeded once per test: same seed, same draws."""
    return np.random.default_rng(20201213)
