"""Synthetic observation logs for the reliability tests, with faults injected on request.

The base story is ``visible_pick`` of tests/data: three identical cups 60 px wide at x = 100,
300, 500 px; the middle one moves from y = 100 to y = 300 px between frames 30 and 50 (10 fps,
100 frames). The localizer says 4 s, the VLM picks option 1 (the moved cup) at frame 50. The
answer box at frame 99 is [270, 270, 330, 330].
"""

from __future__ import annotations

from collections.abc import Callable, Iterable

import numpy as np

from g2tr_belief.observations import (
    Choice,
    ClassAnswer,
    Detections,
    EventTime,
    Observation,
    ObservationLog,
    Parse,
    Track,
    VideoInfo,
)

FPS, W, H, N = 10, 640, 480, 100
INSTRUCTION = "Give me the cup I moved"
ANSWER = [270.0, 270.0, 330.0, 330.0]
TEMPORAL_Q = "when is the move happening?"


def box(cx: float, cy: float, w: float = 60.0, h: float = 60.0) -> list[float]:
    return [cx - w / 2, cy - h / 2, cx + w / 2, cy + h / 2]


def ease(a: float, b: float, f: int, f0: int, f1: int) -> float:
    if f <= f0:
        return a
    if f >= f1:
        return b
    u = (f - f0) / (f1 - f0)
    return a + (b - a) * u * u * (3 - 2 * u)


def cup_boxes(f: int) -> list[list[float]]:
    """True boxes of the three cups at frame ``f`` (left, middle, right)."""
    return [box(100, 100), box(300, ease(100, 300, f, 30, 50)), box(500, 100)]


def video(n: int = N) -> VideoInfo:
    return VideoInfo(source="video", fps=FPS, size=(W, H), n_frames=n)


def detections(frames: Iterable[int], boxes_at: Callable[[int], list[list[float]]] = cup_boxes,
               label: str = "cup") -> list[Detections]:
    out = []
    for f in frames:
        b = boxes_at(f)
        out.append(Detections(source="detector", frame=f, boxes=np.array(b).reshape(-1, 4),
                              scores=np.full(len(b), 0.9), labels=(label,) * len(b)))
    return out


def answers(seconds: Iterable[float] = (4.0,), chosen: Iterable[tuple[int, int]] = ((50, 1),)
            ) -> list[Observation]:
    """The parse, event-time answers (s), the class answer and choices ``(frame, option)``; the
    options are the three cups' boxes at that frame."""
    recs: list[Observation] = [
        Parse(source="gpt-4o", instruction=INSTRUCTION, temporal_question=TEMPORAL_Q,
              object_question="which cup?", action="give"),
        ClassAnswer(source="gpt-4o", question="which object?", label="cup")]
    recs += [EventTime(source="cogvlm2", question=TEMPORAL_Q, seconds=s) for s in seconds]
    recs += [Choice(source="gpt-4o", frame=f, question="which cup?",
                    options=np.array(cup_boxes(f)), chosen=c) for f, c in chosen]
    return recs


def base_log(frames: Iterable[int] = range(N), **kw: object) -> ObservationLog:
    recs = [*detections(frames), *answers(**kw)]  # type: ignore[arg-type]
    return ObservationLog(video=video(), records=tuple(recs))


def track_run(start: int, boxes: list[list[float] | None], source: str = "sam2") -> Track:
    arr = np.array([b if b is not None else [np.nan] * 4 for b in boxes], dtype=np.float64)
    return Track(source=source, start_frame=start, boxes=arr.reshape(-1, 4))
