"""Soak (marked slow, not in the default run): one hour of synthetic observations at 10 fps with
faults, through the whole belief, checking covariance health and memory at the end.

Run: ``python -m pytest tests/reliability/test_soak.py -m slow -s`` (prints the figures).

Measured 2026-12-14 (2 shared cores, a fuzzer on the other): 36 000 frames, 34 850 detection
records; stepping 629 s under tracemalloc (57 frames/s), the final query 57.5 s; 69 live tracks,
smallest covariance eigenvalue 4.3e-4; traced memory 6.6 MB at 15 min, 12.8 MB at 30 min, 25.1 MB
at 60 min (peak 26.5 MB), 685 B/frame over the last 30 min (linear: the per-frame history).
"""

from __future__ import annotations

import math
import time
import tracemalloc

import numpy as np
import pytest

from g2tr_belief import Belief
from g2tr_belief.observations import Choice, Detections, EventTime, VideoInfo

from ._stream import FPS, H, W, assert_spd, fault_stream

FRAMES = 36_000  # one hour at 10 fps
LABELS = ("cup", "ball", "cloth", "box")


@pytest.mark.slow
def test_one_hour_soak_with_faults() -> None:
    rng = np.random.default_rng(6)
    video = VideoInfo(source="video", fps=FPS, size=(int(W), int(H)), n_frames=FRAMES)
    b = Belief(video)
    # model answers arriving now and then: event times (some far off), choices on the detections
    for _ in range(12):
        b.observe(EventTime(source="cogvlm2", question="when is the move happening?",
                            seconds=float(rng.uniform(0, FRAMES / FPS - 1))))
    tracemalloc.start()
    t0 = time.perf_counter()
    mem: dict[int, int] = {}
    n_records = 0
    for f, boxes, scores in fault_stream(4, FRAMES, rng):
        if boxes is not None:
            labels = tuple(LABELS[i % 4] for i in range(len(boxes)))
            b.observe(Detections(source="det", frame=f, boxes=boxes, scores=scores,
                                 labels=labels))
            n_records += 1
            if f % 1800 == 900 and len(boxes) > 1:
                b.observe(Choice(source="gpt-4o", frame=f, question="which cup?", options=boxes,
                                 chosen=int(rng.integers(len(boxes)))))
        if f % 100 == 99:
            b.advance(f)
        if f + 1 in (FRAMES // 4, FRAMES // 2, FRAMES):
            b.advance(f)
            mem[f + 1] = tracemalloc.get_traced_memory()[0]
    step_s = time.perf_counter() - t0
    peak = tracemalloc.get_traced_memory()[1]
    tracemalloc.stop()
    t1 = time.perf_counter()
    post = b.posterior("Give me the cup I moved")
    query_s = time.perf_counter() - t1

    worst = math.inf
    live = b.tracker.track_ids
    for tid in live:
        worst = min(worst, assert_spd(b.tracker.state_of(int(tid))[1]))
    assert len(live) >= 4 and worst > 1e-6
    ps = [c.p for c in post.candidates]
    assert all(math.isfinite(p) and 0 <= p <= 1 for p in ps) and sum(ps) <= 1 + 1e-9
    assert not np.isnan(post.event_logp).any()

    q1, half, full = mem[FRAMES // 4], mem[FRAMES // 2], mem[FRAMES]
    first, second = half - q1, full - half  # growth over 15 min, then over 30 min
    per_frame = second / (FRAMES // 2)
    print(f"\nsoak: {FRAMES} frames ({n_records} detection records), stepping {step_s:.1f} s "
          f"({FRAMES / step_s:.0f} frames/s under tracemalloc), query {query_s:.1f} s; "
          f"live tracks {len(live)}, min covariance eigenvalue {worst:.3g}; traced memory "
          f"{q1 / 1e6:.1f} MB at 15 min, {half / 1e6:.1f} MB at 30 min, {full / 1e6:.1f} MB at "
          f"60 min (peak {peak / 1e6:.1f} MB), {per_frame:.0f} B/frame over the last 30 min")
    # the belief keeps a history per frame (what the posterior reads), so memory grows linearly:
    # no faster in the second half than in the first, and a bounded cost per frame
    assert second <= 2.0 * first * 1.25 + 1e6
    assert per_frame < 4096
