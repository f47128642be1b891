"""The hour-long query's speed-ups give the numbers of the code they replace (kept here as the
reference): stitching's pairs read at once (far-apart pairs, short views' hand-over distances
in one pass, long views' rows bounded by blocks) and the event posterior's grouping of
segments, on real streams (the bench's table and drift streams, the test logs) and on random
inputs."""

from __future__ import annotations

import math
from collections.abc import Sequence, Set
from pathlib import Path

import numpy as np
import pytest
from numpy.typing import NDArray

import g2tr_belief.track_store as track_store
from g2tr_belief import Belief, read_log
from g2tr_belief.history import TrackView
from g2tr_belief.interaction import Segment
from g2tr_belief.posterior import _event_groups, _one_event
from g2tr_belief.stitching import (
    StitchParams,
    _centres_and_size,
    _class_sim,
    _far_apart,
    _frame_bitsets,
    merge_views,
    stitch_tracks,
)

DATA = Path(__file__).resolve().parents[1] / "data"


def _handover_distance_all_rows(a: TrackView, b: TrackView, max_size_ratio: float = 1.6,
                       shape: Sequence[tuple[NDArray[np.float64], float]] | None = None) -> float:
    """_handover_distance as it was: every row of ``a`` measured."""
    fa, fb = a.seen_frames, b.seen_frames
    (ca, sa), (cb, sb) = shape if shape is not None else (_centres_and_size(a),
                                                          _centres_and_size(b))
    if abs(math.log(max(sa, 1e-6) / max(sb, 1e-6))) > math.log(max_size_ratio):
        return math.inf  # clearly different sizes
    idx = np.clip(np.searchsorted(fb, fa), 0, len(fb) - 1)
    prev = np.clip(idx - 1, 0, len(fb) - 1)
    near = np.where(np.abs(fb[idx] - fa) <= np.abs(fb[prev] - fa), idx, prev)
    d = np.linalg.norm(ca - cb[near], axis=1) / max(0.5 * (sa + sb), 1e-6)
    return float(d.min())


def _stitch_tracks_pair_by_pair(tracks: Sequence[TrackView], params: StitchParams | None = None,
                  apart: Set[frozenset[int]] = frozenset()
                  ) -> tuple[list[TrackView], dict[int, int]]:
    """stitch_tracks as it was: every pair in a Python loop, each measured in full."""
    p = params or StitchParams()
    n = len(tracks)
    seen_sets = _frame_bitsets(tracks)
    pairs: list[tuple[float, int, int]] = []
    shape: dict[int, tuple[NDArray[np.float64], float]] = {}
    extent: dict[int, tuple[NDArray[np.float64], NDArray[np.float64]] | None] = {}
    for i in range(n):
        for j in range(i + 1, n):
            if (seen_sets[i] & seen_sets[j]).bit_count() > p.max_shared_frames:
                continue
            if apart and frozenset((tracks[i].id, tracks[j].id)) in apart:
                continue
            if _class_sim(tracks[i], tracks[j]) < p.min_class_similarity:
                continue
            for k in (i, j):
                if k not in shape:
                    shape[k] = _centres_and_size(tracks[k])
                    c = shape[k][0]
                    extent[k] = (c.min(axis=0), c.max(axis=0)) if len(c) else None
            if _far_apart(extent[i], extent[j], shape[i][1], shape[j][1], p.max_gap_size):
                continue  # every pair of their centres is farther apart than the gap
            d = _handover_distance_all_rows(tracks[i], tracks[j], p.max_size_ratio,
                                               (shape[i], shape[j]))
            if d <= p.max_gap_size:
                pairs.append((d, i, j))
    parent = list(range(n))
    members = {i: {i} for i in range(n)}

    def find(i: int) -> int:
        while parent[i] != i:
            parent[i] = parent[parent[i]]
            i = parent[i]
        return i

    for _, i, j in sorted(pairs):
        ri, rj = find(i), find(j)
        if ri == rj:
            continue
        # a join must keep every pair inside the group never seen together
        shared = sum((seen_sets[a] & seen_sets[b]).bit_count() for a in members[ri]
                     for b in members[rj])
        if shared > p.max_shared_frames or (apart and any(
                frozenset((tracks[a].id, tracks[b].id)) in apart
                for a in members[ri] for b in members[rj])):
            continue
        parent[rj] = ri
        members[ri] |= members.pop(rj)
    out: list[TrackView] = []
    ids: dict[int, int] = {}
    for _root, group in sorted(members.items()):
        parts = [tracks[k] for k in sorted(group)]
        v = parts[0] if len(parts) == 1 else merge_views(parts)
        out.append(v)
        for k in group:
            ids[tracks[k].id] = v.id
    out.sort(key=lambda v: v.id)
    return out, ids


def _assert_same(got: tuple[list[TrackView], dict[int, int]],
                 want: tuple[list[TrackView], dict[int, int]]) -> int:
    """The same stitched views and id map; returns how many views were joins."""
    assert got[1] == want[1]
    assert [v.id for v in got[0]] == [v.id for v in want[0]]
    for g, w in zip(got[0], want[0], strict=True):
        for f in ("frames", "boxes", "seen"):
            np.testing.assert_array_equal(getattr(g, f), getattr(w, f))
        assert g.class_logp == w.class_logp and g.colors == w.colors
        assert g.unlisted_logp == w.unlisted_logp
    return sum(1 for v in want[1].values()) - len(want[0])


class _Both:
    """track_store's stitch_tracks replaced by both implementations, compared at every call."""

    def __init__(self) -> None:
        self.calls = self.joined = self.long = self.consumed = 0

    def __call__(self, tracks, params=None, apart=frozenset(), *,  # noqa: ANN001, ANN204
                 consume=False):  # noqa: ANN001
        want = _stitch_tracks_pair_by_pair(list(tracks), params, apart)
        self.long += sum(tv.n_seen >= 512 for tv in tracks)
        got = stitch_tracks(tracks, params, apart, consume=consume)
        self.joined += _assert_same(got, want)
        if consume:  # the list given up: every entry spent
            assert all(t is None for t in tracks)
            self.consumed += 1
        self.calls += 1
        return got


@pytest.mark.parametrize("motion,objects,frames", [("table", 10, 2000), ("table", 30, 600),
                                                   ("table", 100, 300), ("drift", 10, 1500)])
def test_stitching_on_bench_streams_equals_the_pair_loop(monkeypatch: pytest.MonkeyPatch,
                                                         motion: str, objects: int,
                                                         frames: int, bench_query) -> None:
    both = _Both()
    monkeypatch.setattr(track_store, "stitch_tracks", both)
    bench_query(objects, frames, motion)
    assert both.calls == 1 and both.consumed == 1  # the belief's views give up their list
    assert both.long > 0 or frames < 512  # long views: the bounded blocks were read


@pytest.mark.parametrize("name", sorted(p.name for p in DATA.glob("*.jsonl")))
def test_stitching_on_the_test_logs_equals_the_pair_loop(monkeypatch: pytest.MonkeyPatch,
                                                         name: str) -> None:
    both = _Both()
    monkeypatch.setattr(track_store, "stitch_tracks", both)
    Belief.from_log(read_log(DATA / name)).posterior("give me the cup")
    assert both.calls >= 1


def _fragments(rng: np.random.Generator, n_obj: int, n_frames: int) -> list[TrackView]:
    """Objects on integer grid positions (ties in distance), each cut into fragments that hand
    over with small gaps, some long (more than 512 sightings), a few seen together with
    another, some unseen now and then, with class evidence."""
    out: list[TrackView] = []
    tid = 0
    for _ in range(n_obj):
        pos = rng.integers(0, 20, 2).astype(float) * 10.0
        size = float(rng.choice([10.0, 20.0, 30.0]))
        cuts = np.sort(rng.choice(np.arange(1, n_frames), int(rng.integers(0, 5)), replace=False))
        edges = [0, *cuts.tolist(), n_frames]
        for a, b in zip(edges[:-1], edges[1:], strict=True):
            a = max(a - int(rng.integers(0, 3)), 0)  # a frame or two shared now and then
            fr = np.arange(a, b)
            walk = np.cumsum(rng.integers(-1, 2, (len(fr), 2)), axis=0) * rng.choice([0.0, 1.0, 5.0])
            c = pos + walk
            boxes = np.concatenate([c - size / 2, c + size / 2], axis=1)
            seen = rng.random(len(fr)) >= rng.choice([0.0, 0.1, 0.6])
            if not seen.any():
                seen[0] = True
            cls = {} if rng.random() < 0.3 else {str(rng.choice(["cup", "bowl"])): math.log(0.8)}
            out.append(TrackView(id=tid, frames=fr.astype(np.int64), boxes=boxes, seen=seen,
                                 class_logp=cls, unlisted_logp=math.log(0.2) if cls else -math.inf))
            tid += 1
            pos = pos + rng.integers(-2, 3, 2) * size / 2
    return out


def test_stitching_on_random_fragments_equals_the_pair_loop(rng: np.random.Generator) -> None:
    joined = 0
    for trial in range(30):
        tracks = _fragments(rng, int(rng.integers(1, 6)),
                            int(rng.choice([40, 300, 1400])))
        params = StitchParams(max_gap_size=float(rng.choice([0.3, 1.0, 3.0])),
                              max_size_ratio=float(rng.choice([1.2, 1.6])))
        ids = [t.id for t in tracks]
        apart: Set[frozenset[int]] = frozenset(
            {frozenset((ids[0], ids[-1]))}) if trial % 3 == 0 and len(ids) > 1 else frozenset()
        joined += _assert_same(stitch_tracks(tracks, params, apart),
                               _stitch_tracks_pair_by_pair(tracks, params, apart))
    assert joined > 10


def _segments(rng: np.random.Generator, n: int, n_frames: int) -> list[Segment]:
    out = []
    for _ in range(n):
        a = int(rng.integers(-5, n_frames + 5))
        out.append(Segment(track=int(rng.integers(0, 4)), start=a, end=a + int(rng.integers(0, 40)),
                           kind=str(rng.choice(["move", "appear", "vanish"]))))
    return out


def _groups_loop(n_frames: int, segs: Sequence[Segment], order: Sequence[int], overlap: float,
                 handover: int) -> list[list[int]]:
    """The event posterior's grouping as it was: each segment against each leader in turn."""
    groups: list[list[int]] = []
    for i in order:
        for g in groups:
            if _one_event(n_frames, segs[g[0]], segs[i], overlap, handover):
                g.append(i)
                break
        else:
            groups.append([i])
    return groups


def test_event_groups_equal_the_leader_loop(rng: np.random.Generator) -> None:
    for _ in range(300):
        n_frames = int(rng.integers(1, 400))
        segs = _segments(rng, int(rng.integers(0, 60)), n_frames)
        order = rng.permutation(len(segs)).tolist()
        overlap = float(rng.choice([0.0, 0.25, 0.5, 1.0]))
        handover = int(rng.integers(0, 8))
        assert _event_groups(n_frames, segs, order, overlap, handover) == \
            _groups_loop(n_frames, segs, order, overlap, handover)


def test_handover_batch_in_small_passes_equals_each_pair(rng: np.random.Generator) -> None:
    from g2tr_belief.stitching import _handover_batch

    for _ in range(20):
        tracks = _fragments(rng, int(rng.integers(1, 5)), int(rng.choice([40, 300])))
        shape = [_centres_and_size(t) for t in tracks]
        pairs = [(i, j) for i in range(len(tracks)) for j in range(i + 1, len(tracks))
                 if abs(math.log(shape[i][1] / shape[j][1])) <= math.log(1.6)]
        want = [_handover_distance_all_rows(tracks[i], tracks[j], 1.6, (shape[i], shape[j]))
                for i, j in pairs]
        for rows in (1, 7, 1 << 18):
            assert _handover_batch(tracks, shape, pairs, max_rows=rows) == want
