"""The real-clip protocol: folds by clip, fitted parameters that never saw their fold, exact
metrics and nuisance maps, a cache that changes no answer, and a committed baseline: items the
deployable parameters (fitted on all of the authors' clips) answer right must stay right."""

from __future__ import annotations

import json
import re

import cv2
import numpy as np
import pytest

from experiments.clip_protocol import (
    answers,
    clip_folds,
    corpora,
    ece,
    nuisance_box,
    nuisance_video,
    p_bins,
)
from experiments.real_clips import FITTED, evaluate
from g2tr_belief import Belief
from g2tr_belief.observations import ObservationLog
from g2tr_belief.query import parse_instruction
from models.opencv import observe_video
from models.opencv.params import PerceptionParams, load_params

BASELINE = ("2", "4", "49")  # placing (640x480), placing next to a cable, replacing (1280x720)


@pytest.fixture(scope="module")
def authors(shared_dir):
    return corpora(shared_dir / "data")[0]


def test_folds_are_by_clip_and_balanced(authors):
    folds = clip_folds(authors)
    clips = [v for f in folds for v in f]
    assert len(folds) == 5 and sorted(clips) == sorted(authors.clips())
    assert len(set(clips)) == len(clips)  # every clip (so every item of it) in one fold
    n = [sum(it["video"] in f for it in authors.items) for f in folds]
    assert sum(n) == 35 and max(n) - min(n) <= 1
    assert clip_folds(authors) == folds


def test_fitted_parameters_never_saw_their_fold(authors):
    folds = clip_folds(authors)
    for k in range(len(folds)):
        doc = json.loads((FITTED / f"authors-fold{k}.json").read_text())
        seen = set(re.findall(r"authors:(videos/\d+\.mp4)", doc["note"]))
        assert seen == {v for j, g in enumerate(folds) if j != k for v in g}
        assert isinstance(load_params(FITTED / f"authors-fold{k}.json"), PerceptionParams)


def test_ece_and_bins_closed_form():
    ps, ok = [0.95, 0.95, 0.15, 0.15], [True, False, False, False]
    # bin 9: accuracy 0.5 vs mean p 0.95; bin 1: accuracy 0 vs 0.15
    assert ece(ps, ok) == pytest.approx((2 * 0.45 + 2 * 0.15) / 4, abs=1e-12)
    assert ece([0.7] * 10, [True] * 7 + [False] * 3) == pytest.approx(0.0, abs=1e-12)
    assert p_bins(ps, ok) == [{"p": "0.0-0.2", "n": 2, "mean_p": 0.15, "accuracy": 0.0},
                              {"p": "0.8-1.0", "n": 2, "mean_p": 0.95, "accuracy": 0.5}]


def test_nuisance_boxes_map_exactly():
    assert nuisance_box([10, 20, 110, 70], "mirror", (640, 480)) == [530, 20, 630, 70]
    assert nuisance_box([100, 40, 300, 200], "scale0.75", (640, 480)) == [75, 30, 225, 150]
    assert nuisance_box([1, 2, 3, 4], "bright+20", (640, 480)) == [1, 2, 3, 4]


def test_mirrored_copy_is_the_flipped_clip(tmp_path, rng, two_box_clip):
    src = tmp_path / "c.mp4"
    two_box_clip(src, rng)
    dst = nuisance_video(src, "mirror", tmp_path / "n")
    a, b = cv2.VideoCapture(str(src)), cv2.VideoCapture(str(dst))
    _, fa = a.read()
    _, fb = b.read()
    a.release()
    b.release()
    assert np.abs(cv2.flip(fa, 1).astype(int) - fb.astype(int)).mean() < 4.0


def test_cached_answers_equal_a_direct_run(tmp_path, rng, two_box_clip):
    src = tmp_path / "c.mp4"
    two_box_clip(src, rng)
    ins = ["Pick the object that was just placed"]
    first = answers(src, ins, PerceptionParams(), parse_instruction, "rules", cache=tmp_path)
    again = answers(src, ins, PerceptionParams(), parse_instruction, "rules", cache=tmp_path)
    video, recs = observe_video(src)
    post = Belief.from_log(ObservationLog(video=video, records=tuple(recs))).posterior(
        parse_instruction(ins[0]))
    assert first == again
    assert first[0]["p"] == round(float(post.p), 4)
    assert first[0]["box"] == (None if post.box is None else
                               [round(float(x), 2) for x in post.box])


def test_baseline_items_stay_right(authors):
    params = load_params(FITTED / "authors-all.json")
    vids = sorted({it["video"] for it in authors.items if it["id"] in BASELINE})
    rows = [r for r in evaluate(authors, vids, params, "baseline", "fitted/authors-all.json")
            if r["id"] in BASELINE]
    assert len(rows) == len(BASELINE)
    wrong = [(r["id"], r["instruction"], r["iou"]) for r in rows if not r["right"]]
    assert not wrong, f"real-clip baseline dropped: {wrong}"
    assert all(r["box"] is not None and 0.0 <= r["p"] <= 1.0 for r in rows)
    # the reported p is the engine's through the parameter file's fitted map
    from models.opencv.params import calibrated_p

    assert all(r["p"] == round(calibrated_p(r["p_raw"], params), 4) for r in rows)


def test_platt_map_fitted_on_training_items_only():
    from experiments.clip_protocol import platt_fit
    from models.opencv.params import calibrated_p

    # over-confident answers (p 0.9, half right): the map pulls p to about 0.5
    ab = platt_fit([0.9] * 20, [True, False] * 10)
    assert abs(calibrated_p(0.9, PerceptionParams(calib_a=ab[0], calib_b=ab[1])) - 0.5) < 0.05
    assert platt_fit([0.9, 0.2], [True, False]) == (1.0, 0.0)  # too few items: identity
    # the committed map is the identity (up to the clip of p to [1e-3, 1 - 1e-3])
    assert calibrated_p(0.73, PerceptionParams()) == pytest.approx(0.73, abs=1e-12)
