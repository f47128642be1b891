"""The speed-ups give the same numbers as the code they replace (cross-implementation checks)."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.special import logsumexp

from g2tr_belief import Detections
from g2tr_belief.geometry import overlap_fraction, overlap_fractions
from g2tr_belief.history import TrackView
from g2tr_belief.measurements import MeasurementBuilder
from g2tr_belief.tracking.association import logsumexp_rows
from g2tr_belief.tracking.tracks import HistoryLog


def test_logsumexp_rows_is_scipys_bit_for_bit(rng: np.random.Generator) -> None:
    for _ in range(300):
        n, k = int(rng.integers(1, 20)), int(rng.integers(1, 6))
        a = rng.integers(0, 30, (n, k)).astype(float) * 2.1972245773362196  # ties in each row
        if rng.random() < 0.5:
            a = rng.normal(0.0, 40.0, (n, k))
        np.testing.assert_array_equal(logsumexp_rows(a), logsumexp(a, axis=1, keepdims=True))
    inf = np.array([[-np.inf, 0.0], [-np.inf, -np.inf]])  # non-finite rows go to scipy
    np.testing.assert_array_equal(logsumexp_rows(inf), logsumexp(inf, axis=1, keepdims=True))


@pytest.mark.parametrize("labels", [("cup",), ("Green cup",), ("hand",)])
def test_one_record_frames_build_as_the_general_path_does(rng: np.random.Generator,
                                                         labels: tuple[str, ...]) -> None:
    mb = MeasurementBuilder(0.5)
    for m in (0, 1, 2, 7):
        xy = rng.integers(0, 50, (m, 2)).astype(float)  # repeated corners: ties broken by score
        boxes = np.concatenate([xy, xy + rng.integers(5, 9, (m, 2))], axis=1)
        det = Detections(source="hand-detector" if labels == ("hand",) else "det", frame=3,
                         boxes=boxes, scores=rng.random(m).round(1), labels=labels * m)
        fast = mb._build_one(3, det)
        slow = mb._build_general(3, [det], True)
        assert fast is not None
        for f in ("frame", "labels", "colors", "dense", "steps", "hands", "hand_detector"):
            assert getattr(fast, f) == getattr(slow, f), f
        for f in ("boxes", "scores", "run_ids"):
            np.testing.assert_array_equal(getattr(fast, f), getattr(slow, f))
        assert fast.appearance is None and slow.appearance is None
    mixed = Detections(source="d", frame=3, boxes=np.zeros((2, 4)) + [0, 0, 1, 1],
                       scores=np.ones(2), labels=("cup", "hand"))
    assert mb._build_one(3, mixed) is None  # two kinds of label: the general path


def test_overlap_fractions_equal_overlap_fraction(rng: np.random.Generator) -> None:
    a = np.array([10.0, 10.0, 30.0, 25.0])
    xy = rng.uniform(0, 40, (200, 2))
    b = np.concatenate([xy, xy + rng.uniform(0.5, 20, (200, 2))], axis=1)
    np.testing.assert_array_equal(overlap_fractions(a, b), [overlap_fraction(a, x) for x in b])


def test_history_rows_by_track_follow_appends() -> None:
    log = HistoryLog(2)
    log.append(0, np.array([1, 2]), np.zeros((2, 4)), True)
    assert log.rows_of(2).tolist() == [1]
    log.append(1, np.array([2, 5]), np.ones((2, 4)), False)  # the index is rebuilt after this
    assert log.rows_of(2).tolist() == [1, 2] and log.rows_of(5).tolist() == [3]
    assert log.rows_of(9).tolist() == [] and log.rows_of(2, up_to_frame=0).tolist() == [1]


def test_track_view_seen_arrays_are_taken_once_and_read_only() -> None:
    tv = TrackView(id=1, frames=np.arange(4), boxes=np.arange(16.0).reshape(4, 4),
                   seen=np.array([True, False, True, False]))
    assert tv.seen_frames.tolist() == [0, 2] and tv.n_seen == 2 and tv.last_seen == 2
    with pytest.raises(ValueError):
        tv.seen_boxes[0, 0] = 1.0
