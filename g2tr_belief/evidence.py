"""The answers that are evidence rather than tracker input, and what they say.

:class:`EvidenceStore` keeps the frame-free answers (event times, class answers, parses), the
framed answers that need the tracks to be read (choices, phrase detections, occluders) and the
hand boxes, and turns them into what the reasoning reads: the identity evidence with each
answer's noise card, the event-time log-likelihood over frames for a question, the occluder
boxes and the hand boxes per detector frame.
"""

from __future__ import annotations

import re
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, replace
from typing import Annotated

import numpy as np
from numpy.typing import NDArray

from .checkpoint import RECORD
from .event_time import time_loglik
from .identity import IdentityEvidence
from .likelihoods import Cards, EventTimeCard
from .observations import (
    Choice,
    ClassAnswer,
    Detections,
    EventTime,
    Observation,
    Occluder,
    Parse,
)
from .query import Query, Reading

__all__ = ["EvidenceState", "EvidenceStore"]


@dataclass(frozen=True, slots=True)
class EvidenceState:
    """What :class:`EvidenceStore` needs to resume (checkpoint fields, see checkpoint.py).

    Attributes
    ----------
    frame_free : event-time, class and parse answers, in arrival order.
    framed_evidence : choices, phrase detections and occluders, in arrival order.
    hands : frame -> hand boxes there, each ``[x1, y1, x2, y2]`` px.
    saw_hand_detector : a hand detector reported (a frame without hand boxes had no hand).
    """

    frame_free: tuple[Annotated[Observation, RECORD], ...]
    framed_evidence: tuple[Annotated[Observation, RECORD], ...]
    hands: Mapping[int, tuple[tuple[float, ...], ...]]
    saw_hand_detector: bool = False


#: A class question about what hid an object (G2TR's re-prompt: "Where did the ball go? Give
#: the object that partially or completely hid the ball ..."): its answer names the occluder.
#: Only the re-prompt's own wording: the class question quotes the instruction, which may well
#: say "covered" or "hidden" ("INTERACTION: cover OBJECT: cup (the cup I covered ...)").
_OCCLUDER_QUESTION = re.compile(r"^\s*where did\b.*\bgo\b|\bobject that (partially or "
                                r"completely )?hid\b", re.IGNORECASE)


def about_occluder(rec: ClassAnswer) -> bool:
    """Whether a class answer names the object that hid another (the re-prompt's question, or a
    record marked ``extra.step == "occluder_class"``), not the object the instruction asks
    for: it is no evidence of the asked object's class."""
    if rec.extra.get("step") == "occluder_class":
        return True
    return rec.extra.get("step") != "class" and bool(_OCCLUDER_QUESTION.search(rec.question))


class EvidenceStore:
    """Frame-free and framed evidence, and the hand boxes."""

    def __init__(self) -> None:
        self._frame_free: list[Observation] = []  # event_time, class, parse
        self._framed: list[Observation] = []  # choice, phrase detections, occluder
        self._hands: dict[int, list[list[float]]] = {}
        self._saw_hand_detector = False

    # ------------------------------------------------------------------ input
    def add(self, rec: Observation) -> bool:
        """Keep ``rec`` when it is evidence; ``False`` when it is not (plain detections, runs)."""
        if isinstance(rec, (EventTime, ClassAnswer, Parse)):
            self._frame_free.append(rec)
        elif isinstance(rec, (Choice, Occluder)) or \
                (isinstance(rec, Detections) and rec.phrase is not None):
            self._framed.append(rec)
        else:
            return False
        return True

    def add_hands(self, frame: int, boxes: Sequence[Sequence[float]], hand_detector: bool) -> None:
        """Hand boxes seen at ``frame``; ``hand_detector``: a hand detector looked at it."""
        if boxes:
            self._hands.setdefault(frame, []).extend([float(x) for x in b] for b in boxes)
        self._saw_hand_detector = self._saw_hand_detector or hand_detector

    # ------------------------------------------------------------------ what it says
    def identity(self, cards: Cards) -> IdentityEvidence:
        """Class answers, choices and phrase detections, each with its source's card."""
        return IdentityEvidence(
            class_answers=tuple((r, cards.for_source("class", r.source)) for r in self._frame_free
                                if isinstance(r, ClassAnswer) and not about_occluder(r)),
            choices=tuple((r, cards.for_source("choice", r.source)) for r in self._framed
                          if isinstance(r, Choice)),
            phrases=tuple((r, cards.for_source("detector", r.source)) for r in self._framed
                          if isinstance(r, Detections)))

    def question_for(self, q: Query) -> str | None:
        """The temporal question the event-time answers for ``q`` were asked: the parse's of the
        same instruction, else the query's own when answers to it exist, else ``None``."""
        for p in self._frame_free:
            if isinstance(p, Parse) and p.instruction.strip().lower() == q.instruction.strip().lower():
                return p.temporal_question
        return q.temporal_question if self._has_question(q.temporal_question) else None

    def readings_for(self, q: Query) -> tuple[Reading, ...]:
        """The weighted readings of ``q``: its own ``alternatives``, else those of a ``parse``
        record of the same instruction, else ``q`` alone (p = 1). A record's reading keeps
        ``q``'s attributes and relations and takes the record's verb, role, class word and
        ordinal (the class word of ``q`` where the reading names none)."""
        if q.alternatives:
            return q.alternatives
        key = q.instruction.strip().lower()
        for p in self._frame_free:
            if isinstance(p, Parse) and p.alternatives and p.instruction.strip().lower() == key:
                base = replace(q, alternatives=())
                return tuple(Reading(replace(base, verb=a.verb, role=a.role,
                                             object_class=a.object_class or q.object_class,
                                             ordinal=a.ordinal), a.p)
                             for a in p.alternatives)
        return q.readings

    def time_loglik(self, question: str | None, cards: Cards, fps: float,
                    n_frames: int) -> NDArray[np.float64] | None:
        """(n_frames,) log-likelihood of the event frame from the event-time answers to
        ``question`` (all answers when ``None``), or ``None`` without answers."""
        answers = self.time_answers(question, cards)
        if not answers:
            return None
        return time_loglik(answers, fps, n_frames)

    def time_answers(self, question: str | None,
                     cards: Cards) -> list[tuple[float, EventTimeCard]]:
        """``(seconds, card)`` of the event-time answers to ``question`` (all answers when
        ``None``; when several questions were asked and none is ``question``, those of the
        parse's temporal question)."""
        answers = [r for r in self._frame_free if isinstance(r, EventTime)]
        if question is not None:
            questions = {r.question for r in answers}
            if question in questions:
                answers = [r for r in answers if r.question == question]
            elif len(questions) > 1:
                # several questions and none is ours: use those of the parse's temporal question
                tq = {p.temporal_question for p in self._frame_free if isinstance(p, Parse)}
                answers = [r for r in answers if r.question in tq] or answers
        return [(r.seconds, cards.for_source("event_time", r.source)) for r in answers]

    def relation_time_logliks(self, q: Query, cards: Cards, fps: float,
                              n_frames: int) -> dict[int, NDArray[np.float64]]:
        """Relation index -> (n_frames,) event-time log-likelihood of the sub-query it refers
        to, for every relation whose sub-query's temporal question was answered."""
        out = {}
        for i, rel in enumerate(q.relations):
            if isinstance(rel.ref, Query) and self._has_question(rel.ref.temporal_question):
                ll = self.time_loglik(rel.ref.temporal_question, cards, fps, n_frames)
                if ll is not None:
                    out[i] = ll
        return out

    def _has_question(self, question: str) -> bool:
        return any(isinstance(r, EventTime) and r.question == question for r in self._frame_free)

    def occluders(self) -> list[tuple[int, NDArray[np.float64]]]:
        """``(frame, (4,) px box)`` of every occluder answer."""
        return [(r.frame, np.array(r.box)) for r in self._framed if isinstance(r, Occluder)]

    def hand_boxes(self) -> dict[int, NDArray[np.float64]]:
        """Frame -> (H, 4) px hand boxes, for the frames that had any."""
        return {f: np.array(v) for f, v in self._hands.items()}

    def hand_map(self, dense_frames: Sequence[int]) -> dict[int, NDArray[np.float64]] | None:
        """(H, 4) px hand boxes at every detector frame when a hand detector reported (an empty
        frame is a frame with no hand), else ``None``."""
        if not (self._hands or self._saw_hand_detector):
            return None
        return {f: np.array(self._hands.get(f, []), dtype=np.float64).reshape(-1, 4)
                for f in dense_frames}

    # ------------------------------------------------------------------ checkpoint
    def state(self) -> EvidenceState:
        return EvidenceState(frame_free=tuple(self._frame_free),
                             framed_evidence=tuple(self._framed),
                             hands={k: tuple(tuple(b) for b in v) for k, v in self._hands.items()},
                             saw_hand_detector=self._saw_hand_detector)

    def restore(self, s: EvidenceState) -> None:
        """Take the state ``s`` (on a fresh store)."""
        self._frame_free = list(s.frame_free)
        self._framed = list(s.framed_evidence)
        self._hands = {k: [list(b) for b in v] for k, v in s.hands.items()}
        self._saw_hand_detector = s.saw_hand_detector
