"""Appearance summaries of detections, read from the video when one is given.

A detection's appearance is a normalised hue-saturation histogram of the pixels inside its box
(the centre 60%, to keep the table and neighbours out). The tracker compares them by cosine to
re-identify an object that reappears, and keeps a running mean per track.
"""

from __future__ import annotations

import os

import cv2
import numpy as np
from numpy.typing import NDArray

__all__ = ["VideoError", "FrameReader", "hs_histograms", "HIST_BINS"]

HIST_BINS = (12, 4)  # hue x saturation


class VideoError(ValueError):
    """A video that cannot be read: the file and why."""


def hs_histograms(frame_bgr: NDArray[np.uint8], boxes: NDArray[np.float64],
                  inner: float = 0.6) -> NDArray[np.float64]:
    """Hue-saturation histograms (M, 48), L2-normalised, of the inner part of each box."""
    h, w = frame_bgr.shape[:2]
    out = np.zeros((len(boxes), HIST_BINS[0] * HIST_BINS[1]))
    if len(boxes) == 0:
        return out
    hsv = cv2.cvtColor(frame_bgr, cv2.COLOR_BGR2HSV)
    for i, (x1, y1, x2, y2) in enumerate(np.asarray(boxes, dtype=np.float64)):
        cx, cy, bw, bh = (x1 + x2) / 2, (y1 + y2) / 2, (x2 - x1) * inner, (y2 - y1) * inner
        a, b = int(max(cx - bw / 2, 0)), int(min(cx + bw / 2, w))
        c, d = int(max(cy - bh / 2, 0)), int(min(cy + bh / 2, h))
        if b <= a or d <= c:
            continue
        patch = hsv[c:d, a:b].reshape(-1, 3)
        hi = np.minimum(patch[:, 0].astype(np.int64) * HIST_BINS[0] // 180, HIST_BINS[0] - 1)
        si = np.minimum(patch[:, 1].astype(np.int64) * HIST_BINS[1] // 256, HIST_BINS[1] - 1)
        hist = np.bincount(hi * HIST_BINS[1] + si, minlength=out.shape[1]).astype(np.float64)
        n = np.linalg.norm(hist)
        if n > 0:
            out[i] = hist / n
    return out


class FrameReader:
    """Sequential frame access to a video file (frames requested in increasing order)."""

    def __init__(self, path: str | os.PathLike[str]) -> None:
        self.path = str(path)
        if not os.path.exists(self.path):
            raise VideoError(f"{self.path}: no such video file")
        self._cap = cv2.VideoCapture(self.path)
        if not self._cap.isOpened():
            raise VideoError(f"{self.path}: cannot open as a video")
        self._next = 0
        self._last: NDArray[np.uint8] | None = None

    def frame(self, index: int) -> NDArray[np.uint8] | None:
        """Frame ``index`` (BGR), or ``None`` past the end or after a read failure."""
        if index < self._next - 1:
            self._cap.set(cv2.CAP_PROP_POS_FRAMES, index)
            self._next = index
        if index == self._next - 1 and self._last is not None:
            return self._last
        while self._next <= index:
            ok, img = self._cap.read()
            self._next += 1
            if not ok:
                self._last = None
                return None
            self._last = np.asarray(img, dtype=np.uint8)
        return self._last

    def check(self, n_frames: int, size: tuple[int, int] | None = None) -> None:
        """Refuse a video that does not match its log: fewer than ``n_frames`` frames, the last
        of them not decodable (a truncated file), or frames of another ``size`` ``(w, h)`` px.

        Raises
        ------
        VideoError
            Naming the file, what the video has and what the log says.
        """
        declared = int(self._cap.get(cv2.CAP_PROP_FRAME_COUNT))
        if 0 < declared < n_frames:
            raise VideoError(f"{self.path}: has {declared} frames, the observation log says "
                             f"{n_frames}")
        if size is not None:
            w = int(self._cap.get(cv2.CAP_PROP_FRAME_WIDTH))
            h = int(self._cap.get(cv2.CAP_PROP_FRAME_HEIGHT))
            if w > 0 and h > 0 and (w, h) != tuple(size):
                raise VideoError(f"{self.path}: frames are {w}x{h} px, the observation log says "
                                 f"{size[0]}x{size[1]}")
        self._cap.set(cv2.CAP_PROP_POS_FRAMES, n_frames - 1)
        ok, _ = self._cap.read()
        self._cap.set(cv2.CAP_PROP_POS_FRAMES, 0)
        self._next, self._last = 0, None
        if not ok:
            raise VideoError(f"{self.path}: truncated: frame {n_frames - 1} (the log's last) "
                             f"cannot be decoded")

    def close(self) -> None:
        self._cap.release()
