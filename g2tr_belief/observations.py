"""Typed, immutable observation records and the JSONL observation log (CONTRACT.md §3).

Every answer a pretrained model gave about a video is one record. Records are frozen dataclasses;
their array fields are read-only ``numpy`` arrays in float64 pixels. Keys a record does not know
are kept in ``extra`` and written back, so a log written by another tool round-trips through us.

The reader validates every line and raises :class:`LogError`, which names the file, the line, the
field and what was expected. With ``lenient=True`` bad lines are skipped and returned in
``ObservationLog.dropped`` instead.

Order and duplicates. Observations may come in any order (CONTRACT.md §3), so a frame that comes
before an earlier one is not an error. What the reader refuses as *duplicated* instead:

- a line that decodes to the same record as an earlier line (a writer that repeated a line);
- a second ``detections`` record without a ``phrase`` of one ``source`` for one ``frame`` (a
  detector reports each frame once; a repeated or re-sent frame would double its boxes). Phrase
  detections may repeat: a grounder asked twice about one frame answers twice.

The ``video`` line may carry ``"format": "g2tr-log/1"``; a later version is refused.
"""

from __future__ import annotations

import json
import math
import os
from collections.abc import Iterable, Iterator, Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, ClassVar, Union

import numpy as np
from numpy.typing import NDArray

from .versioned import check_format

__all__ = [
    "LogError",
    "VideoInfo",
    "Parse",
    "ParseReading",
    "EventTime",
    "ClassAnswer",
    "Detections",
    "Choice",
    "Track",
    "Occluder",
    "Observation",
    "ObservationLog",
    "read_log",
    "parse_log_lines",
    "write_log",
    "record_from_dict",
    "KINDS",
]

FloatArray = NDArray[np.float64]


class LogError(ValueError):
    """A bad observation log: which file, which line, which field, and why.

    ``str(err)`` is one line, ``"FILE:LINE: field 'FIELD': REASON"``, fit for a CLI's stderr.
    """

    def __init__(self, reason: str, *, file: str | None = None, line: int | None = None,
                 field: str | None = None) -> None:
        self.reason = reason
        self.file = file
        self.line = line
        self.field = field
        super().__init__(self._message())

    def _message(self) -> str:
        where = self.file or "<log>"
        if self.line is not None:
            where += f":{self.line}"
        fld = f" field '{self.field}':" if self.field else ""
        return f"{where}:{fld} {self.reason}"

    def located(self, *, file: str | None = None, line: int | None = None) -> LogError:
        """A copy with the file and line filled in where they were unknown."""
        return LogError(self.reason, file=self.file or file,
                        line=self.line if self.line is not None else line, field=self.field)


def _readonly(a: FloatArray) -> FloatArray:
    a.setflags(write=False)
    return a


# --------------------------------------------------------------------------------------------
# Field validators: each raises LogError(field=...) and returns a clean Python/numpy value.
# --------------------------------------------------------------------------------------------

_MAX_INT = 2**53  # integers past this lose precision as floats
LOG_FORMAT = "g2tr-log/1"
_LOG_VERSION = 1


def _nonfinite_path(v: Any, path: str, depth: int = 0) -> str | None:
    """The JSON path of the first NaN or infinite number inside ``v``, or None."""
    if isinstance(v, float) and not math.isfinite(v):
        return path
    if depth > 64:
        return None
    if isinstance(v, dict):
        for k, x in v.items():
            found = _nonfinite_path(x, f"{path}.{k}", depth + 1)
            if found:
                return found
    elif isinstance(v, list):
        for i, x in enumerate(v):
            found = _nonfinite_path(x, f"{path}[{i}]", depth + 1)
            if found:
                return found
    return None


def _get(d: Mapping[str, Any], key: str) -> Any:
    if key not in d:
        raise LogError("missing required key", field=key)
    return d[key]


def _number(v: Any, key: str, *, integer: bool = False, minimum: float | None = None,
            strictly_positive: bool = False) -> float:
    if isinstance(v, bool) or not isinstance(v, (int, float)):
        raise LogError(f"expected a number, got {type(v).__name__}", field=key)
    if isinstance(v, int) and abs(v) > _MAX_INT:  # would overflow a float / an int64
        raise LogError(f"expected a number of magnitude at most {_MAX_INT}, got "
                       f"{len(str(abs(v)))} digits", field=key)
    if integer and not (isinstance(v, int) or (isinstance(v, float) and v.is_integer())):
        raise LogError(f"expected an integer, got {v!r}", field=key)
    if not math.isfinite(v):
        raise LogError(f"expected a finite number, got {v!r}", field=key)
    if minimum is not None and v < minimum:
        raise LogError(f"expected a number >= {minimum:g}, got {v!r}", field=key)
    if strictly_positive and v <= 0:
        raise LogError(f"expected a number > 0, got {v!r}", field=key)
    return int(v) if integer else float(v)


def _string(v: Any, key: str) -> str:
    if not isinstance(v, str):
        raise LogError(f"expected a string, got {type(v).__name__}", field=key)
    return v


def _prob(v: Any, key: str) -> float:
    p = _number(v, key)
    if not 0.0 <= p <= 1.0:
        raise LogError(f"expected a probability in [0, 1], got {p!r}", field=key)
    return p


def _box(v: Any, key: str) -> tuple[float, float, float, float]:
    if not isinstance(v, (list, tuple)) or len(v) != 4:
        raise LogError("expected a box [x1, y1, x2, y2]", field=key)
    x1, y1, x2, y2 = (_number(c, key) for c in v)
    if not (x1 < x2 and y1 < y2):
        raise LogError(f"inverted or zero-area box {list(v)!r} (need x1 < x2 and y1 < y2)",
                       field=key)
    return (x1, y1, x2, y2)


def _boxes(v: Any, key: str) -> FloatArray:
    if not isinstance(v, (list, tuple)):
        raise LogError("expected a list of boxes", field=key)
    out = np.empty((len(v), 4), dtype=np.float64)
    for i, b in enumerate(v):
        out[i] = _box(b, f"{key}[{i}]")
    return _readonly(out)


def _numbers(v: Any, key: str, n: int | None = None) -> FloatArray:
    if not isinstance(v, (list, tuple)):
        raise LogError("expected a list of numbers", field=key)
    if n is not None and len(v) != n:
        raise LogError(f"expected {n} entries (one per box), got {len(v)}", field=key)
    return _readonly(np.array([_number(x, f"{key}[{i}]") for i, x in enumerate(v)],
                              dtype=np.float64).reshape(len(v)))


def _strings(v: Any, key: str, n: int) -> tuple[str, ...]:
    if not isinstance(v, (list, tuple)):
        raise LogError("expected a list of strings", field=key)
    if len(v) != n:
        raise LogError(f"expected {n} entries (one per box), got {len(v)}", field=key)
    return tuple(_string(x, f"{key}[{i}]") for i, x in enumerate(v))


def _opt(d: Mapping[str, Any], key: str, conv: Any) -> Any:
    v = d.get(key)
    return None if v is None else conv(v, key)


def _box_list(b: FloatArray) -> list[list[float]]:
    return [[float(c) for c in row] for row in b]


# --------------------------------------------------------------------------------------------
# Records
# --------------------------------------------------------------------------------------------

@dataclass(frozen=True, slots=True, eq=False)
class _Record:
    """Fields every observation carries."""

    source: str
    latency_s: float | None = field(default=None, kw_only=True)
    extra: Mapping[str, Any] = field(default_factory=dict, kw_only=True)

    kind: ClassVar[str] = ""
    _keys: ClassVar[tuple[str, ...]] = ()

    def to_dict(self) -> dict[str, Any]:
        d: dict[str, Any] = {"kind": self.kind}
        if self.source is not None:
            d["source"] = self.source
        d.update(self._payload())
        if self.latency_s is not None:
            d["latency_s"] = self.latency_s
        d.update(self.extra)
        return d

    def _payload(self) -> dict[str, Any]:  # pragma: no cover - overridden
        raise NotImplementedError

    def __eq__(self, other: object) -> bool:
        return type(self) is type(other) and json.dumps(self.to_dict(), sort_keys=True) == \
            json.dumps(other.to_dict(), sort_keys=True)  # type: ignore[attr-defined]

    def __hash__(self) -> int:
        return hash(json.dumps(self.to_dict(), sort_keys=True))

    @property
    def frame(self) -> int | None:  # overridden by framed records
        return None


@dataclass(frozen=True, slots=True, eq=False)
class VideoInfo(_Record):
    """The video a log is about: ``fps``, ``size`` ``(w, h)`` in pixels, ``n_frames``."""

    fps: float = 0.0
    size: tuple[int, int] = (0, 0)
    n_frames: int = 0
    path: str | None = None
    kind: ClassVar[str] = "video"
    _keys: ClassVar[tuple[str, ...]] = ("fps", "size", "n_frames", "path")

    @property
    def current_frame(self) -> int:
        """The last frame, ``n_frames - 1``: the frame every answer box is for."""
        return self.n_frames - 1

    def seconds_to_frame(self, seconds: float) -> float:
        return seconds * self.fps

    def _payload(self) -> dict[str, Any]:
        d: dict[str, Any] = {"fps": self.fps, "size": list(self.size), "n_frames": self.n_frames}
        if self.path is not None:
            d["path"] = self.path
        return d

    @classmethod
    def _from(cls, d: Mapping[str, Any], common: dict[str, Any]) -> VideoInfo:
        size = _get(d, "size")
        if not isinstance(size, (list, tuple)) or len(size) != 2:
            raise LogError("expected [width, height]", field="size")
        w, h = (_number(s, "size", integer=True, strictly_positive=True) for s in size)
        return cls(fps=_number(_get(d, "fps"), "fps", strictly_positive=True), size=(int(w), int(h)),
                   n_frames=int(_number(_get(d, "n_frames"), "n_frames", integer=True,
                                        strictly_positive=True)),
                   path=_opt(d, "path", _string), **common)


@dataclass(frozen=True, slots=True)
class ParseReading:
    """One weighted reading of a ``parse`` record's instruction (the optional ``alternatives``
    key): the event ``verb`` (or ``None``), the wanted object's ``role``, its ``object_class``
    word, the ``ordinal`` and probability ``p``."""

    p: float
    verb: str | None = None
    role: str = "object"
    object_class: str | None = None
    ordinal: int | None = None

    def to_dict(self) -> dict[str, Any]:
        return {"p": self.p, "verb": self.verb, "role": self.role,
                "object_class": self.object_class, "ordinal": self.ordinal}


def _readings(v: Any, key: str) -> tuple[ParseReading, ...]:
    if not isinstance(v, list) or not v:
        raise LogError("expected a non-empty list of readings", field=key)
    out = []
    for i, r in enumerate(v):
        k = f"{key}[{i}]"
        if not isinstance(r, Mapping):
            raise LogError("expected an object", field=k)
        verb, cls, role, ordinal = r.get("verb"), r.get("object_class"), \
            r.get("role", "object"), r.get("ordinal")
        if verb is not None:
            _string(verb, f"{k}.verb")
        if cls is not None:
            _string(cls, f"{k}.object_class")
        if role not in ("object", "target"):
            raise LogError(f"expected 'object' or 'target', got {role!r}", field=f"{k}.role")
        if ordinal is not None:
            ordinal = int(_number(ordinal, f"{k}.ordinal", integer=True))
        out.append(ParseReading(p=_prob(_get(r, "p"), f"{k}.p"), verb=verb, role=role,
                                object_class=cls, ordinal=ordinal))
    tot = sum(r.p for r in out)
    if abs(tot - 1.0) > 1e-6:
        raise LogError(f"the readings' p must sum to 1, got {tot:g}", field=key)
    return tuple(out)


@dataclass(frozen=True, slots=True, eq=False)
class Parse(_Record):
    """An instruction split into questions (the Temporal Parser), with the parser's weighted
    readings of it when it has several (``alternatives``)."""

    instruction: str = ""
    temporal_question: str = ""
    object_question: str = ""
    action: str = ""
    hops: Any = None
    alternatives: tuple[ParseReading, ...] = ()
    kind: ClassVar[str] = "parse"
    _keys: ClassVar[tuple[str, ...]] = ("instruction", "temporal_question", "object_question",
                                        "action", "hops", "alternatives")

    def _payload(self) -> dict[str, Any]:
        d: dict[str, Any] = {"instruction": self.instruction,
                             "temporal_question": self.temporal_question,
                             "object_question": self.object_question, "action": self.action}
        if self.hops is not None:
            d["hops"] = self.hops
        if self.alternatives:
            d["alternatives"] = [r.to_dict() for r in self.alternatives]
        return d

    @classmethod
    def _from(cls, d: Mapping[str, Any], common: dict[str, Any]) -> Parse:
        hops = d.get("hops")
        if hops is not None and not (
                (isinstance(hops, int) and not isinstance(hops, bool) and hops >= 0)
                or (isinstance(hops, list) and all(isinstance(h, str) for h in hops))):
            raise LogError("expected a non-negative integer or a list of questions", field="hops")
        alts = _readings(d["alternatives"], "alternatives") if d.get("alternatives") \
            is not None else ()
        return cls(instruction=_string(_get(d, "instruction"), "instruction"),
                   temporal_question=_string(_get(d, "temporal_question"), "temporal_question"),
                   object_question=_string(_get(d, "object_question"), "object_question"),
                   action=_string(_get(d, "action"), "action"), hops=hops, alternatives=alts,
                   **common)


@dataclass(frozen=True, slots=True, eq=False)
class EventTime(_Record):
    """"That happened at ``seconds``" (the Event Localizer)."""

    question: str = ""
    seconds: float = 0.0
    confidence: float | None = None
    kind: ClassVar[str] = "event_time"
    _keys: ClassVar[tuple[str, ...]] = ("question", "seconds", "confidence")

    def _payload(self) -> dict[str, Any]:
        d: dict[str, Any] = {"question": self.question, "seconds": self.seconds}
        if self.confidence is not None:
            d["confidence"] = self.confidence
        return d

    @classmethod
    def _from(cls, d: Mapping[str, Any], common: dict[str, Any]) -> EventTime:
        return cls(question=_string(_get(d, "question"), "question"),
                   seconds=_number(_get(d, "seconds"), "seconds", minimum=0.0),
                   confidence=_opt(d, "confidence", _prob), **common)


@dataclass(frozen=True, slots=True, eq=False)
class ClassAnswer(_Record):
    """"The object is a ``label``" (a VLM)."""

    question: str = ""
    label: str = ""
    confidence: float | None = None
    kind: ClassVar[str] = "class"
    _keys: ClassVar[tuple[str, ...]] = ("question", "label", "confidence")

    def _payload(self) -> dict[str, Any]:
        d: dict[str, Any] = {"question": self.question, "label": self.label}
        if self.confidence is not None:
            d["confidence"] = self.confidence
        return d

    @classmethod
    def _from(cls, d: Mapping[str, Any], common: dict[str, Any]) -> ClassAnswer:
        return cls(question=_string(_get(d, "question"), "question"),
                   label=_string(_get(d, "label"), "label"),
                   confidence=_opt(d, "confidence", _prob), **common)


@dataclass(frozen=True, slots=True, eq=False)
class Detections(_Record):
    """Boxes found in one frame: ``boxes`` (N, 4) px, ``scores`` (N,), ``labels`` (N,)."""

    frame: int = 0  # type: ignore[assignment]
    boxes: FloatArray = field(default_factory=lambda: _readonly(np.zeros((0, 4))))
    scores: FloatArray = field(default_factory=lambda: _readonly(np.zeros(0)))
    labels: tuple[str, ...] = ()
    phrase: str | None = None
    kind: ClassVar[str] = "detections"
    _keys: ClassVar[tuple[str, ...]] = ("frame", "boxes", "scores", "labels", "phrase")

    def __post_init__(self) -> None:
        b = np.array(self.boxes, dtype=np.float64).reshape(-1, 4)
        s = np.array(self.scores, dtype=np.float64).reshape(-1)
        if len(s) != len(b) or len(self.labels) != len(b):
            raise LogError(f"boxes, scores and labels differ in length "
                           f"({len(b)}, {len(s)}, {len(self.labels)})", field="scores")
        object.__setattr__(self, "boxes", _readonly(b))
        object.__setattr__(self, "scores", _readonly(s))
        object.__setattr__(self, "labels", tuple(self.labels))

    def _payload(self) -> dict[str, Any]:
        d: dict[str, Any] = {"frame": self.frame, "boxes": _box_list(self.boxes),
                             "scores": [float(s) for s in self.scores], "labels": list(self.labels)}
        if self.phrase is not None:
            d["phrase"] = self.phrase
        return d

    @classmethod
    def _from(cls, d: Mapping[str, Any], common: dict[str, Any]) -> Detections:
        boxes = _boxes(_get(d, "boxes"), "boxes")
        return cls(frame=int(_number(_get(d, "frame"), "frame", integer=True, minimum=0)),
                   boxes=boxes, scores=_numbers(_get(d, "scores"), "scores", len(boxes)),
                   labels=_strings(_get(d, "labels"), "labels", len(boxes)),
                   phrase=_opt(d, "phrase", _string), **common)


@dataclass(frozen=True, slots=True, eq=False)
class Choice(_Record):
    """"It is option ``chosen``" among the visual prompts ``options`` (N, 4) at ``frame``."""

    frame: int = 0  # type: ignore[assignment]
    question: str = ""
    options: FloatArray = field(default_factory=lambda: _readonly(np.zeros((0, 4))))
    chosen: int = 0
    confidence: float | None = None
    kind: ClassVar[str] = "choice"
    _keys: ClassVar[tuple[str, ...]] = ("frame", "question", "options", "chosen", "confidence")

    def __post_init__(self) -> None:
        o = np.array(self.options, dtype=np.float64).reshape(-1, 4)
        if not 0 <= self.chosen < len(o):
            raise LogError(f"index {self.chosen} out of range for {len(o)} options",
                           field="chosen")
        object.__setattr__(self, "options", _readonly(o))

    def _payload(self) -> dict[str, Any]:
        d: dict[str, Any] = {"frame": self.frame, "question": self.question,
                             "options": _box_list(self.options), "chosen": self.chosen}
        if self.confidence is not None:
            d["confidence"] = self.confidence
        return d

    @classmethod
    def _from(cls, d: Mapping[str, Any], common: dict[str, Any]) -> Choice:
        options = _boxes(_get(d, "options"), "options")
        if len(options) == 0:
            raise LogError("expected at least one option", field="options")
        return cls(frame=int(_number(_get(d, "frame"), "frame", integer=True, minimum=0)),
                   question=_string(_get(d, "question"), "question"), options=options,
                   chosen=int(_number(_get(d, "chosen"), "chosen", integer=True)),
                   confidence=_opt(d, "confidence", _prob), **common)


@dataclass(frozen=True, slots=True, eq=False)
class Track(_Record):
    """A single-object tracker run from ``start_frame``: ``boxes`` (M, 4), NaN rows where null.

    ``visible`` (M,) is False on the frames the tracker reported ``null`` (object lost or hidden).
    A run that looked at some frames only (SAM 2 on every 5th frame, its boxes held in between)
    names them in ``extra["sampled_frames"]``: :attr:`looked` says which frames are observations
    (every frame of the run when the key is absent).
    """

    start_frame: int = 0
    boxes: FloatArray = field(default_factory=lambda: _readonly(np.zeros((0, 4))))
    scores: FloatArray | None = None
    kind: ClassVar[str] = "track"
    _keys: ClassVar[tuple[str, ...]] = ("start_frame", "boxes", "scores")

    def __post_init__(self) -> None:
        b = np.array(self.boxes, dtype=np.float64).reshape(-1, 4)
        object.__setattr__(self, "boxes", _readonly(b))
        if self.scores is not None:
            s = np.array(self.scores, dtype=np.float64).reshape(-1)
            if len(s) != len(b):
                raise LogError(f"expected {len(b)} scores (one per frame), got {len(s)}",
                               field="scores")
            object.__setattr__(self, "scores", _readonly(s))
        sampled = self.extra.get("sampled_frames")
        if sampled is not None and (not isinstance(sampled, (list, tuple)) or not all(
                isinstance(f, (int, np.integer)) and not isinstance(f, bool) for f in sampled)):
            raise LogError("expected a list of frame numbers", field="sampled_frames")

    @property
    def visible(self) -> NDArray[np.bool_]:
        return ~np.isnan(self.boxes[:, 0])

    @property
    def looked(self) -> NDArray[np.bool_]:
        """(M,) the frames the run looked at: those of ``extra["sampled_frames"]`` inside the
        run when the key is there, else every frame. A box on a frame not looked at is the
        last look's held forward, not an observation."""
        sampled = self.extra.get("sampled_frames")
        n = len(self.boxes)
        if sampled is None:
            return np.ones(n, dtype=bool)
        out = np.zeros(n, dtype=bool)
        idx = np.asarray(sampled, dtype=np.int64) - self.start_frame
        out[idx[(idx >= 0) & (idx < n)]] = True
        return out

    @property
    def end_frame(self) -> int:
        """One past the last frame the run covers."""
        return self.start_frame + len(self.boxes)

    @property
    def frame(self) -> int:  # type: ignore[override]
        return self.start_frame

    def box_at(self, frame: int) -> FloatArray | None:
        i = frame - self.start_frame
        if 0 <= i < len(self.boxes) and not np.isnan(self.boxes[i, 0]):
            return self.boxes[i]
        return None

    def _payload(self) -> dict[str, Any]:
        d: dict[str, Any] = {"start_frame": self.start_frame,
                             "boxes": [None if np.isnan(r[0]) else [float(c) for c in r]
                                       for r in self.boxes]}
        if self.scores is not None:
            d["scores"] = [float(s) for s in self.scores]
        return d

    @classmethod
    def _from(cls, d: Mapping[str, Any], common: dict[str, Any]) -> Track:
        raw = _get(d, "boxes")
        if not isinstance(raw, list):
            raise LogError("expected a list of boxes or nulls, one per frame", field="boxes")
        b = np.full((len(raw), 4), np.nan)
        for i, r in enumerate(raw):
            if r is not None:
                b[i] = _box(r, f"boxes[{i}]")
        scores = d.get("scores")
        return cls(start_frame=int(_number(_get(d, "start_frame"), "start_frame", integer=True,
                                           minimum=0)),
                   boxes=_readonly(b),
                   scores=None if scores is None else _numbers(scores, "scores", len(raw)),
                   **common)


@dataclass(frozen=True, slots=True, eq=False)
class Occluder(_Record):
    """"It went into / under this object", ``box`` at ``frame`` (a VLM on re-prompt)."""

    frame: int = 0  # type: ignore[assignment]
    question: str = ""
    box: tuple[float, float, float, float] = (0.0, 0.0, 1.0, 1.0)
    confidence: float | None = None
    kind: ClassVar[str] = "occluder"
    _keys: ClassVar[tuple[str, ...]] = ("frame", "question", "box", "confidence")

    def _payload(self) -> dict[str, Any]:
        d: dict[str, Any] = {"frame": self.frame, "question": self.question,
                             "box": [float(c) for c in self.box]}
        if self.confidence is not None:
            d["confidence"] = self.confidence
        return d

    @classmethod
    def _from(cls, d: Mapping[str, Any], common: dict[str, Any]) -> Occluder:
        return cls(frame=int(_number(_get(d, "frame"), "frame", integer=True, minimum=0)),
                   question=_string(_get(d, "question"), "question"), box=_box(_get(d, "box"), "box"),
                   confidence=_opt(d, "confidence", _prob), **common)


Observation = Union[Parse, EventTime, ClassAnswer, Detections, Choice, Track, Occluder]
KINDS: dict[str, type[_Record]] = {c.kind: c for c in
                                   (VideoInfo, Parse, EventTime, ClassAnswer, Detections, Choice,
                                    Track, Occluder)}
_COMMON = ("kind", "source", "latency_s")


def record_from_dict(d: Any, video: VideoInfo | None = None) -> _Record:
    """Validate one decoded JSON object and build its record.

    With ``video`` given, frames are checked against ``video.n_frames``. Raises :class:`LogError`
    without file or line (the caller adds them).
    """
    if not isinstance(d, dict):
        raise LogError(f"expected a JSON object, got {type(d).__name__}")
    kind = d.get("kind")
    if kind is None:
        raise LogError("missing required key", field="kind")
    if not isinstance(kind, str):
        raise LogError(f"expected a string, got {type(kind).__name__}", field="kind")
    if kind not in KINDS:
        raise LogError(f"unknown kind {kind!r} (known: {', '.join(KINDS)})", field="kind")
    cls = KINDS[kind]
    source = d.get("source")
    if source is None and kind != "video":
        raise LogError("missing required key", field="source")
    common: dict[str, Any] = {
        "source": "video" if source is None else _string(source, "source"),
        "latency_s": _opt(d, "latency_s", lambda v, k: _number(v, k, minimum=0.0)),
        "extra": {k: v for k, v in d.items() if k not in _COMMON and k not in cls._keys},
    }
    for k, v in common["extra"].items():
        bad = _nonfinite_path(v, k)
        if bad:
            raise LogError("expected finite numbers (NaN and Infinity are not JSON)", field=bad)
    if kind == "video":
        _check_format(d.get("format"))
    rec = cls._from(d, common)  # type: ignore[attr-defined]
    if video is not None:
        _check_frames(rec, video)
    return rec


def _log_error(reason: str, file: str | None, path: str | None) -> LogError:
    return LogError(reason, file=file, field=path)


def _check_format(fmt: Any) -> None:
    """The ``video`` line's optional ``"format"`` (``g2tr-log/N``, N <= 1): the one versioned
    reader, :func:`g2tr_belief.versioned.check_format`, with the log's error."""
    check_format(fmt, "g2tr-log", _LOG_VERSION, path="format", required=False, error=_log_error)


def _check_frames(rec: _Record, video: VideoInfo) -> None:
    n = video.n_frames
    if isinstance(rec, Track):
        if rec.start_frame >= n:
            raise LogError(f"frame {rec.start_frame} is past the video ({n} frames)",
                           field="start_frame")
        if rec.end_frame > n:
            raise LogError(f"run of {len(rec.boxes)} frames from {rec.start_frame} goes past the "
                           f"video ({n} frames)", field="boxes")
    elif isinstance(rec, (Detections, Choice, Occluder)):
        if rec.frame >= n:
            raise LogError(f"frame {rec.frame} is past the video ({n} frames)", field="frame")
    elif isinstance(rec, EventTime):
        duration = n / video.fps
        if rec.seconds > duration:
            raise LogError(f"{rec.seconds:g} s is past the video ({duration:g} s)", field="seconds")


@dataclass(frozen=True, slots=True)
class ObservationLog:
    """A validated log: the video line, the observations in file order, what lenient mode dropped."""

    video: VideoInfo
    records: tuple[Observation, ...]
    path: str | None = None
    dropped: tuple[LogError, ...] = ()

    def of_kind(self, cls: type[_Record]) -> list[Any]:
        return [r for r in self.records if isinstance(r, cls)]

    def __iter__(self) -> Iterator[Observation]:
        return iter(self.records)

    def __len__(self) -> int:
        return len(self.records)


def parse_log_lines(lines: Iterable[bytes | str], *, file: str | None = None,
                    lenient: bool = False) -> ObservationLog:
    """Validate and parse the lines of a log (bytes are decoded as UTF-8)."""
    video: VideoInfo | None = None
    records: list[Observation] = []
    dropped: list[LogError] = []
    saw_any = False
    seen_lines: dict[str, int] = {}  # canonical JSON of a record -> its line
    dense_frames: dict[tuple[str, int], int] = {}  # (source, frame) -> line
    for lineno, raw in enumerate(lines, start=1):
        try:
            if isinstance(raw, bytes):
                try:
                    text = raw.decode("utf-8")
                except UnicodeDecodeError as e:
                    raise LogError(f"not UTF-8 text (byte {e.start})") from None
            else:
                text = raw
            if not text.strip():
                continue
            saw_any = True
            try:
                # NaN/Infinity parse here and are refused by the field validators, which can
                # name the field
                d = json.loads(text)
            except json.JSONDecodeError as e:
                raise LogError(f"not valid JSON ({e.msg} at column {e.colno}); truncated line?") \
                    from None
            except RecursionError:
                raise LogError("not valid JSON: nested too deeply") from None
            except ValueError as e:  # e.g. an integer literal of more than 4300 digits
                raise LogError(f"not valid JSON ({e})") from None
            rec = record_from_dict(d, video)
            if isinstance(rec, VideoInfo):
                if video is not None:
                    raise LogError("a second 'video' line", field="kind")
                if records or dropped:
                    raise LogError("the 'video' line must be the first line", field="kind")
                video = rec
                continue
            if video is None:
                raise LogError("the first line must be a 'video' line", field="kind")
            _check_duplicate(rec, lineno, seen_lines, dense_frames)
            records.append(rec)  # type: ignore[arg-type]
        except LogError as e:
            err = e.located(file=file, line=lineno)
            if not lenient or video is None:
                raise err from None
            dropped.append(err)
    if not saw_any:
        raise LogError("empty log: expected a 'video' line first", file=file)
    if video is None:
        raise LogError("no 'video' line", file=file)
    return ObservationLog(video=video, records=tuple(records), path=file, dropped=tuple(dropped))


def _check_duplicate(rec: _Record, lineno: int, seen_lines: dict[str, int],
                     dense_frames: dict[tuple[str, int], int]) -> None:
    """Refuse a repeated record or a repeated detector frame (see the module docstring)."""
    key = json.dumps(rec.to_dict(), sort_keys=True)
    if key in seen_lines:
        raise LogError(f"duplicate of line {seen_lines[key]}", field="kind")
    if isinstance(rec, Detections) and rec.phrase is None:
        fk = (rec.source, rec.frame)
        if fk in dense_frames:
            raise LogError(f"frame {rec.frame} of source {rec.source!r} already reported at line "
                           f"{dense_frames[fk]} (duplicated frame)", field="frame")
        dense_frames[fk] = lineno
    seen_lines[key] = lineno


def read_log(path: str | os.PathLike[str], *, lenient: bool = False) -> ObservationLog:
    """Read and validate ``observations.jsonl``; see :func:`parse_log_lines`."""
    p = Path(path)
    try:
        data = p.read_bytes()
    except OSError as e:
        raise LogError(f"cannot read: {e.strerror}", file=str(p)) from None
    return parse_log_lines(data.splitlines(), file=str(p), lenient=lenient)


def write_log(path: str | os.PathLike[str], video: VideoInfo,
              records: Sequence[_Record]) -> None:
    """Write a log atomically (temporary file, then rename)."""
    from .atomic import atomic_write_text

    atomic_write_text(path, "".join(json.dumps(rec.to_dict(), allow_nan=False) + "\n"
                                    for rec in (video, *records)))
