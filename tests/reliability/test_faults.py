"""Faults the engine must survive (issue 6, item 3), on the three-cups story of ``_logs.py``.

Each test breaks one thing the models or the camera do and checks the answer: the moved cup's box
[270, 270, 330, 330] at frame 99 where the evidence still says so, a lower ``p`` where it
contradicts itself, and no confident guess for a target that was never seen.
"""

from __future__ import annotations

import math

import cv2
import numpy as np
import pytest

from g2tr_belief import Belief
from g2tr_belief.observations import EventTime, ObservationLog

from ._logs import (
    ANSWER,
    INSTRUCTION,
    N,
    answers,
    base_log,
    cup_boxes,
    detections,
    track_run,
    video,
)


def answer(log: ObservationLog, instruction: str = INSTRUCTION, **kw: object) -> dict:
    d = Belief.from_log(log, **kw).posterior(instruction).to_dict()  # type: ignore[arg-type]
    ps = [c["p"] for c in d["candidates"]]
    assert all(math.isfinite(p) and 0.0 <= p <= 1.0 for p in ps)
    assert ps == sorted(ps, reverse=True) and sum(ps) <= 1.0 + 1e-9
    assert math.isfinite(d["p"])
    return d


def box_is(d: dict, expected: list[float]) -> bool:
    return d["box"] is not None and np.allclose(d["box"], expected, atol=1.0)


@pytest.fixture(scope="module")
def reference() -> dict:
    return answer(base_log())


def test_reference_story(reference: dict) -> None:
    assert box_is(reference, ANSWER) and reference["p"] > 0.99


@pytest.mark.parametrize("gap", [(55, 85), (10, 40), (35, 70)],
                         ids=["after-the-move-3s", "before-and-into-the-move-3s",
                              "across-the-move-3.5s"])
def test_detector_outage_of_several_seconds(gap: tuple[int, int]) -> None:
    frames = [f for f in range(N) if not gap[0] <= f < gap[1]]
    d = answer(base_log(frames))
    assert box_is(d, ANSWER)
    assert d["p"] > 0.9


def test_dropped_video_frames() -> None:
    """Every third frame lost (no detections record at all)."""
    d = answer(base_log([f for f in range(N) if f % 3 != 1]))
    assert box_is(d, ANSWER) and d["p"] > 0.99


def test_repeated_video_frames() -> None:
    """The camera repeats frames: every odd frame shows the frame before it."""
    recs = [*detections(range(N), lambda f: cup_boxes(f - 1 if f % 2 else f)), *answers()]
    d = answer(ObservationLog(video(), tuple(recs)))
    assert box_is(d, ANSWER) and d["p"] > 0.99


def test_repeated_and_dropped_frames_in_the_video_file(tmp_path) -> None:  # type: ignore[no-untyped-def]
    """Appearance read from a video whose frames stutter: frame f shows frame f - (f % 3 == 2),
    and frames 60-69 are black (a dropout); the answer does not move."""
    path = tmp_path / "stutter.avi"
    wr = cv2.VideoWriter(str(path), cv2.VideoWriter_fourcc(*"MJPG"), 10, (640, 480))
    for f in range(N):
        img = np.full((480, 640, 3), 200, np.uint8)
        if not 60 <= f < 70:
            shown = f - 1 if f % 3 == 2 else f
            for b, col in zip(cup_boxes(shown), [(40, 40, 200)] * 3, strict=True):
                x1, y1, x2, y2 = (int(round(v)) for v in b)
                cv2.rectangle(img, (x1, y1), (x2, y2), col, -1)
        else:
            img[:] = 0
        wr.write(img)
    wr.release()
    d = answer(base_log(), video_path=path)
    assert box_is(d, ANSWER) and d["p"] > 0.99


def test_tracker_run_jumping_to_a_look_alike_with_a_detector_stream() -> None:
    """SAM-2 follows the moved cup from frame 50, then jumps to the left cup at frame 70."""
    run = track_run(50, [cup_boxes(f)[1] if f < 70 else cup_boxes(f)[0] for f in range(50, N)])
    d = answer(ObservationLog(video(), tuple([*detections(range(N)), *answers(), run])))
    assert box_is(d, ANSWER) and d["p"] > 0.99


def test_tracker_run_jumping_to_a_look_alike_alone() -> None:
    run = track_run(50, [cup_boxes(f)[1] if f < 70 else cup_boxes(f)[0] for f in range(50, N)])
    d = answer(ObservationLog(video(), tuple([*answers(), run])))
    wrong = [c["p"] for c in d["candidates"] if c["box"] and np.allclose(c["box"],
                                                                          cup_boxes(99)[0], atol=1)]
    assert sum(wrong) < 0.5


def test_contradictory_event_times_lower_p(reference: dict) -> None:
    """Two event answers far apart (1 s and 9 s, both off the move at 3-5 s)."""
    d = answer(base_log(seconds=(1.0, 9.0), chosen=()))
    consistent = answer(base_log(seconds=(4.0,), chosen=()))
    assert box_is(d, ANSWER)  # the motion still says which cup moved
    assert d["p"] < consistent["p"]


def test_contradictory_choices_split_the_answer() -> None:
    """"Give me the cup": one VLM answer says the left cup, another the right one."""
    d = answer(ObservationLog(video(), tuple([*detections(range(N)),
                                              *answers(seconds=(), chosen=((50, 0), (60, 2)))])),
               "give me the cup")
    one = answer(ObservationLog(video(), tuple([*detections(range(N)),
                                                *answers(seconds=(), chosen=((50, 0),))])),
                 "give me the cup")
    assert box_is(one, cup_boxes(99)[0]) and one["p"] > 0.7
    top = d["candidates"][:2]
    assert {tuple(np.round(c["box"])) for c in top} == {tuple(cup_boxes(99)[0]),
                                                         tuple(cup_boxes(99)[2])}
    assert top[0]["p"] == pytest.approx(top[1]["p"], abs=1e-6)  # symmetric evidence
    assert d["p"] < 0.5


def test_contradictory_times_and_choices_together(reference: dict) -> None:
    d = answer(base_log(seconds=(1.0, 9.0), chosen=((50, 1), (60, 0), (70, 2))))
    assert box_is(d, ANSWER)
    assert d["p"] < reference["p"]


def test_every_object_hidden_at_once() -> None:
    """From frame 60 the detector sees nothing at all (a cloth thrown over the table)."""
    d = answer(base_log(range(60)))
    # the moved cup is where it was last seen, and the answer is less sure than with it in view
    assert box_is(d, ANSWER)
    assert d["p"] < 0.99


def test_nothing_ever_detected_gives_no_box() -> None:
    d = answer(ObservationLog(video(), tuple(answers())))
    assert d["box"] is None and d["p"] == 0.0 and d["candidates"] == []


def test_target_class_never_seen_among_look_alikes_is_not_confident() -> None:
    """"Give me the ball" where only three cups were ever seen: no cup is favoured."""
    d = answer(ObservationLog(video(), tuple(detections(range(N)))), "give me the ball")
    assert d["box"] is None or d["p"] <= 1 / 3 + 1e-6


def test_target_never_seen_at_all_gives_a_low_p_or_no_box() -> None:
    one_cup = ObservationLog(video(), tuple(detections(range(N), lambda f: [cup_boxes(f)[1]])))
    d = answer(one_cup, "give me the ball")
    assert d["box"] is None or d["p"] < 0.5


def test_event_answers_about_an_unseen_object_do_not_crash() -> None:
    recs = [*detections(range(N)), EventTime(source="c", question="when is the ball picked?",
                                             seconds=3.0)]
    d = answer(ObservationLog(video(), tuple(recs)), "give me the ball I picked")
    assert d["box"] is None or d["p"] <= 1 / 3 + 1e-6
