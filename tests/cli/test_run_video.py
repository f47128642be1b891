"""``g2tr run CLIP.mp4``: the belief's p over the OpenCV perception is reported through the
committed parameter set's answer stage (its Platt map), the engine's own beside it."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest

from experiments.cli import main

pytest.importorskip("cv2")  # the clip is written with OpenCV


@pytest.fixture(scope="module")
def clip(tmp_path_factory, two_box_clip):
    return two_box_clip(tmp_path_factory.mktemp("run") / "c.mp4", np.random.default_rng(5))


def _run(clip, capsys, *extra):
    assert main(["run", str(clip), "--instruction", "Pick the object that was just placed",
                 "--json", *extra]) == 0
    return json.loads(capsys.readouterr().out.splitlines()[-1])


def test_video_answers_are_reported_through_the_committed_map(clip, capsys, monkeypatch):
    import models.opencv.observe as observe
    from models.opencv.params import calibrated_p

    out = _run(clip, capsys)
    assert out["p"] == pytest.approx(calibrated_p(out["p_engine"], observe.DEFAULT_PARAMS))
    # another map in the committed set: the same perception and answer, p through that map
    monkeypatch.setattr(observe, "DEFAULT_PARAMS",
                        observe.DEFAULT_PARAMS.with_values(calib_a=2.0, calib_b=-1.0))
    again = _run(clip, capsys)
    q = min(max(out["p_engine"], 1e-3), 1 - 1e-3)
    assert again["p_engine"] == out["p_engine"] and again["box"] == out["box"]
    assert again["p"] == pytest.approx(1 / (1 + math.exp(-(2 * math.log(q / (1 - q)) - 1))))
