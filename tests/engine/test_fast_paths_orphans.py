"""attach_orphans worked out for every gap frame at once gives the views of the frame-by-frame
code it replaced (kept here as the reference), on real streams (the bench's table and drift
streams, the test logs) and on random scenes made to have orphans; FrameBoxes.flat's array
path gives the boxes of the per-frame path."""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest
from numpy.typing import NDArray

import g2tr_belief.stitching as stitching
import g2tr_belief.track_store as track_store
from g2tr_belief import Belief, read_log
from g2tr_belief.geometry import box_centre, iou_matrix
from g2tr_belief.history import FrameBoxes, SeenBoxes, TrackView
from g2tr_belief.stitching import StitchParams, _centres_and_size, attach_orphans

DATA = Path(__file__).resolve().parents[1] / "data"


def _attach_orphans_per_frame(views: Sequence[TrackView],
                              frame_boxes: Mapping[int, NDArray[np.float64]],
                              stepped: NDArray[np.int64], fps: float,
                              params: StitchParams | None = None) -> list[TrackView]:
    """attach_orphans as it was: every gap frame in turn, each box against each candidate."""
    p = params or StitchParams()
    if p.attach_sizes <= 0 or not views:
        return list(views)
    win = p.attach_window_s * fps
    seen = SeenBoxes(views)
    shape = [_centres_and_size(v) for v in views]
    claims: dict[int, list[tuple[int, NDArray[np.float64]]]] = {}
    step = np.asarray(stepped, dtype=np.int64)
    gaps: dict[int, list[int]] = {}
    for i, v in enumerate(views):
        sf = v.seen_frames
        if len(sf) < 2:
            continue
        inner = step[(step > sf[0]) & (step < sf[-1])]
        g = inner[~np.isin(inner, sf)]
        if not len(g):
            continue
        k = np.searchsorted(sf, g)
        g = g[(g - sf[k - 1] <= win) | (sf[k] - g <= win)]
        for f in g.tolist():
            gaps.setdefault(f, []).append(i)
    for f in sorted(gaps):
        cand = gaps[f]
        boxes = frame_boxes.get(f)
        if boxes is None or not len(boxes):
            continue
        at, _ = seen.boxes_at(f)
        seen_now = seen.seen_near(f, 0)
        bs = np.asarray(boxes, dtype=np.float64)
        if seen_now.any():
            taken = (iou_matrix(bs, at[seen_now]) >= p.attach_iou).any(axis=1)
            bs = bs[~taken]
        for b in bs:
            c = box_centre(b[None])[0]
            sz = math.sqrt(max(float((b[2] - b[0]) * (b[3] - b[1])), 1e-9))
            best, best_d = None, math.inf
            for i in cand:
                ref = shape[i][1]
                if abs(math.log(max(sz, 1e-6) / max(ref, 1e-6))) > math.log(p.attach_size_ratio):
                    continue
                d = float(np.hypot(*(c - box_centre(at[i][None])[0]))) / max(ref, 1e-6)
                if d <= p.attach_sizes and d < best_d:
                    best, best_d = i, d
            if best is not None:
                claims.setdefault(best, []).append((f, b))
    out = list(views)
    for i, got in claims.items():
        fr = np.array([f for f, _ in got], dtype=np.int64)
        near = np.zeros(len(fr), dtype=bool)
        for k in range(len(fr)):
            near[k] = int(((np.abs(fr - fr[k]) <= win)).sum()) >= p.attach_min
        if not near.any():
            continue
        v = views[i]
        add_f = fr[near]
        add_b = np.stack([b for (_, b), n in zip(got, near, strict=True) if n])
        keep = ~np.isin(v.frames, add_f)
        frames = np.concatenate([v.frames[keep], add_f])
        boxes = np.concatenate([v.boxes[keep], add_b])
        seen_rows = np.concatenate([v.seen[keep], np.ones(len(add_f), dtype=bool)])
        order = np.argsort(frames, kind="stable")
        out[i] = replace(v, frames=frames[order], boxes=boxes[order], seen=seen_rows[order])
    return out


def _assert_same(got: list[TrackView], want: list[TrackView], views: Sequence[TrackView]) -> int:
    """The same views, array for array; returns how many the orphans changed."""
    assert len(got) == len(want)
    changed = 0
    for g, w, v in zip(got, want, views, strict=True):
        assert g.id == w.id
        for f in ("frames", "boxes", "seen"):
            np.testing.assert_array_equal(getattr(g, f), getattr(w, f))
            assert getattr(g, f).dtype == getattr(w, f).dtype
        assert (g is v) == (w is v)
        changed += w is not v
    return changed


class _Both:
    """track_store's attach_orphans replaced by both implementations, compared at every call."""

    def __init__(self) -> None:
        self.calls = self.changed = self.consumed = 0

    def __call__(self, views, frame_boxes, stepped, fps, params=None, *,  # noqa: ANN001, ANN204
                 consume=False):  # noqa: ANN001
        before = list(views)
        want = _attach_orphans_per_frame(before, frame_boxes, stepped, fps, params)
        got = attach_orphans(views, frame_boxes, stepped, fps, params, consume=consume)
        self.changed += _assert_same(got, want, before)
        self.consumed += consume
        self.calls += 1
        return got


@pytest.mark.parametrize("motion,objects,frames,changed,pairs",
                         [("table", 10, 900, 0, 1 << 18), ("table", 30, 600, 1, 1 << 18),
                          ("table", 100, 300, 1, 1 << 18), ("drift", 10, 1500, 1, 1 << 18),
                          ("table", 100, 300, 1, 5000), ("drift", 10, 1500, 1, 500)])
def test_orphans_on_bench_streams_equal_the_per_frame_code(monkeypatch: pytest.MonkeyPatch,
                                                           motion: str, objects: int,
                                                           frames: int, changed: int,
                                                           pairs: int, bench_query) -> None:
    monkeypatch.setattr(stitching, "_PAIRS", pairs)  # below the default: runs of frames
    both = _Both()
    monkeypatch.setattr(track_store, "attach_orphans", both)
    bench_query(objects, frames, motion)
    assert both.calls == 1 and both.changed >= changed  # some streams' views take orphans
    assert both.consumed == 1  # the belief's views give up their list


@pytest.mark.parametrize("name", sorted(p.name for p in DATA.glob("*.jsonl")))
def test_orphans_on_the_test_logs_equal_the_per_frame_code(monkeypatch: pytest.MonkeyPatch,
                                                           name: str) -> None:
    both = _Both()
    monkeypatch.setattr(track_store, "attach_orphans", both)
    Belief.from_log(read_log(DATA / name)).posterior("give me the cup")
    assert both.calls >= 1


def _rub_scene(rng: np.random.Generator, n_obj: int, n_frames: int, step_every: int
               ) -> tuple[list[TrackView], Mapping[int, NDArray[np.float64]], NDArray[np.int64]]:
    """Objects on a grid of integer corners (shared edges, equal boxes, ties in distance),
    missed now and then, with boxes no view took beside them while they are missed (a rub's
    far end), boxes of the views themselves, and clutter."""
    stepped = np.arange(0, n_frames * step_every, step_every, dtype=np.int64)
    pos = rng.integers(2, 30, (n_obj, 2)).astype(float) * 10.0
    size = rng.integers(2, 5, n_obj).astype(float) * 10.0
    rows: dict[int, list[tuple[int, NDArray[np.float64], bool]]] = {k: [] for k in range(n_obj)}
    fb: dict[int, NDArray[np.float64]] = {}
    miss = rng.uniform(0.05, 0.5, n_obj)
    for f in stepped.tolist():
        if rng.random() < 0.02:
            pos[rng.integers(n_obj)] = rng.integers(2, 30, 2) * 10.0
        b = np.concatenate([pos - size[:, None] / 2, pos + size[:, None] / 2], axis=1)
        seen = rng.random(n_obj) >= miss
        out = [b[seen]]
        for k in np.flatnonzero(~seen):  # the missed object's box moved by up to 2 sizes
            if rng.random() < 0.7:
                out.append(b[k] + np.repeat(rng.integers(-4, 5, 2) * size[k] / 4, 2)
                           * rng.choice([1.0, 1.3, 0.5], 4))
        if rng.random() < 0.3:
            xy = rng.integers(0, 300, 2).astype(float)
            out.append(np.concatenate([xy, xy + rng.integers(5, 60, 2)])[None])
        for k in range(n_obj):
            rows[k].append((f, b[k], bool(seen[k])))
        fb[f] = np.concatenate([np.reshape(o, (-1, 4)) for o in out])
    views = [TrackView(id=k, frames=np.array([r[0] for r in rs], dtype=np.int64),
                       boxes=np.array([r[1] for r in rs]), seen=np.array([r[2] for r in rs]))
             for k, rs in rows.items()]
    return views, fb, stepped


@pytest.mark.parametrize("pairs", [1 << 18, 16, 300])
def test_orphans_on_random_scenes_equal_the_per_frame_code(rng: np.random.Generator,
                                                           monkeypatch: pytest.MonkeyPatch,
                                                           pairs: int) -> None:
    # pairs: a pass's most pairs (below the default: runs of frames, boxes sorted by x)
    monkeypatch.setattr(stitching, "_PAIRS", pairs)
    changed = 0
    for trial in range(60):
        n_obj, n_frames = int(rng.integers(1, 9)), int(rng.integers(2, 160))
        views, plain, stepped = _rub_scene(rng, n_obj, n_frames, int(rng.integers(1, 3)))
        fb = FrameBoxes()
        for f in sorted(plain):
            fb.append(f, plain[f])
        params = StitchParams(attach_sizes=float(rng.choice([0.5, 1.5, 3.0])),
                              attach_size_ratio=float(rng.choice([1.2, 1.4, 2.0])),
                              attach_window_s=float(rng.choice([0.3, 1.0, 2.5])),
                              attach_min=int(rng.integers(1, 4)),
                              attach_iou=float(rng.choice([0.0, 0.3, 0.5, 0.9])))
        fps = float(rng.choice([10.0, 29.97, 30.0]))
        if trial % 5 == 0:  # frames stepped twice, or out of order
            stepped = rng.permutation(np.concatenate([stepped, stepped[::3]]))
        if trial % 7 == 0 and len(stepped) > 4:  # a stepped frame without boxes
            fb2: Mapping[int, NDArray[np.float64]] = {
                f: b for f, b in plain.items() if f != int(stepped[2])}
        else:
            fb2 = fb if trial % 2 else plain
        got = attach_orphans(views, fb2, stepped, fps, params)
        want = _attach_orphans_per_frame(views, fb2, stepped, fps, params)
        changed += _assert_same(got, want, views)
    assert changed > 20  # the scenes do have orphans that views take


def test_frame_boxes_flat_equals_the_per_frame_boxes(rng: np.random.Generator) -> None:
    fb = FrameBoxes()
    frames = np.cumsum(rng.integers(1, 4, 3000))
    for f in frames.tolist():
        fb.append(f, rng.uniform(0, 100, (int(rng.integers(0, 4)), 4)))
    for _ in range(30):
        q = np.unique(rng.integers(0, int(frames[-1]) + 20, int(rng.integers(0, 400))))
        got_b, got_i = fb.flat(q)
        want = [(i, fb[f]) for i, f in enumerate(q.tolist()) if f in fb and len(fb[f])]
        if not want:
            assert len(got_b) == len(got_i) == 0
            continue
        np.testing.assert_array_equal(got_b, np.concatenate([b for _, b in want]))
        np.testing.assert_array_equal(got_i, np.repeat([i for i, _ in want],
                                                       [len(b) for _, b in want]))
    all_b, all_i = fb.flat(frames)
    assert len(all_b) == sum(len(fb[f]) for f in frames.tolist())
    assert FrameBoxes().flat(np.arange(3))[0].shape == (0, 4)
