"""Fixtures for the tracking tests."""

from __future__ import annotations

import numpy as np
import pytest


@pytest.fixture
def rng() -> np.random.Generator:
    """A seeded generator; every random test draws from it."""
    return np.random.default_rng(20240611)


def random_spd(rng: np.random.Generator, n: int, batch: tuple[int, ...] = ()) -> np.ndarray:
    """Random well-conditioned SPD matrices of shape ``batch + (n, n)``."""
    a = rng.normal(size=batch + (n, n))
    return a @ np.swapaxes(a, -1, -2) + n * np.eye(n)
