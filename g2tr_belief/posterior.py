"""Answering a query: the joint posterior over (event, target) and the MAP box at the last frame.

With ``s`` a candidate event (a :class:`~g2tr_belief.interaction.Segment`, or *none of them*)
and ``j`` a track::

    log p(j, s) = identity(j) + log p(s) + log p(j | s)
    log p(s)    = log ordinal_prior(s) + log verb_lik(s) + log p(time answers | s) + relations(s)

One function per term: :func:`ordinal_term` (``log ordinal_prior``), :func:`verb_term`
(``log verb_lik``, from the verb table of :mod:`g2tr_belief.verbs`), :func:`time_term` (the
event-time likelihood averaged over the segment's padded frames) and :func:`relation_terms`
(:func:`near_term`, :func:`source_term`, :func:`replaced_term`, :func:`order_term`, with the
table's ``relations`` numbers); :func:`segment_log_prior_terms` lists them by name and
``_segment_log_prior`` sums them (verb, ordinal, time, relations, left to right). ``p(j | s)`` is
the role distribution (the acted-on track, or the receiver / container); ``identity(j)`` sums the
named identity contributions, plus ``holds 'ref'`` for a ``contains`` relation. The target's
carrier at the last frame (the containment graph) turns ``p(j)`` into mass over boxes; mass on
coinciding boxes is summed; the MAP box is the one with most mass and ``p`` is that mass.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field, replace

import numpy as np
from numpy.typing import NDArray
from scipy.special import logsumexp

from .answer_set import AnswerSet
from .containment import GONE, Holder, HolderBelief, carrier_distribution
from .event_time import interval_logmass, normalise
from .geometry import box_area, box_centre, box_gap, box_iou, iou_matrix, overlap_fraction
from .history import TrackView
from .identity import class_match
from .interaction import Segment, role_distribution, verb_likelihood
from .query import Query, _noun_phrase
from .tracking.association import logsumexp_rows
from .verbs import VerbTable, default_table

__all__ = ["Candidate", "EventPosterior", "Posterior", "PosteriorParams", "answer_query",
           "mix_posteriors", "segment_posterior", "event_posterior", "credible_interval",
           "FusionAccount", "event_fusion", "hidden_stretches",
           "segment_log_prior_terms", "verb_term", "ordinal_term", "time_term", "near_term",
           "source_term", "replaced_term", "order_term", "relation_terms", "UNSEEN"]

#: Candidate id of "none of the tracked objects" (it has no box).
UNSEEN = -1


@dataclass(frozen=True, slots=True)
class PosteriorParams:
    """Priors and thresholds of the joint posterior (probabilities unless a unit is given)."""

    pad_s: float = 1.0  # an event answer may fall this far outside the segment
    p_no_event: float = 0.02  # prior mass of "none of the segments is the event"
    ordinal_other: float = 0.05  # weight of a segment that is not the asked ordinal
    event_threshold: float = 0.45  # verb x role plausibility for a segment to count as an event
    same_box_iou: float = 0.9  # boxes this similar are one answer
    same_event_s: float = 0.5  # events starting this close together are one interaction
    p_unseen: float = 0.02  # prior that the wanted object is none of those ever tracked
    misspecification: float = 0.0  # mass kept for "the evidence models are wrong"
    same_track_event_s: float = 1.0  # s: events of one track this close are one (ordinals)
    near_pick_s: float = 2.0  # s: segments of a picked event's track this close share its weight
    words_class_floor: float = 0.02  # least class fit of a track to a relation's phrase
    words_unknown: float = 0.3  # fit of a class or colour word to a track with no such evidence
    words_colour_floor: float = 0.03  # least colour fit of a track to a relation's phrase
    credible: float = 0.9  # mass of the event time's credible interval
    same_event_overlap: float = 0.5  # share of the shorter span: two segments are one event
    none_window_s: float = 0.5  # s: how near the time answers' mode "no segment" puts the event
    hidden_gap_s: float = 1.5  # s: sightings this far apart: the object was hidden between
    # "the ball in the brown cup": the user's word for where it is. A holder hypothesis the
    # words do not fit keeps this share; a track the words fit that no hypothesis proposed
    # holds it with this prior (the geometry missed the hand-over); a visible object counts as
    # in a track that covers this share of its box.
    inside_eps: float = 0.01
    # "the can to the right of the banana" (left_of / right_of / beside another object, now):
    # the side is a logistic step of the centres' offset in reference sizes, scaled by this;
    # nearness decays with the edge gap over this many reference sizes; a track the words
    # fit no better than this gets the relation's floor.
    side_scale_sizes: float = 0.25
    beside_gap_sizes: float = 1.0
    spatial_floor: float = 0.02
    spatial_min_fit: float = 0.3  # the reference's best fit below this: no reference was seen
    inside_new_holder: float = 0.1
    inside_overlap: float = 0.5
    handover_s: float = 0.5  # s: one track's segment ends, another's begins: one event's fragments


@dataclass(frozen=True, slots=True)
class Candidate:
    """One answer: the object ``id`` (``"t<track>"``), its mass ``p``, its ``box`` at the answer
    frame (or ``None`` when it left the view) and the ``carrier`` whose box that is."""

    id: str
    p: float
    box: tuple[float, float, float, float] | None
    carrier: str | None

    def to_dict(self) -> dict[str, object]:
        return {"id": self.id, "p": self.p, "box": None if self.box is None else list(self.box),
                "carrier": self.carrier}


@dataclass(frozen=True, slots=True, eq=False)
class EventPosterior:
    """When the answer's event happened: ``p(event frame | the answer)``, with what it rests on.

    ``p(t | answer) = sum_s p(s | answer) U(t; s) + p(none | answer) p(t | time answers)``: a
    segment ``s`` (a candidate event of the tracks) holds its frames uniformly; "none of the
    segments" leaves the time to the time answers alone. The time answers weigh the segments
    (``time_term``: their likelihood averaged over the segment's span) but do not move the time
    within one: the tracks place a change to the frame, a localizer only to its sigma.

    Attributes
    ----------
    logp : (n_frames,) log-probability of the event frame given the answer.
    fps : frames a second.
    frame : the time of the most probable event: the median frame of the event (segments that
        overlap its leading one by ``same_event_overlap`` of the shorter span: track fragments
        of one object, the parts of one interaction) with the most mass; or the time answers'
        mode when "none of the segments" holds more mass within ``none_window_s`` of it.
    interval : frames ``(f0, f1)``, the shortest interval holding ``level`` of ``logp``'s mass.
    level : that mass (``PosteriorParams.credible``).
    segments : ``(segment, p(s | answer))``, most probable first (mass above 0 only).
    p_none : ``p(none of the segments | answer)``.
    event : the segments of the most probable event (empty when it is "none").
    event_p : that event's mass.
    """

    logp: NDArray[np.float64]
    fps: float
    frame: int
    interval: tuple[int, int]
    level: float
    segments: tuple[tuple[Segment, float], ...]
    p_none: float
    event: tuple[Segment, ...]
    event_p: float

    @property
    def seconds(self) -> float:
        """The time of the most probable event, s."""
        return self.frame / self.fps

    @property
    def interval_seconds(self) -> tuple[float, float]:
        """The credible interval, s."""
        return self.interval[0] / self.fps, self.interval[1] / self.fps


@dataclass(frozen=True, slots=True)
class FusionAccount:
    """Why the most probable event beat the one the time answers favour most, term by term.

    ``terms`` are ``(name, log p(winner) - log p(rival))`` for every named term of the segment
    posterior (the terms of ``log p(s)``, and ``identity``: the role distribution of the segment
    times the identity evidence of its tracks); they sum to ``margin``, the log-odds of the two
    segments (``inf`` when a term rules the rival out).
    ``rival`` is ``None`` when the time answers favour the winning event itself.
    """

    winner: Segment | None
    rival: Segment | None
    terms: tuple[tuple[str, float], ...]
    margin: float

    @property
    def agree(self) -> bool:
        """The time answers favour the event that won."""
        return self.rival is None


@dataclass(frozen=True, slots=True, eq=False)
class Posterior:
    """The answer to one query, with what it rests on."""

    query: Query
    frame: int
    fps: float
    candidates: tuple[Candidate, ...]
    target_p: Mapping[int, float]
    event_logp: NDArray[np.float64]  # (n_frames,) log p(event frame | the answer)
    segment_p: tuple[tuple[Segment, float], ...]
    contributions: Mapping[str, NDArray[np.float64]]
    track_ids: tuple[int, ...]
    holders: Mapping[int, HolderBelief] = field(default_factory=dict)
    #: for a query with several readings, each reading's probability and its own posterior
    readings: tuple[tuple[float, Posterior], ...] = ()
    event: EventPosterior | None = None  # the answer's event time (None: the query names none)
    # the named terms of log p(s | answer), one value per segment of segment_p
    segment_terms: tuple[tuple[str, NDArray[np.float64]], ...] = ()
    #: a plural request's answer set (:mod:`g2tr_belief.plural`); ``None`` for a singular one
    answer_set: AnswerSet | None = None
    #: each track's last interaction, ``(first, last)`` frame of the latest-ending segment it
    #: acts in (tracks with none are absent)
    last_interaction: Mapping[int, tuple[int, int]] = field(default_factory=dict)

    @property
    def box(self) -> tuple[float, float, float, float] | None:
        """The MAP box; for a plural request, its most probable member's."""
        if self.answer_set is not None and self.answer_set.members:
            return self.answer_set.members[0].box
        return self.candidates[0].box if self.candidates else None

    @property
    def p(self) -> float:
        """The MAP box's mass; for a plural request, its most probable member's membership."""
        if self.answer_set is not None and self.answer_set.members:
            return self.answer_set.members[0].p
        return self.candidates[0].p if self.candidates else 0.0

    @property
    def event_seconds(self) -> float | None:
        """The time of the answer's most probable event, s (:attr:`EventPosterior.frame`); for
        a posterior built without ``event``, the mode of ``event_logp``."""
        if self.query.verb is None:
            return None
        if self.event is not None:
            return self.event.seconds
        if not np.isfinite(self.event_logp).any():
            return None
        return float(np.argmax(self.event_logp)) / self.fps

    @property
    def event_interval(self) -> tuple[float, float] | None:
        """The credible interval of the answer's event time, s (90% of ``event_logp`` for a
        posterior built without ``event``)."""
        if self.query.verb is None:
            return None
        if self.event is not None:
            return self.event.interval_seconds
        if not np.isfinite(self.event_logp).any():
            return None
        a, b = credible_interval(self.event_logp, PosteriorParams().credible)
        return a / self.fps, b / self.fps

    def to_dict(self) -> dict[str, object]:
        """The ``g2tr ground --json`` object of CONTRACT.md §4 (with ``event_interval``)."""
        iv = self.event_interval
        d: dict[str, object] = {
            "frame": self.frame, "box": None if self.box is None else list(self.box),
            "p": self.p, "candidates": [c.to_dict() for c in self.candidates],
            "event_seconds": self.event_seconds,
            "event_interval": None if iv is None else list(iv)}
        if self.answer_set is not None:  # plural requests only: a singular one is unchanged
            d["answers"] = self.answer_set.to_dicts()
            d["answers_p"] = self.answer_set.p
        return d


def _words_match(tv: TrackView, words: str, p: PosteriorParams | None = None) -> float:
    """How well a track fits a phrase like "green cube": class and colour evidence, in [0, 1]."""
    p = p or PosteriorParams()
    cls, attrs = _noun_phrase(words)
    s = 1.0
    if cls is not None and tv.class_logp:
        s *= max(min(1.0, sum(tv.class_p(w) for w in class_match(cls))), p.words_class_floor)
    elif cls is not None:
        s *= p.words_unknown
    for a in attrs:
        s *= max(tv.colors.get(a, 0.0), p.words_colour_floor) if tv.colors else p.words_unknown
    return s


def inside_evidence(ref: str, tracks: Sequence[TrackView], holders: Mapping[int, HolderBelief],
                    frame: int, p: PosteriorParams | None = None
                    ) -> tuple[NDArray[np.float64], dict[int, HolderBelief]]:
    """What "the X in the ``ref``" says, for every track ``j``: ``log p(words | j)`` and the
    holder beliefs given the words.

    A hidden ``j``'s holder hypotheses are weighed by how well each holder fits ``ref``
    (``_words_match`` relative to the best fit, ``inside_eps`` for *gone* and *in place*);
    tracks that fit and that no hypothesis named join with prior ``inside_new_holder``. The
    likelihood is the hypotheses' total weight afterwards. A ``j`` seen at ``frame`` is in a
    track covering ``inside_overlap`` of its box there (likelihood its fit), else ``inside_eps``.
    """
    p = p or PosteriorParams()
    fit = {tv.id: _words_match(tv, ref, p) for tv in tracks}
    top = max(fit.values(), default=0.0)
    n = len(tracks)
    if top <= 0:
        return np.zeros(n), dict(holders)
    like = {k: v / top for k, v in fit.items()}
    ll = np.zeros(n)
    out = dict(holders)
    for i, tv in enumerate(tracks):
        hb = holders.get(tv.id)
        if hb is None:
            box = tv.box_at(frame)
            inside = 0.0
            if box is not None:
                for o in tracks:
                    ob = o.box_at(frame)
                    if o.id != tv.id and ob is not None and o.seen_near(frame, 0) and \
                            overlap_fraction(box, ob) >= p.inside_overlap:
                        inside = max(inside, like[o.id])
            ll[i] = math.log(max(inside, p.inside_eps))
            continue
        w: dict[tuple[int | str, str], float] = {}
        for h in hb.hypotheses:
            lk = like.get(h.holder, 0.0) if isinstance(h.holder, int) else 0.0
            w[(h.holder, h.kind)] = w.get((h.holder, h.kind), 0.0) + h.p * max(lk, p.inside_eps)
        named = {h.holder for h in hb.hypotheses}
        for k, lk in like.items():
            if k != tv.id and k not in named and lk > p.inside_eps:
                w[(k, "in")] = p.inside_new_holder * lk
        z = sum(w.values())
        ll[i] = math.log(z)
        out[tv.id] = replace(hb, hypotheses=tuple(sorted(
            (Holder(k, v / z, kind) for (k, kind), v in w.items()), key=lambda h: -h.p)),
            log_evidence={**hb.log_evidence, f"in '{ref}' (words)": 1.0})
    return ll, out


def spatial_loglik(kind: str, ref: str, tracks: Sequence[TrackView], frame: int,
                   p: PosteriorParams | None = None) -> NDArray[np.float64]:
    """``log p(j is kind of ref | j)`` at ``frame`` for every track ``j``: the other tracks
    that fit ``ref`` (``_words_match``, as weights), and for each the chance ``j`` lies on the
    asked side of it (``left_of`` / ``right_of``: a logistic step of the horizontal offset of
    the centres over ``side_scale_sizes`` reference sizes, times nearness) or next to it
    (``beside``: ``exp(-gap / (beside_gap_sizes * size))``); a side is times the share of
    ``j``'s box outside the reference's (a sponge in the bowl is on neither side of it); plus
    ``spatial_floor``. When no
    track fits ``ref`` by ``spatial_min_fit`` (the banana was never seen), every ``j`` gets 0."""
    p = p or PosteriorParams()
    n = len(tracks)
    boxes = [tv.box_at(frame) for tv in tracks]
    fit = np.array([_words_match(tv, ref, p) for tv in tracks])
    if not n or fit.max() < p.spatial_min_fit:
        return np.zeros(n)  # nothing seen fits the words: the relation says nothing
    out = np.full(n, p.spatial_floor)
    for j in range(n):
        bj = boxes[j]
        if bj is None:
            continue
        w = fit.copy()
        w[j] = 0.0
        w[[k for k in range(n) if boxes[k] is None]] = 0.0
        if w.sum() <= 0:
            continue
        w = w / w.sum()
        cj = box_centre(bj)
        lik = 0.0
        for k in np.flatnonzero(w > 0):
            bk = boxes[k]
            assert bk is not None
            size = math.sqrt(max(float(box_area(bk)), 1.0))
            near = math.exp(-box_gap(bj, bk) / (p.beside_gap_sizes * size))
            if kind == "beside":
                g = near
            else:
                dx = float(cj[0] - box_centre(bk)[0]) / (p.side_scale_sizes * size)
                dx = dx if kind == "right_of" else -dx
                # what lies in or on the reference (its box inside the reference's) is on
                # neither side of it: only the share of j's box outside the reference counts
                # (for "beside" / "nearest the notebook", what lies on it is the nearest)
                g = 1.0 / (1.0 + math.exp(-max(min(dx, 50.0), -50.0))) * (0.5 + 0.5 * near) \
                    * (1.0 - overlap_fraction(bj, bk))
            lik += w[k] * g
        out[j] = p.spatial_floor + (1 - p.spatial_floor) * lik
    return np.log(out)


def _contains_loglik(ref: str, tracks: Sequence[TrackView],
                     holders: Mapping[int, HolderBelief], eps: float | None = None,
                     p: PosteriorParams | None = None,
                     table: VerbTable | None = None) -> NDArray[np.float64]:
    """``log p(the thing called ref is carried by j)`` for every track ``j``: the objects that fit
    ``ref`` weighted by how well they fit, pushed through their carrier distributions, plus
    ``eps`` (the table's ``relations.contains.eps`` by default)."""
    e = (table or default_table()).relations.contains_eps if eps is None else eps
    ids = [tv.id for tv in tracks]
    fit = np.array([_words_match(tv, ref, p) for tv in tracks])
    if fit.sum() <= 0:
        return np.zeros(len(ids))
    fit = fit / fit.sum()
    mass = np.zeros(len(ids))
    index = {k: i for i, k in enumerate(ids)}
    cache: dict[int, dict[int | str, float]] = {}
    for i, tv in enumerate(tracks):
        if fit[i] <= 0:
            continue
        for c, q in carrier_distribution(tv.id, holders, cache).items():
            if isinstance(c, int) and c in index and c != tv.id:
                mass[index[c]] += fit[i] * q
    return np.log(e + mass)


# ---------------------------------------------------------------- the terms of log p(s)
def verb_term(segs: Sequence[Segment], verb: str | None,
              table: VerbTable | None = None) -> NDArray[np.float64]:
    """``log verb_lik(s)``: how well each segment's shape fits the verb (the verb table)."""
    return np.array([math.log(verb_likelihood(s, verb, table=table)) for s in segs])


def _distinct_events(segs: Sequence[Segment], is_event: NDArray[np.bool_],
                     window: float) -> list[int]:
    """The segments that are events, by start (stable), leaving out one that starts within
    ``window`` frames after the end of an event of the same track taken before it.

    Kept per track as the latest end of its events so far: an earlier event ending within the
    window exists exactly when the latest end does (a pass over the events, not over every
    pair)."""
    events: list[int] = []
    last_end: dict[int, int] = {}
    for i in np.argsort([s.start for s in segs], kind="stable"):
        if not is_event[i]:
            continue
        s = segs[i]
        e_end = last_end.get(s.track)
        if e_end is not None and s.start - e_end <= window:
            continue
        events.append(int(i))
        last_end[s.track] = s.end if e_end is None else max(e_end, s.end)
    return events


def ordinal_term(segs: Sequence[Segment], query: Query, id_logp: Mapping[int, float],
                 fps: float, p: PosteriorParams,
                 table: VerbTable | None = None) -> NDArray[np.float64] | None:
    """``log ordinal_prior(s)``: 0 for the segments of the asked interaction ("the second cup I
    moved"), ``log ordinal_other`` for the rest; ``None`` when the query asks no ordinal or no
    segment is plausibly an event.

    A segment is an event when its verb likelihood times the identity plausibility of its
    role's track reaches ``event_threshold`` of the best; one event per track within
    ``same_track_event_s`` (a carry, a set-down and an appearance are one); events starting
    within ``same_event_s`` of each other are one interaction (a hand puts two things down, or a
    detector sees one object as two). The ordinal counts interactions; the picked one's events,
    and segments of the same tracks starting within ``near_pick_s`` of them, get weight 1.
    """
    verb = query.verb
    if query.ordinal is None or not len(segs):
        return None
    idp = {k: math.exp(v) for k, v in id_logp.items()}
    top = max(idp.values()) if idp else 1.0
    plaus = np.array([verb_likelihood(s, verb, table=table) * sum(
        q * idp.get(k, 0.0) / top
        for k, q in role_distribution(s, verb, query.role, table=table).items())
        for s in segs])
    is_event = plaus >= p.event_threshold * plaus.max() if plaus.max() > 0 else plaus > 0
    events = _distinct_events(segs, is_event, p.same_track_event_s * fps)
    if not events:
        return None
    groups: list[list[int]] = []
    for e in events:
        if groups and segs[e].start - segs[groups[-1][0]].start <= p.same_event_s * fps:
            groups[-1].append(e)
        else:
            groups.append([e])
    k = query.ordinal
    pick = groups[k - 1] if 0 < k <= len(groups) else groups[-1] if k == -1 else None
    w = np.full(len(segs), math.log(p.ordinal_other))
    if pick is not None:
        for i, s in enumerate(segs):
            for e in pick:
                ps = segs[e]
                if i == e or (s.track == ps.track
                              and abs(s.start - ps.start) <= p.near_pick_s * fps):
                    w[i] = 0.0
    return w


def time_term(segs: Sequence[Segment], time_ll: NDArray[np.float64], fps: float,
              p: PosteriorParams) -> NDArray[np.float64]:
    """``log p(time answers | s)``: the event-time likelihood averaged over each segment's
    frames, padded by ``pad_s`` on both sides."""
    pad = int(round(p.pad_s * fps))
    return np.array([interval_logmass(time_ll, s.start - pad, s.end + pad) for s in segs])


def near_term(segs: Sequence[Segment], ref: str, tracks: Mapping[int, TrackView],
              p: PosteriorParams, table: VerbTable | None = None) -> NDArray[np.float64]:
    """Relation ``near ref``: log of the best ``fit(ref) * exp(-gap / scale)`` over the other
    tracks at the segment's end (``scale``: the object's size, at least ``min_scale_px``), at
    least the table's floor."""
    rel = (table or default_table()).relations
    rw: list[float] = []
    for s in segs:
        me = tracks[s.track].box_at(s.end)
        best = rel.near_floor
        for k, tv in tracks.items():
            if k == s.track or me is None:
                continue
            ob = tv.box_at(s.end)
            if ob is None:
                continue
            g = max(0.0, box_gap(me, ob))
            scale = max(math.sqrt(box_area(me)), rel.near_min_scale_px)
            best = max(best, _words_match(tv, ref, p) * math.exp(-g / scale))
        rw.append(math.log(best))
    return np.array(rw)


def source_term(segs: Sequence[Segment], ref: str, tracks: Mapping[int, TrackView],
                p: PosteriorParams, table: VerbTable | None = None) -> NDArray[np.float64]:
    """Relation ``source ref`` (poured from the bottle): log of how well the acted-on track
    fits ``ref``, at least the table's floor."""
    floor = (table or default_table()).relations.source_floor
    return np.array([math.log(max(_words_match(tracks[s.track], ref, p), floor)) for s in segs])


def replaced_term(segs: Sequence[Segment], ref: str, tracks: Mapping[int, TrackView],
                  p: PosteriorParams, table: VerbTable | None = None) -> NDArray[np.float64]:
    """Relation ``replaced ref``: log of the partner mass fitting ``ref`` on segments whose
    partner was replaced, at least the table's floor."""
    floor = (table or default_table()).relations.replaced_floor
    rw = []
    for s in segs:
        v = sum(q * _words_match(tracks[k], ref, p) for k, q in s.partners.items()) \
            if s.partner_kind == "replaced" else 0.0
        rw.append(math.log(max(v, floor)))
    return np.array(rw)


def order_term(segs: Sequence[Segment], kind: str, sub: Sequence[tuple[Segment, float]],
               fps: float, table: VerbTable | None = None) -> NDArray[np.float64]:
    """Relation ``after`` / ``before`` a sub-event: log of the sub-event's mass ending before
    the segment starts (after) or starting after it ends (before), with the table's slack, at
    least its floor."""
    rel = (table or default_table()).relations
    rw = []
    for s in segs:
        if kind == "after":
            m = sum(q for s2, q in sub if s2.end <= s.start + rel.after_slack_s * fps)
            rw.append(math.log(max(m, rel.after_floor)))
        else:
            m = sum(q for s2, q in sub if s2.start >= s.end - rel.before_slack_s * fps)
            rw.append(math.log(max(m, rel.before_floor)))
    return np.array(rw)


def relation_terms(segs: Sequence[Segment], query: Query, tracks: Mapping[int, TrackView],
                   fps: float, p: PosteriorParams,
                   sub: Sequence[tuple[Segment, float]] | None = None,
                   table: VerbTable | None = None) -> list[tuple[str, NDArray[np.float64]]]:
    """``relations(s)``: one named log term per relation of the query that bears on the event
    (``contains`` bears on the target, not the event: see :func:`answer_query`)."""
    out: list[tuple[str, NDArray[np.float64]]] = []
    for rel in query.relations:
        if rel.kind == "near" and isinstance(rel.ref, str):
            out.append((f"near '{rel.ref}'", near_term(segs, rel.ref, tracks, p, table)))
        elif rel.kind == "source" and isinstance(rel.ref, str):
            out.append((f"source '{rel.ref}'", source_term(segs, rel.ref, tracks, p, table)))
        elif rel.kind == "replaced" and isinstance(rel.ref, str):
            out.append((f"replaced '{rel.ref}'", replaced_term(segs, rel.ref, tracks, p, table)))
        elif rel.kind in ("after", "before") and sub is not None:
            out.append((rel.kind, order_term(segs, rel.kind, sub, fps, table)))
    return out


def segment_log_prior_terms(segs: Sequence[Segment], query: Query,
                            tracks: Mapping[int, TrackView], id_logp: Mapping[int, float],
                            time_ll: NDArray[np.float64] | None, fps: float, p: PosteriorParams,
                            sub: Sequence[tuple[Segment, float]] | None = None,
                            table: VerbTable | None = None
                            ) -> list[tuple[str, NDArray[np.float64]]]:
    """The named terms of ``log p(s)`` (module docstring), in the order they are summed."""
    terms = [("verb", verb_term(segs, query.verb, table))]
    w = ordinal_term(segs, query, id_logp, fps, p, table)
    if w is not None:
        terms.append(("ordinal", w))
    if time_ll is not None:
        terms.append(("time answers", time_term(segs, time_ll, fps, p)))
    return terms + relation_terms(segs, query, tracks, fps, p, sub, table)


def _segment_log_prior(segs: Sequence[Segment], query: Query, tracks: Mapping[int, TrackView],
                       id_logp: Mapping[int, float], time_ll: NDArray[np.float64] | None,
                       fps: float, p: PosteriorParams,
                       sub: Sequence[tuple[Segment, float]] | None = None,
                       table: VerbTable | None = None) -> NDArray[np.float64]:
    """``log p(s)`` (unnormalised) for each segment: the sum of
    :func:`segment_log_prior_terms`, left to right."""
    return _sum_terms(segment_log_prior_terms(segs, query, tracks, id_logp, time_ll, fps, p,
                                              sub, table))


def _sum_terms(terms: Sequence[tuple[str, NDArray[np.float64]]]) -> NDArray[np.float64]:
    """The terms summed left to right (the order fixes the floating-point result)."""
    lp = terms[0][1]
    for _, v in terms[1:]:
        lp = lp + v
    return lp


def segment_posterior(segs: Sequence[Segment], query: Query, tracks: Mapping[int, TrackView],
                      id_logp: Mapping[int, float], time_ll: NDArray[np.float64] | None,
                      fps: float, p: PosteriorParams,
                      sub: Sequence[tuple[Segment, float]] | None = None,
                      table: VerbTable | None = None) -> list[tuple[Segment, float]]:
    """``p(s | evidence)`` over segments of a (sub-)query, by its verb and role alone."""
    if not segs:
        return []
    lp = _segment_log_prior(segs, query, tracks, id_logp, time_ll, fps, p, sub, table)
    role_lp = np.array([_logsumexp_list([math.log(max(q, 1e-300)) + id_logp.get(k, -np.inf)
                                         for k, q in role_distribution(s, query.verb, query.role,
                                                                       table=table).items()]
                                        or [-np.inf]) for s in segs])
    post = normalise(lp + role_lp)
    return [(s, float(math.exp(v))) for s, v in zip(segs, post, strict=True) if np.isfinite(v)]


def _logsumexp_list(v: Sequence[float]) -> float:
    """``scipy.special.logsumexp(v)`` of a short list, the same number: one term is itself
    (scipy's steps give ``log1p(0) + log(1) + v[0]``), finite ones take
    :func:`~g2tr_belief.tracking.association.logsumexp_rows`, the rest scipy."""
    if len(v) == 1:
        return float(v[0])
    a = np.asarray(v, dtype=np.float64)
    if np.isfinite(a).all():
        return float(logsumexp_rows(a[None])[0, 0])
    return float(logsumexp(a))


def _unseen_loglik(contributions: Mapping[str, NDArray[np.float64]]) -> float:
    """Identity log-likelihood of "none of the tracked objects": it fits the user's class word as
    well as any track can (log 1 = 0), and gets the least support any track got from every
    other answer (those pointed at objects that were seen)."""
    unseen_ll = 0.0
    for name, v in contributions.items():
        if len(v):
            unseen_ll += 0.0 if name.startswith("class word") else float(np.min(v))
    return unseen_ll


def _sub_event(query: Query, segs: Sequence[Segment], ids: Sequence[int],
               by_id: Mapping[int, TrackView], fps: float, p: PosteriorParams,
               sub_time_ll: Mapping[int, NDArray[np.float64]] | None,
               table: VerbTable | None) -> list[tuple[Segment, float]] | None:
    """The segment posterior of the query's (last) ``after`` / ``before`` sub-query, if any."""
    sub = None
    for r, rel in enumerate(query.relations):
        if rel.kind in ("after", "before") and isinstance(rel.ref, Query):
            sub_ll = None if sub_time_ll is None else sub_time_ll.get(r)
            sub_id = {k: 0.0 for k in ids}
            sub = segment_posterior(segs, rel.ref, by_id, sub_id, sub_ll, fps, p, table=table)
    return sub


def _shown_terms(segs: Sequence[Segment], framed: Mapping[str, tuple[int, int, float]],
                 contributions: Mapping[str, NDArray[np.float64]], n: int,
                 n_frames: int, roles: NDArray[np.float64] | None = None
                 ) -> NDArray[np.float64]:
    """``(len(segs) + 1, n)``: the framed answers' log-likelihood per segment and track.

    The chooser answers about the event it was shown, and it means the object that plays the
    asked role there (``roles``: ``(len(segs), n)``, each segment's role distribution over the
    tracks). For segment ``s`` as the event and track ``j`` as the target:

    - ``s`` in the frames shown and no other segment filling more of them: the chooser was
      shown ``s`` and the answer takes its own term for ``j``;
    - ``s`` in the frames shown but another filling more: ``s`` was the one shown in the ratio
      of its overlap to the largest; otherwise one of the others was, in proportion to their
      overlaps, and the answer is about that one's object, the same whatever ``j`` is;
    - ``s`` outside the frames shown: the second part alone, over every segment shown.

    Where no segment lies in the frames shown (or ``roles`` is ``None``) "another event" is
    the answer's ``other`` value (a pick at random among the options). The last row (the
    event is none of the segments, any frame) mixes the own term and the "another event" part
    by the share of the video shown."""
    out = np.zeros((len(segs) + 1, n))
    starts = np.array([s.start for s in segs], dtype=np.int64)
    ends = np.array([s.end for s in segs], dtype=np.int64)
    for k, (lo, hi, other) in framed.items():
        term = np.asarray(contributions[k], dtype=np.float64)
        inside = (starts <= hi) & (ends >= lo)
        share = min(max((hi - lo + 1) / max(n_frames, 1), 0.0), 1.0)
        if roles is None or not inside.any():
            out[:-1] += np.where(inside[:, None], term[None, :], other)
            elsewhere = other
        else:
            ov = (np.minimum(ends, hi) - np.maximum(starts, lo) + 1)[inside].astype(float)
            r = roles[inside]
            mass = r.sum(axis=1)
            # each shown segment's object picked with the answer's own likelihood; a segment
            # with no track in the asked role leaves the pick at random
            about = np.where(mass > 0, (r @ np.exp(term)) / np.maximum(mass, 1e-300),
                             math.exp(other))
            total = float(ov @ about / ov.sum())
            elsewhere = math.log(total) if total > 0 else -math.inf
            rows = np.full((len(segs), n), elsewhere)
            # the event's own segment is the one shown when no other fills more of the frames
            # shown, else in the ratio of their overlaps; the rest goes to the others
            own = np.minimum(ov / ov.max(), 1.0)
            others = ov.sum() - ov
            rest = np.where(others > 0, (float(ov @ about) - ov * about)
                            / np.maximum(others, 1e-300), 0.0)
            with np.errstate(divide="ignore"):
                rows[inside] = np.log(own[:, None] * np.exp(term)[None, :]
                                      + ((1.0 - own) * np.maximum(rest, 0.0))[:, None])
            out[:-1] += rows
        out[-1] += np.logaddexp(math.log(share) + term if share > 0 else -np.inf,
                                math.log1p(-share) + elsewhere if share < 1 else -np.inf)
    return out


def _role_matrix(segs: Sequence[Segment], query: Query, ids: Sequence[int],
                 table: VerbTable | None) -> NDArray[np.float64]:
    """``(len(segs), len(ids))``: each segment's distribution of the track playing the asked
    role (:func:`~g2tr_belief.interaction.role_distribution`)."""
    index = {k: i for i, k in enumerate(ids)}
    roles = np.zeros((len(segs), len(ids)))
    for si, s in enumerate(segs):
        for k, q in role_distribution(s, query.verb, query.role, table=table).items():
            if k in index:
                roles[si, index[k]] += q
    return roles


def _last_segments(segs: Sequence[Segment], ids: Sequence[int]) -> NDArray[np.int64]:
    """Per track of ``ids``: the index of its last segment (the latest-ending one it acts in),
    -1 where it has none. A partner's part is left out: a partner is a guess from where the
    boxes ended (beside, on, inside), and a wrong one would make a still object look handled."""
    last = np.full(len(ids), -1, dtype=np.int64)
    end = np.full(len(ids), -1, dtype=np.int64)
    index = {k: i for i, k in enumerate(ids)}
    for si, s in enumerate(segs):
        i = index.get(s.track)
        if i is not None and s.end > end[i]:
            end[i], last[i] = s.end, si
    return last


def _tied_identity(segs: Sequence[Segment], query: Query, ids: Sequence[int],
                   contributions: Mapping[str, NDArray[np.float64]],
                   shown: Mapping[str, tuple[int, int, float]], tie: Mapping[str, float],
                   n_frames: int, table: VerbTable | None,
                   last: NDArray[np.int64]) -> NDArray[np.float64]:
    """The identity log-likelihood per track of a query with no verb, where the chooser's
    answers ``tie`` (name -> probability) are about the wanted object's last interaction.

    With that probability a choice is read as for a query whose event is track ``j``'s last
    segment (the latest-ending one it acts in; :func:`_shown_terms`), and
    as evidence on the track alone otherwise. A track with no segment keeps the answer's own
    term. The other contributions add as they are. ``last``: :func:`_last_segments`."""
    n = len(ids)
    roles = _role_matrix(segs, query, ids, table)
    out = sum((v for k, v in contributions.items() if k not in tie), np.zeros(n))
    have = last >= 0
    for k, pi in tie.items():
        term = np.asarray(contributions[k], dtype=np.float64)
        rows = _shown_terms(segs, {k: shown[k]}, contributions, n, n_frames, roles)
        own = term.copy()
        own[have] = rows[last[have], np.flatnonzero(have)]
        if pi >= 1.0:
            out = out + own
        else:
            out = out + np.logaddexp(math.log1p(-pi) + term, math.log(pi) + own)
    return out


def _event_joint(query: Query, segs: Sequence[Segment], seg_lp: NDArray[np.float64],
                 ids: Sequence[int], id_ll: NDArray[np.float64], unseen_ll: float,
                 none_lp: float, p: PosteriorParams, table: VerbTable | None,
                 per_seg: NDArray[np.float64] | None = None
                 ) -> tuple[NDArray[np.float64], float, NDArray[np.float64], float,
                            NDArray[np.float64]]:
    """The joint ``log p(j, s)`` normalised and marginalised: ``(log p(j) per track, log p(unseen),
    p(s) per segment, p(none of the segments), p(s, j))``, the last of shape
    ``(len(segs) + 1, len(ids) + 1)`` (last row: none of the segments; last column: unseen).

    ``log p(j, s) = log p(s) + log p(j | s) + identity(j) + log(1 - p_unseen)`` for a segment;
    "none of the segments" spreads ``none_lp`` evenly over the tracks, and the unseen object
    takes ``none_lp + unseen_ll + log p_unseen``."""
    n = len(ids)
    lp_seen, lp_unseen = math.log1p(-p.p_unseen), math.log(p.p_unseen)
    joint: list[tuple[int, int, float]] = []  # (segment index or -1, track index, log p)
    index = {k: i for i, k in enumerate(ids)}
    for si, s in enumerate(segs):
        for k, q in role_distribution(s, query.verb, query.role, table=table).items():
            if k in index and q > 0:
                extra = 0.0 if per_seg is None else float(per_seg[si, index[k]])
                joint.append((si, index[k], seg_lp[si] + math.log(q) + id_ll[index[k]]
                              + extra + lp_seen))
    for i in range(n):
        extra = 0.0 if per_seg is None else float(per_seg[-1, i])
        joint.append((-1, i, none_lp - math.log(n) + id_ll[i] + extra + lp_seen))
    joint.append((-1, n, none_lp + unseen_ll + lp_unseen))
    jl = np.array([x[2] for x in joint])
    if not np.isfinite(jl).any():
        # certain cards that contradict each other rule out everything: say nothing
        # rather than divide zero by zero
        jl = np.zeros(len(jl))
    z = logsumexp(jl)
    jl = jl - z
    # once more: terms of order 1e15 (a zero-width card's) leave jl - z off by their rounding
    jl = jl - logsumexp(jl)
    target_lp = np.full(n + 1, -np.inf)
    seg_mass = np.zeros(len(segs))
    none_mass = 0.0
    st = np.zeros((len(segs) + 1, n + 1))
    for (si, ti, _), v in zip(joint, jl, strict=True):
        target_lp[ti] = np.logaddexp(target_lp[ti], v)
        st[si, ti] += math.exp(v)  # si = -1: the last row
        if si >= 0:
            seg_mass[si] += math.exp(v)
        else:
            none_mass += math.exp(v)
    return target_lp[:-1], float(target_lp[-1]), seg_mass, none_mass, st


def credible_interval(logp: NDArray[np.float64], level: float) -> tuple[int, int]:
    """The shortest interval of frames ``(f0, f1)`` (inclusive) holding at least ``level`` of the
    mass of ``logp`` (the earliest such when several are as short); ``(0, n - 1)`` when ``logp``
    holds no mass."""
    n = len(logp)
    if n == 0 or not np.isfinite(logp).any():
        return 0, max(n - 1, 0)
    c = np.concatenate([[0.0], np.cumsum(np.exp(normalise(logp)))])
    need = level * c[-1] - 1e-12
    # for each start a, the first end b with c[b + 1] - c[a] >= need
    b = np.searchsorted(c, c[:-1] + need, side="left") - 1
    ok = b < n
    if not ok.any():
        return 0, n - 1
    a = np.flatnonzero(ok)
    width = b[a] - a
    i = int(a[np.argmin(width)])
    return i, int(max(b[i], i))


def _uniform(n_frames: int, s: Segment) -> tuple[int, int]:
    """The frames ``(a, b)`` a segment spans, clipped to the video."""
    a, b = max(int(s.start), 0), min(int(s.end), n_frames - 1)
    return a, max(a, b)


def hidden_stretches(tv: TrackView, gap: int) -> tuple[tuple[int, int], ...]:
    """Frames ``(a, b)`` (inclusive) strictly between two sightings of ``tv`` more than ``gap``
    frames apart: the object was inside or under something, or out of view."""
    f = np.asarray(tv.seen_frames, dtype=np.int64)
    if len(f) < 2:
        return ()
    i = np.flatnonzero(np.diff(f) > gap)
    return tuple((int(f[k]) + 1, int(f[k + 1]) - 1) for k in i)


def _segment_frames(n_frames: int, s: Segment,
                    hidden: Sequence[tuple[int, int]] = ()) -> tuple[int, NDArray[np.float64]]:
    """``(a, w)``: ``p(t | s)`` on frames ``a .. a + len(w) - 1``, uniform over the segment's
    span except, for a move, the stretches its track was hidden (a move is seen; a cup that
    went into a box and came out again moved twice, not while inside)."""
    a, b = _uniform(n_frames, s)
    w = np.ones(b - a + 1)
    if s.kind == "move":
        for h0, h1 in hidden:
            lo, hi = max(h0, a), min(h1, b)
            if lo <= hi:
                w[lo - a:hi - a + 1] = 0.0
        if w.sum() == 0:
            w[:] = 1.0
    return a, w / w.sum()


def _overlap_share(a: tuple[int, int], b: tuple[int, int]) -> float:
    """Frames two spans share, over the frames of the shorter one."""
    inter = min(a[1], b[1]) - max(a[0], b[0]) + 1
    return max(inter, 0) / min(a[1] - a[0] + 1, b[1] - b[0] + 1)


def _one_event(n_frames: int, a: Segment, b: Segment, overlap: float, handover: int) -> bool:
    """Two segments are one event when their spans share ``overlap`` of the shorter one (the
    parts of one interaction), or when they are on two tracks and one begins within
    ``handover`` frames of where the other ends (fragments of one object: a rubbed cloth lost by
    the tracker and found again as a new track)."""
    sa, sb = _uniform(n_frames, a), _uniform(n_frames, b)
    if _overlap_share(sa, sb) >= overlap:
        return True
    return a.track != b.track and (abs(sb[0] - sa[1]) <= handover
                                   or abs(sa[0] - sb[1]) <= handover)


def _event_groups(n_frames: int, segs: Sequence[Segment], order: Sequence[int], overlap: float,
                  handover: int) -> list[list[int]]:
    """The segments ``order`` in turn, each joining the first group whose leading segment it is
    one event with (:func:`_one_event`, read for every leader at once), else leading a new
    one."""
    k = len(order)
    if not k:
        return []
    span = [_uniform(n_frames, segs[i]) for i in order]
    u0 = np.array([a for a, _ in span], dtype=np.int64)
    u1 = np.array([b for _, b in span], dtype=np.int64)
    tr = np.array([segs[i].track for i in order], dtype=np.int64)
    lead = np.zeros(k, dtype=np.int64)  # position in ``order`` of each group's leader
    groups: list[list[int]] = []
    for j, i in enumerate(order):
        g = len(groups)
        if g:
            a0, a1, at = u0[lead[:g]], u1[lead[:g]], tr[lead[:g]]
            b0, b1 = u0[j], u1[j]
            inter = np.minimum(a1, b1) - np.maximum(a0, b0) + 1
            share = np.maximum(inter, 0) / np.minimum(a1 - a0 + 1, b1 - b0 + 1)
            one = (share >= overlap) | ((at != tr[j]) & ((np.abs(b0 - a1) <= handover)
                                                         | (np.abs(a0 - b1) <= handover)))
            hit = int(np.argmax(one))
            if one[hit]:
                groups[hit].append(i)
                continue
        lead[g] = j
        groups.append([i])
    return groups


def event_posterior(segs: Sequence[Segment], seg_mass: NDArray[np.float64], none_mass: float,
                    flat_time: NDArray[np.float64], fps: float, level: float = 0.9,
                    same_event_overlap: float = 0.5, none_window: int = 5,
                    handover: int = 5,
                    hidden: Mapping[int, Sequence[tuple[int, int]]] | None = None
                    ) -> EventPosterior:
    """The event time given the answer (see :class:`EventPosterior`).

    Parameters
    ----------
    segs : the candidate events.
    seg_mass : (len(segs),) ``p(s, answer)`` (any scale: normalised with ``none_mass``).
    none_mass : ``p(none of the segments, answer)``.
    flat_time : (n_frames,) the time answers' log-likelihood (zeros when there are none).
    fps : frames a second.
    level : mass of the credible interval.
    same_event_overlap : share of the shorter span two segments must overlap to be one event.
    none_window : frames either side of the time answers' mode that "none of the segments"
        counts as its event when it competes with the segments' events.
    hidden : track -> its :func:`hidden_stretches`, left out of its moves' frames.
    handover : frames between the end of one track's segment and the start of another's that
        make them fragments of one event.
    """
    n_frames = len(flat_time)
    z = float(np.sum(seg_mass)) + none_mass
    if z <= 0:
        seg_mass, none_mass, z = np.zeros(len(segs)), 1.0, 1.0
    m = np.asarray(seg_mass, dtype=np.float64) / z
    p_none = none_mass / z
    p_time = np.exp(normalise(flat_time))
    dens = p_none * p_time
    hidden = hidden or {}
    frames = [_segment_frames(n_frames, s, hidden.get(s.track, ())) for s in segs]
    for (a, fw), w in zip(frames, m, strict=True):
        if w > 0:
            dens[a:a + len(fw)] += w * fw
    with np.errstate(divide="ignore"):
        logp = normalise(np.log(dens))
    # events: each segment, most mass first, joins the first event whose leading segment it
    # is one event with (:func:`_one_event`), else leads a new one
    groups = _event_groups(n_frames, segs, sorted((i for i in range(len(segs)) if m[i] > 0),
                                                  key=lambda i: -m[i]),
                           same_event_overlap, handover)
    masses = [float(sum(m[i] for i in g)) for g in groups]
    best = int(np.argmax(masses)) if masses else -1
    # "none of the segments" holds the event near the time answers' mode with the mass of its
    # time distribution within none_window frames of it
    mode = int(np.argmax(flat_time)) if np.ptp(flat_time) > 0 else n_frames // 2
    near = p_time[max(mode - none_window, 0):mode + none_window + 1].sum()
    event: tuple[Segment, ...] = ()
    if best < 0 or masses[best] < p_none * near:
        frame, event_p = mode, float(p_none * near)
    else:
        d = np.zeros(n_frames)
        for i in groups[best]:
            a, fw = frames[i]
            d[a:a + len(fw)] += m[i] * fw
        cd = np.cumsum(d)
        frame = int(np.searchsorted(cd, 0.5 * cd[-1] - 1e-12))  # the first frame holding half
        event, event_p = tuple(segs[i] for i in groups[best]), masses[best]
    ranked = sorted(((s, float(w)) for s, w in zip(segs, m, strict=True) if w > 0),
                    key=lambda sw: -sw[1])
    return EventPosterior(logp=logp, fps=fps, frame=frame,
                          interval=credible_interval(logp, level), level=level,
                          segments=tuple(ranked), p_none=float(p_none), event=event,
                          event_p=float(event_p))


def event_fusion(post: Posterior) -> FusionAccount | None:
    """How the evidence on the answer's event weighed: the most probable event's first segment
    against the segment the time answers favour most (the largest ``time answers`` term), term by
    term (see :class:`FusionAccount`); ``None`` without an event, segments or time answers."""
    ev = post.event
    if post.readings:
        # a mixture's event is its likeliest reading's, whose segments the terms are aligned to
        post = max(post.readings, key=lambda wp: wp[0])[1]
    names = dict(post.segment_terms)
    if ev is None or not ev.event or "time answers" not in names:
        return None
    segs = [s for s, _ in post.segment_p]
    idx = {id(s): i for i, s in enumerate(segs)}
    w = idx[id(ev.event[0])]
    time = names["time answers"]
    r = int(np.argmax(time))
    in_event = {idx[id(s)] for s in ev.event}
    terms = tuple((k, float(v[w] - v[r])) for k, v in post.segment_terms)
    if r in in_event:
        return FusionAccount(winner=segs[w], rival=None, terms=terms, margin=0.0)
    return FusionAccount(winner=segs[w], rival=segs[r], terms=terms,
                         margin=float(sum(v for _, v in terms)))


def _candidates(target_p: Mapping[int, float], p_unseen_post: float, ids: Sequence[int],
                by_id: Mapping[int, TrackView], holders: Mapping[int, HolderBelief], frame: int,
                p: PosteriorParams, parts: Mapping[int, int] | None
                ) -> tuple[tuple[Candidate, ...], dict[int, float]]:
    """Target mass pushed to its carriers at the answer frame, summed over coinciding boxes,
    most mass first; and the mass each track (``UNSEEN`` for the unseen object) puts on the
    first candidate."""
    groups: list[dict[str, object]] = []
    carriers: dict[int, dict[int | str, float]] = {}
    for k in ids:
        pk = target_p.get(k, 0.0)
        if pk <= 0:
            continue
        for c, q in carrier_distribution(k, holders, carriers).items():
            mass = pk * q
            if mass <= 0:
                continue
            if parts and isinstance(c, int) and c in parts:
                c = parts[c]  # a part of a larger object seen whole: the whole answers
            if c == GONE:
                box = None
            else:
                cb = by_id[c].box_at(frame) if isinstance(c, int) else None
                box = None if cb is None else tuple(float(x) for x in cb)
            _add(groups, k, c, box, mass, p.same_box_iou)
    if ids and p_unseen_post > 0:
        _add(groups, UNSEEN, GONE, None, p_unseen_post, p.same_box_iou)
    groups.sort(key=lambda g: -float(g["p"]))  # type: ignore[arg-type]
    top: dict[int, float] = dict(groups[0]["by"]) if groups else {}  # type: ignore[call-overload]
    return tuple(Candidate(id="unseen" if g["top"] == UNSEEN else f"t{g['top']}",
                           p=min(float(g["p"]), 1.0),  # type: ignore[arg-type]
                           box=g["box"], carrier=None if g["carrier"] == GONE  # type: ignore[arg-type]
                           else f"t{g['carrier']}") for g in groups), top


def answer_query(query: Query, tracks: Sequence[TrackView], segs: Sequence[Segment],
                 contributions: Mapping[str, NDArray[np.float64]],
                 time_ll: NDArray[np.float64] | None, holders: Mapping[int, HolderBelief],
                 frame: int, n_frames: int, fps: float,
                 params: PosteriorParams | None = None,
                 sub_time_ll: Mapping[int, NDArray[np.float64]] | None = None,
                 parts: Mapping[int, int] | None = None,
                 table: VerbTable | None = None,
                 shown: Mapping[str, tuple[int, int, float]] | None = None,
                 tied: Mapping[str, float] | None = None) -> Posterior:
    """The posterior of ``query`` given everything the belief holds (see the module docstring).

    ``table`` is the verb table (:mod:`g2tr_belief.verbs`; the shipped one by default).
    ``shown`` names the contributions that are a chooser's answers about frames it was shown,
    with those frames ``(first, last)`` and the answer's log-likelihood had they shown another
    event (:func:`~g2tr_belief.identity.choice_windows`): for a query with a verb, such an
    answer is about the asked event only where the event lies in those frames, so it enters the
    joint per segment rather than as evidence on the track alone. ``tied`` names those of them
    that, for a query with no verb, are about the wanted object's last interaction with the
    given probability (:func:`~g2tr_belief.identity.choice_ties`; :func:`_tied_identity`)."""
    p = params or PosteriorParams()
    by_id = {tv.id: tv for tv in tracks}
    ids = [tv.id for tv in tracks]
    n = len(ids)
    last = _last_segments(segs, ids)  # each track's last interaction, by index
    contributions = dict(contributions)
    for rel in query.relations:
        if rel.kind == "contains" and isinstance(rel.ref, str) and n:
            contributions[f"holds '{rel.ref}'"] = _contains_loglik(rel.ref, tracks, holders,
                                                                   p=p, table=table)
        elif rel.kind in ("left_of", "right_of", "beside") and isinstance(rel.ref, str) and n:
            contributions[f"{rel.kind.replace('_', ' ')} '{rel.ref}'"] = spatial_loglik(
                rel.kind, rel.ref, tracks, frame, p)
        elif rel.kind == "in" and isinstance(rel.ref, str) and n:
            contributions[f"in '{rel.ref}'"], holders = inside_evidence(rel.ref, tracks,
                                                                        holders, frame, p)
    id_ll = np.zeros(n)
    for v in contributions.values():
        id_ll = id_ll + v
    id_logp = {k: float(v) for k, v in zip(ids, id_ll, strict=True)}
    unseen_ll = _unseen_loglik(contributions)
    flat_time = time_ll if time_ll is not None else np.zeros(n_frames)
    seg_post: list[tuple[Segment, float]] = []
    seg_terms: list[tuple[str, NDArray[np.float64]]] = []
    unseen_lp = -math.inf
    joint_st = None
    if n == 0:
        target_lp = np.zeros(0)
    elif query.verb is None:
        lp_seen, lp_unseen = math.log1p(-p.p_unseen), math.log(p.p_unseen)
        tie = {k: w for k, w in (tied or {}).items() if k in contributions and k in (shown or {})}
        nv_ll = _tied_identity(segs, query, ids, contributions, shown or {}, tie, n_frames,
                               table, last) if tie and segs else id_ll
        both = normalise(np.append(nv_ll + lp_seen - math.log(n), unseen_ll + lp_unseen))
        target_lp, unseen_lp = both[:-1], float(both[-1])
    else:
        sub = _sub_event(query, segs, ids, by_id, fps, p, sub_time_ll, table)
        seg_terms = segment_log_prior_terms(segs, query, by_id, id_logp, time_ll, fps, p, sub,
                                            table) if segs else []
        seg_lp = _sum_terms(seg_terms) if segs else np.zeros(0)
        # "none of the segments": the target is any track, the event any frame
        none_lp = math.log(p.p_no_event) + (float(logsumexp(flat_time) - math.log(n_frames)))
        framed = {k: w for k, w in (shown or {}).items() if k in contributions}
        per_seg, joint_id = None, id_ll
        if framed:
            per_seg = _shown_terms(segs, framed, contributions, n, n_frames,
                                   _role_matrix(segs, query, ids, table))
            # the identity terms less the framed ones (summed afresh: a certain card's -inf
            # terms cannot be subtracted)
            joint_id = sum((v for k, v in contributions.items() if k not in framed),
                           np.zeros(n))
        target_lp, unseen_lp, seg_mass, none_mass, joint_st = _event_joint(
            query, segs, seg_lp, ids, joint_id, unseen_ll, none_lp, p, table, per_seg)
        seg_post = [(s, float(m)) for s, m in zip(segs, seg_mass, strict=True)]
        if segs:
            seg_terms.append(("identity", _identity_term(segs, query, ids, id_ll, table)))
    target_p = {k: float(math.exp(v)) for k, v in zip(ids, target_lp, strict=True)}
    p_unseen_post = math.exp(unseen_lp) if n else 0.0
    lam = p.misspecification
    if lam > 0 and n:
        # the likelihood models are approximations: with probability `lam` they are wrong and
        # the answer is any of the objects, which keeps `p` honest about that (calibration)
        target_p = {k: (1 - lam) * v + lam / n for k, v in target_p.items()}
        p_unseen_post *= 1 - lam
    cands, top = _candidates(target_p, p_unseen_post, ids, by_id, holders, frame, p, parts)
    event = None
    if joint_st is not None:
        # p(s, answer) = sum_j p(s, j) p(answer box | j)
        share = np.array([top.get(k, 0.0) / target_p[k] if target_p.get(k, 0.0) > 0 else 0.0
                          for k in ids] + [top.get(UNSEEN, 0.0) / p_unseen_post
                                           if p_unseen_post > 0 else 0.0])
        mass = joint_st @ share
        gap = int(round(p.hidden_gap_s * fps))
        event = event_posterior(segs, mass[:-1], float(mass[-1]), flat_time, fps, p.credible,
                                p.same_event_overlap, int(round(p.none_window_s * fps)),
                                int(round(p.handover_s * fps)),
                                {tv.id: hidden_stretches(tv, gap) for tv in tracks})
        event_lp = event.logp
    elif n == 0:
        event_lp = normalise(flat_time.copy())
    else:
        event_lp = np.full(n_frames, -np.inf)
    return Posterior(query=query, frame=frame, fps=fps, candidates=cands, target_p=target_p,
                     event_logp=event_lp, segment_p=tuple(seg_post), contributions=contributions,
                     track_ids=tuple(ids), holders=holders, event=event,
                     segment_terms=tuple(seg_terms),
                     last_interaction={ids[i]: (segs[si].start, segs[si].end)
                                       for i, si in enumerate(last) if si >= 0})


def _identity_term(segs: Sequence[Segment], query: Query, ids: Sequence[int],
                   id_ll: NDArray[np.float64], table: VerbTable | None) -> NDArray[np.float64]:
    """``log sum_j p(j | s) exp(identity(j))`` per segment: how well the segment's role tracks
    fit the identity evidence (the part of ``log p(s)`` the joint adds through the target)."""
    index = {k: i for i, k in enumerate(ids)}
    out = []
    for s in segs:
        v = [math.log(q) + id_ll[index[k]] for k, q in
             role_distribution(s, query.verb, query.role, table=table).items()
             if k in index and q > 0]
        out.append(_logsumexp_list(v) if v else -math.inf)
    return np.array(out)


@dataclass(slots=True)
class _Answer:
    """Candidates of several readings that are one answer (coinciding boxes, or the same
    boxless object), with the mass each id brought."""

    box: tuple[float, float, float, float] | None
    p: float = 0.0
    by: dict[str, float] = field(default_factory=dict)
    carriers: dict[str, str | None] = field(default_factory=dict)

    def same(self, c: Candidate, same_iou: float) -> bool:
        if self.box is None or c.box is None:
            return self.box is None and c.box is None and c.id in self.by
        return float(iou_matrix(np.array(self.box)[None], np.array(c.box)[None])[0, 0]) >= \
            same_iou

    def add(self, c: Candidate, mass: float) -> None:
        self.p += mass
        self.by[c.id] = self.by.get(c.id, 0.0) + mass
        self.carriers.setdefault(c.id, c.carrier)

    def candidate(self) -> Candidate:
        top = max(self.by, key=lambda k: self.by[k])
        return Candidate(id=top, p=min(self.p, 1.0), box=self.box, carrier=self.carriers[top])


def mix_posteriors(query: Query, weighted: Sequence[tuple[float, Posterior]],
                   same_box_iou: float = 0.9) -> Posterior:
    """The posterior of an instruction with several readings: each reading's posterior weighed
    by the reading's probability (weights summing to 1).

    A candidate's mass is its mass under each reading, weighed and summed (candidates whose
    boxes coincide are one answer, as within a reading), so an object that is the answer under
    both of two readings keeps its ``p`` and one that answers only the likelier loses the other's
    share. The event-frame distribution is the mixture of the readings'; the named evidence
    (``contributions``) is the likeliest reading's, and so are the answer's most probable event
    and its time (``event``; its credible interval is the mixture's).
    """
    if not weighted:
        raise ValueError("mix_posteriors: no readings")
    tot = sum(w for w, _ in weighted)
    if not math.isclose(tot, 1.0, abs_tol=1e-6):
        raise ValueError(f"mix_posteriors: reading weights sum to {tot}, not 1")
    top = max(weighted, key=lambda wp: wp[0])[1]
    groups: list[_Answer] = []
    for w, post in weighted:
        for c in post.candidates:
            g = next((g for g in groups if g.same(c, same_box_iou)), None)
            if g is None:
                groups.append(g := _Answer(c.box))
            g.add(c, w * c.p)
    groups.sort(key=lambda g: -g.p)
    cands = tuple(g.candidate() for g in groups if g.p > 0)
    target_p: dict[int, float] = {}
    for w, post in weighted:
        for k, v in post.target_p.items():
            target_p[k] = target_p.get(k, 0.0) + w * v
    stack = np.array([math.log(w) + post.event_logp for w, post in weighted if w > 0])
    event_lp = logsumexp(stack, axis=0) if len(stack) else top.event_logp
    seg: list[tuple[Segment, float]] = []  # segments hold dicts: matched by equality
    for w, post in weighted:
        for sgm, m in post.segment_p:
            i = next((i for i, (s, _) in enumerate(seg) if s is sgm or s == sgm), None)
            if i is None:
                seg.append((sgm, w * m))
            else:
                seg[i] = (sgm, seg[i][1] + w * m)
    event_lp = np.asarray(event_lp, dtype=np.float64)
    event = None
    if top.event is not None:
        # the likeliest reading's event and time; the interval over the readings' mixture
        te = top.event
        event = EventPosterior(logp=event_lp, fps=te.fps, frame=te.frame,
                               interval=credible_interval(event_lp, te.level), level=te.level,
                               segments=te.segments, p_none=te.p_none, event=te.event,
                               event_p=te.event_p)
    return Posterior(query=query, frame=top.frame, fps=top.fps, candidates=cands,
                     target_p=target_p, event_logp=event_lp,
                     segment_p=tuple(seg), contributions=top.contributions,
                     track_ids=top.track_ids, holders=top.holders,
                     readings=tuple((w, post) for w, post in weighted), event=event,
                     last_interaction=top.last_interaction)


def _add(groups: list[dict[str, object]], k: int, c: int | str, box: tuple[float, ...] | None,
         mass: float, same_iou: float) -> None:
    for g in groups:
        gb = g["box"]
        same = (gb is None and box is None) or (
            gb is not None and box is not None and
            box_iou(gb, box) >= same_iou)  # type: ignore[arg-type]
        if same:
            g["p"] = float(g["p"]) + mass  # type: ignore[arg-type]
            by = g["by"]
            assert isinstance(by, dict)
            by[k] = by.get(k, 0.0) + mass
            g["top"] = max(by, key=lambda t: by[t])
            return
    groups.append({"box": box, "carrier": c, "p": mass, "by": {k: mass}, "top": k})
