"""Noise cards: how each pretrained model of the G2TR pipeline fails, one JSON file per model.

A card (``models/cards/<name>.json``)::

    {"format": "g2tr-noise-card/1", "model": "SAM 2", "role": "tracker", "source": "sam2",
     "parameters": {"latency_s": {"value": 6.29, "source": "paper, runtime: tracking 6.29 s"},
                    "p_jump": {"value": 0.1, "source": "assumed"}, ...}}

Every parameter carries its ``value`` and its ``source``: the figure of the paper (or the line of
the authors' code) it comes from, ``calibrated: ...`` for values fitted so that the faithful
pipeline lands on the paper's table, or the word ``assumed``. The loader checks the names, types
and ranges against the dataclass of the card's role and raises :class:`NoiseCardError` naming the
file and the JSON path.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, fields
from pathlib import Path
from typing import Any, ClassVar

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


def _p(lo: float = 0.0, hi: float = 1.0) -> dict[str, float]:
    return {"lo": lo, "hi": hi}


@dataclass(frozen=True, slots=True)
class _Card:
    """Base: ``model``, ``source`` (the log's source name) and the parameters' provenance."""

    model: str
    source: str
    provenance: dict[str, str]
    role: ClassVar[str] = ""
    ranges: ClassVar[dict[str, dict[str, float]]] = {}

    def param_names(self) -> tuple[str, ...]:
        return tuple(f.name for f in fields(self) if f.name not in ("model", "source",
                                                                     "provenance"))


@dataclass(frozen=True, slots=True)
class EventLocalizerCard(_Card):
    """The video-LLM asked "when is X happening?" (CogVLM2-Video). Times in s.

    With probability ``1 - p_err`` the reply is the queried event's middle plus ``N(0, jitter_s)``;
    ``p_err = base_err + mh_err [MH] + mi_err [MI] + sc_err [SC]``. An error is, with probability
    ``p_other_event`` (when the scene has another event), the time of another interaction, else
    an offset of ``min_off_s + |N(0, off_sigma_s)|`` seconds either way. Replies are whole
    seconds (the pipeline keeps the first integer of the reply).
    """

    latency_s: float
    latency_cv: float
    base_err: float
    mh_err: float
    mi_err: float
    sc_err: float
    p_other_event: float
    jitter_s: float
    off_sigma_s: float
    min_off_s: float
    describe_accuracy: float
    describe_mh_penalty: float
    describe_mi_penalty: float
    describe_po_penalty: float
    describe_latency_s: float
    role: ClassVar[str] = "event localizer"
    ranges: ClassVar[dict[str, dict[str, float]]] = {
        "latency_s": _p(0, 1e4), "latency_cv": _p(0, 5), "base_err": _p(), "mh_err": _p(),
        "mi_err": _p(), "sc_err": _p(), "p_other_event": _p(), "jitter_s": _p(0, 60),
        "off_sigma_s": _p(0, 60), "min_off_s": _p(0, 60), "describe_accuracy": _p(),
        "describe_mh_penalty": _p(), "describe_mi_penalty": _p(), "describe_po_penalty": _p(),
        "describe_latency_s": _p(0, 1e4)}


@dataclass(frozen=True, slots=True)
class VLMCard(_Card):
    """The VLM answering the class question, the visual-prompt choice and the occluder re-prompt
    (GPT-4o). Latencies in s."""

    parse_latency_s: float
    class_latency_s: float
    choice_latency_s: float
    occluder_latency_s: float
    latency_cv: float
    class_word_prior: float
    class_accuracy: float
    class_confuse_p: float
    class_punct_p: float
    choice_accuracy_ss: float
    choice_accuracy_sc: float
    choice_lookalike_p: float
    choice_no_present: float
    choice_no_absent: float
    occluder_accuracy: float
    role: ClassVar[str] = "class answerer and visual-prompt chooser"
    ranges: ClassVar[dict[str, dict[str, float]]] = {
        "parse_latency_s": _p(0, 1e4), "class_latency_s": _p(0, 1e4),
        "choice_latency_s": _p(0, 1e4), "occluder_latency_s": _p(0, 1e4),
        "latency_cv": _p(0, 5), "class_word_prior": _p(), "class_accuracy": _p(),
        "class_confuse_p": _p(), "class_punct_p": _p(), "choice_accuracy_ss": _p(),
        "choice_accuracy_sc": _p(), "choice_lookalike_p": _p(), "choice_no_present": _p(),
        "choice_no_absent": _p(), "occluder_accuracy": _p()}


@dataclass(frozen=True, slots=True)
class GrounderCard(_Card):
    """The open-vocabulary detector (Grounding DINO 1.5 Pro), as phrase grounder and as the dense
    detector stream. Boxes in px, ``box_sigma_frac`` relative to the object's size."""

    latency_s: float
    latency_cv: float
    p_detect: float
    visibility_gamma: float
    min_visible: float
    score_mean: float
    score_sd: float
    p_confuse: float
    confuse_score_mean: float
    synonym_p: float
    clutter_rate: float
    clutter_score_max: float
    box_sigma_frac: float
    dense_every: int
    dense_latency_s: float
    dense_label_accuracy: float
    dense_clutter_rate: float
    role: ClassVar[str] = "phrase grounder and detector"
    ranges: ClassVar[dict[str, dict[str, float]]] = {
        "latency_s": _p(0, 1e4), "latency_cv": _p(0, 5), "p_detect": _p(),
        "visibility_gamma": _p(0, 10), "min_visible": _p(), "score_mean": _p(),
        "score_sd": _p(0, 1), "p_confuse": _p(), "confuse_score_mean": _p(), "synonym_p": _p(),
        "clutter_rate": _p(0, 50), "clutter_score_max": _p(), "box_sigma_frac": _p(0, 1),
        "dense_every": _p(1, 1000), "dense_latency_s": _p(0, 1e4),
        "dense_label_accuracy": _p(), "dense_clutter_rate": _p(0, 50)}


@dataclass(frozen=True, slots=True)
class TrackerCard(_Card):
    """The video segmenter prompted with a box (SAM 2). Visible fractions in [0, 1]; distances
    in object sizes."""

    latency_s: float
    latency_cv: float
    box_sigma_px: float
    lost_visibility: float
    p_lost_partial: float
    partial_visibility: float
    p_recover: float
    p_jump: float
    lookalike_radius: float
    p_follow_holder: float
    min_prompt_iou: float
    role: ClassVar[str] = "tracker"
    ranges: ClassVar[dict[str, dict[str, float]]] = {
        "latency_s": _p(0, 1e4), "latency_cv": _p(0, 5), "box_sigma_px": _p(0, 100),
        "lost_visibility": _p(), "p_lost_partial": _p(), "partial_visibility": _p(),
        "p_recover": _p(), "p_jump": _p(), "lookalike_radius": _p(0, 20),
        "p_follow_holder": _p(), "min_prompt_iou": _p()}


@dataclass(frozen=True, slots=True)
class DescribeGrounderCard(_Card):
    """The phrase grounder of the DTVG baseline (CogVLM grounding) on the last frame."""

    latency_s: float
    latency_cv: float
    accuracy_ss: float
    accuracy_sc: float
    box_sigma_frac: float
    role: ClassVar[str] = "description grounder"
    ranges: ClassVar[dict[str, dict[str, float]]] = {
        "latency_s": _p(0, 1e4), "latency_cv": _p(0, 5), "accuracy_ss": _p(),
        "accuracy_sc": _p(), "box_sigma_frac": _p(0, 1)}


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
    names = [f.name for f in fields(cls) if f.name not in ("model", "source", "provenance")]
    unknown = sorted(set(params) - set(names))
    if unknown:
        raise NoiseCardError(f"unknown parameter(s) {', '.join(unknown)}", file=file,
                             path="$.parameters")
    kw: dict[str, Any] = {}
    prov: dict[str, str] = {}
    for name in names:
        p = f"$.parameters.{name}"
        if name not in params:
            raise NoiseCardError("missing parameter", file=file, path=p)
        entry = params[name]
        if not isinstance(entry, dict) or "value" not in entry or "source" not in entry:
            raise NoiseCardError("expected {\"value\": ..., \"source\": ...}", file=file, path=p)
        src = entry["source"]
        if not isinstance(src, str) or not src.strip():
            raise NoiseCardError("expected the figure it came from, 'calibrated: ...' or "
                                 "'assumed'", file=file, path=p + ".source")
        v = entry["value"]
        if overrides and name in overrides:
            v = overrides[name]
        if isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v):
            raise NoiseCardError(f"expected a finite number, got {v!r}", file=file,
                                 path=p + ".value")
        r = cls.ranges[name]
        if not r["lo"] <= v <= r["hi"]:
            raise NoiseCardError(f"value {v!r} outside [{r['lo']:g}, {r['hi']:g}]", file=file,
                                 path=p + ".value")
        ftype = next(f.type for f in fields(cls) if f.name == name)
        if ftype in ("int", int):
            if float(v) != int(v):
                raise NoiseCardError(f"expected an integer, got {v!r}", file=file,
                                     path=p + ".value")
            v = int(v)
        kw[name] = v if ftype in ("int", int) else float(v)
        prov[name] = src
    return cls(model=d["model"], source=d["source"], provenance=prov, **kw)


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
