"""Adapters: the field's detection and tracking formats in and out of the contract's records.

None of them imports the library whose objects it reads (duck typing); the few that write another
library's objects import it when called and say which extra installs it when it is missing.

In (each returns contract records, CONTRACT.md §3, with ``source`` naming the model's card):

- :func:`from_supervision`: a supervision ``Detections`` of one frame (boxes, class ids or
  names, confidences, tracker ids; boxes from masks with ``boxes_from="mask"``);
- :func:`from_ultralytics`: an Ultralytics ``Results`` of one frame (``model.track`` ids too);
- :func:`as_detections`: either of the two, or a record, picked by duck typing (what
  ``Belief.observe_detections`` calls);
- :func:`read_coco` / :func:`coco_records`: COCO detection JSON (results list or dataset);
- :func:`read_mot` + :func:`mot_records`: MOTChallenge ``det.txt`` / ``gt.txt``;
- :func:`read_mask_video` / :func:`mask_tracks`: one label image per frame (SAM-2's masks) as
  tracker runs.

Out:

- :func:`tracks_to_mot` + :func:`write_mot`: the belief's tracks as MOTChallenge results;
- :func:`to_supervision`: the belief's tracks at a frame as ``sv.Detections``, the posterior's
  ``p`` as confidence.
"""

from typing import Any

from ..observations import Detections
from ._common import AdapterError
from .coco import coco_records, read_coco
from .masks import label_image, mask_tracks, read_mask_video, write_label_png
from .mot import (
    MotTable,
    format_mot,
    mot_records,
    parse_mot,
    read_mot,
    records_to_mot,
    tracks_to_mot,
    write_mot,
)
from .supervision import from_supervision, is_supervision, to_supervision
from .ultralytics import from_ultralytics, is_ultralytics

__all__ = [
    "AdapterError", "as_detections", "from_supervision", "to_supervision", "from_ultralytics",
    "read_coco", "coco_records", "MotTable", "read_mot", "parse_mot", "mot_records",
    "records_to_mot", "tracks_to_mot", "write_mot", "format_mot", "read_mask_video",
    "mask_tracks", "label_image", "write_label_png",
]


def as_detections(obj: Any, frame: int, *, source: str | None = None,
                  **kw: Any) -> Detections:
    """One frame's detections from a supervision ``Detections``, an Ultralytics ``Results``
    (or a list of one, as ``model(img)`` returns) or a ``detections`` record.

    ``source`` defaults to the library's name (``"supervision"``, ``"ultralytics"``); other
    keywords go to :func:`from_supervision` / :func:`from_ultralytics`.

    Raises
    ------
    AdapterError : an object of none of these kinds, or a record of another frame.
    """
    if isinstance(obj, Detections):
        if obj.frame != frame:
            raise AdapterError(f"a record of frame {obj.frame} given for frame {frame}",
                               where="Detections", field="frame")
        return obj
    if isinstance(obj, (list, tuple)) and len(obj) == 1 and is_ultralytics(obj[0]):
        obj = obj[0]
    if is_ultralytics(obj):
        return from_ultralytics(obj, frame, source=source or "ultralytics", **kw)
    if is_supervision(obj):
        return from_supervision(obj, frame, source=source or "supervision", **kw)
    raise AdapterError("expected supervision Detections, an Ultralytics Results or a "
                       "'detections' record", where=type(obj).__name__)
