"""Every tunable number of the OpenCV perception, in one parameter set.

The values live in ``params.json`` beside this module: one entry per parameter with its ``name``,
``value``, ``reason`` (why it exists and what it trades), ``stage`` (the step of the perception it
acts in) and ``search`` (the values a fit may try; empty when the parameter is not searched, with
the reason saying why). :func:`load_params` reads such a file into a frozen
:class:`PerceptionParams`; the fitting script (``python -m experiments.fit_params``) writes fitted
copies of it, one per training fold, that ``python -m experiments.real_clips`` applies to the
held-out clips.

Stages, in the order the perception runs them (a search caches everything upstream of the stage it
varies, :func:`models.opencv.observe.prepare`):

* ``decode``: reading and subsampling the video;
* ``evidence``: the wood model and the per-pixel object / change evidence;
* ``hands``: the arm mask and hand boxes;
* ``objects``: proposals, stable objects, their boxes.
* ``answer``: the map of the engine's ``p`` for answers over this perception
  (:func:`calibrated_p`), fitted after the others on the same training clips; it changes no box.
"""

from __future__ import annotations

import json
import math
import os
from dataclasses import dataclass, fields, replace
from pathlib import Path
from typing import Any

__all__ = ["PerceptionParams", "ParamsError", "load_params", "save_params", "PARAMS_FILE",
           "STAGES", "param_specs", "calibrated_p"]

#: The committed default parameter set.
PARAMS_FILE = Path(__file__).resolve().parent / "params.json"
STAGES: tuple[str, ...] = ("decode", "evidence", "hands", "objects", "answer")
#: Parameters that may be negative (a bias on the log-odds).
_SIGNED = frozenset({"calib_b"})
FORMAT = "g2tr-opencv-params/1"


class ParamsError(ValueError):
    """A parameter file that cannot be used; the message names the file and the field."""


@dataclass(frozen=True, slots=True)
class PerceptionParams:
    """The perception's tunable numbers (units in the names' docs in ``params.json``).

    Pixel sizes are in processed px (frames downscaled to at most ``max_width`` wide).
    """

    max_width: int = 640
    upscale: int = 0
    rate_hz: float = 7.5
    wood_chroma_radius: float = 7.0
    wood_sigma: float = 24.0
    l_floor: float = 0.0
    motion_threshold: float = 18.0
    arm_motion_s: float = 0.0
    hand_threshold: float = 1.0
    hand_min_area: int = 150
    hand_min_table_area: int = 80
    hand_neck_px: int = 9
    obj_low: float = 0.55
    obj_high: float = 1.0
    obj_arm_margin_px: int = 5
    min_area: int = 60
    cover_px: int = 15
    clear_px: int = 10
    inner_max: float = 0.7
    changed_max: float = 0.3
    covered_min: float = 0.7
    return_s: float = 1.0
    end_iou: float = 0.7
    wood_low: float = 0.55
    wood_share: float = 0.5
    promote_iou: float = 0.6
    moved_max: float = 0.15
    appear_touch_s: float = 0.0
    backdate: int = 0
    follow_held: int = 0
    match_min: float = 0.45
    follow_px: float = 40.0
    follow_s: float = 10.0
    same_app_min: float = 0.8
    follow_flow: int = 0
    flow_min: float = 0.3
    change_split: int = 0
    group_pieces: int = 0
    group_s: float = 0.5
    group_gap_px: float = 2.0
    extend_off_table: int = 0
    calib_a: float = 1.0
    calib_b: float = 0.0

    def __post_init__(self) -> None:
        for f in fields(self):
            v = getattr(self, f.name)
            if not isinstance(v, (int, float)) or isinstance(v, bool):
                raise ParamsError(f"PerceptionParams.{f.name}: must be a number, got {v!r}")
            if v < 0 and f.name not in _SIGNED:
                raise ParamsError(f"PerceptionParams.{f.name}: must be a number >= 0, got {v!r}")
        for name in ("inner_max", "changed_max", "covered_min", "end_iou", "wood_share",
                     "promote_iou", "moved_max", "follow_held", "match_min", "same_app_min",
                     "follow_flow", "flow_min", "change_split", "group_pieces", "extend_off_table",
                     "backdate", "upscale"):
            if getattr(self, name) > 1.0:
                raise ParamsError(f"PerceptionParams.{name}: a share, must be <= 1")
        if self.max_width < 64:
            raise ParamsError("PerceptionParams.max_width: must be >= 64 px")
        if self.rate_hz <= 0:
            raise ParamsError("PerceptionParams.rate_hz: must be > 0")

    def with_values(self, **values: Any) -> PerceptionParams:
        """A copy with some values replaced (ints kept ints)."""
        typed = {k: _typed(k, v) for k, v in values.items()}
        return replace(self, **typed)

    def as_dict(self) -> dict[str, float]:
        return {f.name: getattr(self, f.name) for f in fields(self)}


def calibrated_p(p: float, params: PerceptionParams) -> float:
    """The engine's ``p`` of an answer over this perception mapped by the parameter set's Platt
    map, ``sigmoid(calib_a * logit(p) + calib_b)`` (``p`` clipped to [1e-3, 1 - 1e-3] first;
    the identity at ``calib_a = 1, calib_b = 0`` up to that clip)."""
    q = min(max(float(p), 1e-3), 1.0 - 1e-3)
    z = params.calib_a * math.log(q / (1.0 - q)) + params.calib_b
    return 1.0 / (1.0 + math.exp(-z))


def _typed(name: str, v: Any) -> Any:
    kinds = {f.name: f.type for f in fields(PerceptionParams)}
    if name not in kinds:
        raise ParamsError(f"PerceptionParams: unknown parameter {name!r}")
    if kinds[name] in (int, "int"):
        if isinstance(v, float) and not v.is_integer():
            raise ParamsError(f"PerceptionParams.{name}: must be a whole number, got {v!r}")
        return int(v)
    return float(v)


def param_specs(path: str | os.PathLike[str] = PARAMS_FILE) -> list[dict[str, Any]]:
    """The entries of a parameter file (each: name, value, stage, search, reason), checked.

    Raises
    ------
    ParamsError
        Naming the file and the entry when the file is not a parameter set, an entry lacks a
        field or names an unknown parameter, or a parameter is missing.
    """
    p = Path(path)
    try:
        doc = json.loads(p.read_text(encoding="utf-8"))
    except (OSError, json.JSONDecodeError) as err:
        raise ParamsError(f"{p}: cannot read parameters: {err}") from err
    if not isinstance(doc, dict) or doc.get("format") != FORMAT:
        raise ParamsError(f"{p}: format: expected {FORMAT!r}")
    entries = doc.get("params")
    if not isinstance(entries, list):
        raise ParamsError(f"{p}: params: expected a list")
    known = {f.name for f in fields(PerceptionParams)}
    seen: set[str] = set()
    for i, e in enumerate(entries):
        where = f"{p}: params[{i}]"
        if not isinstance(e, dict):
            raise ParamsError(f"{where}: expected an object")
        for key in ("name", "value", "stage", "search", "reason"):
            if key not in e:
                raise ParamsError(f"{where}: missing field {key!r}")
        if e["name"] not in known:
            raise ParamsError(f"{where}: name: unknown parameter {e['name']!r}")
        if e["stage"] not in STAGES:
            raise ParamsError(f"{where}: stage: {e['stage']!r} not one of {STAGES}")
        if not isinstance(e["reason"], str) or len(e["reason"]) < 10:
            raise ParamsError(f"{where}: reason: a sentence is needed")
        if not isinstance(e["search"], list):
            raise ParamsError(f"{where}: search: expected a list of values")
        if e["name"] in seen:
            raise ParamsError(f"{where}: name: {e['name']!r} given twice")
        seen.add(e["name"])
    missing = known - seen
    if missing:
        raise ParamsError(f"{p}: params: missing {sorted(missing)}")
    return entries


def load_params(path: str | os.PathLike[str] = PARAMS_FILE) -> PerceptionParams:
    """Read a parameter file (see the module docstring) into :class:`PerceptionParams`."""
    entries = param_specs(path)
    try:
        return PerceptionParams().with_values(**{e["name"]: e["value"] for e in entries})
    except (ParamsError, TypeError) as e:
        raise ParamsError(f"{path}: {e}") from e


def save_params(params: PerceptionParams, path: str | os.PathLike[str], *,
                template: str | os.PathLike[str] = PARAMS_FILE,
                note: str = "") -> None:
    """Write ``params`` as a parameter file with the entries (stage, search, reason) of
    ``template``; ``note`` says how the values were obtained (e.g. which fold fitted them)."""
    entries = param_specs(template)
    values = params.as_dict()
    doc = {"format": FORMAT, "note": note,
           "params": [{**e, "value": values[e["name"]]} for e in entries]}
    Path(path).write_text(json.dumps(doc, indent=1) + "\n", encoding="utf-8")
