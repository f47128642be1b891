"""experiments.batch: a batch interrupted and restarted skips the jobs already done."""

from __future__ import annotations

import json
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

from experiments.batch import (
    BatchError,
    Job,
    atomic_write_text,
    ground_job,
    job_dir,
    load_jobs,
    read_results,
    run_batch,
)

DATA = Path(__file__).resolve().parents[1] / "data"
ROOT = Path(__file__).resolve().parents[2]
STORIES = {"visible_pick": "Give me the cup I moved", "cover_then_move": "Give me the ball",
           "released": "give me the ball", "taken_out": "give me the ball",
           "nested_move": "give me the ball", "wipe_wrong_time": "the cloth I wiped the table with"}


def test_resume_skips_done_jobs_and_reruns_changed_and_failed(tmp_path: Path) -> None:
    res = tmp_path / "results.json"
    calls: list[int] = []
    timing_out = {3}

    def fn(p):  # type: ignore[no-untyped-def]
        calls.append(p["x"])
        if p["x"] in timing_out:
            raise RuntimeError("model timed out\nafter 30 s")
        return {"y": p["x"] ** 2}

    jobs = [Job(f"j{i}", {"x": i}) for i in range(5)]
    first = run_batch(jobs, fn, res)
    assert calls == [0, 1, 2, 3, 4]
    assert first["j3"].status == "error" and first["j3"].error == \
        "RuntimeError: model timed out after 30 s"
    assert [first[f"j{i}"].result for i in (0, 1, 2, 4)] == [{"y": 0}, {"y": 1}, {"y": 4},
                                                             {"y": 16}]
    calls.clear()
    timing_out.clear()  # the model answers this time
    jobs[1] = Job("j1", {"x": 10})  # changed parameters: a different job
    again = run_batch(jobs, fn, res)
    assert calls == [1 * 10, 3]  # the changed one and the failed one, nothing else
    assert again["j1"].result == {"y": 100} and again["j3"].result == {"y": 9}
    assert read_results(res) == again
    calls.clear()
    run_batch(jobs, fn, res)
    assert calls == []


def test_results_are_written_atomically_after_every_job(tmp_path: Path) -> None:
    res = tmp_path / "results.json"
    sizes: list[int] = []

    def fn(p):  # type: ignore[no-untyped-def]
        if res.exists():
            sizes.append(len(read_results(res)))  # always a whole file
        return p

    run_batch([Job(f"j{i}", {"i": i}) for i in range(4)], fn, res)
    assert sizes == [1, 2, 3]
    assert [p.name for p in tmp_path.iterdir()] == ["results.json"]


def test_a_result_that_is_not_json_is_a_failed_job(tmp_path: Path) -> None:
    recs = run_batch([Job("nan", {})], lambda p: {"p": float("nan")}, tmp_path / "r.json")
    assert recs["nan"].status == "error" and "Out of range float" in recs["nan"].error


def test_atomic_write_leaves_the_old_file_on_failure(tmp_path: Path,
                                                     monkeypatch: pytest.MonkeyPatch) -> None:
    p = tmp_path / "f.json"
    atomic_write_text(p, "old")
    import os

    monkeypatch.setattr(os, "replace", lambda *a: (_ for _ in ()).throw(OSError("disk full")))
    with pytest.raises(OSError):
        atomic_write_text(p, "new")
    monkeypatch.undo()
    assert p.read_text() == "old" and len(list(tmp_path.iterdir())) == 1


@pytest.mark.parametrize("bad", ["../escape", "a/b", "..", ".hidden", "-x", "", "a" * 201,
                                 "C:\\x", "x\n"])
def test_job_ids_cannot_leave_the_folder(tmp_path: Path, bad: str) -> None:
    with pytest.raises(BatchError, match="job id"):
        job_dir(tmp_path, bad)
    with pytest.raises(BatchError):
        Job(bad)


def test_job_dir_is_inside_the_root(tmp_path: Path) -> None:
    assert job_dir(tmp_path, "scene_01.seed-3") == (tmp_path / "scene_01.seed-3").resolve()


def test_jobs_file_validation(tmp_path: Path) -> None:
    p = tmp_path / "jobs.jsonl"
    p.write_text('{"id": "a", "params": {"x": 1}}\n{"id": "a", "params": {}}\n')
    with pytest.raises(BatchError, match=r"jobs\.jsonl:2: field 'id': duplicate job id 'a'"):
        load_jobs(p)
    p.write_text('{"id": "a", "params": {"x": NaN}}\n')
    with pytest.raises(BatchError, match=r"jobs\.jsonl:1: field 'params'"):
        load_jobs(p)
    p.write_text('{"id": "../a"}\n')
    with pytest.raises(BatchError, match=r"jobs\.jsonl:1: job id '\.\./a'"):
        load_jobs(p)
    p.write_text("")
    with pytest.raises(BatchError, match="empty jobs file"):
        load_jobs(p)
    r = tmp_path / "r.json"
    r.write_text('{"format": "other"}')
    with pytest.raises(BatchError, match=r"r\.json: field 'format'"):
        read_results(r)


def test_ground_job_answers_like_the_cli() -> None:
    out = ground_job({"log": str(DATA / "visible_pick.jsonl"),
                      "instruction": "Give me the cup I moved"})
    assert [round(x) for x in out["box"]] == [270, 270, 330, 330]
    assert out["dropped_records"] == 0
    with pytest.raises(BatchError, match="params.log"):
        ground_job({"instruction": "x"})


def test_an_interrupted_batch_process_resumes_where_it_stopped(tmp_path: Path) -> None:
    """Kill the batch process after two jobs; the restart runs only the other four and the
    results equal an uninterrupted run's."""
    jobs = tmp_path / "jobs.jsonl"
    jobs.write_text("".join(json.dumps({"id": name, "params": {
        "log": str(DATA / f"{name}.jsonl"), "instruction": text}}) + "\n"
        for name, text in STORIES.items()))
    res = tmp_path / "results.json"
    cmd = [sys.executable, "-m", "experiments.batch", "run", str(jobs), str(res)]
    proc = subprocess.Popen(cmd, cwd=ROOT, stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                            text=True)
    assert proc.stderr is not None
    done: list[str] = []
    deadline = time.monotonic() + 120
    while time.monotonic() < deadline and len(done) < 2:
        line = proc.stderr.readline()
        if line.startswith("ok "):
            done.append(line.split()[1])
    proc.send_signal(signal.SIGKILL)
    proc.wait(timeout=30)
    proc.stdout.close()  # type: ignore[union-attr]
    proc.stderr.close()
    assert len(done) == 2
    kept = read_results(res)
    assert list(kept)[:2] == done and 2 <= len(kept) < len(STORIES)

    again = subprocess.run(cmd, cwd=ROOT, capture_output=True, text=True, timeout=300)
    assert again.returncode == 0, again.stderr
    skipped = [ln.split()[1] for ln in again.stderr.splitlines() if ln.startswith("skip ")]
    ran = [ln.split()[1] for ln in again.stderr.splitlines() if ln.startswith("ok ")]
    assert skipped == list(kept) and sorted(skipped + ran) == sorted(STORIES)
    assert json.loads(again.stdout) == {"jobs": len(STORIES), "errors": 0}
    final = read_results(res)
    for name in STORIES:  # the same answers as one uninterrupted run
        ref = ground_job({"log": str(DATA / f"{name}.jsonl"), "instruction": STORIES[name]})
        assert final[name].result == json.loads(json.dumps(ref)), name
