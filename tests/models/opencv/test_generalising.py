"""Perception changes for footage nobody tuned it on: one processing width for every resolution,
noise-proof lightness ratios on dark references, the arm joined to the frame edge through the
body's recent motion, and new objects only where a hand was."""

from __future__ import annotations

import cv2
import numpy as np
import pytest
from test_opencv_perception import OBJECTS, H, W, draw_objects, wood_frame

from models.opencv.hands import detect_hands
from models.opencv.observe import perceive, prepare
from models.opencv.params import PerceptionParams
from models.opencv.table import object_evidence
from models.opencv.video import Clip, read_video


def test_upscale_reads_every_clip_at_one_width(tmp_path, rng):
    src = tmp_path / "small.mp4"
    w = cv2.VideoWriter(str(src), cv2.VideoWriter.fourcc(*"mp4v"), 10.0, (160, 120))
    for _ in range(6):
        w.write(rng.integers(0, 255, (120, 160, 3), dtype=np.uint8))
    w.release()
    up = read_video(src, max_width=640, upscale=True, stride=2)
    plain = read_video(src, max_width=640, stride=2)
    assert up.frames.shape[1:3] == (480, 640) and up.scale == 4.0
    assert plain.frames.shape[1:3] == (120, 160) and plain.scale == 1.0
    assert list(up.indices) == list(plain.indices) == [0, 2, 4, 5]
    # boxes map back to the clip's own pixels
    assert up.to_clip_px([[40, 80, 400, 320]]).tolist() == [[10.0, 20.0, 100.0, 80.0]]


def _uniform(L: float, a: float = 128.0, b: float = 128.0) -> np.ndarray:
    return np.full((3, 3, 3), (L, a, b), np.float32)


def test_dark_references_take_noise_as_no_change():
    # +6 levels on a dark reference (L 20): the plain ratio 1.3 is clear change ((1.3 - 1.12)
    # / 0.1 = 1.8); with a floor of 30 the ratio is (26 + 10) / (20 + 10) = 1.2, evidence 0.8
    plain = object_evidence(_uniform(26.0), _uniform(20.0))
    floored = object_evidence(_uniform(26.0), _uniform(20.0), l_floor=30.0)
    assert plain[1, 1] == pytest.approx(1.8, abs=1e-4)
    assert floored[1, 1] == pytest.approx(0.8, abs=1e-4)
    # a bright reference (a surface) keeps the plain ratio: L 150 on 200 is 0.75 either way
    for lf in (0.0, 30.0):
        e = object_evidence(_uniform(150.0), _uniform(200.0), l_floor=lf)
        assert e[1, 1] == pytest.approx(0.0, abs=1e-6)  # (0.72 - 0.75) / 0.12 < 0
        e = object_evidence(_uniform(120.0), _uniform(200.0), l_floor=lf)
        assert e[1, 1] == pytest.approx((0.72 - 0.6) / 0.12, abs=1e-4)


def test_the_body_s_motion_joins_an_arm_to_the_frame_edge():
    h, w = 120, 160
    table = np.zeros((h, w), bool)
    table[60:] = True
    change = np.zeros((h, w), np.float32)
    change[62:95, 70:92] = 3.0  # a dark sleeve over the table; above it the reference holds it
    frame = np.full((h, w, 3), 40, np.uint8)  # not skin-coloured
    link = np.zeros((h, w), bool)
    link[0:64, 74:88] = True  # the body behind the table moved there a moment ago
    alone = detect_hands(change, frame, table, None)
    joined = detect_hands(change, frame, table, None, link=link)
    assert not alone.arm.any() and len(alone.boxes) == 0
    # all of the sleeve but the corners a 5 px median rounds off
    assert joined.arm[64:93, 72:90].all() and len(joined.boxes) == 1
    # the hand box is the arm's part over the table
    assert joined.boxes[0].tolist() == [70.0, 60.0, 92.0, 95.0]


def _appearing_clip(rng, arm: bool) -> Clip:
    """The green object from the start; the blue one from frame 10, brought by an arm from the
    top border (frames 6-9) or appearing by itself (a lighting change, a shadow)."""
    bx = OBJECTS["blue"][0]
    cx = (bx[0] + bx[2]) // 2
    frames = []
    for t in range(24):
        f = draw_objects(wood_frame(rng), ["green"] if t < 10 else ["green", "blue"])
        if arm and 6 <= t < 10:
            cv2.rectangle(f, (cx - 15, 0), (cx + 15, bx[1] + 10), (40, 40, 40), -1)
            cv2.ellipse(f, (cx, bx[1] + 20), (22, 16), 0, 0, 360, (120, 150, 220), -1)
        frames.append(f)
    return Clip(path="synthetic", frames=np.stack(frames), indices=np.arange(24), fps=10.0,
                size=(W, H), n_frames=24, scale=1.0)


def _boxes_at_end(clip: Clip, touch_s: float) -> list[tuple[float, ...]]:
    per = perceive(prepare(clip), PerceptionParams().with_values(appear_touch_s=touch_s))
    return sorted(tuple(o.box) for o in per.objects[-2] if o.ident >= 0)


def test_a_new_object_must_have_been_brought_by_a_hand(rng):
    green = tuple(float(v) for v in OBJECTS["green"][0])
    blue = tuple(float(v) for v in OBJECTS["blue"][0])
    by_itself, brought = _appearing_clip(rng, False), _appearing_clip(rng, True)
    # off (the committed value): the blue object is an object either way
    assert _boxes_at_end(by_itself, 0.0) == [green, blue]
    assert _boxes_at_end(brought, 0.0) == [green, blue]
    # on: what was there from the start needs no hand; what appears needs one
    assert _boxes_at_end(by_itself, 1.0) == [green]
    assert _boxes_at_end(brought, 1.0) == [green, blue]


def _late_found_clip(rng) -> Clip:
    """Green and blue on the table from the start, an arm resting beside green (frames 0-7: it
    cannot be promoted with an arm that close); orange put down by an arm in frames 12-15."""
    gx = OBJECTS["green"][0]
    ox = OBJECTS["orange"][0]
    ocx = (ox[0] + ox[2]) // 2
    frames = []
    for t in range(28):
        f = draw_objects(wood_frame(rng), ["green", "blue"] if t < 16
                         else ["green", "blue", "orange"])
        if t < 8:
            cv2.rectangle(f, (gx[2] + 6, 0), (gx[2] + 36, gx[3]), (40, 40, 40), -1)
            cv2.ellipse(f, (gx[2] + 21, gx[3]), (18, 14), 0, 0, 360, (120, 150, 220), -1)
        if 12 <= t < 16:
            cv2.rectangle(f, (ocx - 15, 0), (ocx + 15, ox[1] + 10), (40, 40, 40), -1)
            cv2.ellipse(f, (ocx, ox[1] + 20), (22, 16), 0, 0, 360, (120, 150, 220), -1)
        frames.append(f)
    return Clip(path="synthetic", frames=np.stack(frames), indices=np.arange(28), fps=10.0,
                size=(W, H), n_frames=28, scale=1.0)


def _first_report(per, box: tuple[int, ...]) -> int:
    """The first processed frame reporting an identity whose box overlaps ``box`` most."""
    from g2tr_belief.geometry import box_iou

    for i, frame in enumerate(per.objects):
        if any(o.ident >= 0 and box_iou(o.box, box) >= 0.7 for o in frame):
            return i
    return -1


def test_an_object_found_late_is_there_from_the_start(rng):
    clip = _late_found_clip(rng)
    prep = prepare(clip)
    plain = perceive(prep, PerceptionParams())
    back = perceive(prep, PerceptionParams().with_values(backdate=1))
    green, blue, orange = (OBJECTS[n][0] for n in ("green", "blue", "orange"))
    # without it, green (an arm beside it) is found when the arm has gone: an arrival
    assert _first_report(plain, green) >= 7
    # with it, green was there all along; blue was found at once either way; orange, put down
    # later, still arrives when it was put down (its region showed wood before)
    assert _first_report(back, green) == 0
    assert _first_report(plain, blue) == _first_report(back, blue) == 0
    assert _first_report(plain, orange) == _first_report(back, orange) >= 15
