"""fit_params --calibrate: a fitted set keeps its parameters and only its answer stage is refitted,
on its own training clips, as those parameters now answer them."""

from __future__ import annotations

import json

import experiments.fit_params as fp
from experiments.clip_protocol import Corpus
from models.opencv.params import PerceptionParams, load_params, save_params


def test_recalibrate_refits_only_the_answer_stage(tmp_path, rng, two_box_clip, monkeypatch):
    two_box_clip(tmp_path / "c.mp4", rng)
    words = ["Pick the object that was just placed", "Pick the red object", "Pick the object",
             "Pick the object that was placed first", "Pick the blue object"]
    items = tuple({"id": str(i), "video": "c.mp4", "instruction": w, "box": [0, 0, 10, 10]}
                  for i, w in enumerate(words))
    train = [(Corpus(name="x", video_dir=tmp_path, items=items), "c.mp4")]
    monkeypatch.setattr(fp, "FITTED", tmp_path)
    start = PerceptionParams().with_values(obj_low=0.45, calib_a=0.3, calib_b=2.0)
    save_params(start, tmp_path / "x-all.json", note="Fitted for the test.")
    got = fp.recalibrate("x-all", train)
    want = fp.fit_calibration(train, start)
    assert (got.calib_a, got.calib_b) == (want.calib_a, want.calib_b) != (0.3, 2.0)
    assert got.with_values(calib_a=0.3, calib_b=2.0) == start  # nothing else moved
    assert load_params(tmp_path / "x-all.json") == got
    note = json.loads((tmp_path / "x-all.json").read_text())["note"]
    assert note.startswith("Fitted for the test.") and "--calibrate" in note
    # a second refit replaces the first one's sentence instead of adding another
    fp.recalibrate("x-all", train)
    note2 = json.loads((tmp_path / "x-all.json").read_text())["note"]
    assert note2.count("--calibrate") == 1
