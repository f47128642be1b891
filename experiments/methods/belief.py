"""Our method: the belief over the whole log (``g2tr_belief.Belief``), as a method under
comparison beside G2TR and DTVG (``experiments.methods.g2tr``)."""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

from g2tr_belief.belief import Belief
from g2tr_belief.clarify import ClarifyAnswer, propose
from g2tr_belief.likelihoods import Cards
from g2tr_belief.observations import ObservationLog
from g2tr_belief.query import Query

__all__ = ["ground"]


def ground(log: ObservationLog, query: Query, video_path: str | None = None,
           cards: Cards | None = None,
           clarified: Sequence[ClarifyAnswer] = ()) -> dict[str, Any]:
    """The ``g2tr ground --json`` object of the belief built from ``log`` (with ``cards``, else
    the default likelihood cards) for ``query``, plus ``dropped_records``, plus ``clarify`` (the
    question for the person and its options) when one is worth asking (:mod:`g2tr_belief.clarify`).
    ``clarified``: the person's answers so far, taken as evidence."""
    b = Belief.from_log(log, cards, video_path=video_path)
    post = b.posterior(query, clarified)
    out = post.to_dict()
    out["dropped_records"] = len(log.dropped)
    c = propose(post, b.track_views())
    if c is not None:
        out["clarify"] = c.to_dict()
    return out
