"""Batch runs that lose nothing: jobs with a results file that an interrupted run resumes.

A *job* is an id and a JSON object of parameters; a *job function* maps the parameters to a JSON
object (its result). :func:`run_batch` runs the jobs in order and, after each one, rewrites the
results file atomically (a temporary file beside it, flushed to disk, renamed over it), so a run
killed at any moment leaves the results of every job that had finished. Started again with the
same results file, it skips the jobs already done (same id, same parameters) and runs the rest;
a job whose parameters changed since is run again, and so by default is one that failed.

The results file (``g2tr-batch-results/1``)::

    {"format": "g2tr-batch-results/1",
     "jobs": [{"id": "visible_pick", "params_sha256": "...", "status": "ok",
               "result": {...}, "seconds": 0.41}, ...]}

in the order the jobs finished; a failed job has ``"status": "error"`` and ``"error"`` (one line).

:func:`stream_log` is the same guarantee for one long belief run: it feeds an observation log
frame by frame, writes a :class:`~g2tr_belief.Belief` checkpoint every ``every`` frames, and
when started again with the same checkpoint path resumes from the last checkpoint and ends with
the answer an uninterrupted run gives.

Usage::

    python -m experiments.batch run JOBS.jsonl RESULTS.json [--fn experiments.batch:ground_job]
    python -m experiments.batch stream LOG.jsonl --instruction TEXT --checkpoint CKPT.json

``JOBS.jsonl`` holds one ``{"id": ..., "params": {...}}`` per line. Job ids are names, not paths:
letters, digits, ``._-``, so :func:`job_dir` keeps every job's files inside the folder asked for.
"""

from __future__ import annotations

import argparse
import hashlib
import importlib
import json
import os
import re
import sys
import time
from collections.abc import Callable, Iterable, Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from g2tr_belief.atomic import atomic_write_text
from g2tr_belief.versioned import load_versioned

__all__ = ["BatchError", "Job", "JobRecord", "load_jobs", "read_results", "run_batch",
           "job_dir", "atomic_write_text", "ground_job", "stream_log", "main", "RESULTS_FORMAT"]

RESULTS_FAMILY, RESULTS_VERSION = "g2tr-batch-results", 1
RESULTS_FORMAT = f"{RESULTS_FAMILY}/{RESULTS_VERSION}"
_ID = re.compile(r"[A-Za-z0-9][A-Za-z0-9._-]{0,199}")


class BatchError(ValueError):
    """A bad jobs file, results file or job id: the file, the line or field, and why."""


def _results_error(reason: str, file: str | None, path: str | None) -> BatchError:
    return BatchError(f"{file}: {f'field {path!r}: ' if path else ''}{reason}")


@dataclass(frozen=True, slots=True)
class Job:
    """One job: a safe ``id`` and its JSON ``params``."""

    id: str
    params: Mapping[str, Any] = field(default_factory=dict)

    def __post_init__(self) -> None:
        if not isinstance(self.id, str) or not _ID.fullmatch(self.id) or ".." in self.id:
            raise BatchError(f"job id {self.id!r}: expected 1-200 letters, digits or ._- "
                             f"(not starting with . or -, no '..')")
        if not isinstance(self.params, Mapping):
            raise BatchError(f"job {self.id!r}: field 'params': expected a JSON object")

    @property
    def params_sha256(self) -> str:
        """Digest of the canonical JSON of ``params``: a changed job is a different job."""
        text = json.dumps(self.params, sort_keys=True, allow_nan=False)
        return hashlib.sha256(text.encode("utf-8")).hexdigest()


@dataclass(frozen=True, slots=True)
class JobRecord:
    """What the results file says of one finished job."""

    id: str
    params_sha256: str
    status: str  # "ok" or "error"
    result: Any = None
    error: str | None = None
    seconds: float = 0.0

    def to_dict(self) -> dict[str, Any]:
        d: dict[str, Any] = {"id": self.id, "params_sha256": self.params_sha256,
                             "status": self.status, "seconds": round(self.seconds, 6)}
        if self.status == "ok":
            d["result"] = self.result
        else:
            d["error"] = self.error
        return d


def job_dir(root: str | os.PathLike[str], job_id: str) -> Path:
    """The folder for one job's files, ``root/job_id``, refused if it would leave ``root``."""
    Job(job_id)  # validates the id
    base = Path(root).resolve()
    d = (base / job_id).resolve()
    if d.parent != base:
        raise BatchError(f"job id {job_id!r}: its folder {d} is not inside {base}")
    return d


def load_jobs(path: str | os.PathLike[str]) -> list[Job]:
    """Read a jobs file: one ``{"id": ..., "params": {...}}`` per line, ids unique."""
    p = Path(path)
    try:
        lines = p.read_bytes().splitlines()
    except OSError as e:
        raise BatchError(f"{p}: cannot read: {e.strerror}") from None
    jobs: list[Job] = []
    seen: dict[str, int] = {}
    for n, raw in enumerate(lines, start=1):
        try:
            text = raw.decode("utf-8")
        except UnicodeDecodeError as e:
            raise BatchError(f"{p}:{n}: not UTF-8 text (byte {e.start})") from None
        if not text.strip():
            continue
        try:
            d = json.loads(text)
        except (ValueError, RecursionError) as e:
            raise BatchError(f"{p}:{n}: not valid JSON ({e})") from None
        if not isinstance(d, dict) or "id" not in d:
            raise BatchError(f"{p}:{n}: field 'id': expected an object with an 'id'")
        try:
            job = Job(d["id"], d.get("params", {}))
            _ = job.params_sha256  # NaN/Infinity in params are refused here
        except BatchError as e:
            raise BatchError(f"{p}:{n}: {e}") from None
        except ValueError as e:
            raise BatchError(f"{p}:{n}: field 'params': {e}") from None
        if job.id in seen:
            raise BatchError(f"{p}:{n}: field 'id': duplicate job id {job.id!r} (first at line "
                             f"{seen[job.id]})")
        seen[job.id] = n
        jobs.append(job)
    if not jobs:
        raise BatchError(f"{p}: empty jobs file")
    return jobs


def read_results(path: str | os.PathLike[str]) -> dict[str, JobRecord]:
    """The finished jobs of a results file by id (empty when the file does not exist yet)."""
    p = Path(path)
    if not p.exists():
        return {}
    d = load_versioned(p, RESULTS_FAMILY, RESULTS_VERSION, error=_results_error).data
    out: dict[str, JobRecord] = {}
    for i, j in enumerate(d.get("jobs", [])):
        try:
            out[j["id"]] = JobRecord(id=j["id"], params_sha256=j["params_sha256"],
                                     status=j["status"], result=j.get("result"),
                                     error=j.get("error"), seconds=float(j.get("seconds", 0.0)))
        except (KeyError, TypeError, ValueError) as e:
            raise BatchError(f"{p}: jobs[{i}]: bad record ({e})") from None
    return out


def _write_results(path: Path, records: Mapping[str, JobRecord]) -> None:
    doc = {"format": RESULTS_FORMAT, "jobs": [r.to_dict() for r in records.values()]}
    atomic_write_text(path, json.dumps(doc, indent=1, allow_nan=False) + "\n")


def run_batch(jobs: Sequence[Job], fn: Callable[[Mapping[str, Any]], Any],
              results_path: str | os.PathLike[str], *, retry_errors: bool = True,
              log: Callable[[str], None] | None = None) -> dict[str, JobRecord]:
    """Run ``fn(job.params)`` for every job not already done in ``results_path``.

    Parameters
    ----------
    jobs : the jobs, ids unique.
    fn : the job function; its result must be JSON (finite numbers).
    results_path : the results file, created or resumed.
    retry_errors : run again the jobs recorded as failed.
    log : called with one line per job (skipped, done, failed).

    Returns
    -------
    dict : every job's record by id (the earlier run's and this run's).

    A job that raises ``Exception`` is recorded as failed (its message, one line) and the batch
    goes on; ``KeyboardInterrupt`` and signals stop it with every finished job already saved.
    """
    ids = [j.id for j in jobs]
    if len(set(ids)) != len(ids):
        dup = next(i for i in ids if ids.count(i) > 1)
        raise BatchError(f"duplicate job id {dup!r}")
    path = Path(results_path)
    records = read_results(path)
    say = log or (lambda _m: None)
    for job in jobs:
        sha = job.params_sha256
        prev = records.get(job.id)
        if prev is not None and prev.params_sha256 == sha and (
                prev.status == "ok" or not retry_errors):
            say(f"skip {job.id} (done: {prev.status})")
            continue
        t0 = time.perf_counter()
        try:
            result = fn(job.params)
            json.dumps(result, allow_nan=False)  # refuse what the results file cannot hold
            rec = JobRecord(job.id, sha, "ok", result=result,
                            seconds=round(time.perf_counter() - t0, 6))
        except Exception as e:  # noqa: BLE001 - a failed job is recorded, the batch goes on
            msg = f"{type(e).__name__}: {e}".replace("\n", " ")
            rec = JobRecord(job.id, sha, "error", error=msg,
                            seconds=round(time.perf_counter() - t0, 6))
        records.pop(job.id, None)
        records[job.id] = rec
        _write_results(path, records)
        say(f"{rec.status} {job.id} ({rec.seconds:.2f} s)")
    return records


# --------------------------------------------------------------------------------------------
# Job functions
# --------------------------------------------------------------------------------------------

def ground_job(params: Mapping[str, Any]) -> dict[str, Any]:
    """Ground one instruction on one observation log: ``{"log": PATH, "instruction": TEXT,
    "method": "belief", "lenient": false}`` -> the ``g2tr ground --json`` object."""
    from g2tr_belief.observations import read_log
    from g2tr_belief.query import parse_instruction

    from .registry import get_method

    for key in ("log", "instruction"):
        if not isinstance(params.get(key), str):
            raise BatchError(f"field 'params.{key}': expected a string")
    log = read_log(params["log"], lenient=bool(params.get("lenient", False)))
    out = get_method(str(params.get("method", "belief")))(log, parse_instruction(
        params["instruction"]), video_path=params.get("video"))
    out.setdefault("dropped_records", len(log.dropped))
    return dict(out)


def _function(spec: str) -> Callable[[Mapping[str, Any]], Any]:
    """``experiments.MODULE:FUNCTION`` -> the function (only this package's modules)."""
    mod, _, name = spec.partition(":")
    if not re.fullmatch(r"experiments(\.[A-Za-z_][A-Za-z0-9_]*)+", mod) or \
            not re.fullmatch(r"[A-Za-z_][A-Za-z0-9_]*", name):
        raise BatchError(f"--fn {spec!r}: expected experiments.MODULE:FUNCTION")
    try:
        f = getattr(importlib.import_module(mod), name)
    except (ImportError, AttributeError) as e:
        raise BatchError(f"--fn {spec!r}: {e}") from None
    if not callable(f):
        raise BatchError(f"--fn {spec!r}: not a function")
    return f  # type: ignore[no-any-return]


# --------------------------------------------------------------------------------------------
# One long run with checkpoints
# --------------------------------------------------------------------------------------------

def stream_log(log_path: str | os.PathLike[str], instruction: str,
               checkpoint: str | os.PathLike[str], *, every: int = 10, delay_s: float = 0.0,
               on_checkpoint: Callable[[int], None] | None = None) -> dict[str, Any]:
    """Feed a log to a belief frame by frame with checkpoints, resuming from ``checkpoint``.

    Parameters
    ----------
    log_path : the observation log.
    instruction : the instruction answered at the end.
    checkpoint : the checkpoint file; when it exists the run resumes from it.
    every : frames between checkpoints (>= 1).
    delay_s : sleep after each frame (s), to stand for a live source in tests.
    on_checkpoint : called with the last frame stepped after each checkpoint.

    Returns
    -------
    dict : the answer (``Posterior.to_dict()``) plus ``resumed_from`` (the frame the run started
    after, -1 for a fresh run) and ``dropped_records``.

    The frame-free records and the framed evidence (event times, classes, parses, choices,
    occluders, tracker runs) are fed first and are in the first checkpoint; detections follow in
    frame order. A resumed run feeds only the detections after the checkpoint's frame.
    """
    from g2tr_belief import Belief
    from g2tr_belief.observations import Detections, read_log

    if every < 1:
        raise BatchError(f"field 'every': expected a whole number >= 1, got {every}")
    log = read_log(log_path)
    ckpt = Path(checkpoint)
    if ckpt.exists():
        b = Belief.load(ckpt)
        if b.video != log.video:
            raise BatchError(f"{ckpt}: the checkpoint is of another video than {log_path}")
        resumed = b.cursor  # the frame the checkpoint was stepped to
    else:
        b = Belief(log.video)
        b.feed(r for r in log.records if not isinstance(r, Detections))
        b.save(ckpt)
        resumed = -1
    by_frame: dict[int, list[Any]] = {}
    for r in log.records:
        if isinstance(r, Detections) and r.frame > resumed:
            by_frame.setdefault(r.frame, []).append(r)
    since = 0
    for f in sorted(by_frame):
        b.feed(by_frame[f])
        b.advance(f)
        since += 1
        if delay_s:
            time.sleep(delay_s)
        if since >= every:
            b.save(ckpt)
            since = 0
            if on_checkpoint is not None:
                on_checkpoint(f)
    b.save(ckpt)
    out = b.posterior(instruction).to_dict()
    out["resumed_from"] = resumed
    out["dropped_records"] = len(log.dropped)
    return out


# --------------------------------------------------------------------------------------------
# Command line
# --------------------------------------------------------------------------------------------

def main(argv: Iterable[str] | None = None) -> int:
    ap = argparse.ArgumentParser(prog="python -m experiments.batch", description=__doc__.splitlines()[0])
    sub = ap.add_subparsers(dest="command", required=True)
    r = sub.add_parser("run", help="run (or resume) a batch of jobs")
    r.add_argument("jobs")
    r.add_argument("results")
    r.add_argument("--fn", default="experiments.batch:ground_job")
    r.add_argument("--no-retry", action="store_true", help="keep failed jobs failed")
    s = sub.add_parser("stream", help="one log, frame by frame, with checkpoints (resumes)")
    s.add_argument("log")
    s.add_argument("--instruction", required=True)
    s.add_argument("--checkpoint", required=True)
    s.add_argument("--every", type=int, default=10)
    s.add_argument("--delay", type=float, default=0.0, help="seconds to sleep per frame")
    a = ap.parse_args(list(argv) if argv is not None else None)
    try:
        if a.command == "run":
            recs = run_batch(load_jobs(a.jobs), _function(a.fn), a.results,
                             retry_errors=not a.no_retry,
                             log=lambda m: print(m, file=sys.stderr, flush=True))
            n_err = sum(r.status != "ok" for r in recs.values())
            print(json.dumps({"jobs": len(recs), "errors": n_err}))
            return 0
        def progress(f: int) -> None:
            print(f"checkpoint at frame {f}", file=sys.stderr, flush=True)

        print(json.dumps(stream_log(a.log, a.instruction, a.checkpoint, every=a.every,
                                    delay_s=a.delay, on_checkpoint=progress)))
        return 0
    except (ValueError, OSError) as e:
        print(f"batch: error: {str(e).replace(chr(10), ' ')}", file=sys.stderr)
        return 2


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
