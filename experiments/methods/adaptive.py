"""``belief-adaptive``: the belief asking for model calls on demand (:mod:`g2tr_belief.active`).

Over a recorded log the asker is :class:`~g2tr_belief.active.RecordedAsker`: the query loop asks
its questions (the detector stream first, then by expected gain per second) and gets only what
the log holds, so the answer rests on the calls it chose and the ``model_s`` they cost. With the
simulated models answering on demand it is the study :mod:`experiments.adaptive`.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from g2tr_belief.active import AdaptiveParams, RecordedAsker, ask_until
from g2tr_belief.likelihoods import Cards
from g2tr_belief.observations import ObservationLog
from g2tr_belief.query import Query

__all__ = ["ground", "ground_on_demand", "DEFAULT"]

#: The row of the study: stop at MAP p >= 0.9 or 17 model s (40% of G2TR's 42.5 s a query).
DEFAULT = AdaptiveParams(threshold=0.9, budget_s=17.0)


def ground(log: ObservationLog, query: Query, video_path: str | None = None,
           cards: Cards | None = None, params: AdaptiveParams | None = None) -> dict[str, Any]:
    """The ``g2tr ground --json`` object of the query loop over ``log``, plus ``calls`` (each
    question, why it was asked, its latency), ``model_s``, ``stopped`` and ``dropped_records``.
    ``video_path`` is not used (a recorded log has the detector's answers already)."""
    res = ask_until(RecordedAsker(log), log.video, query, cards=cards,
                    params=params or DEFAULT, source_of=None)
    out = res.to_dict()
    out["dropped_records"] = len(log.dropped)
    return out


def ground_on_demand(truth: Any, qi: int, rng: np.random.Generator, query: Query,
                     params: AdaptiveParams | None = None, noise_cards: Any = None) -> Any:
    """The query loop with the simulated models answering on demand
    (:class:`models.ondemand.SimulatedAsker` over ``truth``'s query ``qi``, drawing from
    ``rng``; ``noise_cards`` the models' cards, ``models/cards`` by default), with the engine
    cards derived from the noise cards: the :class:`~g2tr_belief.active.AdaptiveResult`."""
    from models.engine_cards import engine_cards
    from models.ondemand import SimulatedAsker
    from models.oracle import video_info

    kw = {} if noise_cards is None else {"cards": noise_cards}
    asker = SimulatedAsker(truth, qi, rng, query=query, **kw)
    return ask_until(asker, video_info(truth, None), query, cards=engine_cards(),
                     params=params or DEFAULT)
