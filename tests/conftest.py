"""Shared test configuration: a derandomized hypothesis profile and seeded random helpers."""

import os

import numpy as np
import pytest
from hypothesis import HealthCheck, settings

# Every random draw is seeded: hypothesis runs derandomized everywhere, with more examples in CI.
settings.register_profile(
    "ci", derandomize=True, max_examples=300, deadline=None, suppress_health_check=[HealthCheck.too_slow]
)
settings.register_profile(
    "dev", derandomize=True, max_examples=100, deadline=None, suppress_health_check=[HealthCheck.too_slow]
)
settings.load_profile(os.environ.get("BORESIGHT_HYPOTHESIS_PROFILE", "ci" if os.environ.get("CI") else "dev"))


@pytest.fixture
def rng():
    """A seeded Generator; tests that need several streams derive them from their own seeds."""
    return np.random.default_rng(20261213)


def random_quats(rng, n):
    """n uniformly distributed unit quaternions (normalized Gaussian 4-vectors), shape (n, 4)."""
    q = rng.normal(size=(n, 4))
    return q / np.linalg.norm(q, axis=-1, keepdims=True)
