"""The oracle source: the truth of a scene as observations, without noise.

It answers every call of the G2TR pipeline the way a perfect model would (the queried event's
time, the target's class, a phrase detection and a choice at the event's last frame, a tracker
run of the target to the end, null while it is hidden, and an ``occluder`` answer naming its
holder when the run ends hidden, then the holder's run) and adds a detector stream of every
visible object with its true class. It is the ceiling of every method.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np

from g2tr_belief.observations import (
    Choice,
    ClassAnswer,
    Detections,
    EventTime,
    Occluder,
    Parse,
    Track,
    VideoInfo,
)
from g2tr_belief.query import Query, parse_instruction

from .queried import STEP, plural_events, queried_event, temporal_question
from .truth import SceneTruth, load_truth

__all__ = ["OracleConfig", "oracle_records", "oracle_log", "video_info"]

SOURCE = "oracle"


@dataclass(frozen=True, slots=True)
class OracleConfig:
    """``dense_every``: frames between detector records; ``min_visible``: the least visible
    fraction at which an object counts as seen."""

    dense_every: int = 1
    min_visible: float = 0.05

    def __post_init__(self) -> None:
        if self.dense_every < 1:
            raise ValueError(f"dense_every: expected an integer >= 1, got {self.dense_every}")
        if not 0.0 <= self.min_visible < 1.0:
            raise ValueError(f"min_visible: expected a fraction in [0, 1), got {self.min_visible}")


def video_info(truth: SceneTruth, scene_dir: Path | None) -> VideoInfo:
    """The log's first line for a scene folder."""
    path = None
    if scene_dir is not None and (scene_dir / "video.mp4").exists():
        path = str(scene_dir / "video.mp4")
    return VideoInfo(source="video", fps=truth.fps, size=truth.size, n_frames=truth.n_frames,
                     path=path)


def _box(b: np.ndarray) -> tuple[float, float, float, float]:
    return (float(b[0]), float(b[1]), float(b[2]), float(b[3]))


def _track(truth: SceneTruth, obj: str, start: int, min_vis: float) -> Track:
    o = truth.objects[obj]
    seg = o.boxes[start:].copy()
    seg[o.visible[start:] < min_vis] = np.nan
    return Track(source=SOURCE, start_frame=start, boxes=seg,
                 extra={STEP: "track", "object": obj})


def oracle_records(truth: SceneTruth, query_index: int, *, query: Query | None = None,
                   config: OracleConfig = OracleConfig()) -> list:
    """The oracle's observations for one query of a scene (no video line).

    Parameters
    ----------
    truth : the scene's ground truth.
    query_index : which of ``truth.queries``.
    query : the parsed instruction; the rule parser's when ``None``.

    Returns
    -------
    list of observation records, in the order the G2TR pipeline would make the calls, then the
    detector stream.
    """
    if not 0 <= query_index < len(truth.queries):
        raise ValueError(f"query index {query_index} out of range: the scene has "
                         f"{len(truth.queries)} queries")
    qt = truth.queries[query_index]
    q = query if query is not None else parse_instruction(qt.instruction)
    qe = queried_event(truth, qt, q)
    mv = config.min_visible
    ans = truth.objects[qt.answer]
    tq = temporal_question(q)
    recs: list = [
        Parse(source=SOURCE, instruction=qt.instruction, temporal_question=tq,
              object_question=f"the {q.object_class or 'object'}", action="pick",
              extra={STEP: "parse"}),
        *(EventTime(source=SOURCE, question=tq, seconds=round(e.seconds, 6), confidence=1.0,
                    extra={STEP: "event"})
          for e in ([e for _, e in plural_events(truth, qt, q)] if q.count is not None
                    else [qe])),
        ClassAnswer(source=SOURCE, question=f"Which object: {qt.instruction}?", label=ans.cls,
                    confidence=1.0, extra={STEP: "class"}),
    ]
    # The choice frame: the event's last frame, or the latest frame before it where the answer
    # is seen; when it is never seen by then, its carrier at the event's end stands for it.
    end = qe.event.end_frame if qe.event is not None else int(round(qe.seconds * truth.fps))
    end = min(max(end, 0), truth.current_frame)
    seen = np.flatnonzero(ans.visible[: end + 1] >= 0.5)
    if len(seen):
        frame, target = int(seen[-1]), ans.id
    else:
        frame, target = end, truth.carrier_at(ans.id, end)
    tcls = truth.objects[target].cls
    same = [o for o in truth.objects.values() if o.cls == tcls and o.visible[frame] >= mv]
    if truth.objects[target].visible[frame] >= mv and same:
        boxes = np.array([o.boxes[frame] for o in same])
        recs.append(Detections(source=SOURCE, frame=frame, boxes=boxes, scores=np.ones(len(same)),
                               labels=tuple(tcls for _ in same), phrase=tcls,
                               extra={STEP: "ground"}))
        recs.append(Choice(source=SOURCE, frame=frame, question=f"Which is the {tcls}? "
                           f"({qt.instruction})", options=boxes,
                           chosen=[o.id for o in same].index(target), confidence=1.0,
                           extra={STEP: "choose"}))
    # Track the target; each time a run ends hidden, name the holder and track it.
    obj, start = target, frame
    for _ in range(len(truth.objects)):
        tr = _track(truth, obj, start, mv)
        recs.append(tr)
        if tr.visible[-1]:
            break
        vis = np.flatnonzero(tr.visible)
        h = start + (int(vis[-1]) + 1 if len(vis) else 0)
        holder = truth.carrier_at(obj, h)
        if holder == obj:
            holder = truth.carrier_at(obj, truth.current_frame)
        if holder == obj:
            break  # hidden in place: no holder to name
        recs.append(Occluder(source=SOURCE, frame=h,
                             question=f"Where did the {truth.objects[obj].cls} go? Give the "
                             f"object that partially or completely hid it.",
                             box=_box(truth.objects[holder].boxes[h]), confidence=1.0,
                             extra={STEP: "occluder", "label": truth.objects[holder].cls}))
        obj, start = holder, h
    for f in range(0, truth.n_frames, config.dense_every):
        seen_o = [o for o in truth.objects.values() if o.visible[f] >= mv]
        recs.append(Detections(source=SOURCE, frame=f,
                               boxes=np.array([o.boxes[f] for o in seen_o]).reshape(-1, 4),
                               scores=np.array([min(1.0, float(o.visible[f])) for o in seen_o]),
                               labels=tuple(o.cls for o in seen_o), extra={STEP: "dense"}))
    return recs


def oracle_log(scene_dir: str | Path, query_index: int,
               config: OracleConfig = OracleConfig()) -> tuple[VideoInfo, list]:
    """``(video line, records)`` of the oracle for a rendered scene folder."""
    d = Path(scene_dir)
    truth = load_truth(d)
    return video_info(truth, d), oracle_records(truth, query_index, config=config)
