"""Methods under comparison. Each is ``ground(log, query, video_path=None) -> dict`` returning the
``g2tr ground --json`` object of CONTRACT.md §4."""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

from g2tr_belief.observations import ObservationLog
from g2tr_belief.query import Query

from . import g2tr

__all__ = ["Method", "METHODS", "get_method", "register"]

Method = Callable[[ObservationLog, Query, "str | None"], dict[str, Any]]

#: Name -> method. Other modules add theirs with :func:`register`.
METHODS: dict[str, Method] = {"g2tr": g2tr.ground, "dtvg": g2tr.ground_dtvg}


def register(name: str, method: Method) -> None:
    """Add a method under ``name`` (a ValueError if the name is taken by another function)."""
    if name in METHODS and METHODS[name] is not method:
        raise ValueError(f"method {name!r} is already registered")
    METHODS[name] = method


def get_method(name: str) -> Method:
    """The method called ``name``; a ValueError naming the known ones otherwise."""
    try:
        return METHODS[name]
    except KeyError:
        raise ValueError(f"unknown method {name!r} (known: {', '.join(sorted(METHODS))})") \
            from None
