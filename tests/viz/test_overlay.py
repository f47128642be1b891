"""The overlay: boxes, the ball's badge riding on its cup, the answer at the end, the files."""

from __future__ import annotations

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


def test_write_overlay_mp4_and_webm(tiny, tiny_timeline, tmp_path) -> None:  # type: ignore[no-untyped-def]
    _, _, video = tiny
    calls: list[tuple[int, int]] = []
    res = write_overlay(tmp_path / "o.mp4", [tiny_timeline], video, webm=tmp_path / "o.webm",
                        progress=lambda d, t: calls.append((d, t)))
    hold = int(round(OverlayStyle().hold_s * 10))
    assert res.n_frames == N + hold
    assert calls[-1] == (N + hold, N + hold)
    for p in res.paths:
        cap = cv2.VideoCapture(str(p))
        assert cap.isOpened(), p
        n = 0
        while True:
            ok, img = cap.read()
            if not ok:
                break
            assert img.shape[:2] == (res.size[1], res.size[0])
            n += 1
        cap.release()
        assert n == N + hold, p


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
