"""Noise cards: how each pretrained model of the G2TR pipeline fails, one JSON file per model.

A card (``models/cards/<name>.json``)::

    {"format": "g2tr-noise-card/1", "model": "SAM 2", "role": "tracker", "source": "sam2",
     "parameters": {"latency_s": {"value": 6.29, "source": "paper, runtime: tracking 6.29 s"},
                    "p_jump": {"value": 0.1, "source": "assumed"}, ...}}

Every parameter carries its ``value`` and its ``source``: the figure of the paper (or the line of
the authors' code) it comes from, ``calibrated: ...`` for values fitted so that the faithful
pipeline lands on the paper's table, or the word ``assumed``. The loader checks the names, types
and ranges against the dataclass of the card's role and raises :class:`NoiseCardError` naming the
file and the JSON path. The typed-card machinery (declared ranges, ``{"value", "source"}``
entries, errors naming file and path) is the engine's, :mod:`g2tr_belief.cards`, the same the
likelihood cards are built with; this module keeps the card kinds and the files.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import Any, ClassVar

from g2tr_belief.cards import count, number, parameters, probability, read_params
from g2tr_belief.versioned import check_format, read_json

__all__ = ["NoiseCardError", "EventLocalizerCard", "VLMCard", "GrounderCard", "TrackerCard",
           "DescribeGrounderCard", "ModelCards", "load_card", "load_cards", "CARD_DIR",
           "CARD_FILES"]

CARD_DIR = Path(__file__).with_name("cards")
FAMILY, VERSION = "g2tr-noise-card", 1
FORMAT = f"{FAMILY}/{VERSION}"


class NoiseCardError(ValueError):
    """A bad noise card: ``FILE: JSON_PATH: reason``."""

    def __init__(self, reason: str, *, file: str | None = None, path: str | None = None) -> None:
        self.reason, self.file, self.path = reason, file, path
        super().__init__(f"{file or '<card>'}: {path + ': ' if path else ''}{reason}")


def _card_error(reason: str, file: str | None, path: str | None) -> NoiseCardError:
    return NoiseCardError(reason, file=file, path=path)


@dataclass(frozen=True, slots=True)
class _Card:
    """Base: ``model``, ``source`` (the log's source name) and the parameters' provenance."""

    model: str
    source: str
    provenance: dict[str, str]
    role: ClassVar[str] = ""

    def param_names(self) -> tuple[str, ...]:
        return parameters(type(self))


@dataclass(frozen=True, slots=True)
class EventLocalizerCard(_Card):
    """The video-LLM asked "when is X happening?" (CogVLM2-Video). Times in s.

    With probability ``1 - p_err`` the reply is the queried event's middle plus ``N(0, jitter_s)``;
    ``p_err = base_err + mh_err [MH] + mi_err [MI] + sc_err [SC]``. An error is, with probability
    ``p_other_event`` (when the scene has another event), the time of another interaction, else
    an offset of ``min_off_s + |N(0, off_sigma_s)|`` seconds either way. Replies are whole
    seconds (the pipeline keeps the first integer of the reply).
    """

    latency_s: float = number(lo=0, hi=1e4)
    latency_cv: float = number(lo=0, hi=5)
    base_err: float = probability()
    mh_err: float = probability()
    mi_err: float = probability()
    sc_err: float = probability()
    p_other_event: float = probability()
    jitter_s: float = number(lo=0, hi=60)
    off_sigma_s: float = number(lo=0, hi=60)
    min_off_s: float = number(lo=0, hi=60)
    describe_accuracy: float = probability()
    describe_mh_penalty: float = probability()
    describe_mi_penalty: float = probability()
    describe_po_penalty: float = probability()
    describe_latency_s: float = number(lo=0, hi=1e4)
    followup_keep_p: float = probability()
    role: ClassVar[str] = "event localizer"


@dataclass(frozen=True, slots=True)
class VLMCard(_Card):
    """The VLM answering the class question, the visual-prompt choice and the occluder re-prompt
    (GPT-4o). Latencies in s."""

    parse_latency_s: float = number(lo=0, hi=1e4)
    class_latency_s: float = number(lo=0, hi=1e4)
    choice_latency_s: float = number(lo=0, hi=1e4)
    occluder_latency_s: float = number(lo=0, hi=1e4)
    latency_cv: float = number(lo=0, hi=5)
    class_word_prior: float = probability()
    class_accuracy: float = probability()
    class_confuse_p: float = probability()
    class_punct_p: float = probability()
    choice_accuracy_ss: float = probability()
    choice_accuracy_sc: float = probability()
    choice_lookalike_p: float = probability()
    choice_no_present: float = probability()
    choice_no_absent: float = probability()
    occluder_accuracy: float = probability()
    validate_accuracy: float = probability()
    validate_latency_s: float = number(lo=0, hi=1e4)
    role: ClassVar[str] = "class answerer and visual-prompt chooser"


@dataclass(frozen=True, slots=True)
class GrounderCard(_Card):
    """The open-vocabulary detector (Grounding DINO 1.5 Pro), as phrase grounder and as the dense
    detector stream. Boxes in px, ``box_sigma_frac`` relative to the object's size."""

    latency_s: float = number(lo=0, hi=1e4)
    latency_cv: float = number(lo=0, hi=5)
    p_detect: float = probability()
    visibility_gamma: float = number(lo=0, hi=10)
    min_visible: float = probability()
    score_mean: float = probability()
    score_sd: float = probability()
    p_confuse: float = probability()
    confuse_score_mean: float = probability()
    synonym_p: float = probability()
    clutter_rate: float = number(lo=0, hi=50)
    clutter_score_max: float = probability()
    box_sigma_frac: float = probability()
    dense_every: int = count(lo=1, hi=1000)
    dense_latency_s: float = number(lo=0, hi=1e4)
    dense_label_accuracy: float = probability()
    dense_clutter_rate: float = number(lo=0, hi=50)
    role: ClassVar[str] = "phrase grounder and detector"


@dataclass(frozen=True, slots=True)
class TrackerCard(_Card):
    """The video segmenter prompted with a box (SAM 2). Visible fractions in [0, 1]; distances
    in object sizes."""

    latency_s: float = number(lo=0, hi=1e4)
    latency_cv: float = number(lo=0, hi=5)
    box_sigma_px: float = number(lo=0, hi=100)
    lost_visibility: float = probability()
    p_lost_partial: float = probability()
    partial_visibility: float = probability()
    p_recover: float = probability()
    p_jump: float = probability()
    lookalike_radius: float = number(lo=0, hi=20)
    p_follow_holder: float = probability()
    min_prompt_iou: float = probability()
    role: ClassVar[str] = "tracker"


@dataclass(frozen=True, slots=True)
class DescribeGrounderCard(_Card):
    """The phrase grounder of the DTVG baseline (CogVLM grounding) on the last frame."""

    latency_s: float = number(lo=0, hi=1e4)
    latency_cv: float = number(lo=0, hi=5)
    accuracy_ss: float = probability()
    accuracy_sc: float = probability()
    box_sigma_frac: float = probability()
    role: ClassVar[str] = "description grounder"


_ROLES: dict[str, type[_Card]] = {c.role: c for c in (EventLocalizerCard, VLMCard, GrounderCard,
                                                       TrackerCard, DescribeGrounderCard)}

#: The card file of each model the pipeline calls.
CARD_FILES = {"event_localizer": "cogvlm2_video.json", "vlm": "gpt4o.json",
              "grounder": "grounding_dino_1_5_pro.json", "tracker": "sam2.json",
              "describe_grounder": "cogvlm_grounding.json"}


def _card_from_dict(d: Any, file: str, overrides: dict[str, float] | None = None) -> _Card:
    if not isinstance(d, dict):
        raise NoiseCardError("expected a JSON object", file=file, path="$")
    check_format(d.get("format"), FAMILY, VERSION, file=file, path="$.format",
                 error=_card_error)
    for key in ("model", "role", "source"):
        if not isinstance(d.get(key), str) or not d[key]:
            raise NoiseCardError("expected a non-empty string", file=file, path=f"$.{key}")
    if d["role"] not in _ROLES:
        raise NoiseCardError(f"unknown role {d['role']!r} (known: {', '.join(_ROLES)})",
                             file=file, path="$.role")
    cls = _ROLES[d["role"]]
    params = d.get("parameters")
    if not isinstance(params, dict):
        raise NoiseCardError("expected an object of parameters", file=file, path="$.parameters")
    checked = read_params(cls, params, file=file, path="$.parameters", complete=True,
                          require_source=True, overrides=overrides, error=_card_error)
    return cls(model=d["model"], source=d["source"], provenance=dict(checked.provenance),
               **checked.values)


def load_card(path: str | Path, overrides: dict[str, float] | None = None) -> _Card:
    """Load and validate one card; ``overrides`` replace parameter values (for calibration)."""
    p = Path(path)
    d = read_json(p, error=_card_error, what="a noise card (a JSON object)")
    return _card_from_dict(d, str(p), overrides)


@dataclass(frozen=True, slots=True)
class ModelCards:
    """The five cards the simulated source uses."""

    event_localizer: EventLocalizerCard
    vlm: VLMCard
    grounder: GrounderCard
    tracker: TrackerCard
    describe_grounder: DescribeGrounderCard


def load_cards(card_dir: str | Path = CARD_DIR,
               overrides: dict[str, dict[str, float]] | None = None) -> ModelCards:
    """Load the cards of ``card_dir``; ``overrides`` maps a slot (``"vlm"``, ...) to values."""
    d = Path(card_dir)
    out: dict[str, Any] = {}
    for slot, fname in CARD_FILES.items():
        card = load_card(d / fname, (overrides or {}).get(slot))
        want: type[_Card] = {"event_localizer": EventLocalizerCard, "vlm": VLMCard,
                             "grounder": GrounderCard,
                "tracker": TrackerCard, "describe_grounder": DescribeGrounderCard}[slot]
        if not isinstance(card, want):
            raise NoiseCardError(f"expected role {want.role!r}, got {card.role!r}",
                                 file=str(d / fname), path="$.role")
        out[slot] = card
    unknown = set(overrides or {}) - set(CARD_FILES)
    if unknown:
        raise NoiseCardError(f"unknown card slot(s) {', '.join(sorted(unknown))}")
    return ModelCards(**out)
