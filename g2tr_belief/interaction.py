"""Interaction evidence read off the tracks: what appeared, moved, returned, rubbed, turned,
vanished into what, and what each of those looks like in terms of the query verbs.

A :class:`Segment` is one candidate event: a stretch of frames in which one track was acted on.
:func:`extract_segments` finds them in :class:`~g2tr_belief.history.TrackView` histories;
:func:`verb_likelihood` scores how well a segment fits a verb (a likelihood in ``[floor, 1]``, from
the verb table of :mod:`g2tr_belief.verbs`: :func:`segment_shape` names the segment's shape, the
verb's row gives its likelihood) and
:func:`role_distribution` says which track plays the asked role (the acted-on object, or the
receiver / container / covered object). All pure functions.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field, replace
from typing import Any

import numpy as np
from numpy.typing import NDArray

from .geometry import box_area, box_centre, box_gap, box_size, overlap_fractions
from .history import SeenBoxes, TrackView
from .verbs import VerbTable, default_table

__all__ = ["Segment", "SegmentParams", "extract_segments", "verb_likelihood",
           "role_distribution", "segment_shape", "shape_likelihood", "hand_factor",
           "rest_factor", "CONTAINER_CLASSES"]

#: Class words of objects that can hold or cover others.
CONTAINER_CLASSES = frozenset({"cup", "box", "bowl", "mug", "basket", "jar", "container", "bin",
                               "pot", "glass", "tray"})


@dataclass(frozen=True, slots=True)
class SegmentParams:
    """Thresholds of segment extraction and partner finding, in seconds, px and object sizes
    (an object's size is the median square root of its box area)."""

    window_s: float = 0.5  # half-window for displacement
    move_frac: float = 0.25  # displacement over the window, as a fraction of the object's size
    move_min_px: float = 6.0
    merge_gap_s: float = 0.6
    edge_margin_s: float = 0.6  # births/deaths this close to the ends are not events
    floor: float = 0.05
    hand_window_s: float = 1.0  # a hand this close in time to a segment may have caused it
    reversal_sizes: float = 0.2  # object sizes back along the main axis that count as a turn
    turn_log_aspect: float = 0.2  # |log(w/h)| change, start to end, of a rotation in place
    turn_min_samples: int = 4  # sightings needed to look for a rotation in place
    partner_window_s: float = 1.0  # s: how far around a segment's end partners are looked for
    on_top_overlap: float = 0.3  # share of the partner's box under the end box: ended on it
    covered_weight: float = 2.0  # weight of an on-top partner that vanished then (covered)
    beside_scale_sizes: float = 0.5  # gap scale of a beside / replaced partner, in object sizes
    min_scale_px: float = 5.0  # px, least gap scale of a beside / replaced partner
    beside_min_weight: float = 1e-3  # beside partners weighing less are dropped
    into_overlap: float = 0.3  # share of the last box inside a container: vanished into it
    replaced_window_s: float = 3.0  # s: a track that vanished this long before an appearance
    replaced_min_weight: float = 0.05  # replaced partners weighing less are dropped


@dataclass(frozen=True, slots=True)
class Segment:
    """One candidate event on one track.

    Attributes
    ----------
    track : id of the acted-on track.
    start, end : frames (inclusive).
    kind : ``"move"``, ``"appear"`` or ``"vanish"``.
    displacement : px, centre at ``end`` minus centre at ``start``.
    path : px, length of the centre path over the segment.
    reversals : direction reversals along the main axis of motion (rubbing back and forth).
    aspect_change : ``|log(w/h at end) - log(w/h at start)|``.
    partners : track id -> probability that it is the other participant (receiver, container,
        covered object, the object below).
    partner_kind : what the partner is: ``"beside"`` (closest at the far point, e.g. poured into),
        ``"under"`` (the segment ended on top of it), ``"into"`` (vanished into it), ``"covered"``
        (it vanished under this track), ``"replaced"`` (this track appeared where it vanished).
    """

    track: int
    start: int
    end: int
    kind: str
    displacement: float = 0.0
    path: float = 0.0
    reversals: int = 0
    aspect_change: float = 0.0
    size: float = 1.0
    partners: Mapping[int, float] = field(default_factory=dict)
    partner_kind: str = ""
    hand: float | None = None
    end_visible: bool | None = None  # the track is seen at the end (None: not known)


def _moving_intervals(t: NDArray[np.int64], c: NDArray[np.float64], size: float, fps: float,
                      p: SegmentParams) -> list[tuple[int, int]]:
    """Frame intervals where the centre moves more than the threshold over the window."""
    if len(t) < 2:
        return []
    w = max(1, int(round(p.window_s * fps)))
    thr = max(p.move_min_px, p.move_frac * size)
    # the nearest samples at or beyond the window's ends: a gap in the sightings (a hand over
    # the object) widens the window instead of hiding the motion across it
    lo = np.clip(np.searchsorted(t, t - w, side="right") - 1, 0, len(t) - 1)
    hi = np.clip(np.searchsorted(t, t + w, side="left"), 0, len(t) - 1)
    disp = np.linalg.norm(c[hi] - c[lo], axis=1)
    out: list[tuple[int, int]] = []
    gap = int(round(p.merge_gap_s * fps))
    # runs of moving samples, found by array operations (a Python walk over every sample was
    # the query's cost on long videos)
    moving = np.concatenate([[False], disp > thr, [False]])
    edges = np.flatnonzero(moving[1:] != moving[:-1])
    for i, j in zip(edges[0::2].tolist(), (edges[1::2] - 1).tolist(), strict=True):
        a, b = int(t[lo[i]]), int(t[hi[j]])
        if out and a - out[-1][1] <= gap:
            out[-1] = (out[-1][0], b)
        else:
            out.append((a, b))
    return out


def _reversals(c: NDArray[np.float64], size: float, frac: float = 0.2) -> int:
    """Direction reversals of the path ``c`` along its main axis, counting turns of at least
    ``frac`` object sizes (hysteresis)."""
    if len(c) < 3:
        return 0
    d = c - c[0]
    u, s, vt = np.linalg.svd(d - d.mean(axis=0), full_matrices=False)
    return _hysteresis_turns(d @ vt[0], frac * size)


def _hysteresis_turns(x: NDArray[np.float64], h: float) -> int:
    """Turns of ``x`` by more than ``h`` (> 0) against its running extreme: the walk

    ``direction, extreme = 0, x[0]``; for each later ``v``: a fall under ``extreme - h`` while
    not falling turns down (counted when it was rising), a rise over ``extreme + h`` while not
    rising turns up (counted when it was falling), else ``extreme`` follows ``v`` in the
    current direction (any way while still undecided).

    Computed a phase at a time: the first turn is the first step of more than ``h`` (while
    undecided the extreme is the previous value); a rising phase from ``i`` ends at the first
    ``v`` under the running maximum since ``i`` minus ``h``, a falling one at the first over
    the running minimum plus ``h``; each phase is searched in blocks that double in length,
    so the cost is about linear in ``len(x)`` however many turns there are."""
    n = len(x)
    if n < 2:
        return 0
    if not h > 0:
        return _hysteresis_walk(x.tolist(), h)
    # undecided: extreme == previous value, so the first |step| > h decides
    first = np.flatnonzero((x[1:] < x[:-1] - h) | (x[1:] > x[:-1] + h))
    if not len(first):
        return 0
    i = int(first[0]) + 1
    rising = bool(x[i] > x[i - 1] + h)
    turns = 0
    while True:
        ext = x[i]
        j = i + 1
        block = 64
        hit = -1
        while j < n:
            seg = x[j:j + block]
            if rising:
                run = np.maximum(np.maximum.accumulate(seg), ext)
                cross = seg < run - h
            else:
                run = np.minimum(np.minimum.accumulate(seg), ext)
                cross = seg > run + h
            if cross.any():
                hit = j + int(np.argmax(cross))
                break
            ext = run[-1]
            j += len(seg)
            block *= 2
        if hit < 0:
            return turns
        turns += 1
        rising = not rising
        i = hit


def _hysteresis_walk(pl: Sequence[float], h: float) -> int:
    """:func:`_hysteresis_turns` as the walk over every value (any ``h``)."""
    turns, direction, extreme = 0, 0, pl[0]
    for x in pl[1:]:
        if direction >= 0 and x < extreme - h:
            turns += direction > 0
            direction, extreme = -1, x
        elif direction <= 0 and x > extreme + h:
            turns += direction < 0
            direction, extreme = 1, x
        elif (direction >= 0 and x > extreme) or (direction <= 0 and x < extreme):
            extreme = x
    return int(turns)


def extract_segments(tracks: Sequence[TrackView], n_frames: int, fps: float,
                     params: SegmentParams | None = None,
                     hands: Mapping[int, NDArray[np.float64]] | None = None,
                     arrivals: Mapping[int, Any] | None = None,
                     presence_known: bool = True) -> list[Segment]:
    """All candidate events in the tracks, sorted by start frame.

    With ``hands`` (frame -> (H, 4) hand boxes, from a hand detector that looked at every
    detector frame) each segment records how close a hand came to the object around it
    (:attr:`Segment.hand`); without, ``hand`` is ``None`` (unknown). With ``arrivals``
    (track -> :class:`~g2tr_belief.arrival.Arrival`) an object seen at the end appears when it
    arrived at its final place, not when its (possibly broken) track began. With
    ``presence_known=False`` (no detector looked at the whole image: only single-object runs)
    a track's start or end says nothing of the object, so no appear/vanish segments are made.
    """
    p = params or SegmentParams()
    by_id = {tv.id: tv for tv in tracks}
    margin = int(round(p.edge_margin_s * fps))
    last_frame = max((int(tv.frames[-1]) for tv in tracks if len(tv.frames)), default=0)
    first_frame = min((int(tv.frames[0]) for tv in tracks if len(tv.frames)), default=0)
    segs: list[Segment] = []
    seen = SeenBoxes.of(list(by_id.values()))
    for tv in tracks:
        if tv.n_seen < 2:
            continue
        t, b = tv.seen_frames, tv.seen_boxes
        c = box_centre(b)
        size = float(np.median(np.sqrt(np.prod(box_size(b), axis=1))))
        for a, e in _moving_intervals(t, c, size, fps, p):
            # the samples at frames a..e: one slice of the increasing frames (a mask over the
            # whole track per segment made a long video's query quadratic)
            i0, i1 = np.searchsorted(t, (a, e + 1), side="left").tolist()
            cs, bs = c[i0:i1], b[i0:i1]
            if len(cs) < 2:
                continue
            disp = float(np.linalg.norm(cs[-1] - cs[0]))
            path = float(np.linalg.norm(np.diff(cs, axis=0), axis=1).sum())
            ar = np.log(np.maximum(box_size(bs)[:, 0], 1e-6) / np.maximum(box_size(bs)[:, 1], 1e-6))
            far = int(np.argmax(np.linalg.norm(cs - cs[0], axis=1)))
            partners, kind = _partners_move(tv, seen, int(t[i0 + far]), bs[far], bs[-1], e, fps,
                                             p)
            segs.append(Segment(track=tv.id, start=a, end=e, kind="move", displacement=disp,
                                path=path, reversals=_reversals(cs, size, p.reversal_sizes),
                                aspect_change=float(abs(ar[-1] - ar[0])), size=size,
                                partners=partners, partner_kind=kind))
        # rotation in place shows as a change of aspect without a move
        wh = box_size(b)
        ar_all = np.log(wh[:, 0] / wh[:, 1])
        if len(ar_all) >= p.turn_min_samples:
            k = max(2, len(ar_all) // 5)  # the first and last fifths (at least 2 sightings)
            change = float(abs(np.median(ar_all[-k:]) - np.median(ar_all[:k])))
            if change > p.turn_log_aspect and not any(s.track == tv.id and s.kind == "move" for s in segs):
                jump = int(np.argmax(np.abs(np.diff(ar_all)))) if len(ar_all) > 1 else 0
                segs.append(Segment(track=tv.id, start=int(t[max(jump - 2, 0)]),
                                    end=int(t[min(jump + 3, len(t) - 1)]), kind="move",
                                    aspect_change=change, size=size))
        arrived = None if arrivals is None or tv.id not in arrivals else arrivals[tv.id].frame
        if not presence_known:
            continue
        if arrived is not None:
            if arrived > first_frame + margin:
                partners, kind = _partners_appear(tv, seen, fps, p, at=arrived)
                segs.append(Segment(track=tv.id, start=max(arrived - margin, 0), end=arrived,
                                    kind="appear", size=size, partners=partners,
                                    partner_kind=kind))
        elif tv.first_seen > first_frame + margin:
            partners, kind = _partners_appear(tv, seen, fps, p)
            segs.append(Segment(track=tv.id, start=max(tv.first_seen - margin, 0),
                                end=tv.first_seen, kind="appear", size=size, partners=partners,
                                partner_kind=kind))
        if tv.last_seen < last_frame - margin:
            partners, kind = _partners_vanish(tv, seen, fps, p)
            segs.append(Segment(track=tv.id, start=tv.last_seen,
                                end=min(tv.last_seen + margin, n_frames - 1), kind="vanish",
                                size=size, partners=partners, partner_kind=kind))
    if hands is not None:
        segs = [replace(s, hand=_hand_near(by_id[s.track], s, hands, fps, p)) for s in segs]
    if arrivals is not None:
        segs = [replace(s, end_visible=s.track in arrivals) for s in segs]
    segs.sort(key=lambda s: (s.start, s.end, s.track))
    return segs


def _hand_near(tv: TrackView, seg: Segment, hands: Mapping[int, NDArray[np.float64]],
               fps: float, p: SegmentParams) -> float:
    """In [0, 1]: 1 when a hand box touched the object's box within ``hand_window_s`` of the
    segment, decaying with the gap between them (in object sizes)."""
    w = int(round(p.hand_window_s * fps))
    best = 0.0
    for f in range(seg.start - w, seg.end + w + 1):
        hb = hands.get(f)
        if hb is None or len(hb) == 0:
            continue
        ob = tv.box_at(f) if tv.box_at(f) is not None else tv.box_at(tv.first_seen)
        if ob is None:
            continue
        size = max(float(np.sqrt(box_area(ob))), 1.0)
        for h in hb:
            best = max(best, float(np.exp(-box_gap(ob, h) / size)))
            if best >= 1.0:
                return 1.0
    return best


def _normalise(w: dict[int, float]) -> dict[int, float]:
    z = sum(w.values())
    return {k: v / z for k, v in w.items()} if z > 0 else {}


def _partners_move(tv: TrackView, seen: SeenBoxes, far_frame: int,
                   far_box: NDArray[np.float64], end_box: NDArray[np.float64], end: int,
                   fps: float, p: SegmentParams) -> tuple[dict[int, float], str]:
    """Who the moving track met: the object it ended on (stack, cover), else the one closest at
    its far point (pour). ``seen`` holds every track's seen boxes (all read at once)."""
    win = int(round(p.partner_window_s * fps))
    ob, has_ob = seen.boxes_at(end)
    # overlap_fraction(ob, end_box) of every track's box at the end, the same arithmetic
    iw = np.minimum(ob[:, 2], end_box[2]) - np.maximum(ob[:, 0], end_box[0])
    ih = np.minimum(ob[:, 3], end_box[3]) - np.maximum(ob[:, 1], end_box[1])
    area = np.maximum((ob[:, 2] - ob[:, 0]) * (ob[:, 3] - ob[:, 1]), 1e-9)
    ok = has_ob & (iw > 0) & (ih > 0)
    ov = np.zeros(len(ob))
    ov[ok] = iw[ok] * ih[ok] / area[ok]
    fb, has_fb = seen.boxes_at(far_frame)
    # box_gap(far_box, fb) and its weight for every track's box at the far point
    dx = np.maximum(np.maximum(far_box[0] - fb[:, 2], fb[:, 0] - far_box[2]), 0.0)
    dy = np.maximum(np.maximum(far_box[1] - fb[:, 3], fb[:, 1] - far_box[3]), 0.0)
    scale = max(p.beside_scale_sizes * float(np.sqrt(box_area(far_box))), p.min_scale_px)
    near = np.exp(-np.hypot(dx, dy) / scale)
    last = seen.last_seen
    other = seen.ids != tv.id
    # it ended on top of another track: covered if that one vanished then, else stacked on
    on = other & has_ob & (ov > p.on_top_overlap)
    if on.any():
        vanished = (far_frame - win <= last) & (last <= end + win)
        w = np.where(vanished, ov * p.covered_weight, ov)
        under = dict(zip(seen.ids[on].tolist(), w[on].tolist(), strict=True))
        vanished_any = bool((on & (last <= end + win)).any())
        return _normalise(under), "covered" if vanished_any else "under"
    keep = other & has_fb & (near > p.beside_min_weight)
    beside = dict(zip(seen.ids[keep].tolist(), near[keep].tolist(), strict=True))
    return _normalise(beside), "beside"


def _partners_vanish(tv: TrackView, seen: SeenBoxes,
                     fps: float, p: SegmentParams) -> tuple[dict[int, float], str]:
    """Containers the track vanished into or under (every track's boxes read at once)."""
    last = tv.box_at(tv.last_seen)
    assert last is not None  # tracks with seen frames only
    win = int(round(p.partner_window_s * fps))
    best = np.zeros(len(seen.views))
    for f in (tv.last_seen, tv.last_seen + win // 2, tv.last_seen + win):
        ob, has = seen.boxes_at(f)
        ok = has & seen.seen_near(f, win)
        best = np.maximum(best, np.where(ok, overlap_fractions(last, ob), 0.0))
    keep = (seen.ids != tv.id) & (best > p.into_overlap)
    return _normalise(dict(zip(seen.ids[keep].tolist(), best[keep].tolist(), strict=True))), "into"


def _partners_appear(tv: TrackView, seen: SeenBoxes,
                     fps: float, p: SegmentParams,
                     at: int | None = None) -> tuple[dict[int, float], str]:
    """A track that vanished where this one appeared (replaced it)."""
    t0 = tv.first_seen if at is None else at
    first = tv.box_at(t0) if at is None else tv.box_at(tv.last_seen)
    assert first is not None
    win = int(round(p.replaced_window_s * fps))
    ob = seen.last_boxes
    # box_gap(first, ob) of every track's last seen box, the same arithmetic
    dx = np.maximum(np.maximum(first[0] - ob[:, 2], ob[:, 0] - first[2]), 0.0)
    dy = np.maximum(np.maximum(first[1] - ob[:, 3], ob[:, 1] - first[3]), 0.0)
    scale = max(p.beside_scale_sizes * float(np.sqrt(box_area(first))), p.min_scale_px)
    near = np.exp(-np.hypot(dx, dy) / scale)
    last = seen.last_seen
    keep = (seen.ids != tv.id) & (seen.n_seen > 0) & (t0 - win <= last) & (last <= t0) \
        & (near > p.replaced_min_weight)
    return _normalise(dict(zip(seen.ids[keep].tolist(), near[keep].tolist(), strict=True))), \
        "replaced"


def _conditions(seg: Segment) -> dict[str, bool]:
    """The segment facts a verb row's shape entries may depend on (verbs.CONDITIONS)."""
    return {"has_partners": bool(seg.partners),
            "on_top": seg.partner_kind in ("under", "covered"),
            "covered": seg.partner_kind == "covered",
            "replaced_partner": seg.partner_kind == "replaced" and bool(seg.partners)}


def segment_shape(seg: Segment, table: VerbTable | None = None) -> str | None:
    """The shape of a segment (``"rubbed"``, ``"returned"``, ``"rotated"``, ``"moved"``,
    ``"appear"``, ``"vanish"``), the first of the table's order that fits; ``None`` if none."""
    t = table or default_table()
    th = t.thresholds
    size = max(seg.size, 1.0)
    moved = seg.kind == "move" and seg.displacement > th.moved_sizes * size
    returned = seg.kind == "move" and seg.path > th.returned_path_sizes * size \
        and seg.displacement < th.returned_disp_of_path * seg.path
    fits = {"rubbed": returned and seg.reversals >= th.rubbed_reversals,
            "returned": returned,
            "rotated": seg.aspect_change > th.rotated_log_aspect
            and seg.displacement < th.rotated_disp_sizes * size and not moved,
            "moved": moved, "appear": seg.kind == "appear", "vanish": seg.kind == "vanish"}
    return next((k for k in t.order if fits[k]), None)


def shape_likelihood(seg: Segment, verb: str, floor: float = 0.05,
                     table: VerbTable | None = None) -> float:
    """``p(shape of seg | verb)`` from the verb's row of the table, at least ``floor``."""
    t = table or default_table()
    shape = segment_shape(seg, t)
    if shape is None:
        return floor
    entry = t.row(verb).shapes.get(shape)
    return floor if entry is None else max(floor, t.level(entry, _conditions(seg), floor))


def hand_factor(seg: Segment, table: VerbTable | None = None) -> float:
    """People do things with their hands: a change no hand came near is the detector's, not an
    event. ``no_hand + (1 - no_hand) * hand`` when a hand detector looked, 1 when unknown."""
    if seg.hand is None:
        return 1.0
    t = table or default_table()
    return t.no_hand + (1.0 - t.no_hand) * seg.hand


def rest_factor(seg: Segment, verb: str, table: VerbTable | None = None) -> float:
    """Verbs that leave the object standing in view: an object not seen at the end was more
    likely carried through (or a detector's ghost) than put down, unless something hid it."""
    t = table or default_table()
    return t.hidden_at_end if seg.end_visible is False and t.row(verb).leaves_in_view else 1.0


def verb_likelihood(seg: Segment, verb: str | None, floor: float = 0.05,
                    table: VerbTable | None = None) -> float:
    """``p(segment looks like this | it is the event "verb")``, in ``[floor, 1]``: the hand,
    rest and shape factors (:func:`hand_factor`, :func:`rest_factor`, :func:`shape_likelihood`)
    of the verb table (:mod:`g2tr_belief.verbs`)."""
    if verb is None:
        return 1.0
    t = table or default_table()
    return max(floor, hand_factor(seg, t) * rest_factor(seg, verb, t)
               * shape_likelihood(seg, verb, floor, t))


def role_distribution(seg: Segment, verb: str | None, role: str,
                      eps: float | None = None, table: VerbTable | None = None) -> dict[int, float]:
    """Which track plays ``role`` in the event ``seg``: track id -> probability.

    The acted-on track is the ``object``; the ``target`` is the segment's partner (receiver of a
    pour, container of a put_in, object covered or stacked on) when its partner kind is one the
    verb's row allows (``partner_kinds``; any when the row names none). A verb whose row has
    ``covered_reads_reversed`` (cover) reads a vanish segment from the covered object: the partner
    that covered it is the object, the vanished track the target. Mass ``eps`` (the table's
    ``roles.eps`` by default) stays with the other role's track, so a misread segment costs
    probability, not the answer.
    """
    t = table or default_table()
    e = t.role_eps if eps is None else eps
    row = None if verb is None else t.row(verb)
    kinds = None if row is None else row.partner_kinds
    fits = kinds is None or seg.partner_kind in kinds
    reversed_vanish = row is not None and row.covered_reads_reversed and seg.kind == "vanish"
    if role == "target" and seg.partners and fits:
        return _partner_roles(seg, e)
    if role == "target":
        if reversed_vanish:
            return {seg.track: 1.0}
        if row is not None and row.handled_receiver is not None:
            # a receiver that was itself handled (lifted to the bottle, put back): the handled
            # object may be the receiver, at a discount against a pour seen from the source
            return {seg.track: row.handled_receiver}
        return {}
    if reversed_vanish and seg.partners:
        # the cover event seen from the covered object: the cup that covered it is the object
        return _partner_roles(seg, e)
    return {seg.track: 1.0}


def _partner_roles(seg: Segment, eps: float) -> dict[int, float]:
    """The partners with ``1 - eps`` of the mass, the acted-on track with ``eps``."""
    d = {k: (1 - eps) * v for k, v in seg.partners.items()}
    d[seg.track] = d.get(seg.track, 0.0) + eps
    return d
