"""``g2tr watch``: a tiny video read as a live source prints valid answers (not timed)."""

from __future__ import annotations

import io
import json
from pathlib import Path

import numpy as np
import pytest

cv2 = pytest.importorskip("cv2")

from experiments.cli import main  # noqa: E402
from experiments.watch import watch  # noqa: E402

RUN_KEYS = {"frame", "box", "p", "candidates", "event_seconds"}


@pytest.fixture(scope="module")
def tiny_video(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """15 frames at 10 fps, 320 x 240: a red square sliding over a wooden brown table."""
    p = tmp_path_factory.mktemp("watch") / "tiny.mp4"
    w = cv2.VideoWriter(str(p), cv2.VideoWriter_fourcc(*"mp4v"), 10.0, (320, 240))
    for f in range(15):
        img = np.zeros((240, 320, 3), np.uint8)
        img[:] = (60, 110, 160)  # BGR brown
        x = 60 + 8 * f
        img[100:140, x:x + 40] = (30, 30, 200)
        w.write(img)
    w.release()
    return p


def test_every_prints_one_json_line_per_period_and_at_the_end(tiny_video: Path,
                                                             capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["watch", str(tiny_video), "--instruction", "give me the cup I moved last",
                 "--every", "0.6", "--stride", "2", "--json"]) == 0
    cap = capsys.readouterr()
    rows = [json.loads(x) for x in cap.out.splitlines()]
    # every 6 frames (0.6 s at 10 fps): after frames 5 and 11, then the last frame, 14
    assert [r["frame_reached"] for r in rows] == [5, 11, 14]
    for r in rows:
        assert RUN_KEYS <= set(r) and 0.0 <= r["p"] <= 1.0
        assert r["instruction"] == "give me the cup I moved last"
        assert r["frame"] == r["frame_reached"] and r["video_s"] == pytest.approx(r["frame"] / 10)
        assert sum(c["p"] for c in r["candidates"]) <= 1.0 + 1e-9
    assert "15 frames" in cap.err and "8 observed" in cap.err


def test_questions_from_a_stream_are_answered_from_the_frame_reached(tiny_video: Path) -> None:
    got: list[dict] = []
    st = watch(str(tiny_video), questions=io.StringIO("where is the red cup\n\nthe cup\n"),
               emit=got.append, stride=3)
    assert st.frames == 15 and st.processed == 5 and st.answers == 2
    assert [g["instruction"] for g in got] == ["where is the red cup", "the cup"]
    assert all(0 <= g["frame_reached"] <= 14 and RUN_KEYS <= set(g) for g in got)
    assert st.peak_rss_mb > 0 and st.video_s == pytest.approx(1.5)


def test_bad_input_is_one_line(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["watch", str(tmp_path / "missing.mp4"), "--instruction", "x", "--json"]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "missing.mp4: no such file" in err
    assert main(["watch", str(tmp_path / "missing.mp4"), "--every", "1"]) == 2
    assert "--every needs --instruction" in capsys.readouterr().err
