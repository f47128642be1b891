"""Background models: a long-term reference of the clip, per-frame gain normalisation, and
snapshots of the scene before and after each interaction.

Auto-exposure drifts the brightness of these clips by 10-15%; every frame is first brought to the
reference's exposure with per-channel gains estimated on pixels that agree with the reference
(a robust median ratio, so hands and new objects do not bias it). Change against a reference then
uses :func:`models.opencv.table.object_evidence` with the reference as the per-pixel "wood", which
suppresses soft bluish shadows the same way.
"""

from __future__ import annotations

from typing import cast

import cv2
import numpy as np
from numpy.typing import NDArray

__all__ = ["median_background", "gain_normalise", "snapshot"]


def median_background(frames: NDArray[np.uint8], max_samples: int = 25) -> NDArray[np.uint8]:
    """Per-pixel temporal median (h, w, 3) uint8 of up to ``max_samples`` evenly spaced frames
    of ``frames`` (T, h, w, 3): what the scene shows most of the time (hands are transient)."""
    t = len(frames)
    if t == 0:
        raise ValueError("median_background: no frames")
    idx = np.unique(np.linspace(0, t - 1, min(t, max_samples)).round().astype(int))
    return np.median(frames[idx], axis=0).astype(np.uint8)


def gain_normalise(frame: NDArray[np.uint8], ref: NDArray[np.uint8],
                   region: NDArray[np.bool_] | None = None,
                   max_gain: float = 1.5) -> tuple[NDArray[np.uint8], NDArray[np.float64]]:
    """Scale ``frame`` (h, w, 3) BGR per channel to the exposure of ``ref``.

    The gain of a channel is the median of ``ref / frame`` over ``region`` (default all) pixels
    whose ratio lies within 25% of the first-pass median, so changed pixels do not pull it.

    Returns
    -------
    normalised : ndarray, shape (h, w, 3), uint8
    gains : ndarray, shape (3,)
        Multiplicative gains applied (clipped to ``[1/max_gain, max_gain]``).
    """
    if region is None:
        region = np.ones(frame.shape[:2], dtype=bool)
    fs = frame[::4, ::4].astype(np.float32)
    rs = ref[::4, ::4].astype(np.float32)
    sel = region[::4, ::4] & (fs.min(axis=2) > 20) & (fs.max(axis=2) < 250) & (rs.min(axis=2) > 20)
    gains = np.ones(3)
    if sel.sum() >= 100:
        for c in range(3):
            ratio = rs[..., c][sel] / fs[..., c][sel]
            g0 = float(np.median(ratio))
            near = np.abs(ratio / g0 - 1.0) < 0.25
            gains[c] = float(np.median(ratio[near])) if near.sum() >= 50 else g0
    gains = np.clip(gains, 1.0 / max_gain, max_gain)
    out = cast("NDArray[np.uint8]", cv2.multiply(frame, np.array([*gains, 0.0]), dtype=cv2.CV_8U))
    return out, gains


def snapshot(frames: NDArray[np.uint8], sel: NDArray[np.bool_]) -> NDArray[np.uint8] | None:
    """Median (h, w, 3) of the frames (T, h, w, 3) selected by ``sel`` (T,); None when none."""
    idx = np.flatnonzero(sel)
    if len(idx) == 0:
        return None
    if len(idx) > 9:
        idx = idx[np.linspace(0, len(idx) - 1, 9).round().astype(int)]
    return np.median(frames[idx], axis=0).astype(np.uint8)
