"""The ``opencv`` source on a rendered scene folder: the scene detector's stream, and the calls of
the G2TR pipeline answered by pixel models built on it.

What it reads: ``video.mp4``, and from ``scene.json`` only ``queries[i].instruction`` (the
user's words, the one input besides the video; never ``answer`` nor ``tags``). It never opens
``truth.json``.

Records (CONTRACT.md §3):

* every frame: the detector's objects (``opencv-scene-objects``) and hands (``opencv-hands``);
* the pipeline's calls (extra key ``step``), for methods that replay G2TR:
  ``parse`` (rule parser), ``event_time`` (:func:`localize_event`: the hand's interaction
  segments, scored by what changed on the table around the hand for the query's verb and class),
  ``detections`` with a phrase (:func:`models.opencv.scene_detector.ground_phrase` on the
  interval's last frame, earlier frames when nothing matches), ``choice`` when several boxes
  match (the option the hand touched most during the interval), ``track`` (:func:`track_object`,
  every 5th frame to the end, by association with the detector's regions) and, when the run ends
  lost, ``occluder`` (the region that covers its last box) with the container's run.
"""

from __future__ import annotations

import json
import math
import os
from collections.abc import Sequence
from dataclasses import dataclass, replace
from functools import lru_cache
from pathlib import Path
from typing import Any, cast

import numpy as np
from numpy.typing import NDArray

from g2tr_belief.geometry import box_centre, box_iou, box_size
from g2tr_belief.observations import (
    Choice,
    Detections,
    EventTime,
    Occluder,
    Parse,
    Track,
    VideoInfo,
)
from g2tr_belief.query import Query, parse_instruction

from .scene_detector import (
    HAND_SOURCE,
    OBJECT_SOURCE,
    SceneObject,
    SceneParams,
    detect_frame,
    ground_objects,
)
from .video import read_video

__all__ = ["SceneStream", "scene_stream", "scene_log", "instruction_of", "localize_event",
           "track_object", "pipeline_calls", "InstructionError", "Interaction"]

LOCALIZER_SOURCE = "opencv-scene-localizer"
CHOOSER_SOURCE = "opencv-scene-chooser"
TRACKER_SOURCE = "opencv-scene-tracker"
PARSER_SOURCE = "rules"
_TRACK_STEP = 5  # SAM 2 runs on every 5th frame in the authors' code
_SCORE_MIN = 0.2  # Grounding DINO's threshold in the authors' code


class InstructionError(ValueError):
    """A scene folder whose ``scene.json`` has no such query: names the file and the JSON path."""


@dataclass(frozen=True, slots=True)
class SceneStream:
    """The detector's output over a whole video.

    Attributes
    ----------
    info : the video line.
    frames : clip frame index of each processed frame, (T,).
    objects : per processed frame, the detector's objects.
    hands : per processed frame, hand boxes (K, 4) px.
    seconds : wall time of the detector over the video, s.
    """

    info: VideoInfo
    frames: NDArray[np.int64]
    objects: tuple[tuple[SceneObject, ...], ...]
    hands: tuple[NDArray[np.float64], ...]
    seconds: float

    def records(self) -> list[Detections]:
        """The detector stream as records: per frame an objects record then a hands record."""
        lat = round(self.seconds / max(1, len(self.frames)), 5)
        out: list[Detections] = []
        for fi, objs, hb in zip(self.frames, self.objects, self.hands, strict=True):
            out.append(Detections(
                source=OBJECT_SOURCE, frame=int(fi),
                boxes=np.array([o.box for o in objs], np.float64).reshape(-1, 4),
                scores=np.array([round(o.score, 4) for o in objs], np.float64),
                labels=tuple(o.label for o in objs), latency_s=lat,
                extra={"colors": [list(o.colors) for o in objs],
                       "appearance": [[round(float(v), 4) for v in o.appearance] for o in objs],
                       "class_p": [{k: round(v, 3) for k, v in sorted(
                           o.class_p.items(), key=lambda kv: -kv[1])[:3]} for o in objs],
                       "occluded": [bool(o.touches_hand) for o in objs], "step": "dense"}))
            out.append(Detections(source=HAND_SOURCE, frame=int(fi), boxes=hb,
                                  scores=np.full(len(hb), 0.95), labels=("hand",) * len(hb),
                                  latency_s=lat, extra={"step": "dense"}))
        return out


@lru_cache(maxsize=4)
def _stream_cached(path: str, mtime_ns: int, size: int, stride: int) -> SceneStream:
    import time
    del mtime_ns, size  # part of the cache key only
    t0 = time.perf_counter()
    clip = read_video(path, stride=stride)
    if clip.scale != 1.0:
        raise InstructionError(f"{path}: a rendered scene is at most 640 px wide, this one is "
                               f"{clip.size[0]} px")
    objs: list[tuple[SceneObject, ...]] = []
    hands = []
    for frame in clip.frames:
        det = detect_frame(frame, SceneParams())
        objs.append(inherit_classes(objs[-1] if objs else (), det.objects))
        hands.append(det.hand_boxes)
    info = VideoInfo(source="video", fps=clip.fps, size=clip.size, n_frames=clip.n_frames,
                     path=clip.path)
    return SceneStream(info=info, frames=clip.indices, objects=tuple(objs), hands=tuple(hands),
                       seconds=time.perf_counter() - t0)


def inherit_classes(prev: Sequence[SceneObject], cur: Sequence[SceneObject],
                    min_similarity: float = 0.7) -> tuple[SceneObject, ...]:
    """Regions a hand cuts keep the class of what they were a frame before.

    A region that borders a hand shows only part of its object, so its outline says little of
    its class. If a region of the previous frame looks like it (Bhattacharyya coefficient of the
    appearance histograms at least ``min_similarity``) and lies within one object size of it,
    the region takes that region's class probabilities and label (which may be inherited in
    turn, back to the last frame the object was seen whole).
    """
    out = []
    for o in cur:
        if not o.touches_hand or not prev:
            out.append(o)
            continue
        size = max(float(box_size(o.box).max()), 1.0)
        best, bp = 0.0, None
        for q in prev:
            sim = float(np.sqrt(o.appearance * q.appearance).sum())
            d = float(np.linalg.norm(box_centre(o.box) - box_centre(q.box)))
            qsize = max(float(box_size(q.box).max()), 1.0)
            if sim >= min_similarity and d <= max(size, qsize) and sim > best:
                best, bp = sim, q
        out.append(o if bp is None else replace(o, label=bp.label, class_p=bp.class_p))
    return tuple(out)


def scene_stream(video: str | os.PathLike[str], stride: int = 1) -> SceneStream:
    """The detector over a video file (cached in this process by path, mtime and size)."""
    st = os.stat(video)
    return _stream_cached(str(video), st.st_mtime_ns, st.st_size, stride)


def instruction_of(scene_json: str | os.PathLike[str], query_index: int) -> str:
    """``queries[query_index].instruction`` of a scene script, and nothing else of it."""
    p = Path(scene_json)
    try:
        d = json.loads(p.read_text(encoding="utf-8"))
    except (OSError, json.JSONDecodeError) as e:
        raise InstructionError(f"{p}: cannot read the scene script: {e}") from None
    qs = d.get("queries") if isinstance(d, dict) else None
    if not isinstance(qs, list) or not 0 <= query_index < len(qs):
        raise InstructionError(f"{p}: $.queries[{query_index}]: no such query")
    text = qs[query_index].get("instruction") if isinstance(qs[query_index], dict) else None
    if not isinstance(text, str) or not text.strip():
        raise InstructionError(f"{p}: $.queries[{query_index}].instruction: expected a string")
    return text


def scene_log(scene_dir: str | os.PathLike[str], query_index: int
              ) -> tuple[VideoInfo, list[Any]]:
    """The ``opencv`` source's records for query ``query_index`` of a rendered scene folder:
    the pipeline's calls (first) and the detector stream."""
    d = Path(scene_dir)
    stream = scene_stream(d / "video.mp4")
    text = instruction_of(d / "scene.json", query_index)
    return stream.info, [*pipeline_calls(stream, text), *stream.records()]


# ------------------------------------------------------------------------------------------
# Event localizer
# ------------------------------------------------------------------------------------------

@dataclass(frozen=True, slots=True)
class Interaction:
    """A run of frames with a hand in view, and what it did.

    ``start``/``end`` are clip frames (inclusive); ``touched`` maps the index of a region of the
    frame before the interaction to how many frames a hand box overlapped it; ``change`` is the
    change score of each such region (px moved over its size, 1 for vanished), ``appeared`` the
    regions of the frame after that match nothing before.
    """

    start: int
    end: int
    before: int  # processed-frame index of the last hand-free frame before (or the first)
    after: int  # processed-frame index of the first hand-free frame after (or the last)
    changes: tuple[tuple[int, float, str], ...]  # (region index in `before`, score, what)
    appeared: tuple[int, ...]  # region indices in `after`


def _match(o: SceneObject, cands: Sequence[SceneObject]) -> tuple[int, float]:
    """Index of the region of ``cands`` most like ``o`` (class, appearance, place), and the
    distance of its centre from ``o``'s in units of ``o``'s size; (-1, inf) for none."""
    best, bi, bd = -1.0, -1, math.inf
    size = float(box_size(o.box).max())
    for i, c in enumerate(cands):
        app = float(np.sqrt(o.appearance * c.appearance).sum())
        same = sum(min(o.class_p[k], c.class_p[k]) for k in o.class_p)
        d = float(np.linalg.norm(box_centre(o.box) - box_centre(c.box))) / max(size, 1.0)
        s = app * (0.5 + same) * math.exp(-0.1 * d)
        if s > best:
            best, bi, bd = s, i, d
    if best < 0.35:
        return -1, math.inf
    return bi, bd


def interactions(stream: SceneStream, max_gap: int = 3) -> list[Interaction]:
    """Runs of processed frames with a hand box, joined over gaps of ``max_gap`` frames, and
    the change of the table between the hand-free frames around each."""
    has = np.array([len(h) > 0 for h in stream.hands])
    runs: list[list[int]] = []
    for i in np.flatnonzero(has):
        if runs and i - runs[-1][1] <= max_gap + 1:
            runs[-1][1] = int(i)
        else:
            runs.append([int(i), int(i)])
    out = []
    T = len(stream.frames)
    for a, b in runs:
        before = max(a - 1, 0)
        after = min(b + 1, T - 1)
        ob, oa = stream.objects[before], stream.objects[after]
        changes: list[tuple[int, float, str]] = []
        used = set()
        for oi, o in enumerate(ob):
            j, dist = _match(o, oa)
            if j < 0 or dist > 1.5 and box_iou(o.box, oa[j].box) < 0.1:
                changes.append((oi, 1.0, "vanished"))
                continue
            used.add(j)
            if dist > 0.15:
                changes.append((oi, min(1.0, dist), "moved"))
        appeared = tuple(j for j in range(len(oa)) if j not in used
                         and all(box_iou(oa[j].box, o.box) < 0.5 for o in ob))
        out.append(Interaction(start=int(stream.frames[a]), end=int(stream.frames[b]),
                               before=before, after=after, changes=tuple(changes),
                               appeared=appeared))
    return out


def _class_fit(o: SceneObject, cls: str | None) -> float:
    if cls is None:
        return 1.0
    return max(o.class_p.get(cls, 0.0), 0.02)


def localize_event(stream: SceneStream, query: Query) -> tuple[float, Interaction] | None:
    """The event the query asks about, as (seconds, interaction), or None with no interaction.

    Each interaction scores ``max`` over its changed regions of ``change x class fit`` (the
    query's class word against the region's class probabilities; a receiver-role query counts the
    regions that appeared or stayed next to the change), plus a small share for any change at
    all; an ordinal ("first", "last") picks among the interactions with any change, otherwise the
    best-scoring one (the later on ties, since a person's last action is the usual referent).
    The answer is the interaction's middle second.
    """
    inter = interactions(stream)
    if not inter:
        return None
    cls = query.object_class
    scores = []
    for it in inter:
        ob = stream.objects[it.before]
        oa = stream.objects[it.after]
        s = 0.05 * len(it.changes) + 0.05 * len(it.appeared)
        for i, c, _ in it.changes:
            s = max(s, c * _class_fit(ob[i], cls))
        for j in it.appeared:
            s = max(s, 0.8 * _class_fit(oa[j], cls))
        if query.role == "target" and cls is not None:
            # the receiver does not move: a matching region beside what changed
            for i, c, _ in it.changes:
                for o in oa:
                    gap = _box_gap(o.box, ob[i].box)
                    if gap < 40:
                        s = max(s, 0.7 * c * _class_fit(o, cls))
        scores.append(s)
    sc = np.array(scores)
    active = [k for k, it in enumerate(inter) if it.changes or it.appeared] or list(
        range(len(inter)))
    if query.ordinal is not None and query.ordinal != 0:
        n = query.ordinal
        k = active[min(n - 1, len(active) - 1)] if n > 0 else active[max(n, -len(active))]
    else:
        k = int(max(range(len(inter)), key=lambda i: (round(cast(float, sc[i]), 3), i)))
    it = inter[k]
    fps = stream.info.fps
    return (it.start + it.end) / 2.0 / fps, it


def _box_gap(a: Sequence[float], b: Sequence[float]) -> float:
    dx = max(a[0] - b[2], b[0] - a[2], 0.0)
    dy = max(a[1] - b[3], b[1] - a[3], 0.0)
    return float(math.hypot(dx, dy))


# ------------------------------------------------------------------------------------------
# Tracker
# ------------------------------------------------------------------------------------------

def track_object(stream: SceneStream, start_frame: int, box: Sequence[float],
                 step: int = _TRACK_STEP) -> Track:
    """A single-object run from ``box`` at clip frame ``start_frame`` to the end, every ``step``-th
    frame: the region of each frame most like the object's last sighting (appearance, class,
    overlap, distance); ``None`` where no region is like it (hidden, or under a hand)."""
    idx = {int(f): i for i, f in enumerate(stream.frames)}
    k0 = idx.get(int(start_frame))
    if k0 is None:
        k0 = int(np.searchsorted(stream.frames, start_frame))
    objs0 = stream.objects[min(k0, len(stream.objects) - 1)]
    ref = max(objs0, key=lambda o: box_iou(o.box, box), default=None)
    if ref is None or box_iou(ref.box, box) < 0.3:
        ref = None
    last_box = [float(v) for v in box]
    frames = list(range(int(start_frame), stream.info.n_frames, step))
    boxes: list[list[float] | None] = []
    scores: list[float] = []
    for f in frames:
        k = idx.get(f)
        if k is None:
            k = min(int(np.searchsorted(stream.frames, f)), len(stream.frames) - 1)
        cands = stream.objects[k]
        best, bo = 0.0, None
        for o in cands:
            ov = box_iou(o.box, last_box)
            if ref is not None:
                app = float(np.sqrt(ref.appearance * o.appearance).sum())
                same = sum(min(ref.class_p[c], o.class_p[c]) for c in ref.class_p)
            else:
                app, same = 0.7, 0.5
            size = max(float(box_size(last_box).max()), 1.0)
            d = float(np.linalg.norm(box_centre(o.box) - box_centre(last_box))) / size
            s = app * (0.4 + same) * (0.3 + ov) * math.exp(-0.7 * d)
            if s > best:
                best, bo = s, o
        if bo is not None and best >= 0.12:
            boxes.append(list(bo.box))
            scores.append(round(min(1.0, best), 4))
            last_box = list(bo.box)
            ref = bo if ref is None else ref
        else:
            boxes.append(None)
            scores.append(0.0)
    # the run's boxes are every 5th frame: a Track holds one box per frame, null in between
    start = frames[0] if frames else int(start_frame)
    n = (frames[-1] - start + 1) if frames else 0
    full: list[list[float] | None] = [None] * n
    sc = np.zeros(n)
    for f, b, s in zip(frames, boxes, scores, strict=True):
        full[f - start] = b
        sc[f - start] = s
    arr = np.array([b if b is not None else [np.nan] * 4 for b in full], np.float64).reshape(-1, 4)
    return Track(source=TRACKER_SOURCE, start_frame=start, boxes=arr, scores=sc,
                 extra={"step": "track", "every": step})


# ------------------------------------------------------------------------------------------
# The pipeline's calls
# ------------------------------------------------------------------------------------------

def _hand_touch(stream: SceneStream, k0: int, k1: int, box: Sequence[float]) -> float:
    """Frames of processed indices k0..k1 in which a hand box overlaps ``box``."""
    n = 0.0
    for k in range(max(k0, 0), min(k1, len(stream.hands) - 1) + 1):
        for hb in stream.hands[k]:
            n += box_iou(hb, box) > 0.0 or _box_gap(hb, box) < 5
    return n


def pipeline_calls(stream: SceneStream, instruction: str) -> list[Any]:
    """The G2TR pipeline's calls over the detector stream; see the module docstring."""
    q = parse_instruction(instruction)
    info = stream.info
    fps = info.fps
    out: list[Any] = [Parse(source=PARSER_SOURCE, instruction=instruction,
                            temporal_question=q.temporal_question,
                            object_question=f"where is the {q.object_class or 'object'}?",
                            action="give", extra={"step": "parse"})]
    word = q.object_class or "object"
    ev = localize_event(stream, q) if q.verb is not None else None
    if ev is not None:
        out.append(EventTime(source=LOCALIZER_SOURCE, question=q.temporal_question,
                             seconds=round(ev[0], 2), extra={"step": "event_time"}))
        k = int(math.floor(ev[0]))
        lo = max(0, (k - 1) * int(round(fps)) + 1)
        hi = min(info.n_frames - 1, lo + 2 * int(round(fps)))
        interval = list(range(lo + 3, hi + 1, 4))[:15] or [hi]
    else:
        # no event asked: the object as it is now, from the last frames
        interval = [max(0, info.n_frames - 1 - 4 * i) for i in range(15)][::-1]
    idx = {int(f): i for i, f in enumerate(stream.frames)}
    chosen: tuple[int, list[float]] | None = None
    for f in reversed(interval[-11:]):
        k = idx.get(f, min(int(np.searchsorted(stream.frames, f)), len(stream.frames) - 1))
        fr = int(stream.frames[k])
        phrase = " ".join([*[a for a in q.attributes if a not in ("left", "right")], word])
        det = ground_objects(stream.objects[k], phrase, frame_index=fr)
        det = Detections(source=det.source, frame=det.frame, boxes=det.boxes, scores=det.scores,
                         labels=det.labels, phrase=word,
                         extra={**det.extra, "step": "grounding", "asked": phrase})
        out.append(det)
        kept = [i for i, (lab, s) in enumerate(zip(det.labels, det.scores, strict=True))
                if lab == word and s >= _SCORE_MIN]
        if not kept:
            continue
        if len(kept) == 1:
            chosen = (fr, [float(v) for v in det.boxes[kept[0]]])
            break
        opts = det.boxes[kept]
        k0 = idx.get(interval[0], 0)
        if "left" in q.attributes or "right" in q.attributes:
            xs = box_centre(opts)[:, 0]
            c = int(np.argmin(xs) if "left" in q.attributes else np.argmax(xs))
        else:
            touch = [_hand_touch(stream, k0, k, b) for b in opts]
            c = int(np.argmax(touch)) if max(touch) > 0 else 0
        out.append(Choice(source=CHOOSER_SOURCE, frame=fr,
                          question=f"which object is the {word}?", options=opts, chosen=c,
                          extra={"step": "choice"}))
        chosen = (fr, [float(v) for v in opts[c]])
        break
    if chosen is None:
        return out
    fr, box = chosen
    for _ in range(3):
        tr = track_object(stream, fr, box)
        out.append(tr)
        if tr.visible[-1] if len(tr.visible) else False:
            break
        vis = np.flatnonzero(tr.visible)
        if len(vis) == 0:
            break
        lost_at = tr.start_frame + int(vis[-1])
        last = tr.boxes[vis[-1]]
        # what covers its last box once it is gone: the occluder the VLM would name
        after = [k for k, f in enumerate(stream.frames) if f > lost_at + _TRACK_STEP
                 and not any(box_iou(h, last) > 0 or _box_gap(h, last) < 5
                             for h in stream.hands[k])]
        if not after:
            break
        ka = after[0]
        cover = max(stream.objects[ka], key=lambda o: box_iou(o.box, last), default=None)
        if cover is None or box_iou(cover.box, last) <= 0.0:
            break
        fr = int(stream.frames[ka])
        out.append(Occluder(source=CHOOSER_SOURCE, frame=fr,
                            question=f"where did the {word} go?",
                            box=cast("tuple[float, float, float, float]", tuple(cover.box)),
                            extra={"step": "occluder"}))
        box = list(cover.box)
    return out
