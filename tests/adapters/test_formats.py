"""COCO, MOTChallenge and mask-video files in (and MOTChallenge out), with exact boxes."""

from __future__ import annotations

import json

import numpy as np
import pytest
import supervision as sv
from viz.conftest import FPS, H, N, W, write_tiny

from g2tr_belief import Belief, Detections, VideoInfo, read_log, write_log
from g2tr_belief.adapters import (
    AdapterError,
    MotTable,
    format_mot,
    label_image,
    mask_tracks,
    mot_records,
    parse_mot,
    read_coco,
    read_mask_video,
    read_mot,
    records_to_mot,
    tracks_to_mot,
    write_label_png,
    write_mot,
)


# ------------------------------------------------------------------ COCO
def test_coco_dataset_to_records(tmp_path) -> None:  # type: ignore[no-untyped-def]
    data = {
        "images": [{"id": 11, "file_name": "f_0002.jpg"}, {"id": 7, "file_name": "f_0000.jpg"},
                   {"id": 9, "file_name": "f_0001.jpg"}],
        "categories": [{"id": 1, "name": "cup"}, {"id": 2, "name": "ball"}],
        "annotations": [
            {"image_id": 7, "category_id": 1, "bbox": [10, 20, 30, 40], "score": 0.8},
            {"image_id": 7, "category_id": 2, "bbox": [100.5, 50, 10, 10.25], "score": 0.6,
             "track_id": 3},
            {"image_id": 11, "category_id": 2, "bbox": [0, 0, 5, 5]},
        ],
    }
    p = tmp_path / "coco.json"
    p.write_text(json.dumps(data))
    recs = read_coco(p, source="owlv2")
    # frames by file name: image 7 is frame 0, image 9 frame 1 (no detection), 11 frame 2
    assert [r.frame for r in recs] == [0, 1, 2]
    assert all(isinstance(r, Detections) and r.source == "owlv2" for r in recs)
    np.testing.assert_array_equal(recs[0].boxes, [[10, 20, 40, 60], [100.5, 50, 110.5, 60.25]])
    assert recs[0].scores.tolist() == [0.8, 0.6] and recs[0].labels == ("cup", "ball")
    assert recs[0].extra == {"ids": [-1, 3]}
    assert recs[1].boxes.shape == (0, 4)
    np.testing.assert_array_equal(recs[2].boxes, [[0, 0, 5, 5]])
    assert recs[2].scores.tolist() == [1.0] and "ids" not in recs[2].extra
    # frame_id (COCO-VID) wins over the names' order
    for im, fid in zip(data["images"], (4, 2, 3), strict=True):
        im["frame_id"] = fid
    p.write_text(json.dumps(data))
    assert [r.frame for r in read_coco(p)] == [2, 3, 4]


def test_coco_results_list_and_its_errors(tmp_path) -> None:  # type: ignore[no-untyped-def]
    res = [{"image_id": 2, "category_id": 5, "bbox": [1, 2, 3, 4], "score": 0.9},
           {"image_id": 2, "category_id": 5, "bbox": [8, 8, 2, 2], "score": 0.05}]
    p = tmp_path / "res.json"
    p.write_text(json.dumps(res))
    recs = read_coco(p, categories={5: "cloth"}, n_frames=4, min_score=0.1)
    assert [r.frame for r in recs] == [0, 1, 2, 3]
    np.testing.assert_array_equal(recs[2].boxes, [[1, 2, 4, 6]])
    assert recs[2].labels == ("cloth",)
    recs = read_coco(p, image_to_frame={2: 0})
    assert [r.frame for r in recs] == [0] and len(recs[0].boxes) == 2
    res[1]["bbox"] = [8, 8, 0, 2]
    p.write_text(json.dumps(res))
    with pytest.raises(AdapterError, match=r"res.json: field '\[1\].bbox': expected a positive"):
        read_coco(p)
    p.write_text(json.dumps({"annotations": [{"image_id": 3, "bbox": [0, 0, 1, 1]}],
                             "images": [{"id": 1, "file_name": "a.jpg"}]}))
    with pytest.raises(AdapterError, match=r"annotations\[0\].image_id': image 3 is not"):
        read_coco(p)


# ------------------------------------------------------------------ MOTChallenge
DET = """1,-1,10,20,30,40,0.9,-1,-1,-1
1,-1,100.5,50,10,10.25,0.35,-1,-1,-1
3,-1,0,0,5,5,1,-1,-1,-1
"""
GT = """1,1,10,20,30,40,1,1,1
1,2,100,50,10,10,0,1,0.5
2,1,12,20,30,40,1,1,0.75
2,3,200,100,20,30,1,7,1
"""


def test_mot_det_txt_round_trip(tmp_path) -> None:  # type: ignore[no-untyped-def]
    p = tmp_path / "det.txt"
    p.write_text(DET)
    t = read_mot(p)
    np.testing.assert_array_equal(t.frames, [0, 0, 2])
    np.testing.assert_array_equal(t.boxes, [[10, 20, 40, 60], [100.5, 50, 110.5, 60.25],
                                            [0, 0, 5, 5]])
    recs = mot_records(t, source="frcnn", n_frames=4)
    assert [r.frame for r in recs] == [0, 1, 2, 3] and recs[1].boxes.shape == (0, 4)
    assert recs[0].scores.tolist() == [0.9, 0.35] and "ids" not in recs[0].extra
    # records -> MOT rows -> text: the file we read, line for line
    assert format_mot(records_to_mot(recs), kind="det") == DET
    # and through our own log in between
    log = tmp_path / "obs.jsonl"
    write_log(log, VideoInfo(source="video", fps=30, size=(640, 480), n_frames=4), recs)
    out = write_mot(tmp_path / "det2.txt", records_to_mot(read_log(log).records), kind="det")
    assert out.read_text() == DET


def test_mot_gt_txt_flags_classes_and_ids(tmp_path) -> None:  # type: ignore[no-untyped-def]
    p = tmp_path / "gt.txt"
    p.write_text(GT)
    t = read_mot(p)
    np.testing.assert_array_equal(t.classes, [1, 1, 1, 7])
    np.testing.assert_array_equal(t.visibility, [1, 0.5, 0.75, 1])
    assert format_mot(t, kind="gt") == GT
    recs = mot_records(t, ground_truth=True, labels={1: "person"}, classes=[1])
    assert [r.frame for r in recs] == [0, 1]
    # the flagged row (id 2) and the class-7 row (id 3) are left out; ids kept, scores 1
    np.testing.assert_array_equal(recs[0].boxes, [[10, 20, 40, 60]])
    np.testing.assert_array_equal(recs[1].boxes, [[12, 20, 42, 60]])
    assert recs[0].extra["ids"] == [1] and recs[1].extra["ids"] == [1]
    assert recs[0].labels == ("person",) and recs[0].scores.tolist() == [1.0]


def test_bad_mot_lines_are_named() -> None:
    with pytest.raises(AdapterError, match=r"det.txt:2: field 'bb_top': not a number"):
        parse_mot(["1,-1,1,1,2,2,1", "2,-1,1,x,2,2,1"], file="det.txt")
    with pytest.raises(AdapterError, match=r"det.txt:1: field 'frame'"):
        parse_mot(["0,-1,1,1,2,2,1"], file="det.txt")
    with pytest.raises(AdapterError, match=r"field 'bb_width'"):
        parse_mot(["1,-1,1,1,0,2,1"], file="det.txt")
    with pytest.raises(AdapterError, match=r"frame 5 is past the video"):
        mot_records(parse_mot(["5,-1,1,1,2,2,1"]), n_frames=4)


def test_belief_tracks_out_as_mot_results(tmp_path) -> None:  # type: ignore[no-untyped-def]
    log_path, _ = write_tiny(tmp_path / "tiny")
    b = Belief.from_log(read_log(log_path))
    b.advance()
    views = b.track_views()
    res = write_mot(tmp_path / "res.txt", tracks_to_mot(b))
    t = read_mot(res)
    assert len(t) == sum(tv.n_seen for tv in views)
    for tv in views:
        sel = t.ids == tv.id + 1  # MOTChallenge ids count from 1
        np.testing.assert_array_equal(t.frames[sel], tv.seen_frames)
        # boxes written to 3 decimals
        np.testing.assert_allclose(t.boxes[sel], tv.seen_boxes, atol=1e-3)
    # the detector's exact boxes of the tiny story: the ball is at (80, 160), 20 x 20 px
    ball = [tv for tv in views if tv.top_class == "ball"]
    assert len(ball) == 1
    sel = t.ids == ball[0].id + 1
    np.testing.assert_allclose(t.boxes[sel][0], [70, 150, 90, 170], atol=1e-3)
    assert int(t.frames[sel].max()) == 14  # last seen at frame 14, then under the cup
    both = MotTable.from_rows([0], [1], [[1, 2, 3, 4]])
    assert format_mot(both) == "1,1,1,2,2,2,1,-1,-1,-1\n"


# ------------------------------------------------------------------ mask video (SAM-2)
def _label_frames() -> list[np.ndarray]:
    """A 60 x 80 mask video of 6 frames: object 1 a 10 x 6 block moving right 2 px a frame;
    object 2 appears at frame 2 as a 5 x 5 block and is gone (hidden) at frame 4."""
    out = []
    for f in range(6):
        lab = np.zeros((60, 80), dtype=np.uint8)
        lab[10:16, 5 + 2 * f:15 + 2 * f] = 1
        if f in (2, 3, 5):
            lab[40:45, 60:65] = 2
        out.append(lab)
    return out


def test_label_images_become_tracker_runs() -> None:
    tracks = mask_tracks(_label_frames(), n_frames=8)
    assert [t.extra["object_id"] for t in tracks] == [1, 2]
    a, b = tracks
    assert a.source == "sam2" and a.start_frame == 0 and len(a.boxes) == 8
    np.testing.assert_array_equal(a.boxes[:6], [[5 + 2 * f, 10, 15 + 2 * f, 16] for f in range(6)])
    assert not a.visible[6:].any()  # the video goes on; the masks stopped
    assert b.start_frame == 2 and b.visible.tolist() == [True, True, False, True, False, False]
    np.testing.assert_array_equal(b.boxes[0], [60, 40, 65, 45])


def test_mask_video_folder_round_trip(tmp_path) -> None:  # type: ignore[no-untyped-def]
    d = tmp_path / "masks"
    d.mkdir()
    for f, lab in enumerate(_label_frames()):
        if f != 4:  # SAM-2 wrote nothing for frame 4
            write_label_png(d / f"{f:05d}.png", lab)
    tracks = read_mask_video(d, source="sam2-hiera-l", n_frames=6)
    assert [t.source for t in tracks] == ["sam2-hiera-l"] * 2
    a, b = tracks
    assert a.visible.tolist() == [True, True, True, True, False, True]
    np.testing.assert_array_equal(a.boxes[5], [15, 10, 25, 16])
    np.testing.assert_array_equal(b.boxes[3], [60, 40, 65, 45])
    # the runs are contract records: they go through a log unchanged
    log = tmp_path / "obs.jsonl"
    write_log(log, VideoInfo(source="video", fps=10, size=(80, 60), n_frames=6), tracks)
    back = read_log(log).records
    assert list(back) == tracks


def test_sam2_masks_to_label_image_and_colour_labels(tmp_path) -> None:  # type: ignore[no-untyped-def]
    m = np.zeros((2, 1, 20, 30), dtype=bool)  # SAM-2's (N, 1, H, W) mask logits > 0
    m[0, 0, 2:5, 3:9] = True
    m[1, 0, 10:20, 20:30] = True
    lab = label_image(m, [4, 9])
    assert set(np.unique(lab).tolist()) == {0, 4, 9}
    (t4, t9) = mask_tracks([lab])
    np.testing.assert_array_equal(t4.boxes[0], sv.mask_to_xyxy(m[:1, 0], "exclusive")[0])
    np.testing.assert_array_equal(t9.boxes[0], [20, 10, 30, 20])
    # a colour label image (RGB PNG): each colour is one object
    import cv2

    rgb = np.zeros((20, 30, 3), dtype=np.uint8)
    rgb[2:5, 3:9] = (0, 0, 255)
    rgb[10:20, 20:30] = (0, 255, 0)
    d = tmp_path / "rgb"
    d.mkdir()
    cv2.imwrite(str(d / "0.png"), rgb)
    boxes = sorted(t.boxes[0].tolist() for t in read_mask_video(d))
    assert boxes == [[3.0, 2.0, 9.0, 5.0], [20.0, 10.0, 30.0, 20.0]]
    with pytest.raises(AdapterError, match=r"rgb: no \*\.jpg files"):
        read_mask_video(tmp_path / "rgb", pattern="*.jpg")


def test_mask_runs_drive_a_belief(tmp_path) -> None:  # type: ignore[no-untyped-def]
    """SAM-2-style runs of the tiny story's two objects, read from label PNGs, ground the ball."""
    from viz.conftest import frames

    d = tmp_path / "sam2"
    d.mkdir()
    fr = frames()
    for f in range(N):
        lab = np.zeros((H, W), dtype=np.uint8)
        for name, bx in fr[f]:
            x1, y1, x2, y2 = (int(round(v)) for v in bx)
            lab[y1:y2, x1:x2] = 1 if name == "cup" else 2
        write_label_png(d / f"{f:05d}.png", lab)
    tracks = read_mask_video(d, n_frames=N)
    cup, ball = tracks
    assert ball.visible.sum() == 15 and cup.visible.all()
    np.testing.assert_array_equal(ball.boxes[0], [70, 150, 90, 170])
    video = VideoInfo(source="video", fps=FPS, size=(W, H), n_frames=N)
    b = Belief(video)
    b.feed(tracks)
    post = b.posterior("Give me the ball")
    # the ball's run ends at frame 14 under the cup, which ends centred at (240, 170)
    assert post.box is not None
    np.testing.assert_allclose(post.box, [215, 145, 265, 195], atol=1.0)
