"""MOTChallenge text files in and out: ``det.txt``, ``gt.txt`` and tracker results.

Every line is ``frame, id, bb_left, bb_top, bb_width, bb_height, conf, ...`` with frames counted
from 1 (MOTChallenge's convention; our frames count from 0, so frame ``f`` of a file is our
``f - 1``). ``det.txt`` has ``id = -1``; in ``gt.txt`` column 7 is a flag (0: ignore this box),
column 8 the class and column 9 the visibility; tracker results have ``-1, -1, -1`` after
``conf``. Boxes are kept as written (``x1 = bb_left``, ``x2 = bb_left + bb_width``): the
evaluators compare boxes with boxes, so no pixel shift is applied either way.

:func:`read_mot` gives a :class:`MotTable` (arrays, one row per line), :func:`mot_records` turns
it into one ``detections`` record per frame (a tracker's ids in the extra key ``ids``), and
:func:`tracks_to_mot` / :func:`records_to_mot` with :func:`write_mot` write the belief's tracks
(or any records) as a results file TrackEval and py-motmetrics read.
"""

from __future__ import annotations

import math
import os
from collections.abc import Iterable, Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from ..observations import Detections
from ._common import AdapterError, detections_record

__all__ = ["MotTable", "read_mot", "parse_mot", "mot_records", "records_to_mot",
           "tracks_to_mot", "write_mot", "format_mot"]

FloatArray = NDArray[np.float64]


@dataclass(frozen=True, slots=True, eq=False)
class MotTable:
    """Rows of a MOTChallenge file, 0-based frames.

    Attributes
    ----------
    frames : (N,) int, our frame index (the file's frame minus 1).
    ids : (N,) int, object id (-1 in ``det.txt``).
    boxes : (N, 4) float px, ``[x1, y1, x2, y2]``.
    scores : (N,) float, the ``conf`` column (the ignore flag in ``gt.txt``).
    classes : (N,) int, the class column of ``gt.txt`` (-1 where absent).
    visibility : (N,) float, the visibility column of ``gt.txt`` (-1 where absent).
    """

    frames: NDArray[np.int64]
    ids: NDArray[np.int64]
    boxes: FloatArray
    scores: FloatArray
    classes: NDArray[np.int64]
    visibility: FloatArray

    def __post_init__(self) -> None:
        n = len(self.frames)
        for name in ("ids", "boxes", "scores", "classes", "visibility"):
            if len(getattr(self, name)) != n:
                raise ValueError(f"MotTable: field {name!r}: expected {n} rows, got "
                                 f"{len(getattr(self, name))}")
        for name in ("frames", "ids", "boxes", "scores", "classes", "visibility"):
            getattr(self, name).setflags(write=False)

    def __len__(self) -> int:
        return len(self.frames)

    @classmethod
    def from_rows(cls, frames: Any, ids: Any, boxes: Any, scores: Any | None = None,
                  classes: Any | None = None, visibility: Any | None = None) -> MotTable:
        f = np.asarray(frames, dtype=np.int64).reshape(-1)
        n = len(f)
        return cls(frames=f, ids=np.asarray(ids, dtype=np.int64).reshape(-1),
                   boxes=np.asarray(boxes, dtype=np.float64).reshape(-1, 4),
                   scores=np.ones(n) if scores is None else
                   np.asarray(scores, dtype=np.float64).reshape(-1),
                   classes=np.full(n, -1, dtype=np.int64) if classes is None else
                   np.asarray(classes, dtype=np.int64).reshape(-1),
                   visibility=np.full(n, -1.0) if visibility is None else
                   np.asarray(visibility, dtype=np.float64).reshape(-1))

    def at(self, frame: int) -> tuple[NDArray[np.int64], FloatArray]:
        """``(ids (K,), boxes (K, 4))`` of the rows at ``frame``."""
        sel = self.frames == frame
        return self.ids[sel], self.boxes[sel]

    def where(self, keep: NDArray[np.bool_]) -> MotTable:
        return MotTable(frames=self.frames[keep], ids=self.ids[keep], boxes=self.boxes[keep],
                        scores=self.scores[keep], classes=self.classes[keep],
                        visibility=self.visibility[keep])


def parse_mot(lines: Iterable[str], *, file: str = "<mot>") -> MotTable:
    """Parse MOTChallenge lines (comma- or space-separated; blank lines skipped).

    Raises
    ------
    AdapterError : naming the file, the line and the column of a bad value.
    """
    cols = ("frame", "id", "bb_left", "bb_top", "bb_width", "bb_height", "conf", "class",
            "visibility")
    rows: list[list[float]] = []
    for lineno, raw in enumerate(lines, start=1):
        text = raw.strip()
        if not text:
            continue
        parts = [p for p in text.replace(",", " ").split()]
        if len(parts) < 6:
            raise AdapterError(f"expected at least 6 values (frame, id, bb_left, bb_top, "
                               f"bb_width, bb_height), got {len(parts)}", where=file,
                               line=lineno)
        vals: list[float] = []
        for i, p in enumerate(parts[:9]):
            try:
                v = float(p)
            except ValueError:
                raise AdapterError(f"not a number: {p!r}", where=file, line=lineno,
                                   field=cols[i]) from None
            if not math.isfinite(v):
                raise AdapterError(f"not a finite number: {p!r}", where=file, line=lineno,
                                   field=cols[i])
            vals.append(v)
        if not vals[0].is_integer() or vals[0] < 1:
            raise AdapterError(f"expected a frame number >= 1, got {parts[0]!r}", where=file,
                               line=lineno, field="frame")
        if not vals[1].is_integer():
            raise AdapterError(f"expected an integer id, got {parts[1]!r}", where=file,
                               line=lineno, field="id")
        if not (vals[4] > 0 and vals[5] > 0):
            raise AdapterError(f"expected a positive width and height, got {parts[4]}, "
                               f"{parts[5]}", where=file, line=lineno,
                               field="bb_width" if vals[4] <= 0 else "bb_height")
        while len(vals) < 9:
            vals.append(1.0 if len(vals) == 6 else -1.0)
        rows.append(vals)
    a = np.array(rows, dtype=np.float64).reshape(-1, 9)
    return MotTable.from_rows(
        frames=a[:, 0].astype(np.int64) - 1, ids=a[:, 1].astype(np.int64),
        boxes=np.column_stack([a[:, 2], a[:, 3], a[:, 2] + a[:, 4], a[:, 3] + a[:, 5]]),
        scores=a[:, 6], classes=np.where(np.isfinite(a[:, 7]), a[:, 7], -1).astype(np.int64),
        visibility=a[:, 8])


def read_mot(path: str | os.PathLike[str]) -> MotTable:
    """Read a MOTChallenge ``det.txt``, ``gt.txt`` or results file; see :func:`parse_mot`."""
    p = Path(path)
    try:
        text = p.read_text(encoding="utf-8")
    except OSError as e:
        raise AdapterError(f"cannot read: {e.strerror}", where=str(p)) from None
    return parse_mot(text.splitlines(), file=str(p))


def mot_records(table: MotTable, *, source: str = "motchallenge",
                labels: Mapping[int, str] | None = None, label: str = "object",
                n_frames: int | None = None, ground_truth: bool = False,
                classes: Sequence[int] | None = None) -> list[Detections]:
    """One ``detections`` record per frame of ``table``.

    Parameters
    ----------
    source : the detector's name (its noise card).
    labels : class column -> word (``gt.txt``); other rows get ``label``.
    n_frames : also an empty record for every frame ``< n_frames`` without rows (the detector
        looked at every frame and found nothing there).
    ground_truth : the table is a ``gt.txt``: rows flagged 0 are left out and the flag is not
        a score (every box scores 1).
    classes : keep only rows of these classes (``gt.txt``'s column 8).

    Ids ``>= 0`` go to the records' extra key ``ids`` (the belief treats them as a tracker's
    runs); a frame without any such id has no ``ids``.
    """
    keep = np.ones(len(table), dtype=bool)
    if ground_truth:
        keep &= table.scores != 0
    if classes is not None:
        keep &= np.isin(table.classes, np.asarray(list(classes), dtype=np.int64))
    t = table.where(keep)
    if len(t) and n_frames is not None and int(t.frames.max()) >= n_frames:
        raise AdapterError(f"frame {int(t.frames.max()) + 1} is past the video "
                           f"({n_frames} frames)", where="MotTable", field="frame")
    frames = sorted(set(t.frames.tolist()) | (set(range(n_frames)) if n_frames else set()))
    out = []
    for f in frames:
        sel = t.frames == f
        ids = t.ids[sel]
        scores = np.ones(int(sel.sum())) if ground_truth else t.scores[sel]
        labs = [label if labels is None else labels.get(int(c), label) for c in t.classes[sel]]
        out.append(detections_record(f, t.boxes[sel], scores, labs, source=source,
                                     ids=ids.tolist() if (ids >= 0).any() else None,
                                     where="MotTable"))
    return out


def records_to_mot(records: Iterable[Any]) -> MotTable:
    """The ``detections`` records' boxes as MOT rows (ids from the extra key ``ids``, else -1)."""
    fr: list[int] = []
    ids: list[int] = []
    bx: list[FloatArray] = []
    sc: list[float] = []
    for r in records:
        if not isinstance(r, Detections):
            continue
        rid = r.extra.get("ids")
        for i in range(len(r.boxes)):
            fr.append(r.frame)
            ids.append(int(rid[i]) if isinstance(rid, list) and i < len(rid) else -1)
            bx.append(r.boxes[i])
            sc.append(float(r.scores[i]))
    return _sorted(MotTable.from_rows(fr, ids, np.array(bx).reshape(-1, 4), sc))


def tracks_to_mot(tracks: Any, *, seen_only: bool = True, id_offset: int = 1) -> MotTable:
    """The belief's tracks as tracker results.

    Parameters
    ----------
    tracks : a :class:`~g2tr_belief.Belief` (its ``track_views()``) or TrackViews.
    seen_only : only the frames a detection was assigned to the track (what a tracker reports);
        otherwise also the frames it coasted on its estimate.
    id_offset : MOTChallenge ids count from 1, ours from 0: track ``k`` is written as
        ``k + id_offset``.

    Returns
    -------
    MotTable with ``scores`` 1.
    """
    views = tracks.track_views() if hasattr(tracks, "track_views") else list(tracks)
    fr: list[NDArray[np.int64]] = []
    ids: list[NDArray[np.int64]] = []
    bx: list[FloatArray] = []
    for tv in views:
        sel = np.asarray(tv.seen, dtype=bool) if seen_only else np.ones(len(tv.frames), bool)
        fr.append(np.asarray(tv.frames, dtype=np.int64)[sel])
        ids.append(np.full(int(sel.sum()), int(tv.id) + id_offset, dtype=np.int64))
        bx.append(np.asarray(tv.boxes, dtype=np.float64)[sel])
    if not fr:
        return MotTable.from_rows([], [], np.zeros((0, 4)))
    return _sorted(MotTable.from_rows(np.concatenate(fr), np.concatenate(ids),
                                      np.concatenate(bx)))


def _sorted(t: MotTable) -> MotTable:
    order = np.lexsort((t.ids, t.frames))
    return t.where(order)  # type: ignore[arg-type]


def _num(v: float) -> str:
    """A number as MOTChallenge files write them: integers bare, else up to 3 decimals."""
    if float(v).is_integer():
        return str(int(v))
    s = f"{v:.3f}".rstrip("0").rstrip(".")
    return "0" if s == "-0" else s


def format_mot(table: MotTable, *, kind: str = "results") -> str:
    """The text of a MOTChallenge file: ``kind`` ``"results"`` (``..., conf, -1, -1, -1``),
    ``"det"`` (the same) or ``"gt"`` (``..., flag, class, visibility``)."""
    if kind not in ("results", "det", "gt"):
        raise ValueError(f"format_mot: field 'kind': expected 'results', 'det' or 'gt', got "
                         f"{kind!r}")
    lines = []
    for i in range(len(table)):
        x1, y1, x2, y2 = (float(v) for v in table.boxes[i])
        head = [str(int(table.frames[i]) + 1), str(int(table.ids[i])), _num(x1), _num(y1),
                _num(x2 - x1), _num(y2 - y1), _num(float(table.scores[i]))]
        tail = ([str(int(table.classes[i])), _num(float(table.visibility[i]))] if kind == "gt"
                else ["-1", "-1", "-1"])
        lines.append(",".join(head + tail) + "\n")
    return "".join(lines)


def write_mot(path: str | os.PathLike[str], table: MotTable, *, kind: str = "results") -> Path:
    """Write ``table`` as a MOTChallenge file (atomically); see :func:`format_mot`."""
    from ..atomic import atomic_write_text

    p = Path(path)
    atomic_write_text(p, format_mot(table, kind=kind))
    return p
