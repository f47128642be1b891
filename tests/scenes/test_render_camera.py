"""The renderer's optional harsher camera: off by default, exact where it can be."""

from __future__ import annotations

import numpy as np
import pytest

from scenes import library_path, render_frames
from scenes.render import Camera


@pytest.fixture(scope="module")
def scene():
    return library_path("cover-then-move")


def test_a_zero_camera_changes_nothing(scene):
    a = render_frames(scene, [0, 10])
    b = render_frames(scene, [0, 10], camera=Camera())
    assert all(np.array_equal(x, y) for x, y in zip(a, b, strict=True))


def test_noise_blur_and_gain_act_as_specified():
    flat = np.full((200, 300, 3), 120, np.uint8)
    noisy = Camera(noise_sigma=6.0).apply(flat, 3, 30.0, 11)
    assert float((noisy.astype(float) - 120).std()) == pytest.approx(6.0, rel=0.05)
    assert np.array_equal(noisy, Camera(noise_sigma=6.0).apply(flat, 3, 30.0, 11))
    assert not np.array_equal(noisy, Camera(noise_sigma=6.0).apply(flat, 4, 30.0, 11))
    # a quarter period in: sin = 1, the brightness is (1 + gain) times
    bright = Camera(gain=0.2, gain_period_s=4.0).apply(flat, 30, 30.0, 11)
    assert int(bright[0, 0, 0]) == 144
    edge = np.zeros((50, 50, 3), np.uint8)
    edge[:, 25:] = 200
    blurred = Camera(blur_sigma=2.0).apply(edge, 0, 30.0, 11)
    assert 0 < int(blurred[25, 24, 0]) < 200 and int(blurred[25, 5, 0]) == 0
    with pytest.raises(ValueError, match="Camera.gain"):
        Camera(gain=1.5)
