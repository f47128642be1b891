"""supervision's ``Detections`` in and out, without importing supervision on the way in.

In: :func:`from_supervision` reads any object with supervision's fields (``xyxy``, and where set
``confidence``, ``class_id``, ``tracker_id``, ``mask``, ``data["class_name"]``): one
``detections`` record of one frame. A tracker's ``tracker_id`` goes to the record's extra key
``ids``, which the belief takes as "these boxes are one object" (a tracker run).

Out: :func:`to_supervision` turns the belief's tracks at one frame into ``sv.Detections`` with
``tracker_id`` (the track id), ``class_name`` (the most probable class word) and, given a
posterior, ``confidence`` = the posterior's probability that the track is the query's target,
so supervision's annotators draw our belief over any image.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from typing import Any

import numpy as np

from ..geometry import mask_boxes
from ..observations import Detections
from ._common import AdapterError, check_boxes, detections_record, label_of, missing, to_numpy

__all__ = ["from_supervision", "to_supervision", "is_supervision"]


def is_supervision(obj: Any) -> bool:
    """Whether ``obj`` looks like ``sv.Detections`` (an ``xyxy`` array and a ``tracker_id``
    attribute)."""
    return hasattr(obj, "xyxy") and hasattr(obj, "tracker_id") and hasattr(obj, "class_id")


def from_supervision(detections: Any, frame: int, *, source: str = "supervision",
                     class_names: Mapping[int, str] | Sequence[str] | None = None,
                     boxes_from: str = "xyxy", default_label: str = "object",
                     default_score: float = 1.0, drop_empty: bool = False,
                     phrase: str | None = None) -> Detections:
    """One frame of supervision detections as a ``detections`` record.

    Parameters
    ----------
    detections : ``sv.Detections`` (or anything with its fields), N boxes.
    frame : the frame index (0 is the video's first frame).
    source : the model's name, which picks its noise card (e.g. ``"grounding-dino"``).
    class_names : class id -> word, used when ``data["class_name"]`` is absent (Ultralytics'
        ``model.names``); without either every label is ``default_label``.
    boxes_from : ``"xyxy"`` (the detector's boxes) or ``"mask"`` (each mask's tight box,
        :func:`~g2tr_belief.geometry.mask_boxes`; a segmenter's boxes).
    default_score : the score of every box when ``confidence`` is None.
    drop_empty : leave out boxes of no area instead of raising.
    phrase : the grounded phrase, for a phrase grounder's answer.

    Raises
    ------
    AdapterError : a field of the wrong shape, a non-finite or empty box.
    """
    where = type(detections).__name__
    if not hasattr(detections, "xyxy"):
        raise AdapterError("expected supervision Detections (an object with 'xyxy')",
                           where=where, field="xyxy")
    if boxes_from == "xyxy":
        raw = to_numpy(detections.xyxy)
    elif boxes_from == "mask":
        m = getattr(detections, "mask", None)
        if m is None:
            raise AdapterError("boxes_from='mask' but the detections carry no masks",
                               where=where, field="mask")
        raw = mask_boxes(to_numpy(m))
    else:
        raise AdapterError(f"boxes_from: expected 'xyxy' or 'mask', got {boxes_from!r}",
                           where=where, field="boxes_from")
    n = len(raw)
    boxes, keep = check_boxes(raw, where, "xyxy" if boxes_from == "xyxy" else "mask",
                              drop_empty=drop_empty)

    def column(name: str) -> np.ndarray | None:
        v = getattr(detections, name, None)
        if v is None:
            return None
        a = to_numpy(v).reshape(-1)
        if len(a) != n:
            raise AdapterError(f"expected {n} entries (one per box), got {len(a)}", where=where,
                               field=name)
        return a

    conf = column("confidence")
    scores = np.full(n, float(default_score)) if conf is None else conf.astype(np.float64)
    cls = column("class_id")
    trk = column("tracker_id")
    data = getattr(detections, "data", None) or {}
    names_col = data.get("class_name") if isinstance(data, Mapping) else None
    if names_col is not None:
        names_col = np.asarray(names_col).reshape(-1)
        if len(names_col) != n:
            raise AdapterError(f"expected {n} entries (one per box), got {len(names_col)}",
                               where=where, field="data['class_name']")
        labels = [str(x) if x is not None and str(x) else default_label for x in names_col]
    else:
        labels = [label_of(None if cls is None else int(cls[i]), class_names, default_label)
                  for i in range(n)]
    extra: dict[str, Any] = {}
    if cls is not None:
        extra["class_ids"] = [int(c) for c in cls[keep]]
    ids = None if trk is None else [int(t) for t in trk[keep]]
    return detections_record(frame, boxes[keep], scores[keep],
                             [lab for lab, k in zip(labels, keep, strict=True) if k],
                             source=source, ids=ids, phrase=phrase, extra=extra, where=where)


def to_supervision(tracks: Any, frame: int, *, posterior: Any = None,
                   seen_only: bool = True) -> Any:
    """The tracks at ``frame`` as ``sv.Detections`` (needs supervision).

    Parameters
    ----------
    tracks : a :class:`~g2tr_belief.Belief` (its ``track_views()``) or a sequence of
        :class:`~g2tr_belief.history.TrackView`.
    frame : the frame.
    posterior : a :class:`~g2tr_belief.Posterior`, whose ``p`` becomes ``confidence``. At the
        posterior's own frame (the answer frame) a track's confidence is the mass of the answers
        whose box is that track's box: the contract's ``p``, so the cup that holds the hidden
        ball carries the ball's mass. At any other frame it is the probability that the track
        is the target (``target_p``). Without a posterior ``confidence`` is None.
    seen_only : only tracks a detection was assigned to at ``frame``; otherwise also the
        tracks coasting on their last estimate there.

    Returns
    -------
    ``sv.Detections`` with ``xyxy`` (K, 4) float, ``tracker_id`` (K,) int (our track ids),
    ``class_id`` (K,) int (index into the sorted class words of the K tracks), ``confidence``
    (K,) float or None, and ``data["class_name"]``; tracks sorted by id.
    """
    try:
        import supervision as sv
    except ImportError:
        raise missing("supervision", "peers") from None
    views = tracks.track_views() if hasattr(tracks, "track_views") else list(tracks)
    rows: list[tuple[int, np.ndarray, str]] = []
    for tv in sorted(views, key=lambda t: t.id):
        i = np.searchsorted(tv.frames, frame)
        if i >= len(tv.frames) or int(tv.frames[i]) != frame:
            continue
        if seen_only and not bool(tv.seen[i]):
            continue
        rows.append((int(tv.id), np.asarray(tv.boxes[i], dtype=np.float64),
                     tv.top_class or "object"))
    words = sorted({w for _, _, w in rows})
    xyxy = np.array([b for _, b, _ in rows], dtype=np.float64).reshape(-1, 4)
    conf = None
    if posterior is not None:
        conf = np.array([float(v) for v in _track_p(posterior, frame, [k for k, _, _ in rows])],
                        dtype=np.float64)
    return sv.Detections(xyxy=xyxy, confidence=conf,
                         class_id=np.array([words.index(w) for _, _, w in rows], dtype=int),
                         tracker_id=np.array([k for k, _, _ in rows], dtype=int),
                         data={"class_name": np.array([w for _, _, w in rows], dtype=str)})


def _track_p(posterior: Any, frame: int, ids: Sequence[int]) -> list[float]:
    """Per track id, the posterior's mass on it at ``frame`` (see :func:`to_supervision`)."""
    if int(posterior.frame) != int(frame):
        return [float(posterior.target_p.get(k, 0.0)) for k in ids]
    mass: dict[int, float] = {}
    for c in posterior.candidates:
        car = c.carrier
        if c.box is None or not isinstance(car, str) or not car[1:].isdigit():
            continue
        mass[int(car[1:])] = mass.get(int(car[1:]), 0.0) + float(c.p)
    return [mass.get(k, 0.0) for k in ids]
