"""A tiny cover-then-move story, as a log and a matching video, small enough for fast tests.

320 x 240 px, 10 fps, 40 frames. A ball sits at (80, 160); a cup comes from (240, 60) to cover it
(frames 5-15; the ball is last seen at frame 14), then carries it to (240, 170) (frames 20-30).
A detector reports every visible object every frame, without noise.
"""

from __future__ import annotations

import json
from pathlib import Path

import cv2
import numpy as np
import pytest

from g2tr_belief.observations import ObservationLog, read_log

FPS, W, H, N = 10, 320, 240, 40
LAST_BALL = 14


def box(cx: float, cy: float, w: float, h: float) -> list[float]:
    return [cx - w / 2, cy - h / 2, cx + w / 2, cy + h / 2]


def _ease(a: float, b: float, f: int, f0: int, f1: int) -> float:
    if f <= f0:
        return a
    if f >= f1:
        return b
    u = (f - f0) / (f1 - f0)
    return a + (b - a) * u * u * (3 - 2 * u)


def cup_centre(f: int) -> tuple[float, float]:
    if f <= 15:
        return _ease(240, 80, f, 5, 15), _ease(60, 160, f, 5, 15)
    return _ease(80, 240, f, 20, 30), _ease(160, 170, f, 20, 30)


def frames() -> dict[int, list[tuple[str, list[float]]]]:
    out = {}
    for f in range(N):
        objs = [("cup", box(*cup_centre(f), 50, 50))]
        if f <= LAST_BALL:
            objs.append(("ball", box(80, 160, 20, 20)))
        out[f] = objs
    return out


def write_tiny(dirpath: Path) -> tuple[Path, Path]:
    """Write ``observations.jsonl`` and ``video.mp4`` of the story into ``dirpath``."""
    dirpath.mkdir(parents=True, exist_ok=True)
    fr = frames()
    lines: list[dict[str, object]] = [{"kind": "video", "fps": FPS, "size": [W, H],
                                       "n_frames": N}]
    for f in range(N):
        lines.append({"kind": "detections", "source": "detector", "frame": f,
                      "boxes": [b for _, b in fr[f]], "scores": [0.9] * len(fr[f]),
                      "labels": [lab for lab, _ in fr[f]]})
    lines.append({"kind": "event_time", "source": "cogvlm2",
                  "question": "When was the ball last seen?", "seconds": 1.5})
    log = dirpath / "observations.jsonl"
    log.write_text("".join(json.dumps(d) + "\n" for d in lines), encoding="utf-8")
    video = dirpath / "video.mp4"
    w = cv2.VideoWriter(str(video), cv2.VideoWriter.fourcc(*"mp4v"), float(FPS), (W, H))
    for f in range(N):
        img = np.full((H, W, 3), (150, 170, 190), dtype=np.uint8)
        for lab, b in reversed(fr[f]):
            x1, y1, x2, y2 = (int(round(v)) for v in b)
            if lab == "ball":
                cv2.circle(img, ((x1 + x2) // 2, (y1 + y2) // 2), 10, (0, 220, 250), -1)
            else:
                cv2.rectangle(img, (x1, y1), (x2, y2), (40, 40, 200), -1)
        w.write(img)
    w.release()
    return log, video


@pytest.fixture(scope="session")
def tiny(tmp_path_factory: pytest.TempPathFactory) -> tuple[ObservationLog, Path, Path]:
    """``(log, log path, video path)`` of the tiny story."""
    d = tmp_path_factory.mktemp("tiny")
    log_path, video = write_tiny(d)
    return read_log(log_path), log_path, video


@pytest.fixture(scope="session")
def tiny_timeline(tiny: tuple[ObservationLog, Path, Path]):  # type: ignore[no-untyped-def]
    from g2tr_belief.viz.timeline import replay

    return replay(tiny[0], "Give me the ball", checkpoints=5)
