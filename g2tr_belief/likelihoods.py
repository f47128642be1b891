"""Likelihood models of model answers, one per kind, with parameters from a card.

A *card* is a small JSON document describing how a model fails::

    {"event_time": {"sigma_s": 1.0, "outlier_p": 0.2},
     "choice": {"accuracy": 0.85},
     "detector": {"p_detect": 0.9, "clutter_per_frame": 0.2, "box_sigma_px": 4.0,
                  "label_accuracy": 0.9},
     "tracker": {"p_lost": 0.02, "p_switch": 0.01},
     "class": {"accuracy": 0.85},
     "occluder": {"accuracy": 0.8},
     "sources": {"cogvlm2-video": {"event_time": {"sigma_s": 1.5}}}}

Top-level sections are defaults for every source; ``sources`` overrides them per source name. All
functions return log-likelihoods (natural log) and are pure.
"""

from __future__ import annotations

import math
import os
from collections.abc import Mapping
from dataclasses import dataclass, field, fields
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray
from scipy.special import logsumexp

from .cards import CardError, build, count, number, probability
from .versioned import check_format, read_json

__all__ = [
    "CardError",
    "EventTimeCard",
    "ChoiceCard",
    "ClassCard",
    "DetectorCard",
    "TrackerCard",
    "OccluderCard",
    "Cards",
    "event_time_loglik",
    "choice_loglik",
    "label_loglik",
]


CARDS_FORMAT = "g2tr-cards/1"  # optional "format" key of a card file


def _card_error(reason: str, file: str | None, path: str | None) -> CardError:
    return CardError(reason, file=file, path=path)


@dataclass(frozen=True, slots=True)
class EventTimeCard:
    """An event localizer: answers are ``N(true, sigma_s)`` with prob. ``1 - outlier_p``, else
    uniform over the video."""

    sigma_s: float = number(1.0)
    outlier_p: float = probability(0.25)


@dataclass(frozen=True, slots=True)
class ChoiceCard:
    """A visual-prompt chooser: picks the target's option with prob. ``accuracy``, else one of the
    others uniformly.

    ``about_last_event``: for an instruction with no verb ("the green lemon"), the probability
    that the chooser answers about the wanted object's last interaction, as a pipeline that
    localises an event for every instruction and shows the chooser its frames does (G2TR):
    shown another interaction it means that one's object, shown none it picks at random. 0
    (the default): it knows the object wherever it sees it."""

    accuracy: float = probability(0.8)
    about_last_event: float = probability(0.0)


@dataclass(frozen=True, slots=True)
class ClassCard:
    """A class answerer: says the target's class with prob. ``accuracy``, else another word."""

    accuracy: float = probability(0.85)
    n_alternatives: int = count(15)


@dataclass(frozen=True, slots=True)
class DetectorCard:
    """A detector or phrase grounder."""

    p_detect: float = probability(0.9)
    clutter_per_frame: float = number(0.2)
    box_sigma_px: float = number(4.0)
    label_accuracy: float = probability(0.9)
    n_labels: int = count(15)
    referring_accuracy: float = probability(0.5)  # a referring expression's top box is meant


@dataclass(frozen=True, slots=True)
class TrackerCard:
    """A single-object tracker run: per frame, lost with ``p_lost``, jumps with ``p_switch``."""

    p_lost: float = probability(0.02)
    p_switch: float = probability(0.01)


@dataclass(frozen=True, slots=True)
class OccluderCard:
    """A VLM naming the occluder of a lost object."""

    accuracy: float = probability(0.75)


_SECTIONS: dict[str, type] = {"event_time": EventTimeCard, "choice": ChoiceCard,
                              "class": ClassCard, "detector": DetectorCard,
                              "tracker": TrackerCard, "occluder": OccluderCard}


@dataclass(frozen=True, slots=True)
class Cards:
    """Default parameters per kind, with per-source overrides."""

    event_time: EventTimeCard = field(default_factory=EventTimeCard)
    choice: ChoiceCard = field(default_factory=ChoiceCard)
    class_: ClassCard = field(default_factory=ClassCard)
    detector: DetectorCard = field(default_factory=DetectorCard)
    tracker: TrackerCard = field(default_factory=TrackerCard)
    occluder: OccluderCard = field(default_factory=OccluderCard)
    sources: Mapping[str, Mapping[str, Any]] = field(default_factory=dict)

    def for_source(self, kind: str, source: str) -> Any:
        """The card section ``kind`` for ``source`` (its override, else the default)."""
        attr = "class_" if kind == "class" else kind
        base = getattr(self, attr)
        over = self.sources.get(source, {}).get(kind)
        return base if over is None else build(type(base), over, base,
                                               path=f"sources.{source}.{kind}")

    @classmethod
    def from_dict(cls, d: Any, *, file: str | None = None) -> Cards:
        if not isinstance(d, Mapping):
            raise CardError("expected a JSON object", file=file)
        check_format(d.get("format"), "g2tr-cards", 1, file=file, path="format",
                     required=False, error=_card_error)
        kw: dict[str, Any] = {}
        for k, v in d.items():
            if k in _SECTIONS:
                attr = "class_" if k == "class" else k
                kw[attr] = build(_SECTIONS[k], v, file=file, path=k)
            elif k == "sources":
                if not isinstance(v, Mapping):
                    raise CardError("expected an object", file=file, path="sources")
                for s, sec in v.items():
                    if not isinstance(sec, Mapping):
                        raise CardError("expected an object", file=file, path=f"sources.{s}")
                    for kk, vv in sec.items():
                        if kk not in _SECTIONS:
                            raise CardError("unknown section", file=file,
                                            path=f"sources.{s}.{kk}")
                        build(_SECTIONS[kk], vv, file=file, path=f"sources.{s}.{kk}")
                kw["sources"] = {s: dict(sec) for s, sec in v.items()}
            elif k in ("format", "model", "note", "notes", "name"):
                continue
            else:
                raise CardError(f"unknown section (known: {', '.join(_SECTIONS)}, sources)",
                                file=file, path=k)
        return cls(**kw)

    @classmethod
    def load(cls, path: str | os.PathLike[str]) -> Cards:
        p = Path(path)
        d = read_json(p, error=_card_error, what="a JSON object of card sections")
        return cls.from_dict(d, file=str(p))

    def to_dict(self) -> dict[str, Any]:
        out: dict[str, Any] = {}
        for k, attr in (("event_time", "event_time"), ("choice", "choice"), ("class", "class_"),
                        ("detector", "detector"), ("tracker", "tracker"),
                        ("occluder", "occluder")):
            sec = getattr(self, attr)
            out[k] = {f.name: getattr(sec, f.name) for f in fields(sec)}
        if self.sources:
            out["sources"] = {s: dict(v) for s, v in self.sources.items()}
        return out


# --------------------------------------------------------------------------------------------
# Likelihoods
# --------------------------------------------------------------------------------------------

def event_time_loglik(frames: NDArray[np.float64], answer_s: float, fps: float,
                      card: EventTimeCard, n_frames: int) -> NDArray[np.float64]:
    """``log p(answer | event at frame t)`` for every ``t`` in ``frames``.

    ``p = (1 - eps) N(answer * fps; t, sigma_s * fps) + eps / n_frames`` (a density in frames),
    with ``eps = card.outlier_p``.
    """
    sigma = max(card.sigma_s * fps, 1e-6)
    k = answer_s * fps
    eps = card.outlier_p
    log_gauss = -0.5 * ((k - frames) / sigma) ** 2 - math.log(sigma * math.sqrt(2 * math.pi))
    terms = np.stack([np.log1p(-eps) + log_gauss if eps < 1 else np.full_like(frames, -np.inf),
                      np.full_like(frames, math.log(eps / n_frames) if eps > 0 else -np.inf)])
    return logsumexp(terms, axis=0)


def choice_loglik(matched_option: NDArray[np.int64], chosen: int, n_options: int,
                  card: ChoiceCard) -> NDArray[np.float64]:
    """``log p(chosen | target = j)`` for every candidate ``j``.

    ``matched_option[j]`` is the index of the option that shows candidate ``j``, or ``-1`` when no
    option does (then the chooser saw a set without the target and picks uniformly).
    """
    acc = card.accuracy
    if n_options == 1:
        wrong = 1.0
    else:
        wrong = (1.0 - acc) / (n_options - 1)
    out = np.where(matched_option == chosen, math.log(acc) if acc > 0 else -np.inf,
                   math.log(wrong) if wrong > 0 else -np.inf)
    return np.where(matched_option < 0, -math.log(n_options), out).astype(np.float64)


def label_loglik(said: str, candidate_logp: Mapping[str, float], accuracy: float,
                 n_labels: int) -> float:
    """``log p(said | class distribution of a candidate)``: a symmetric confusion channel.

    ``candidate_logp`` maps class words to the candidate's log-probability of being that class.
    """
    wrong = (1.0 - accuracy) / max(n_labels - 1, 1)
    p_true = math.exp(candidate_logp.get(said, -np.inf)) if said in candidate_logp else 0.0
    # mass not on the named class says `said` with the confusion probability
    return math.log(max(p_true * accuracy + (1.0 - p_true) * wrong, 1e-300))
