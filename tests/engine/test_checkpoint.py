"""The checkpoint codec (g2tr_belief.checkpoint) and checkpoints of the earlier Belief."""

from __future__ import annotations

import json
from collections.abc import Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Annotated, Any

import numpy as np
import pytest
from numpy.typing import NDArray

from g2tr_belief import Belief, CheckpointError, Detections, Track, read_log
from g2tr_belief.checkpoint import BOXES, RECORD, decode, document, encode

DATA = Path(__file__).resolve().parents[1] / "data"


@dataclass(frozen=True, slots=True)
class _Inner:
    boxes: Mapping[int, Annotated[NDArray[np.float64], BOXES]]
    weights: Mapping[int, Mapping[str, float]] = field(default_factory=dict)


@dataclass(frozen=True, slots=True)
class _Outer:
    n: int
    x: float
    frames: tuple[int, ...]
    blob: Mapping[str, Any]
    inner: _Inner = field(metadata={"inline": True})
    name: str | None = None
    recs: tuple[Annotated[Track, RECORD], ...] = ()


def _value() -> _Outer:
    run = Track(source="sam2", start_frame=3, boxes=np.array([[1.0, 2, 3, 4], [np.nan] * 4]))
    blob = {"f": np.array([[0.5, np.nan], [np.inf, -np.inf]]), "i": np.arange(3, dtype=np.int64),
            "s": np.array(["cup", "ball"]), "k": 7}
    return _Outer(n=2, x=1.25, frames=(4, 9), blob=blob,
                  inner=_Inner(boxes={3: np.array([[1.0, 2.0, 3.0, 4.0]]), 5: np.zeros((0, 4))},
                               weights={12: {"red": 1.5}}), recs=(run,))


def test_a_dataclass_round_trips_through_json_exactly():
    v = _value()
    d = json.loads(json.dumps(encode(v), allow_nan=True))
    # inline: the nested dataclass's fields sit in the parent object, int keys as strings
    assert set(d) == {"n", "x", "frames", "blob", "boxes", "weights", "name", "recs"}
    assert d["boxes"] == {"3": [[1.0, 2.0, 3.0, 4.0]], "5": []}
    back = decode(d, _Outer)
    assert (back.n, back.x, back.frames, back.name) == (2, 1.25, (4, 9), None)
    np.testing.assert_array_equal(back.blob["f"], v.blob["f"])  # nan, inf and -inf kept
    assert back.blob["f"].dtype == np.float64 and back.blob["i"].dtype == np.int64
    assert back.blob["s"].tolist() == ["cup", "ball"] and back.blob["k"] == 7
    assert back.inner.boxes[5].shape == (0, 4)
    np.testing.assert_array_equal(back.inner.boxes[3], [[1.0, 2.0, 3.0, 4.0]])
    assert back.inner.weights == {12: {"red": 1.5}}
    assert back.recs[0].start_frame == 3 and back.recs[0].visible.tolist() == [True, False]


def test_decoding_names_the_field_that_is_missing_or_wrong():
    d = json.loads(json.dumps(encode(_value()), allow_nan=True))
    with pytest.raises(CheckpointError, match=r"field 'boxes': missing"):
        decode({k: v for k, v in d.items() if k != "boxes"}, _Outer)
    with pytest.raises(CheckpointError, match=r"field 'n': expected int, got str"):
        decode({**d, "n": "2"}, _Outer)
    with pytest.raises(CheckpointError, match=r"field 'weights': key 'x' is not a whole number"):
        decode({**d, "weights": {"x": {}}}, _Outer)
    with pytest.raises(CheckpointError, match=r"field 'recs\[0\]'"):
        decode({**d, "recs": [{"kind": "nope"}]}, _Outer)
    # fields with defaults may be absent (older checkpoints)
    assert decode({k: v for k, v in d.items() if k not in ("name", "weights")}, _Outer).name is None
    assert document(_Outer(0, 0.0, (), {}, _Inner({})), "x/1")["format"] == "x/1"


def test_a_checkpoint_of_the_belief_before_the_facade_resumes_to_the_same_answer():
    """Written by the monolithic Belief (commit 69d42c9) after frame 20 of cover_then_move."""
    log = read_log(DATA / "cover_then_move.jsonl")
    path = DATA / "checkpoint_v1_cover_then_move_20.json"
    old = json.loads(path.read_text())
    b = Belief.load(path)
    assert b.cursor == 20
    new = json.loads(json.dumps(b.state(), allow_nan=True))
    # fields added since (what single-object runs gave the tracks) are empty in an old state
    assert set(new) - set(old) == {"run_tracks", "run_sightings"}
    assert new["run_tracks"] == [] and new["run_sightings"] == {}
    for k in old:
        if k == "params":  # parameters added since keep their defaults
            for name, v in old[k].items():
                assert new[k][name] == v or new[k][name].items() >= v.items(), name
        elif k == "tracker":  # tracker parameters added since resume as the old code ran
            added = {n: v for n, v in new[k].items() if n not in old[k]}
            assert added == {"param.run_birth_hits": 3, "param.run_rejoin": False,
                             "param.low_score_gate_d2": 40.0, "param.cascade": False,
                             "param.miss_cost": 1.0e6}
            assert {n: v for n, v in new[k].items() if n in old[k]} == old[k]
        elif k == "cards":  # card fields added since keep their defaults
            for sec, v in old[k].items():
                assert {n: x for n, x in new[k][sec].items() if n in v} == v, sec
            added = {sec: {n: x for n, x in v.items() if n not in old[k].get(sec, {})}
                     for sec, v in new[k].items()}
            assert {sec: a for sec, a in added.items() if a} == \
                {"choice": {"about_last_event": 0.0}}
        else:
            assert new[k] == old[k], k
    # written before the particle set existed, it resumes with the particle set off, as it ran
    assert "lookalikes" not in old["params"] and not b.params.lookalikes.enabled
    assert new["params"]["lookalikes"]["enabled"] is False
    assert Belief.from_state(new).params.lookalikes.enabled is False  # and stays so
    b.feed(r for r in log.records if isinstance(r, Detections) and r.frame > 20)
    ref = Belief.from_log(log, params=b.params)
    assert b.posterior("Give me the ball").to_dict() == ref.posterior("Give me the ball").to_dict()
    assert b.explain("Give me the ball") == ref.explain("Give me the ball")
