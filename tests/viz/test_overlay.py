"""The overlay: boxes, the ball's badge riding on its cup, the answer at the end, the files."""

from __future__ import annotations

import sys

import cv2
import numpy as np
import pytest

from g2tr_belief.viz.overlay import (
    OverlayError,
    OverlayRenderer,
    OverlayStyle,
    track_color,
    write_overlay,
)
from g2tr_belief.viz.video import Mp4Writer, h264_available, video_codec

from .conftest import LAST_BALL, H, N, W


def _ids(tl):  # type: ignore[no-untyped-def]
    ball = next(k for k, tv in tl.tracks.items() if tv.top_class == "ball")
    cup = next(k for k, tv in tl.tracks.items() if tv.top_class == "cup")
    return ball, cup


def test_frame_size_and_panels(tiny_timeline) -> None:  # type: ignore[no-untyped-def]
    r = OverlayRenderer(tiny_timeline)
    st = OverlayStyle()
    assert r.size == (W + st.panel_w, H + st.strip_h)
    img = r.frame(5)
    assert img.shape == (H + st.strip_h, W + st.panel_w, 3) and img.dtype == np.uint8


def test_seen_boxes_drawn_in_track_colour(tiny_timeline) -> None:  # type: ignore[no-untyped-def]
    tl = tiny_timeline
    ball, cup = _ids(tl)
    img = OverlayRenderer(tl).frame(3)
    x1, y1, x2, y2 = (int(round(v)) for v in tl.state_at(3).tracks[cup])
    # the box's bottom edge, away from the label, is the cup track's colour
    assert tuple(int(v) for v in img[y2, (x1 + x2) // 2]) == track_color(cup)


def test_ball_badge_moves_with_its_cup(tiny_timeline) -> None:  # type: ignore[no-untyped-def]
    tl = tiny_timeline
    ball, cup = _ids(tl)
    r = OverlayRenderer(tl)
    s = r.style
    centres = []
    for f in (LAST_BALL + 2, 25, N - 1):
        img = r.frame(f)
        hb = tl.state_at(f).tracks[cup]
        cx, cy = int(hb[2]) - s.badge_r - 3, int(hb[1]) + s.badge_r + 3
        # no colour words in this log: the badge is filled with the ball track's colour
        assert tuple(int(v) for v in img[cy, cx]) == track_color(ball), f
        centres.append(cx)
    # the cup travels from x = 80 to x = 240; its badge with it
    # cup box right edge at 80 + 25 px just after the cover, at 240 + 25 px at the end
    assert centres[0] == pytest.approx(105 - s.badge_r - 3, abs=4)
    assert centres[-1] - centres[0] == pytest.approx(160, abs=4)


def test_answer_highlighted_on_final_frame(tiny_timeline) -> None:  # type: ignore[no-untyped-def]
    tl = tiny_timeline
    r = OverlayRenderer(tl)
    box = tl.final.box
    assert box is not None
    x1 = int(round(box[0])) - 3
    mid_y = int(round((box[1] + box[3]) / 2))
    plain = r.frame(N - 1)
    final = r.frame(N - 1, final=True)
    assert tuple(int(v) for v in final[mid_y, x1]) == (40, 255, 40)
    assert tuple(int(v) for v in plain[mid_y, x1]) != (40, 255, 40)


def _read_all(p) -> list[np.ndarray]:  # type: ignore[no-untyped-def]
    cap = cv2.VideoCapture(str(p))
    assert cap.isOpened(), p
    out = []
    while True:
        ok, img = cap.read()
        if not ok:
            break
        out.append(img)
    cap.release()
    return out


@pytest.mark.parametrize("codec", ["h264", "mp4v"])
def test_write_overlay_h264_and_mp4v(tiny, tiny_timeline, tmp_path, codec) -> None:  # type: ignore[no-untyped-def]
    _, _, video = tiny
    calls: list[tuple[int, int]] = []
    res = write_overlay(tmp_path / "o.mp4", [tiny_timeline], video, codec=codec,
                        progress=lambda d, t: calls.append((d, t)))
    hold = int(round(OverlayStyle().hold_s * 10))
    assert res.n_frames == N + hold and res.codec == codec and res.paths == (tmp_path / "o.mp4",)
    assert calls[-1] == (N + hold, N + hold)
    assert video_codec(res.path) == codec
    frames = _read_all(res.path)
    assert len(frames) == N + hold
    assert all(img.shape[:2] == (res.size[1], res.size[0]) for img in frames)
    # what was drawn is what plays: the final frame (answer highlighted) within coding noise
    want = OverlayRenderer(tiny_timeline).frame(N - 1, _read_all(video)[-1], final=True)
    assert float(np.abs(frames[-1].astype(float) - want).mean()) < 4.0


def test_h264_pads_odd_sizes_and_needs_pyav(tmp_path, monkeypatch) -> None:  # type: ignore[no-untyped-def]
    img = np.zeros((31, 45, 3), dtype=np.uint8)
    img[10:20, 10:30] = (0, 0, 255)
    with Mp4Writer(tmp_path / "odd.mp4", 10, (45, 31), codec="h264") as w:
        for _ in range(5):
            w.write(img)
    got = _read_all(tmp_path / "odd.mp4")
    assert len(got) == 5 and got[0].shape == (32, 46, 3)  # one black row and column added
    assert got[0][15, 20, 2] > 200 and got[0][31, 45].max() < 30
    with pytest.raises(ValueError, match="frame 10x10 px"):
        Mp4Writer(tmp_path / "x.mp4", 10, (45, 31), codec="mp4v").write(np.zeros((10, 10, 3),
                                                                                np.uint8))
    monkeypatch.setitem(sys.modules, "av", None)
    assert not h264_available()
    with pytest.raises(OverlayError, match=r"H.264 needs PyAV"):
        Mp4Writer(tmp_path / "y.mp4", 10, (46, 32), codec="h264")
    with Mp4Writer(tmp_path / "z.mp4", 10, (46, 32)) as w:  # auto: OpenCV's mp4v
        w.write(np.zeros((32, 46, 3), np.uint8))
    assert w.codec == "mp4v" and video_codec(tmp_path / "z.mp4") == "mp4v"


def test_two_queries_chain_with_title_cards(tiny_timeline, tmp_path) -> None:  # type: ignore[no-untyped-def]
    res = write_overlay(tmp_path / "two.mp4", [tiny_timeline, tiny_timeline])
    st = OverlayStyle()
    per = N + int(round(st.hold_s * 10)) + int(round(st.title_s * 10))
    assert res.n_frames == 2 * per


def test_bad_inputs(tiny_timeline, tmp_path) -> None:  # type: ignore[no-untyped-def]
    with pytest.raises(ValueError, match="timelines"):
        write_overlay(tmp_path / "x.mp4", [])
    with pytest.raises(OverlayError, match="cannot open"):
        list(OverlayRenderer(tiny_timeline).frames(tmp_path / "missing.mp4"))
