"""Observation records in, per-frame measurements for the tracker out.

:class:`MeasurementBuilder` queues the framed records (detections, and the boxes of tracker runs
at each frame they saw the object) until their frame is stepped, and turns the records of one
frame into one :class:`FrameMeasurements`: the object boxes in one canonical order with their
scores, class words, colour words, appearance vectors and run ids, and apart from them the hand
boxes. Whatever order the records arrive in, the measurements of a frame are the same.
"""

from __future__ import annotations

from collections import defaultdict
from collections.abc import Iterator, Mapping
from dataclasses import dataclass, field
from typing import Annotated, Any

import numpy as np
from numpy.typing import NDArray

from .appearance import FrameReader, hs_histograms
from .checkpoint import RECORD, record_codec
from .geometry import iou_matrix
from .observations import Detections, Observation, Track
from .query import COLOURS

__all__ = ["HAND_LABELS", "EXTERNAL_RUN_BASE", "FrameMeasurements", "MeasurementBuilder",
           "MeasurementState", "RunLoss", "split_label"]

#: Detection labels that are people, not objects: hand evidence, never candidates.
HAND_LABELS = frozenset({"hand", "arm", "person", "hands"})
EXTERNAL_RUN_BASE = 1_000_000  # run ids of detectors' own object ids, apart from track runs
_RUN_SCORE = 0.9  # score of a run box whose run carries no scores
TRACK = record_codec(Track)

#: Colour words a detection named for one box: one, several (the first counts most), or none.
Colour = str | tuple[str, ...] | None


def split_label(label: str) -> tuple[str, str | None]:
    """``"green cup"`` -> (``"cup"``, ``"green"``); ``"cup"`` -> (``"cup"``, None)."""
    words = label.lower().split()
    if len(words) >= 2 and words[0] in COLOURS:
        return " ".join(words[1:]), ("gray" if words[0] == "grey" else words[0])
    return label.lower(), None


@dataclass(frozen=True, slots=True)
class _RunBox:
    """A pending box of a tracker run at one frame."""

    track: Track
    run_id: int
    kind: str = "track"


@dataclass(frozen=True, slots=True, eq=False)
class RunLoss:
    """A single-object run that lost its object: last saw it at ``last_seen`` in ``box``
    ((4,) px), looked again at ``lost`` and found no mask (nor at any later frame it looked)."""

    last_seen: int
    lost: int
    box: NDArray[np.float64]


@dataclass(frozen=True, slots=True, eq=False)
class FrameMeasurements:
    """What the records of one frame say, ready for the tracker.

    Attributes
    ----------
    frame : the frame.
    boxes : (N, 4) px: object boxes, detections in canonical order, then the run boxes that no
        detection matched.
    scores : (N,) confidence of each box.
    labels : (N,) class word of each box, ``""`` for a run box.
    colors : (N,) colour word(s) named for each box, ``None`` for none.
    appearance : (N, D) appearance vectors of the boxes, or ``None``.
    run_ids : (N,) int: the tracker run, or detector object id, each box belongs to; -1 for none.
    live_runs : the tracker runs following their object at this frame (from their first to
        their last look), whether or not they saw it here; ``None`` when no run box is here.
    vouched : (N,) bool: boxes that are objects, not clutter: a phrase grounder's answers where
        no detector stream runs (the options G2TR's chooser saw); ``None`` on a detector
        stream's frames. A run's own boxes are confirmed by the tracker (``run_birth_hits``).
    dense : a whole-image detector looked at this frame (what it did not report was not seen).
    steps : the tracker steps on this frame. A frame only a single-object run looked at says
        nothing of the other objects: with a detector stream present, the run's boxes join at
        the detector's frames.
    hands : hand boxes at this frame, each ``[x1, y1, x2, y2]`` px, in arrival order.
    hand_detector : a hand detector reported at this frame.
    """

    frame: int
    boxes: NDArray[np.float64]
    scores: NDArray[np.float64]
    labels: tuple[str, ...]
    colors: tuple[Colour, ...]
    appearance: NDArray[np.float64] | None
    run_ids: NDArray[np.int64]
    dense: bool
    steps: bool
    hands: tuple[list[float], ...]
    hand_detector: bool
    live_runs: NDArray[np.int64] | None = None
    vouched: NDArray[np.bool_] | None = None


@dataclass(frozen=True, slots=True)
class MeasurementState:
    """What :class:`MeasurementBuilder` needs to resume (checkpoint fields, see checkpoint.py).

    Attributes
    ----------
    cursor : the last frame stepped (-1 before the first).
    runs : every tracker run fed, in arrival order (a run's id is its index).
    pending : detections waiting for their frame (run boxes are re-made from ``runs``).
    external_runs : ``"source:id"`` of a detector's own object id -> its run id.
    """

    cursor: int
    runs: tuple[Annotated[Track, TRACK], ...]
    pending: tuple[Annotated[Observation, RECORD], ...]
    external_runs: Mapping[str, int] = field(default_factory=dict)


class MeasurementBuilder:
    """Queues framed records and builds each frame's :class:`FrameMeasurements` in frame order.

    Parameters
    ----------
    run_match_iou : a run box this close (IoU) to a detection is that detection.
    reader : the video, when appearance vectors are to be computed from its pixels.
    """

    def __init__(self, run_match_iou: float, reader: FrameReader | None = None) -> None:
        self.run_match_iou = run_match_iou
        self.reader = reader
        self.cursor = -1  # last frame stepped
        self._pending: dict[int, list[Detections | _RunBox]] = defaultdict(list)
        self._runs: list[Track] = []
        self._spans: list[tuple[int, int]] = []  # each run's first and last looked frame
        self._ext_runs: dict[str, int] = {}

    # ------------------------------------------------------------------ input
    def add(self, rec: Detections | Track) -> None:
        """Queue a detection at its frame, or a tracker run at every frame it saw the object.

        Raises
        ------
        ValueError
            A box for a frame already stepped.
        """
        if isinstance(rec, Track):
            run_id = len(self._runs)
            self._runs.append(rec)
            self._spans.append(_look_span(rec))
            for i in np.flatnonzero(rec.visible & rec.looked):
                self._queue(rec.start_frame + int(i), _RunBox(rec, run_id))
            return
        self._queue(rec.frame, rec)

    def _queue(self, frame: int, rec: Detections | _RunBox) -> None:
        if frame <= self.cursor:
            raise ValueError(f"{rec.kind} record for frame {frame} arrived after the belief had "
                             f"stepped to frame {self.cursor}")
        self._pending[frame].append(rec)

    # ------------------------------------------------------------------ output
    def due(self, last: int, saw_dense: bool) -> Iterator[FrameMeasurements]:
        """The measurements of every pending frame up to ``last``, in frame order; the cursor
        moves to ``last`` once all are taken.

        ``saw_dense`` says a whole-image detector has already been stepped: with one present,
        phrase detections are identity evidence only and the dense stream does the tracking.
        """
        has_dense_source = saw_dense or any(
            isinstance(r, Detections) and r.phrase is None
            for recs in self._pending.values() for r in recs)
        for f in sorted(k for k in self._pending if k <= last):
            yield self._build(f, self._pending.pop(f), has_dense_source)
        self.cursor = max(self.cursor, last)

    def _build(self, frame: int, recs: list[Detections | _RunBox],
               has_dense_source: bool) -> FrameMeasurements:
        fast = self._build_one(frame, recs[0]) if len(recs) == 1 else None
        return fast if fast is not None else self._build_general(frame, recs, has_dense_source)

    def _build_general(self, frame: int, recs: list[Detections | _RunBox],
                       has_dense_source: bool) -> FrameMeasurements:
        boxes: list[NDArray[np.float64]] = []
        scores: list[float] = []
        labels: list[str] = []
        colors: list[Colour] = []
        apps: list[list[float] | None] = []
        runs: list[int] = []
        vouch: list[bool] = []
        hands: list[list[float]] = []
        dense = hand_detector = False
        for det in recs:
            if isinstance(det, _RunBox):
                continue
            if "hand" in det.source.lower():
                hand_detector = True
            if det.phrase is None:
                dense = True
            elif has_dense_source:
                # phrase boxes are identity evidence; the dense stream does the tracking
                hands.extend([float(x) for x in det.boxes[i]] for i, lab in enumerate(det.labels)
                             if split_label(lab)[0] in HAND_LABELS)
                continue
            ext_col = det.extra.get("colors")
            ext_app = det.extra.get("appearance")
            ext_ids = det.extra.get("ids")
            for i in range(len(det.boxes)):
                cls_word, col = split_label(det.labels[i])
                if cls_word in HAND_LABELS:
                    hands.append([float(x) for x in det.boxes[i]])
                    continue
                boxes.append(det.boxes[i])
                scores.append(float(det.scores[i]))
                labels.append(cls_word)
                colors.append(_extra_colour(ext_col, i, col))
                apps.append(ext_app[i] if isinstance(ext_app, list) and i < len(ext_app)
                            and isinstance(ext_app[i], list) else None)
                runs.append(self._external_run(det.source, ext_ids, i))
                vouch.append(det.phrase is not None)
        # one canonical order, whatever order the records and their boxes came in, so that
        # ties in the assignment cannot make the answer depend on it
        order = sorted(range(len(boxes)), key=lambda i: (tuple(boxes[i]), -scores[i], labels[i],
                                                         str(colors[i]), runs[i]))
        boxes, scores, labels = [boxes[i] for i in order], [scores[i] for i in order], \
            [labels[i] for i in order]
        colors, apps, runs = [colors[i] for i in order], [apps[i] for i in order], \
            [runs[i] for i in order]
        vouch = [vouch[i] for i in order]
        run_boxes = sorted((r for r in recs if isinstance(r, _RunBox)),
                           key=lambda r: (r.track.start_frame, r.track.boxes.tobytes(),
                                          r.track.source))
        for r in run_boxes:
            rb = r.track.box_at(frame)
            assert rb is not None  # queued only at frames the run saw the object
            if boxes:
                iou = iou_matrix(rb[None], np.array(boxes))[0]
                k = int(np.argmax(iou))
                if iou[k] >= self.run_match_iou and runs[k] == -1:
                    runs[k] = r.run_id
                    continue
            boxes.append(rb)
            scores.append(float(r.track.scores[frame - r.track.start_frame])
                          if r.track.scores is not None else _RUN_SCORE)
            labels.append("")
            colors.append(None)
            apps.append(None)
            runs.append(r.run_id)
            vouch.append(False)  # a run's own box: the tracker confirms it (run_birth_hits)
        B = np.array(boxes, dtype=np.float64).reshape(-1, 4)
        steps = dense or (not has_dense_source and bool(boxes))
        return FrameMeasurements(
            frame=frame, boxes=B, scores=np.array(scores, dtype=np.float64), labels=tuple(labels),
            colors=tuple(colors), appearance=self._appearance(frame, B, apps) if steps else None,
            run_ids=np.array(runs, dtype=np.int64), dense=dense, steps=steps,
            hands=tuple(hands), hand_detector=hand_detector,
            live_runs=self._live_runs(frame) if run_boxes else None,
            vouched=np.array(vouch, dtype=bool) if any(vouch) and not dense else None)

    def _live_runs(self, frame: int) -> NDArray[np.int64]:
        """The runs whose looks span ``frame`` (first to last looked frame)."""
        return np.array([i for i, (lo, hi) in enumerate(self._spans) if lo <= frame <= hi],
                        dtype=np.int64)

    def _build_one(self, frame: int, det: Detections | _RunBox) -> FrameMeasurements | None:
        """:meth:`_build` of a frame whose one record is a whole-image detection without extras
        (colours, vectors, ids) and whose labels name one class and colour: the same
        measurements from array operations (the canonical order by box, then score, is a
        lexsort). ``None`` for any other frame (the general path builds it)."""
        if isinstance(det, _RunBox) or det.phrase is not None or any(
                k in det.extra for k in ("colors", "appearance", "ids")):
            return None
        words = {split_label(lab) for lab in set(det.labels)}
        if len(words) > 1:
            return None
        B, sc = det.boxes, det.scores
        if not (np.isfinite(B).all() and np.isfinite(sc).all()):
            return None
        hand_detector = "hand" in det.source.lower()
        n = len(B)
        if words and next(iter(words))[0] in HAND_LABELS:
            hands = tuple([float(x) for x in b] for b in B)
            B, sc, n, cls_word, col = np.zeros((0, 4)), np.zeros(0), 0, "", None
        else:
            hands = ()
            cls_word, col = next(iter(words)) if words else ("", None)
            if n > 1:
                order = np.lexsort((-sc, B[:, 3], B[:, 2], B[:, 1], B[:, 0]))
                B, sc = B[order], sc[order]
            else:
                B, sc = np.array(B, dtype=np.float64).reshape(-1, 4), np.array(sc, dtype=np.float64)
        return FrameMeasurements(
            frame=frame, boxes=B, scores=sc, labels=(cls_word,) * n, colors=(col,) * n,
            appearance=self._appearance(frame, B, [None] * n), run_ids=np.full(n, -1, dtype=np.int64),
            dense=True, steps=True, hands=hands, hand_detector=hand_detector)

    def _appearance(self, frame: int, B: NDArray[np.float64],
                    apps: list[list[float] | None]) -> NDArray[np.float64] | None:
        """(N, D) appearance of the boxes: hue-saturation histograms of the video's pixels when
        the video is at hand, else the detector's own vectors when every box has one of one
        length, else ``None``."""
        if self.reader is not None and len(B):
            img = self.reader.frame(frame)
            return None if img is None else hs_histograms(img, B)
        if apps and all(a is not None for a in apps) and len({len(a) for a in apps if a is not None}) == 1:
            return np.array(apps, dtype=np.float64)
        return None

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
            run = self._ext_runs[key] = EXTERNAL_RUN_BASE + len(self._ext_runs)
        return run

    def run_losses(self) -> list[RunLoss]:
        """Every run that looked for its object after its last sighting and did not find it
        (a tracker that lost its mask: the object hidden, gone, or the tracker's own failure),
        in arrival order."""
        out = []
        for rec in self._runs:
            looked = rec.looked
            seen = np.flatnonzero(rec.visible & looked)
            missed = np.flatnonzero(~rec.visible & looked)
            if not seen.size or not missed.size or missed[-1] < seen[-1]:
                continue
            last = int(seen[-1])
            lost = int(missed[missed > last][0])
            out.append(RunLoss(last_seen=rec.start_frame + last, lost=rec.start_frame + lost,
                               box=np.array(rec.boxes[last], dtype=np.float64)))
        return out

    # ------------------------------------------------------------------ checkpoint
    def state(self) -> MeasurementState:
        return MeasurementState(
            cursor=self.cursor, runs=tuple(self._runs),
            pending=tuple(r for recs in self._pending.values() for r in recs
                          if not isinstance(r, _RunBox)),
            external_runs=dict(self._ext_runs))

    def restore(self, s: MeasurementState) -> None:
        """Take the state ``s`` (on a fresh builder)."""
        self.cursor = s.cursor
        for run_id, run in enumerate(s.runs):
            self._runs.append(run)
            self._spans.append(_look_span(run))
            for i in np.flatnonzero(run.visible & run.looked):
                f = run.start_frame + int(i)
                if f > self.cursor:
                    self._pending[f].append(_RunBox(run, run_id))
        for rec in s.pending:
            if not isinstance(rec, Detections):
                raise ValueError(f"field 'pending': expected 'detections' records, got {rec.kind!r}")
            self._pending[rec.frame].append(rec)
        self._ext_runs = dict(s.external_runs)


def _look_span(rec: Track) -> tuple[int, int]:
    """The first and last frame a run looked at (``(0, -1)`` for a run that looked at none)."""
    looked = np.flatnonzero(rec.looked)
    if not looked.size:
        return 0, -1
    return rec.start_frame + int(looked[0]), rec.start_frame + int(looked[-1])


def _extra_colour(ext_col: Any, i: int, named: str | None) -> Colour:
    """The colour(s) of box ``i``: the detector's own (extra key ``colors``: a word, a list of
    words, or null) when it gave them, else the colour word of the label."""
    if isinstance(ext_col, list) and i < len(ext_col):
        c = ext_col[i]
        return c if isinstance(c, str) or c is None else \
            tuple(x for x in c if isinstance(x, str)) or None
    return named
