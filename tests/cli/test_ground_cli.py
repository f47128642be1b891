"""`g2tr ground`: answers as JSON, and exit 2 with one clear line on bad input."""

import json
import subprocess
import sys
from pathlib import Path

import pytest

from experiments.cli import main

DATA = Path(__file__).resolve().parents[1] / "data"
VIDEO = '{"kind": "video", "fps": 10, "size": [640, 480], "n_frames": 100}'
DET = ('{{"kind": "detections", "source": "d", "frame": {f}, "boxes": {b}, "scores": {s}, '
       '"labels": {l}}}')


def run(capsys, *args):
    code = main(list(args))
    out, err = capsys.readouterr()
    return code, out, err


def test_ground_json_matches_the_contract(capsys):
    code, out, err = run(capsys, "ground", str(DATA / "visible_pick.jsonl"), "--instruction",
                         "Give me the cup I moved", "--json")
    assert code == 0, err
    d = json.loads(out)
    assert d["frame"] == 99
    assert [round(x) for x in d["box"]] == [270, 270, 330, 330]
    assert d["candidates"][0]["box"] == d["box"]
    ps = [c["p"] for c in d["candidates"]]
    assert ps == sorted(ps, reverse=True) and sum(ps) <= 1 + 1e-9
    assert d["event_seconds"] == pytest.approx(4.0, abs=0.5)


BAD = {
    "truncated": (VIDEO + "\n" + '{"kind": "detections", "source": "d", "fra',
                  r"bad\.jsonl:2: not valid JSON .*truncated"),
    "nan_box": (VIDEO + "\n" + DET.format(f=1, b="[[1, 2, NaN, 4]]", s="[0.5]", l='["cup"]'),
                r"bad\.jsonl:2: field 'boxes\[0\]': expected a finite number"),
    "inverted_box": (VIDEO + "\n" + DET.format(f=1, b="[[10, 2, 5, 4]]", s="[0.5]", l='["cup"]'),
                     r"bad\.jsonl:2: field 'boxes\[0\]': inverted or zero-area box"),
    "frame_past_end": (VIDEO + "\n" + DET.format(f=100, b="[[1, 2, 3, 4]]", s="[0.5]",
                                                l='["cup"]'),
                       r"bad\.jsonl:2: field 'frame': frame 100 is past the video"),
    "unknown_kind": (VIDEO + '\n{"kind": "gaze", "source": "x"}',
                     r"bad\.jsonl:2: field 'kind': unknown kind 'gaze'"),
    "no_video_line": (DET.format(f=1, b="[[1, 2, 3, 4]]", s="[0.5]", l='["cup"]'),
                      r"bad\.jsonl:1: field 'kind': the first line must be a 'video' line"),
    "chosen_out_of_range": (VIDEO + '\n{"kind": "choice", "source": "v", "frame": 3, '
                            '"question": "q", "options": [[1, 2, 3, 4]], "chosen": 3}',
                            r"bad\.jsonl:2: field 'chosen': index 3 out of range for 1 options"),
    "unequal_lists": (VIDEO + "\n" + DET.format(f=1, b="[[1, 2, 3, 4]]", s="[0.5, 0.6]",
                                               l='["cup"]'),
                      r"bad\.jsonl:2: field 'scores': expected 1 entries"),
    "binary_junk": (b"\x89PNG\r\n\x1a\n\x00\xff\xfe junk", r"bad\.jsonl:1: not UTF-8 text"),
    "empty": ("", r"bad\.jsonl: empty log"),
}


@pytest.mark.parametrize("case", sorted(BAD))
def test_bad_input_exits_2_with_one_line(tmp_path, capsys, case):
    content, pattern = BAD[case]
    p = tmp_path / "bad.jsonl"
    p.write_bytes(content if isinstance(content, bytes) else content.encode())
    code, out, err = run(capsys, "ground", str(p), "--instruction", "give me the cup", "--json")
    assert code == 2
    assert out == ""
    lines = err.strip().splitlines()
    assert len(lines) == 1, err
    assert "Traceback" not in err
    import re

    assert re.search(pattern, lines[0]), lines[0]


def test_missing_file_exits_2(tmp_path, capsys):
    code, _, err = run(capsys, "ground", str(tmp_path / "nope.jsonl"), "--instruction", "x")
    assert code == 2 and "nope.jsonl: cannot read" in err


def test_lenient_skips_and_counts(tmp_path, capsys):
    p = tmp_path / "mixed.jsonl"
    good = (DATA / "visible_pick.jsonl").read_text().splitlines()
    p.write_text("\n".join(good[:5] + ['{"kind": "gaze", "source": "x"}'] + good[5:]) + "\n")
    code, out, err = run(capsys, "ground", str(p), "--instruction", "Give me the cup I moved",
                         "--json", "--lenient")
    assert code == 0
    assert json.loads(out)["dropped_records"] == 1
    assert "mixed.jsonl:6: field 'kind': unknown kind" in err


def test_console_script_runs_as_a_module():
    r = subprocess.run([sys.executable, "-m", "experiments.cli", "ground",
                        str(DATA / "released.jsonl"), "--instruction", "give me the ball", "--json"],
                       capture_output=True, text=True, timeout=120)
    assert r.returncode == 0, r.stderr
    assert [round(x) for x in json.loads(r.stdout)["box"]] == [185, 285, 215, 315]
