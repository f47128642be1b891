"""supervision Detections and Ultralytics results into contract records, and ByteTrack's tracks
streamed into a belief answering exactly as the JSONL log of the same data."""

from __future__ import annotations

import warnings

import numpy as np
import pytest
import supervision as sv
import torch
from viz.conftest import FPS, H, N, W, frames

from g2tr_belief import Belief, VideoInfo, read_log, write_log
from g2tr_belief.adapters import (
    AdapterError,
    as_detections,
    from_supervision,
    from_ultralytics,
    to_supervision,
)
from g2tr_belief.geometry import mask_boxes


def test_supervision_fields_become_the_record() -> None:
    d = sv.Detections(xyxy=np.array([[10, 20, 50, 60], [100.5, 100, 130, 140.25]]),
                      confidence=np.array([0.9, 0.4]), class_id=np.array([2, 0]),
                      tracker_id=np.array([7, 3]),
                      data={"class_name": np.array(["green cup", "ball"])})
    r = from_supervision(d, 12, source="grounding-dino")
    assert r.kind == "detections" and r.frame == 12 and r.source == "grounding-dino"
    np.testing.assert_array_equal(r.boxes, [[10, 20, 50, 60], [100.5, 100, 130, 140.25]])
    np.testing.assert_array_equal(r.scores, [0.9, 0.4])
    assert r.labels == ("green cup", "ball")
    assert r.extra == {"ids": [7, 3], "class_ids": [2, 0]}
    # names from a class-id table when the detections carry none; no confidence -> 1.0
    d2 = sv.Detections(xyxy=np.array([[0, 0, 4, 4]], dtype=np.float32), class_id=np.array([1]))
    r2 = from_supervision(d2, 0, class_names={0: "cup", 1: "cloth"})
    assert r2.labels == ("cloth",) and r2.scores.tolist() == [1.0] and "ids" not in r2.extra
    assert from_supervision(d2, 0).labels == ("object",)
    # an empty frame is a frame the detector looked at and found nothing
    e = from_supervision(sv.Detections.empty(), 5)
    assert e.boxes.shape == (0, 4) and e.labels == ()


def test_boxes_from_masks_are_the_pixel_edges() -> None:
    m = np.zeros((2, 30, 40), dtype=bool)
    m[0, 5:9, 10:21] = True  # rows 5..8, columns 10..20
    m[1, 0, 39] = True  # one pixel in the top-right corner
    d = sv.Detections(xyxy=np.array([[0, 0, 1, 1], [0, 0, 1, 1]], dtype=float), mask=m)
    r = from_supervision(d, 0, boxes_from="mask")
    np.testing.assert_array_equal(r.boxes, [[10, 5, 21, 9], [39, 0, 40, 1]])
    np.testing.assert_array_equal(mask_boxes(m), sv.mask_to_xyxy(m, "exclusive"))
    with pytest.raises(AdapterError, match="no masks"):
        from_supervision(sv.Detections(xyxy=np.array([[0, 0, 1, 1]], float)), 0,
                         boxes_from="mask")


def test_bad_supervision_input_is_named() -> None:
    d = sv.Detections(xyxy=np.array([[10, 10, 10, 20], [0, 0, 5, 5]], dtype=float),
                      confidence=np.array([0.5, 0.6]))
    with pytest.raises(AdapterError, match=r"field 'xyxy\[0\]'.*no area"):
        from_supervision(d, 0)
    r = from_supervision(d, 0, drop_empty=True)
    np.testing.assert_array_equal(r.boxes, [[0, 0, 5, 5]])
    assert r.scores.tolist() == [0.6]
    with pytest.raises(AdapterError, match="frame"):
        from_supervision(d[1:], -1)
    with pytest.raises(AdapterError, match="expected supervision Detections"):
        as_detections(object(), 0)


class _Boxes:
    """The fields of ``ultralytics.engine.results.Boxes`` (torch tensors, as on a GPU)."""

    def __init__(self, xyxy: list[list[float]], conf: list[float], cls: list[float],
                 ids: list[float] | None) -> None:
        self.xyxy = torch.tensor(xyxy, dtype=torch.float32)
        self.conf = torch.tensor(conf, dtype=torch.float32)
        self.cls = torch.tensor(cls, dtype=torch.float32)
        self.id = None if ids is None else torch.tensor(ids, dtype=torch.float32)


class _Results:
    """The fields of ``ultralytics.engine.results.Results`` that detections need. (ultralytics
    itself needs torchvision, which does not install beside this machine's torch.)"""

    def __init__(self, boxes: _Boxes, names: dict[int, str]) -> None:
        self.boxes, self.names = boxes, names


def test_ultralytics_results_become_the_record() -> None:
    res = _Results(_Boxes([[10, 20, 50, 60.5]], [0.75], [41.0], [4.0]), {41: "cup", 32: "ball"})
    r = from_ultralytics(res, 3, source="yolo11n")
    np.testing.assert_array_equal(r.boxes, [[10, 20, 50, 60.5]])
    assert r.scores.tolist() == [0.75] and r.labels == ("cup",) and r.source == "yolo11n"
    assert r.extra == {"ids": [4], "class_ids": [41]}
    # as model(img) returns it: a list of one Results; untracked: no ids
    r2 = as_detections([_Results(_Boxes([[1, 1, 3, 3]], [0.5], [32.0], None), res.names)], 0)
    assert r2.source == "ultralytics" and r2.labels == ("ball",) and "ids" not in r2.extra


# ------------------------------------------------------------------ ByteTrack into a belief
def _bytetrack_frames(rng: np.random.Generator) -> list[sv.Detections]:
    """The tiny cover-then-move story's boxes, jittered by 0.5 px and with one clutter box in
    every fifth frame, through supervision's own ByteTrack."""
    names = {"cup": 0, "ball": 1}
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", FutureWarning)  # ByteTrack left supervision in 0.31
        tracker = sv.ByteTrack(frame_rate=FPS)
    out = []
    fr = frames()
    for f in range(N):
        boxes = np.array([b for _, b in fr[f]]) + rng.normal(0, 0.5, (len(fr[f]), 4))
        cls = [names[lab] for lab, _ in fr[f]]
        conf = [0.9] * len(fr[f])
        if f % 5 == 0:
            boxes = np.vstack([boxes, [280, 10, 300, 30]])
            cls.append(0)
            conf.append(0.3)
        d = sv.Detections(xyxy=boxes.astype(np.float32), confidence=np.array(conf, np.float32),
                          class_id=np.array(cls))
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", FutureWarning)
            out.append(tracker.update_with_detections(d))
    return out


def test_bytetrack_streamed_into_a_belief_equals_its_log(rng, tmp_path) -> None:  # type: ignore[no-untyped-def]
    tracked = _bytetrack_frames(rng)
    assert all(t.tracker_id is not None and len(t) > 0 for t in tracked)
    video = VideoInfo(source="video", fps=FPS, size=(W, H), n_frames=N)
    names = {0: "cup", 1: "ball"}
    stream = Belief(video)
    records = []
    for f, t in enumerate(tracked):
        taken = stream.observe_detections(f, t, source="bytetrack", class_names=names)
        records.append(from_supervision(t, f, source="bytetrack", class_names=names))
        assert taken == records[-1] and taken.extra["ids"] == t.tracker_id.tolist()
    path = tmp_path / "observations.jsonl"
    write_log(path, video, records)
    logged = Belief.from_log(read_log(path))
    q = "Give me the ball"
    a, b = stream.posterior(q), logged.posterior(q)
    assert a.to_dict() == b.to_dict()
    # the ball went under the cup, which ended centred at (240, 170): the answer is its box
    assert a.box is not None
    np.testing.assert_allclose(a.box, [215, 145, 265, 195], atol=2.0)
    assert a.p > 0.5
    # and out again: the belief's tracks at the last frame as supervision Detections
    out = to_supervision(stream, N - 1, posterior=a)
    assert isinstance(out, sv.Detections) and len(out) >= 1
    assert out.confidence is not None and float(out.confidence.max()) <= 1.0
    cup = int(np.argmax(out.confidence))
    np.testing.assert_allclose(out.xyxy[cup], a.box, atol=1e-9)
    # at the answer frame a box's confidence is the answer's mass there (the ball's, in the cup)
    assert float(out.confidence[cup]) == pytest.approx(a.p, abs=1e-12)
    assert out.data["class_name"][cup] == "cup"
    ids = {tv.id for tv in stream.track_views()}
    assert out.tracker_id is not None and set(out.tracker_id.tolist()) <= ids


def test_our_tracks_feed_supervisions_annotators(tmp_path) -> None:  # type: ignore[no-untyped-def]
    from viz.conftest import write_tiny

    log_path, _ = write_tiny(tmp_path)
    b = Belief.from_log(read_log(log_path))
    post = b.posterior("Give me the ball")
    d = to_supervision(b, 10, posterior=post)
    # frame 10: the ball (still seen, exact detector box) and the cup on its way over it
    assert d.data["class_name"].tolist() == ["ball", "cup"]
    np.testing.assert_array_equal(d.xyxy[0], [70, 150, 90, 170])
    assert d.confidence is not None and d.confidence[0] == pytest.approx(post.target_p[
        int(d.tracker_id[0])])  # away from the answer frame: p(target)
    img = np.zeros((H, W, 3), dtype=np.uint8)
    out = sv.BoxAnnotator().annotate(img.copy(), d)
    out = sv.LabelAnnotator().annotate(out, d, labels=[
        f"t{k} {c:.2f}" for k, c in zip(d.tracker_id, d.confidence, strict=True)])
    assert out[150, 70:90].any() and not img.any()  # drawn on the copy, at the ball's box
