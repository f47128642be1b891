"""How the whole belief's cost grows with the number of objects and with the length of the video.

Each configuration runs in its own child process (so that its peak resident memory is its own) on
the bench's seeded synthetic stream (:func:`experiments.bench.make_stream`), drawn frame by frame
as a camera gives it (:func:`experiments.bench.stream_frames`: the stream is not held in memory,
and drawing it is not timed): every frame's ``Detections`` record is made and observed and the
belief advanced to that frame, as a live source, then one query is answered at the last frame. Times are CPU seconds of the child process
(``time.process_time``), which a busy shared machine disturbs far less than wall time; the
tracker alone runs on the same stream in the same child.

Two axes, each at the other's middle value: objects 1, 10, 30, 100, 300 at one minute of 30 fps
video (1,800 frames), and one minute, ten minutes and one hour (1,800, 18,000, 108,000 frames) at
10 objects. The exponent of cost against size is the slope of a least-squares line through
``(log size, log cost)`` (1 = linear).

The stream's motion is ``--motion table`` (handled objects resting and moved on a table, the
default) or ``--motion drift`` (the first bench stream, whose objects speed up without bound so
that over an hour the tracks pile up); see :func:`experiments.bench.make_stream`.

Usage::

    python -m experiments.scaling --out experiments/results/scaling
    python -m experiments.scaling --motion drift --out experiments/results/scaling_drift
    python -m experiments.scaling --objects 1,10 --frames 1800 --out /tmp/s   # a smaller grid
    python -m experiments.scaling --profile 100,1000    # cProfile's top lines of one stream
"""

from __future__ import annotations

import argparse
import json
import math
import os
import subprocess
import sys
import time
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np

__all__ = ["measure_one", "profile", "exponent", "run_study", "main"]

OBJECTS = (1, 10, 30, 100, 300)
FRAMES = (1800, 18000, 108000)
MID_OBJECTS, MID_FRAMES = 10, 1800
INSTRUCTION = "give me the cup I moved last"


def measure_one(objects: int, frames: int, seed: int = 0, fps: float = 30.0,
                tracker_alone: bool = True, motion: str = "table") -> dict[str, Any]:
    """One configuration in this process: CPU time of the whole belief per frame and of the final
    query, the tracker alone, and peak resident memory (MB)."""
    import resource

    from experiments.bench import IMAGE_H, IMAGE_W, stream_frames
    from g2tr_belief import Belief, Detections, VideoInfo
    from g2tr_belief.tracking import MultiObjectTracker

    def frames_of() -> Any:  # the stream frame by frame, as a camera gives it (none held)
        return stream_frames(objects, frames, np.random.default_rng(seed), motion=motion)

    rss_start = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024.0
    video = VideoInfo(source="bench", fps=fps, size=(int(IMAGE_W), int(IMAGE_H)), n_frames=frames)
    b = Belief(video)
    step = np.empty(frames)
    clock = time.process_time
    belief_cpu = 0.0  # the records made, observed and advanced (drawing the stream left out)
    for f, (bx, sc, _) in enumerate(frames_of()):
        c0 = clock()
        rec = Detections(source="bench", frame=f, boxes=bx, scores=sc, labels=("cup",) * len(bx))
        t0 = clock()
        b.observe(rec)
        b.advance(f)
        e = clock()
        step[f] = e - t0
        belief_cpu += e - c0
    t0 = clock()
    post = b.posterior(INSTRUCTION)
    query_cpu = clock() - t0
    rss = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024.0
    out: dict[str, Any] = {
        "objects": objects, "frames": frames, "motion": motion, "seconds_of_video": frames / fps,
        "belief_cpu_s": belief_cpu + query_cpu, "advance_cpu_s": belief_cpu,
        "belief_fps_cpu": frames / (belief_cpu + query_cpu),
        "step_p50_ms": float(np.percentile(step, 50)) * 1e3,
        "step_p99_ms": float(np.percentile(step, 99)) * 1e3,
        "query_cpu_ms": query_cpu * 1e3, "peak_rss_mb": rss, "rss_start_mb": rss_start,
        "tracks": len(b.tracker), "answer_p": float(post.p),
    }
    del b
    if tracker_alone:
        t = MultiObjectTracker()
        cpu = 0.0
        for f, (bx, sc, _) in enumerate(frames_of()):
            t0 = clock()
            t.step(f, bx, sc)
            cpu += clock() - t0
        out["tracker_fps_cpu"] = frames / cpu
    return out


def profile(objects: int, frames: int, seed: int = 0, top: int = 12,
            motion: str = "table") -> str:
    """cProfile's top lines (by own time) of the whole belief on one stream: the frames observed
    and advanced, then the query at the last frame, each profiled apart."""
    import cProfile
    import io
    import pstats

    from experiments.bench import IMAGE_H, IMAGE_W, make_stream
    from g2tr_belief import Belief, Detections, VideoInfo

    stream = make_stream(objects, frames, np.random.default_rng(seed), motion=motion)
    video = VideoInfo(source="bench", fps=30.0, size=(int(IMAGE_W), int(IMAGE_H)), n_frames=frames)
    recs = [Detections(source="bench", frame=f, boxes=bx, scores=sc, labels=("cup",) * len(bx))
            for f, (bx, sc) in enumerate(zip(stream.boxes, stream.scores, strict=True))]
    b = Belief(video)
    b.posterior(INSTRUCTION)  # the parser's patterns compiled before the profile
    b = Belief(video)
    out = []
    for what, run in (("observe + advance, every frame", lambda: [
            (b.observe(r), b.advance(f)) for f, r in enumerate(recs)]),
            ("query at the last frame", lambda: b.posterior(INSTRUCTION))):
        pr = cProfile.Profile(time.process_time)  # CPU time: a busy machine disturbs it less
        pr.enable()
        run()
        pr.disable()
        buf = io.StringIO()
        st = pstats.Stats(pr, stream=buf)
        st.strip_dirs().sort_stats("tottime").print_stats(top)
        lines = [ln for ln in buf.getvalue().splitlines() if ln.strip()]
        start = next(i for i, ln in enumerate(lines) if ln.lstrip().startswith("ncalls"))
        out.append(f"## {what} ({objects} objects x {frames} frames)\n\n```\n"
                   + "\n".join([lines[0].strip()] + lines[start:]) + "\n```\n")
    return "\n".join(out)


def exponent(sizes: Sequence[float], costs: Sequence[float]) -> float:
    """Slope of the least-squares line through ``(log size, log cost)``."""
    x, y = np.log(np.asarray(sizes, float)), np.log(np.asarray(costs, float))
    return float(np.polyfit(x, y, 1)[0])


def _child(objects: int, frames: int, seed: int, timeout_s: float,
           motion: str = "table") -> dict[str, Any]:
    cmd = [sys.executable, "-m", "experiments.scaling", "--one", f"{objects},{frames}",
           "--seed", str(seed), "--motion", motion]
    t0 = time.perf_counter()
    try:
        r = subprocess.run(cmd, capture_output=True, text=True, timeout=timeout_s,
                           env={**os.environ, "OMP_NUM_THREADS": "1", "OPENBLAS_NUM_THREADS": "1"})
    except subprocess.TimeoutExpired:
        return {"objects": objects, "frames": frames, "error": f"over {timeout_s:.0f} s"}
    if r.returncode != 0:
        return {"objects": objects, "frames": frames, "error": r.stderr.strip()[-400:]}
    d: dict[str, Any] = json.loads(r.stdout.strip().splitlines()[-1])
    d["wall_s"] = time.perf_counter() - t0
    return d


def run_study(objects: Sequence[int] = OBJECTS, frames: Sequence[int] = FRAMES, seed: int = 0,
              timeout_s: float = 1800.0, log: bool = True,
              motion: str = "table") -> dict[str, Any]:
    """Both axes (objects at ``MID_FRAMES``, frames at ``MID_OBJECTS``), one child each."""
    configs = [(o, MID_FRAMES) for o in objects] + \
        [(MID_OBJECTS, f) for f in frames if (MID_OBJECTS, f) not in [(o, MID_FRAMES) for o in objects]]
    rows = []
    for o, f in configs:
        d = _child(o, f, seed, timeout_s, motion)
        if log:
            print(json.dumps(d), file=sys.stderr, flush=True)
        rows.append(d)
    ok = [r for r in rows if "error" not in r]
    by_obj = sorted((r for r in ok if r["frames"] == MID_FRAMES and r["objects"] >= 10),
                    key=lambda r: r["objects"])
    by_len = sorted((r for r in ok if r["objects"] == MID_OBJECTS), key=lambda r: r["frames"])
    exps: dict[str, float] = {}
    if len(by_obj) >= 2:
        no = [r["objects"] for r in by_obj]
        exps["belief_cpu_vs_objects"] = exponent(no, [r["belief_cpu_s"] for r in by_obj])
        exps["query_vs_objects"] = exponent(no, [r["query_cpu_ms"] for r in by_obj])
    if len(by_len) >= 2:
        nf = [r["frames"] for r in by_len]
        exps["belief_cpu_vs_frames"] = exponent(nf, [r["belief_cpu_s"] for r in by_len])
        exps["query_vs_frames"] = exponent(nf, [r["query_cpu_ms"] for r in by_len])
        exps["memory_vs_frames"] = exponent(nf, [r["peak_rss_mb"] for r in by_len])
    return {"rows": rows, "exponents": exps, "seed": seed, "motion": motion,
            "mid_objects": MID_OBJECTS,
            "mid_frames": MID_FRAMES, "clock": "CPU seconds of the child process"}


def plot(study: dict[str, Any], out_dir: Path) -> list[Path]:
    """``scaling_objects.png`` and ``scaling_frames.png``: fps, query and memory against size."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    ok = [r for r in study["rows"] if "error" not in r]
    paths = []
    for axis, key, fixed, label in (("objects", "frames", MID_FRAMES, "objects"),
                                    ("frames", "objects", study["mid_objects"], "frames (30 fps)")):
        rs = sorted((r for r in ok if r[key] == fixed), key=lambda r: r[axis])
        if len(rs) < 2:
            continue
        x = [r[axis] for r in rs]
        fig, ax = plt.subplots(1, 3, figsize=(12, 3.4))
        ax[0].loglog(x, [r["belief_fps_cpu"] for r in rs], "o-", label="whole belief")
        ax[0].loglog(x, [r["tracker_fps_cpu"] for r in rs if "tracker_fps_cpu" in r], "s--",
                     label="tracker alone")
        ax[0].set_ylabel("frames per CPU second")
        ax[0].legend()
        ax[1].loglog(x, [r["query_cpu_ms"] for r in rs], "o-")
        ax[1].set_ylabel("query at the last frame, CPU ms")
        ax[2].semilogx(x, [r["peak_rss_mb"] for r in rs], "o-")
        ax[2].set_ylabel("peak RSS, MB")
        for a in ax:
            a.set_xlabel(label)
            a.grid(True, which="both", alpha=0.3)
        other = f"{fixed} frames" if axis == "objects" else f"{fixed} objects"
        fig.suptitle(f"g2tr_belief cost against {axis} ({other}; {study.get('motion', 'drift')} "
                     f"stream, seed {study['seed']}; "
                     "python -m experiments.scaling)")
        fig.tight_layout()
        p = out_dir / f"scaling_{axis}.png"
        fig.savefig(p, dpi=90)
        plt.close(fig)
        paths.append(p)
    return paths


def main(argv: Sequence[str] | None = None) -> int:
    ap = argparse.ArgumentParser(prog="python -m experiments.scaling", description=__doc__.split("\n")[0])
    ap.add_argument("--objects", default=",".join(map(str, OBJECTS)))
    ap.add_argument("--frames", default=",".join(map(str, FRAMES)))
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--motion", choices=("table", "drift"), default="table",
                    help="the bench stream's motion (experiments.bench.make_stream)")
    ap.add_argument("--timeout", type=float, default=1800.0, help="seconds per configuration")
    ap.add_argument("--out", help="folder for scaling.json and the plots")
    ap.add_argument("--one", help=argparse.SUPPRESS)  # OBJECTS,FRAMES: one child's measurement
    ap.add_argument("--profile", metavar="OBJECTS,FRAMES",
                    help="print cProfile's top lines of the whole belief on one stream instead")
    a = ap.parse_args(argv)
    if a.profile:
        o, f = (int(x) for x in a.profile.split(","))
        print(profile(o, f, a.seed, motion=a.motion))
        return 0
    if a.one:
        o, f = (int(x) for x in a.one.split(","))
        print(json.dumps(measure_one(o, f, a.seed, motion=a.motion)))
        return 0
    try:
        objs = [int(x) for x in a.objects.split(",") if x]
        frames = [int(x) for x in a.frames.split(",") if x]
    except ValueError:
        print("scaling: --objects/--frames: comma-separated whole numbers", file=sys.stderr)
        return 2
    if any(o < 1 for o in objs) or any(f < 1 for f in frames):
        print("scaling: --objects/--frames: need values >= 1", file=sys.stderr)
        return 2
    study = run_study(objs, frames, a.seed, a.timeout, motion=a.motion)
    study["command"] = "python -m experiments.scaling " + " ".join(
        x for x in (argv if argv is not None else sys.argv[1:]))
    text = json.dumps(study, indent=1)
    if a.out:
        out = Path(a.out)
        out.mkdir(parents=True, exist_ok=True)
        (out / "scaling.json").write_text(text + "\n")
        for p in plot(study, out):
            print(f"scaling: wrote {p}", file=sys.stderr)
    print(text)
    return 0 if all("error" not in r for r in study["rows"]) and math.isfinite(
        sum(study["exponents"].values())) else 1


if __name__ == "__main__":
    raise SystemExit(main())
