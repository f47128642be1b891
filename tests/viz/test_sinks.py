"""Progress bars stay off in tests and pipes; the Rerun sink writes a recording when installed."""

from __future__ import annotations

import pytest

from g2tr_belief.viz.progress import bars_enabled, progress
from g2tr_belief.viz.rerun_sink import RerunUnavailable, rerun_available, write_rrd


def test_bars_off_when_quiet_or_not_a_terminal(capsys) -> None:  # type: ignore[no-untyped-def]
    assert bars_enabled(quiet=True) is False
    assert bars_enabled() is False  # pytest captures stdout: not a terminal
    with progress("x") as cb:
        cb(1, 2)
    assert capsys.readouterr().err == ""


def test_rerun_recording(tiny, tiny_timeline, tmp_path) -> None:  # type: ignore[no-untyped-def]
    if not rerun_available():
        with pytest.raises(RerunUnavailable, match="pip install rerun-sdk"):
            write_rrd(tmp_path / "x.rrd", tiny_timeline)
        pytest.skip("rerun-sdk not installed (optional)")
    p = write_rrd(tmp_path / "x.rrd", tiny_timeline, tiny[2], explain="why")
    data = p.read_bytes()
    assert data[:4] == b"RRF2"
    assert len(data) > 10_000  # 40 JPEG frames and the boxes


def test_write_sinks_overlay_only(tiny, tmp_path) -> None:  # type: ignore[no-untyped-def]
    from g2tr_belief.viz import write_sinks

    log, _, video = tiny
    assert write_sinks(log, "Give me the ball") == []
    paths = write_sinks(log, "Give me the ball", overlay=tmp_path / "o.mp4", video_path=video,
                        quiet=True)
    assert paths == [tmp_path / "o.mp4"] and paths[0].stat().st_size > 0
