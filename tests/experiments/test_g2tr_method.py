"""The faithful G2TR and DTVG methods over observation logs."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from experiments.registry import get_method, register_method
from experiments.methods.g2tr import MethodInputError
from g2tr_belief.observations import parse_log_lines
from g2tr_belief.query import parse_instruction
from models.oracle import oracle_records, video_info
from models.simulated import SimulatedConfig, simulated_records
from models.truth import load_truth, truth_from_dict

FIXTURE = Path(__file__).parents[1] / "models" / "data" / "fixture_scene"


def iou(a, b) -> float:
    """IoU, pixel-inclusive (the authors' ``bb_intersection_over_union``)."""
    iw = max(0.0, min(a[2], b[2]) - max(a[0], b[0]) + 1)
    ih = max(0.0, min(a[3], b[3]) - max(a[1], b[1]) + 1)
    inter = iw * ih
    return inter / ((a[2] - a[0] + 1) * (a[3] - a[1] + 1) + (b[2] - b[0] + 1) *
                    (b[3] - b[1] + 1) - inter)


def _truths():
    out = [load_truth(FIXTURE)]
    import scenes
    for p in scenes.library_scenes():
        out.append(truth_from_dict(scenes.truth_dict(scenes.simulate(p)),
                                   json.loads(p.read_text()), file=str(p)))
    return out


def _log(truth, records):
    from g2tr_belief.observations import ObservationLog
    return ObservationLog(video=video_info(truth, None), records=tuple(records))


def test_g2tr_on_oracle_logs_answers_every_library_query():
    g2tr = get_method("g2tr")
    n = 0
    for t in _truths():
        for i, q in enumerate(t.queries):
            ans = g2tr(_log(t, oracle_records(t, i)), parse_instruction(q.instruction))
            assert ans["box"] is not None, (t.path, q.instruction)
            assert iou(ans["box"], q.answer_box) >= 0.7, (t.path, q.instruction)
            assert ans["frame"] == t.current_frame and ans["p"] == 1.0
            assert ans["candidates"] == [{"id": "answer", "p": 1.0, "box": ans["box"],
                                          "carrier": None}]
            n += 1
    assert n >= 20


HEAD = '{"kind": "video", "fps": 10, "size": [640, 480], "n_frames": 80}\n'


def _lines(*recs):
    return [HEAD] + [json.dumps(r) + "\n" for r in recs]


def test_occluder_chain_takes_the_containers_run():
    log = parse_log_lines(_lines(
        {"kind": "event_time", "source": "cogvlm2-video", "question": "q", "seconds": 4.6},
        {"kind": "track", "source": "sam2", "start_frame": 70,
         "boxes": [[10, 10, 20, 20], None, None]},
        {"kind": "occluder", "source": "gpt-4o", "frame": 71, "question": "where",
         "box": [100, 100, 150, 150]},
        {"kind": "track", "source": "sam2", "start_frame": 71,
         "boxes": [[100, 100, 150, 150], [101, 100, 151, 150]]}))
    ans = get_method("g2tr")(log, parse_instruction("Give me the ball"))
    assert ans["box"] == [101.0, 100.0, 151.0, 150.0]
    assert ans["event_seconds"] == 4  # the first integer of the reply
    assert ans["tracked_frame"] == 72 and ans["occluder_rounds"] == 1


def test_run_lost_with_no_reprompt_is_a_failure():
    log = parse_log_lines(_lines(
        {"kind": "track", "source": "sam2", "start_frame": 70, "boxes": [[10, 10, 20, 20], None]}))
    ans = get_method("g2tr")(log, parse_instruction("Give me the ball"))
    assert ans["box"] is None and ans["p"] == 0.0 and ans["candidates"] == []


def test_without_a_track_the_single_kept_box_is_the_answer():
    log = parse_log_lines(_lines(
        {"kind": "detections", "source": "gdino", "frame": 40, "phrase": "cup",
         "boxes": [[1, 1, 30, 30], [50, 50, 90, 90], [5, 5, 9, 9]], "scores": [0.6, 0.5, 0.1],
         "labels": ["cup", "bowl", "cup"]}))
    ans = get_method("g2tr")(log, parse_instruction("Give me the cup"))
    assert ans["box"] == [1.0, 1.0, 30.0, 30.0]  # "bowl" fails the label, 0.1 the score


def test_dense_records_are_not_pipeline_calls():
    log = parse_log_lines(_lines(
        {"kind": "track", "source": "sam2", "start_frame": 70, "boxes": [[10, 10, 20, 20]],
         "step": "track"},
        {"kind": "track", "source": "x", "start_frame": 70, "boxes": [None], "step": "dense"}))
    assert get_method("g2tr")(log, parse_instruction("Give me the cup"))["box"] == \
        [10.0, 10.0, 20.0, 20.0]


def test_dtvg_needs_its_call():
    t = load_truth(FIXTURE)
    recs = simulated_records(t, 3, np.random.default_rng(1), config=SimulatedConfig(dense=False))
    ans = get_method("dtvg")(_log(t, recs), parse_instruction(t.queries[3].instruction))
    assert ans["frame"] == 79 and len(ans["box"]) == 4 and ans["event_seconds"] is None
    no = simulated_records(t, 3, np.random.default_rng(1),
                           config=SimulatedConfig(dense=False, dtvg=False))
    with pytest.raises(MethodInputError, match="dtvg"):
        get_method("dtvg")(_log(t, no), parse_instruction(t.queries[3].instruction))


def test_registry():
    with pytest.raises(ValueError, match="known: belief, belief-adaptive, bytetrack, dtvg, g2tr, "
                                         "norfair, rtvg"):
        get_method("nope")
    with pytest.raises(ValueError, match="already registered"):
        register_method("g2tr", lambda log, q, v=None: {})
