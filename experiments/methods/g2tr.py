"""The published baselines as methods over an observation log: G2TR as its authors run it, and DTVG.

Both take the same inputs as every method (the log, the parsed query, optionally the video) and
return the ``g2tr ground --json`` object of CONTRACT.md §4. Neither keeps a posterior: each
trusts every answer it is given, so its one candidate gets ``p = 1.0`` (the probability the
method itself acts on; it is not calibrated, and a method that abstains gets no candidate).

G2TR (``ground``) replays the authors' pipeline over the log: the event second is the first
integer of the localizer's reply; the answer is the box of the last tracked frame of SAM 2's run
from the chosen box; when that run ends without a mask, the occluder re-prompt's container and
its run take over, as many times as the log holds. A run that ends hidden with nothing after it,
or a grounding step that ended in an unparsed "NO", is a failure (``box: null``).

DTVG (``ground_dtvg``) takes the phrase grounder's box for the video-LLM's description on the
last frame. RTVG (``ground_rtvg``) takes the same grounder's box for the description its
conversation ended on: the video-LLM describes, a VLM shown the last frame answers "YES" when the
description picks out one object or asks a follow-up question, which goes back into the
video-LLM's prompt, at most 7 rounds (``src/baselines/baseline_1/src/core/validator.py``).
"""

from __future__ import annotations

import math
import re
from typing import Any

from g2tr_belief.observations import (
    Choice,
    Detections,
    EventTime,
    ObservationLog,
    Occluder,
    Track,
)
from g2tr_belief.query import Query

__all__ = ["ground", "ground_dtvg", "ground_rtvg", "grounded_prompt", "pipeline_records",
           "MethodInputError", "SCORE_THRESHOLD", "NOT_PIPELINE"]

#: Grounding DINO's score threshold in the authors' code (``options_generator.dino``).
SCORE_THRESHOLD = 0.2
#: Steps of a simulated log that are not G2TR's calls: the detector stream and the
#: description baselines' calls.
NOT_PIPELINE = ("dense", "dtvg", "rtvg", "rtvg_describe", "rtvg_validate")


class MethodInputError(ValueError):
    """The log lacks what the method needs: names the log and the missing call."""


def pipeline_records(log: ObservationLog) -> list[Any]:
    """The G2TR calls of a log: records tagged with a pipeline step, else every record but a
    detector stream (detections without a phrase)."""
    recs = list(log.records)
    if any("step" in r.extra for r in recs):
        return [r for r in recs if r.extra.get("step") not in NOT_PIPELINE]
    return [r for r in recs if not (isinstance(r, Detections) and r.phrase is None)]


_pipeline = pipeline_records


def _event_seconds(recs: list[Any]) -> int | None:
    ev = next((r for r in recs if isinstance(r, EventTime)), None)
    if ev is None:
        return None
    # the code keeps the first integer of the reply: "4.5 s" -> 4
    m = re.search(r"\d+", f"{ev.seconds:.6f}")
    return int(m.group(0)) if m else int(math.floor(ev.seconds))


def _box(b: Any) -> list[float]:
    return [float(x) for x in b]


def _grounded_box(recs: list[Any]) -> tuple[int, list[float]] | None:
    """The prompt G2TR would give SAM 2 from its last grounding: the choice, else the one box
    kept by the label/score filter."""
    for r in reversed(recs):
        if isinstance(r, Choice):
            return r.frame, _box(r.options[r.chosen])
        if isinstance(r, Detections) and r.phrase is not None:
            word = r.phrase.lower()
            kept = [b for b, s, lab in zip(r.boxes, r.scores, r.labels, strict=True)
                    if lab.lower() == word and s >= SCORE_THRESHOLD]
            if len(kept) == 1:
                return r.frame, _box(kept[0])
            return None
    return None


def grounded_prompt(log: ObservationLog) -> tuple[int, list[float]] | None:
    """G2TR's first grounding: the frame and box it prompts the tracker with (the recorded
    prompt of its first run, else the last grounding before that run); ``None`` where the
    pipeline had no box or ended on a "NO"."""
    recs = pipeline_records(log)
    first = next((i for i, r in enumerate(recs) if isinstance(r, Track)), None)
    if first is not None:
        tr: Track = recs[first]
        pb = tr.extra.get("prompt_box")
        if pb is not None:
            return (None if not any(float(x) for x in pb)
                    else (tr.start_frame, [float(x) for x in pb]))
        return _grounded_box(recs[:first])
    return _grounded_box(recs)


def _answer(log: ObservationLog, box: list[float] | None, event_s: int | None,
            **extra: Any) -> dict[str, Any]:
    cands = [] if box is None else [{"id": "answer", "p": 1.0, "box": box, "carrier": None}]
    return {"frame": log.video.current_frame, "box": box, "p": 1.0 if box is not None else 0.0,
            "candidates": cands, "event_seconds": event_s, **extra}


def ground(log: ObservationLog, query: Query, video_path: str | None = None) -> dict[str, Any]:
    """G2TR as published, over ``log``. ``query`` and ``video_path`` are not used: the pipeline's
    own parse is in the log, and it never looks at the pixels itself."""
    recs = _pipeline(log)
    event_s = _event_seconds(recs)
    tracks = [i for i, r in enumerate(recs) if isinstance(r, Track)]
    if not tracks:
        g = _grounded_box(recs)
        return _answer(log, None if g is None else g[1], event_s, method="g2tr",
                       tracked_frame=None if g is None else g[0])
    i = tracks[0]
    rounds = 0
    while True:
        tr: Track = recs[i]
        if tr.visible[-1]:
            box = _box(tr.boxes[-1])
            return _answer(log, box, event_s, method="g2tr", tracked_frame=tr.end_frame - 1,
                           occluder_rounds=rounds)
        occ = next((j for j in range(i + 1, len(recs)) if isinstance(recs[j], Occluder)), None)
        nxt = next((j for j in range(i + 1, len(recs)) if isinstance(recs[j], Track)), None)
        if occ is None or nxt is None or nxt < occ:
            return _answer(log, None, event_s, method="g2tr", tracked_frame=None,
                           occluder_rounds=rounds)
        i, rounds = nxt, rounds + 1


def ground_dtvg(log: ObservationLog, query: Query,
                video_path: str | None = None) -> dict[str, Any]:
    """DTVG: the description grounder's box on the last frame.

    Raises
    ------
    MethodInputError
        when the log has no description-grounding call (step ``dtvg``).
    """
    d = next((r for r in log.records if isinstance(r, Detections) and
              r.extra.get("step") == "dtvg"), None)
    if d is None:
        raise MethodInputError(f"{log.path or '<log>'}: no description-grounding call "
                               f"(a 'detections' record with step 'dtvg'): DTVG needs one")
    box = _box(d.boxes[0]) if len(d.boxes) else None
    return _answer(log, box, None, method="dtvg", description=d.phrase)


def ground_rtvg(log: ObservationLog, query: Query,
                video_path: str | None = None) -> dict[str, Any]:
    """RTVG: the description grounder's box on the last frame for the description the
    video-LLM / validator conversation ended on (step ``rtvg``).

    Raises
    ------
    MethodInputError
        when the log has no RTVG grounding call (a ``detections`` record with step ``rtvg``).
    """
    d = next((r for r in log.records if isinstance(r, Detections) and
              r.extra.get("step") == "rtvg"), None)
    if d is None:
        raise MethodInputError(f"{log.path or '<log>'}: no RTVG grounding call (a "
                               f"'detections' record with step 'rtvg'): RTVG needs one")
    rounds = sum(1 for r in log.records if r.extra.get("step") == "rtvg_validate")
    box = _box(d.boxes[0]) if len(d.boxes) else None
    return _answer(log, box, None, method="rtvg", description=d.phrase, rounds=rounds)
