"""Methods under comparison: ``belief`` (ours, :mod:`.belief`), ``g2tr`` and ``dtvg``
(:mod:`.g2tr`). Each is ``ground(log, query, video_path=None) -> dict`` returning the
``g2tr ground --json`` object of CONTRACT.md §4; a method may take ``cards`` (likelihood cards)
too. They are found by name through :mod:`experiments.registry` (entry-point group
``g2tr_belief.methods``)."""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

from g2tr_belief.observations import ObservationLog
from g2tr_belief.query import Query

__all__ = ["Method"]

Method = Callable[[ObservationLog, Query, "str | None"], dict[str, Any]]
