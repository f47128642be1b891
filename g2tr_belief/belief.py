"""The belief: observations in, a posterior over the wanted object and its box at the last frame out.

:class:`Belief` consumes observation records (any order), steps a multi-object tracker through the
frames in order, keeps the frame-free answers (event times, classes) and the framed answers that
need the tracks (choices, phrase detections, occluders) as evidence, and answers queries with
:class:`~g2tr_belief.posterior.Posterior`. The posterior is a pure function of the tracker's
histories and the evidence, so the order in which records arrive does not change it.

Checkpoints (:meth:`Belief.save` / :meth:`Belief.load`) are JSON, written atomically; a belief
restored at frame ``t`` and fed the rest of the log answers exactly as one never stopped.
"""

from __future__ import annotations

import json
import math
import os
from collections import defaultdict
from collections.abc import Iterable, Mapping, Sequence
from dataclasses import dataclass, field, fields, replace
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from .appearance import FrameReader, hs_histograms
from .arrival import Arrival, ArrivalParams, arrivals, part_of
from .atomic import atomic_write_text
from .containment import ContainmentParams, HolderBelief, containment_graph, infer_holders
from .event_time import time_loglik
from .history import TrackView
from .identity import IdentityEvidence, identity_loglik
from .interaction import Segment, SegmentParams, extract_segments
from .likelihoods import Cards
from .observations import (
    Choice,
    ClassAnswer,
    Detections,
    EventTime,
    Observation,
    ObservationLog,
    Occluder,
    Parse,
    Track,
    VideoInfo,
    record_from_dict,
)
from .posterior import Posterior, PosteriorParams, answer_query
from .query import COLOURS, Query, parse_instruction
from .stitching import StitchParams, split_jumps, stitch_tracks
from .geometry import iou_matrix
from .tracking.tracker import MultiObjectTracker, TrackerParams

__all__ = ["Belief", "BeliefParams", "CheckpointError", "HAND_LABELS"]

#: Detection labels that are people, not objects: hand evidence, never candidates.
HAND_LABELS = frozenset({"hand", "arm", "person", "hands"})
CHECKPOINT_FORMAT = "g2tr-belief-checkpoint/1"
_EXTERNAL_RUN_BASE = 1_000_000  # run ids of detectors' own object ids, apart from track runs


class CheckpointError(ValueError):
    """A checkpoint that cannot be read: which file and why."""


@dataclass(frozen=True, slots=True)
class BeliefParams:
    """Every tunable of the belief in one place."""

    # hands start and stop objects abruptly (a rub reverses 10 times a second): more
    # acceleration noise than the tracker's default for smoothly driven targets
    tracker: TrackerParams = field(default_factory=lambda: TrackerParams(accel_std_pos=0.05))
    segments: SegmentParams = field(default_factory=SegmentParams)
    containment: ContainmentParams = field(default_factory=ContainmentParams)
    posterior: PosteriorParams = field(default_factory=PosteriorParams)
    run_match_iou: float = 0.5  # a tracker-run box this close to a detection is that detection
    min_track_seen: int = 2  # tracks seen fewer times are clutter, not candidates
    stitch: bool = True  # join fragments of one object offline (see stitching.py)
    # a single sighting after this many unseen detector frames, alone again after it, is taken
    # for clutter that hit a dormant track rather than the object coming back
    isolated_gap: int = 5
    stitching: StitchParams = field(default_factory=StitchParams)
    arrival: ArrivalParams = field(default_factory=ArrivalParams)


def _split_label(label: str) -> tuple[str, str | None]:
    """``"green cup"`` -> (``"cup"``, ``"green"``); ``"cup"`` -> (``"cup"``, None)."""
    words = label.lower().split()
    if len(words) >= 2 and words[0] in COLOURS:
        return " ".join(words[1:]), ("gray" if words[0] == "grey" else words[0])
    return label.lower(), None


class Belief:
    """A factored belief over event time, object identity and containment for one video.

    Parameters
    ----------
    video : the video the observations are about.
    cards : noise cards of the models (defaults when omitted).
    params : tunables.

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
        self._reader = None if video_path is None else FrameReader(video_path)
        self.cards = cards or Cards()
        self.params = params or BeliefParams()
        self.tracker = MultiObjectTracker(self.params.tracker)
        self._cursor = -1  # last frame stepped
        self._pending: dict[int, list[Observation]] = defaultdict(list)
        self._frame_free: list[Observation] = []  # event_time, class, parse
        self._framed_evidence: list[Observation] = []  # choice, phrase detections, occluder
        self._runs: list[Track] = []
        self._dense_frames: list[int] = []  # frames a whole-image detector looked at
        self._stepped_frames: list[int] = []  # frames the tracker stepped (runs alone too)
        self._saw_dense = False
        self._hands: dict[int, list[list[float]]] = {}
        self._colors: dict[int, dict[str, float]] = defaultdict(dict)
        self._n_records = 0
        self._saw_hand_detector = False
        self._frame_boxes: dict[int, NDArray[np.float64]] = {}
        self._ext_runs: dict[str, int] = {}
        self._jumps: dict[int, int] = {}  # track a run jumped to -> the track it left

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
        self._n_records += 1
        if isinstance(rec, (EventTime, ClassAnswer, Parse)):
            self._frame_free.append(rec)
            return
        if isinstance(rec, Track):
            run_id = len(self._runs)
            self._runs.append(rec)
            for i in np.flatnonzero(rec.visible):
                f = rec.start_frame + int(i)
                self._queue(f, rec, run_id)
            return
        if isinstance(rec, (Choice, Occluder)):
            self._framed_evidence.append(rec)
            return
        if isinstance(rec, Detections):
            if rec.phrase is not None:
                self._framed_evidence.append(rec)
            self._queue(rec.frame, rec, None)
            return
        raise TypeError(f"not an observation record: {type(rec).__name__}")

    def _queue(self, frame: int, rec: Observation, run_id: int | None) -> None:
        if frame <= self._cursor:
            raise ValueError(f"{rec.kind} record for frame {frame} arrived after the belief had "
                             f"stepped to frame {self._cursor}")
        self._pending[frame].append(rec if run_id is None else _RunBox(rec, run_id))  # type: ignore[arg-type]

    # ------------------------------------------------------------------ stepping
    def advance(self, to_frame: int | None = None) -> None:
        """Step the tracker through every pending frame up to ``to_frame`` (default: all)."""
        last = self.video.current_frame if to_frame is None else int(to_frame)
        has_dense_source = any(
            isinstance(r, Detections) and r.phrase is None
            for recs in self._pending.values() for r in recs) or self._saw_dense
        for f in sorted(k for k in self._pending if k <= last):
            self._step(f, self._pending.pop(f), has_dense_source)
        self._cursor = max(self._cursor, last)

    def _step(self, frame: int, recs: list[Any], has_dense_source: bool) -> None:
        boxes: list[NDArray[np.float64]] = []
        scores: list[float] = []
        labels: list[str] = []
        colors: list[str | tuple[str, ...] | None] = []
        apps: list[list[float] | None] = []
        runs: list[int] = []
        dense = False
        for r in recs:
            if isinstance(r, _RunBox):
                continue
            det: Detections = r
            if "hand" in det.source.lower():
                self._saw_hand_detector = True
            if det.phrase is None:
                dense = True
            elif has_dense_source:
                # phrase boxes are identity evidence; the dense stream does the tracking
                self._hand_boxes(frame, det)
                continue
            ext_col = det.extra.get("colors")
            ext_app = det.extra.get("appearance")
            ext_ids = det.extra.get("ids")
            for i in range(len(det.boxes)):
                cls_word, split_col = _split_label(det.labels[i])
                col: str | tuple[str, ...] | None = split_col
                if cls_word in HAND_LABELS:
                    self._hands.setdefault(frame, []).append([float(x) for x in det.boxes[i]])
                    continue
                if isinstance(ext_col, list) and i < len(ext_col):
                    c = ext_col[i]
                    col = c if isinstance(c, str) or c is None else \
                        tuple(x for x in c if isinstance(x, str)) or None
                vec = None
                if isinstance(ext_app, list) and i < len(ext_app) and isinstance(ext_app[i], list):
                    vec = ext_app[i]
                apps.append(vec)
                boxes.append(det.boxes[i])
                scores.append(float(det.scores[i]))
                labels.append(cls_word)
                colors.append(col)
                runs.append(self._external_run(det.source, ext_ids, i))
        # one canonical order, whatever order the records and their boxes came in, so that
        # ties in the assignment cannot make the answer depend on it
        order = sorted(range(len(boxes)), key=lambda i: (tuple(boxes[i]), -scores[i], labels[i],
                                                         str(colors[i]), runs[i]))
        boxes, scores, labels = [boxes[i] for i in order], [scores[i] for i in order], \
            [labels[i] for i in order]
        colors, apps, runs = [colors[i] for i in order], [apps[i] for i in order], \
            [runs[i] for i in order]
        run_boxes = sorted((r for r in recs if isinstance(r, _RunBox)),
                           key=lambda r: (r.track.start_frame, r.track.boxes.tobytes(),
                                          r.track.source))
        for r in run_boxes:
            rb = r.track.box_at(frame)
            assert rb is not None
            if boxes:
                iou = iou_matrix(rb[None], np.array(boxes))[0]
                k = int(np.argmax(iou))
                if iou[k] >= self.params.run_match_iou and runs[k] == -1:
                    runs[k] = r.run_id
                    continue
            boxes.append(rb)
            scores.append(float(r.track.scores[frame - r.track.start_frame])
                          if r.track.scores is not None else 0.9)
            labels.append("")
            colors.append(None)
            apps.append(None)
            runs.append(r.run_id)
        if not dense and (has_dense_source or not boxes):
            # A frame only a single-object run looked at says nothing of the other objects;
            # with a detector stream present the run's boxes join at the detector's frames.
            return
        B = np.array(boxes, dtype=np.float64).reshape(-1, 4)
        app = None
        if self._reader is not None and len(B):
            img = self._reader.frame(frame)
            if img is not None:
                app = hs_histograms(img, B)
        elif apps and all(a is not None for a in apps) and len({len(a) for a in apps}) == 1:  # type: ignore[arg-type]
            app = np.array(apps, dtype=np.float64)  # the detector's own appearance vectors
        res = self.tracker.step(frame, B, np.array(scores, dtype=np.float64),
                                labels=[lb or "object" for lb in labels], appearance=app,
                                run_ids=np.array(runs, dtype=np.int64))
        for sw in res.switches:
            if sw.from_track >= 0 and sw.to_track >= 0:
                # a run left its track for another: the tracker says they are two objects
                self._jumps[int(sw.to_track)] = int(sw.from_track)
        self._stepped_frames.append(frame)
        if dense:
            # a detector looked at the whole image: what it did not report was not seen
            self._dense_frames.append(frame)
            self._saw_dense = True
        self._frame_boxes[frame] = B.copy()
        for i, tid in enumerate(res.det_track):
            named = colors[i]
            if tid < 0 or named is None:
                continue
            c = self._colors[int(tid)]
            names = (named,) if isinstance(named, str) else named
            for rank, name in enumerate(names):  # a second colour word counts half
                c[name] = c.get(name, 0.0) + (1.0 if rank == 0 else 0.5)

    def _external_run(self, source: str, ids: Any, i: int) -> int:
        """A detector that keeps its own object ids (extra key ``ids``, -1 for none) says which
        boxes are one object, like a tracker run: map ``(source, id)`` to a run of the tracker."""
        if not isinstance(ids, list) or i >= len(ids):
            return -1
        v = ids[i]
        if isinstance(v, bool) or not isinstance(v, int) or v < 0:
            return -1
        key = f"{source}:{v}"
        run = self._ext_runs.get(key)
        if run is None:
            run = self._ext_runs[key] = _EXTERNAL_RUN_BASE + len(self._ext_runs)
        return run

    @property
    def _hand_source(self) -> bool:
        return bool(self._hands) or self._saw_hand_detector

    def _hand_boxes(self, frame: int, det: Detections) -> None:
        for i, lab in enumerate(det.labels):
            if _split_label(lab)[0] in HAND_LABELS:
                self._hands.setdefault(frame, []).append([float(x) for x in det.boxes[i]])

    # ------------------------------------------------------------------ views
    def track_views(self) -> list[TrackView]:
        """What the tracker knows about every confirmed object (hands and clutter excluded)."""
        out = []
        for tid in self.tracker.track_ids:
            h = self.tracker.history(int(tid))
            frames, boxes, seen = h.frames, _valid_boxes(h.boxes), _drop_isolated(h.frames, h.seen,
                                                                    self._stepped_frames,
                                                                    self.params.isolated_gap)
            if int(seen.sum()) < self.params.min_track_seen:
                continue
            cols = self._colors.get(tid, {})
            tot = sum(cols.values())
            origin = None
            if int(tid) in self._jumps or int(tid) in self._jumps.values():
                origin = self._jumps.get(int(tid), int(tid))
            out.append(TrackView(id=int(tid), frames=frames, boxes=boxes, seen=seen,
                                 class_logp=self.tracker.class_logp(tid),
                                 colors={k: v / tot for k, v in cols.items()} if tot else {},
                                 origin=origin))
        if self.params.stitch:
            # tracker hand-overs first (a track jumping between objects), then fragments joined
            next_id = max((v.id for v in out), default=-1) + 1
            pieces: list[TrackView] = []
            for v in out:
                parts = split_jumps(v, self.video.fps, self.params.stitching, next_id)
                next_id += len(parts) - 1
                pieces.extend(parts)
            out = [v for v in pieces if v.n_seen >= self.params.min_track_seen]
            out, _ = stitch_tracks(out, self.params.stitching)
        return out

    def _evidence(self) -> IdentityEvidence:
        c = self.cards
        return IdentityEvidence(
            class_answers=tuple((r, c.for_source("class", r.source)) for r in self._frame_free
                                if isinstance(r, ClassAnswer)),
            choices=tuple((r, c.for_source("choice", r.source)) for r in self._framed_evidence
                          if isinstance(r, Choice)),
            phrases=tuple((r, c.for_source("detector", r.source)) for r in self._framed_evidence
                          if isinstance(r, Detections)))

    def _time_ll(self, question: str | None) -> NDArray[np.float64] | None:
        answers = [r for r in self._frame_free if isinstance(r, EventTime)]
        if question is not None:
            questions = {r.question for r in answers}
            if question in questions:
                answers = [r for r in answers if r.question == question]
            elif len(questions) > 1:
                # several questions and none is ours: use those of the parse's temporal question
                parses = [r for r in self._frame_free if isinstance(r, Parse)]
                tq = {p.temporal_question for p in parses}
                answers = [r for r in answers if r.question in tq] or answers
        if not answers:
            return None
        return time_loglik(((r.seconds, self.cards.for_source("event_time", r.source))
                            for r in answers), self.video.fps, self.video.n_frames)

    def holders(self, tracks: Sequence[TrackView] | None = None) -> dict[int, HolderBelief]:
        """Holder beliefs at the last frame for every track not seen there."""
        tv = self.track_views() if tracks is None else tracks
        det = self.cards.detector
        cp = replace(self.params.containment, p_detect=det.p_detect,
                     occluder_accuracy=self.cards.occluder.accuracy)
        occ = [(r.frame, np.array(r.box)) for r in self._framed_evidence if isinstance(r, Occluder)]
        hands = {f: np.array(v) for f, v in self._hands.items()}
        return infer_holders(tv, np.array(self._dense_frames, dtype=np.int64), self.video.fps, cp,
                             occluders=occ, hand_boxes=hands, end_frame=self.video.current_frame,
                             image_size=self.video.size)

    def containment_graph(self) -> Any:
        return containment_graph(self.holders())

    def segments(self) -> list[Segment]:
        tracks = self.track_views()
        return extract_segments(tracks, self.video.n_frames, self.video.fps,
                                self.params.segments, hands=self._hand_map(),
                                arrivals=self.arrivals(tracks), presence_known=self._saw_dense)

    def arrivals(self, tracks: Sequence[TrackView] | None = None) -> dict[int, Arrival]:
        """Since when each object seen at the end has stood at its final place."""
        tv = self.track_views() if tracks is None else tracks
        return arrivals(tv, self._frame_boxes, self._stepped_frames, self.video.fps,
                        hands=self._hand_map(), params=self.params.arrival)

    def _hand_map(self) -> dict[int, NDArray[np.float64]] | None:
        """Hand boxes per detector frame when a hand detector reported (an empty frame is a
        frame with no hand), else ``None``."""
        if not self._hand_source:
            return None
        return {f: np.array(self._hands.get(f, []), dtype=np.float64).reshape(-1, 4)
                for f in self._dense_frames}

    # ------------------------------------------------------------------ queries
    def posterior(self, query: Query | str) -> Posterior:
        """The answer to ``query`` (a parsed :class:`Query`, or an instruction to parse)."""
        q = parse_instruction(query) if isinstance(query, str) else query
        self.advance()
        tracks = self.track_views()
        arr = self.arrivals(tracks)
        segs = extract_segments(tracks, self.video.n_frames, self.video.fps, self.params.segments,
                                hands=self._hand_map(), arrivals=arr,
                                presence_known=self._saw_dense)
        parts = part_of({tv.id: tv for tv in tracks}, arr, self.video.fps)
        contributions = identity_loglik(tracks, q, self._evidence())
        holders = self.holders(tracks)
        question = self._question_for(q)
        sub_ll = {}
        for i, rel in enumerate(q.relations):
            if isinstance(rel.ref, Query):
                ll = self._time_ll(rel.ref.temporal_question) if self._has_question(
                    rel.ref.temporal_question) else None
                if ll is not None:
                    sub_ll[i] = ll
        return answer_query(q, tracks, segs, contributions, self._time_ll(question), holders,
                            frame=self.video.current_frame, n_frames=self.video.n_frames,
                            fps=self.video.fps, params=self.params.posterior, sub_time_ll=sub_ll,
                            parts=parts)

    def _has_question(self, question: str) -> bool:
        return any(isinstance(r, EventTime) and r.question == question for r in self._frame_free)

    def _question_for(self, q: Query) -> str | None:
        parses = [r for r in self._frame_free if isinstance(r, Parse)]
        for p in parses:
            if p.instruction.strip().lower() == q.instruction.strip().lower():
                return p.temporal_question
        return q.temporal_question if self._has_question(q.temporal_question) else None

    def explain(self, query: Query | str, top: int = 4) -> str:
        """A short account of the answer: what was asked, the event, the evidence that moved the
        belief most, and containment."""
        post = self.posterior(query)
        q = post.query
        lines = [f"Asked: {q.instruction!r} -> verb={q.verb}, role={q.role}, "
                 f"class={q.object_class}, attributes={list(q.attributes)}, ordinal={q.ordinal}"]
        if post.candidates:
            c = post.candidates[0]
            lines.append(f"Answer: {c.id} carried by {c.carrier}, box "
                         f"{None if c.box is None else [round(x, 1) for x in c.box]}, "
                         f"p = {c.p:.2f} (frame {post.frame})")
        else:
            lines.append("Answer: no object was ever tracked; no box.")
        if post.event_seconds is not None:
            best = sorted(post.segment_p, key=lambda sp: -sp[1])[:2]
            ev = "; ".join(f"{s.kind} of t{s.track} at {s.start / post.fps:.1f}-"
                           f"{s.end / post.fps:.1f} s (p={m:.2f})" for s, m in best)
            lines.append(f"Event: most likely at {post.event_seconds:.1f} s; {ev}")
        if post.candidates and len(post.track_ids) > 1:
            ids = list(post.track_ids)
            tp = post.target_p
            ranked = sorted(ids, key=lambda k: -tp.get(k, 0.0))
            a, b = ids.index(ranked[0]), ids.index(ranked[1])
            moves = sorted(((name, float(v[a] - v[b])) for name, v in post.contributions.items()),
                           key=lambda kv: -abs(kv[1]))[:top]
            if moves:
                lines.append(f"Evidence t{ranked[0]} vs runner-up t{ranked[1]} (log-odds): " +
                             ", ".join(f"{n} {d:+.2f}" for n, d in moves))
        for k, hb in post.holders.items():
            if post.target_p.get(k, 0.0) > 0.05:
                hs = ", ".join((f"{'inside/under' if h.kind == 'in' else 'came back as'} "
                                f"t{h.holder}" if isinstance(h.holder, int) else str(h.holder))
                               + f" {h.p:.2f}" for h in hb.hypotheses[:3])
                lines.append(f"Containment: t{k} unseen since frame {hb.since}: {hs}")
        return "\n".join(lines)

    # ------------------------------------------------------------------ checkpoint
    def state(self) -> dict[str, Any]:
        """Everything needed to resume, as JSON-ready data."""
        pending = [r.to_dict() for recs in self._pending.values() for r in recs
                   if not isinstance(r, _RunBox)]
        return {
            "format": CHECKPOINT_FORMAT,
            "video": self.video.to_dict(),
            "video_path": self.video_path,
            "cards": self.cards.to_dict(),
            "params": _params_to_dict(self.params),
            "cursor": self._cursor,
            "tracker": _jsonable(self.tracker.to_state()),
            "frame_free": [r.to_dict() for r in self._frame_free],
            "framed_evidence": [r.to_dict() for r in self._framed_evidence],
            "runs": [r.to_dict() for r in self._runs],
            "pending": pending,
            "dense_frames": list(self._dense_frames),
            "stepped_frames": list(self._stepped_frames),
            "hands": {str(k): v for k, v in self._hands.items()},
            "colors": {str(k): v for k, v in self._colors.items()},
            "n_records": self._n_records,
            "saw_hand_detector": self._saw_hand_detector,
            "frame_boxes": {str(k): v.tolist() for k, v in self._frame_boxes.items()},
            "external_runs": dict(self._ext_runs),
            "jumps": {str(k): v for k, v in self._jumps.items()},
        }

    def save(self, path: str | os.PathLike[str]) -> None:
        """Write a JSON checkpoint atomically.

        The state goes to a temporary file beside ``path`` (unique per writer), is flushed to
        disk, and is renamed over ``path``: a reader, or a run killed at any moment, sees either
        the previous checkpoint or the new one, never a partial file.
        """
        atomic_write_text(path, json.dumps(self.state(), allow_nan=True))

    @classmethod
    def load(cls, path: str | os.PathLike[str]) -> Belief:
        """Restore a belief from :meth:`save`'s file (plain JSON: nothing in it is executed).

        Raises
        ------
        CheckpointError
            The file is missing, not JSON, of another or newer format, or misses a field.
        """
        p = Path(path)
        try:
            d = json.loads(p.read_text(encoding="utf-8"))
        except (OSError, UnicodeDecodeError, ValueError, RecursionError) as e:
            raise CheckpointError(f"{p}: cannot read checkpoint: {e}") from None
        fmt = d.get("format") if isinstance(d, dict) else None
        name, _, version = fmt.partition("/") if isinstance(fmt, str) else ("", "", "")
        if name == CHECKPOINT_FORMAT.split("/")[0] and version.isdigit() and int(version) > 1:
            raise CheckpointError(f"{p}: field 'format': version {version} is newer than this "
                                  f"reader ({CHECKPOINT_FORMAT})")
        if fmt != CHECKPOINT_FORMAT:
            raise CheckpointError(f"{p}: not a {CHECKPOINT_FORMAT} checkpoint")
        try:
            return cls.from_state(d)
        except CheckpointError as e:
            raise CheckpointError(f"{p}: {e}") from None
        except KeyError as e:
            raise CheckpointError(f"{p}: field {e}: missing") from None
        except (TypeError, ValueError, AttributeError, IndexError) as e:
            msg = str(e).replace(chr(10), " ")
            raise CheckpointError(f"{p}: damaged checkpoint: {type(e).__name__}: {msg}") from None

    @classmethod
    def from_state(cls, d: Mapping[str, Any]) -> Belief:
        video = record_from_dict(d["video"])
        if not isinstance(video, VideoInfo):
            raise CheckpointError("field 'video': expected a 'video' record")
        params = _params_from_dict(d["params"])
        b = cls(video, Cards.from_dict(d["cards"]), params, d.get("video_path"))
        b.tracker = MultiObjectTracker.from_state(_unjson(d["tracker"]))
        b._cursor = int(d["cursor"])
        b._frame_free = [record_from_dict(x) for x in d["frame_free"]]  # type: ignore[misc]
        b._framed_evidence = [record_from_dict(x) for x in d["framed_evidence"]]  # type: ignore[misc]
        b._dense_frames = [int(x) for x in d["dense_frames"]]
        b._stepped_frames = [int(x) for x in d.get("stepped_frames", b._dense_frames)]
        b._saw_dense = bool(b._dense_frames)
        b._hands = {int(k): v for k, v in d["hands"].items()}
        b._colors = defaultdict(dict, {int(k): dict(v) for k, v in d["colors"].items()})
        for x in d["runs"]:
            run = record_from_dict(x)
            if not isinstance(run, Track):
                raise CheckpointError("field 'runs': expected 'track' records")
            run_id = len(b._runs)
            b._runs.append(run)
            for i in np.flatnonzero(run.visible):
                f = run.start_frame + int(i)
                if f > b._cursor:
                    b._pending[f].append(_RunBox(run, run_id))  # type: ignore[arg-type]
        for x in d["pending"]:
            rec = record_from_dict(x)
            b._pending[rec.frame].append(rec)  # type: ignore[index, arg-type]
        b._n_records = int(d["n_records"])
        b._saw_hand_detector = bool(d.get("saw_hand_detector", False))
        b._frame_boxes = {int(k): np.array(v, dtype=np.float64).reshape(-1, 4)
                          for k, v in d.get("frame_boxes", {}).items()}
        b._ext_runs = {str(k): int(v) for k, v in d.get("external_runs", {}).items()}
        b._jumps = {int(k): int(v) for k, v in d.get("jumps", {}).items()}
        return b


@dataclass(frozen=True, slots=True)
class _RunBox:
    """A pending box of a tracker run at one frame."""

    track: Track
    run_id: int
    kind: str = "track"


def _valid_boxes(b: NDArray[np.float64], min_px: float = 1e-3) -> NDArray[np.float64]:
    """Filtered boxes with ``x2 > x1`` and ``y2 > y1``: a Kalman estimate of a 1 px detection
    can cross over; keep its centre and give it a minimal size."""
    w, h = b[:, 2] - b[:, 0], b[:, 3] - b[:, 1]
    if (w >= min_px).all() and (h >= min_px).all():
        return b
    out = b.copy()
    cx, cy = (b[:, 0] + b[:, 2]) / 2, (b[:, 1] + b[:, 3]) / 2
    w, h = np.maximum(w, min_px), np.maximum(h, min_px)
    out[:, 0], out[:, 2] = cx - w / 2, cx + w / 2
    out[:, 1], out[:, 3] = cy - h / 2, cy + h / 2
    return out


def _drop_isolated(frames: NDArray[np.int64], seen: NDArray[np.bool_], dense: Sequence[int],
                   gap: int, burst: int = 2) -> NDArray[np.bool_]:
    """``seen`` without lone bursts: at most ``burst`` sightings in a row on consecutive detector
    frames, with at least ``gap`` unseen detector frames before them and after them (the video's
    end counts as after), are clutter that hit a dormant track, not the object coming back."""
    if gap <= 0 or seen.sum() <= burst:
        return seen
    d = np.asarray(dense, dtype=np.int64)
    idx = np.flatnonzero(seen)
    rank = np.searchsorted(d, frames[idx])
    out = seen.copy()
    # split the sightings into runs on consecutive detector frames
    breaks = np.flatnonzero(np.diff(rank) > 1) + 1
    runs = np.split(np.arange(len(idx)), breaks)
    for r, run in enumerate(runs):
        if r == 0 or len(run) > burst:
            continue
        before = rank[run[0]] - rank[runs[r - 1][-1]] - 1
        after = (rank[runs[r + 1][0]] - rank[run[-1]] - 1) if r + 1 < len(runs) \
            else len(d) - rank[run[-1]] - 1
        if before >= gap and (after >= gap or r + 1 == len(runs)):
            out[idx[run]] = False
    return out


def _params_to_dict(p: BeliefParams) -> dict[str, Any]:
    return {f.name: ({g.name: getattr(getattr(p, f.name), g.name)
                      for g in fields(getattr(p, f.name))}
                     if hasattr(getattr(p, f.name), "__dataclass_fields__")
                     else getattr(p, f.name)) for f in fields(p)}


def _params_from_dict(d: Mapping[str, Any]) -> BeliefParams:
    types = {"tracker": TrackerParams, "segments": SegmentParams,
             "containment": ContainmentParams, "posterior": PosteriorParams,
             "stitching": StitchParams, "arrival": ArrivalParams}
    kw: dict[str, Any] = {}
    for k, v in d.items():
        kw[k] = types[k](**v) if k in types else v
    return BeliefParams(**kw)


def _jsonable(x: Any) -> Any:
    """numpy arrays -> tagged lists (dtype and shape kept) so JSON restores them exactly."""
    if isinstance(x, np.ndarray):
        if x.dtype.kind == "f":
            data = [None if not math.isfinite(v) else v for v in x.ravel().tolist()]
            return {"__array__": data, "dtype": str(x.dtype), "shape": list(x.shape),
                    "nonfinite": [[i, repr(v)] for i, v in enumerate(x.ravel().tolist())
                                  if not math.isfinite(v)]}
        return {"__array__": x.ravel().tolist(), "dtype": str(x.dtype), "shape": list(x.shape)}
    if isinstance(x, dict):
        return {str(k): _jsonable(v) for k, v in x.items()}
    if isinstance(x, (list, tuple)):
        return [_jsonable(v) for v in x]
    if isinstance(x, np.generic):
        return x.item()
    return x


def _unjson(x: Any) -> Any:
    if isinstance(x, dict) and "__array__" in x:
        data = x["__array__"]
        if x["dtype"].startswith("float"):
            arr = np.array([np.nan if v is None else v for v in data], dtype=x["dtype"])
            for i, v in x.get("nonfinite", []):
                arr[i] = float(v)
        else:
            arr = np.array(data, dtype=x["dtype"])
        return arr.reshape(x["shape"])
    if isinstance(x, dict):
        return {k: _unjson(v) for k, v in x.items()}
    if isinstance(x, list):
        return [_unjson(v) for v in x]
    return x
