"""models.opencv on synthetic frames drawn with cv2, plus a committed real-clip baseline."""

from __future__ import annotations

import json
from pathlib import Path

import cv2
import numpy as np
import pytest

from models.opencv import (
    VideoReadError,
    color_names,
    detect_hands,
    fit_wood,
    object_evidence,
    observe_clip,
    observe_video,
    read_video,
    table_region,
    to_lab,
    to_records,
)
from models.opencv.objects import describe, object_mask, split_regions
from models.opencv.video import Clip

REAL = Path(__file__).resolve().parents[4] / "shared" / "data" / "g2tr-real"

H, W = 360, 640
TABLE_TOP = 110
OBJECTS = {  # name -> (box x1, y1, x2, y2 in px, BGR colour)
    "green": ((100, 200, 160, 280), (60, 170, 40)),
    "orange": ((300, 180, 350, 300), (30, 110, 235)),
    "blue": ((480, 220, 540, 270), (200, 120, 30)),
}


def wood_frame(rng: np.random.Generator, gain: float = 1.0) -> np.ndarray:
    """A floor above TABLE_TOP, a light wood table below with grain and a lighting gradient."""
    f = np.zeros((H, W, 3), np.float32)
    f[:TABLE_TOP] = (205, 200, 190)
    ys, xs = np.mgrid[TABLE_TOP:H, 0:W]
    grain = 8 * np.sin(xs / 7.0 + 3 * np.sin(ys / 40.0))
    light = 1.0 - 0.15 * xs / W
    base = np.array([120, 170, 215], np.float32)  # BGR light wood
    f[TABLE_TOP:] = (base[None, None] + grain[..., None]) * light[..., None]
    f += rng.normal(0, 2.0, f.shape).astype(np.float32)
    return np.clip(f * gain, 0, 255).astype(np.uint8)


def draw_objects(f: np.ndarray, names=OBJECTS) -> np.ndarray:
    f = f.copy()
    for box, col in (OBJECTS[n] for n in names):
        cv2.rectangle(f, box[:2], (box[2] - 1, box[3] - 1), col, -1)
    return f


def draw_arm(f: np.ndarray) -> np.ndarray:
    f = f.copy()
    cv2.rectangle(f, (380, 0), (420, 200), (40, 40, 40), -1)   # dark sleeve from the top border
    cv2.ellipse(f, (400, 215), (24, 28), 0, 0, 360, (120, 150, 220), -1)  # the hand, skin colour
    return f


def segment(frame: np.ndarray):
    lab = to_lab(frame)
    wood = fit_wood(lab)
    ev = object_evidence(lab, wood)
    table = table_region(wood.mask)
    labels = split_regions(object_mask(ev, table))
    return describe(labels, ev, frame, float(table.sum())), table


def test_objects_found_with_boxes_and_colours(rng):
    blobs, table = segment(draw_objects(wood_frame(rng)))
    assert table[300, 320] and not table[50, 320]
    assert len(blobs) == 3
    for name, (box, _) in OBJECTS.items():
        err = [max(abs(b.box[i] - box[i]) for i in range(4)) for b in blobs]
        k = int(np.argmin(err))
        assert err[k] <= 3, (name, blobs[k].box, box)
        assert blobs[k].colors[0] == name
        assert blobs[k].score > 0.5
        assert blobs[k].appearance.shape == (51,)
        assert abs(blobs[k].appearance.sum() - 1.0) < 1e-9
    orange = min(blobs, key=lambda b: abs(b.box[0] - 300))
    assert orange.label == "bottle"  # 50 x 120 px: elongated


def test_brightness_drift_creates_no_objects(rng):
    for gain in (0.85, 1.15):
        blobs, _ = segment(wood_frame(rng, gain))
        assert blobs == []


def test_arm_from_top_border_is_a_hand_not_an_object(rng):
    ref = draw_objects(wood_frame(rng))
    frame = draw_arm(ref)
    lab, ref_lab = to_lab(frame), to_lab(ref)
    change = object_evidence(lab, ref_lab)
    wood = fit_wood(ref_lab)
    table = table_region(wood.mask)
    hands = detect_hands(change, frame, table)
    assert len(hands.boxes) == 1
    x1, y1, x2, y2 = hands.boxes[0]
    assert abs(x1 - 376) <= 4 and abs(x2 - 424) <= 4 and abs(y2 - 243) <= 4
    assert y1 <= TABLE_TOP + 4  # the part over the table starts at its far edge
    assert hands.arm[10, 400] and not hands.arm[240, 130]
    ev = object_evidence(lab, fit_wood(lab))
    blobs = describe(split_regions(object_mask(ev, table, hands.arm)), ev, frame,
                     float(table.sum()))
    assert len(blobs) == 3  # the three objects, none for the arm


def test_colour_names():
    px = np.tile(np.array([[40, 40, 200]], np.uint8), (100, 1))
    assert color_names(px) == ["red"]
    white = np.tile(np.array([[235, 238, 240]], np.uint8), (100, 1))
    assert color_names(white) == ["white"]


def test_unreadable_file_raises(tmp_path):
    bad = tmp_path / "clip.mp4"
    bad.write_bytes(b"this is not a video" * 100)
    with pytest.raises(VideoReadError, match="clip.mp4"):
        read_video(bad)
    with pytest.raises(VideoReadError, match="no such file"):
        read_video(tmp_path / "missing.mp4")
    assert issubclass(VideoReadError, ValueError)


def test_truncated_file_raises(tmp_path, rng):
    p = tmp_path / "t.avi"
    vw = cv2.VideoWriter(str(p), cv2.VideoWriter_fourcc(*"MJPG"), 30, (W, H))
    for _ in range(40):
        vw.write(wood_frame(rng))
    vw.release()
    clip = read_video(p, stride=3)
    assert clip.n_frames == 40 and clip.indices[-1] == 39 and clip.frames.shape[1:] == (H, W, 3)
    data = p.read_bytes()
    p.write_bytes(data[: len(data) // 3])
    with pytest.raises(VideoReadError, match="t.avi"):
        read_video(p)


def test_synthetic_clip_placing(rng):
    """An object placed by a hand mid-clip: hands found in the middle, the object at the end."""
    base = draw_objects(wood_frame(rng), ["green"])
    frames = []
    for t in range(30):
        f = draw_objects(wood_frame(rng), ["green"] if t < 12 else ["green", "blue"])
        if 10 <= t < 16:
            f = draw_arm(f)
        frames.append(f)
    del base
    clip = Clip(path="synthetic", frames=np.stack(frames), indices=np.arange(30), fps=10.0,
                size=(W, H), n_frames=30, scale=1.0)
    per = observe_clip(clip)
    hand = [len(h.boxes) > 0 for h in per.hands]
    assert not any(hand[:10]) and all(hand[10:16]) and not any(hand[17:])
    assert len(per.interactions) == 1
    last = per.objects[-1]
    blue = OBJECTS["blue"][0]
    assert any(max(abs(o.box[i] - blue[i]) for i in range(4)) <= 3 for o in last)
    assert len(last) == 2


def _iou(a, b):
    x1, y1, x2, y2 = max(a[0], b[0]), max(a[1], b[1]), min(a[2], b[2]), min(a[3], b[3])
    i = max(0, x2 - x1) * max(0, y2 - y1)
    return i / ((a[2] - a[0]) * (a[3] - a[1]) + (b[2] - b[0]) * (b[3] - b[1]) - i)


# Committed baseline: these items reach IoU >= 0.7 at the last frame (perception_probe.md).
BASELINE = ["45", "54"]


@pytest.mark.skipif(not (REAL / "items.json").is_file(), reason="real clips not present")
@pytest.mark.parametrize("item_id", BASELINE)
def test_real_clip_last_frame_baseline(item_id):
    items = {it["id"]: it for it in json.loads((REAL / "items.json").read_text())["items"]}
    it = items[item_id]
    clip = read_video(REAL / it["video"], stride=4)
    per = observe_clip(clip)
    boxes = [tuple(v / clip.scale for v in o.box) for o in per.objects[-1]]
    assert max(_iou(b, it["box"]) for b in boxes) >= 0.7


def _clip(frames):
    return Clip(path="synthetic", frames=np.stack(frames), indices=np.arange(len(frames)),
                fps=10.0, size=(W, H), n_frames=len(frames), scale=1.0)


def test_untouched_object_keeps_one_box_and_identity(rng):
    """Camera noise and a hand working elsewhere: the green object's box never moves, one id."""
    frames = []
    for t in range(20):
        f = draw_objects(wood_frame(rng, gain=1.0 + 0.05 * np.sin(t)), ["green"])
        if 6 <= t < 12:
            f = draw_arm(f)
        frames.append(f)
    per = observe_clip(_clip(frames))
    green = OBJECTS["green"][0]
    seen = [[o for o in fr if o.ident >= 0 and _iou(o.box, green) > 0.5] for fr in per.objects]
    assert all(len(s) == 1 for s in seen)
    assert {s[0].ident for s in seen} == {seen[0][0].ident}
    assert {s[0].box for s in seen} == {seen[0][0].box}
    assert max(abs(seen[0][0].box[i] - green[i]) for i in range(4)) <= 3
    assert all(not s[0].occluded for s in seen)  # the arm (x 376-424) never covers it
    _, recs = to_records(per)
    objs = [r for r in recs if r.source == "opencv-objects"]
    assert len(objs) == 20
    assert all(len(r.extra["ids"]) == len(r.boxes) for r in objs)
    assert all(seen[0][0].ident in r.extra["ids"] for r in objs)


def test_object_placed_against_another_is_cut_along_its_outline(rng):
    """A blue block put right against the green one: two boxes, not one merged region."""
    touching = (160, 220, 220, 270)  # shares the green block's right edge (x = 160)
    frames = []
    for t in range(24):
        f = draw_objects(wood_frame(rng), ["green"])
        if t >= 12:
            cv2.rectangle(f, touching[:2], (touching[2] - 1, touching[3] - 1), (200, 120, 30), -1)
        if 9 <= t < 14:
            f = draw_arm(f)
        frames.append(f)
    per = observe_clip(_clip(frames))
    last = per.objects[-1]
    assert len(last) == 2
    for box in (OBJECTS["green"][0], touching):
        assert any(max(abs(o.box[i] - box[i]) for i in range(4)) <= 3 for o in last), box
    # the blue block is born once (ident stable from its first report to the end)
    ids = {o.ident for fr in per.objects for o in fr if _iou(o.box, touching) > 0.5}
    assert len(ids) == 1 and -1 not in ids


def test_object_under_a_hand_is_carried_as_occluded(rng):
    """The blue block sits under the hand for three frames: same box, occluded, same id."""
    frames = []
    for t in range(16):
        f = draw_objects(wood_frame(rng), ["blue"])
        if 6 <= t < 9:  # a sleeve from the top, the hand (skin) over the block
            cv2.rectangle(f, (490, 0), (530, 210), (40, 40, 40), -1)
            cv2.ellipse(f, (510, 245), (42, 36), 0, 0, 360, (120, 150, 220), -1)
        frames.append(f)
    per = observe_clip(_clip(frames))
    got = [[o for o in fr if o.ident >= 0] for fr in per.objects]
    assert all(len(g) == 1 for g in got)
    assert len({g[0].ident for g in got}) == 1 and len({g[0].box for g in got}) == 1
    assert [g[0].occluded for g in got] == [6 <= t < 9 for t in range(16)]


def test_observe_video_default_stride_follows_the_frame_rate(tmp_path, rng):
    """30 fps -> every 4th frame (about 7.5 processed frames per second) plus the last one."""
    p = tmp_path / "c.avi"
    vw = cv2.VideoWriter(str(p), cv2.VideoWriter_fourcc(*"MJPG"), 30, (W, H))
    for _ in range(10):
        vw.write(draw_objects(wood_frame(rng), ["green"]))
    vw.release()
    info, recs = observe_video(p)
    assert info.fps == 30.0 and info.n_frames == 10
    frames = [r.frame for r in recs if r.source == "opencv-objects"]
    assert frames == [0, 4, 8, 9]
    _, recs1 = observe_video(p, stride=3)
    assert [r.frame for r in recs1 if r.source == "opencv-objects"] == [0, 3, 6, 9]


def test_colour_names_follow_cielab_not_rgb_axes():
    def name(bgr):
        return color_names(np.tile(np.array([bgr], np.uint8), (50, 1)))[0]
    # kraft paper (sRGB 200, 160, 90) is brown; a dark navy is blue, not black; mid grey is grey
    assert name((90, 160, 200)) == "brown"
    assert name((90, 40, 20)) == "blue"
    assert name((128, 128, 128)) == "grey"
    assert name((20, 20, 20)) == "black"
    # the same orange at 80% and 120% brightness keeps its name (a nuisance of the camera)
    assert name((30, 110, 235)) == name((24, 88, 188)) == "orange"


def test_describe_box_sd_is_half_the_gap_to_the_clear_core():
    labels = np.zeros((60, 80), np.int32)
    labels[10:40, 20:50] = 1
    ev = np.zeros((60, 80), np.float32)
    ev[10:40, 20:50] = 0.6  # faint rim ...
    ev[14:40, 20:50] = 2.0  # ... above a clear core starting 4 px lower
    frame = np.full((60, 80, 3), 128, np.uint8)
    (b,) = describe(labels, ev, frame, 4800.0)
    assert b.box == (20.0, 10.0, 50.0, 40.0)
    assert b.box_sd == (1.0, 2.0, 1.0, 1.0)


def test_surface_of_any_colour_black_gridded_mat(rng):
    """No table colour is assumed: a black cutting mat with a white grid and warm blocks on it
    is the surface (not the blocks), the grid does not cut it up, the blocks are objects."""
    f = np.clip(rng.normal(38, 3, (H, W, 3)), 0, 255).astype(np.uint8)
    f[:, ::32] = 200
    f[::32, :] = 200
    f[150:190, 100:140] = (40, 200, 230)  # yellow block
    f[200:240, 400:440] = (40, 40, 200)   # red block
    f[250:290, 250:290] = (30, 110, 235)  # orange block
    lab = to_lab(f)
    wood = fit_wood(lab)
    assert abs(wood.chroma[0] - 128) < 4 and abs(wood.chroma[1] - 128) < 4
    table = table_region(wood.mask)
    assert table.mean() > 0.8
    blobs = describe(object_mask(object_evidence(lab, wood), table), object_evidence(lab, wood),
                     f, float(table.sum()))
    assert len(blobs) == 3, [b.box for b in blobs]
    # within 4 px of the drawn blocks (a grid line touching a block's side joins it)
    for box in ((100, 150, 140, 190), (400, 200, 440, 240), (250, 250, 290, 290)):
        err = min(max(abs(b.box[i] - box[i]) for i in range(4)) for b in blobs)
        assert err <= 4, (box, [b.box for b in blobs])
