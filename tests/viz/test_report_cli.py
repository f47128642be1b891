"""Run folders: validation, the run report, the experiment index, ``report_main``."""

from __future__ import annotations

import json
import re
import shutil
from pathlib import Path

import pytest

from experiments.report_cli import (
    RunError,
    build_index,
    build_run_report,
    find_runs,
    load_run,
    report_main,
    save_run,
)
from g2tr_belief import Belief

Q = "Give me the ball"


def make_run(d: Path, tiny, correct: bool | None, video: bool = False) -> Path:  # type: ignore[no-untyped-def]
    log, log_path, video_path = tiny
    d.mkdir(parents=True, exist_ok=True)
    shutil.copy(log_path, d / "observations.jsonl")
    if video:
        shutil.copy(video_path, d / "video.mp4")
    b = Belief.from_log(log)
    truth = None if correct is None else {"object": "ball", "iou": 0.9 if correct else 0.1,
                                          "correct": correct, "tags": ["SH", "PO"]}
    save_run(d, {"name": d.name, "video": "video.mp4" if video else None, "models": "test",
                 "method": "belief",
                 "queries": [{"index": 0, "instruction": Q, "log": "observations.jsonl",
                              "answer": b.posterior(Q).to_dict(), "explain": b.explain(Q),
                              "truth": truth}]})
    return d


def test_load_run_names_file_path_and_field(tmp_path) -> None:  # type: ignore[no-untyped-def]
    with pytest.raises(RunError, match="run.json: cannot read"):
        load_run(tmp_path)
    (tmp_path / "run.json").write_text("{\"format\": \"g2tr-run/1\", \"name\": \"x\", "
                                       "\"queries\": [{\"instruction\": \"q\"}]}")
    with pytest.raises(RunError, match=r"run.json: \$\.queries\[0\]: field 'log' is missing"):
        load_run(tmp_path)
    (tmp_path / "run.json").write_text("{\"format\": \"other\"}")
    with pytest.raises(RunError, match="field 'format'"):
        load_run(tmp_path)
    (tmp_path / "run.json").write_text("[1")
    with pytest.raises(RunError, match="not valid JSON"):
        load_run(tmp_path)


def test_run_report_without_video(tiny, tmp_path) -> None:  # type: ignore[no-untyped-def]
    d = make_run(tmp_path / "r1", tiny, correct=True)
    page = build_run_report(d, overlay=True, quiet=True).read_text()
    assert (d / "overlay.mp4").stat().st_size > 0 and not (d / "overlay.webm").exists()
    # final frame, event time, identity, containment at the last frame (no event: one graph)
    assert len(re.findall(r"<img class='plot'", page)) == 4
    assert "<source src='overlay.mp4' type='video/mp4'>" in page
    assert "Scored: right: IoU 0.90" in page
    assert "Containment: t0 unseen since frame 14" in page


def test_index_over_runs_links_failures(tiny, tmp_path) -> None:  # type: ignore[no-untyped-def]
    make_run(tmp_path / "exp" / "ok", tiny, correct=True)
    make_run(tmp_path / "exp" / "bad", tiny, correct=False)
    assert [p.name for p in find_runs(tmp_path / "exp")] == ["bad", "ok"]
    page = build_index(tmp_path / "exp", overlays="failures", quiet=True).read_text()
    assert "2 runs, 2 scored, 1 failures." in page and "accuracy" in page and "50.0% (1/2)" in page
    assert "href='bad/report.html'" in page
    assert (tmp_path / "exp" / "bad" / "overlay.mp4").is_file()  # failures get a video
    assert not (tmp_path / "exp" / "ok" / "overlay.mp4").exists()
    ok_page = (tmp_path / "exp" / "ok" / "report.html").read_text()
    assert "href='../index.html'" in ok_page and "<video" not in ok_page
    with pytest.raises(ValueError, match="overlays"):
        build_index(tmp_path / "exp", overlays="some")


def test_report_main(tiny, tmp_path, capsys) -> None:  # type: ignore[no-untyped-def]
    d = make_run(tmp_path / "one", tiny, correct=None)
    assert report_main(d, quiet=True) == 0
    assert capsys.readouterr().out.strip() == str(d / "report.html")
    with pytest.raises(RunError, match="no such folder"):
        report_main(tmp_path / "nothing")
    (tmp_path / "empty").mkdir()
    with pytest.raises(RunError, match="no run folder"):
        report_main(tmp_path / "empty")
    data = json.loads((d / "run.json").read_text())
    assert data["format"] == "g2tr-run/1"
