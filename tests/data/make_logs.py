"""Writes the hand-written observation logs of tests/data/ (python tests/data/make_logs.py).

Each log is a small table-top story told as model answers per CONTRACT.md §3: a detector that
reports every visible object every frame (no noise, so the expected boxes are exact), plus the
event-time, class and choice answers of the story. The story and its expected answer are in each
function's docstring; tests/engine/test_scenarios.py checks them.
"""

from __future__ import annotations

import json
from pathlib import Path

HERE = Path(__file__).resolve().parent
FPS, W, H = 10, 640, 480


def box(cx: float, cy: float, w: float, h: float) -> list[float]:
    return [cx - w / 2, cy - h / 2, cx + w / 2, cy + h / 2]


def ease(a: float, b: float, f: int, f0: int, f1: int) -> float:
    if f <= f0:
        return a
    if f >= f1:
        return b
    u = (f - f0) / (f1 - f0)
    u = u * u * (3 - 2 * u)
    return a + (b - a) * u


def path(p0, p1, f, f0, f1):
    return ease(p0[0], p1[0], f, f0, f1), ease(p0[1], p1[1], f, f0, f1)


def write(name: str, n_frames: int, frames: dict[int, list[tuple[str, list[float]]]],
          extra: list[dict]) -> None:
    lines = [{"kind": "video", "fps": FPS, "size": [W, H], "n_frames": n_frames}]
    for f in range(n_frames):
        objs = frames.get(f, [])
        lines.append({"kind": "detections", "source": "detector", "frame": f,
                      "boxes": [b for _, b in objs], "scores": [0.9] * len(objs),
                      "labels": [lab for lab, _ in objs]})
    lines.extend(extra)
    with open(HERE / f"{name}.jsonl", "w", encoding="utf-8") as fh:
        for d in lines:
            fh.write(json.dumps(d) + "\n")


def visible_pick() -> None:
    """Three identical cups; the middle one is moved down between 3 and 5 s. The event
    localizer says 4 s, the VLM picks option 1 (the moved cup). Answer: [270, 270, 330, 330]."""
    n = 100
    frames = {}
    for f in range(n):
        mid = path((300, 100), (300, 300), f, 30, 50)
        frames[f] = [("cup", box(100, 100, 60, 60)), ("cup", box(*mid, 60, 60)),
                     ("cup", box(500, 100, 60, 60))]
    opts = [box(100, 100, 60, 60), box(300, 300, 60, 60), box(500, 100, 60, 60)]
    extra = [
        {"kind": "parse", "source": "gpt-4o", "instruction": "Give me the cup I moved",
         "temporal_question": "when is the move happening?", "object_question": "which cup?",
         "action": "give"},
        {"kind": "event_time", "source": "cogvlm2", "question": "when is the move happening?",
         "seconds": 4.0},
        {"kind": "class", "source": "gpt-4o", "question": "which object?", "label": "cup"},
        {"kind": "choice", "source": "gpt-4o", "frame": 50, "question": "which cup?",
         "options": opts, "chosen": 1},
    ]
    write("visible_pick", n, frames, extra)


def cover_then_move() -> None:
    """A cup is put over a ball (2-4 s; the ball is last seen at frame 37), then the cup is moved
    to (500, 350) (5-7 s). Answer to "give me the ball": the cup's box [465, 315, 535, 385]."""
    n = 90
    frames = {}
    for f in range(n):
        cup = path((400, 150), (200, 300), f, 20, 40) if f <= 50 else \
            path((200, 300), (500, 350), f, 50, 70)
        objs = [("cup", box(*cup, 70, 70))]
        if f < 38:
            objs.append(("ball", box(200, 300, 30, 30)))
        frames[f] = objs
    write("cover_then_move", n, frames, [])


def nested_move() -> None:
    """A cup covers a ball (1-2.5 s), the cup goes into a box (3.5-5 s), the box is moved up
    (6-8 s). Answer to "give me the ball": the box's box [375, 75, 525, 225]."""
    n = 100
    frames = {}
    for f in range(n):
        cup = path((300, 300), (150, 300), f, 10, 25) if f <= 30 else \
            path((150, 300), (450, 300), f, 35, 50)
        boxc = path((450, 300), (450, 150), f, 60, 80)
        objs = [("box", box(*boxc, 150, 150))]
        if f < 24:
            objs.append(("ball", box(150, 300, 30, 30)))
        if f < 49:
            objs.append(("cup", box(*cup, 70, 70)))
        frames[f] = objs
    write("nested_move", n, frames, [])


def released() -> None:
    """As cover_then_move, but the cup is lifted off to (500, 350) (5-7 s) and the ball, left in
    place, is seen again from frame 56. Answer: the ball's own box [185, 285, 215, 315]."""
    n = 90
    frames = {}
    for f in range(n):
        cup = path((400, 150), (200, 300), f, 20, 40) if f <= 50 else \
            path((200, 300), (500, 350), f, 50, 70)
        objs = [("cup", box(*cup, 70, 70))]
        if f < 38 or f >= 56:
            objs.append(("ball", box(200, 300, 30, 30)))
        frames[f] = objs
    write("released", n, frames, [])


def taken_out() -> None:
    """A ball is put into a box (1-2.5 s, last seen at frame 24), the box is pushed right (3-5 s),
    then the ball is taken out to (300, 380) (6-7.5 s; the detector sees it again from frame 70,
    a new track). Answer to "give me the ball": the ball's new box [285, 365, 315, 395]."""
    n = 100
    frames = {}
    for f in range(n):
        boxc = path((300, 200), (450, 200), f, 30, 50)
        objs = [("box", box(*boxc, 120, 120))]
        if f < 25:
            objs.append(("ball", box(*path((150, 200), (300, 200), f, 10, 24), 30, 30)))
        elif f >= 70:
            objs.append(("ball", box(300, 380, 30, 30)))
        frames[f] = objs
    write("taken_out", n, frames, [])


def _wipe_frames(n: int) -> dict[int, list[tuple[str, list[float]]]]:
    import math

    frames = {}
    for f in range(n):
        x = 150.0
        if 20 <= f <= 50:
            x = 150 + 40 * math.sin(2 * math.pi * (f - 20) / 10)
        cup = path((320, 150), (420, 200), f, 70, 85)
        frames[f] = [("cloth", box(x, 330, 90, 60)), ("cloth", box(470, 330, 90, 60)),
                     ("cup", box(*cup, 70, 70))]
    return frames


def wipe_event_time(seconds: float, name: str) -> None:
    """Two green cloths; the left one is rubbed back and forth (2-5 s); a cup is moved at 7-8.5 s.
    The VLM picks the left cloth at frame 50. With ``seconds`` the event localizer's answer:
    3.5 s (right) or 7.5 s (the cup's move: wrong). Answer: the left cloth [105, 300, 195, 360]."""
    n = 100
    opts = [box(150, 330, 90, 60), box(470, 330, 90, 60)]
    extra = [
        {"kind": "event_time", "source": "cogvlm2", "question": "when is the wipe happening?",
         "seconds": seconds},
        {"kind": "choice", "source": "gpt-4o", "frame": 50, "question": "which cloth?",
         "options": opts, "chosen": 0},
    ]
    write(name, n, _wipe_frames(n), extra)


if __name__ == "__main__":
    visible_pick()
    cover_then_move()
    nested_move()
    released()
    taken_out()
    wipe_event_time(3.5, "wipe_right_time")
    wipe_event_time(7.5, "wipe_wrong_time")
