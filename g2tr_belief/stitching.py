"""Offline tracklet stitching: fragments of one object joined into one history.

An online tracker splits an object into several tracks when it moves faster than predicted (a
cloth rubbed back and forth, a cup swung to pour) or when it reappears where re-identification
failed. On a recorded video the whole past is known, so fragments can be joined afterwards: two
tracks of the same class that were **never seen in the same frame** and whose boxes are close at
the frames where one hands over to the other are one object. Tracks seen together are never
joined, so identical objects side by side (a shell game) stay apart. Boxes no track took that
lie beside a track unseen at their frame (the far end of a rub, whose tentative tracks died) are
given to it (:func:`attach_orphans`).
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence, Set
from dataclasses import dataclass, replace
from typing import cast

import numpy as np
from numpy.typing import NDArray

from .geometry import box_centre, box_size
from .history import FrameBoxes, TrackView, _ranges

__all__ = ["StitchParams", "stitch_tracks", "merge_views", "split_jumps", "attach_orphans"]


@dataclass(frozen=True, slots=True)
class StitchParams:
    """When fragments are one object (object sizes: median square root of box area, px)."""

    max_shared_frames: int = 1  # seen together in more frames than this: two objects
    max_gap_size: float = 1.0  # centre distance at hand-over, in object sizes
    min_class_similarity: float = 0.3  # sum_c p_a(c) p_b(c) below this: different classes
    max_jump_sizes: float = 2.5  # between two sightings close in time, a longer jump is two objects
    jump_window_s: float = 0.5  # s: sightings this close in time are "close in time"
    max_size_ratio: float = 1.6  # median sizes further apart than this ratio: two objects
    # sizes per second: faster than this between two sightings of one single-object run, the
    # run jumped to another object (a hand moves a table object at up to ~1 m/s, some 12 sizes
    # of an 8 cm object; the like-paper corpus's runs move their own object at most 8.8/s)
    run_max_speed: float = 12.0
    # a faster step of one run is still its object when the steps either side of it (of the
    # same run) moved at nearly its velocity: their velocity vectors within run_smooth of its
    # speed (a small ball swung across the table accelerates and slows over several frames;
    # a run that jumps to another object moves at its speed for one step only)
    run_smooth: float = 0.5
    # boxes no view took, beside a view unseen then (an object rubbed back and forth faster
    # than the tracker's motion model follows: its far sightings start tentative tracks that
    # die): within attach_sizes of its sizes of its last seen box, its size within
    # attach_size_ratio, between two of its sightings and within attach_window_s of one, and
    # at least attach_min of them within attach_window_s of each other; 0 turns it off
    attach_sizes: float = 1.5
    attach_size_ratio: float = 1.4
    attach_window_s: float = 1.0
    attach_min: int = 2
    attach_iou: float = 0.5  # a box at this IoU with a view seen at its frame is that view's


def split_jumps(tv: TrackView, fps: float, params: StitchParams | None = None,
                next_id: int = 0, runs: NDArray[np.int64] | None = None) -> list[TrackView]:
    """Split a track where it jumps farther than ``max_jump_sizes`` object sizes between two
    sightings less than ``jump_window_s`` apart: a tracker that handed one object's track to
    another, not an object that flew. The first piece keeps the id; the others get ``next_id``,
    ``next_id + 1``, ...

    ``runs`` (one per seen frame, -1 for none): the single-object run each sighting came from.
    Two sightings of one run are cut apart only when the move between them is faster than an
    object is carried (``run_max_speed``): otherwise the run followed one object between them,
    which is better evidence than the jump's length (the run may have skipped frames), and
    only when the steps either side of it did not move at nearly its velocity (``run_smooth``):
    an object swung fast speeds up and slows down over several steps, a run that jumped to
    another object moves that fast for one step."""
    p = params or StitchParams()
    f, b = tv.seen_frames, tv.seen_boxes
    if len(f) < 2:
        return [tv]
    c = box_centre(b)
    size = np.sqrt(np.prod(box_size(b), axis=1))
    step = np.linalg.norm(np.diff(c, axis=0), axis=1) / np.maximum(
        np.minimum(size[1:], size[:-1]), 1.0)
    jump = (step > p.max_jump_sizes) & (np.diff(f) <= p.jump_window_s * fps)
    if runs is not None:
        same = (runs[1:] == runs[:-1]) & (runs[1:] >= 0)
        speed = step * fps / np.maximum(np.diff(f), 1)
        fast = speed > p.run_max_speed
        if fast.any() and len(step) >= 3:
            fast &= ~_smooth_steps(c, f, size, same, speed, p.run_smooth, fps)
        jump = np.where(same, fast, jump)
    cut = np.flatnonzero(jump)
    if len(cut) == 0:
        return [tv]
    edges = [int(tv.frames[0])] + [int(f[k + 1]) for k in cut] + [int(tv.frames[-1]) + 1]
    out = []
    # each piece's rows are one slice of the increasing frames
    cuts_at = np.searchsorted(tv.frames, edges, side="left").tolist()
    for n, (i0, i1) in enumerate(zip(cuts_at[:-1], cuts_at[1:], strict=True)):
        if i1 <= i0 or not tv.seen[i0:i1].any():
            continue
        out.append(TrackView(id=tv.id if n == 0 else next_id + n - 1, frames=tv.frames[i0:i1],
                             boxes=tv.boxes[i0:i1], seen=tv.seen[i0:i1], class_logp=tv.class_logp,
                             unlisted_logp=tv.unlisted_logp,
                             colors=tv.colors, origin=tv.id))
    return out


def _smooth_steps(c: NDArray[np.float64], f: NDArray[np.int64], size: NDArray[np.float64],
                  same: NDArray[np.bool_], speed: NDArray[np.float64], tol: float,
                  fps: float) -> NDArray[np.bool_]:
    """For each step between consecutive sightings: whether both steps beside it are of the
    same run and their velocities (sizes/s, vectors) lie within ``tol`` of its speed of its
    own velocity (the object accelerated into the step and out of it: no jump)."""
    dt = np.maximum(np.diff(f), 1).astype(np.float64) / fps
    scale = np.maximum(np.minimum(size[1:], size[:-1]), 1.0)
    v = np.diff(c, axis=0) / (scale * dt)[:, None]
    ok = np.zeros(len(v), dtype=bool)
    d_prev = np.linalg.norm(v[1:-1] - v[:-2], axis=1)
    d_next = np.linalg.norm(v[1:-1] - v[2:], axis=1)
    ok[1:-1] = same[:-2] & same[2:] & (d_prev <= tol * speed[1:-1]) & \
        (d_next <= tol * speed[1:-1])
    return ok


def _class_sim(a: TrackView, b: TrackView) -> float:
    if not a.class_logp or not b.class_logp:
        return 1.0
    return float(sum(a.class_p(c) * b.class_p(c) for c in a.class_logp))


def _handover_distance(a: TrackView, b: TrackView, max_size_ratio: float = 1.6,
                       shape: Sequence[tuple[NDArray[np.float64], float]] | None = None,
                       within: float | None = None, strict_b: bool = False,
                       blocks: tuple[NDArray[np.float64], NDArray[np.float64]] | None = None
                       ) -> float:
    """Smallest centre distance, in sizes, between a seen box of ``a`` and the nearest-in-time
    seen box of ``b``, over the frames where the sighting switches between them.

    ``shape``: each view's seen centres and median size (:func:`_centres_and_size`) taken
    beforehand, ``a``'s then ``b``'s. ``within``: only a distance up to it is wanted (a longer
    one may come back as any value above it), with ``strict_b`` (``b``'s seen frames strictly
    increasing) and ``blocks`` (:func:`_centre_blocks` of ``a``'s centres) for a long ``a``."""
    fa, fb = a.seen_frames, b.seen_frames
    (ca, sa), (cb, sb) = shape if shape is not None else (_centres_and_size(a),
                                                          _centres_and_size(b))
    if abs(math.log(max(sa, 1e-6) / max(sb, 1e-6))) > math.log(max_size_ratio):
        return math.inf  # clearly different sizes
    scale = max(0.5 * (sa + sb), 1e-6)
    if within is not None and len(fa) >= 2 * _BLOCK and strict_b:
        return _handover_within(fa, ca, fb, cb, scale, within, blocks)
    idx = np.clip(np.searchsorted(fb, fa), 0, len(fb) - 1)
    prev = np.clip(idx - 1, 0, len(fb) - 1)
    near = np.where(np.abs(fb[idx] - fa) <= np.abs(fb[prev] - fa), idx, prev)
    d = np.linalg.norm(ca - cb[near], axis=1) / scale
    return float(d.min())


def _handover_batch(tracks: Sequence[TrackView],
                    shape: Sequence[tuple[NDArray[np.float64], float]],
                    pairs: Sequence[tuple[int, int]], max_rows: int = 1 << 18) -> list[float]:
    """:func:`_handover_distance` of each pair ``(i, j)`` of ``tracks`` (both seen, sizes
    within the ratio), every row of every pair at once (up to ``max_rows`` rows a pass): the
    same arithmetic row by row, so the same numbers."""
    if not pairs:
        return []
    n_seen = np.array([tv.n_seen for tv in tracks], dtype=np.int64)
    off = np.zeros(len(tracks) + 1, dtype=np.int64)
    np.cumsum(n_seen, out=off[1:])
    used = sorted({k for ij in pairs for k in ij})
    frames = np.zeros(int(off[-1]), dtype=np.int64)
    cent = np.zeros((int(off[-1]), 2))
    for k in used:
        frames[off[k]:off[k + 1]] = tracks[k].seen_frames
        cent[off[k]:off[k + 1]] = shape[k][0]
    fmin = int(min(int(tracks[k].seen_frames[0]) for k in used))
    span = int(max(int(tracks[k].seen_frames[-1]) for k in used)) - fmin + 2
    owner = np.repeat(np.arange(len(tracks), dtype=np.int64), n_seen)
    key = owner * span + (frames - fmin)  # increasing: by track, then frame
    pi = np.array([i for i, _ in pairs], dtype=np.int64)
    pj = np.array([j for _, j in pairs], dtype=np.int64)
    scale = np.maximum(0.5 * (np.array([shape[i][1] for i, _ in pairs])
                              + np.array([shape[j][1] for _, j in pairs])), 1e-6)
    out: list[float] = []
    rows_a = n_seen[pi]
    ends = np.cumsum(rows_a)
    start = 0
    while start < len(pairs):
        stop = max(int(np.searchsorted(ends, (ends[start - 1] if start else 0) + max_rows,
                                       side="right")), start + 1)
        a, b, la = pi[start:stop], pj[start:stop], rows_a[start:stop]
        q = np.repeat(np.arange(stop - start), la)
        r = _ranges(off[a], off[a] + la)
        fa, bq = frames[r], b[q]
        lb = n_seen[bq]
        idx = np.clip(np.searchsorted(key, bq * span + (fa - fmin)) - off[bq], 0, lb - 1)
        prev = np.clip(idx - 1, 0, lb - 1)
        fb_idx, fb_prev = frames[off[bq] + idx], frames[off[bq] + prev]
        near = np.where(np.abs(fb_idx - fa) <= np.abs(fb_prev - fa), idx, prev)
        d = np.linalg.norm(cent[r] - cent[off[bq] + near], axis=1) / scale[start:stop][q]
        first = np.concatenate([[0], np.cumsum(la)[:-1]])
        out.extend(np.minimum.reduceat(d, first).tolist())
        start = stop
    return out


_BLOCK = 256  # rows of a long view's seen centres bounded together (_handover_within)


def _centre_blocks(c: NDArray[np.float64]) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """The box bounding each run of ``_BLOCK`` centres (the last run shorter): min and max
    corners, (nb, 2) each (NaN where a centre of the run is NaN)."""
    at = np.arange(0, len(c), _BLOCK)
    return np.minimum.reduceat(c, at, axis=0), np.maximum.reduceat(c, at, axis=0)


def _handover_within(fa: NDArray[np.int64], ca: NDArray[np.float64], fb: NDArray[np.int64],
                     cb: NDArray[np.float64], scale: float, within: float,
                     blocks: tuple[NDArray[np.float64], NDArray[np.float64]]) -> float:
    """:func:`_handover_distance`'s minimum where it is at most ``within``, else a value above
    ``within`` (``inf`` or a distance of some rows): ``b``'s frames strictly increasing.

    The rows of ``a`` up to ``b``'s first frame are nearest in time to ``b``'s first box, those
    from its last frame on to its last box; of those, the runs of ``_BLOCK`` rows whose
    bounding box lies farther than ``within`` sizes from that box (a margin of 1e-9 of it) are
    left out, and the rows left are measured as :func:`_handover_distance` measures them, so
    the same numbers."""
    n = len(fa)
    i0 = int(np.searchsorted(fa, fb[0], side="right"))  # rows [0, i0): nearest b's first
    i1 = max(int(np.searchsorted(fa, fb[-1], side="left")), i0)  # [i1, n): b's last
    lo, hi = blocks
    parts: list[NDArray[np.float64]] = []
    if i1 > i0:  # rows within b's time: measured as they are
        f = fa[i0:i1]
        idx = np.clip(np.searchsorted(fb, f), 0, len(fb) - 1)
        prev = np.clip(idx - 1, 0, len(fb) - 1)
        near = np.where(np.abs(fb[idx] - f) <= np.abs(fb[prev] - f), idx, prev)
        parts.append(np.linalg.norm(ca[i0:i1] - cb[near], axis=1) / scale)
    for r0, r1, q in ((0, i0, cb[0]), (i1, n, cb[-1])):
        if r1 <= r0:
            continue
        k0, k1 = -(-r0 // _BLOCK), r1 // _BLOCK  # the whole blocks inside [r0, r1)
        if r1 == n:
            k1 = len(lo)  # the last block, however short, ends at n
        rows = [np.arange(r0, min(k0 * _BLOCK, r1))]
        if k1 > k0:
            g = np.maximum(np.maximum(lo[k0:k1] - q, q - hi[k0:k1]), 0.0)
            gap = np.hypot(g[:, 0], g[:, 1]) * (1.0 - 1e-9) / scale
            for k in (k0 + np.flatnonzero(~(gap > within))).tolist():
                rows.append(np.arange(k * _BLOCK, min((k + 1) * _BLOCK, n)))
        rows.append(np.arange(max(k1 * _BLOCK, k0 * _BLOCK, r0), r1))
        r = np.concatenate(rows)
        if len(r):
            parts.append(np.linalg.norm(ca[r] - q, axis=1) / scale)
    d = np.concatenate(parts) if parts else np.zeros(0)
    return float(d.min()) if len(d) else math.inf


def _far_apart(ea: tuple[NDArray[np.float64], NDArray[np.float64]] | None,
               eb: tuple[NDArray[np.float64], NDArray[np.float64]] | None,
               sa: float, sb: float, max_gap: float) -> bool:
    """Whether every centre of one view lies farther than ``max_gap`` sizes from every centre
    of the other, read off the boxes bounding their centres (``ea``, ``eb``: min and max
    corners): then :func:`_handover_distance` exceeds ``max_gap`` too. The gap between the
    bounding boxes is at most any centre pair's distance; a margin of 1e-9 of it keeps
    rounding from deciding a pair at the threshold (such a pair is measured)."""
    if ea is None or eb is None:
        return False
    gx = max(float(ea[0][0] - eb[1][0]), float(eb[0][0] - ea[1][0]), 0.0)
    gy = max(float(ea[0][1] - eb[1][1]), float(eb[0][1] - ea[1][1]), 0.0)
    return math.hypot(gx, gy) * (1.0 - 1e-9) / max(0.5 * (sa + sb), 1e-6) > max_gap


def _centres_and_size(v: TrackView) -> tuple[NDArray[np.float64], float]:
    """The seen boxes' centres (S, 2) and their median size (square root of area), px."""
    return (box_centre(v.seen_boxes),
            float(np.median(np.sqrt(np.prod(box_size(v.seen_boxes), axis=1)))))


def merge_views(parts: Sequence[TrackView]) -> TrackView:
    """One view from fragments: the union of their rows (seen rows win a shared frame), class and
    colour evidence weighted by how often each fragment was seen."""
    frames = np.concatenate([p.frames for p in parts])
    boxes = np.concatenate([p.boxes for p in parts])
    seen = np.concatenate([p.seen for p in parts])
    order = np.lexsort((~seen, frames))  # by frame, seen rows first
    frames, boxes, seen = frames[order], boxes[order], seen[order]
    keep = np.ones(len(frames), dtype=bool)
    keep[1:] = frames[1:] != frames[:-1]
    frames, boxes, seen = frames[keep], boxes[keep], seen[keep]
    w = np.array([max(p.n_seen, 1) for p in parts], dtype=np.float64)
    w /= w.sum()
    cls: dict[str, float] = {}
    col: dict[str, float] = {}
    for wi, p in zip(w, parts, strict=True):
        for c in p.class_logp:
            cls[c] = cls.get(c, 0.0) + wi * p.class_p(c)
        for c, v in p.colors.items():
            col[c] = col.get(c, 0.0) + wi * v
    # the class: the parts' distributions mixed by sightings, over the parts that have one
    # (each sums to one with its unlisted classes; a part with no label says nothing)
    wl = sum(wi for wi, p in zip(w, parts, strict=True) if p.class_logp)
    unl = sum(wi * math.exp(p.unlisted_logp) for wi, p in zip(w, parts, strict=True)
              if p.class_logp)
    listed = set(cls)
    for wi, p in zip(w, parts, strict=True):  # words a part never had are unlisted to it
        if p.class_logp:
            for c in listed - set(p.class_logp):
                cls[c] += wi * math.exp(p.unlisted_logp)
    z = sum(cls.values())
    keep_unl = wl > 0 and unl > 0
    norm = wl if keep_unl else z
    return TrackView(id=min(p.id for p in parts), frames=frames, boxes=boxes, seen=seen,
                     class_logp={c: math.log(v / norm) for c, v in cls.items() if v > 0}
                     if z else {}, colors=col,
                     unlisted_logp=math.log(unl / wl) if keep_unl else -math.inf)


def _frame_bitsets(tracks: Sequence[TrackView]) -> list[int]:
    """Each track's seen frames as the bits of one integer (bit ``f`` for frame ``f``): frames
    two tracks share are then one ``&`` and a bit count, not a set intersection."""
    top = max((int(tv.seen_frames[-1]) for tv in tracks if len(tv.seen_frames)), default=0)
    out = []
    for tv in tracks:
        bits = np.zeros(top + 1, dtype=bool)
        bits[tv.seen_frames] = True
        out.append(int.from_bytes(np.packbits(bits, bitorder="little").tobytes(), "little"))
    return out


def stitch_tracks(tracks: Sequence[TrackView], params: StitchParams | None = None,
                  apart: Set[frozenset[int]] = frozenset(), *, consume: bool = False
                  ) -> tuple[list[TrackView], dict[int, int]]:
    """Join fragments; returns the views and a map from every original id to its stitched id.

    ``apart``: pairs of track ids known to be two objects whatever their sightings say (two
    single-object runs that followed them at the same time, looking at different frames).
    ``consume``: ``tracks`` is a list the caller gives up: its entries are set to ``None`` as
    the joined views are made, so that each fragment's arrays are freed once its join is made
    (an hour's views are about 90 MB; a copy of them all beside them was the query's peak)."""
    p = params or StitchParams()
    n = len(tracks)
    seen_sets = _frame_bitsets(tracks)
    # each track's first and last seen frame: tracks whose spans do not meet share no frame
    first = [tv.first_seen if tv.n_seen else 0 for tv in tracks]
    last = [tv.last_seen if tv.n_seen else -1 for tv in tracks]

    def shared_frames(i: int, j: int) -> int:
        if first[i] > last[j] or first[j] > last[i]:
            return 0
        return (seen_sets[i] & seen_sets[j]).bit_count()

    pairs: list[tuple[float, int, int]] = []
    shape = [_centres_and_size(tv) for tv in tracks]
    blocks: dict[int, tuple[NDArray[np.float64], NDArray[np.float64]]] = {}
    strict = [bool((np.diff(tv.seen_frames) > 0).all()) for tv in tracks]
    # pairs whose centres are all farther apart than the gap (:func:`_far_apart`, read for
    # every pair at once, with a wider margin) are never measured: their hand-over distance
    # exceeds the gap too
    nan2 = np.full(2, np.nan)
    lo = np.array([c.min(axis=0) if len(c) else nan2 for c, _ in shape]).reshape(n, 2)
    hi = np.array([c.max(axis=0) if len(c) else nan2 for c, _ in shape]).reshape(n, 2)
    sz = np.array([s for _, s in shape])
    g = np.maximum(np.maximum(lo[:, None] - hi[None], lo[None] - hi[:, None]), 0.0)
    far = np.hypot(g[..., 0], g[..., 1]) * (1.0 - 2e-9) / np.maximum(
        0.5 * (sz[:, None] + sz[None]), 1e-6) > p.max_gap_size
    batch: list[tuple[int, int]] = []  # short first views: measured together below
    log_ratio = math.log(p.max_size_ratio)
    for i, j in zip(*np.nonzero(np.triu(~far, 1)), strict=True):
        i, j = int(i), int(j)
        if shared_frames(i, j) > p.max_shared_frames:
            continue
        if apart and frozenset((tracks[i].id, tracks[j].id)) in apart:
            continue
        if _class_sim(tracks[i], tracks[j]) < p.min_class_similarity:
            continue
        if tracks[i].n_seen >= 2 * _BLOCK and strict[j]:
            if i not in blocks:
                blocks[i] = _centre_blocks(shape[i][0])
            d = _handover_distance(tracks[i], tracks[j], p.max_size_ratio,
                                   (shape[i], shape[j]), within=p.max_gap_size,
                                   strict_b=True, blocks=blocks[i])
        elif tracks[i].n_seen and tracks[j].n_seen:
            sa, sb = shape[i][1], shape[j][1]
            if not abs(math.log(max(sa, 1e-6) / max(sb, 1e-6))) > log_ratio:
                batch.append((i, j))
            continue
        else:
            d = _handover_distance(tracks[i], tracks[j], p.max_size_ratio, (shape[i], shape[j]))
        if d <= p.max_gap_size:
            pairs.append((d, i, j))
    for (i, j), d in zip(batch, _handover_batch(tracks, shape, batch), strict=True):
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
        # a join must keep every pair inside the group never seen together (the count
        # stops once it is over)
        shared = 0
        for a in members[ri]:
            for b in members[rj]:
                shared += shared_frames(a, b)
                if shared > p.max_shared_frames:
                    break
            if shared > p.max_shared_frames:
                break
        if shared > p.max_shared_frames or (apart and any(
                frozenset((tracks[a].id, tracks[b].id)) in apart
                for a in members[ri] for b in members[rj])):
            continue
        parent[rj] = ri
        members[ri] |= members.pop(rj)
    out: list[TrackView] = []
    ids: dict[int, int] = {}
    del shape, blocks, seen_sets
    spent = cast("list[TrackView | None]", tracks) if consume else None
    for _root, group in sorted(members.items()):
        parts = [tracks[k] for k in sorted(group)]
        v = parts[0] if len(parts) == 1 else merge_views(parts)
        out.append(v)
        for k in group:
            ids[tracks[k].id] = v.id
        if spent is not None:
            for k in group:
                spent[k] = None
        del parts, v
    out.sort(key=lambda v: v.id)
    return out, ids


def attach_orphans(views: Sequence[TrackView], frame_boxes: Mapping[int, NDArray[np.float64]],
                   stepped: NDArray[np.int64], fps: float,
                   params: StitchParams | None = None, *,
                   consume: bool = False) -> list[TrackView]:
    """``views`` with the boxes no view took given to the view they lie beside (module
    docstring's ``attach_*``): an object rubbed back and forth faster than the tracker's motion
    model follows keeps its track at one end of the rub, and its sightings at the other start
    tentative tracks that die. A box is an orphan when no view seen at its frame has it (IoU
    ``attach_iou``); it joins a view unseen there, seen before and after it (within
    ``attach_window_s`` of one of those sightings), whose last seen box lies within
    ``attach_sizes`` of the view's median size (centre distance) and whose size is within
    ``attach_size_ratio`` of it; the nearest such view takes it (the first view of the list
    among equally near ones), and a view takes its orphans only when at least ``attach_min``
    of them lie within ``attach_window_s`` of each other (one box beside an object missed once
    is more likely another object passing by).

    Worked out for every such frame at once: the (frame, view) pairs, then the boxes of those
    frames whose centre lies within reach of the view's (a sort by frame and centre), then
    whether a view seen then has the few boxes some view would take.

    ``consume``: ``views`` is a list the caller gives up; the views that take orphans are
    replaced in it, each old one freed as its new one is made (a copy of every view beside
    them all was the query's peak)."""
    p = params or StitchParams()
    if p.attach_sizes <= 0 or not views:
        return list(views)
    win = p.attach_window_s * fps
    # frames are whole numbers: a frame difference is within ``win`` when within its floor
    w = math.floor(min(win, 2.0**40)) if not math.isnan(win) else -1
    step = np.asarray(stepped, dtype=np.int64)
    if len(step) > 1 and not bool((np.diff(step) > 0).all()):
        step = np.unique(step)
    # 1. every frame a view was unseen at between two of its sightings and within ``win`` of
    # one: the stepped frames strictly between two consecutive sightings a and b, within w
    # after a or within w before b; with the view's last seen box there (that at a)
    e_f, e_v, e_box, e_ref = [], [], [], []
    for i, v in enumerate(views):
        sf = v.seen_frames
        if len(sf) < 2:
            continue
        k = np.flatnonzero(np.diff(sf) > 1)
        if not len(k):
            continue
        a, b = sf[k], sf[k + 1]
        lo = np.searchsorted(step, a, side="right")
        hi = np.searchsorted(step, b, side="left")
        e1 = np.clip(np.searchsorted(step, a + w, side="right"), lo, hi)
        s2 = np.clip(np.searchsorted(step, b - w, side="left"), e1, hi)
        rows = np.concatenate([_ranges(lo, e1), _ranges(s2, hi)])
        if not len(rows):
            continue
        kk = np.concatenate([np.repeat(k, e1 - lo), np.repeat(k, hi - s2)])
        e_f.append(step[rows])
        e_v.append(np.full(len(rows), i, dtype=np.int64))
        e_box.append(v.seen_boxes[kk])
        e_ref.append(np.full(len(rows), _median_size(v)))
    if not e_f:
        return list(views)
    ef, ev = np.concatenate(e_f), np.concatenate(e_v)
    ec, eref = box_centre(np.concatenate(e_box)), np.concatenate(e_ref)
    # a centre or size that is not finite never gives a distance within reach
    fin = np.isfinite(ec).all(axis=1) & np.isfinite(eref)
    ef, ev, ec, eref = ef[fin], ev[fin], ec[fin], eref[fin]
    # 2. each (frame, view) against the boxes measured at its frame whose centre's x lies
    # within reach (a margin over the exact test below); many pairs: a frame's boxes sorted by
    # centre x first, and the frames taken in runs of at most _PAIRS pairs
    uf = np.unique(ef)
    bx, lo_f, hi_f = _frame_rows(frame_boxes, uf)
    er = np.searchsorted(uf, ef)
    ref_c = np.maximum(eref, 1e-6)
    reach = p.attach_sizes * ref_c * (1 + 1e-6) + 1e-3
    lim = math.log(p.attach_size_ratio)
    n_all = hi_f[er] - lo_f[er]
    if int(n_all.sum()) <= _PAIRS:
        chunks, sort_x = [np.arange(len(ef))], False
    else:
        by_f = np.argsort(er, kind="stable")
        per_f = np.bincount(er, weights=n_all, minlength=len(uf))
        group = (np.cumsum(per_f) - per_f) // _PAIRS  # frames in runs of about _PAIRS pairs
        cut = np.flatnonzero(np.diff(group[er[by_f]])) + 1
        chunks, sort_x = np.split(by_f, cut), True
    got: list[tuple[NDArray[np.intp], NDArray[np.intp], NDArray[np.float64]]] = []
    for idx in chunks:
        if not sort_x:
            lo, hi = lo_f[er[idx]], hi_f[er[idx]]
            n = hi - lo
            pj = _ranges(lo, hi)
            dx = (bx[:, 0][pj] + bx[:, 2][pj]) / 2 - np.repeat(ec[idx, 0], n)
            within = np.flatnonzero(np.abs(dx) <= np.repeat(reach[idx], n))
            pe = idx[np.repeat(np.arange(len(idx)), n)[within]]
            pj = pj[within]
        else:
            pe, pj = _near_in_x(bx, lo_f, hi_f, er[idx], ec[idx, 0], reach[idx])
            pe = idx[pe]
        # 3. the exact tests of each pair: distance in the view's sizes, then the size ratio
        bc = box_centre(bx[pj])
        d = np.hypot(bc[:, 0] - ec[pe, 0], bc[:, 1] - ec[pe, 1]) / ref_c[pe]
        near = d <= p.attach_sizes
        pe, pj, d = pe[near], pj[near], d[near]
        bsz = np.sqrt(np.maximum((bx[pj, 2] - bx[pj, 0]) * (bx[pj, 3] - bx[pj, 1]), 1e-9))
        ratio = np.abs(np.log(np.maximum(bsz, 1e-6) / ref_c[pe]))
        close = np.flatnonzero(np.abs(ratio - lim) <= 1e-9 * max(abs(lim), 1.0))
        for m in close.tolist():  # at the threshold, the scalar log decides as it did
            ratio[m] = abs(math.log(max(float(bsz[m]), 1e-6) / max(float(eref[pe[m]]), 1e-6)))
        fits = ~(ratio > lim)
        got.append((pe[fits], pj[fits], d[fits]))
    pe, pj, d = (np.concatenate([g[k] for g in got]) for k in range(3))
    if not len(pj):
        return list(views)
    # the nearest view takes a box, the first in the list among equally near ones
    srt = np.lexsort((ev[pe], d, pj))
    pe, pj = pe[srt], pj[srt]
    first = np.ones(len(pj), dtype=bool)
    first[1:] = pj[1:] != pj[:-1]
    cj, cv = pj[first], ev[pe[first]]  # claimed boxes (increasing) and the view taking each
    # 4. a box a view seen at its frame has (IoU, iou_matrix's numbers) is no orphan
    cf = ef[pe[first]]
    taken = _taken(bx[cj], cf, views, p.attach_iou)
    cj, cv, cf = cj[~taken], cv[~taken], cf[~taken]
    # 5. a view takes its orphans that have attach_min of them within the window
    out = cast("list[TrackView]", views) if consume else list(views)
    for i in np.unique(cv).tolist():
        mine = cv == i
        fr, bb = cf[mine], bx[cj[mine]]
        cnt = np.searchsorted(fr, fr + w, side="right") - np.searchsorted(fr, fr - w, side="left")
        keep_k = cnt >= p.attach_min
        if not keep_k.any():
            continue
        out[i] = _with_rows(out[i], fr[keep_k], bb[keep_k])
    return out


def _with_rows(v: TrackView, add_f: NDArray[np.int64], add_b: NDArray[np.float64]) -> TrackView:
    """``v`` with seen rows ``add_b`` at frames ``add_f`` (non-decreasing) in place of its rows
    at those frames: the rows left and the new ones in frame order, the new after the old at a
    frame (a stable sort of the two, which for increasing frames is an insertion)."""
    fv = v.frames
    keep = np.ones(len(fv), dtype=bool)
    keep[_ranges(np.searchsorted(fv, add_f, side="left"),
                 np.searchsorted(fv, add_f, side="right"))] = False
    if len(fv) > 1 and not bool((np.diff(fv) > 0).all()):  # not increasing: sort them
        keep = ~np.isin(fv, add_f)
        frames = np.concatenate([fv[keep], add_f])
        boxes = np.concatenate([v.boxes[keep], add_b])
        seen_rows = np.concatenate([v.seen[keep], np.ones(len(add_f), dtype=bool)])
        order = np.argsort(frames, kind="stable")
        return replace(v, frames=frames[order], boxes=boxes[order], seen=seen_rows[order])
    old_f = fv[keep]
    at = np.searchsorted(old_f, add_f, side="right")
    return replace(v, frames=np.insert(old_f, at, add_f),
                   boxes=np.insert(v.boxes[keep], at, add_b, axis=0),
                   seen=np.insert(v.seen[keep], at, True))


def _median_size(v: TrackView) -> float:
    """The seen boxes' median size (square root of area), px (:func:`_centres_and_size`'s)."""
    return float(np.median(np.sqrt(np.prod(box_size(v.seen_boxes), axis=1))))


_PAIRS = 1 << 18  # (frame, view) and box pairs measured in one pass at most (memory)


def _near_in_x(bx: NDArray[np.float64], lo_f: NDArray[np.int64], hi_f: NDArray[np.int64],
               er: NDArray[np.int64], cx: NDArray[np.float64], reach: NDArray[np.float64]
               ) -> tuple[NDArray[np.intp], NDArray[np.int64]]:
    """The pairs (entry, box row) of entries at frame ranks ``er`` (a run of frames) whose box
    at that frame has its centre's x within ``reach`` of ``cx``: the frames' boxes sorted by
    frame then centre x, each entry's candidates one range of that order (boxes whose centre
    is not finite are never within reach), then the test itself."""
    r0, r1 = int(er.min()), int(er.max())
    rows = _ranges(lo_f[r0:r1 + 1], hi_f[r0:r1 + 1])
    bcx = (bx[rows, 0] + bx[rows, 2]) / 2
    rank = np.repeat(np.arange(r1 - r0 + 1), hi_f[r0:r1 + 1] - lo_f[r0:r1 + 1])
    fin = np.isfinite(bcx)
    if not fin.any():
        return np.zeros(0, dtype=np.intp), np.zeros(0, dtype=np.int64)
    rows, bcx, rank = rows[fin], bcx[fin], rank[fin]
    cmin, cmax = float(bcx.min()), float(bcx.max())
    span = 2.0 ** math.ceil(math.log2(cmax - cmin + 4.0))  # a frame's keys never reach the next
    key = rank * span + (bcx - cmin)
    order = np.argsort(key, kind="stable")
    key = key[order]
    q = (er - r0) * span
    lo = np.searchsorted(key, q + np.clip(cx - reach - cmin, -0.5, cmax - cmin + 0.5), "left")
    hi = np.searchsorted(key, q + np.clip(cx + reach - cmin, -0.5, cmax - cmin + 0.5), "right")
    n = np.maximum(hi - lo, 0)
    pj = rows[order[_ranges(lo, hi)]]
    dx = (bx[:, 0][pj] + bx[:, 2][pj]) / 2 - np.repeat(cx, n)
    within = np.flatnonzero(np.abs(dx) <= np.repeat(reach, n))
    return np.repeat(np.arange(len(er)), n)[within], pj[within]


def _taken(boxes: NDArray[np.float64], frames: NDArray[np.int64], views: Sequence[TrackView],
           min_iou: float) -> NDArray[np.bool_]:
    """Whether each box (N, 4), finite, at ``frames`` (N,) increasing, has IoU at least
    ``min_iou`` with the box of some view seen at its frame (the last seen row there).

    The views' seen rows at those frames are gathered frame by frame and sorted by their left
    edge, so each box is measured only against the rows whose left edge lies within the widest
    row's width before its own (a box that does not overlap has IoU 0)."""
    out = np.zeros(len(boxes), dtype=bool)
    if not len(boxes):
        return out
    uf, rank = np.unique(frames, return_inverse=True)
    r_rank, r_box = [], []
    for v in views:
        sf = v.seen_frames
        if not len(sf):
            continue
        at = np.searchsorted(sf, uf, side="right") - 1
        m = np.flatnonzero((at >= 0) & (sf[np.maximum(at, 0)] == uf))
        if len(m):
            r_rank.append(m)
            r_box.append(v.seen_boxes[at[m]])
    if not r_rank:
        return out
    rr, rb = np.concatenate(r_rank), np.concatenate(r_box)
    if min_iou <= 0:  # every IoU is at least 0: a box is taken when any view was seen then
        out[np.isin(rank, rr)] = True
        return out
    # a row with a coordinate that is not finite has IoU 0 with a finite box (its area or
    # the union is not finite, or not positive)
    fin = np.isfinite(rb).all(axis=1)
    rr, rb = rr[fin], rb[fin]
    if not len(rr):
        return out
    wmax = float((rb[:, 2] - rb[:, 0]).max(initial=0.0))
    xmin = min(float(rb[:, 0].min()), float(boxes[:, 0].min()) - wmax - 1.0)
    xmax = max(float(rb[:, 0].max()), float(boxes[:, 2].max()) + 1.0)
    span = 2.0 ** math.ceil(math.log2(xmax - xmin + 4.0))  # a frame's keys never reach the next
    key = rr * span + (rb[:, 0] - xmin)
    order = np.argsort(key, kind="stable")
    key, rb = key[order], rb[order]
    # rows overlapping a box have x1 < box x2 and x1 > box x1 - their width >= box x1 - wmax
    lo = np.searchsorted(key, rank * span + (boxes[:, 0] - wmax - 1.0 - xmin), side="left")
    hi = np.searchsorted(key, rank * span + (boxes[:, 2] + 1.0 - xmin), side="right")
    n_all = np.maximum(hi - lo, 0)
    # the boxes in runs of at most _PAIRS pairs (one run unless there are many)
    ends = np.cumsum(n_all)
    cut = np.flatnonzero(np.diff(ends // _PAIRS)) + 1 if int(ends[-1]) > _PAIRS else []
    for sel in np.split(np.arange(len(boxes)), cut):
        bb, n = boxes[sel], n_all[sel]
        pb = np.repeat(np.arange(len(sel)), n)
        pr = _ranges(lo[sel], hi[sel])
        # and x2 > box x1, y1 < box y2, y2 > box y1 (with a margin: the IoU below decides)
        ov = np.flatnonzero((rb[:, 2][pr] > np.repeat(bb[:, 0] - 1.0, n))
                            & (rb[:, 1][pr] < np.repeat(bb[:, 3] + 1.0, n))
                            & (rb[:, 3][pr] > np.repeat(bb[:, 1] - 1.0, n)))
        pb, pr = pb[ov], pr[ov]
        hit = _iou_pairs(bb[pb], rb[pr]) >= min_iou
        out[sel[pb[hit]]] = True
    return out


def _frame_rows(frame_boxes: Mapping[int, NDArray[np.float64]], frames: NDArray[np.int64]
                ) -> tuple[NDArray[np.float64], NDArray[np.int64], NDArray[np.int64]]:
    """Boxes (K, 4) and, for each of ``frames`` (increasing), the rows ``[lo, hi)`` of the
    boxes measured then (:meth:`FrameBoxes.spans`, for any mapping)."""
    if isinstance(frame_boxes, FrameBoxes):
        return frame_boxes.spans(frames)
    got = [np.asarray(b, dtype=np.float64).reshape(-1, 4) if b is not None else np.zeros((0, 4))
           for b in map(frame_boxes.get, frames.tolist())]
    n = np.array([len(b) for b in got], dtype=np.int64)
    hi = np.cumsum(n)
    return (np.concatenate(got) if got else np.zeros((0, 4))), hi - n, hi


def _iou_pairs(a: NDArray[np.float64], b: NDArray[np.float64]) -> NDArray[np.float64]:
    """IoU of each row of ``a`` (N, 4) with the same row of ``b`` (N, 4): the arithmetic of
    :func:`~g2tr_belief.geometry.iou_matrix`, so the same numbers as its entries."""
    iw = np.minimum(a[:, 2], b[:, 2]) - np.maximum(a[:, 0], b[:, 0])
    ih = np.minimum(a[:, 3], b[:, 3]) - np.maximum(a[:, 1], b[:, 1])
    inter = np.clip(iw, 0.0, None) * np.clip(ih, 0.0, None)
    union = (a[:, 2] - a[:, 0]) * (a[:, 3] - a[:, 1]) + (b[:, 2] - b[:, 0]) * (
        b[:, 3] - b[:, 1]) - inter
    out = np.zeros_like(inter)
    np.divide(inter, union, out=out, where=union > 0)
    return out
