"""Nothing lost (issue 6, item 5): atomic checkpoints, and a run killed mid-way that resumes from
its last checkpoint and ends with the same answer."""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

from g2tr_belief import Belief, CheckpointError, read_log
from g2tr_belief.observations import Detections

DATA = Path(__file__).resolve().parents[1] / "data"
ROOT = Path(__file__).resolve().parents[2]


def _belief_at(stop: int) -> Belief:
    log = read_log(DATA / "cover_then_move.jsonl")
    b = Belief(log.video)
    b.feed(r for r in log.records if not isinstance(r, Detections) or r.frame <= stop)
    b.advance(stop)
    return b


def test_a_save_that_fails_mid_way_leaves_the_old_checkpoint(tmp_path: Path,
                                                              monkeypatch: pytest.MonkeyPatch
                                                              ) -> None:
    path = tmp_path / "belief.json"
    _belief_at(20).save(path)
    before = path.read_bytes()

    def boom(*_a: object, **_k: object) -> None:
        raise OSError(28, "No space left on device")

    monkeypatch.setattr(os, "replace", boom)
    with pytest.raises(OSError, match="No space left"):
        _belief_at(40).save(path)
    monkeypatch.undo()
    assert path.read_bytes() == before
    assert [p.name for p in tmp_path.iterdir()] == ["belief.json"]  # no temporary file left
    assert Belief.load(path).cursor == 20


def test_checkpoints_are_plain_json_and_damage_is_named(tmp_path: Path) -> None:
    path = tmp_path / "belief.json"
    _belief_at(30).save(path)
    d = json.loads(path.read_text())
    assert d["format"] == "g2tr-belief-checkpoint/1" and d["cursor"] == 30
    cut = tmp_path / "cut.json"
    cut.write_text(path.read_text()[: len(path.read_text()) // 2])
    with pytest.raises(CheckpointError, match=r"cut\.json: cannot read checkpoint"):
        Belief.load(cut)
    newer = tmp_path / "newer.json"
    newer.write_text(json.dumps({**d, "format": "g2tr-belief-checkpoint/2"}))
    with pytest.raises(CheckpointError, match=r"newer\.json: field 'format': version 2 is newer"):
        Belief.load(newer)
    missing = tmp_path / "missing.json"
    missing.write_text(json.dumps({k: v for k, v in d.items() if k != "tracker"}))
    with pytest.raises(CheckpointError, match=r"missing\.json: field 'tracker': missing"):
        Belief.load(missing)
    wrong = tmp_path / "wrong.json"
    wrong.write_text(json.dumps({**d, "video": {"kind": "class", "source": "x", "question": "q",
                                                "label": "l"}}))
    with pytest.raises(CheckpointError, match=r"wrong\.json: field 'video': expected"):
        Belief.load(wrong)


def _stream(log: Path, ckpt: Path, delay: float) -> subprocess.Popen[str]:
    return subprocess.Popen(
        [sys.executable, "-m", "experiments.batch", "stream", str(log), "--instruction",
         "Give me the ball", "--checkpoint", str(ckpt), "--every", "10", "--delay", str(delay)],
        cwd=ROOT, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)


def test_a_run_killed_mid_way_resumes_and_ends_with_the_same_answer(tmp_path: Path) -> None:
    log = DATA / "cover_then_move.jsonl"  # 90 frames
    ref = Belief.from_log(read_log(log)).posterior("Give me the ball").to_dict()
    ckpt = tmp_path / "run.json"
    proc = _stream(log, ckpt, delay=0.05)
    assert proc.stderr is not None
    seen: list[int] = []
    deadline = time.monotonic() + 60
    while time.monotonic() < deadline:
        line = proc.stderr.readline()
        if line.startswith("checkpoint at frame "):
            seen.append(int(line.split()[-1]))
            if seen[-1] >= 39:
                break
    proc.send_signal(signal.SIGKILL)  # no chance to clean up
    proc.wait(timeout=30)
    proc.stdout.close()  # type: ignore[union-attr]
    proc.stderr.close()
    assert proc.returncode == -signal.SIGKILL
    assert seen and seen[-1] >= 39
    stepped = json.loads(ckpt.read_text())["cursor"]
    assert 39 <= stepped < 89  # killed mid-way, the checkpoint is whole

    resumed = _stream(log, ckpt, delay=0.0)
    out, err = resumed.communicate(timeout=120)
    assert resumed.returncode == 0, err
    d = json.loads(out)
    assert d["resumed_from"] == stepped
    assert d["frame"] == ref["frame"] == 89
    np.testing.assert_allclose(d["box"], ref["box"], atol=1e-9)
    assert d["p"] == pytest.approx(ref["p"], abs=1e-9)
    assert [c["p"] for c in d["candidates"]] == pytest.approx([c["p"] for c in ref["candidates"]],
                                                              abs=1e-9)
    assert not list(tmp_path.glob("*.tmp"))
