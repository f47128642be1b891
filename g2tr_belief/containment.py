"""The containment graph: who holds or covers whom, with probabilities.

For a track not seen at the end, the hypotheses are: *held by track k* (inside or under it), *in
place* (still where it was last seen, undetected or hidden by something that has not moved) and
*gone* (taken out of view). A hand-over starts when the track stops being seen while overlapping a
container, or while carried on into one (its last motion followed for ``heading_s``: a ball
lost a step before it dropped into the bowl); it hardens when the container moves and the object is not seen at its old place (each
such frame multiplies the *in place* hypothesis by the detector's miss probability); a track seen
again is free. ``occluder`` answers name a holder and weigh in through the occluder card.

The graph is a :class:`networkx.DiGraph` with an edge ``j -> k`` weighted by ``p(holder(j) = k)``;
nesting (a ball in a cup in a box) is a path. The *carrier* of a track is the outermost visible
object up that path, whose box answers for it.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field

import networkx as nx
import numpy as np
from numpy.typing import NDArray

from .geometry import box_area, box_iou, overlap_fraction, overlap_fractions
from .history import SeenBoxes, TrackView
from .interaction import CONTAINER_CLASSES

__all__ = ["Holder", "HolderBelief", "ContainmentParams", "infer_holders", "containment_graph",
           "carrier_distribution", "GONE", "IN_PLACE"]

GONE = "gone"
IN_PLACE = "in_place"


@dataclass(frozen=True, slots=True)
class ContainmentParams:
    """Priors and evidence weights of the holder hypotheses (probabilities unless a unit is
    given; an object's size is the square root of its box area, px)."""

    p_gone: float = 0.1  # prior that a vanished object left the view
    p_gone_at_border: float = 0.5  # vanished at the image border
    p_gone_when_covered: float = 0.02  # vanished well inside a container's box
    p_in_place: float = 0.15  # prior that it is still where it was last seen, undetected
    container_weight: float = 3.0  # prior odds multiplier for container classes
    p_detect: float = 0.9  # detector's chance to see an uncovered object (from its card)
    window_s: float = 1.0  # how long after vanishing a holder may still arrive (cover)
    min_overlap: float = 0.3  # share of the last box under a track for it to be a holder
    occluder_accuracy: float = 0.75  # chance an occluder answer names the true holder
    border_margin_sizes: float = 0.5  # object sizes from the image edge: vanished at the border
    container_class_p: float = 0.3  # class probability of a container word that makes a container
    well_inside: float = 0.5  # overlap x class weight, as a share of container_weight: covered
    cover_overlap: float = 0.3  # share of the old place under a box (or hand) that hides it
    occluder_min_overlap: float = 0.3  # an occluder answer's box must overlap a holder this much
    real_scale: float = 3.0  # sightings: p_real = 1 - exp(-n_seen / real_scale)
    unknown_class_similarity: float = 0.5  # class similarity of tracks with no class evidence
    successor_max_shared: int = 3  # frames seen together beyond which a newer track is another
    successor_gap_sizes: float = 0.5  # holder sizes: scale of a successor's gap to a holder
    successor_place_floor: float = 0.3  # share of a successor's fit that needs no place evidence
    successor_min_fit: float = 0.05  # successors fitting less are dropped
    # prior odds of "came back as a newer track of its class" vs held: new objects rarely enter
    # a table scene mid-video, hidden ones are often brought out again
    successor_weight: float = 5.0
    max_hardening_frames: int = 30  # cap on the number of miss frames counted (misses correlate)
    p_run_lost: float = 0.02  # chance a tracker run loses an object that stays in view (its card)
    run_match_iou: float = 0.5  # a run's last box this close to a track's box there: its object
    occluder_named_overlap: float = 0.3  # prior overlap of a holder only an occluder answer names
    occluder_named_touch: float = 0.05  # ... which must have covered this much of the last box
    # a track lost while carried on: its last motion (over heading_fit_s before it vanished, at
    # least heading_min_sizes of its size a second) followed for heading_s finds what it went
    # into (a ball lost a step before it dropped into the bowl); 0 turns it off
    heading_s: float = 0.5
    heading_fit_s: float = 1.0
    heading_min_sizes: float = 1.0
    # a track that vanished with nothing over it or heading for it, its old place seen clear at
    # least carried_min_misses times: carried off unseen, into a container seen after it
    # vanished that is larger than it (prior p_carried_unseen, shared by p_real) or out of view
    # (p_gone); 0 turns it off
    p_carried_unseen: float = 0.3
    carried_min_misses: int = 2


@dataclass(frozen=True, slots=True)
class Holder:
    """One hypothesis: ``holder`` is a track id, :data:`GONE` or :data:`IN_PLACE`.

    ``kind`` is ``"in"`` when the track is inside or under ``holder``, ``"as"`` when it came
    back into view as the newer track ``holder`` (taken out, or seen again where the tracker could
    not re-identify it).
    """

    holder: int | str
    p: float
    kind: str = "in"


# the evidence key of a track carried off unseen (its holders are the containers in view then)
CARRIED_UNSEEN = "carried off unseen (containers in view)"


@dataclass(frozen=True, slots=True)
class HolderBelief:
    """The holder distribution of one track at the end of the video."""

    track: int
    hypotheses: tuple[Holder, ...]
    since: int  # frame the track was last seen
    log_evidence: Mapping[str, float] = field(default_factory=dict)
    # which belief made it: "factored" (this module) or "particles" (lookalikes.py, where the
    # holders are look-alikes that came close or several)
    source: str = "factored"

    def p(self, holder: int | str) -> float:
        return sum(h.p for h in self.hypotheses if h.holder == holder)


def _covered(box: NDArray[np.float64], others: Sequence[NDArray[np.float64]],
             min_share: float = 0.3) -> bool:
    """More than ``min_share`` of ``box`` lies under one of ``others``."""
    return any(overlap_fraction(box, o) > min_share for o in others)


def _uncovered_frames(tv: TrackView, last: NDArray[np.float64], tracks: Sequence[TrackView],
                      frames: NDArray[np.int64], hands: Mapping[int, NDArray[np.float64]],
                      min_share: float) -> int:
    """How many of ``frames`` (increasing) had ``last`` clear: no other track seen then, and no
    hand, covering more than ``min_share`` of it (:func:`_covered` of every frame's seen boxes,
    taken per track over all its seen frames at once)."""
    if not len(frames):
        return 0
    covered = np.zeros(len(frames), dtype=bool)
    lo, hi = int(frames[0]), int(frames[-1])
    for o in tracks:
        if o.id == tv.id:
            continue
        sf = o.seen_frames
        a, b = np.searchsorted(sf, [lo, hi + 1])
        if a == b:
            continue
        share = overlap_fractions(last, o.seen_boxes[a:b])
        hit = sf[a:b][share > min_share]
        if hit.size:
            covered |= np.isin(frames, hit)
    if hands:
        for i, f in enumerate(frames.tolist()):
            hb = hands.get(f)
            if not covered[i] and hb is not None and _covered(last, list(hb), min_share):
                covered[i] = True
    return int((~covered).sum())


def infer_holders(tracks: Sequence[TrackView], dense_frames: NDArray[np.int64], fps: float,
                  params: ContainmentParams | None = None,
                  occluders: Sequence[tuple[int, NDArray[np.float64]]] = (),
                  hand_boxes: Mapping[int, NDArray[np.float64]] | None = None,
                  end_frame: int | None = None,
                  image_size: tuple[int, int] | None = None,
                  run_losses: Sequence[tuple[int, int, NDArray[np.float64]]] = ()
                  ) -> dict[int, HolderBelief]:
    """Holder beliefs at ``end_frame`` for every track not seen then and looked for since.

    A track is looked for after its last sighting when a whole-image detector stream is there
    (its silence after a frame is read as seeing nothing: detectors often write no record for an
    empty frame), or a single-object run that followed it looked again and lost it
    (``run_losses``). One nobody looked for since (a run that still had it at its last look, and
    no detector stream) is where it was last seen: it gets no holder belief.

    Parameters
    ----------
    tracks : every object track (hands excluded).
    dense_frames : (D,) frames at which a detector looked at the whole image, so that an object
        not reported there was not seen.
    occluders : ``(frame, box)`` answers of "what hid it"; each is matched to the track whose box
        at that frame overlaps most.
    hand_boxes : frame -> (H, 4) hand boxes; a hand over the old place explains a miss.
    end_frame : the frame the answer is for (default: the last dense frame).
    image_size : (w, h) px; an object that vanished at the border is more likely gone.
    run_losses : ``(last_seen, lost, box)`` of every run that lost its object: it saw it last at
        frame ``last_seen`` in ``box`` and found no mask from frame ``lost`` on. It counts for
        the track seen there in that box (IoU ``run_match_iou``); each loss multiplies *in place*
        by ``p_run_lost``, the run's chance of losing an object that stayed in view.
    """
    p = params or ContainmentParams()
    dense = np.asarray(dense_frames, dtype=np.int64)
    end = int(dense[-1]) if end_frame is None and len(dense) else int(end_frame or 0)
    win = int(round(p.window_s * fps))
    hands = hand_boxes or {}
    out: dict[int, HolderBelief] = {}
    seen = SeenBoxes.of(tracks)
    for tv in tracks:
        if tv.n_seen == 0:
            continue
        if tv.seen_near(end, 0) or tv.last_seen >= end:
            continue
        t0 = tv.last_seen
        last = tv.box_at(t0)
        assert last is not None
        lost_runs = _losses_of(tv, t0, run_losses, p.run_match_iou)
        if not lost_runs and not len(dense):
            continue  # nobody looked for it since its last sighting
        logw: dict[int | str, float] = {GONE: math.log(p.p_gone), IN_PLACE: math.log(p.p_in_place)}
        # Things leave the view across its border; one that vanished well inside the image,
        # under or in something, is far less likely gone than hidden.
        if image_size is not None:
            w_img, h_img = image_size
            size = math.sqrt(max(float(box_area(last)), 1.0))
            margin = min(last[0], last[1], w_img - last[2], h_img - last[3])
            if margin < p.border_margin_sizes * size:
                logw[GONE] = math.log(p.p_gone_at_border)
        # the most of `last` under each other track's box, over a few frames after it vanished
        best_all = _most_under(seen, last, t0, t0 + win, win)
        v = _heading(tv, p, fps)
        if v is not None:
            best_all = np.maximum(best_all, _most_under_ahead(seen, last, v, t0,
                                                              int(round(p.heading_s * fps)), win))
        for i, other in enumerate(tracks):
            if other.id == tv.id or other.n_seen == 0 or other.first_seen > t0 + win:
                continue
            best = float(best_all[i])
            if best < p.min_overlap:
                continue
            logw[other.id] = math.log(best * _container_weight(other, p)
                                      * p_real(other, p.real_scale))
        # a holder only an occluder answer names ("what hid it?": the cup) joins the hypotheses,
        # if it ever came over the place the object was last seen: one that stayed away could
        # not have hidden it there (the question is asked of objects merely missed too)
        for f, box in occluders:
            if t0 - win <= f <= end:
                k = _occluder_track(tracks, tv.id, f, box, p.occluder_min_overlap)
                if k is not None and k not in logw:
                    i, other = next((i, o) for i, o in enumerate(tracks) if o.id == k)
                    if _most_under(seen, last, t0 - win, end, win)[i] < p.occluder_named_touch:
                        continue
                    logw[k] = math.log(p.occluder_named_overlap * _container_weight(other, p)
                                       * p_real(other, p.real_scale))
        held_ids = [k for k in logw if isinstance(k, int)]
        # Hardening: frames after vanishing where the old place was clear and it was not seen.
        later = dense[(dense > t0 + win) & (dense <= end)]
        misses = min(_uncovered_frames(tv, last, tracks, later, hands, p.cover_overlap),
                     p.max_hardening_frames)
        carried = _carried_into(tv, last, t0, tracks, p) if not held_ids and \
            p.p_carried_unseen > 0 and misses >= p.carried_min_misses else {}
        succ = _successors(tv, last, tracks, held_ids, win, p)
        if held_ids and max(math.exp(logw[k]) for k in held_ids) >= \
                p.well_inside * p.container_weight \
                and logw[GONE] == math.log(p.p_gone):
            logw[GONE] = math.log(p.p_gone_when_covered)
        if held_ids:
            # the holder prior shares (1 - p_gone - p_in_place) by overlap and class
            z = math.log(sum(math.exp(logw[k]) for k in held_ids))
            for k in held_ids:
                logw[k] = logw[k] - z + math.log(1 - p.p_gone - p.p_in_place)
        else:
            s = p.p_gone + p.p_in_place
            logw[GONE] = math.log(p.p_gone / s)
            logw[IN_PLACE] = math.log(p.p_in_place / s)
        if carried:
            # carried off unseen: into one of the containers in view, or out of it (gone)
            s_all = p.p_gone + p.p_in_place
            z = sum(carried.values())
            for k, wk in carried.items():
                logw[k] = math.log(p.p_carried_unseen * wk / z / s_all)
        for n, fit in succ.items():
            logw[f"as:{n}"] = math.log(p.successor_weight * fit * (1 - p.p_gone - p.p_in_place))
        evidence: dict[str, float] = {}
        if carried:
            evidence[CARRIED_UNSEEN] = float(len(carried))
        if misses:
            logw[IN_PLACE] += misses * math.log(1 - p.p_detect)
            evidence["old place clear, not seen (frames)"] = float(misses)
        if lost_runs:
            logw[IN_PLACE] += lost_runs * math.log(p.p_run_lost)
            evidence["a tracker run lost it (runs)"] = float(lost_runs)
        # A holder that is itself gone at the end does not make the object gone; fine as is.
        for f, box in occluders:
            # "what hid it?" names the true holder with the card's accuracy, else one of the
            # other hypotheses (another track, or something when it was not hidden at all)
            if f < t0 - win or f > end:
                continue
            ids = [k for k in logw if isinstance(k, int)]
            if not ids:
                continue
            ov = {k: _box_overlap_at(tracks, k, f, box) for k in ids}
            named = max(ov, key=lambda k: ov[k])
            if ov[named] < p.occluder_min_overlap:
                continue
            n = len(logw)
            for h in logw:
                logw[h] += math.log(p.occluder_accuracy if h == named else
                                    (1 - p.occluder_accuracy) / max(n - 1, 1))
            evidence[f"occluder answer names track {named}"] = 1.0
        keys = list(logw)
        lw = np.array([logw[k] for k in keys])
        lw = lw - np.logaddexp.reduce(lw)
        hyps = tuple(sorted((Holder(int(k[3:]), float(np.exp(v)), "as")
                             if isinstance(k, str) and k.startswith("as:")
                             else Holder(k, float(np.exp(v)))
                             for k, v in zip(keys, lw, strict=True)),
                            key=lambda h: -h.p))
        out[tv.id] = HolderBelief(track=tv.id, hypotheses=hyps, since=t0, log_evidence=evidence)
    return out


def _most_under(seen: SeenBoxes, last: NDArray[np.float64], f0: int, f1: int,
                win: int) -> NDArray[np.float64]:
    """The most of ``last`` under each track's box (n,), over the frames of ``[f0, f1]`` a
    quarter of ``win`` apart where that track was seen within ``2 win`` (all tracks at once:
    the same arithmetic as :func:`overlap_fraction`, :func:`overlap_fractions`)."""
    best = np.zeros(len(seen.views))
    for f in range(max(f0, 0), f1 + 1, max(1, win // 4)):
        ob, has = seen.boxes_at(f)
        ok = has & seen.seen_near(f, 2 * win)
        best = np.maximum(best, np.where(ok, overlap_fractions(last, ob), 0.0))
    return best


def _carried_into(tv: TrackView, last: NDArray[np.float64], t0: int,
                  tracks: Sequence[TrackView], p: ContainmentParams) -> dict[int, float]:
    """Containers ``tv`` may have been carried into unseen: tracks of a container class seen
    after it vanished whose box is larger than ``last`` both ways, each with its ``p_real``."""
    w, h = float(last[2] - last[0]), float(last[3] - last[1])
    out: dict[int, float] = {}
    for o in tracks:
        if o.id == tv.id or o.n_seen == 0 or o.last_seen <= t0 or \
                _container_weight(o, p) <= 1.0:
            continue
        b = o.box_at(o.last_seen)
        assert b is not None
        if float(b[2] - b[0]) > w and float(b[3] - b[1]) > h:
            out[o.id] = p_real(o, p.real_scale)
    return out


def _heading(tv: TrackView, p: ContainmentParams, fps: float) -> NDArray[np.float64] | None:
    """The velocity (px/frame, (2,)) of ``tv`` between its last two sightings, when they are at
    most ``heading_fit_s`` apart and it moved by at least ``heading_min_sizes`` of its size a
    second (a carry it was lost in); ``None`` when it was still, seen once, or ``heading_s`` is
    0."""
    sf = tv.seen_frames
    if p.heading_s <= 0 or len(sf) < 2:
        return None
    dt = float(sf[-1] - sf[-2])
    if dt <= 0 or dt > p.heading_fit_s * fps:
        return None
    b = tv.seen_boxes[-2:]
    c = np.stack([(b[:, 0] + b[:, 2]) / 2, (b[:, 1] + b[:, 3]) / 2], axis=1)
    v = (c[1] - c[0]) / dt
    size = math.sqrt(max(float(box_area(b[-1])), 1.0))
    if float(np.hypot(*v)) * fps < p.heading_min_sizes * size:
        return None
    return v


def _most_under_ahead(seen: SeenBoxes, last: NDArray[np.float64], v: NDArray[np.float64],
                      t0: int, ahead: int, win: int) -> NDArray[np.float64]:
    """:func:`_most_under` of ``last`` carried on at ``v`` px/frame: at each frame ``t0 + d``
    (``0 < d <= ahead``, a quarter of ``win`` apart) the box ``last`` shifted by ``d v``, under
    each track's box there."""
    best = np.zeros(len(seen.views))
    shift = np.array([v[0], v[1], v[0], v[1]])
    for d in range(max(1, win // 4), ahead + 1, max(1, win // 4)):
        ob, has = seen.boxes_at(t0 + d)
        ok = has & seen.seen_near(t0 + d, 2 * win)
        best = np.maximum(best, np.where(ok, overlap_fractions(last + d * shift, ob), 0.0))
    return best


def _container_weight(tv: TrackView, p: ContainmentParams) -> float:
    """Prior odds multiplier of ``tv`` as a holder: ``container_weight`` for a container class."""
    is_container = any(tv.class_p(c) > p.container_class_p for c in CONTAINER_CLASSES) \
        or tv.top_class in CONTAINER_CLASSES
    return p.container_weight if is_container else 1.0


def _losses_of(tv: TrackView, t0: int, run_losses: Sequence[tuple[int, int, NDArray[np.float64]]],
               min_iou: float) -> int:
    """How many of ``run_losses`` lost ``tv`` after ``t0``: runs whose last box was ``tv``'s."""
    n = 0
    for seen, lost, box in run_losses:
        if lost <= t0 or seen > t0 or seen < tv.first_seen:
            continue
        b = tv.box_at(seen)
        if b is not None and box_iou(b, box) >= min_iou:
            n += 1
    return n


def _occluder_track(tracks: Sequence[TrackView], exclude: int, f: int, box: NDArray[np.float64],
                    min_overlap: float) -> int | None:
    """The track (not ``exclude``) whose box at frame ``f`` overlaps the occluder answer's
    ``box`` most, when by at least ``min_overlap``."""
    best, k = 0.0, None
    for tv in tracks:
        b = tv.box_at(f) if tv.id != exclude else None
        if b is None:
            continue
        ov = max(overlap_fraction(b, box), overlap_fraction(box, b))
        if ov > best:
            best, k = ov, tv.id
    return k if best >= min_overlap else None


def p_real(tv: TrackView, scale: float = 3.0) -> float:
    """Chance a track is a real object rather than a run of false detections, from how often it
    was seen: ``1 - exp(-n_seen / scale)`` (3 sightings: 0.63, 10: 0.96)."""
    return 1.0 - math.exp(-tv.n_seen / scale)


def _class_similarity(a: TrackView, b: TrackView, unknown: float = 0.5) -> float:
    """``sum_c p_a(c) p_b(c)``: the chance two tracks are of the same class (``unknown`` if
    either has no class evidence)."""
    if not a.class_logp or not b.class_logp:
        return unknown
    return float(sum(a.class_p(c) * b.class_p(c) for c in a.class_logp))


def _successors(tv: TrackView, last: NDArray[np.float64], tracks: Sequence[TrackView],
                holder_ids: Sequence[int], win: int,
                p: ContainmentParams | None = None) -> dict[int, float]:
    """Tracks born after ``tv`` vanished, where it vanished or out of one of its holders, with a
    fit in (0, 1] (class similarity times place)."""
    p = p or ContainmentParams()
    out: dict[int, float] = {}
    by_id = {o.id: o for o in tracks}
    mine = set(tv.seen_frames.tolist())
    for n in tracks:
        if n.id == tv.id or n.n_seen == 0 or n.first_seen <= tv.last_seen - win:
            continue
        if tv.origin is not None and n.origin == tv.origin:
            continue  # the tracker jumped from one to the other: two objects
        # born a little before this one was last seen is allowed (the tracker started a new
        # track while the old one was still coasting), seen together for long is not
        if len(mine & set(n.seen_frames.tolist())) > p.successor_max_shared:
            continue
        first = n.box_at(n.first_seen)
        assert first is not None
        place = overlap_fraction(first, last)
        for k in holder_ids:
            hb = by_id[k].box_at(n.first_seen)
            if hb is None:
                continue
            size = math.sqrt(max(float(box_area(hb)), 1.0))
            # the largest of the four edge gaps (not geometry.box_gap's Euclidean distance)
            gap = max(hb[0] - first[2], first[0] - hb[2], hb[1] - first[3], first[1] - hb[3], 0.0)
            place = max(place, math.exp(-gap / (p.successor_gap_sizes * size)))
        # a hand may carry it some way before letting go: the place only adds to the fit
        fit = (p.successor_place_floor + (1 - p.successor_place_floor) * place) \
            * _class_similarity(tv, n, p.unknown_class_similarity) * p_real(n, p.real_scale)
        if fit > p.successor_min_fit:
            out[n.id] = fit
    return out


def _box_overlap_at(tracks: Sequence[TrackView], k: int, f: int,
                    box: NDArray[np.float64]) -> float:
    for tv in tracks:
        if tv.id == k:
            b = tv.box_at(f)
            return 0.0 if b is None else max(overlap_fraction(b, box), overlap_fraction(box, b))
    return 0.0


def containment_graph(holders: Mapping[int, HolderBelief], min_p: float = 0.01) -> nx.DiGraph:
    """Edges ``j -> k`` with attribute ``p`` for every holder hypothesis with mass >= ``min_p``."""
    g = nx.DiGraph()
    for j, hb in holders.items():
        g.add_node(j)
        for h in hb.hypotheses:
            if h.p >= min_p:
                g.add_edge(j, h.holder, p=h.p, kind=h.kind)
    return g


def carrier_distribution(track: int, holders: Mapping[int, HolderBelief],
                         cache: dict[int, dict[int | str, float]] | None = None,
                         _path: frozenset[int] = frozenset(),
                         min_p: float = 1e-4, _mass: float = 1.0) -> dict[int | str, float]:
    """Distribution of the carrier of ``track`` at the end: track id (whose box answers), or
    :data:`GONE`. ``IN_PLACE`` resolves to the track itself (its last box answers).

    The holder graph may hold cycles (two hypotheses pointing at each other); an edge that
    closes one answers with the track it starts from. Pass one ``cache`` to many calls on the
    same holders: each track is resolved once. Branches whose probability along the path falls
    under ``min_p`` are dropped (and the rest renormalised), which bounds the work by the number
    of chains with at least that mass, whatever the depth.
    """
    if cache is not None and track in cache:
        return cache[track]
    if track in _path:
        return {track: 1.0}
    hb = holders.get(track)
    if hb is None:
        return {track: 1.0}
    out: dict[int | str, float] = {}
    cyclic = False
    for h in hb.hypotheses:
        if _mass * h.p < min_p:
            continue
        if h.holder == GONE:
            out[GONE] = out.get(GONE, 0.0) + h.p
        elif h.holder == IN_PLACE:
            out[track] = out.get(track, 0.0) + h.p
        else:
            assert isinstance(h.holder, int)
            if h.holder in _path or h.holder == track:
                cyclic = True
            sub = carrier_distribution(h.holder, holders, None, _path | {track}, min_p,
                                       _mass * h.p)
            for c, q in sub.items():
                out[c] = out.get(c, 0.0) + h.p * q
    z = sum(out.values())
    if z > 0:
        out = {k: v / z for k, v in out.items()}
    if cache is not None and not cyclic and not _path:
        cache[track] = out
    return out
