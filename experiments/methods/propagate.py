"""G2TR's grounding with the propagation to the current frame done by an off-the-shelf
multi-object tracker on the dense detector stream, instead of SAM 2 and the occluder re-prompt.

``ground_bytetrack`` uses supervision's ByteTrack, ``ground_norfair`` norfair's IoU tracker. Both
take the box G2TR's grounding step prompted SAM 2 with (:func:`experiments.methods.g2tr.
grounded_prompt`: the event second, the class question, Grounding DINO's label/score filter and
the numbered-box choice, all as the pipeline made them), run the tracker over every frame of the
dense stream (detections without a phrase, step ``dense``) from ``WARMUP`` stream frames before
the grounding frame on (so that a tracker that confirms a track only after a few hits, as
norfair, has it confirmed there), take the tracker's identity that overlaps the prompt most on the first stream frame
where one overlaps it (IoU >= ``MIN_IOU``), and answer that identity's box on the last frame it
was reported. Where the grounding gave no box, or no identity ever overlaps it, the method has no
answer (``box: null``), as G2TR. Like G2TR they act on one candidate: ``p = 1.0``, not a
calibrated confidence.
"""

from __future__ import annotations

import warnings
from collections.abc import Callable
from typing import Any

import numpy as np

from g2tr_belief.geometry import box_iou
from g2tr_belief.observations import Detections, ObservationLog
from g2tr_belief.query import Query

from .g2tr import MethodInputError, _answer, _event_seconds, grounded_prompt, pipeline_records

__all__ = ["ground_bytetrack", "ground_norfair", "dense_stream", "propagate", "MIN_IOU",
           "WARMUP"]

#: Smallest IoU between the grounded box and a tracker's box for the identity to be taken.
MIN_IOU = 0.3
#: Stream frames before the grounding frame the tracker runs on first.
WARMUP = 10

#: One tracker step: (boxes (M, 4), scores (M,)) -> (ids (K,), boxes (K, 4)).
Step = Callable[[np.ndarray, np.ndarray], tuple[np.ndarray, np.ndarray]]


def dense_stream(log: ObservationLog) -> list[Detections]:
    """The whole-image detector stream of ``log`` (step ``dense``, else detections without a
    phrase), one record a frame, in frame order."""
    recs = [r for r in log.records if isinstance(r, Detections) and
            (r.extra.get("step") == "dense" if "step" in r.extra else r.phrase is None)]
    return sorted(recs, key=lambda r: r.frame)


def propagate(stream: list[Detections], frame: int, box: list[float],
              step: Step) -> tuple[list[float] | None, int | None, int | None]:
    """Run ``step`` over the records of ``stream`` from ``WARMUP`` before ``frame`` on and follow
    the identity that takes over ``box`` at or after ``frame``. Returns ``(answer box, identity, frame it was last reported)``; ``(None, None,
    None)`` when no identity overlaps ``box``."""
    target: int | None = None
    last_box: list[float] | None = None
    last_frame: int | None = None
    prompt = np.asarray(box, dtype=float)
    first = next((i for i, d in enumerate(stream) if d.frame >= frame), len(stream))
    for d in stream[max(0, first - WARMUP):]:
        ids, boxes = step(np.asarray(d.boxes, dtype=float).reshape(-1, 4),
                          np.asarray(d.scores, dtype=float))
        if d.frame < frame:
            continue
        if target is None and len(ids):
            ious = [box_iou(prompt, b) for b in boxes]
            j = int(np.argmax(ious))
            if ious[j] >= MIN_IOU:
                target = int(ids[j])
        if target is not None:
            hit = np.flatnonzero(ids == target)
            if len(hit):
                last_box = [float(x) for x in boxes[hit[0]]]
                last_frame = d.frame
    return last_box, target, last_frame


def _bytetrack_step(fps: float) -> Step:
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        import supervision as sv

        tracker = sv.ByteTrack(frame_rate=max(1, round(fps)))

    def step(boxes: np.ndarray, scores: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        det = sv.Detections(xyxy=boxes.astype(np.float32), confidence=scores.astype(np.float32),
                            class_id=np.zeros(len(boxes), dtype=int))
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            r = tracker.update_with_detections(det)
        return (np.asarray(r.tracker_id, dtype=np.int64).reshape(-1),
                np.asarray(r.xyxy, dtype=np.float64).reshape(-1, 4))
    return step


def _norfair_step(fps: float) -> Step:
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        from norfair import Detection, Tracker

    tracker = Tracker(distance_function="iou", distance_threshold=0.7)

    def step(boxes: np.ndarray, scores: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        dets = [Detection(points=b.reshape(2, 2), scores=np.array([s, s]))
                for b, s in zip(boxes, scores, strict=True)]
        objs = tracker.update(detections=dets)
        ids = np.array([o.id for o in objs], dtype=np.int64)
        bx = np.array([o.estimate.reshape(4) for o in objs], dtype=np.float64).reshape(-1, 4)
        return ids, bx
    return step


def _ground(log: ObservationLog, name: str, make: Callable[[float], Step]) -> dict[str, Any]:
    stream = dense_stream(log)
    if not stream:
        raise MethodInputError(f"{log.path or '<log>'}: no dense detector stream (detections "
                               f"with step 'dense'): {name} propagates G2TR's box on it")
    event_s = _event_seconds(pipeline_records(log))
    g = grounded_prompt(log)
    if g is None:
        return _answer(log, None, event_s, method=name, grounded_frame=None, identity=None)
    frames = [d.frame for d in stream]
    rate = log.video.fps / max(1.0, float(np.median(np.diff(frames)))) if len(frames) > 1 \
        else log.video.fps
    box, ident, last = propagate(stream, g[0], g[1], make(rate))
    return _answer(log, box, event_s, method=name, grounded_frame=g[0], identity=ident,
                   tracked_frame=last)


def ground_bytetrack(log: ObservationLog, query: Query,
                     video_path: str | None = None) -> dict[str, Any]:
    """G2TR's grounding, propagated by supervision's ByteTrack on the dense stream."""
    return _ground(log, "bytetrack", _bytetrack_step)


def ground_norfair(log: ObservationLog, query: Query,
                   video_path: str | None = None) -> dict[str, Any]:
    """G2TR's grounding, propagated by norfair (IoU distance) on the dense stream."""
    return _ground(log, "norfair", _norfair_step)
