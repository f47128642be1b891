"""The query's speed-ups give the numbers of the code they replace (cross-implementation checks):
each test keeps the replaced code as a reference and compares on random inputs."""

from __future__ import annotations

import numpy as np
import pytest

from g2tr_belief.arrival import (
    ArrivalParams,
    _final_run_start,
    _inside_share,
    _intersection,
    _overlapping,
    arrivals,
)
from g2tr_belief.geometry import box_area, iou_matrix
from g2tr_belief.history import FrameBoxes, SeenBoxes, TrackView
from g2tr_belief.interaction import (
    SegmentParams,
    _partners_appear,
    _partners_move,
    _partners_vanish,
)


# ------------------------------------------------------------------ arrivals
def _arrivals_every_frame(tracks, frame_boxes, dense, fps, hands=None, p=ArrivalParams()):
    """The arrivals as computed before the walk back: every detector frame's presence, then the
    final run's start over all of them."""
    d = np.asarray(dense, dtype=np.int64)
    last = int(d[-1])
    end_w = min(int(round(p.end_window_s * fps)), last - int(d[-3]) if len(d) >= 3 else 0)
    gap = int(round(p.max_gap_s * fps))
    det_b, det_i = frame_boxes.flat(d)
    hb = [(i, np.asarray(hands[f]).reshape(-1, 4)) for i, f in enumerate(d.tolist())
          if hands and f in hands and len(hands[f])]
    hand_b = np.concatenate([b for _, b in hb]) if hb else np.zeros((0, 4))
    hand_i = np.repeat([i for i, _ in hb], [len(b) for _, b in hb]).astype(np.int64) if hb \
        else np.zeros(0, dtype=np.int64)
    out = {}
    for tv in tracks:
        if tv.n_seen == 0 or tv.last_seen < last - end_w:
            continue
        box = tv.box_at(tv.last_seen)
        area = max(float(box_area(box)), 1e-9)
        cover_h = np.zeros(len(d))
        if len(hand_b):
            hs = _overlapping(hand_b, box)
            np.add.at(cover_h, hand_i[hs], _intersection(hand_b[hs], box) / area)
        unknown = cover_h >= p.hand_cover
        ds = _overlapping(det_b, box)
        db, di = det_b[ds], det_i[ds]
        best = np.zeros(len(d))
        np.maximum.at(best, di, iou_matrix(box[None], db)[0])
        part = _inside_share(db, box) >= p.part_inside
        cover = np.zeros(len(d))
        np.add.at(cover, di[part], _intersection(db[part], box) / area)
        present = ((best >= p.min_iou) | (cover >= p.part_cover)) & ~unknown
        start = _final_run_start(present, unknown, d, gap)
        if start is not None:
            out[tv.id] = (int(d[start]), present)
    return out


def _table_scene(rng, n_obj, n_frames, flicker=0.1, move_every=300):
    """Objects resting and now and then moved, detected with flicker, plus clutter: views and
    the boxes measured at every frame."""
    pos = rng.uniform(50, 600, (n_obj, 2))
    size = rng.uniform(20, 60, n_obj)
    fb = FrameBoxes()
    rows = {k: [] for k in range(n_obj)}
    for f in range(n_frames):
        move = rng.random(n_obj) < 1.0 / move_every
        pos[move] = rng.uniform(50, 600, (int(move.sum()), 2))
        seen = rng.random(n_obj) >= flicker
        b = np.concatenate([pos - size[:, None] / 2, pos + size[:, None] / 2], axis=1)
        b = b + rng.normal(0, 1.0, b.shape)
        for k in range(n_obj):
            rows[k].append((f, b[k], bool(seen[k])))
        clutter = rng.uniform(0, 600, (int(rng.poisson(1.0)), 2))
        fb.append(f, np.concatenate([b[seen], np.concatenate([clutter, clutter + 30], axis=1)]))
    views = [TrackView(id=k, frames=np.array([r[0] for r in rs]),
                       boxes=np.array([r[1] for r in rs]), seen=np.array([r[2] for r in rs]))
             for k, rs in rows.items()]
    return views, fb


@pytest.mark.parametrize("n_obj,n_frames,flicker,move_every",
                         [(3, 40, 0.3, 10), (5, 900, 0.1, 200), (4, 1500, 0.5, 5000),
                          (12, 2600, 0.05, 400)])
def test_arrivals_walked_back_equal_every_frame(rng: np.random.Generator, n_obj: int,
                                                n_frames: int, flicker: float,
                                                move_every: int) -> None:
    views, fb = _table_scene(rng, n_obj, n_frames, flicker, move_every)
    for dense in (np.arange(n_frames), np.arange(0, n_frames, 3)):
        hands = {int(f): np.array([[100.0, 100.0, 400.0, 400.0]])
                 for f in dense[len(dense) // 3: len(dense) // 3 + 20]}
        for h in (None, hands):
            got = arrivals(views, fb, dense, 10.0, hands=h)
            want = _arrivals_every_frame(views, fb, dense, 10.0, hands=h)
            assert got.keys() == want.keys()
            for k, (frame, present) in want.items():
                assert got[k].frame == frame
                np.testing.assert_array_equal(got[k].present, present)


def test_arrivals_many_boxes_take_the_index_and_agree(rng: np.random.Generator) -> None:
    # more than 8 tracks seen at the end over more than 20,000 boxes: the left-edge index
    views, fb = _table_scene(rng, 14, 1800, 0.1, 100000)
    d = np.arange(1800)
    got, want = arrivals(views, fb, d, 30.0), _arrivals_every_frame(views, fb, d, 30.0)
    assert got.keys() == want.keys() and len(got) > 8
    for k, (frame, present) in want.items():
        assert got[k].frame == frame
        np.testing.assert_array_equal(got[k].present, present)


def test_settled_final_run_start_is_the_whole_ones(rng: np.random.Generator) -> None:
    for _ in range(400):
        n = int(rng.integers(1, 80))
        d = np.cumsum(rng.integers(1, 4, n))
        present, unknown = rng.random(n) < 0.6, rng.random(n) < 0.2
        present &= ~unknown
        gap = int(rng.integers(0, 6))
        whole = _final_run_start(present, unknown, d, gap)
        for lo in range(n):
            part = _final_run_start(present[lo:], unknown[lo:], d[lo:], gap, settled_only=True)
            if part is not None:  # settled by the last frames: the whole walk's answer
                assert part + lo == whole


# ------------------------------------------------------------------ segment partners
def _views(rng: np.random.Generator, n: int) -> list[TrackView]:
    out = []
    for k in range(n):
        f = np.sort(rng.choice(np.arange(0, 120), int(rng.integers(1, 60)), replace=False))
        xy = rng.uniform(0, 80, (len(f), 2))
        out.append(TrackView(id=10 + 3 * k, frames=f,
                             boxes=np.concatenate([xy, xy + rng.uniform(5, 30, (len(f), 2))], 1),
                             seen=rng.random(len(f)) < 0.8))
    return out


def _normalise(w):
    z = sum(w.values())
    return {k: v / z for k, v in w.items()} if z > 0 else {}


def _move_loop(tv, seen, far_frame, far_box, end_box, end, fps, p):
    """:func:`_partners_move` as the loop over the views it replaced."""
    under, beside = {}, {}
    win = int(round(p.partner_window_s * fps))
    ob, has_ob = seen.boxes_at(end)
    iw = np.minimum(ob[:, 2], end_box[2]) - np.maximum(ob[:, 0], end_box[0])
    ih = np.minimum(ob[:, 3], end_box[3]) - np.maximum(ob[:, 1], end_box[1])
    area = np.maximum((ob[:, 2] - ob[:, 0]) * (ob[:, 3] - ob[:, 1]), 1e-9)
    ok = has_ob & (iw > 0) & (ih > 0)
    ov = np.zeros(len(ob))
    ov[ok] = iw[ok] * ih[ok] / area[ok]
    fb, has_fb = seen.boxes_at(far_frame)
    dx = np.maximum(np.maximum(far_box[0] - fb[:, 2], fb[:, 0] - far_box[2]), 0.0)
    dy = np.maximum(np.maximum(far_box[1] - fb[:, 3], fb[:, 1] - far_box[3]), 0.0)
    scale = max(p.beside_scale_sizes * float(np.sqrt(box_area(far_box))), p.min_scale_px)
    near = np.exp(-np.hypot(dx, dy) / scale)
    last = seen.last_seen.tolist()
    vanished_any = False
    for i, other in enumerate(seen.views):
        k = other.id
        if k == tv.id:
            continue
        if has_ob[i]:
            o = float(ov[i])
            if o > p.on_top_overlap:
                vanished = far_frame - win <= last[i] <= end + win
                under[k] = o * (p.covered_weight if vanished else 1.0)
                vanished_any = vanished_any or last[i] <= end + win
        if has_fb[i]:
            beside[k] = float(near[i])
    if under:
        return _normalise(under), "covered" if vanished_any else "under"
    return _normalise({k: v for k, v in beside.items() if v > p.beside_min_weight}), "beside"


def _vanish_loop(tv, seen, fps, p):
    from g2tr_belief.geometry import overlap_fractions

    last = tv.box_at(tv.last_seen)
    win = int(round(p.partner_window_s * fps))
    best = np.zeros(len(seen.views))
    for f in (tv.last_seen, tv.last_seen + win // 2, tv.last_seen + win):
        ob, has = seen.boxes_at(f)
        ok = has & seen.seen_near(f, win)
        best = np.maximum(best, np.where(ok, overlap_fractions(last, ob), 0.0))
    w = {}
    for i, other in enumerate(seen.views):
        if other.id != tv.id and best[i] > p.into_overlap:
            w[other.id] = float(best[i])
    return _normalise(w), "into"


def _appear_loop(tv, seen, fps, p, at=None):
    t0 = tv.first_seen if at is None else at
    first = tv.box_at(t0) if at is None else tv.box_at(tv.last_seen)
    win = int(round(p.replaced_window_s * fps))
    ob = seen.last_boxes
    dx = np.maximum(np.maximum(first[0] - ob[:, 2], ob[:, 0] - first[2]), 0.0)
    dy = np.maximum(np.maximum(first[1] - ob[:, 3], ob[:, 1] - first[3]), 0.0)
    scale = max(p.beside_scale_sizes * float(np.sqrt(box_area(first))), p.min_scale_px)
    near = np.exp(-np.hypot(dx, dy) / scale)
    last = seen.last_seen.tolist()
    w = {}
    for i, other in enumerate(seen.views):
        if other.id == tv.id or seen.n_seen[i] == 0:
            continue
        if t0 - win <= last[i] <= t0:
            w[other.id] = float(near[i])
    return _normalise({k: v for k, v in w.items() if v > p.replaced_min_weight}), "replaced"


def test_partners_equal_the_loops_over_views(rng: np.random.Generator) -> None:
    p = SegmentParams()
    for trial in range(60):
        views = _views(rng, int(rng.integers(1, 9)))
        seen = SeenBoxes(views)
        for tv in views:
            if tv.n_seen == 0:
                continue
            sb, sf = tv.seen_boxes, tv.seen_frames
            far = int(rng.integers(0, len(sf)))
            end = int(sf[-1]) + int(rng.integers(0, 20))
            for fps in (5.0, 30.0):
                a = _partners_move(tv, seen, int(sf[far]), sb[far], sb[-1], end, fps, p)
                assert a == _move_loop(tv, seen, int(sf[far]), sb[far], sb[-1], end, fps, p)
                assert _partners_vanish(tv, seen, fps, p) == _vanish_loop(tv, seen, fps, p)
                assert _partners_appear(tv, seen, fps, p) == _appear_loop(tv, seen, fps, p)
                at = int(sf[0]) + 5
                assert _partners_appear(tv, seen, fps, p, at=at) == \
                    _appear_loop(tv, seen, fps, p, at=at)


def test_seen_boxes_of_reuses_only_the_same_views(rng: np.random.Generator) -> None:
    views = _views(rng, 4)
    a = SeenBoxes.of(views)
    assert SeenBoxes.of(list(views)) is a  # the same view objects, in the same order
    assert SeenBoxes.of(views[::-1]) is not a
    other = _views(rng, 4)
    b = SeenBoxes.of(other)
    assert b is not a and [v.id for v in b.views] == [v.id for v in other]
    for f in range(0, 130, 7):
        for x, y in zip(SeenBoxes(other).boxes_at(f), b.boxes_at(f), strict=True):
            np.testing.assert_array_equal(x, y)


# ------------------------------------------------------------------ views and stitching
def test_split_jumps_slices_equal_the_masks(rng: np.random.Generator) -> None:
    from g2tr_belief.stitching import split_jumps

    for _ in range(80):
        n = int(rng.integers(2, 200))
        f = np.sort(rng.choice(np.arange(0, 400), n, replace=False))
        xy = np.cumsum(rng.normal(0, 3, (n, 2)), axis=0) + 200
        jumps = rng.random(n) < 0.05
        xy[jumps] += 400  # a hand-over to a far object
        seen = rng.random(n) < 0.8
        tv = TrackView(id=4, frames=f, boxes=np.concatenate([xy, xy + 20], 1), seen=seen)
        pieces = split_jumps(tv, 30.0, next_id=50)
        # the masks the slices replaced: each piece's rows are the frames of its span
        sf = tv.seen_frames
        c = (tv.seen_boxes[:, :2] + tv.seen_boxes[:, 2:]) / 2
        size = np.sqrt(np.prod(tv.seen_boxes[:, 2:] - tv.seen_boxes[:, :2], axis=1))
        step = np.linalg.norm(np.diff(c, axis=0), axis=1) / np.maximum(
            np.minimum(size[1:], size[:-1]), 1.0)
        cut = np.flatnonzero((step > 2.5) & (np.diff(sf) <= 15.0))
        edges = [int(f[0])] + [int(sf[k + 1]) for k in cut] + [int(f[-1]) + 1]
        want = []
        for lo, hi in zip(edges[:-1], edges[1:], strict=True):
            m = (f >= lo) & (f < hi)
            if m.any() and seen[m].any():
                want.append(m)
        if not len(cut):
            assert pieces == [tv]
            continue
        assert len(pieces) == len(want)
        for piece, m in zip(pieces, want, strict=True):
            np.testing.assert_array_equal(piece.frames, f[m])
            np.testing.assert_array_equal(piece.boxes, tv.boxes[m])
            np.testing.assert_array_equal(piece.seen, seen[m])


def test_stitching_skips_only_pairs_too_far_apart(rng: np.random.Generator,
                                                  monkeypatch: pytest.MonkeyPatch) -> None:
    from g2tr_belief import stitching

    for _ in range(30):
        views = []
        for k in range(int(rng.integers(2, 10))):
            a = int(rng.integers(0, 300))
            f = np.arange(a, a + int(rng.integers(2, 60)))
            xy = rng.uniform(0, 300, 2) + np.cumsum(rng.normal(0, 2, (len(f), 2)), axis=0)
            views.append(TrackView(id=k, frames=f, boxes=np.concatenate([xy, xy + 25], 1),
                                   seen=np.ones(len(f), dtype=bool)))
        fast = stitching.stitch_tracks(views)
        with monkeypatch.context() as mp:
            mp.setattr(stitching, "_far_apart", lambda *a: False)
            slow = stitching.stitch_tracks(views)
        assert fast[1] == slow[1]
        for x, y in zip(fast[0], slow[0], strict=True):
            assert x.id == y.id
            np.testing.assert_array_equal(x.frames, y.frames)
            np.testing.assert_array_equal(x.boxes, y.boxes)


def test_history_radix_argsort_is_the_stable_sort(rng: np.random.Generator) -> None:
    from g2tr_belief.tracking.tracks import _stable_argsort

    for hi in (1, 7, 600, 1 << 16, 1 << 40):
        ids = rng.integers(0, hi, int(rng.integers(0, 5000)))
        np.testing.assert_array_equal(_stable_argsort(ids), np.argsort(ids, kind="stable"))


def test_distinct_events_equal_the_pairwise_check(rng: np.random.Generator) -> None:
    from g2tr_belief.interaction import Segment
    from g2tr_belief.posterior import _distinct_events

    for _ in range(200):
        n = int(rng.integers(0, 40))
        segs = []
        for _ in range(n):
            s = int(rng.integers(0, 300))
            segs.append(Segment(track=int(rng.integers(0, 4)), start=s,
                                end=s + int(rng.integers(0, 40)), kind="move"))
        is_event = rng.random(n) < 0.7
        window = float(rng.choice([0.0, 10.0, 45.0]))
        want: list[int] = []
        for i in np.argsort([s.start for s in segs], kind="stable"):
            if not is_event[i]:
                continue
            s = segs[i]
            if want and any(segs[e].track == s.track and s.start - segs[e].end <= window
                            for e in want):
                continue
            want.append(int(i))
        assert _distinct_events(segs, is_event, window) == want


def test_box_index_finds_the_overlapping_rows_in_order(rng: np.random.Generator) -> None:
    from g2tr_belief.arrival import _BoxIndex

    for _ in range(40):
        n = int(rng.integers(0, 3000))
        xy = rng.uniform(-50, 1300, (n, 2))
        wh = rng.uniform(0.5, 90, (n, 2))
        wh[rng.random(n) < 0.01] *= 12  # a few very large boxes
        a = np.concatenate([xy, xy + wh], axis=1)
        index = _BoxIndex(a)
        for _ in range(30):
            q = np.concatenate([c := rng.uniform(-100, 1400, 2), c + rng.uniform(0, 200, 2)])
            np.testing.assert_array_equal(index.overlapping(q), _overlapping(a, q))


def test_orphans_taken_by_the_iou_matrix_equal_box_iou(rng: np.random.Generator) -> None:
    """attach_orphans reads 'a view seen now has this box' off one IoU matrix; box_iou of each
    pair gives the same numbers, so the same boxes are orphans."""
    from g2tr_belief.geometry import box_iou

    for _ in range(200):
        m, k = int(rng.integers(1, 12)), int(rng.integers(1, 12))
        xy = rng.integers(0, 40, (m + k, 2)).astype(float)  # shared edges and equal boxes
        b = np.concatenate([xy, xy + rng.integers(1, 20, (m + k, 2))], axis=1)
        a, at = b[:m], b[m:]
        mat = iou_matrix(a, at)
        for i in range(m):
            for j in range(k):
                assert mat[i, j] == box_iou(a[i], at[j])
