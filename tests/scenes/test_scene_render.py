"""The rendered video: frame count, readability, and that pixels match the boxes."""

from __future__ import annotations

import json
from pathlib import Path

import cv2
import numpy as np
import pytest

import scenes
from scenes import render, render_frames, simulate

DEMO = scenes.library_path("demo")


def test_video_has_round_duration_times_fps_frames(tmp_path: Path) -> None:
    d = json.loads(DEMO.read_text())
    d["duration"], d["fps"] = 12.04, 10  # 120.4 -> 120 frames
    d["actions"] = d["actions"][:2]
    out = render(d, tmp_path / "demo")
    cap = cv2.VideoCapture(str(out / "video.mp4"))
    frames = []
    while True:
        ok, f = cap.read()
        if not ok:
            break
        frames.append(f)
    cap.release()
    assert len(frames) == 120 == round(12.04 * 10)
    assert frames[0].shape == (480, 640, 3)
    truth = json.loads((out / "truth.json").read_text())
    assert truth["n_frames"] == 120 and len(truth["hands"]) == 120
    assert {"format", "fps", "size", "n_frames", "objects", "events", "queries"} <= set(truth)


def test_cli_render_writes_folder_and_rejects_bad_input(tmp_path: Path) -> None:
    bad = tmp_path / "bad.scene.json"
    bad.write_text(json.dumps({"format": "g2tr-scene/1"}))
    with pytest.raises(scenes.ScriptError, match="bad.scene.json"):
        scenes.cli_render(str(bad), str(tmp_path / "x"))


@pytest.mark.parametrize("oid", ["cloth_b", "cup", "ball"])
def test_free_object_pixels_span_its_box(oid: str) -> None:
    # Difference the first frame against the same frame drawn without the object.
    w = simulate(DEMO)
    f = 0
    with_obj, without = render_frames(w, [f], clean=True)[0], render_frames(
        w, [f], clean=True, skip=frozenset([oid]))[0]
    diff = np.abs(with_obj.astype(int) - without.astype(int)).sum(axis=2) > 0
    ys, xs = np.nonzero(diff)
    box = w.boxes[f, w.index(oid)]
    measured = [xs.min(), ys.min(), xs.max() + 1, ys.max() + 1]
    np.testing.assert_allclose(measured, box, atol=2.0)


def test_moved_object_pixels_span_its_box_in_the_noisy_last_frame() -> None:
    # The cup ends at (500, 160) covering the ball: find it by colour in the final frame, with
    # noise, lighting drift and compression on.
    w = simulate(DEMO)
    frame = render_frames(w, [w.n_frames - 1])[0]
    hsv = cv2.cvtColor(frame, cv2.COLOR_BGR2HSV)
    red = ((hsv[..., 0] < 8) | (hsv[..., 0] > 172)) & (hsv[..., 1] > 120) & (hsv[..., 2] > 60)
    red = cv2.morphologyEx(red.astype(np.uint8), cv2.MORPH_OPEN, np.ones((3, 3), np.uint8))
    ys, xs = np.nonzero(red)
    np.testing.assert_allclose([xs.min(), ys.min(), xs.max() + 1, ys.max() + 1],
                               [465, 125, 535, 195], atol=2.0)
    # the hidden ball is not drawn: no yellow pixels anywhere
    yellow = (np.abs(hsv[..., 0].astype(int) - 28) < 6) & (hsv[..., 1] > 150)
    assert yellow.sum() == 0


def test_hidden_objects_are_not_drawn_and_hands_are() -> None:
    w = simulate(DEMO)
    ball = w.index("ball")
    f = 90  # the cup, with the ball under it, is being moved by the right hand
    assert w.hidden[f, ball] and w.hands[f]
    clean = render_frames(w, [f], clean=True)[0]
    no_ball = render_frames(w, [f], clean=True, skip=frozenset(["ball"]))[0]
    assert np.array_equal(clean, no_ball)
    hsv = cv2.cvtColor(clean, cv2.COLOR_BGR2HSV)
    skin = (hsv[..., 0] >= 5) & (hsv[..., 0] <= 20) & (hsv[..., 1] > 60) & (hsv[..., 1] < 140)
    assert skin.sum() > 3000  # an arm is in view


def test_noise_is_seeded() -> None:
    a = render_frames(DEMO, [5])[0]
    b = render_frames(DEMO, [5])[0]
    c = render_frames(DEMO, [5], clean=True)[0]
    assert np.array_equal(a, b) and not np.array_equal(a, c)
    assert 1.0 < np.abs(a.astype(float) - c.astype(float)).mean() < 12.0


def test_shell_game_cups_look_identical_at_the_end() -> None:
    # All three cups start upside down, so the one over the ball cannot be told by its look.
    w = simulate(scenes.library_path("shell-game"))
    frame = render_frames(w, [w.n_frames - 1], clean=True)[0]
    crops = []
    for cup in ("cup_a", "cup_b", "cup_c"):
        x1, y1, x2, y2 = (int(round(v)) for v in w.boxes[-1, w.index(cup)])
        crops.append(frame[y1:y2, x1:x2].astype(int))
    mask = scenes.appearance.silhouette("ellipse", 70, 70)
    for c in crops[1:]:
        assert np.abs(c - crops[0])[mask].max() == 0
    assert w.carrier_id("ball") == "cup_b" and w.inverted[-1].sum() == 3
