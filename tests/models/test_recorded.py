"""Recorded logs and the G2TR authors' dataset format."""

from __future__ import annotations

import json

import pytest

from g2tr_belief.observations import LogError
from models.recorded import RecordedError, convert_g2tr_dataset, load_recorded, summarize


def test_convert_authors_layout(tmp_path):
    (tmp_path / "ground_truth").mkdir()
    (tmp_path / "info.json").write_text(json.dumps({
        "2": {"video_path": "2.mp4", "instruction": "Identify the object  that was just placed"},
        "10": {"video_path": "7.mp4", "instruction": "Identify the object that the person was "
                                                     "holding"},
        "3": {"video_path": "3.mp4", "instruction": "Identify the cup"}}))
    (tmp_path / "ground_truth.json").write_text(json.dumps(
        {"2": [246, 238, 295, 307], "10": [184, 204, 228, 267], "3": []}))
    (tmp_path / "ground_truth" / "validator.json").write_text(json.dumps(
        {"2": {"Expected time instant": 3}, "10": {"Expected time instant": "1"}}))
    out = convert_g2tr_dataset(tmp_path, tmp_path / "items.json")
    assert out == json.loads((tmp_path / "items.json").read_text())
    assert out["format"] == "g2tr-real-items/1" and out["box_frame"] == "last"
    assert out["items"] == [
        {"id": "2", "video": "videos/2.mp4", "instruction":
         "Identify the object that was just placed", "box": [246.0, 238.0, 295.0, 307.0],
         "event_seconds": 3.0},
        {"id": "10", "video": "videos/7.mp4", "instruction":
         "Identify the object that the person was holding", "box": [184.0, 204.0, 228.0, 267.0],
         "event_seconds": 1.0}]
    kept = convert_g2tr_dataset(tmp_path, skip_empty=False)
    assert [i["id"] for i in kept["items"]] == ["2", "3", "10"] and kept["items"][1]["box"] is None


def test_convert_names_the_bad_field(tmp_path):
    (tmp_path / "info.json").write_text(json.dumps({"1": {"video_path": "1.mp4"}}))
    with pytest.raises(RecordedError) as e:
        convert_g2tr_dataset(tmp_path)
    assert e.value.path == "$.1.instruction"


def test_load_recorded_validates_and_requires(tmp_path):
    p = tmp_path / "log.jsonl"
    p.write_text('{"kind": "video", "fps": 30, "size": [640, 480], "n_frames": 90}\n'
                 '{"kind": "event_time", "source": "cogvlm2-video", "question": "when", '
                 '"seconds": 2, "latency_s": 5.5}\n')
    log = load_recorded(p, require=("event_time",))
    s = summarize(log)
    assert s.kinds == {"event_time": 1} and s.model_time_s == 5.5
    with pytest.raises(RecordedError, match="no 'track' record"):
        load_recorded(p, require=("track",))
    p.write_text(p.read_text() + '{"kind": "track", "source": "sam2", "start_frame": 95, '
                                 '"boxes": []}\n')
    with pytest.raises(LogError) as e:
        load_recorded(p)
    assert e.value.line == 3
