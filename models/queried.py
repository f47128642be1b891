"""Which event of a scene a query is about, from the truth: shared by the truth-reading sources.

A query names a verb, a role and an ordinal ("the cloth I wiped first"); the truth names the
answer object. The queried event is the event with a compatible verb in which the answer played
the role, picked by the ordinal; with no such event, the last event the answer took part in; with
none at all (a query such as "give me the ball"), no event, and the localizer is asked when the
object was last seen.
"""

from __future__ import annotations

from dataclasses import dataclass, replace

import numpy as np

from g2tr_belief.query import Query, parse_instruction

from .truth import EventTruth, QueryTruth, SceneTruth

__all__ = ["VERB_MATCHES", "QueriedEvent", "queried_event", "event_role_object",
           "temporal_question", "plural_events", "STEP"]

#: Extra key naming the pipeline step a record belongs to (a key readers may ignore).
STEP = "step"

#: Scene verbs (CONTRACT §1) an instruction's canonical verb (``g2tr_belief.query.VERBS``) can
#: refer to. "placed" covers every verb that sets an object down; "moved" every verb that moves it.
VERB_MATCHES: dict[str, frozenset[str]] = {
    "move": frozenset({"move", "push", "pick_place", "drop", "swap"}),
    "push": frozenset({"push", "move"}),
    "pick_place": frozenset({"pick_place", "move"}),
    "drop": frozenset({"drop"}),
    "wipe": frozenset({"wipe"}),
    "pour": frozenset({"pour"}),
    "put_in": frozenset({"put_in"}),
    "take_out": frozenset({"take_out"}),
    "cover": frozenset({"cover"}),
    "uncover": frozenset({"uncover"}),
    "stack": frozenset({"stack"}),
    "swap": frozenset({"swap"}),
    "place": frozenset({"pick_place", "move", "drop", "put_in", "stack", "push"}),
    "rotate": frozenset({"rotate"}),
    "replace": frozenset({"swap", "pick_place", "move"}),
    "hold": frozenset({"pick_place", "move", "pour", "wipe", "push", "drop"}),
    "near": frozenset({"pick_place", "move", "push"}),
}


@dataclass(frozen=True, slots=True)
class QueriedEvent:
    """The event a query is about (``None`` when it names none), and the time the localizer
    should answer, s: the event's middle, or the last second the answer object was seen."""

    event: EventTruth | None
    seconds: float
    query: Query


def event_role_object(ev: EventTruth, role: str) -> str:
    """The object of ``ev`` playing ``role`` (``"target"`` falls back to the object)."""
    return ev.target if role == "target" and ev.target is not None else ev.object


def temporal_question(q: Query) -> str:
    """The event localizer's question for ``q`` (G2TR's Temporal Parser, few-shot examples)."""
    if q.verb is not None:
        return q.temporal_question
    what = q.object_class or "object"
    return f"When was the {what} last seen? Give the exact timestamp."


def queried_event(truth: SceneTruth, qt: QueryTruth, query: Query | None = None) -> QueriedEvent:
    """Resolve the event ``qt`` is about, reading the truth (answer, events)."""
    q = query if query is not None else parse_instruction(qt.instruction)
    ev: EventTruth | None = None
    if qt.event is not None:
        ev = truth.events[qt.event]
    else:
        ans = qt.answer
        involved = [e for e in truth.events if ans in e.participants()]
        if q.verb is not None:
            verbs = VERB_MATCHES.get(q.verb, frozenset({q.verb}))
            with_verb = [e for e in truth.events if e.verb in verbs]
            in_role = [e for e in with_verb if event_role_object(e, q.role) == ans]
            taking_part = in_role or [e for e in with_verb if ans in e.participants()]
            if taking_part:
                ev = taking_part[-1]
                if q.ordinal is not None and q.ordinal > 0:
                    # "placed second": the k-th such event of the scene, if the answer is in it
                    ranked = in_role or taking_part
                    k = q.ordinal - 1
                    if k < len(with_verb) and with_verb[k] in taking_part:
                        ev = with_verb[k]
                    elif k < len(ranked):
                        ev = ranked[k]
        if ev is None and involved:
            ev = involved[-1]
    if ev is not None:
        return QueriedEvent(ev, (ev.start_frame + ev.end_frame + 1) / 2 / truth.fps, q)
    vis = np.flatnonzero(truth.objects[qt.answer].visible > 0.05)
    last = int(vis[-1]) if len(vis) else truth.current_frame
    return QueriedEvent(None, last / truth.fps, q)


def plural_events(truth: SceneTruth, qt: QueryTruth, query: Query | None = None
                  ) -> list[tuple[str, QueriedEvent]]:
    """The events a plural request is about: ``(member, its queried event)`` for each of its
    ``answers`` (the first answer's first), each event once; the query's own event when it has
    no ``answers``."""
    q = query if query is not None else parse_instruction(qt.instruction)
    members = list(qt.answers) or [qt.answer]
    if qt.answer in members:
        members.remove(qt.answer)
    out: list[tuple[str, QueriedEvent]] = []
    for m in [qt.answer, *members]:
        qe = queried_event(truth, replace(qt, answer=m, event=qt.event if m == qt.answer
                                          else None), q)
        if qe.event is None or all(o.event is not qe.event for _, o in out):
            out.append((m, qe))
    return out
