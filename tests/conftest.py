import os
from pathlib import Path

import numpy as np
import pytest

os.environ.setdefault("HF_HUB_OFFLINE", "1")
SHARED = Path(__file__).resolve().parents[1].parent / "shared"


@pytest.fixture
def rng() -> np.random.Generator:
    return np.random.default_rng(20261214)


@pytest.fixture(scope="session")
def shared_dir() -> Path:
    if not SHARED.exists():
        pytest.skip("../shared not present")
    return SHARED


def _two_box_clip(path: Path, rng: np.random.Generator, n: int = 30) -> Path:
    """A 160x120, 10 fps mp4 of ``n`` frames: a green box on a noisy beige table from the
    start, an orange one put down at frame 15 (the pixel perception's smallest scene)."""
    import cv2

    w = cv2.VideoWriter(str(path), cv2.VideoWriter.fourcc(*"mp4v"), 10.0, (160, 120))
    for t in range(n):
        f = np.full((120, 160, 3), (120, 170, 215), np.uint8)
        f = np.clip(f + rng.normal(0, 2, f.shape), 0, 255).astype(np.uint8)
        cv2.rectangle(f, (20, 50), (50, 80), (60, 170, 40), -1)
        if t >= 15:
            cv2.rectangle(f, (100, 60), (130, 90), (200, 120, 30), -1)
        w.write(f)
    w.release()
    return path


@pytest.fixture(scope="session")
def two_box_clip():
    """Writes :func:`_two_box_clip` (path, rng, n) and returns the path."""
    return _two_box_clip
