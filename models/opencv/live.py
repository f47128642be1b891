"""A video as a live source: frames decoded one at a time, each processed frame observed by the
scene detector as it comes, nothing of the video kept but the last detector output.

:class:`LiveVideo` decodes frame by frame (``cv2.VideoCapture.grab``; only the frames to be
processed are converted to pixels) and :class:`LiveObserver` turns one frame into the same
records :func:`~models.opencv.scene_detector.observe_scene_video` writes for it (an objects record
and a hands record), with :func:`~models.opencv.scene_pipeline.inherit_classes` carrying classes
across a hand from the frame before.
"""

from __future__ import annotations

import os
import time
from collections.abc import Iterator
from dataclasses import dataclass
from pathlib import Path
from typing import cast

import cv2
import numpy as np
from numpy.typing import NDArray

from g2tr_belief.observations import Detections, VideoInfo

from .scene_detector import HAND_SOURCE, OBJECT_SOURCE, SceneObject, SceneParams, detect_frame
from .scene_pipeline import inherit_classes
from .video import VideoReadError

__all__ = ["LiveVideo", "LiveObserver"]


@dataclass(frozen=True, slots=True)
class LiveFrame:
    """One decoded frame: its index, its pixels (BGR, at most ``max_width`` wide, ``None`` for a
    frame not to be processed) and the seconds its decoding took."""

    index: int
    pixels: NDArray[np.uint8] | None
    decode_s: float


class LiveVideo:
    """A video file read as a camera: one frame at a time, none kept.

    Parameters
    ----------
    path : an ``.mp4``/``.avi`` file OpenCV can decode.
    stride : only every ``stride``-th frame (0, stride, ...) is converted to pixels.
    max_width : processed frames wider than this (px) are downscaled to it (area interpolation).

    Raises
    ------
    VideoReadError : the file is missing, cannot be opened or has no valid frame rate.
    """

    def __init__(self, path: str | os.PathLike[str], stride: int = 1, max_width: int = 640) -> None:
        p = Path(path)
        if stride < 1:
            raise VideoReadError(p, f"stride must be >= 1, got {stride}")
        if not p.is_file():
            raise VideoReadError(p, "no such file")
        self.path = str(p)
        self.stride = int(stride)
        self.max_width = int(max_width)
        self._cap = cv2.VideoCapture(self.path)
        if not self._cap.isOpened():
            raise VideoReadError(p, "cannot be opened as a video (unknown or damaged container)")
        self.fps = float(self._cap.get(cv2.CAP_PROP_FPS))
        if not np.isfinite(self.fps) or self.fps <= 0:
            raise VideoReadError(p, f"invalid frame rate {self.fps!r}")
        self.declared_frames = int(self._cap.get(cv2.CAP_PROP_FRAME_COUNT))
        self.size = (int(self._cap.get(cv2.CAP_PROP_FRAME_WIDTH)),
                     int(self._cap.get(cv2.CAP_PROP_FRAME_HEIGHT)))
        self.scale = min(1.0, self.max_width / self.size[0]) if self.size[0] > 0 else 1.0

    def info(self, n_frames: int | None = None) -> VideoInfo:
        """The video line, for ``n_frames`` frames (default: the container's count)."""
        n = self.declared_frames if n_frames is None else n_frames
        return VideoInfo(source="video", fps=self.fps, size=self.size, n_frames=max(int(n), 1),
                         path=self.path)

    def frames(self) -> Iterator[LiveFrame]:
        """Every frame in order; pixels only at the frames to be processed."""
        n = 0
        clock = time.perf_counter
        try:
            while True:
                t0 = clock()
                if not self._cap.grab():
                    return
                px = None
                if n % self.stride == 0:
                    ok, got = self._cap.retrieve()
                    if ok and got is not None:
                        px = cast("NDArray[np.uint8]", got)
                        if self.scale < 1.0:
                            px = cast("NDArray[np.uint8]", cv2.resize(
                                px, (round(self.size[0] * self.scale), round(self.size[1] * self.scale)),
                                interpolation=cv2.INTER_AREA))
                yield LiveFrame(n, px, clock() - t0)
                n += 1
        finally:
            self._cap.release()

    def close(self) -> None:
        self._cap.release()


class LiveObserver:
    """The scene detector on one frame at a time; the objects it found last carry classes across
    a hand into the next processed frame."""

    def __init__(self, scale: float = 1.0, params: SceneParams | None = None) -> None:
        self.scale = float(scale)
        self.params = params or SceneParams()
        self._prev: tuple[SceneObject, ...] = ()

    def observe(self, frame: int, pixels: NDArray[np.uint8]) -> list[Detections]:
        """The objects record and the hands record of one frame (boxes in the video's own px;
        ``latency_s`` the detector's wall time)."""
        t0 = time.perf_counter()
        det = detect_frame(pixels, self.params)
        objs = inherit_classes(self._prev, det.objects)
        self._prev = objs
        lat = round(time.perf_counter() - t0, 5)
        s = self.scale
        boxes = np.array([o.box for o in objs], np.float64).reshape(-1, 4) / s
        hb = np.asarray(det.hand_boxes, np.float64).reshape(-1, 4) / s
        return [
            Detections(
                source=OBJECT_SOURCE, frame=frame, boxes=boxes,
                scores=np.array([round(o.score, 4) for o in objs], np.float64),
                labels=tuple(o.label for o in objs), latency_s=lat,
                extra={"colors": [list(o.colors) for o in objs],
                       "appearance": [[round(float(v), 4) for v in o.appearance] for o in objs],
                       "class_p": [{k: round(v, 3) for k, v in sorted(
                           o.class_p.items(), key=lambda kv: -kv[1])[:3]} for o in objs],
                       "occluded": [bool(o.touches_hand) for o in objs]}),
            Detections(source=HAND_SOURCE, frame=frame, boxes=hb,
                       scores=np.asarray(det.hand_scores, np.float64).reshape(-1),
                       labels=("hand",) * len(hb), latency_s=lat),
        ]
