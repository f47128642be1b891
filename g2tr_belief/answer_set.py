"""The answer of a plural request: a set of objects, each with its membership, and the set's
probability (built by :mod:`g2tr_belief.plural`, carried by :class:`~g2tr_belief.posterior.
Posterior`)."""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass

__all__ = ["Member", "AnswerSet"]


@dataclass(frozen=True, slots=True)
class Member:
    """One object of the answer set: ``id`` (``"t<track>"``), membership ``p``, its ``box`` at the
    answer frame (``None`` when its carrier left the view) and that ``carrier``."""

    id: str
    p: float
    box: tuple[float, float, float, float] | None
    carrier: str | None

    def to_dict(self) -> dict[str, object]:
        return {"id": self.id, "box": None if self.box is None else list(self.box), "p": self.p}


@dataclass(frozen=True, slots=True)
class AnswerSet:
    """The most probable set of objects of a plural request.

    Attributes
    ----------
    count : the request's ``Query.count`` (``"all"`` or ``k``).
    members : the set, most probable member first.
    p : probability that the wanted objects are exactly ``members``: ``p_raw`` through the
        calibration map (:func:`g2tr_belief.plural.calibrated`).
    membership : track id -> ``m_j`` for every track (fragments not merged).
    p_raw : that probability under the membership model (:mod:`g2tr_belief.plural`), before
        the map; ``None`` when not given.
    """

    count: int | str
    members: tuple[Member, ...]
    p: float
    membership: Mapping[int, float]
    p_raw: float | None = None

    def to_dicts(self) -> list[dict[str, object]]:
        """The ``answers`` list of ``g2tr ground --json``."""
        return [m.to_dict() for m in self.members]
