"""The simulated models answering on demand: the questions of :mod:`g2tr_belief.active`.

:class:`SimulatedAsker` answers each question from a scene's truth the way the models of the
G2TR pipeline would, with the noise and latency of their cards: it reuses the simulated source's
model answers (:mod:`models.simulated`: the localizer, the class answerer, the chooser, the
grounder, the tracker, the dense detector), so an answer on demand fails exactly as the same call
in the pipeline does. Expected latencies are the cards' means; each answer's latency is drawn
from its card. All randomness comes from the passed generator.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from g2tr_belief.active import (
    Answer,
    Choose,
    ClassOf,
    Detect,
    EventWhen,
    Ground,
    OccluderOf,
    Question,
    TrackFrom,
)
from g2tr_belief.geometry import box_iou
from g2tr_belief.observations import Choice, Detections, EventTime, Occluder, Track
from g2tr_belief.query import Query

from .cards import ModelCards, load_cards
from .queried import STEP
from .simulated import SimulatedConfig, _Sim
from .truth import SceneTruth

__all__ = ["SimulatedAsker"]


class SimulatedAsker:
    """Answers questions about query ``query_index`` of ``truth`` with the simulated models.

    Parameters
    ----------
    truth : the scene (only this answerer reads it; the belief sees the answers).
    query_index : which of ``truth.queries`` the models are asked about.
    rng : the only source of randomness.
    cards : the models' noise cards (``models/cards`` when ``None``).
    query : the parsed instruction (the rule parser's when ``None``).
    """

    def __init__(self, truth: SceneTruth, query_index: int, rng: np.random.Generator, *,
                 cards: ModelCards | None = None, query: Query | None = None) -> None:
        if not isinstance(rng, np.random.Generator):
            raise TypeError("rng: expected a numpy.random.Generator")
        self.cards = cards or load_cards()
        self._sim = _Sim(truth, query_index, self.cards, SimulatedConfig(), rng, query)
        self.truth = truth

    def expected_latency_s(self, q: Question) -> float | None:
        c = self.cards
        if isinstance(q, Detect):
            return c.grounder.dense_latency_s * len(q.frames)
        if isinstance(q, EventWhen):
            return c.event_localizer.latency_s
        if isinstance(q, ClassOf):
            return c.vlm.class_latency_s
        if isinstance(q, Choose):
            return c.vlm.choice_latency_s
        if isinstance(q, Ground):
            return c.grounder.latency_s
        if isinstance(q, TrackFrom):
            return c.tracker.latency_s
        if isinstance(q, OccluderOf):
            return c.vlm.occluder_latency_s + c.grounder.latency_s
        return None

    def _object_at(self, box: Any, frame: int) -> str | None:
        t = self.truth
        best = max(((box_iou(np.asarray(box, dtype=float), t.objects[o].boxes[frame]), o)
                    for o in self._sim.ids if t.objects[o].visible[frame] > 0.0),
                   default=(0.0, None))
        return best[1] if best[0] >= 0.5 else None

    def _new(self, start: int) -> tuple[Any, ...]:
        return tuple(self._sim.recs[start:])

    def ask(self, q: Question) -> Answer:
        s, c = self._sim, self.cards
        n0 = len(s.recs)
        if isinstance(q, Detect):
            s.dense([f for f in q.frames if 0 <= f < self.truth.n_frames])
            recs = self._new(n0)
            return Answer(recs, sum(float(r.latency_s or 0.0) for r in recs),
                          f"{sum(len(r.boxes) for r in recs)} boxes")
        if isinstance(q, EventWhen):
            k = s.localize()
            rec = EventTime(source=c.event_localizer.source, question=q.question,
                            seconds=float(k),
                            latency_s=s.lat(c.event_localizer.latency_s,
                                            c.event_localizer.latency_cv),
                            extra={STEP: "event", "reply": f"It happens at {k} seconds."})
            return Answer((rec,), float(rec.latency_s or 0.0), f"{k} s")
        if isinstance(q, ClassOf):
            word = s.ask(list(q.frames), False, "", None)
            recs = self._new(n0)
            return Answer(recs, sum(float(r.latency_s or 0.0) for r in recs), word)
        if isinstance(q, Choose):
            objs = [self._object_at(b, q.frame) for b in q.options]
            j = s.choose(objs, s.placed_at(s.intended(list(q.frames)), q.frame))
            lat = s.lat(c.vlm.choice_latency_s, c.vlm.latency_cv)
            if j is None:
                return Answer((), lat, "NO")
            ch = Choice(source=c.vlm.source, frame=q.frame,
                         question=f"Which object is it: {q.instruction}? Return the object "
                                  f"label number, or NO.",
                         options=np.array(q.options, dtype=float).reshape(-1, 4), chosen=j,
                         latency_s=lat, extra={STEP: "choose", "reply": f"Object {j + 1}",
                                               "shown": [int(min(q.frames)), int(max(q.frames))]})
            return Answer((ch,), lat, f"Object {j + 1}")
        if isinstance(q, Ground):
            raw = s.ground(q.phrase, q.frame)
            det = Detections(source=c.grounder.source, frame=q.frame,
                             boxes=np.array([d.box for d in raw]).reshape(-1, 4),
                             scores=np.array([d.score for d in raw]),
                             labels=tuple(d.label for d in raw), phrase=q.phrase,
                             latency_s=s.lat(c.grounder.latency_s, c.grounder.latency_cv),
                             extra={STEP: "ground"})
            return Answer((det,), float(det.latency_s or 0.0), f"{len(raw)} boxes")
        if isinstance(q, TrackFrom):
            frames, boxes, _on = s.track(np.asarray(q.box, dtype=float), q.frame)
            seq = np.full((frames[-1] - q.frame + 1, 4), np.nan)
            last = None
            fi = 0
            for f in range(q.frame, frames[-1] + 1):
                while fi < len(frames) and frames[fi] <= f:
                    last = boxes[fi]
                    fi += 1
                if last is not None:
                    seq[f - q.frame] = last
            run = Track(source=c.tracker.source, start_frame=q.frame, boxes=seq,
                        latency_s=s.lat(c.tracker.latency_s, c.tracker.latency_cv),
                        extra={STEP: "track", "stride": s.pipe.track_stride,
                               "sampled_frames": frames, "prompt_box": list(q.box)})
            return Answer((run,), float(run.latency_s or 0.0),
                          "masked at the end" if boxes[-1] is not None else "lost")
        if isinstance(q, OccluderOf):
            obj = self._object_at(q.box, q.frame)
            t = self.truth
            holder = None if obj is None else t.carrier_at(obj, t.current_frame)
            holder = None if holder == obj else holder
            lat = s.lat(c.vlm.occluder_latency_s, c.vlm.latency_cv) + \
                s.lat(c.grounder.latency_s, c.grounder.latency_cv)
            named = holder if holder is not None and \
                s.rng.random() < c.vlm.occluder_accuracy else None
            if named is None:
                pool = [o for o in s.ids if t.objects[o].container and o not in (holder, obj)
                        and t.objects[o].visible[q.frame] > 0.3]
                if not pool:
                    return Answer((), round(lat, 3), "NO")
                named = pool[int(s.rng.integers(len(pool)))]
            box = s.jitter(t.objects[named].boxes[q.frame], c.tracker.box_sigma_px)
            occ = Occluder(source=c.vlm.source, frame=q.frame,
                           question=f"Where did it go? (resolved by {c.grounder.source})",
                           box=tuple(float(x) for x in box),  # type: ignore[arg-type]
                           latency_s=round(lat, 3),
                           extra={STEP: "occluder", "label": t.objects[named].cls})
            return Answer((occ,), round(lat, 3), t.objects[named].cls)
        raise TypeError(f"not a question: {type(q).__name__}")

