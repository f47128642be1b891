"""What every adapter shares: its error, array conversion, and building a checked record."""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from typing import Any

import numpy as np
from numpy.typing import NDArray

from ..observations import Detections

FloatArray = NDArray[np.float64]


class AdapterError(ValueError):
    """Input an adapter cannot turn into records: which file or object, where in it, and why.

    ``str(err)`` is one line, ``"WHERE: field 'FIELD': REASON"``, where ``WHERE`` is the file (with
    its line for text formats) or the kind of object that was given.
    """

    def __init__(self, reason: str, *, where: str = "<input>", line: int | None = None,
                 field: str | None = None) -> None:
        self.reason, self.where, self.line, self.field = reason, where, line, field
        loc = where if line is None else f"{where}:{line}"
        fld = f" field '{field}':" if field else ""
        super().__init__(f"{loc}:{fld} {reason}")


def missing(library: str, extra: str) -> AdapterError:
    """The error for an optional library that is not installed."""
    return AdapterError(f"needs the optional library {library!r}: pip install "
                        f"'g2tr-belief[{extra}]' (or pip install {library})", where=library)


def to_numpy(x: Any) -> NDArray[Any]:
    """A numpy array from a numpy array, a list, or a torch tensor on any device (duck typed:
    anything with ``.detach()``/``.cpu()``/``.numpy()``), without importing torch."""
    if x is None:
        raise TypeError("expected an array, got None")
    for step in ("detach", "cpu"):
        f = getattr(x, step, None)
        if callable(f) and not isinstance(x, np.ndarray):
            x = f()
    f = getattr(x, "numpy", None)
    if callable(f) and not isinstance(x, np.ndarray):
        x = f()
    return np.asarray(x)


def check_boxes(b: Any, where: str, field: str = "xyxy", *, line: int | None = None,
                drop_empty: bool = False) -> tuple[FloatArray, NDArray[np.bool_]]:
    """``(N, 4)`` float64 boxes and the mask of those kept.

    Non-finite boxes are always refused; zero-area or inverted ones are refused unless
    ``drop_empty`` (then they are left out and the mask says which).
    """
    a = np.asarray(b, dtype=np.float64)
    if a.size == 0:
        return np.zeros((0, 4)), np.zeros(0, dtype=bool)
    if a.ndim != 2 or a.shape[1] != 4:
        raise AdapterError(f"expected boxes of shape (N, 4), got {a.shape}", where=where,
                           field=field, line=line)
    bad = ~np.isfinite(a).all(axis=1)
    if bad.any():
        i = int(np.flatnonzero(bad)[0])
        raise AdapterError(f"box {i} is not finite: {a[i].tolist()}", where=where,
                           field=f"{field}[{i}]", line=line)
    empty = ~((a[:, 2] > a[:, 0]) & (a[:, 3] > a[:, 1]))
    if empty.any() and not drop_empty:
        i = int(np.flatnonzero(empty)[0])
        raise AdapterError(f"box {i} {a[i].tolist()} has no area (need x1 < x2 and y1 < y2; "
                           "drop_empty=True leaves such boxes out)", where=where,
                           field=f"{field}[{i}]", line=line)
    return a, ~empty


def label_of(class_id: int | None, names: Mapping[int, str] | Sequence[str] | None,
             default: str) -> str:
    """The class word of ``class_id`` from ``names`` (a dict or a list), else ``default``."""
    if class_id is None or names is None:
        return default
    if isinstance(names, Mapping):
        v = names.get(int(class_id))
    else:
        v = names[int(class_id)] if 0 <= int(class_id) < len(names) else None
    return default if v is None else str(v)


def detections_record(frame: int, boxes: FloatArray, scores: FloatArray,
                      labels: Sequence[str], *, source: str, ids: Sequence[int] | None = None,
                      phrase: str | None = None, extra: Mapping[str, Any] | None = None,
                      where: str = "<input>") -> Detections:
    """One contract record (``detections``, CONTRACT.md §3); ``ids`` (a tracker's object ids,
    -1 for none) go to the extra key ``ids``, which the belief reads as tracker runs."""
    if isinstance(frame, bool) or not float(frame).is_integer() or frame < 0:
        raise AdapterError(f"expected a frame index >= 0, got {frame!r}", where=where,
                           field="frame")
    if not isinstance(source, str) or not source:
        raise AdapterError("expected a non-empty source name (the model's card)", where=where,
                           field="source")
    s = np.asarray(scores, dtype=np.float64).reshape(-1)
    if not np.isfinite(s).all():
        raise AdapterError("scores must be finite", where=where, field="confidence")
    ex: dict[str, Any] = dict(extra or {})
    if ids is not None:
        ex["ids"] = [int(i) for i in ids]
    for k, v in ex.items():
        if isinstance(v, float) and not math.isfinite(v):
            raise AdapterError("expected a finite number", where=where, field=k)
    return Detections(source=source, frame=int(frame), boxes=boxes, scores=s,
                      labels=tuple(labels), phrase=phrase, extra=ex)
