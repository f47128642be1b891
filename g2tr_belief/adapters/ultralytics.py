"""Ultralytics results in, without importing ultralytics.

:func:`from_ultralytics` reads one ``ultralytics.engine.results.Results`` (what ``model(img)``
or ``model.track(img, persist=True)`` returns per image): ``result.boxes.xyxy`` (N, 4) in the
original image's pixels, ``.conf``, ``.cls``, ``.id`` (the tracker's ids, None without a tracker)
and ``result.names`` (class id -> word). Tensors on any device are accepted.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from typing import Any

import numpy as np

from ..observations import Detections
from ._common import AdapterError, check_boxes, detections_record, label_of, to_numpy

__all__ = ["from_ultralytics", "is_ultralytics"]


def is_ultralytics(obj: Any) -> bool:
    """Whether ``obj`` looks like an Ultralytics ``Results`` (``boxes.xyxy`` and ``names``)."""
    b = getattr(obj, "boxes", None)
    return b is not None and hasattr(b, "xyxy") and hasattr(obj, "names")


def from_ultralytics(result: Any, frame: int, *, source: str = "ultralytics",
                     class_names: Mapping[int, str] | Sequence[str] | None = None,
                     default_label: str = "object", drop_empty: bool = False) -> Detections:
    """One Ultralytics ``Results`` as a ``detections`` record.

    Parameters
    ----------
    result : one image's ``Results`` (``results[0]`` of a call on one frame).
    frame : the frame index of that image.
    source : the model's name, which picks its noise card (e.g. ``"yolo11n"``).
    class_names : overrides ``result.names``.
    drop_empty : leave out boxes of no area instead of raising.

    Raises
    ------
    AdapterError : no ``boxes`` (a classification or pose-only result), bad shapes or boxes.
    """
    where = type(result).__name__
    boxes_obj = getattr(result, "boxes", None)
    if boxes_obj is None or not hasattr(boxes_obj, "xyxy"):
        raise AdapterError("expected an Ultralytics detection result with 'boxes.xyxy'",
                           where=where, field="boxes")
    raw = to_numpy(boxes_obj.xyxy).reshape(-1, 4)
    n = len(raw)
    boxes, keep = check_boxes(raw, where, "boxes.xyxy", drop_empty=drop_empty)

    def column(name: str) -> np.ndarray | None:
        v = getattr(boxes_obj, name, None)
        if v is None:
            return None
        a = to_numpy(v).reshape(-1)
        if len(a) != n:
            raise AdapterError(f"expected {n} entries (one per box), got {len(a)}", where=where,
                               field=f"boxes.{name}")
        return a

    conf = column("conf")
    cls = column("cls")
    ids = column("id")
    names = class_names if class_names is not None else getattr(result, "names", None)
    scores = np.ones(n) if conf is None else conf.astype(np.float64)
    labels = [label_of(None if cls is None else int(cls[i]), names, default_label)
              for i in range(n)]
    extra: dict[str, Any] = {}
    if cls is not None:
        extra["class_ids"] = [int(c) for c in cls[keep]]
    return detections_record(frame, boxes[keep], scores[keep],
                             [lab for lab, k in zip(labels, keep, strict=True) if k],
                             source=source,
                             ids=None if ids is None else [int(i) for i in ids[keep]],
                             extra=extra, where=where)
