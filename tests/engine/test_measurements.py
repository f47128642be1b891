"""Records of one frame -> the tracker's measurements (g2tr_belief.measurements)."""

from __future__ import annotations

import numpy as np
import pytest

from g2tr_belief import Detections, Track
from g2tr_belief.measurements import MeasurementBuilder, split_label


def _det(boxes, labels, source="detector", phrase=None, frame=4, **extra):
    return Detections(source=source, frame=frame, boxes=np.array(boxes, dtype=np.float64),
                      scores=np.full(len(boxes), 0.8), labels=tuple(labels), phrase=phrase,
                      extra=extra)


def test_split_label_takes_a_leading_colour_word():
    assert split_label("Green cup") == ("cup", "green")
    assert split_label("grey box") == ("box", "gray")
    assert split_label("cup") == ("cup", None)


def test_one_frame_gives_the_same_measurements_whatever_the_record_order():
    a = _det([[50, 50, 60, 60], [10, 10, 20, 20]], ["red cup", "hand"], colors=[None, None])
    b = _det([[30, 30, 40, 40]], ["ball"], source="detector2")
    out = []
    for recs in ([a, b], [b, a]):
        mb = MeasurementBuilder(run_match_iou=0.5)
        for r in recs:
            mb.add(r)
        (m,) = mb.due(10, saw_dense=False)
        out.append(m)
        assert mb.cursor == 10
    for m in out:
        np.testing.assert_array_equal(m.boxes, [[30, 30, 40, 40], [50, 50, 60, 60]])
        assert m.labels == ("ball", "cup") and m.dense and m.steps
        assert m.colors == (None, None)  # the detector's own colours (null) win over the label's
        assert m.hands == ([10.0, 10.0, 20.0, 20.0],) and not m.hand_detector
        assert m.run_ids.tolist() == [-1, -1]


def test_a_run_box_joins_the_detection_it_overlaps_and_phrase_boxes_are_evidence_only():
    mb = MeasurementBuilder(run_match_iou=0.5)
    mb.add(_det([[100, 100, 120, 120]], ["cup"]))
    mb.add(_det([[0, 0, 10, 10], [100, 100, 120, 120]], ["hand", "cup"], source="hand-grounder",
                phrase="the cup"))
    mb.add(Track(source="sam2", start_frame=3,
                 boxes=np.array([[0, 0, 5, 5], [101, 101, 121, 121], [200, 200, 210, 210]],
                                dtype=np.float64)))
    frames = list(mb.due(5, saw_dense=False))
    # frame 3: only the run saw something and a detector stream exists: no step
    assert [m.frame for m in frames] == [3, 4, 5]
    assert [m.steps for m in frames] == [False, True, False]
    m = frames[1]
    np.testing.assert_array_equal(m.boxes, [[100, 100, 120, 120]])  # IoU 0.82 >= 0.5: one box
    assert m.run_ids.tolist() == [0] and m.hand_detector
    assert m.hands == ([0.0, 0.0, 10.0, 10.0],)  # the phrase detector's hand box, nothing else
    with pytest.raises(ValueError, match="frame 5 arrived after"):
        mb.add(_det([[1, 1, 2, 2]], ["cup"], frame=5))
