"""Several objects a query: the answer set of a plural request ("all the cups I poured into",
"the two cloths I dropped", "everything I put in the box").

The singular posterior (:mod:`.posterior`) holds that exactly one object is wanted and one
segment is the event. A plural request asks for every object that fits, so here each track ``j``
has its own **membership** ``m_j`` ("it did the event and fits the words"), and memberships are
taken as independent given the evidence (the factored model)::

    p(m_j) = fit(j) * took_part(j)
    fit(j) = p(class word | j) * prod_c p(colour c | j) * p(holds ref | j)
    took_part(j) = 1 - prod_s (1 - pi_s * p(j plays the role in s) * partner_fit(s, j))
    odds(pi_s) = odds(event_prior) * verb_lik(s) / other_shape * time_lr(s)
    time_lr(s) = recall * g(s) + (1 - recall)

``fit`` reads the same word evidence as the identity belief (:mod:`.identity`: the share of a
track's detections naming the class word, its colour shares; a word with no evidence on the track
is ``unknown``); ``pi_s`` is the probability that segment ``s`` is one of the asked events: its
shape's likelihood under the verb (:func:`~g2tr_belief.interaction.verb_likelihood`) against
``other_shape`` (what another action makes of a shape: the verb table's ``mid``), and the time
answers. A localizer asked for every such event lists each one with probability ``recall`` (one
minus its card's outlier rate), so an event that no answer points at loses a factor
``1 - recall``, not its membership; ``g(s)`` is the density of the best answer near ``s``'s padded
span over the uniform density of an answer about any other moment. ``partner_fit`` is how well the
event's other participant fits a ``partner`` relation ("in *the box*"), relative to the track
that fits it best (the request presumes its partner: a colour no detector names cannot rule
the white bowl out).

The segments ``s`` are read **trip by trip** (:func:`trips`): one motion of the tracks that
rests again where it rested before, with a rest elsewhere between (a bottle taken to a cup,
stopped there, brought back, then to the next cup) is cut into its round trips, each its own
event with its own shape (a return, however short) and time. A receiver beside the path is
read at the mover's **stops** (:func:`stops`): the objects within reach there, and, for a verb
that tilts the mover towards its target (pour), the stop's tilt (:func:`lean`: the source's
box grows on the side it pours towards): the object it points at is the receiver and the
stop's odds take ``tilt_lr`` (``tilt_seen / tilt_other``; ``(1 - tilt_seen) / (1 -
tilt_other)`` at a stop with no tilt), an object off the tilt keeps ``lean_miss``. A source
already beside its receiver pours without a trip: a tilt wherever a track stood (:func:`tilts`)
towards an object beside it is a pour of odds ``odds(event_prior) * tilt_seen / tilt_other *
time_lr``. An appearance of a track where it was seen before (a hand hid it) is no event.

The answer set is the most probable set under independent membership and a prior over how
many members there are. For ``count == "all"`` the set ``S`` has probability
``p(S) = w(|S|) prod_{j in S} m_j prod_{j not in S} (1 - m_j) / sum_n w(n) e_n``, ``e_n`` the
probability that exactly ``n`` tracks are members (a dynamic programme over the tracks) and
``w`` the count's prior weight (:func:`count_weights`): none is ruled out (the request presumes
one), one member weighs ``single_weight`` (a plural presumes several: a person asking for one
object says "the cup"), two or more weigh 1. The most probable set of ``n`` members is the
``n`` most probable tracks; the answer is the best of these over ``n``, and its ``p`` is the
probability that the wanted objects are exactly these, the count marginalised. For a count
``k`` the ``k`` most probable tracks, with ``p(set)`` the probability that they are exactly the
members given that there are ``k``: ``prod_S m prod_{not S} (1 - m) / e_k``. That value is
kept as ``AnswerSet.p_raw``; the set's ``p`` is it through a calibration map (:func:`calibrated`,
fitted on a corpus of its own by ``experiments.plural_calib``).
Tracks that are fragments of one object (seen frames apart, answer boxes coinciding) are one
member, with ``m = 1 - prod (1 - m_fragment)``; so are a track and its carrier (what a member
holds is handed over with it).

A **definite partner** ("everything I put in *the brown box*") is one object that every member
shares: where several tracks fit its words (no stream names the colour), each is a hypothesis
``h`` with its prior (its fit's share, :func:`partner_hypotheses`) and its own memberships, and
``p(S) = sum_h prior_h w(|S|) P_h(exactly S) / sum_h prior_h Z_h`` (``Z_h`` the presupposition's
chance under ``h``, the normaliser above), so the balls of one box are never joined with
those of another. The partners of a move last seen before it began are dropped
(:func:`_seen_partners`: hidden for good, their last box is stale), and so is an object unseen
during a stop. Each member's box is its most probable carrier's
box at the answer frame (containment: a ball in the box answers with the box's box).
"""

from __future__ import annotations

import math
import re
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, replace

import numpy as np
from numpy.typing import NDArray

from .answer_set import AnswerSet, Member
from .containment import GONE, HolderBelief, carrier_distribution
from .geometry import box_centre, box_gap, box_iou, box_size, overlap_fraction
from .history import SeenBoxes, TrackView
from .identity import IdentityParams, _word_p
from .interaction import (
    Segment,
    SegmentParams,
    _partners_move,
    _reversals,
    role_distribution,
    verb_likelihood,
)
from .likelihoods import EventTimeCard
from .posterior import PosteriorParams, _contains_loglik, _words_match
from .query import ALL, Query, parse_count
from .verbs import VerbTable, default_table

__all__ = ["PluralParams", "Member", "AnswerSet", "membership", "answer_set", "calibrated",
           "count_weights", "time_lr", "definite_partner", "partner_hypotheses",
           "visited", "trips", "stops", "lean", "tilt_lr", "tilts"]


@dataclass(frozen=True, slots=True)
class PluralParams:
    """Priors of the membership model (probabilities, likelihoods; see the module docstring)."""

    event_prior: float = 0.5  # p(a segment of the tracks is one of the asked events)
    other_shape: float = 0.5  # likelihood of a segment's shape under another action (table 'mid')
    unknown: float = 0.5  # fit of a word to a track with no evidence for or against it
    partner_floor: float = 0.05  # least partner fit (the partner misread)
    single_weight: float = 0.05  # prior weight of one member for "all" (two or more: 1), assumed
    # the set p's calibration map sigmoid(calib_a logit(p) + calib_b) (calibrated): fitted by
    # python -m experiments.plural_calib --pairs 150 --seeds 2 --corpus-seed 1 (simulated
    # models; experiments/results/plural_calib.json); (1, 0) is the identity up to a clip
    calib_a: float = 0.3
    calib_b: float = 1.3
    same_object_frames: int = 2  # fragments of one object share at most this many seen frames
    beside_sizes: float = 0.4  # gap, in the mover's sizes, at which it stands beside another
    dwell_s: float = 1.0  # s: dwell beside an object that makes a stop there likely (1 - 1/e)
    on_top_share: float = 0.6  # share of a stacked object's end box lying on what it was put on
    rest_s: float = 0.5  # s: stillness that makes a rest of the mover (a stop, or back home)
    still_sizes: float = 0.25  # a rest's centres lie within this many mover sizes of their mean
    home_sizes: float = 0.3  # a rest this close (mover sizes) to an earlier one: the same place
    lean_min: float = 0.2  # box growth, over the mover's smaller side, that shows it tilted
    lean_one_sided: float = 0.4  # a tilt's near edge moves less than this share of its far one
    lean_cos: float = 0.5  # cosine of the angle off the tilt within which a receiver lies
    lean_miss: float = 0.05  # p(the stop's tilt points away | this object was poured into)
    tilt_seen: float = 0.7  # p(a pour's stop shows the source's tilt), assumed
    tilt_other: float = 0.05  # p(another action's stop shows a growth like a tilt), assumed
    same_place_iou: float = 0.7  # an appearance where the track was seen before: not an arrival

    def __post_init__(self) -> None:
        for name in ("event_prior", "other_shape", "unknown", "partner_floor", "single_weight",
                     "lean_miss", "tilt_seen", "tilt_other"):
            v = getattr(self, name)
            if not 0.0 < v < 1.0:
                raise ValueError(f"PluralParams.{name}: {v} is not in (0, 1)")


def time_lr(seg: Segment, answers: Sequence[tuple[float, EventTimeCard]], fps: float,
            n_frames: int, pad_s: float) -> float:
    """``recall * g(s) + (1 - recall)`` (module docstring); 1 without answers. ``g(s)``: the best
    answer's Gaussian density averaged over the segment's frames padded by ``pad_s``, over the
    uniform density ``1 / n_frames`` of an answer about another moment."""
    if not answers:
        return 1.0
    pad = int(round(pad_s * fps))
    frames = np.arange(max(seg.start - pad, 0), min(seg.end + pad, n_frames - 1) + 1,
                       dtype=np.float64)
    if len(frames) == 0:
        return 1.0
    best, recall = 0.0, 0.0
    for seconds, card in answers:
        sd = max(card.sigma_s * fps, 1e-6)
        dens = np.exp(-0.5 * ((frames - seconds * fps) / sd) ** 2) / (sd * math.sqrt(2 * math.pi))
        best = max(best, float(dens.mean()) * n_frames)
        recall = max(recall, 1.0 - card.outlier_p)
    return recall * best + (1.0 - recall)


def _fit(tv: TrackView, query: Query, pp: PluralParams, ip: IdentityParams) -> float:
    """``p(the track fits the request's words)``: class word and colours."""
    f = 1.0
    if query.object_class:
        w = _word_p(tv, query, ip)
        f *= pp.unknown if w is None else w
    for c in query.attributes:
        if c in ("left", "right", "top", "bottom", "dirty", "big", "small", "large"):
            continue
        f *= tv.colors.get(c, 0.0) if tv.colors else pp.unknown
    return f


def _ref_fit(tv: TrackView, ref: str, top: Mapping[str, float]) -> float:
    """How well track ``tv`` fits the partner words ``ref``, relative to the best-fitting track
    (``top[ref]``): the request presumes its partner is there, so words no track has evidence
    for ("the white bowl" where the detectors name no colours) cannot rule the partner out."""
    t = top.get(ref, 0.0)
    return _words_match(tv, ref) / t if t > 0 else 0.0


def _other_fit(seg: Segment, j: int, rel: Mapping[int, float], pp: PluralParams) -> float:
    """How well the other participant of ``seg`` (for track ``j`` in the asked role) fits the
    partner words, each track's fit ``rel`` (:func:`_ref_fit`, or the one partner of a
    hypothesis): the partners' fits weighted by their mass when ``j`` is the acted-on track,
    the acted-on track's fit when ``j`` is a partner."""
    if j == seg.track:
        v = sum(q * rel.get(k, 0.0) for k, q in seg.partners.items())
    else:
        v = rel.get(seg.track, 0.0)
    return max(min(v, 1.0), pp.partner_floor)


def _partner_fits(query: Query, tracks: Sequence[TrackView],
                  partner_of: Mapping[str, int] | None = None) -> dict[str, dict[int, float]]:
    """Partner words -> track id -> its fit (:func:`_ref_fit`); a ref that ``partner_of``
    names is that one track (fit 1), the others none."""
    refs = [r.ref for r in query.relations if r.kind == "partner" and isinstance(r.ref, str)]
    out: dict[str, dict[int, float]] = {}
    for ref in refs:
        if partner_of is not None and ref in partner_of:
            out[ref] = {partner_of[ref]: 1.0}
            continue
        top = {ref: max((_words_match(tv, ref) for tv in tracks), default=0.0)}
        out[ref] = {tv.id: _ref_fit(tv, ref, top) for tv in tracks}
    return out


def definite_partner(query: Query, ref: str) -> bool:
    """Whether the partner words ``ref`` name one object ("in *the brown box*": the request's
    "the", "this", "that" or "my" before them and a singular noun), so that every member shares
    it; "the balls", "a cup" (each ball under a cup of its own) name no one object."""
    words = ref.lower().split()
    if not words or parse_count("the " + ref) is not None or \
            any(w in ("something", "anything", "one", "ones") for w in words):
        return False
    pat = r"\b(the|this|that|my|your)\s+" + r"\s+".join(re.escape(w) for w in words) + r"\b"
    return re.search(pat, " ".join(query.instruction.lower().split())) is not None


def partner_hypotheses(query: Query, tracks: Sequence[TrackView], pp: PluralParams | None = None
                       ) -> list[tuple[float, dict[str, int]]]:
    """Which track each definite partner (:func:`definite_partner`) is, as hypotheses with
    their prior: the product over the refs of each track's fit to the words (``_words_match``)
    over the fits' sum, for the tracks fitting at least ``partner_floor`` of the best one (a
    worse fit is the floor's misreading anyway). ``[]`` when no partner is definite or only one
    track fits (nothing to tell apart)."""
    pp = pp or PluralParams()
    per_ref: list[tuple[str, list[tuple[int, float]]]] = []
    for r in query.relations:
        if r.kind != "partner" or not isinstance(r.ref, str) or not definite_partner(query, r.ref):
            continue
        fits = [(tv.id, _words_match(tv, r.ref)) for tv in tracks]
        top = max((f for _, f in fits), default=0.0)
        keep = [(k, f) for k, f in fits if top > 0 and f >= pp.partner_floor * top]
        if len(keep) >= 2:
            z = sum(f for _, f in keep)
            per_ref.append((r.ref, [(k, f / z) for k, f in keep]))
    if not per_ref:
        return []
    out: list[tuple[float, dict[str, int]]] = [(1.0, {})]
    for ref, opts in per_ref:
        out = [(w * q, {**fix, ref: k}) for w, fix in out for k, q in opts]
    return out


def membership(query: Query, tracks: Sequence[TrackView], segs: Sequence[Segment],
               holders: Mapping[int, HolderBelief],
               time_answers: Sequence[tuple[float, EventTimeCard]], fps: float, n_frames: int,
               params: PluralParams | None = None, posterior: PosteriorParams | None = None,
               table: VerbTable | None = None, segments: SegmentParams | None = None,
               partner_of: Mapping[str, int] | None = None) -> dict[int, float]:
    """``m_j`` for every track (module docstring): track id -> probability in [0, 1]; each
    move segment is read trip by trip (:func:`trips`, with the extraction's ``segments``
    thresholds for a trip's partners). ``partner_of``: partner words -> the one track they
    name under a hypothesis (:func:`partner_hypotheses`); other partner words are read by
    their fit relative to the best track (:func:`_ref_fit`)."""
    pp = params or PluralParams()
    post = posterior or PosteriorParams()
    ip = IdentityParams()
    by_id = {tv.id: tv for tv in tracks}
    fit = {tv.id: _fit(tv, query, pp, ip) for tv in tracks}
    for rel in query.relations:
        if rel.kind == "contains" and isinstance(rel.ref, str) and tracks:
            ll = _contains_loglik(rel.ref, tracks, holders, p=post, table=table)
            for tv, v in zip(tracks, ll, strict=True):
                fit[tv.id] *= min(1.0, math.exp(float(v)))
    if query.verb is None:
        return fit
    rel = _partner_fits(query, tracks, partner_of)
    prior = pp.event_prior / (1.0 - pp.event_prior)
    # (track, chance that it took part in the asked role, span) for every segment
    chances: dict[int, list[tuple[float, int, int]]] = {tv.id: [] for tv in tracks}
    th = (table or default_table()).thresholds
    pieces = (piece for s0 in segs if not _back_in_place(s0, by_id, pp)
              for piece in trips(_seen_partners(s0, by_id, fps, segments), by_id, fps, pp,
                                 segments))
    for s, round_trip in pieces:
        s = _on_top(s, by_id, pp) if query.verb == "stack" else s
        tilting = query.verb in _TILTING
        # (no sighting of the mover stood beside anything, a hand hiding it all the way: the
        # segment's own partners, read from its path, are what is left)
        beside = _receivers(s, by_id, fps, pp, tilting) or None if query.role == "target" \
            and s.partner_kind == "beside" and s.partners else None
        # the mover's own tilt at its stops, for the asked mover ("the cups I poured from")
        own = 1.0
        if tilting and beside is None and s.kind == "move":
            tilts = [t is not None for _, _, t in _stops(s, by_id, fps, pp)]
            own = tilt_lr(any(tilts), pp) if tilts else 1.0
        roles = _roles(s, query, beside, table)
        shaped = s
        if round_trip:  # a return, however short its path (trips)
            shaped = replace(shaped, path=max(s.path, 2.0 * th.returned_path_sizes * s.size),
                             displacement=min(s.displacement, 0.5 * th.returned_disp_of_path *
                                              max(s.path, 1.0)))
        if beside is not None and sum(1 for k, v in roles.items() if k != s.track and v > 0.5) \
                >= 2:
            # a mover that stopped beside two or more objects made that many trips there and
            # back (a bottle poured into two cups in one motion): its back and forth is not a rub
            shaped = replace(shaped, reversals=0)
        shape = prior * verb_likelihood(shaped, query.verb, table=table) / pp.other_shape
        whole = time_lr(s, time_answers, fps, n_frames, post.pad_s)
        for j, r in roles.items():
            if j not in chances or r <= 0:
                continue
            # a stop beside a receiver is its own pour: its time is the stop's, not the trip's
            tl = time_lr(replace(s, start=beside[j][1], end=beside[j][2]), time_answers, fps,
                         n_frames, post.pad_s) * beside[j][3] if beside and j in beside \
                else whole * own
            q = shape * tl / (1.0 + shape * tl) * r
            for fits in rel.values():
                q *= _other_fit(s, j, fits, pp)
            chances[j].append((min(q, 1.0), s.start, s.end))
    if query.verb in _TILTING:
        for j, q, a, e in _tilts_in_place(query, tracks, by_id, rel, time_answers,
                                          fps, n_frames, prior, pp, post):
            if j in chances:
                chances[j].append((q, a, e))
    for j, (q, at) in _held(query, holders, rel, pp).items():
        if j in chances:
            chances[j].append((q, at, at))
    return {k: fit[k] * _took_part(chances[k], int(round(post.same_track_event_s * fps)))
            for k in fit}


#: Verbs whose act tilts the mover towards the target at a stop (a source pours towards what
#: it fills): the stop's tilt is evidence of the event and of its receiver (:func:`stops`).
_TILTING = frozenset({"pour"})

#: Verbs whose event leaves one object inside or under another, and the role the held one plays.
_HOLDING = {"put_in": "object", "cover": "target"}


def tilts(tv: TrackView, fps: float, pp: PluralParams
          ) -> list[tuple[int, int, NDArray[np.float64], NDArray[np.float64]]]:
    """Every tilt of ``tv`` (:func:`lean`) wherever it stood, moved there or not (a source
    already beside its receiver pours without a trip): (first frame, last frame, its centre at
    rest, the unit direction). The sightings whose box grew by ``lean_min`` of its smaller
    resting side (its median size) are grouped where they lie within ``rest_s`` of each other;
    each group, padded by ``rest_s`` either side, is read by :func:`lean`."""
    fr = np.asarray(tv.seen_frames)
    if len(fr) < 3:
        return []
    bs = np.asarray(tv.seen_boxes)
    rest_wh = np.median(box_size(bs), axis=0)
    grown = fr[(box_size(bs) - rest_wh).max(axis=1) >= pp.lean_min * float(min(rest_wh))]
    if not len(grown):
        return []
    pad = int(round(pp.rest_s * fps))
    cuts = np.flatnonzero(np.diff(grown) > pad) + 1
    out = []
    for g in np.split(grown, cuts):
        a, e = int(g[0]) - pad, int(g[-1]) + pad
        t = lean(tv, a, e, rest_wh, pp)
        if t is not None:
            out.append((int(g[0]), int(g[-1]), t[0], t[1]))
    return out


def _tilts_in_place(query: Query, tracks: Sequence[TrackView], by_id: Mapping[int, TrackView],
                    rel: Mapping[str, Mapping[int, float]],
                    time_answers: Sequence[tuple[float, EventTimeCard]], fps: float,
                    n_frames: int, prior: float, pp: PluralParams, post: PosteriorParams
                    ) -> list[tuple[int, float, int, int]]:
    """A tilt (:func:`tilts`) towards an object beside the tilted one (within ``beside_sizes``
    of its size, within ``acos(lean_cos)`` of the tilt's direction) as a pour, its odds
    ``odds(event_prior) * tilt_seen / tilt_other * time_lr``: (track, chance, first, last
    frame) for the receiver (the target role) or the source (the object role), each
    participant's partner words read as in :func:`_other_fit`."""
    out: list[tuple[int, float, int, int]] = []
    for tv in tracks:
        for a, e, centre, direction in tilts(tv, fps, pp):
            b = tv.box_at(a)
            if b is None:
                continue
            size = max(float(np.sqrt(np.prod(box_size(np.asarray(b)[None])[0]))), 1.0)
            seg = Segment(track=tv.id, start=a, end=e, kind="move", displacement=0.0,
                          path=0.0, reversals=0, aspect_change=0.0, size=size)
            odds = prior * tilt_lr(True, pp) * time_lr(seg, time_answers, fps, n_frames,
                                                       post.pad_s)
            q0 = odds / (1.0 + odds)
            aimed, best_cos = None, pp.lean_cos
            for k, other in by_id.items():
                ob = other.box_at(a) if k != tv.id else None
                if ob is None or not other.seen_near(a, int(round(pp.rest_s * fps))) or \
                        box_gap(b, ob) > pp.beside_sizes * size:
                    continue
                d = box_centre(ob) - centre
                cos = float(d @ direction) / max(float(np.hypot(*d)), 1e-9)
                if cos >= best_cos:  # one tilt, one receiver: the one it points at most
                    aimed, best_cos = k, cos
            if aimed is None:
                continue
            j, o = (aimed, tv.id) if query.role == "target" else (tv.id, aimed)
            q = q0
            for fits in rel.values():
                q *= max(min(fits.get(o, 0.0), 1.0), pp.partner_floor)
            out.append((j, q, a, e))
    return out


def _held(query: Query, holders: Mapping[int, HolderBelief],
          rel: Mapping[str, Mapping[int, float]], pp: PluralParams
          ) -> dict[int, tuple[float, int]]:
    """Containment as evidence of a holding event (put in, covered): track -> (chance, frame it
    was last seen). The held object of "everything I put in the box" is inside a holder that
    fits the partner words at the end (``p(holder = k)`` summed over ``k``, weighted by the fit);
    the holder of "the boxes I put the balls in" holds something (``1 - prod_i (1 - p(holder of
    i = j))``). A track whose sightings stopped before the event left only this evidence."""
    held_role = _HOLDING.get(query.verb or "")
    if held_role is None:
        return {}

    def pf(k: int) -> float:
        f = 1.0
        for fits in rel.values():
            f *= max(min(fits.get(k, 0.0), 1.0), pp.partner_floor)
        return f

    out: dict[int, tuple[float, int]] = {}
    holding: dict[int, tuple[float, int]] = {}
    for j, hb in holders.items():
        for h in hb.hypotheses:
            if h.kind != "in" or not isinstance(h.holder, int) or h.holder == j:
                continue
            k = h.holder
            if query.role == held_role:
                q0, _ = out.get(j, (0.0, hb.since))
                out[j] = (q0 + h.p * pf(k), hb.since)
            else:
                q0, at = holding.get(k, (0.0, hb.since))
                holding[k] = (1.0 - (1.0 - q0) * (1.0 - h.p * pf(j)), min(at, hb.since))
    res = out if query.role == held_role else holding
    return {k: (min(q, 1.0), at) for k, (q, at) in res.items()}


def _seen_partners(seg: Segment, by_id: Mapping[int, TrackView], fps: float,
                   segments: SegmentParams | None = None) -> Segment:
    """``seg`` without the partners of a move that were last seen before it began (less the
    extraction's ``partner_window_s``): hidden for good by then (a medicine put in the cup
    earlier), their last box is where they were, not an object the mover met; the others'
    weights renormalised. A move left with no partner on top of it is beside none."""
    if seg.kind != "move" or not seg.partners:
        return seg
    win = int(round((segments or SegmentParams()).partner_window_s * fps))
    keep = {k: v for k, v in seg.partners.items()
            if k in by_id and by_id[k].n_seen and by_id[k].last_seen >= seg.start - win}
    if len(keep) == len(seg.partners):
        return seg
    z = sum(keep.values())
    if not keep or z <= 0:
        return replace(seg, partners={}, partner_kind="beside")
    return replace(seg, partners={k: v / z for k, v in keep.items()})


def _back_in_place(seg: Segment, by_id: Mapping[int, TrackView], pp: PluralParams) -> bool:
    """An ``appear`` segment of a track that was seen, before it, where it appears (IoU at least
    ``same_place_iou`` with its last sighting before the appearance's window): a hand hid it
    and it was seen again, nothing brought it there."""
    tv = by_id.get(seg.track)
    if seg.kind != "appear" or tv is None:
        return False
    before, at = tv.box_at(seg.start - 1), tv.box_at(seg.end)
    return before is not None and at is not None and box_iou(before, at) >= pp.same_place_iou


def _on_top(seg: Segment, by_id: Mapping[int, TrackView], pp: PluralParams) -> Segment:
    """``seg`` read as ending on top of the object under most of its end box, when at least
    ``on_top_share`` of that box lies on one other object (a sponge set on a notebook covers
    little of the notebook, so the segment's own test, the share of the partner covered, misses
    it); ``seg`` itself otherwise."""
    tv = by_id.get(seg.track)
    end = tv.box_at(seg.end) if tv is not None else None
    if end is None or seg.kind != "move" or seg.partner_kind in ("under", "covered"):
        return seg
    best, share = None, 0.0
    for k, other in by_id.items():
        ob = other.box_at(seg.end) if k != seg.track else None
        if ob is not None and overlap_fraction(end, ob) > share:
            best, share = k, overlap_fraction(end, ob)
    if best is None or share < pp.on_top_share:
        return seg
    return replace(seg, partners={best: 1.0}, partner_kind="under")


def _took_part(chances: Sequence[tuple[float, int, int]], gap: int) -> float:
    """``1 - prod_e (1 - max_{s in e} q_s)``: segments of one track whose spans overlap or lie
    within ``gap`` frames are one event (a carry and the appearance at its end), so they count
    once, with their best chance; distinct events count independently."""
    miss, group_q, group_end = 1.0, 0.0, -10**9
    for q, a, b in sorted(chances, key=lambda c: c[1]):
        if a - group_end > gap:
            miss *= 1.0 - group_q
            group_q, group_end = 0.0, b
        group_q, group_end = max(group_q, q), max(group_end, b)
    return 1.0 - miss * (1.0 - group_q)


def _receivers(seg: Segment, by_id: Mapping[int, TrackView], fps: float, pp: PluralParams,
               tilting: bool) -> dict[int, tuple[float, int, int, float]]:
    """Receivers beside the path of ``seg``, each with its own chance, the frames it was stood
    beside and a likelihood ratio for the event's odds: the mover's stops (:func:`stops`), or,
    when it never stopped away, everything it passed close by (:func:`visited`, ratio 1)."""
    at_stops = stops(seg, by_id, fps, pp, tilting)
    if at_stops is not None:
        return at_stops
    return {k: (*v, 1.0) for k, v in visited(seg, by_id, fps, pp).items()}


def _roles(seg: Segment, query: Query,
           beside: Mapping[int, tuple[float, int, int, float]] | None,
           table: VerbTable | None) -> dict[int, float]:
    """Which tracks play the asked role in ``seg``, each with its own chance (not a share: a
    bottle carried to two cups in one motion poured into both). For a receiver beside the path
    (``beside``, the target role) the chance is :func:`_receivers`'s; otherwise the role
    distribution's (:func:`~g2tr_belief.interaction.role_distribution`), except that a vanish
    under a verb whose row reads it reversed (cover: ``covered_reads_reversed``) has the
    vanished track as its target, as the row says."""
    t = table or default_table()
    row = None if query.verb is None else t.row(query.verb)
    if query.role == "target" and seg.kind == "vanish" and row is not None and \
            row.covered_reads_reversed:
        # the verb table's reading of a vanish for cover: the vanished track is the covered
        # target, the cup over it the object (role_distribution hands the target role to the
        # partners first, whenever the row names no partner kinds)
        return {seg.track: 1.0}
    roles = role_distribution(seg, query.verb, query.role, table=t)
    if beside is None:
        return roles
    out = {k: v[0] for k, v in beside.items()}
    out[seg.track] = roles.get(seg.track, 0.0)
    return out


def visited(seg: Segment, by_id: Mapping[int, TrackView], fps: float,
            pp: PluralParams) -> dict[int, tuple[float, int, int]]:
    """Track id -> (chance that the moving track of ``seg`` stopped beside it, the first and
    the last frame it was beside it): the chance is ``1 - exp(-n / (dwell_s fps))`` with ``n``
    the frames of the segment at which the mover, away from where it started by more than its
    size, was within ``beside_sizes`` of its size of the other's box."""
    tv = by_id.get(seg.track)
    if tv is None:
        return {}
    frames = [int(f) for f in np.asarray(tv.seen_frames) if seg.start <= f <= seg.end]
    b0 = tv.box_at(seg.start)
    if not frames or b0 is None:
        return {}
    c0 = np.array([(b0[0] + b0[2]) / 2, (b0[1] + b0[3]) / 2])
    size = max(seg.size, 1.0)
    n: dict[int, int] = {}
    span: dict[int, tuple[int, int]] = {}
    pad = int(round(pp.rest_s * fps))
    for f in frames:
        b = tv.box_at(f)
        if b is None or np.hypot(*(np.array([(b[0] + b[2]) / 2, (b[1] + b[3]) / 2]) - c0)) \
                <= size:
            continue
        for k, other in by_id.items():
            # (an object unseen for longer than rest_s is not where its last box was)
            ob = other.box_at(f) if k != seg.track and other.seen_near(f, pad) else None
            if ob is not None and box_gap(b, ob) <= pp.beside_sizes * size:
                n[k] = n.get(k, 0) + 1
                span[k] = (span.get(k, (f, f))[0], f)
    return {k: (1.0 - math.exp(-c / max(pp.dwell_s * fps, 1e-9)), *span[k])
            for k, c in n.items()}


def _rests(tv: TrackView, start: int, end: int, size: float, fps: float,
           pp: PluralParams) -> list[tuple[int, int, NDArray[np.float64]]]:
    """The mover's rests between ``start`` and ``end``: maximal runs of its sightings whose
    centres stay within ``still_sizes`` of their running mean for at least ``rest_s``, each as
    (first frame, last frame, mean centre), in time order."""
    t = np.asarray(tv.seen_frames)
    m = (t >= start) & (t <= end)
    t, c = t[m], box_centre(np.asarray(tv.seen_boxes)[m])
    out: list[tuple[int, int, NDArray[np.float64]]] = []
    r, need, i = pp.still_sizes * size, pp.rest_s * fps, 0
    while i < len(t):
        j, total = i + 1, c[i].copy()
        while j < len(t) and np.hypot(*(c[j] - total / (j - i))) <= r:
            total += c[j]
            j += 1
        if t[j - 1] - t[i] >= need:
            out.append((int(t[i]), int(t[j - 1]), total / (j - i)))
            i = j
        else:
            i += 1
    return out


def trips(seg: Segment, by_id: Mapping[int, TrackView], fps: float, pp: PluralParams,
          segments: SegmentParams | None = None) -> list[tuple[Segment, bool]]:
    """A move segment cut into its trips, each with whether it is a **round trip**: where the
    mover comes to rest again at a place it rested at before, with a rest elsewhere in between
    (a bottle carried to a cup, stopped there and brought back; then to the next cup), the way
    there and back is one round trip, and what came before the earlier rest another piece. One
    motion of the tracks holds several events when the rests between them are shorter than the
    segments' merge gap; each piece gets its own shape, time and partners. A round trip is a
    return whatever its path's length (its rests, not its length, tell it from a jitter).
    ``[(seg, False)]`` when nothing is cut (a rub in place never rests away)."""
    tv = by_id.get(seg.track)
    if tv is None or seg.kind != "move":
        return [(seg, False)]
    size = max(seg.size, 1.0)
    b0 = tv.box_at(seg.start)
    if b0 is None:
        return [(seg, False)]
    tol = pp.home_sizes * size
    cuts: list[tuple[int, int, bool]] = []
    start = seg.start
    anchors: list[tuple[int, NDArray[np.float64]]] = [(seg.start, box_centre(b0))]
    for first, last, c in _rests(tv, seg.start, seg.end, size, fps, pp):
        back = [i for i, (_, a) in enumerate(anchors[:-1]) if np.hypot(*(c - a)) <= tol]
        if not back:
            if np.hypot(*(c - anchors[-1][1])) <= tol:
                anchors[-1] = (last, anchors[-1][1])  # the same rest, broken by a jitter
            else:
                anchors.append((last, c))
            continue
        i = back[-1]
        if i > 0:
            cuts.append((start, anchors[i][0], False))
        cuts.append((anchors[i][0], first, True))
        start, anchors = last, [(last, c)]
    if not cuts:
        return [(seg, False)]
    cuts.append((start, seg.end, False))
    sp = segments or SegmentParams()
    seen = SeenBoxes(list(by_id.values())) if len(cuts) > 1 else None
    out = []
    for k, (a, e, round_trip) in enumerate(cuts):
        fr = np.asarray(tv.seen_frames)
        m = (fr >= a) & (fr <= e)
        bs = np.asarray(tv.seen_boxes)[m]
        if len(bs) < 2:
            continue
        cs = box_centre(bs)
        path = float(np.linalg.norm(np.diff(cs, axis=0), axis=1).sum())
        if path <= tol:
            continue  # a rest to the segment's end, no motion
        far = int(np.argmax(np.linalg.norm(cs - cs[0], axis=1)))
        ar = np.log(np.maximum(box_size(bs)[:, 0], 1e-6) / np.maximum(box_size(bs)[:, 1], 1e-6))
        last_piece = k == len(cuts) - 1
        if last_piece or seen is None:
            partners, kind = seg.partners, seg.partner_kind
        else:
            partners, kind = _partners_move(tv, seen, int(fr[m][far]), bs[far], bs[-1], e, fps,
                                            sp)
        out.append((replace(seg, start=a, end=e, displacement=float(np.hypot(*(cs[-1] - cs[0]))),
                            path=path, reversals=_reversals(cs, size, sp.reversal_sizes),
                            aspect_change=float(abs(ar[-1] - ar[0])), partners=partners,
                            partner_kind=kind), round_trip))
    return out or [(seg, False)]


def _stops(seg: Segment, by_id: Mapping[int, TrackView], fps: float, pp: PluralParams
           ) -> list[tuple[int, int, tuple[NDArray[np.float64], NDArray[np.float64]] | None]]:
    """The mover's rests away from where ``seg`` began, each as (first frame, last frame, its
    tilt there (:func:`lean`) or ``None``)."""
    tv = by_id.get(seg.track)
    b0 = tv.box_at(seg.start) if tv is not None else None
    if tv is None or b0 is None:
        return []
    size = max(seg.size, 1.0)
    home = box_centre(b0)
    rest_wh = np.median(box_size(np.asarray(tv.seen_boxes)), axis=0)
    return [(first, last, lean(tv, first, last, rest_wh, pp))
            for first, last, c in _rests(tv, seg.start, seg.end, size, fps, pp)
            if np.hypot(*(c - home)) > pp.home_sizes * size]


def tilt_lr(tilted: bool, pp: PluralParams) -> float:
    """The likelihood ratio of a stop's tilt, seen or not, for a pour against another action:
    ``tilt_seen / tilt_other``, or ``(1 - tilt_seen) / (1 - tilt_other)``."""
    return pp.tilt_seen / pp.tilt_other if tilted else (1.0 - pp.tilt_seen) / \
        (1.0 - pp.tilt_other)


def stops(seg: Segment, by_id: Mapping[int, TrackView], fps: float, pp: PluralParams,
          tilting: bool = True) -> dict[int, tuple[float, int, int, float]] | None:
    """Track id -> (chance that it was the receiver of the mover's stop, the first and the last
    frame it was stood beside, the likelihood ratio the stop's tilt adds to the odds that the
    stop was the asked event), from the mover's rests away from where the segment began (its
    stops); ``None`` when the mover never stopped away (then :func:`visited` reads the whole
    segment).

    At a stop, an object within ``beside_sizes`` of the mover's size was stood beside for ``n``
    frames: chance ``1 - exp(-n / (dwell_s fps))``. With ``tilting`` (a verb whose act tilts the
    mover towards the receiver: a source pours towards what it fills, its box growing on that
    side, :func:`lean`): an object within ``acos(lean_cos)`` of the tilt's direction is the
    receiver (chance 1) and the stop's odds take ``tilt_seen / tilt_other``; one off the tilt
    keeps the factor ``lean_miss``; at a stop with no tilt the odds take
    ``(1 - tilt_seen) / (1 - tilt_other)`` (:func:`tilt_lr`). The best stop of each object
    counts."""
    found = _stops(seg, by_id, fps, pp)
    tv = by_id.get(seg.track)
    if not found or tv is None:
        return None
    size = max(seg.size, 1.0)
    pad = int(round(pp.rest_s * fps))
    out: dict[int, tuple[float, int, int, float]] = {}
    for first, last, tilt in found:
        near: dict[int, tuple[int, tuple[int, int], float]] = {}  # k -> (n, span, cosine)
        for k, other in by_id.items():
            # an object not seen during the stop (hidden in a holder since) is not beside it:
            # its last box is where it was, its holder is what the mover stood at
            if k == seg.track or not other.seen_near((first + last) // 2,
                                                     (last - first + 1) // 2 + pad):
                continue
            n, span = 0, None
            for f in range(first, last + 1):
                b, ob = tv.box_at(f), other.box_at(f)
                if b is None or ob is None or box_gap(b, ob) > pp.beside_sizes * size:
                    continue
                n += 1
                span = (span[0] if span else f, f)
            if span is None:
                continue
            cos = -2.0
            if tilting and tilt is not None:
                ob = other.box_at(span[0])
                assert ob is not None
                d = box_centre(ob) - tilt[0]
                cos = float(d @ tilt[1]) / max(float(np.hypot(*d)), 1e-9)
            near[k] = (n, span, cos)
        # one tilt pours into one receiver: of the objects within the tilt's cone, the one it
        # points at most directly
        aimed = max((k for k, v in near.items() if v[2] >= pp.lean_cos),
                    key=lambda k: near[k][2], default=None)
        for k, (n, span, _) in near.items():
            q, lr = 1.0 - math.exp(-n / max(pp.dwell_s * fps, 1e-9)), 1.0
            if tilting and tilt is None:
                lr = tilt_lr(False, pp)
            elif tilting and k == aimed:
                q, lr = 1.0, tilt_lr(True, pp)
            elif tilting:
                q *= pp.lean_miss
            best = out.get(k)
            if best is None or q * lr / (1.0 + lr) > best[0] * best[3] / (1.0 + best[3]):
                out[k] = (q, *span, lr)
    return out


def lean(tv: TrackView, first: int, last: int, rest_wh: NDArray[np.float64],
         pp: PluralParams) -> tuple[NDArray[np.float64], NDArray[np.float64]] | None:
    """Where the mover tilted between ``first`` and ``last`` (a rest): ``(its centre at rest,
    the unit direction of the tilt)``, or ``None`` when its box never grew by ``lean_min`` of
    its smaller side over its resting size ``rest_wh`` (w, h px). A tilt grows the box along one
    axis (the other by at most ``lean_one_sided`` of that: an object lifted or falling is drawn
    larger both ways), its far edge moving out while the near one stays: the direction is the
    edge that moved most against the rest's sightings that grew by less than half as much, the
    opposite edge having moved by at most ``lean_one_sided`` of that."""
    fr = np.asarray(tv.seen_frames)
    m = (fr >= first) & (fr <= last)
    bs = np.asarray(tv.seen_boxes)[m]
    if len(bs) < 2:
        return None
    wh = box_size(bs) - rest_wh
    grow = wh.max(axis=1)
    peak = int(np.argmax(grow))
    if grow[peak] < pp.lean_min * float(min(rest_wh)) or \
            wh[peak].min() > pp.lean_one_sided * grow[peak]:
        return None  # no growth, or grown both ways: a lift or a fall (drawn larger)
    low = grow < grow[peak] / 2
    if not low.any():
        return None
    ref = bs[low]
    r = ref.mean(axis=0)
    b = bs[peak]
    moved = np.array([r[0] - b[0], r[1] - b[1], b[2] - r[2], b[3] - r[3]])
    side = int(np.argmax(moved))
    if abs(moved[(side + 2) % 4]) > pp.lean_one_sided * moved[side]:
        return None  # both sides moved out: not a tilt
    direction = np.array([(-1.0, 0.0), (0.0, -1.0), (1.0, 0.0), (0.0, 1.0)][side])
    return box_centre(r), direction


def _merge_fragments(m: Mapping[int, float], boxes: Mapping[int, tuple[float, ...] | None],
                     by_id: Mapping[int, TrackView], pp: PluralParams, same_iou: float,
                     held: frozenset[int] = frozenset(),
                     carriers: Mapping[int, int | str] | None = None
                     ) -> dict[int, tuple[float, list[int]]]:
    """Fragments of one object as one: tracks whose answer boxes coincide and whose seen frames
    (almost) never coincide. Two tracks both ``held`` (answered by a holder's box: two balls in
    one box answer with the same box) are fragments only when one's sightings end before the
    other's begin (up to ``same_object_frames``): two balls carried in turn into the box are
    seen apart but in spans that interleave. A track and its carrier (``carriers``: track ->
    the track whose box answers for it) are one answer whenever they were seen: what the
    carrier holds is handed over with it (the medicine in the cup, or a piece of a rubbed
    sponge's track that the containment reading put under the sponge). Representative id ->
    (merged membership, its tracks)."""
    carried = carriers or {}

    def carry(k: int, x: int) -> bool:
        return carried.get(k) == x or carried.get(x) == k

    order = sorted(m, key=lambda k: -m[k])
    groups: list[list[int]] = []

    def span(k: int) -> tuple[int, int]:
        fr = np.asarray(by_id[k].seen_frames)
        return (int(fr.min()), int(fr.max())) if len(fr) else (0, -1)

    def apart(k: int, x: int) -> bool:
        if k not in held or x not in held:
            return True
        (a0, a1), (b0, b1) = span(k), span(x)
        return min(a1, b1) - max(a0, b0) < pp.same_object_frames

    for k in order:
        for g in groups:
            b0, bk = boxes.get(g[0]), boxes.get(k)
            if b0 is None or bk is None or box_iou(b0, bk) < same_iou:
                continue
            seen_k = set(np.asarray(by_id[k].seen_frames).tolist())
            if all(carry(k, x) or len(seen_k & set(np.asarray(by_id[x].seen_frames).tolist()))
                   <= pp.same_object_frames and apart(k, x) for x in g):
                g.append(k)
                break
        else:
            groups.append([k])
    return {g[0]: (1.0 - math.prod(1.0 - m[k] for k in g), g) for g in groups}


def _count_distribution(ps: Sequence[float]) -> NDArray[np.float64]:
    """``e_n`` for ``n = 0 .. len(ps)``: the probability that exactly ``n`` of independent
    events with probabilities ``ps`` happen (a dynamic programme over the events)."""
    e = np.zeros(len(ps) + 1)
    e[0] = 1.0
    for i, p in enumerate(ps):
        e[1:i + 2] = e[1:i + 2] * (1.0 - p) + e[:i + 1] * p
        e[0] *= 1.0 - p
    return e


def _exactly_k(ps: Sequence[float], k: int) -> float:
    """``e_k``: the probability that exactly ``k`` of independent events with probabilities
    ``ps`` happen (:func:`_count_distribution`)."""
    return float(_count_distribution(ps)[k]) if 0 <= k <= len(ps) else 0.0


def count_weights(n: int, pp: PluralParams) -> NDArray[np.float64]:
    """The prior weight of ``0 .. n`` members for a request of every object that fits
    (``"all"``): none is ruled out (the request presumes one), one has ``single_weight`` (a
    plural presumes several: a person asking for one says "the cup"), two or more weigh 1."""
    w = np.ones(n + 1)
    w[0] = 0.0
    if n >= 1:
        w[1] = pp.single_weight
    return w


def calibrated(p: float, pp: PluralParams) -> float:
    """The set's ``p`` through its calibration map ``sigmoid(calib_a * logit(p) + calib_b)``,
    ``p`` clipped to ``[1e-3, 1 - 1e-3]`` first (the fit's clip): the membership model takes
    the events of one object as independent and its tracks' readings at their face value, so
    its ``p`` is a ranking more than a frequency; the map, fitted on a corpus of its own,
    makes it one."""
    q = min(max(p, 1e-3), 1.0 - 1e-3)
    z = pp.calib_a * math.log(q / (1.0 - q)) + pp.calib_b
    return 1.0 / (1.0 + math.exp(-z))


def answer_set(count: int | str, m: Mapping[int, float], tracks: Sequence[TrackView],
               holders: Mapping[int, HolderBelief], frame: int,
               parts: Mapping[int, int] | None = None, params: PluralParams | None = None,
               same_box_iou: float = 0.9,
               mixture: Sequence[tuple[float, Mapping[int, float]]] | None = None) -> AnswerSet:
    """The most probable set for ``count`` from the memberships ``m`` (module docstring).

    ``mixture``: memberships under hypotheses of which object a definite partner is
    (:func:`partner_hypotheses`), each with its prior, in place of ``m``: every member shares
    the hypothesis's partner ("everything I put in *the brown box*": the balls of one box,
    never of two). The set's probability is ``sum_h prior_h w(|S|) P_h(exactly S) / sum_h
    prior_h Z_h`` with ``Z_h = sum_n w(n) e_n`` under ``h`` (the chance that the request's
    presupposition, one member or several, holds under ``h``): a partner that took part in
    nothing the words ask for is unlikely to be the one meant. The candidates are each
    hypothesis's best set; a member's ``p`` and the membership are the hypotheses' average,
    weighted by ``prior_h Z_h``."""
    pp = params or PluralParams()
    hyps = [(1.0, m)] if mixture is None else [(float(q), mh) for q, mh in mixture]
    by_id = {tv.id: tv for tv in tracks}
    cache: dict[int, dict[int | str, float]] = {}
    boxes: dict[int, tuple[float, float, float, float] | None] = {}
    carriers: dict[int, int | str] = {}
    for k in {k for _, mh in hyps for k in mh}:
        cd = carrier_distribution(k, holders, cache)
        c = max(cd, key=lambda x: cd[x])
        if parts and isinstance(c, int) and c in parts:
            c = parts[c]  # a part of a larger object seen whole: the whole answers
        carriers[k] = c
        cb = by_id[c].box_at(frame) if isinstance(c, int) and c in by_id else None
        boxes[k] = None if cb is None else (float(cb[0]), float(cb[1]), float(cb[2]),
                                            float(cb[3]))
    held = frozenset(k for k, c in carriers.items() if c != k)
    read = []  # per hypothesis: (prior, groups, ranked, ps, count weights, Z, best n)
    for q, mh in hyps:
        merged = _merge_fragments(mh, boxes, by_id, pp, same_box_iou, held, carriers)
        ranked = sorted(merged, key=lambda k: -merged[k][0])
        ps = [min(max(merged[k][0], 0.0), 1.0) for k in ranked]
        e = _count_distribution(ps)
        # joint[n]: p(the n most probable are the members and no other), under independence
        joint = np.array([math.prod(ps[:n]) * math.prod(1.0 - x for x in ps[n:])
                          for n in range(len(ps) + 1)])
        if count == ALL:
            w = count_weights(len(ps), pp)
            n = int(np.argmax(w * joint)) if (w * joint).max() > 0 else min(1, len(ps))
        else:
            n = min(int(count), len(ps))
            w = np.zeros(len(ps) + 1)
            w[n] = 1.0
        read.append((q, merged, ranked, ps, w, float(w @ e), n, float(w[n] * joint[n])))
    z = sum(q * zh for q, _, _, _, _, zh, _, _ in read)

    def set_p(tracks_in: set[int], h: int) -> float:
        """``w(|S|) P_h(exactly S)``: the groups of hypothesis ``h`` holding a track of S."""
        _, merged, ranked, ps, w, _, _, _ = read[h]
        inside = [any(t in tracks_in for t in merged[k][1]) for k in ranked]
        v = math.prod(x if i else 1.0 - x for x, i in zip(ps, inside, strict=True))
        return float(w[sum(inside)]) * v

    best: tuple[float, int] | None = None
    for h, (_, merged, ranked, _, _, _, n, own) in enumerate(read):
        tracks_in = {t for k in ranked[:n] for t in merged[k][1]}
        num = sum(q * (own if g == h else set_p(tracks_in, g))
                  for g, (q, *_rest) in enumerate(read))
        if best is None or num > best[0]:
            best = (num, h)
    assert best is not None
    num, h = best
    post = [q * zh / z if z > 0 else q for q, _, _, _, _, zh, _, _ in read]
    _, merged, ranked, ps, _, _, n, _ = read[h]
    chosen = ranked[:n]

    def member_p(k: int) -> float:
        if len(read) == 1:
            return ps[ranked.index(k)]
        v = 0.0
        for wt, (_, mg, rk, pg, *_rest) in zip(post, read, strict=True):
            v += wt * max((pg[i] for i, g in enumerate(rk) if k in mg[g][1]), default=0.0)
        return v / max(sum(post), 1e-300)

    members = tuple(Member(id=f"t{k}", p=member_p(k), box=boxes[k],
                           carrier=None if carriers[k] == GONE else f"t{carriers[k]}")
                    for k in chosen)
    raw = float(min(num / z, 1.0)) if z > 0 else 0.0
    if len(read) == 1:
        membership = dict(m if mixture is None else hyps[0][1])
    else:
        tot = max(sum(post), 1e-300)
        membership = {k: sum(wt * mh.get(k, 0.0) for wt, (_, mh) in zip(post, hyps, strict=True))
                      / tot for k in carriers}
    return AnswerSet(count=count, members=members, p=calibrated(raw, pp), membership=membership,
                     p_raw=raw)
