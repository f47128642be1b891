"""Lenient mode end to end (issue 6, item 2): bad records are skipped, counted and reported at
the end, the rest used; the answer says how many records were dropped."""

from __future__ import annotations

import json
import re
import subprocess
import sys
from pathlib import Path

import pytest

from experiments.cli import MAX_SKIPPED_SHOWN, main

DATA = Path(__file__).resolve().parents[1] / "data"
ROOT = Path(__file__).resolve().parents[2]
INSTRUCTION = "Give me the cup I moved"

BAD_LINES = [
    '{"kind": "detections", "source": "detector", "fra',  # truncated
    '{"kind": "gaze", "source": "x"}',  # unknown kind
    '{"kind": "detections", "source": "x", "frame": 5, "boxes": [[1, 2, NaN, 4]], '
    '"scores": [0.5], "labels": ["cup"]}',  # NaN
    '{"kind": "detections", "source": "x", "frame": 500, "boxes": [], "scores": [], '
    '"labels": []}',  # past the video
    '{"kind": "choice", "source": "v", "frame": 3, "question": "q", "options": [[1, 2, 3, 4]], '
    '"chosen": 7}',  # chosen out of range
    '{"kind": "detections", "source": "x", "frame": 6, "boxes": [[9, 2, 3, 4]], '
    '"scores": [0.5], "labels": ["cup"]}',  # inverted box
]


def _mixed(tmp_path: Path, bad: list[bytes]) -> tuple[Path, list[int]]:
    """visible_pick with the bad lines spread through it (and a duplicated line at the end);
    returns the path and the line numbers of the bad lines."""
    good = (DATA / "visible_pick.jsonl").read_bytes().splitlines()
    out = [good[0]]
    where = []
    step = max(1, (len(good) - 1) // max(1, len(bad)))
    bi = 0
    for i, line in enumerate(good[1:], start=1):
        out.append(line)
        if i % step == 0 and bi < len(bad):
            out.append(bad[bi])
            where.append(len(out))
            bi += 1
    for b in bad[bi:]:
        out.append(b)
        where.append(len(out))
    p = tmp_path / "mixed.jsonl"
    p.write_bytes(b"\n".join(out) + b"\n")
    return p, where


def _bad_bytes() -> list[bytes]:
    good = (DATA / "visible_pick.jsonl").read_bytes().splitlines()
    return [b.encode() for b in BAD_LINES] + [b"\xff\xfe not utf-8", good[10]]  # + a duplicate


def test_strict_mode_stops_at_the_first_bad_line(tmp_path: Path,
                                                 capsys: pytest.CaptureFixture[str]) -> None:
    p, where = _mixed(tmp_path, _bad_bytes())
    assert main(["ground", str(p), "--instruction", INSTRUCTION, "--json"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and f"mixed.jsonl:{where[0]}:" in err[0]


def test_lenient_end_to_end_uses_the_rest_and_says_how_many_were_dropped(tmp_path: Path) -> None:
    bad = _bad_bytes()
    p, where = _mixed(tmp_path, bad)
    clean = subprocess.run([sys.executable, "-m", "experiments.cli", "ground",
                            str(DATA / "visible_pick.jsonl"), "--instruction", INSTRUCTION,
                            "--json"], cwd=ROOT, capture_output=True, text=True, timeout=120)
    r = subprocess.run([sys.executable, "-m", "experiments.cli", "ground", str(p),
                        "--instruction", INSTRUCTION, "--json", "--lenient"], cwd=ROOT,
                       capture_output=True, text=True, timeout=120)
    assert r.returncode == 0, r.stderr
    assert "Traceback" not in r.stderr
    got, ref = json.loads(r.stdout), json.loads(clean.stdout)
    assert got["dropped_records"] == len(bad) and ref["dropped_records"] == 0
    assert got["box"] == ref["box"] and got["p"] == pytest.approx(ref["p"], abs=1e-12)
    lines = r.stderr.strip().splitlines()
    skipped = [ln for ln in lines if ln.startswith("g2tr: skipped: ")]
    assert [int(re.search(r"mixed\.jsonl:(\d+):", ln).group(1)) for ln in skipped] == where
    assert "duplicate of line 11" in skipped[-1]
    n_good = len((DATA / "visible_pick.jsonl").read_text().splitlines()) - 1
    assert lines[-1] == (f"g2tr: lenient: dropped {len(bad)} of {len(bad) + n_good} records; "
                         f"the answer uses the rest")


def test_many_bad_lines_are_summarised(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    bad = [f'{{"kind": "gaze", "source": "x{i}"}}'.encode() for i in range(MAX_SKIPPED_SHOWN + 7)]
    p, _ = _mixed(tmp_path, bad)
    assert main(["ground", str(p), "--instruction", INSTRUCTION, "--json", "--lenient"]) == 0
    out, err = capsys.readouterr()
    assert json.loads(out)["dropped_records"] == len(bad)
    lines = err.strip().splitlines()
    assert sum(ln.startswith("g2tr: skipped:") for ln in lines) == MAX_SKIPPED_SHOWN
    assert lines[-1].startswith(f"g2tr: lenient: dropped {len(bad)} of ")
    assert "(7 more not shown)" in lines[-1]


def test_lenient_counts_for_the_baseline_methods_too(tmp_path: Path,
                                                     capsys: pytest.CaptureFixture[str]) -> None:
    p, _ = _mixed(tmp_path, [BAD_LINES[1].encode()])
    assert main(["ground", str(p), "--instruction", INSTRUCTION, "--json", "--lenient",
                 "--method", "g2tr"]) == 0
    assert json.loads(capsys.readouterr().out)["dropped_records"] == 1


def test_a_bad_video_line_is_fatal_even_when_lenient(tmp_path: Path,
                                                     capsys: pytest.CaptureFixture[str]) -> None:
    good = (DATA / "visible_pick.jsonl").read_text().splitlines()
    p = tmp_path / "novideo.jsonl"
    p.write_text("\n".join(['{"kind": "video", "fps": -1, "size": [640, 480], "n_frames": 100}',
                            *good[1:]]) + "\n")
    assert main(["ground", str(p), "--instruction", INSTRUCTION, "--lenient"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "novideo.jsonl:1: field 'fps'" in err[0]


def test_run_takes_lenient(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    import scenes

    assert main(["run", str(scenes.library_path("move")), "--query", "0", "--models", "oracle",
                 "--out", str(tmp_path / "s"), "--json", "--lenient"]) == 0
    assert json.loads(capsys.readouterr().out)["dropped_records"] == 0
