"""Committed baseline on the real robot clips: these items are answered right today by the
OpenCV perception plus the belief, and must stay right (the score cannot silently drop)."""

import pytest

from experiments.real_clips import run_real_clips

BASELINE = ("2", "4", "49")  # placing (640x480), placing next to a cable, replacing (1280x720)


@pytest.fixture(scope="module")
def result(shared_dir):
    return run_real_clips(shared_dir / "data" / "g2tr-real", ids=BASELINE, write=False)


def test_baseline_items_stay_right(result):
    wrong = [(r["id"], r["instruction"], r["iou"]) for r in result["rows"] if not r["right"]]
    assert result["items"] == len(BASELINE)
    assert not wrong, f"real-clip baseline dropped: {wrong}"


def test_baseline_answers_are_confident_and_boxed(result):
    for r in result["rows"]:
        assert r["box"] is not None and len(r["box"]) == 4
        assert 0.0 <= r["p"] <= 1.0
