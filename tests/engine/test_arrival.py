"""Arrival frames and parts, on hand-made detections.

A detector looked every 5 frames (0, 5, ..., 60) at 10 fps: flicker up to ``max_gap_s * fps = 7``
frames is bridged, and "seen at the end" means seen at or after ``60 - min(5, 60 - 50) = 55``.
The object's final box is ``B = [100, 100, 140, 140]`` (1600 px^2).
"""

import numpy as np
import pytest

from g2tr_belief.arrival import Arrival, ArrivalParams, arrivals, part_of

FPS = 10.0
D = list(range(0, 61, 5))
B = [100.0, 100.0, 140.0, 140.0]
ELSEWHERE = [300.0, 300.0, 340.0, 340.0]


def _at(frames, *boxes):
    return {f: np.array(boxes, dtype=np.float64) for f in frames}


def _placed(make_view, first=30, id=1):
    return make_view(id, np.arange(first, 61), B)


def test_placed_object_arrives_on_the_first_frame_of_its_final_run(make_view):
    boxes = {**_at(range(0, 30, 5), ELSEWHERE), **_at(range(30, 61, 5), B, ELSEWHERE)}
    out = arrivals([_placed(make_view)], boxes, D, FPS)
    assert set(out) == {1}
    a = out[1]
    assert isinstance(a, Arrival) and a.track == 1 and a.frame == 30
    assert a.present.tolist() == [f >= 30 for f in D]


def test_short_flicker_is_bridged_a_long_absence_is_not(make_view):
    tv = _placed(make_view, first=0)
    # missing at 45 only: 50 - 45 = 5 <= 7 frames, the run goes on to frame 0
    one = {f: np.array([B]) for f in D if f != 45}
    assert arrivals([tv], one, D, FPS)[1].frame == 0
    # missing at 40 and 45: at 40 the run (from 50) is 10 > 7 frames old: it started at 50
    two = {f: np.array([B]) for f in D if f not in (40, 45)}
    assert arrivals([tv], two, D, FPS)[1].frame == 50
    # a gap of 1.1 s (11 frames) bridges both
    assert arrivals([tv], two, D, FPS, params=ArrivalParams(max_gap_s=1.1))[1].frame == 0


def test_hands_over_the_place_are_no_evidence(make_view):
    tv = _placed(make_view, first=0)
    boxes = {f: np.array([B]) for f in D if f not in (20, 25)}
    assert arrivals([tv], boxes, D, FPS)[1].frame == 30  # 30 - 20 = 10 > 7: absent
    # a hand over 40 x 12 of B's 40 x 40 = 0.3 >= hand_cover at 20 and 25: those frames say
    # nothing, and the run reaches back to 0
    hand = np.array([[100.0, 100.0, 140.0, 112.0]])
    a = arrivals([tv], boxes, D, FPS, hands={20: hand, 25: hand})[1]
    assert a.frame == 0
    assert a.present.tolist() == [f not in (20, 25) for f in D]
    # a hand over 0.3 of B masks even a detection there
    full = {f: np.array([B]) for f in D}
    assert arrivals([tv], full, D, FPS, hands={20: hand})[1].present.tolist() == \
        [f != 20 for f in D]
    # 40 x 11 = 0.275 < 0.3: no cover, the absences count
    thin = np.array([[100.0, 100.0, 140.0, 111.0]])
    assert arrivals([tv], boxes, D, FPS, hands={20: thin, 25: thin})[1].frame == 30


def test_whole_box_or_parts_covering_it_count_as_there(make_view):
    q1, q2 = [100.0, 100.0, 120.0, 120.0], [120.0, 100.0, 140.0, 120.0]  # quarters of B
    boxes = {
        0: np.array([q1]),  # IoU 400 / 1600 = 0.25, parts cover 0.25: not there
        5: np.array([[120.0, 100.0, 160.0, 140.0]]),  # IoU 800 / 2400 = 1/3, half inside: no
        10: np.array([q1, q2]),  # two parts wholly inside B cover 0.5 >= part_cover: there
        15: np.array([q1, [60.0, 60.0, 180.0, 180.0]]),  # a quarter; the big box is no part
        20: np.array([[100.0, 100.0, 140.0, 132.0]]),  # IoU 1280 / 1600 = 0.8: there
        25: np.array([[60.0, 60.0, 180.0, 180.0]]),  # IoU 1600 / 14400 = 0.11: not there
        **_at(range(30, 61, 5), B),
    }
    a = arrivals([_placed(make_view, first=0)], boxes, D, FPS)[1]
    assert a.present.tolist() == [False, False, True, False, True, False] + [True] * 7
    # from 30 back: 25 and 15 are 5-frame gaps, 5 is 5 frames before 10, 0 is 10 before it
    assert a.frame == 10


def test_only_tracks_seen_at_the_end_and_found_there_get_an_arrival(make_view):
    boxes = _at(D, B)
    late = make_view(1, np.arange(0, 56), B)  # last seen 55 >= 55
    early = make_view(2, np.arange(0, 55), B)  # last seen 54
    never = make_view(3, np.arange(0, 61), B, seen=np.zeros(61, dtype=bool))
    nowhere = make_view(4, np.arange(0, 61), [200.0, 200.0, 240.0, 240.0])  # nothing detected
    out = arrivals([late, early, never, nowhere], boxes, D, FPS)
    assert set(out) == {1}
    assert out[1].frame == 0
    assert arrivals([late], boxes, [], FPS) == {}


def test_end_window_is_bounded_by_the_third_last_detector_frame(make_view):
    tv = make_view(1, np.arange(0, 9), B)  # last seen at frame 8
    # detector frames 0, 5, 10: end window min(5, 10 - 0) = 5, 8 >= 10 - 5
    assert arrivals([tv], _at([0, 5, 10], B), [0, 5, 10], FPS)[1].frame == 0
    # frames 0, 10: fewer than three, the window is 0 and 8 < 10
    assert arrivals([tv], _at([0, 10], B), [0, 10], FPS) == {}
    # a detector on every frame: the window is min(5, 60 - 58) = 2, so the last three detector
    # frames 58, 59, 60 count as the end
    every = list(range(61))
    assert set(arrivals([make_view(1, np.arange(59), B)], _at(every, B), every, FPS)) == {1}
    assert arrivals([make_view(1, np.arange(58), B)], _at(every, B), every, FPS) == {}


def test_the_final_box_is_the_last_seen_one(make_view):
    # the object stood at ELSEWHERE for 0..20 and at B from 30: B's run starts at 30
    frames = np.arange(61)
    boxes = np.array([ELSEWHERE if f <= 20 else B for f in frames])
    tv = make_view(1, frames, boxes, seen=(frames <= 20) | (frames >= 30))
    det = {**_at(range(0, 21, 5), ELSEWHERE), **_at(range(30, 61, 5), B)}
    assert arrivals([tv], det, D, FPS)[1].frame == 30


WHOLE = [100.0, 100.0, 200.0, 200.0]  # 10000 px^2


def _part_scene(make_view, boxes, frames):
    tracks = {k: make_view(k, [60], b) for k, b in boxes.items()}
    arr = {k: Arrival(track=k, frame=f, present=np.ones(1, dtype=bool)) for k, f in frames.items()}
    return tracks, arr


def test_part_inside_a_whole_that_arrived_with_it(make_view):
    part = [110.0, 110.0, 150.0, 150.0]  # 1600 px^2, wholly inside, 10000 > 1.4 * 1600
    tracks, arr = _part_scene(make_view, {1: WHOLE, 2: part}, {1: 30, 2: 35})
    assert part_of(tracks, arr, FPS) == {2: 1}  # 5 frames apart <= 10
    tracks, arr = _part_scene(make_view, {1: WHOLE, 2: part}, {1: 30, 2: 45})
    assert part_of(tracks, arr, FPS) == {}  # 15 > round(1.0 * 10)
    assert part_of(tracks, arr, FPS, together_s=1.5) == {2: 1}


@pytest.mark.parametrize("part", [
    [100.0, 100.0, 190.0, 190.0],  # 8100 px^2: 10000 <= 1.4 * 8100, not larger enough
    [180.0, 110.0, 220.0, 150.0],  # inside share 20 * 40 / 1600 = 0.5 < 0.8
])
def test_no_part_when_not_much_larger_or_not_inside(make_view, part):
    tracks, arr = _part_scene(make_view, {1: WHOLE, 2: part}, {1: 30, 2: 30})
    assert part_of(tracks, arr, FPS) == {}


def test_nested_parts_answer_with_the_outermost_whole(make_view):
    small = [110.0, 110.0, 130.0, 130.0]  # 400 px^2
    mid = [105.0, 105.0, 155.0, 155.0]  # 2500 px^2 > 1.4 * 400; 10000 > 1.4 * 2500
    tracks, arr = _part_scene(make_view, {1: WHOLE, 2: mid, 3: small}, {1: 30, 2: 30, 3: 30})
    # small's tightest whole is mid, mid's is WHOLE; the chain is followed to the end
    assert part_of(tracks, arr, FPS) == {2: 1, 3: 1}
