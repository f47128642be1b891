"""Read a rendered scene folder's ground truth (CONTRACT.md §2) for the truth-reading sources.

Only the sources that simulate models from the truth (``oracle``, ``simulated``) read this; the
pixel models in ``models/opencv`` never do. ``truth.json`` holds per-frame amodal boxes, visible
fractions and carriers; the object classes, colours and container flags come from the script copy
``scene.json`` beside it (or from ``truth.json`` itself when it carries them).
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from g2tr_belief.geometry import box_size
from g2tr_belief.versioned import load_versioned, read_json

__all__ = ["TruthError", "ObjectTruth", "EventTruth", "QueryTruth", "SceneTruth", "load_truth", "truth_from_dict"]

FloatArray = NDArray[np.float64]


class TruthError(ValueError):
    """A bad ``truth.json`` or ``scene.json``: ``FILE: JSON_PATH: reason``."""

    def __init__(self, reason: str, *, file: str | None = None, path: str | None = None) -> None:
        self.reason, self.file, self.path = reason, file, path
        super().__init__(f"{file or '<truth>'}: {path + ': ' if path else ''}{reason}")


@dataclass(frozen=True, slots=True)
class ObjectTruth:
    """One object over the whole video.

    Attributes
    ----------
    id : object id of the script.
    cls : class word (``"cup"``).
    color : colour word, ``""`` when unknown.
    container : whether other objects can go into or under it.
    boxes : (T, 4) amodal boxes, px.
    visible : (T,) fraction of the box's area seen.
    carrier : (T,) id of the object whose box answers for this one at each frame.
    """

    id: str
    cls: str
    color: str
    container: bool
    boxes: FloatArray
    visible: FloatArray
    carrier: tuple[str, ...]

    @property
    def size(self) -> tuple[float, float]:
        """Box width and height at frame 0, px."""
        w, h = box_size(self.boxes[0])
        return float(w), float(h)


@dataclass(frozen=True, slots=True)
class EventTruth:
    """An action of the script as it happened, in frames (inclusive)."""

    index: int
    verb: str
    object: str
    target: str | None
    start_frame: int
    end_frame: int

    def participants(self) -> tuple[str, ...]:
        return (self.object,) if self.target is None else (self.object, self.target)


@dataclass(frozen=True, slots=True)
class QueryTruth:
    """A query with its answer (for evaluation and truth-reading sources only)."""

    index: int
    instruction: str
    answer: str
    answer_box: tuple[float, float, float, float]
    tags: tuple[str, ...]
    event: int | None = None  # index into events when truth.json names it
    #: a plural request's objects and their answer boxes (empty for a singular request)
    answers: tuple[str, ...] = ()
    answer_boxes: tuple[tuple[float, float, float, float], ...] = ()


@dataclass(frozen=True, slots=True)
class SceneTruth:
    """The ground truth of one rendered scene."""

    fps: float
    size: tuple[int, int]
    n_frames: int
    objects: Mapping[str, ObjectTruth]
    events: tuple[EventTruth, ...]
    queries: tuple[QueryTruth, ...]
    path: str | None = None
    extra: Mapping[str, Any] = field(default_factory=dict)

    @property
    def current_frame(self) -> int:
        return self.n_frames - 1

    @property
    def duration_s(self) -> float:
        return self.n_frames / self.fps

    def carrier_at(self, obj: str, frame: int) -> str:
        """The outermost visible holder of ``obj`` at ``frame`` (itself when free)."""
        return self.objects[obj].carrier[frame]

    def answer_box_of(self, obj: str, frame: int) -> FloatArray:
        """Box, px, that answers for ``obj`` at ``frame`` (its carrier's box)."""
        return self.objects[self.carrier_at(obj, frame)].boxes[frame]


def _num(v: Any, file: str, path: str) -> float:
    if isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v):
        raise TruthError(f"expected a finite number, got {v!r}", file=file, path=path)
    return float(v)


def _truth_error(reason: str, file: str | None, path: str | None) -> TruthError:
    return TruthError(reason, file=file, path=path)


def _get_object(d: Any, file: str) -> Mapping[str, Any]:
    if not isinstance(d, Mapping):
        raise TruthError(f"expected an object, got {type(d).__name__}", file=file, path="$")
    return d


def _get(d: Mapping[str, Any], key: str, file: str, path: str) -> Any:
    if not isinstance(d, Mapping):
        raise TruthError(f"expected an object, got {type(d).__name__}", file=file, path=path)
    if key not in d:
        raise TruthError(f"missing required key '{key}'", file=file, path=path)
    return d[key]


def _boxes(v: Any, n: int, file: str, path: str) -> FloatArray:
    if not isinstance(v, list) or len(v) != n:
        raise TruthError(f"expected {n} boxes (one per frame), got "
                         f"{len(v) if isinstance(v, list) else type(v).__name__}",
                         file=file, path=path)
    out = np.empty((n, 4))
    for i, b in enumerate(v):
        if not isinstance(b, list) or len(b) != 4:
            raise TruthError("expected a box [x1, y1, x2, y2]", file=file, path=f"{path}[{i}]")
        out[i] = [_num(c, file, f"{path}[{i}]") for c in b]
    out.setflags(write=False)
    return out


def load_truth(scene_dir: str | Path) -> SceneTruth:
    """Load ``SCENE_DIR/truth.json`` (and ``scene.json`` for classes and colours).

    Raises
    ------
    TruthError
        naming the file and the JSON path of the first bad field.
    """
    d = Path(scene_dir)
    tpath = d / "truth.json" if d.is_dir() else d
    tfile = str(tpath)
    t = read_json(tpath, error=_truth_error, what="a g2tr-truth document (a JSON object)")
    script: Any = {}
    spath = tpath.with_name("scene.json")
    if spath.exists():
        script = load_versioned(spath, "g2tr-scene", 1, path="$.format", required=False,
                                error=_truth_error, root="$").data
    return truth_from_dict(t, script, file=tfile)


def truth_from_dict(t: Any, script: Mapping[str, Any] | None = None, *,
                    file: str = "<truth>") -> SceneTruth:
    """Validate a decoded ``truth.json`` (with its script for classes) and build the record."""
    tfile = file
    load_versioned(_get_object(t, tfile), "g2tr-truth", 1, file=tfile, path="$.format",
                   error=_truth_error)
    fps = _num(_get(t, "fps", tfile, "$"), tfile, "$.fps")
    size = _get(t, "size", tfile, "$")
    if not isinstance(size, list) or len(size) != 2:
        raise TruthError("expected [width, height]", file=tfile, path="$.size")
    n = int(_num(_get(t, "n_frames", tfile, "$"), tfile, "$.n_frames"))
    if fps <= 0 or n <= 0:
        raise TruthError("fps and n_frames must be positive", file=tfile, path="$")

    sobj = {o.get("id"): o for o in (script or {}).get("objects", []) if isinstance(o, dict)}

    objs_raw = _get(t, "objects", tfile, "$")
    if not isinstance(objs_raw, dict) or not objs_raw:
        raise TruthError("expected a non-empty object of objects", file=tfile, path="$.objects")
    objects: dict[str, ObjectTruth] = {}
    for oid, o in objs_raw.items():
        p = f"$.objects.{oid}"
        boxes = _boxes(_get(o, "boxes", tfile, p), n, tfile, p + ".boxes")
        vis_raw = _get(o, "visible", tfile, p)
        if not isinstance(vis_raw, list) or len(vis_raw) != n:
            raise TruthError(f"expected {n} visible fractions", file=tfile, path=p + ".visible")
        vis = np.array([_num(v, tfile, f"{p}.visible[{i}]") for i, v in enumerate(vis_raw)])
        vis.setflags(write=False)
        car = _get(o, "carrier", tfile, p)
        if not isinstance(car, list) or len(car) != n or not all(isinstance(c, str) for c in car):
            raise TruthError(f"expected {n} carrier ids", file=tfile, path=p + ".carrier")
        so = sobj.get(oid, {})
        cls = o.get("class", so.get("class"))
        if not isinstance(cls, str):
            raise TruthError("no class for this object in truth.json or scene.json", file=tfile,
                             path=p)
        objects[oid] = ObjectTruth(id=oid, cls=cls, color=str(o.get("color", so.get("color", ""))),
                                   container=bool(o.get("container", so.get("container", False))),
                                   boxes=boxes, visible=vis, carrier=tuple(car))
    for oid, o in objects.items():
        for i, c in enumerate(o.carrier):
            if c not in objects:
                raise TruthError(f"unknown carrier id {c!r}", file=tfile,
                                 path=f"$.objects.{oid}.carrier[{i}]")

    events = []
    for i, e in enumerate(_get(t, "events", tfile, "$")):
        p = f"$.events[{i}]"
        obj = _get(e, "object", tfile, p)
        if obj not in objects:
            raise TruthError(f"unknown object id {obj!r}", file=tfile, path=p + ".object")
        tgt = e.get("target")
        if tgt is not None and tgt not in objects:
            raise TruthError(f"unknown object id {tgt!r}", file=tfile, path=p + ".target")
        s = int(_num(_get(e, "start_frame", tfile, p), tfile, p + ".start_frame"))
        en = int(_num(_get(e, "end_frame", tfile, p), tfile, p + ".end_frame"))
        if not 0 <= s <= en < n:
            raise TruthError(f"frames {s}..{en} outside 0..{n - 1} or reversed", file=tfile,
                             path=p)
        events.append(EventTruth(index=i, verb=str(_get(e, "verb", tfile, p)), object=obj,
                                 target=tgt, start_frame=s, end_frame=en))
    queries = []
    for i, q in enumerate(_get(t, "queries", tfile, "$")):
        p = f"$.queries[{i}]"
        ans = _get(q, "answer", tfile, p)
        if ans not in objects:
            raise TruthError(f"unknown object id {ans!r}", file=tfile, path=p + ".answer")
        ab = _boxes([_get(q, "answer_box", tfile, p)], 1, tfile, p + ".answer_box")[0]
        ev = q.get("event")
        if ev is not None and not (isinstance(ev, int) and 0 <= ev < len(events)):
            raise TruthError(f"event index {ev!r} out of range", file=tfile, path=p + ".event")
        members = q.get("answers", [])
        if not isinstance(members, list) or any(a not in objects for a in members):
            raise TruthError(f"expected a list of object ids, got {members!r}", file=tfile,
                             path=p + ".answers")
        mboxes = q.get("answer_boxes", [])
        if members and (not isinstance(mboxes, list) or len(mboxes) != len(members)):
            raise TruthError(f"expected {len(members)} boxes, one per answer", file=tfile,
                             path=p + ".answer_boxes")
        mb = _boxes(mboxes, len(members), tfile, p + ".answer_boxes") if members else None
        queries.append(QueryTruth(index=i, instruction=str(_get(q, "instruction", tfile, p)),
                                  answer=ans, answer_box=tuple(float(c) for c in ab),  # type: ignore[arg-type]
                                  tags=tuple(q.get("tags", [])), event=ev,
                                  answers=tuple(members),
                                  answer_boxes=() if mb is None else tuple(
                                      (float(b[0]), float(b[1]), float(b[2]), float(b[3]))
                                      for b in mb)))
    return SceneTruth(fps=fps, size=(int(size[0]), int(size[1])), n_frames=n, objects=objects,
                      events=tuple(events), queries=tuple(queries), path=tfile,
                      extra={k: v for k, v in t.items() if k not in
                             ("format", "fps", "size", "n_frames", "objects", "events", "queries")})
