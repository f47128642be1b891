"""A long synthetic observation stream with faults, for the numerical-health and soak tests.

``objects`` boxes (30-90 px) drift with constant velocity plus small random acceleration in a
640 x 480 px image, bouncing off its edges, at 10 fps. Each frame a box is detected with
probability 0.9 (noise 3% of its size) plus Poisson(0.3) clutter boxes. Faults, drawn from the
passed generator: every ``outage_every`` frames the detector is out for 20-60 frames (2-6 s,
no record at all); 2% of frames are dropped; 2% repeat the previous frame's boxes; and every
``hidden_every`` frames every object is hidden for 30 frames (3 s, an empty detection record).
"""

from __future__ import annotations

from collections.abc import Iterator

import numpy as np
from numpy.typing import NDArray

W, H, FPS = 640.0, 480.0, 10


def fault_stream(objects: int, frames: int, rng: np.random.Generator, outage_every: int = 3000,
                 hidden_every: int = 4500) -> Iterator[tuple[int, NDArray[np.float64] | None,
                                                            NDArray[np.float64] | None]]:
    """Yield ``(frame, boxes (M, 4) px, scores (M,))``; ``(frame, None, None)`` for a frame the
    detector never reported (outage or dropped frame)."""
    size = rng.uniform(30.0, 90.0, (objects, 2))
    pos = np.column_stack([rng.uniform(size[:, 0], W - size[:, 0]),
                           rng.uniform(size[:, 1], H - size[:, 1])])
    vel = rng.normal(0.0, 1.5, (objects, 2))
    outage_until = -1
    hidden_until = -1
    prev: tuple[NDArray[np.float64], NDArray[np.float64]] | None = None
    for f in range(frames):
        vel += rng.normal(0.0, 0.05, vel.shape)
        pos += vel
        lo, hi = size / 2, np.array([W, H]) - size / 2
        out = (pos < lo) | (pos > hi)
        vel[out] *= -1.0
        pos = np.clip(pos, lo, hi)
        if f and f % outage_every == 0:
            outage_until = f + int(rng.integers(20, 61))
        if f and f % hidden_every == 0:
            hidden_until = f + 30
        if f < outage_until or rng.random() < 0.02:
            yield f, None, None
            continue
        if prev is not None and rng.random() < 0.02:
            yield f, prev[0], prev[1]
            continue
        if f < hidden_until:
            b, s = np.zeros((0, 4)), np.zeros(0)
        else:
            tb = np.concatenate([pos - size / 2, pos + size / 2], axis=1)
            seen = rng.random(objects) < 0.9
            wh = np.tile(size[seen], 2)
            det = tb[seen] + rng.normal(0.0, 1.0, wh.shape) * 0.03 * wh
            k = int(rng.poisson(0.3))
            cs = rng.uniform(20.0, 60.0, (k, 2))
            cp = rng.uniform([cs[:, 0].max(initial=0), cs[:, 1].max(initial=0)],
                             [W - 60, H - 60], (k, 2))
            clutter = np.concatenate([cp - cs / 2, cp + cs / 2], axis=1)
            b = np.concatenate([det, clutter])
            s = np.concatenate([rng.uniform(0.5, 1.0, len(det)), rng.uniform(0.3, 0.7, k)])
        prev = (b, s)
        yield f, b, s


def assert_spd(P: NDArray[np.float64]) -> float:
    """Check one covariance (8, 8) is symmetric positive definite; return its smallest
    eigenvalue."""
    assert np.isfinite(P).all()
    np.testing.assert_allclose(P, P.T, rtol=0, atol=1e-9 * max(1.0, float(np.abs(P).max())))
    np.linalg.cholesky(P)
    ev = np.linalg.eigvalsh(P)
    assert ev.min() > 0
    return float(ev.min())
