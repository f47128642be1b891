"""Tracker speed and quality on a seeded synthetic detection stream, against ByteTrack and norfair.

The stream: ``objects`` boxes moving with constant velocity plus small random acceleration in a
1280 x 720 px image (bouncing off its edges), each detected with probability 0.9 with box noise
3% of its size, plus Poisson(1) clutter boxes per frame. Every tracker gets exactly the same
detections (boxes and scores); only the tracker's own update call is timed, the conversion of
detections into a peer's input types is done beforehand.

Quality is the benchmark's own: HOTA, MOTA and IDF1 (with recall, precision, identity switches
and the other CLEAR and Identity figures) computed by TrackEval against the truth boxes, a match
at IoU >= 0.5 (``experiments.mot_metrics``). Our own CLEAR count (:func:`mot_quality`) follows
TrackEval's rules; the tests check the two agree, and without TrackEval installed the bench falls
back to it (no HOTA or IDF1 then, and ``quality["by"]`` says so).

Usage::

    python -m experiments.bench --objects 10 --frames 2000 --json
"""

from __future__ import annotations

import argparse
import json
import statistics
import sys
import time
import tracemalloc
import warnings
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import NDArray

from experiments.mot_metrics import MetricsUnavailable, clear_counts, standard_metrics
from g2tr_belief.tracking import MultiObjectTracker, TrackerParams, TrackStatus

__all__ = ["Stream", "make_stream", "mot_quality", "quality", "run_bench", "main"]

FloatArray = NDArray[np.float64]

IMAGE_W, IMAGE_H = 1280.0, 720.0


@dataclass(frozen=True, slots=True)
class Stream:
    """A synthetic detection stream with its truth.

    Attributes
    ----------
    boxes : list of ndarray (M_t, 4)
        Detections per frame, ``[x1, y1, x2, y2]`` px, in a random order.
    scores : list of ndarray (M_t,)
        Detector confidences.
    truth : ndarray, shape (T, N, 4)
        True box of every object at every frame, px.
    """

    boxes: list[FloatArray]
    scores: list[FloatArray]
    truth: FloatArray


def make_stream(objects: int, frames: int, rng: np.random.Generator, p_detect: float = 0.9,
                clutter_rate: float = 1.0, box_noise: float = 0.03) -> Stream:
    """Draw a synthetic stream (see the module docstring) from ``rng``."""
    if objects < 0 or frames < 1:
        raise ValueError(f"make_stream: fields 'objects'/'frames': need objects >= 0 and frames >= 1, got {objects}, {frames}")
    size = rng.uniform(30.0, 90.0, (objects, 2))
    pos = np.column_stack([rng.uniform(size[:, 0], IMAGE_W - size[:, 0]),
                           rng.uniform(size[:, 1], IMAGE_H - size[:, 1])]) if objects else np.zeros((0, 2))
    vel = rng.normal(0.0, 2.0, (objects, 2))
    truth = np.empty((frames, objects, 4))
    boxes: list[FloatArray] = []
    scores: list[FloatArray] = []
    for f in range(frames):
        vel += rng.normal(0.0, 0.05, vel.shape)
        pos += vel
        lo, hi = size / 2, np.array([IMAGE_W, IMAGE_H]) - size / 2
        out = (pos < lo) | (pos > hi)
        vel[out] *= -1.0
        pos = np.clip(pos, lo, hi)
        tb = np.concatenate([pos - size / 2, pos + size / 2], axis=1)
        truth[f] = tb
        seen = rng.random(objects) < p_detect
        wh = np.tile(size[seen], 2)  # (k, 4): [w, h, w, h]
        det = tb[seen] + rng.normal(0.0, 1.0, wh.shape) * box_noise * wh
        k = rng.poisson(clutter_rate)
        cs = rng.uniform(20.0, 60.0, (k, 2))
        cp = rng.uniform([0.0, 0.0], [IMAGE_W, IMAGE_H], (k, 2))
        clutter = np.concatenate([cp - cs / 2, cp + cs / 2], axis=1)
        b = np.concatenate([det, clutter])
        s = np.concatenate([rng.uniform(0.5, 1.0, len(det)), rng.uniform(0.3, 0.7, k)])
        # x2 > x1 always holds here: noise std is 3% of a size >= 30 px.
        order = rng.permutation(len(b))
        boxes.append(b[order])
        scores.append(s[order])
    return Stream(boxes=boxes, scores=scores, truth=truth)


def mot_quality(truth: FloatArray, reported: Sequence[tuple[NDArray[np.int64], FloatArray]],
                iou_min: float = 0.5) -> dict[str, float]:
    """Our CLEAR-MOT counts of reported tracks against truth (TrackEval's rules; see
    :func:`experiments.mot_metrics.clear_counts`).

    Parameters
    ----------
    truth : ndarray, shape (T, N, 4)
        True boxes (object ``j`` is truth id ``j``).
    reported : sequence of (ids (K_t,), boxes (K_t, 4)), length T
        Track ids and boxes a tracker reported at each frame.
    iou_min : float
        Smallest IoU that counts as a match.

    Returns
    -------
    dict
        ``recall``, ``precision``, ``id_switches``, ``mota``, ``gt`` (truth boxes), ``tp``, ``fp``,
        ``fn``.
    """
    return clear_counts(_truth_frames(truth), reported, iou_min=iou_min)


def quality(truth: FloatArray, reported: Sequence[tuple[NDArray[np.int64], FloatArray]],
            iou_min: float = 0.5) -> dict[str, Any]:
    """HOTA, MOTA, IDF1 and the CLEAR counts by TrackEval
    (:func:`experiments.mot_metrics.standard_metrics`); our own counts when TrackEval is not
    installed (``by`` says which)."""
    try:
        return standard_metrics(_truth_frames(truth), reported, iou_min=iou_min)
    except MetricsUnavailable as e:
        return {**mot_quality(truth, reported, iou_min), "by": f"g2tr ({e})"}


def _truth_frames(truth: FloatArray) -> list[tuple[NDArray[np.int64], FloatArray]]:
    ids = np.arange(truth.shape[1], dtype=np.int64)
    return [(ids, truth[f]) for f in range(truth.shape[0])]


# --------------------------------------------------------------------------- the trackers
Runner = Callable[[Stream, bool], tuple[FloatArray, float, list[tuple[NDArray[np.int64], FloatArray]]]]


def _run_ours(stream: Stream, collect: bool, params: TrackerParams | None = None) -> tuple[FloatArray, float, list]:
    t = MultiObjectTracker(params)
    times = np.empty(len(stream.boxes))
    out = []
    clock = time.perf_counter
    cpu0 = time.thread_time()
    for f, (b, s) in enumerate(zip(stream.boxes, stream.scores, strict=True)):
        t0 = clock()
        t.step(f, b, s)
        times[f] = clock() - t0
        if collect:
            # Confirmed tracks seen now or coasting on their prediction (norfair also reports
            # the estimates of objects it is still holding; ByteTrack only matched ones).
            st = t.status
            sel = (st == TrackStatus.CONFIRMED) | (st == TrackStatus.COASTING)
            out.append((t.track_ids[sel], t.boxes_at_current()[sel]))
    return times, time.thread_time() - cpu0, out


def _run_bytetrack(stream: Stream, collect: bool) -> tuple[FloatArray, float, list]:
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        import supervision as sv

        tracker = sv.ByteTrack()
    dets = [sv.Detections(xyxy=b.astype(np.float32), confidence=s.astype(np.float32),
                          class_id=np.zeros(len(b), dtype=int))
            for b, s in zip(stream.boxes, stream.scores, strict=True)]
    times = np.empty(len(dets))
    out = []
    clock = time.perf_counter
    cpu0 = time.thread_time()
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        for f, d in enumerate(dets):
            t0 = clock()
            r = tracker.update_with_detections(d)
            times[f] = clock() - t0
            if collect:
                out.append((np.asarray(r.tracker_id, dtype=np.int64), np.asarray(r.xyxy, dtype=np.float64)))
    return times, time.thread_time() - cpu0, out


def _run_norfair(stream: Stream, collect: bool) -> tuple[FloatArray, float, list]:
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        from norfair import Detection, Tracker

    tracker = Tracker(distance_function="iou", distance_threshold=0.7)
    dets = [[Detection(points=bb.reshape(2, 2), scores=np.array([sc, sc])) for bb, sc in zip(b, s, strict=True)]
            for b, s in zip(stream.boxes, stream.scores, strict=True)]
    times = np.empty(len(dets))
    out = []
    clock = time.perf_counter
    cpu0 = time.thread_time()
    for f, d in enumerate(dets):
        t0 = clock()
        objs = tracker.update(detections=d)
        times[f] = clock() - t0
        if collect:
            ids = np.array([o.id for o in objs], dtype=np.int64)
            bx = np.array([o.estimate.reshape(4) for o in objs], dtype=np.float64).reshape(-1, 4)
            out.append((ids, bx))
    return times, time.thread_time() - cpu0, out


def _measure(run: Runner, stream: Stream, repeats: int) -> dict[str, Any]:
    """Medians over ``repeats`` timed runs, and one more run for the quality figures.

    ``fps`` is frames over the summed wall-clock time of the update calls; ``fps_cpu`` is
    frames over the CPU time of the thread (loop included), which a busy shared machine
    disturbs far less than wall time.
    """
    fps, fps_cpu, p50, p99 = [], [], [], []
    for _ in range(repeats):
        times, cpu, _ = run(stream, False)
        fps.append(len(times) / float(times.sum()))
        fps_cpu.append(len(times) / cpu if cpu > 0 else float("inf"))
        p50.append(float(np.percentile(times, 50)) * 1e3)
        p99.append(float(np.percentile(times, 99)) * 1e3)
    _, _, reported = run(stream, True)
    q = quality(stream.truth, reported)
    return {"fps": statistics.median(fps), "fps_cpu": statistics.median(fps_cpu),
            "p50_ms": statistics.median(p50), "p99_ms": statistics.median(p99),
            "fps_runs": fps, "quality": q}


def _peak_mb_ours(stream: Stream) -> float:
    tracemalloc.start()
    try:
        _run_ours(stream, False)
        _, peak = tracemalloc.get_traced_memory()
    finally:
        tracemalloc.stop()
    return peak / 2**20


def _belief_figures(stream: Stream, repeats: int) -> dict[str, Any]:
    """The whole belief on the same stream: frames per second of ``Belief.advance`` (records in,
    tracker, colour and hand bookkeeping) and the median time of one ``posterior`` query (track
    views, stitching, arrivals, segments, containment, identity, answer), in ms."""
    from g2tr_belief import Belief, Detections, VideoInfo

    n = len(stream.boxes)
    video = VideoInfo(source="bench", fps=30.0, size=(int(IMAGE_W), int(IMAGE_H)), n_frames=n)
    recs = [Detections(source="bench", frame=f, boxes=b, scores=sc, labels=("cup",) * len(b))
            for f, (b, sc) in enumerate(zip(stream.boxes, stream.scores, strict=True))]
    fps, query = [], []
    for _ in range(repeats):
        b = Belief(video)
        b.feed(recs)
        t0 = time.perf_counter()
        b.advance()
        fps.append(n / (time.perf_counter() - t0))
        t0 = time.perf_counter()
        b.posterior("give me the cup I moved last")
        query.append(1000.0 * (time.perf_counter() - t0))
    return {"query_ms": round(statistics.median(query), 2),
            "belief_fps": round(statistics.median(fps), 1)}


def run_bench(objects: int = 10, frames: int = 2000, seed: int = 0, repeats: int = 3,
              peers: bool = True) -> dict[str, Any]:
    """Time our tracker and the peers on one seeded stream.

    Parameters
    ----------
    objects, frames : int
        Size of the synthetic stream.
    seed : int
        Seed of the stream's generator.
    repeats : int
        Timed runs per tracker; the figures are their medians.
    peers : bool
        Also run ``supervision.ByteTrack`` and ``norfair.Tracker``.

    Returns
    -------
    dict
        ``{"objects", "frames", "fps", "p50_ms", "p99_ms", "query_ms", "peak_mb",
        "peers": {"bytetrack": {"fps", ...}, "norfair": {"fps", ...}}}`` (CONTRACT.md §4) plus
        ``quality`` (ours), per-peer ``quality``, ``seed`` and ``repeats``. ``peak_mb`` is the
        peak traced Python allocation of one untimed run of our tracker (tracemalloc).
    """
    if repeats < 1:
        raise ValueError(f"run_bench: field 'repeats': must be >= 1, got {repeats}")
    stream = make_stream(objects, frames, np.random.default_rng(seed))
    ours = _measure(_run_ours, stream, repeats)
    result: dict[str, Any] = {
        "objects": objects, "frames": frames, "fps": ours["fps"], "fps_cpu": ours["fps_cpu"],
        "p50_ms": ours["p50_ms"],
        "p99_ms": ours["p99_ms"], "query_ms": None, "peak_mb": _peak_mb_ours(stream),
        "peers": {}, "quality": ours["quality"], "fps_runs": ours["fps_runs"],
        "seed": seed, "repeats": repeats,
    }
    result.update(_belief_figures(stream, repeats))
    if peers:
        result["peers"]["bytetrack"] = _measure(_run_bytetrack, stream, repeats)
        result["peers"]["norfair"] = _measure(_run_norfair, stream, repeats)
    return result


def main(argv: Sequence[str] | None = None) -> int:
    ap = argparse.ArgumentParser(prog="python -m experiments.bench", description=__doc__.split("\n")[0])
    ap.add_argument("--objects", type=int, default=10)
    ap.add_argument("--frames", type=int, default=2000)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--repeats", type=int, default=3)
    ap.add_argument("--no-peers", action="store_true")
    ap.add_argument("--json", action="store_true")
    a = ap.parse_args(argv)
    if a.objects < 0 or a.frames < 1 or a.repeats < 1:
        print("bench: need --objects >= 0, --frames >= 1, --repeats >= 1", file=sys.stderr)
        return 2
    r = run_bench(a.objects, a.frames, a.seed, a.repeats, peers=not a.no_peers)
    if a.json:
        print(json.dumps(r))
    else:
        rows = [("ours", r)] + list(r["peers"].items())
        for name, pr in rows:
            q = pr["quality"]
            std = "" if "hota" not in q else \
                f"HOTA {q['hota']:.3f}  IDF1 {q['idf1']:.3f}  "
            print(f"{name:9s} {pr['fps']:9.0f} fps  {pr['fps_cpu']:6.0f} cpu-fps  "
                  f"p50 {pr['p50_ms']:.3f} ms  p99 {pr['p99_ms']:.3f} ms  {std}MOTA {q['mota']:.3f}  "
                  f"recall {q['recall']:.3f}  precision {q['precision']:.3f}  "
                  f"idsw {q['id_switches']}")
        print(f"quality by {r['quality']['by']}")
        print(f"peak {r['peak_mb']:.2f} MB (ours, tracemalloc)")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
