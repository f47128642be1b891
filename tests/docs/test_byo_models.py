"""docs/byo-models.md runs as written: its Python blocks and its shell lines, on a generated
video, with Ultralytics and SAM-2 replaced by stand-ins returning their result types (both need
a GPU and downloaded weights; ultralytics also needs a torchvision that does not install beside
this machine's torch). supervision, the adapters, ``g2tr ground`` and ``g2tr report`` are real.
"""

from __future__ import annotations

import json
import os
import re
import shlex
import subprocess
import sys
import types
from pathlib import Path

import numpy as np
import torch
from viz.conftest import N, frames, write_tiny

from g2tr_belief.geometry import iou_matrix

ROOT = Path(__file__).resolve().parents[2]
DOC = ROOT / "docs" / "byo-models.md"
NAMES = {0: "cup", 1: "ball"}
IDS = {"cup": 1, "ball": 2}


def blocks(lang: str) -> list[str]:
    return re.findall(rf"```{lang}\n(.*?)```", DOC.read_text(encoding="utf-8"), re.S)


class _Boxes:
    def __init__(self, objs: list[tuple[str, list[float]]]) -> None:
        self.xyxy = torch.tensor([b for _, b in objs], dtype=torch.float32).reshape(-1, 4)
        self.conf = torch.full((len(objs),), 0.9)
        self.cls = torch.tensor([float(k) for k, v in NAMES.items() for n, _ in objs if v == n])
        self.id = torch.tensor([float(IDS[n]) for n, _ in objs])


class _Results:
    def __init__(self, objs: list[tuple[str, list[float]]]) -> None:
        self.boxes, self.names = _Boxes(objs), dict(NAMES)


class _YOLO:
    """Ultralytics' ``YOLO`` stand-in: ``track`` returns ``[Results]`` of the story's boxes."""

    def __init__(self, weights: str) -> None:
        self.f = 0

    def track(self, frame: np.ndarray, persist: bool = False, verbose: bool = True) -> list[_Results]:
        assert frame.ndim == 3 and persist
        r = [_Results(frames()[self.f])]
        self.f += 1
        return r


class _Predictor:
    """SAM-2's video predictor stand-in: follows the story object under the prompt box."""

    def init_state(self, video_path: str) -> dict[str, object]:
        assert Path(video_path).is_file()
        return {}

    def add_new_points_or_box(self, state: dict[str, object], frame_idx: int, obj_id: int,
                              box: np.ndarray) -> tuple[int, list[int], torch.Tensor]:
        objs = frames()[frame_idx]
        k = int(np.argmax(iou_matrix(np.asarray(box)[None], [b for _, b in objs])[0]))
        state["name"], state["id"] = objs[k][0], obj_id
        return frame_idx, [obj_id], self._logits(frame_idx, state)

    def _logits(self, f: int, state: dict[str, object]) -> torch.Tensor:
        out = torch.full((1, 1, 240, 320), -10.0)
        for name, b in frames()[f]:
            if name == state["name"]:
                x1, y1, x2, y2 = (int(round(v)) for v in b)
                out[0, 0, y1:y2, x1:x2] = 10.0
        return out

    def propagate_in_video(self, state: dict[str, object]):  # type: ignore[no-untyped-def]
        for f in range(N):
            yield f, [state["id"]], self._logits(f, state)


def _g2tr() -> list[str]:
    exe = Path(sys.executable).with_name("g2tr")
    if exe.is_file():
        return [str(exe)]
    code = ("import sys; from importlib.metadata import entry_points; "
            "(ep,) = entry_points(group='console_scripts', name='g2tr'); sys.argv[0] = 'g2tr'; "
            "sys.exit(ep.load()())")
    return [sys.executable, "-c", code]


def test_the_page_runs_as_written(tmp_path, monkeypatch) -> None:  # type: ignore[no-untyped-def]
    write_tiny(tmp_path)  # video.mp4 of the tiny cover-then-move story (its log is not used)
    (tmp_path / "observations.jsonl").unlink()
    ul = types.ModuleType("ultralytics")
    ul.YOLO = _YOLO  # type: ignore[attr-defined]
    sam2 = types.ModuleType("sam2")
    build = types.ModuleType("sam2.build_sam")
    build.build_sam2_video_predictor = lambda cfg, ckpt: _Predictor()  # type: ignore[attr-defined]
    for name, mod in (("ultralytics", ul), ("sam2", sam2), ("sam2.build_sam", build)):
        monkeypatch.setitem(sys.modules, name, mod)
    monkeypatch.chdir(tmp_path)
    record, make_run = blocks("python")
    assert record.startswith("# record.py") and make_run.startswith("# make_run.py")
    exec(compile(record, "record.py", "exec"), {"__name__": "__main__"})
    (tmp_path / "make_run.py").write_text(make_run, encoding="utf-8")

    from g2tr_belief import read_log

    log = read_log(tmp_path / "observations.jsonl")
    kinds = [r.kind for r in log.records]
    assert kinds.count("detections") == N and kinds.count("track") == 1
    assert log.video.n_frames == N and log.video.size == (320, 240)
    track = log.of_kind(type(next(r for r in log.records if r.kind == "track")))[0]
    assert track.source == "sam2" and track.visible.all()  # SAM-2 followed the cup
    np.testing.assert_array_equal(track.boxes[0], [215, 35, 265, 85])  # the cup at frame 0

    env = {**os.environ, "HF_HUB_OFFLINE": "1",
           "PYTHONPATH": os.pathsep.join([str(ROOT), os.environ.get("PYTHONPATH", "")])}
    (sh,) = blocks("sh")
    for line in sh.strip().splitlines():
        words = shlex.split(line)
        out = None
        if ">" in words:
            out = tmp_path / words[words.index(">") + 1]
            words = words[:words.index(">")]
        cmd = _g2tr() + words[1:] if words[0] == "g2tr" else [sys.executable, *words[1:]]
        r = subprocess.run(cmd, capture_output=True, text=True, timeout=300, env=env,
                           cwd=tmp_path, check=False)
        assert r.returncode == 0, (line, r.stderr[-1500:])
        # only our own lines on the terminal ("g2tr: wrote overlay.mp4")
        assert all(ln.startswith("g2tr: ") for ln in r.stderr.splitlines()), (line, r.stderr)
        if out is not None:
            out.write_text(r.stdout, encoding="utf-8")
    ans = json.loads((tmp_path / "answer.json").read_text())
    # the ball, last seen at frame 14, went under the cup, which ended centred at (240, 170)
    assert ans["frame"] == N - 1
    np.testing.assert_allclose(ans["box"], [215, 145, 265, 195], atol=2.0)
    assert ans["p"] > 0.5
    assert ans["candidates"][0]["carrier"] != ans["candidates"][0]["id"]  # held by the cup
    assert (tmp_path / "overlay.mp4").stat().st_size > 0
    page = (tmp_path / "run" / "report.html").read_text()
    assert "<source src='overlay.mp4' type='video/mp4'>" in page
    assert (tmp_path / "run" / "overlay.mp4").is_file()
