"""``g2tr report RUN_DIR``: HTML reports of runs, and the index of an experiment's runs.

A **run folder** holds ``run.json`` (format ``g2tr-run/1``)::

    {"format": "g2tr-run/1", "name": "demo", "video": "scene/video.mp4", "models": "simulated",
     "method": "belief", "seed": 0, "video_evidence": true,
     "queries": [{"index": 0, "instruction": "...", "log": "scene/observations-simulated-q0.jsonl",
                  "answer": {<g2tr ground --json object>}, "explain": "...",
                  "truth": {"object": "cloth_a", "iou": 0.93, "correct": true,
                            "tags": ["SH", "SC"]} or null}]}

with paths relative to the folder; ``video_evidence`` says the belief read appearance from the
video when it grounded the queries (the replay does the same). :func:`build_run_report` replays every query's log through the
belief and writes ``overlay.mp4`` (H.264, which the page plays and players open), one
``report.html`` with the plots embedded, and optionally ``overlay.rrd`` (Rerun).

An **experiment folder** holds run folders (any depth); :func:`build_index` writes each run's
report and ``index.html``: the results table, sortable, failures first and linked.
"""

from __future__ import annotations

import json
import math
import os
from collections.abc import Mapping
from pathlib import Path
from typing import Any, cast

import cv2
import numpy as np
from numpy.typing import NDArray

from g2tr_belief.belief import Belief
from g2tr_belief.observations import read_log
from g2tr_belief.versioned import load_versioned
from g2tr_belief.viz.overlay import OverlayRenderer, write_overlay
from g2tr_belief.viz.plots import plot_containment, plot_event_time, plot_identity
from g2tr_belief.viz.progress import progress
from g2tr_belief.viz.report import RunSection, index_page, run_page, write_page
from g2tr_belief.viz.timeline import Timeline, replay
from g2tr_belief.viz.video import video_codec

__all__ = ["RUN_FORMAT", "RunError", "load_run", "save_run", "build_run_report", "build_index",
           "report_main", "find_runs"]

RUN_FAMILY, RUN_VERSION = "g2tr-run", 1
RUN_FORMAT = f"{RUN_FAMILY}/{RUN_VERSION}"


class RunError(ValueError):
    """A bad run folder: ``FILE: JSON_PATH: reason``."""

    def __init__(self, reason: str, *, file: str | os.PathLike[str], path: str = "") -> None:
        super().__init__(f"{file}: {path + ': ' if path else ''}{reason}")


def _run_error(reason: str, file: str | None, path: str | None) -> RunError:
    return RunError(f"field {path!r}: {reason}" if path else reason, file=file or "<run>")


def _need(d: Mapping[str, Any], key: str, typ: type | tuple[type, ...], file: Path,
          path: str) -> Any:
    if key not in d:
        raise RunError(f"field '{key}' is missing", file=file, path=path)
    v = d[key]
    if not isinstance(v, typ):
        names = typ.__name__ if isinstance(typ, type) else " or ".join(t.__name__ for t in typ)
        raise RunError(f"field '{key}': expected {names}, got {type(v).__name__}", file=file,
                       path=path)
    return v


def load_run(run_dir: str | os.PathLike[str]) -> dict[str, Any]:
    """``run.json`` of a run folder, validated.

    Raises
    ------
    RunError : naming the file, the JSON path and the field.
    """
    f = Path(run_dir) / "run.json"
    d = dict(load_versioned(f, RUN_FAMILY, RUN_VERSION, error=_run_error).data)
    _need(d, "name", str, f, "$")
    if d.get("video") is not None and not isinstance(d["video"], str):
        raise RunError("field 'video': expected a relative path or null", file=f, path="$")
    qs = _need(d, "queries", list, f, "$")
    if not qs:
        raise RunError("field 'queries': expected at least one query", file=f, path="$")
    for i, q in enumerate(qs):
        p = f"$.queries[{i}]"
        if not isinstance(q, dict):
            raise RunError("expected an object", file=f, path=p)
        _need(q, "instruction", str, f, p)
        _need(q, "log", str, f, p)
        a = _need(q, "answer", dict, f, p)
        _need(a, "p", (int, float), f, p + ".answer")
        if q.get("truth") is not None:
            t = _need(q, "truth", dict, f, p)
            if "correct" in t and not isinstance(t["correct"], bool):
                raise RunError("field 'correct': expected true or false", file=f,
                               path=p + ".truth")
    return d


def save_run(run_dir: str | os.PathLike[str], run: Mapping[str, Any]) -> Path:
    """Write ``run.json`` (atomically) into ``run_dir``; ``format`` is set."""
    d = Path(run_dir)
    d.mkdir(parents=True, exist_ok=True)
    out = d / "run.json"
    tmp = out.with_name("run.json.tmp")
    tmp.write_text(json.dumps({"format": RUN_FORMAT, **run}, indent=2, allow_nan=False),
                   encoding="utf-8")
    os.replace(tmp, out)
    return out


def _rel(run_dir: Path, p: str | None) -> Path | None:
    if p is None:
        return None
    q = Path(p)
    return q if q.is_absolute() else run_dir / q


def _verdict(t: Mapping[str, Any] | None) -> tuple[str | None, bool | None]:
    if not t:
        return None, None
    ok = t.get("correct")
    iou = t.get("iou")
    s = ("right" if ok else "wrong") if isinstance(ok, bool) else "not scored"
    if isinstance(iou, (int, float)) and math.isfinite(iou):
        s += f": IoU {iou:.2f} with {t.get('object')}'s answer box (right at >= 0.7)"
    elif t.get("object"):
        s += f" (truth: {t.get('object')})"
    return s, ok if isinstance(ok, bool) else None


def build_run_report(run_dir: str | os.PathLike[str], *, overlay: bool = True,
                     rerun: str | os.PathLike[str] | None = None, quiet: bool = False,
                     checkpoints: int = 10, index_link: str | None = None) -> Path:
    """Replay every query of the run folder and write its report (see the module docstring).

    Parameters
    ----------
    run_dir : the run folder.
    overlay : write ``overlay.mp4`` (otherwise an existing one is linked).
    rerun : also write this ``.rrd`` (needs ``rerun-sdk``) for the first query.
    quiet : no progress bars.
    checkpoints : prefix posteriors for the identity-over-time plot.
    index_link : relative URL of the experiment's index, for a back link.

    Returns
    -------
    the path of ``report.html``.
    """
    d = Path(run_dir)
    run = load_run(d)
    video = _rel(d, run.get("video"))
    if video is not None and not video.is_file():
        video = None
    timelines: list[Timeline] = []
    explains: list[str] = []
    for i, q in enumerate(run["queries"]):
        log = read_log(_rel(d, q["log"]))  # type: ignore[arg-type]
        # the answer was grounded with appearance from the video when the run says so
        vp = video if run.get("video_evidence") else None
        with progress(f"replay q{i}", quiet) as cb:
            tl = replay(log, q["instruction"], video_path=vp, checkpoints=checkpoints,
                        progress=cb)
        timelines.append(tl)
        explains.append(q.get("explain") or
                        Belief.from_log(log, video_path=vp).explain(q["instruction"]))
    mp4 = d / "overlay.mp4"
    if overlay:
        with progress("overlay", quiet) as cb:
            write_overlay(mp4, timelines, video, progress=cb)
    if rerun is not None:
        from g2tr_belief.viz.rerun_sink import write_rrd

        write_rrd(rerun, timelines[0], video, explain=explains[0])
    sections = []
    for q, tl, ex in zip(run["queries"], timelines, explains, strict=True):
        verdict, ok = _verdict(q.get("truth"))
        plots: dict[str, bytes] = {}
        plots["the answer at the last frame (overlay's final frame)"] = _final_frame_png(
            tl, video)
        plots["event time: posterior and each model's answer"] = plot_event_time(tl)
        plots["identity over time: the belief of the log up to each moment"] = plot_identity(tl)
        ev = tl.final.event_seconds
        frame = tl.n_frames - 1 if ev is None else int(round(ev * tl.fps))
        plots[f"containment graph at the event ({frame / tl.fps:.1f} s)"] = plot_containment(
            tl, frame)
        if frame != tl.n_frames - 1:
            plots["containment graph at the last frame"] = plot_containment(tl)
        meta = {k: v for k, v in (("log", q["log"]), ("tags", " ".join(
            (q.get("truth") or {}).get("tags") or []))) if v}
        sections.append(RunSection(instruction=q["instruction"], answer=q["answer"], explain=ex,
                                   plots=plots, verdict=verdict, correct=ok, meta=meta))
    meta = {k: run[k] for k in ("models", "method", "seed", "scene") if k in run}
    codec = video_codec(mp4) if mp4.is_file() else None
    page = run_page(f"g2tr run: {run['name']}", sections,
                    video="overlay.mp4" if codec is not None else None,
                    playable=codec == "h264", meta=meta, index_link=index_link)
    return write_page(d / "report.html", page)


def _final_frame_png(tl: Timeline, video: Path | None) -> bytes:
    img: NDArray[np.uint8] | None = None
    if video is not None:
        cap = cv2.VideoCapture(str(video))
        cap.set(cv2.CAP_PROP_POS_FRAMES, tl.n_frames - 1)
        ok, got = cap.read()
        cap.release()
        img = cast("NDArray[np.uint8]", got) if ok else None
    frame = OverlayRenderer(tl).frame(tl.n_frames - 1, img, final=True)
    ok, buf = cv2.imencode(".png", frame)
    if not ok:  # pragma: no cover - PNG encoding of a uint8 image does not fail
        raise OSError("cannot encode the final frame as PNG")
    return bytes(buf.tobytes())


def find_runs(exp_dir: str | os.PathLike[str]) -> list[Path]:
    """Run folders (holding ``run.json``) under ``exp_dir``, sorted."""
    return sorted(p.parent for p in Path(exp_dir).rglob("run.json"))


def build_index(exp_dir: str | os.PathLike[str], *, overlays: str = "failures",
                quiet: bool = False, title: str | None = None) -> Path:
    """Each run's report and ``exp_dir/index.html``.

    Parameters
    ----------
    overlays : ``"all"``, ``"failures"`` (runs scored wrong) or ``"none"``: which runs get an
        overlay video written (a run that has one keeps it).
    """
    if overlays not in ("all", "failures", "none"):
        raise ValueError(f"overlays: expected all, failures or none, got {overlays!r}")
    root = Path(exp_dir)
    runs = find_runs(root)
    if not runs:
        raise RunError("no run folder (run.json) under it", file=root)
    rows: list[dict[str, Any]] = []
    for rd in runs:
        run = load_run(rd)
        fails = any((q.get("truth") or {}).get("correct") is False for q in run["queries"])
        want = overlays == "all" or (overlays == "failures" and fails)
        rep = build_run_report(rd, overlay=want, quiet=quiet,
                               index_link=os.path.relpath(root / "index.html", rd))
        for q in run["queries"]:
            t = q.get("truth") or {}
            a = q["answer"]
            cands = a.get("candidates") or []
            rows.append({
                "run": str(rd.relative_to(root)) or run["name"],
                "query": q["instruction"],
                "method": run.get("method", "belief"),
                "models": run.get("models", ""),
                "answer": cands[0]["id"] if cands else None,
                "p": float(a.get("p", 0.0)),
                "event_s": a.get("event_seconds"),
                "truth": t.get("object"),
                "iou": t.get("iou"),
                "correct": t.get("correct"),
                "tags": t.get("tags") or [],
                "report": os.path.relpath(rep, root),
            })
    scored = [r for r in rows if isinstance(r["correct"], bool)]
    summary: dict[str, object] = {}
    if scored:
        right = sum(1 for r in scored if r["correct"])
        summary["accuracy"] = f"{100 * right / len(scored):.1f}% ({right}/{len(scored)})"
    page = index_page(title or f"g2tr runs: {root.name}",
                      ["run", "query", "method", "models", "answer", "p", "event_s", "truth",
                       "iou", "correct", "tags"], rows, summary=summary)
    return write_page(root / "index.html", page)


def report_main(run_dir: str | os.PathLike[str], quiet: bool = False,
                overlays: str = "failures") -> int:
    """What ``g2tr report RUN_DIR`` calls: a run folder gets its report, a folder of runs gets
    every report and an index. Prints the page written; returns the exit status (0)."""
    d = Path(run_dir)
    if not d.is_dir():
        raise RunError("no such folder", file=d)
    if (d / "run.json").is_file():
        out = build_run_report(d, quiet=quiet)
    else:
        out = build_index(d, overlays=overlays, quiet=quiet)
    print(out)
    return 0
