"""COCO detection JSON in: a results list, or a whole dataset file, as one record per frame.

Two shapes are read:

- a **results list** (what ``pycocotools``' ``loadRes`` and most detectors' COCO export write):
  ``[{"image_id": 3, "category_id": 1, "bbox": [x, y, w, h], "score": 0.9}, ...]``;
- a **dataset** object ``{"images": [...], "annotations": [...], "categories": [...]}``, where
  the annotations may carry a ``score`` (results merged into a dataset) and, as in COCO-VID-style
  video sets, a ``track_id`` (or ``instance_id``).

``bbox`` is ``[x, y, width, height]`` in px, so our box is ``[x, y, x + w, y + h]``. Which frame
an image is: ``image_to_frame`` when given; else, for a dataset, each image's ``frame_id``
(COCO-VID) when every image has one, otherwise the images' order by ``file_name``; for a
results list without a mapping, ``image_id`` is the frame. Every image of a dataset is a frame the
detector looked at, so a frame with no annotation gets an empty record.
"""

from __future__ import annotations

import json
import math
import os
from collections.abc import Callable, Mapping
from pathlib import Path
from typing import Any

import numpy as np

from ..observations import Detections
from ._common import AdapterError, detections_record

__all__ = ["read_coco", "coco_records"]


def read_coco(path: str | os.PathLike[str], **kw: Any) -> list[Detections]:
    """Read a COCO JSON file; see :func:`coco_records` for the keywords."""
    p = Path(path)
    try:
        data = json.loads(p.read_text(encoding="utf-8"))
    except OSError as e:
        raise AdapterError(f"cannot read: {e.strerror}", where=str(p)) from None
    except (json.JSONDecodeError, UnicodeDecodeError) as e:
        raise AdapterError(f"not valid JSON ({e})", where=str(p)) from None
    return coco_records(data, file=str(p), **kw)


def coco_records(data: Any, *, source: str = "coco",
                 categories: Mapping[int, str] | None = None,
                 image_to_frame: Mapping[Any, int] | Callable[[Any], int] | None = None,
                 n_frames: int | None = None, min_score: float = 0.0,
                 file: str = "<coco>") -> list[Detections]:
    """COCO detections (a results list or a dataset object) as one record per frame.

    Parameters
    ----------
    data : the decoded JSON.
    source : the detector's name (its noise card).
    categories : category id -> word; a dataset's own ``categories`` are used otherwise, and a
        category with no name becomes ``"object"``.
    image_to_frame : image id -> frame index (a mapping or a function).
    n_frames : for a results list, also an empty record for every frame ``< n_frames`` with no
        detection (the detector ran on every frame).
    min_score : detections scoring below this are left out.

    Raises
    ------
    AdapterError : naming the file and the JSON path (``annotations[4].bbox``) of a bad value.
    """
    if isinstance(data, list):
        anns, anns_key, images = data, "", None
    elif isinstance(data, dict) and "annotations" in data:
        anns, anns_key = data["annotations"], "annotations"
        images = data.get("images")
        if not isinstance(anns, list):
            raise AdapterError("expected a list", where=file, field="annotations")
        if categories is None and isinstance(data.get("categories"), list):
            categories = {}
            for i, c in enumerate(data["categories"]):
                if not isinstance(c, dict) or "id" not in c:
                    raise AdapterError("expected {'id': ..., 'name': ...}", where=file,
                                       field=f"categories[{i}]")
                categories[c["id"]] = str(c.get("name") or "object")
    else:
        raise AdapterError("expected a COCO results list or an object with 'annotations'",
                           where=file)
    frame_of = _frames(images, image_to_frame, file)
    boxes: dict[int, list[list[float]]] = {}
    scores: dict[int, list[float]] = {}
    labels: dict[int, list[str]] = {}
    ids: dict[int, list[int]] = {}
    for i, a in enumerate(anns):
        where = f"{anns_key}[{i}]" if anns_key else f"[{i}]"
        if not isinstance(a, dict):
            raise AdapterError("expected an object", where=file, field=where)
        for k in ("image_id", "bbox"):
            if k not in a:
                raise AdapterError("missing required key", where=file, field=f"{where}.{k}")
        bb = a["bbox"]
        if (not isinstance(bb, list) or len(bb) != 4 or
                not all(isinstance(v, (int, float)) and not isinstance(v, bool) and
                        math.isfinite(v) for v in bb)):
            raise AdapterError(f"expected [x, y, width, height], got {bb!r}", where=file,
                               field=f"{where}.bbox")
        x, y, w, h = (float(v) for v in bb)
        if not (w > 0 and h > 0):
            raise AdapterError(f"expected a positive width and height, got {bb!r}", where=file,
                               field=f"{where}.bbox")
        s = a.get("score", 1.0)
        if isinstance(s, bool) or not isinstance(s, (int, float)) or not math.isfinite(s):
            raise AdapterError(f"expected a number, got {s!r}", where=file,
                               field=f"{where}.score")
        if s < min_score:
            continue
        f = frame_of(a["image_id"], f"{where}.image_id")
        cat = a.get("category_id")
        lab = "object" if categories is None or cat is None else categories.get(cat, "object")
        tid = a.get("track_id", a.get("instance_id"))
        boxes.setdefault(f, []).append([x, y, x + w, y + h])
        scores.setdefault(f, []).append(float(s))
        labels.setdefault(f, []).append(lab)
        ids.setdefault(f, []).append(int(tid) if isinstance(tid, int) and tid >= 0 else -1)
    frames = set(boxes)
    if isinstance(images, list):
        frames |= {frame_of(im.get("id"), f"images[{j}].id") for j, im in enumerate(images)}
    if n_frames is not None:
        if frames and max(frames) >= n_frames:
            raise AdapterError(f"frame {max(frames)} is past the video ({n_frames} frames)",
                               where=file, field="image_id")
        frames |= set(range(n_frames))
    out = []
    for f in sorted(frames):
        fid = ids.get(f, [])
        out.append(detections_record(
            f, np.array(boxes.get(f, []), dtype=np.float64).reshape(-1, 4),
            np.array(scores.get(f, []), dtype=np.float64), labels.get(f, []), source=source,
            ids=fid if any(i >= 0 for i in fid) else None, where=file))
    return out


def _frames(images: Any, mapping: Mapping[Any, int] | Callable[[Any], int] | None,
            file: str) -> Callable[[Any, str], int]:
    """image id -> frame, per the rules of the module docstring."""
    table: Mapping[Any, int] | None = None
    fn: Callable[[Any], int] | None = None
    if callable(mapping):
        fn = mapping
    elif mapping is not None:
        table = mapping
    elif images is not None:
        if not isinstance(images, list) or not all(isinstance(im, dict) and "id" in im
                                                   for im in images):
            raise AdapterError("expected a list of {'id': ..., 'file_name': ...}", where=file,
                               field="images")
        if images and all(isinstance(im.get("frame_id"), int) for im in images):
            table = {im["id"]: int(im["frame_id"]) for im in images}
        else:
            order = sorted(images, key=lambda im: (str(im.get("file_name", "")), str(im["id"])))
            table = {im["id"]: j for j, im in enumerate(order)}

    def frame_of(image_id: Any, field: str) -> int:
        if fn is not None:
            f = fn(image_id)
        elif table is not None:
            if image_id not in table:
                raise AdapterError(f"image {image_id!r} is not among the images", where=file,
                                   field=field)
            f = table[image_id]
        else:
            f = image_id
        if isinstance(f, bool) or not isinstance(f, (int, np.integer)) or f < 0:
            raise AdapterError(f"expected a frame index >= 0 for image {image_id!r}, got {f!r}",
                               where=file, field=field)
        return int(f)

    return frame_of
