"""The belief: observations in, a posterior over the wanted object and its box at the last frame out.

:class:`Belief` is a façade over four parts, each in its own module:

* :class:`~g2tr_belief.measurements.MeasurementBuilder` queues the framed records (any order)
  and builds each frame's measurements in frame order;
* :class:`~g2tr_belief.track_store.TrackStore` steps the multi-object tracker on them and cleans
  its tracks up into :class:`~g2tr_belief.history.TrackView` objects;
* :class:`~g2tr_belief.evidence.EvidenceStore` keeps the answers that are evidence (event times,
  classes, choices, phrase detections, occluders, hands);
* :func:`~g2tr_belief.posterior.answer_query` answers a query from the track views and the
  evidence. The posterior is a pure function of the tracker's histories and the evidence, so the
  order in which records arrive does not change it.

Checkpoints (:meth:`Belief.save` / :meth:`Belief.load`) are :class:`BeliefState` as JSON
(checkpoint.py), written atomically; a belief restored at frame ``t`` and fed the rest of the log
answers exactly as one never stopped.
"""

from __future__ import annotations

import os
from collections.abc import Iterable, Mapping, Sequence
from dataclasses import dataclass, field, replace
from typing import TYPE_CHECKING, Annotated, Any

import numpy as np
from numpy.typing import NDArray

from . import checkpoint
from .answer_set import AnswerSet
from .appearance import FrameReader
from .arrival import Arrival, arrivals, part_of
from .checkpoint import CheckpointError, record_codec
from .clarify import ClarifyAnswer, clarify_loglik
from .containment import HolderBelief, containment_graph, infer_holders
from .evidence import EvidenceState, EvidenceStore
from .explain import format_explanation
from .history import TrackView
from .identity import choice_ties, choice_windows, identity_loglik
from .interaction import Segment, extract_segments
from .likelihoods import Cards
from .lookalikes import resolve_holders
from .measurements import HAND_LABELS, MeasurementBuilder, MeasurementState
from .observations import Detections, Observation, ObservationLog, Track, VideoInfo
from .params import BeliefParams
from .plural import answer_set, membership, partner_hypotheses
from .posterior import Posterior, answer_query, mix_posteriors
from .query import Query, parse_instruction
from .track_store import TrackStore, TrackStoreState
from .tracking.tracker import MultiObjectTracker

if TYPE_CHECKING:  # torch only where the particle set runs (lookalikes.py)
    from .tracking.particles import ParticleParams

__all__ = ["Belief", "BeliefParams", "BeliefState", "CheckpointError", "HAND_LABELS"]

CHECKPOINT_FORMAT = "g2tr-belief-checkpoint/1"


@dataclass(frozen=True, slots=True)
class BeliefState:
    """Everything a :class:`Belief` needs to resume; the checkpoint's fields (one flat JSON
    object: the parts' fields sit beside the belief's own)."""

    video: Annotated[VideoInfo, record_codec(VideoInfo)]
    cards: Cards
    params: BeliefParams
    n_records: int  # records observed
    measurements: MeasurementState = field(metadata={"inline": True})
    tracks: TrackStoreState = field(metadata={"inline": True})
    evidence: EvidenceState = field(metadata={"inline": True})
    video_path: str | None = None


class Belief:
    """A factored belief over event time, object identity and containment for one video.

    Parameters
    ----------
    video : the video the observations are about.
    cards : noise cards of the models (defaults when omitted).
    params : tunables.
    video_path : the video file; with it, detections get appearance vectors from its pixels.

    Examples
    --------
    >>> b = Belief.from_log(read_log("observations.jsonl"))      # doctest: +SKIP
    >>> post = b.posterior("remove the cloth I wiped the table with")  # doctest: +SKIP
    >>> post.box, post.p                                           # doctest: +SKIP
    """

    def __init__(self, video: VideoInfo, cards: Cards | None = None,
                 params: BeliefParams | None = None,
                 video_path: str | os.PathLike[str] | None = None) -> None:
        self.video = video
        self.video_path = None if video_path is None else str(video_path)
        self.cards = cards or Cards()
        self.params = params or BeliefParams()
        reader = None if video_path is None else FrameReader(video_path)
        self._measurements = MeasurementBuilder(self.params.run_match_iou, reader)
        self._tracks = TrackStore(self.params)
        self._evidence = EvidenceStore()
        self._n_records = 0
        self._cache_key: tuple[Any, ...] | None = None  # the state _derived's values are of
        self._cache: dict[Any, Any] = {}

    @property
    def tracker(self) -> MultiObjectTracker:
        """The multi-object tracker (read it; the belief steps it)."""
        return self._tracks.tracker

    @property
    def cursor(self) -> int:
        """The last frame stepped (-1 before the first)."""
        return self._measurements.cursor

    # ------------------------------------------------------------------ input
    @classmethod
    def from_log(cls, log: ObservationLog, cards: Cards | None = None,
                 params: BeliefParams | None = None,
                 video_path: str | os.PathLike[str] | None = None) -> Belief:
        """A belief fed the whole log; with ``video_path`` detections get appearance vectors."""
        b = cls(log.video, cards, params, video_path)
        b.feed(log.records)
        return b

    def feed(self, records: Iterable[Observation]) -> None:
        """Take records in any order; framed ones wait until their frame is stepped."""
        for r in records:
            self.observe(r)

    def observe(self, rec: Observation) -> None:
        """Take one record: evidence is kept, detections and tracker runs wait for their frame.

        Raises
        ------
        ValueError
            A box for a frame the belief has already stepped.
        TypeError
            Not an observation record.
        """
        self._n_records += 1
        kept = self._evidence.add(rec)
        if isinstance(rec, (Detections, Track)):
            self._measurements.add(rec)
        elif not kept:
            raise TypeError(f"not an observation record: {type(rec).__name__}")

    def observe_detections(self, frame: int, detections: Any, *, source: str | None = None,
                           **kw: Any) -> Detections:
        """Take one frame of another library's detections, for streaming.

        ``detections`` is a supervision ``Detections`` (a tracker's ``tracker_id`` included), an
        Ultralytics ``Results`` (or the list of one that ``model(img)`` returns) or a
        ``detections`` record; :func:`g2tr_belief.adapters.as_detections` turns it into the
        record, with ``source`` (the model's name, which picks its noise card; default the
        library's name) and the keywords of :func:`~g2tr_belief.adapters.from_supervision` /
        :func:`~g2tr_belief.adapters.from_ultralytics` (``class_names``, ``boxes_from``, ...).
        Returns the record taken; a belief fed the same records from a log answers the same.

        Raises
        ------
        g2tr_belief.adapters.AdapterError
            Detections of an unknown kind, or with bad boxes or fields.
        ValueError
            A frame the belief has already stepped.
        """
        from .adapters import as_detections

        rec = as_detections(detections, frame, source=source, **kw)
        self.observe(rec)
        return rec

    def advance(self, to_frame: int | None = None) -> None:
        """Step the tracker through every pending frame up to ``to_frame`` (default: all)."""
        last = self.video.current_frame if to_frame is None else int(to_frame)
        for m in self._measurements.due(last, self._tracks.saw_dense):
            self._evidence.add_hands(m.frame, m.hands, m.hand_detector)
            if m.steps:
                self._tracks.step(m)

    # ------------------------------------------------------------------ views
    def track_views(self) -> list[TrackView]:
        """What the tracker knows about every confirmed object (hands and clutter excluded)."""
        return self._tracks.views(self.video.fps)

    def holders(self, tracks: Sequence[TrackView] | None = None,
                end_frame: int | None = None) -> dict[int, HolderBelief]:
        """Holder beliefs at ``end_frame`` (default the last frame) for every track not seen
        there (the particle set's where the factored ones are ambiguous)."""
        tv = self.track_views() if tracks is None else tracks
        end = self.video.current_frame if end_frame is None else int(end_frame)
        return self._resolved(tv, self._factored_holders(tv, end), end)

    def _factored_holders(self, tracks: Sequence[TrackView],
                          end: int) -> dict[int, HolderBelief]:
        """The factored belief's holders at ``end`` (:func:`~.containment.infer_holders`)."""
        cp = replace(self.params.containment, p_detect=self.cards.detector.p_detect,
                     occluder_accuracy=self.cards.occluder.accuracy,
                     p_run_lost=self.cards.tracker.p_lost)
        dense = np.asarray(self._tracks.dense_frames, dtype=np.int64)
        return infer_holders(tracks, dense, self.video.fps, cp,
                             occluders=self._evidence.occluders(),
                             hand_boxes=self._evidence.hand_boxes(),
                             end_frame=end, image_size=self.video.size,
                             run_losses=[(r.last_seen, r.lost, r.box)
                                         for r in self._measurements.run_losses()])

    def _resolved(self, tracks: Sequence[TrackView], factored: Mapping[int, HolderBelief],
                  end: int, only: Iterable[int] | None = None) -> dict[int, HolderBelief]:
        """``factored`` with the ambiguous holders of the tracks ``only`` (default all) decided
        by the particle set (:func:`~.lookalikes.resolve_holders`)."""
        keep = set(factored) if only is None else set(only) & set(factored)
        dense = np.asarray(self._tracks.dense_frames, dtype=np.int64)
        out = dict(factored)
        out.update(resolve_holders(tracks, {h: factored[h] for h in keep},
                                   self._tracks.frame_boxes, dense, end,
                                   particle_params=self._particle_params(),
                                   params=self.params.lookalikes))
        return out

    def _particle_params(self) -> ParticleParams | None:
        """The particle set's model from the cards: the tracker's switch and loss rates, the
        detector's detection and clutter rates over the image (``None`` when it is off)."""
        if not self.params.lookalikes.enabled:
            return None
        from .tracking.particles import ParticleParams, clutter_density

        det, trk = self.cards.detector, self.cards.tracker
        w, h = self.video.size
        size = (float(w), float(h)) if w > 0 and h > 0 else (640.0, 480.0)  # unknown: VGA
        # a card that calls the detector blind (0) or perfect (1) would make a miss or a
        # detection impossible for the particles' weights: kept just inside (0, 1)
        p_detect = min(max(det.p_detect, 1e-6), 1.0 - 1e-6)
        return ParticleParams(p_switch=trk.p_switch, p_lost=trk.p_lost, p_detect=p_detect,
                              clutter_density=clutter_density(max(det.clutter_per_frame, 1e-6),
                                                              size))

    def containment_graph(self) -> Any:
        return containment_graph(self.holders())

    def segments(self, tracks: Sequence[TrackView] | None = None,
                 arrived: Mapping[int, Arrival] | None = None) -> list[Segment]:
        """The interaction segments of the tracks (hand contacts, moves, rubs)."""
        tv = self.track_views() if tracks is None else tracks
        return extract_segments(tv, self.video.n_frames, self.video.fps, self.params.segments,
                                hands=self._hand_map(),
                                arrivals=self.arrivals(tv) if arrived is None else arrived,
                                presence_known=self._tracks.saw_dense)

    def arrivals(self, tracks: Sequence[TrackView] | None = None) -> dict[int, Arrival]:
        """Since when each object seen at the end has stood at its final place."""
        tv = self.track_views() if tracks is None else tracks
        return arrivals(tv, self._tracks.frame_boxes, self._tracks.stepped_frames, self.video.fps,
                        hands=self._hand_map(), params=self.params.arrival)

    def _hand_map(self) -> dict[int, NDArray[np.float64]] | None:
        return self._evidence.hand_map(self._tracks.dense_frames)

    # ------------------------------------------------------------------ queries
    def posterior(self, query: Query | str,
                  clarified: Sequence[ClarifyAnswer] = (), *, frame: int | None = None,
                  smooth: bool | None = None) -> Posterior:
        """The answer to ``query`` (a parsed :class:`Query`, or an instruction to parse).

        Parameters
        ----------
        clarified : the person's answers to clarifying questions (:mod:`.clarify`), taken as
            identity evidence.
        frame : the frame the answer is for (where was it at ``frame``); default the current
            (last) frame. Identity uses the whole video's evidence; holders are those at
            ``frame``.
        smooth : for a past ``frame``, give each answer's box from its carrier's track smoothed
            with the detections before *and after* ``frame`` (:func:`~g2tr_belief.smoothing.
            smooth_track`, robust to wrong detections). Default: when the whole video has been
            stepped.

        An instruction with several readings (``query.alternatives``, or the ``alternatives``
        of a ``parse`` record of the same instruction) is answered under each, and the answers
        are weighed by the readings' probabilities (:func:`~g2tr_belief.posterior.mix_posteriors`):
        an object that is the answer under both of two readings keeps its ``p``; one that answers
        only the likelier gets a lower one."""
        q = parse_instruction(query) if isinstance(query, str) else query
        self.advance()
        v = self.video
        t = v.current_frame if frame is None else int(frame)
        if not 0 <= t <= v.current_frame:
            raise ValueError(f"posterior: field 'frame': {t} outside 0..{v.current_frame}")
        tracks, arr, segs, holders, parts = self._derived(t)
        readings = self._evidence.readings_for(q)

        def answer(hs: Mapping[int, HolderBelief]) -> Posterior:
            if len(readings) == 1:
                return self._answer(readings[0].query if q.alternatives else q, tracks, segs,
                                    hs, parts, clarified, t)
            return mix_posteriors(q, [(r.p, self._answer(r.query, tracks, segs, hs, parts,
                                                         clarified, t))
                                      for r in readings], self.params.posterior.same_box_iou)

        post = answer(holders)
        resolved = self._with_particles(q, post, tracks, holders, t)
        if resolved is not None:
            holders = resolved
            post = answer(holders)
        if q.count is not None:
            post = replace(post, answer_set=self._answer_set(q, readings, tracks, segs, holders,
                                                             parts, t))
        whole = self.cursor >= v.current_frame
        if frame is None or not (whole if smooth is None else smooth):
            return post
        return self._smoothed_boxes(post, tracks, t)

    def _with_particles(self, q: Query, post: Posterior, tracks: Sequence[TrackView],
                        factored: Mapping[int, HolderBelief],
                        t: int) -> dict[int, HolderBelief] | None:
        """The holders at ``t`` with the particle set's where it decides a hidden track this
        query needs, ``None`` where it decides none (the factored answer stands).

        A query needs the holders of the hidden tracks it may be answered with (target
        ``p`` >= 0.01 under the factored holders) and, when it names a relation ("the cup with
        the ball under it") or asks for a set, of every hidden track. Each track's particle
        holders are computed once per state of the belief and frame."""
        if not self.params.lookalikes.enabled or not factored:
            return None
        if q.relations or q.count is not None:
            need = set(factored)
        else:
            need = {h for h in factored if post.target_p.get(h, 0.0) >= 0.01}
        todo = [h for h in need if ("particles", t, h) not in self._cache]
        if todo:
            res = self._resolved(tracks, factored, t, only=todo)
            for h in todo:
                self._cache["particles", t, h] = res[h]
        changed = {h: self._cache["particles", t, h] for h in need
                   if self._cache["particles", t, h] is not factored[h]}
        if not changed:
            return None
        return {**factored, **changed}

    def _derived(self, t: int) -> tuple[list[TrackView], dict[int, Arrival], list[Segment],
                                        dict[int, HolderBelief], dict[int, int]]:
        """The track views, arrivals, segments, holders at ``t`` and parts a query reads,
        computed once per state of the belief (the records taken, the frames stepped, the
        tracker's rows and history, the cards and tunables) and frame: a second query of an
        unchanged belief reads them again instead of recomputing the same values."""
        tr = self._tracks.tracker
        key = (self._n_records, self.cursor, tr.frame, len(tr), tr.history_rows, self.cards,
               self.params, self.video)
        old = self._cache_key
        if old is None or old[:5] != key[:5] or any(a is not b for a, b in zip(old[5:], key[5:],
                                                                               strict=True)):
            self._cache_key, self._cache = key, {}
        if "tracks" not in self._cache:
            tracks = self.track_views()
            arr = self.arrivals(tracks)
            self._cache["tracks"] = (tracks, arr, self.segments(tracks, arr),
                                     part_of({tv.id: tv for tv in tracks}, arr, self.video.fps))
        tracks, arr, segs, parts = self._cache["tracks"]
        if ("holders", t) not in self._cache:
            # the factored holders; the particle set runs only for the hidden tracks a query
            # needs (:meth:`_with_particles`)
            self._cache["holders", t] = self._factored_holders(tracks, t)
        # fresh containers: the values are immutable records, the lists and maps the caller's
        return (list(tracks), dict(arr), list(segs), dict(self._cache["holders", t]),
                dict(parts))

    def _answer_set(self, q: Query, readings: Sequence[Any], tracks: Sequence[TrackView],
                    segs: Sequence[Segment], holders: Mapping[int, HolderBelief],
                    parts: Mapping[int, int], frame: int) -> AnswerSet:
        """The answer set of a plural request (:mod:`.plural`): each track's membership under
        each reading, weighed by the readings' probabilities; where the request names one
        partner object ("in *the brown box*") and several tracks may be it, one membership
        for each (:func:`~g2tr_belief.plural.partner_hypotheses`), the set read from their
        mixture."""
        ev, v = self._evidence, self.video
        hyps = partner_hypotheses(q, tracks, self.params.plural) or [(1.0, {})]
        mix: list[tuple[float, dict[int, float]]] = []
        for prior, fix in hyps:
            m: dict[int, float] = {}
            for r in readings:
                rq = replace(r.query, count=q.count) if len(readings) > 1 or q.alternatives \
                    else q
                mr = membership(rq, tracks, segs, holders,
                                ev.time_answers(ev.question_for(rq), self.cards), v.fps,
                                v.n_frames, params=self.params.plural,
                                posterior=self.params.posterior, segments=self.params.segments,
                                partner_of=fix or None)
                for k, x in mr.items():
                    m[k] = m.get(k, 0.0) + r.p * x
            mix.append((prior, m))
        return answer_set(q.count if q.count is not None else "all", mix[0][1], tracks, holders,
                          frame, parts, params=self.params.plural,
                          same_box_iou=self.params.posterior.same_box_iou,
                          mixture=mix if len(mix) > 1 else None)

    def _answer(self, q: Query, tracks: Sequence[TrackView], segs: Sequence[Segment],
                holders: Mapping[int, HolderBelief], parts: Mapping[int, int],
                clarified: Sequence[ClarifyAnswer] = (), frame: int | None = None) -> Posterior:
        """The posterior of one reading, at ``frame`` (default the current frame)."""
        ev, v = self._evidence, self.video
        frame = v.current_frame if frame is None else frame
        iev = ev.identity(self.cards)
        ident = identity_loglik(tracks, q, iev)
        ident.update(clarify_loglik(tracks, clarified))
        return answer_query(
            q, tracks, segs, ident,
            ev.time_loglik(ev.question_for(q), self.cards, v.fps, v.n_frames), holders,
            frame=frame, n_frames=v.n_frames, fps=v.fps, params=self.params.posterior,
            sub_time_ll=ev.relation_time_logliks(q, self.cards, v.fps, v.n_frames),
            parts=parts, shown=choice_windows(iev, v.fps), tied=choice_ties(iev))

    def _smoothed_boxes(self, post: Posterior, tracks: Sequence[TrackView], t: int) -> Posterior:
        """``post`` with each candidate's box at ``t`` from its carrier's smoothed track (where
        the carrier had been seen by ``t``)."""
        from .smoothing import SmoothedTrack, SmootherParams, smooth_track

        by_id = {tv.id: tv for tv in tracks}
        sigma = float(self.cards.detector.box_sigma_px)
        sp = SmootherParams(meas_std=(sigma, sigma, sigma, sigma))
        cache: dict[int, SmoothedTrack] = {}
        cands = []
        for c in post.candidates:
            k = int(c.carrier[1:]) if c.carrier and c.carrier[1:].isdigit() else None
            tv = by_id.get(k) if k is not None else None
            if tv is None or c.box is None or tv.n_seen == 0 or tv.first_seen > t:
                cands.append(c)
                continue
            if tv.id not in cache:
                cache[tv.id] = smooth_track(tv.seen_frames, tv.seen_boxes, sp,
                                            until=max(t, tv.last_seen))
            box = cache[tv.id].box_at(t)
            cands.append(replace(c, box=(float(box[0]), float(box[1]), float(box[2]),
                                         float(box[3]))))
        return replace(post, candidates=tuple(cands))

    def explain(self, query: Query | str, top: int = 4) -> str:
        """A short account of the answer: what was asked, the event, the evidence that moved the
        belief most, and containment (see :func:`~g2tr_belief.explain.format_explanation`)."""
        return format_explanation(self.posterior(query), top)

    # ------------------------------------------------------------------ checkpoint
    def state(self) -> dict[str, Any]:
        """Everything needed to resume, as JSON-ready data (:class:`BeliefState`)."""
        return checkpoint.document(BeliefState(
            video=self.video, cards=self.cards, params=self.params, n_records=self._n_records,
            measurements=self._measurements.state(), tracks=self._tracks.state(),
            evidence=self._evidence.state(), video_path=self.video_path), CHECKPOINT_FORMAT)

    def save(self, path: str | os.PathLike[str]) -> None:
        """Write a JSON checkpoint atomically.

        The state goes to a temporary file beside ``path`` (unique per writer), is flushed to
        disk, and is renamed over ``path``: a reader, or a run killed at any moment, sees either
        the previous checkpoint or the new one, never a partial file.
        """
        checkpoint.write(path, self.state())

    @classmethod
    def load(cls, path: str | os.PathLike[str]) -> Belief:
        """Restore a belief from :meth:`save`'s file (plain JSON: nothing in it is executed).

        Raises
        ------
        CheckpointError
            The file is missing, not JSON, of another or newer format, or misses a field.
        """
        return checkpoint.read(path, CHECKPOINT_FORMAT, cls.from_state)

    @classmethod
    def from_state(cls, d: Mapping[str, Any]) -> Belief:
        """The belief :meth:`state` described."""
        s: BeliefState = checkpoint.decode(dict(d), BeliefState)
        params = s.params
        raw = d.get("params")
        if isinstance(raw, Mapping) and "lookalikes" not in raw:
            # written before the particle set existed: it resumes answering as it did then
            params = replace(params, lookalikes=replace(params.lookalikes, enabled=False))
        b = cls(s.video, s.cards, params, s.video_path)
        b._measurements.restore(s.measurements)
        b._tracks.restore(s.tracks)
        b._evidence.restore(s.evidence)
        b._n_records = s.n_records
        return b
