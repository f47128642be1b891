"""Our method: the belief over the whole log (``g2tr_belief.Belief``), as a method under
comparison beside G2TR and DTVG (``experiments.methods.g2tr``)."""

from __future__ import annotations

from typing import Any

from g2tr_belief.belief import Belief
from g2tr_belief.likelihoods import Cards
from g2tr_belief.observations import ObservationLog
from g2tr_belief.query import Query

__all__ = ["ground"]


def ground(log: ObservationLog, query: Query, video_path: str | None = None,
           cards: Cards | None = None) -> dict[str, Any]:
    """The ``g2tr ground --json`` object of the belief built from ``log`` (with ``cards``, else
    the default likelihood cards) for ``query``, plus ``dropped_records``."""
    b = Belief.from_log(log, cards, video_path=video_path)
    out = b.posterior(query).to_dict()
    out["dropped_records"] = len(log.dropped)
    return out
