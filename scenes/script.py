"""Scene scripts (CONTRACT.md §1): frozen records and a validating loader.

:func:`load_script` checks a script against ``scene.schema.json`` and then against the rules a
schema cannot express. Every failure raises :class:`ScriptError`, whose one-line ``str`` names the
file, the JSON path (``actions[2].target``) and the rule broken.

Rules beyond the schema (each has a test in ``tests/scenes/test_script.py``):

- ``format`` is ``g2tr-scene/1``; a later version is refused, not guessed at.
- sizes (image, object) are positive; object ids are unique; every id an action or query names
  exists; an object's starting box lies inside the image and overlaps no other object's.
- ``start < end <= duration``; actions do not overlap in time (touching is allowed); an action
  carries only the keys of its verb; ``object`` and ``target`` differ; a ``to`` keeps the object's
  box inside the image.
- the hand needs :data:`HAND_TIME` seconds to leave after the last action, and must be out of view
  at the current (last) frame, ``(n_frames - 1) / fps``.
- ``put_in`` and ``cover`` need a container (``container: true``) and an object that fits in or
  under it (both extents no larger); a container that covers something holds nothing else and
  nothing can be put into it; ``uncover`` lifts a container that covers something; ``take_out``
  takes an object that is in that container; ``stack`` puts an object no larger than the target,
  and smaller in at least one extent, so the target stays partly visible.
- an object that a hand acts on must be in view (not inside or under another); nothing can be
  covered or put away while something is stacked on it.
"""

from __future__ import annotations

import json
import math
import re
from collections.abc import Mapping
from dataclasses import dataclass
from functools import lru_cache
from importlib import resources
from pathlib import Path
from typing import Any, cast

import jsonschema

__all__ = [
    "ScriptError", "ObjectSpec", "Action", "QuerySpec", "Script", "load_script", "VERBS",
    "VERB_KEYS", "HAND_TIME", "FORMAT", "CONTAINER_CLASSES", "default_shape",
]

FORMAT = "g2tr-scene/1"
_FORMAT_VERSION = 1

#: Seconds the hand takes to enter the view and reach the object before ``start``, and to leave
#: the view after ``end``.
HAND_TIME = 0.6

#: Keys each verb takes besides ``verb``, ``object``, ``start``, ``end``: (required, optional).
VERB_KEYS: dict[str, tuple[tuple[str, ...], tuple[str, ...]]] = {
    "move": (("to",), ()),
    "push": (("to",), ()),
    "pick_place": (("to",), ()),
    "drop": (("to",), ()),
    "wipe": ((), ("region",)),
    "pour": (("target",), ()),
    "put_in": (("target",), ()),
    "take_out": (("target", "to"), ()),
    "cover": (("target",), ()),
    "uncover": (("to",), ()),
    "stack": (("target",), ()),
    "swap": (("target",), ()),
}
VERBS: tuple[str, ...] = tuple(VERB_KEYS)

#: Classes that are containers unless the script says otherwise.
CONTAINER_CLASSES = frozenset({"cup", "bowl", "box", "mug", "glass", "basket", "jar"})
_CIRCLE = frozenset({"cup", "bowl", "ball", "apple", "orange", "can", "plate", "mug", "glass",
                     "jar", "tomato"})
_ELLIPSE = frozenset({"lemon", "egg", "pear", "potato"})

_TAG_PAIRS = (("SH", "MH"), ("SS", "SC"), ("CO", "PO"), ("SI", "MI"))


def default_shape(cls: str) -> str:
    """Silhouette family of a class when the script names none: ``circle``, ``ellipse`` or
    ``rect``."""
    if cls in _CIRCLE:
        return "circle"
    if cls in _ELLIPSE:
        return "ellipse"
    return "rect"


class ScriptError(ValueError):
    """A bad scene script. ``str(err)`` is ``"FILE: PATH: RULE"`` on one line."""

    def __init__(self, reason: str, *, file: str | None = None, path: str = "") -> None:
        self.reason = reason
        self.file = file or "<script>"
        self.path = path or "$"
        # one line whatever the input holds (a JSON key may contain a newline)
        line = f"{self.file}: {self.path}: {reason}"
        super().__init__(line.replace("\r", "\\r").replace("\n", "\\n"))


@dataclass(frozen=True, slots=True)
class ObjectSpec:
    """One object on the table.

    Attributes
    ----------
    id, cls, color : identity, class word and colour word.
    size : ``(w, h)`` extent of its box seen from the camera, px.
    at : ``(cx, cy)`` starting centre, px.
    container : whether things can be put in it or covered by it.
    shape : ``circle``, ``ellipse`` or ``rect`` (silhouette family).
    texture : optional texture word (drawing only).
    inverted : a container that starts upside down (optional key ``inverted``; the cups of a
        shell game); ``uncover`` puts a container back the way it started.
    """

    id: str
    cls: str
    color: str
    size: tuple[float, float]
    at: tuple[float, float]
    container: bool
    shape: str
    texture: str | None = None
    inverted: bool = False


@dataclass(frozen=True, slots=True)
class Action:
    """One hand action between ``start`` and ``end`` seconds; ``index`` is its place in the
    script's ``actions`` list (for error paths)."""

    verb: str
    object: str
    start: float
    end: float
    target: str | None = None
    to: tuple[float, float] | None = None
    region: tuple[float, float, float, float] | None = None
    index: int = 0


@dataclass(frozen=True, slots=True)
class QuerySpec:
    """An instruction with its evaluation-only ``answer`` id and ``tags``; a plural request
    ("all the cups I poured into") has ``answers``, the ids of every object it asks for
    (``answer`` is then one of them), empty for a singular one."""

    instruction: str
    answer: str | None
    tags: tuple[str, ...]
    answers: tuple[str, ...] = ()


@dataclass(frozen=True, slots=True)
class Script:
    """A validated scene script. ``actions`` are sorted by ``start``; ``raw_json`` is the input
    as canonical JSON text (what ``scene.json`` receives)."""

    format: str
    name: str
    fps: float
    size: tuple[int, int]
    duration: float
    seed: int
    objects: tuple[ObjectSpec, ...]
    actions: tuple[Action, ...]
    queries: tuple[QuerySpec, ...]
    source: str
    raw_json: str

    @property
    def n_frames(self) -> int:
        """``round(duration * fps)``."""
        return int(round(self.duration * self.fps))

    @property
    def ids(self) -> tuple[str, ...]:
        return tuple(o.id for o in self.objects)

    def object(self, oid: str) -> ObjectSpec:
        for o in self.objects:
            if o.id == oid:
                return o
        raise KeyError(oid)

    def to_dict(self) -> dict[str, Any]:
        """The script as a JSON-ready dict (a copy of the input)."""
        return json.loads(self.raw_json)


@lru_cache(maxsize=1)
def _schema() -> dict[str, Any]:
    text = resources.files("scenes").joinpath("scene.schema.json").read_text(encoding="utf-8")
    return json.loads(text)


def _jpath(parts: Any) -> str:
    out = ""
    for p in parts:
        out += f"[{p}]" if isinstance(p, int) else (f".{p}" if out else str(p))
    return out or "$"


def _boxes_overlap(a: tuple[float, ...], b: tuple[float, ...]) -> bool:
    return a[0] < b[2] and b[0] < a[2] and a[1] < b[3] and b[1] < a[3]


def _box(c: tuple[float, float], s: tuple[float, float]) -> tuple[float, float, float, float]:
    return (c[0] - s[0] / 2, c[1] - s[1] / 2, c[0] + s[0] / 2, c[1] + s[1] / 2)


def load_script(source: str | Path | Mapping[str, Any]) -> Script:
    """Load and validate a scene script.

    Parameters
    ----------
    source : a path to a ``*.scene.json`` file, or the script as a dict.

    Returns
    -------
    Script : frozen, with actions sorted by start time.

    Raises
    ------
    ScriptError : naming the file, the JSON path and the rule broken.
    """
    if isinstance(source, Mapping):
        fname = str(source.get("name", "<script>")) if isinstance(source.get("name"), str) \
            else "<script>"
        fname = f"<script {fname}>"
        data: Any = json.loads(json.dumps(source))
    else:
        fname = str(source)
        try:
            raw = Path(source).read_bytes()
        except OSError as e:
            raise ScriptError(f"cannot read: {e.strerror or e}", file=fname) from None
        try:
            text = raw.decode("utf-8")
        except UnicodeDecodeError as e:
            raise ScriptError(f"not UTF-8 text (byte {e.start})", file=fname) from None
        if not text.strip():
            raise ScriptError("empty file: expected a scene script (a JSON object)", file=fname)
        try:
            data = json.loads(text)
        except json.JSONDecodeError as e:
            raise ScriptError(f"not JSON: {e.msg} at line {e.lineno} column {e.colno}",
                              file=fname) from None
        except RecursionError:
            raise ScriptError("not JSON: nested too deeply", file=fname) from None
        except ValueError as e:  # e.g. an integer literal of more than 4300 digits
            raise ScriptError(f"not JSON: {e}", file=fname) from None
    return _validate(data, fname)


def _bad_number(v: Any, path: str, depth: int = 0) -> tuple[str, str] | None:
    """The JSON path and the problem of the first NaN, infinite or oversized number in ``v``."""
    if isinstance(v, float) and not math.isfinite(v):
        return path, f"expected a finite number, got {v!r}"
    if isinstance(v, int) and not isinstance(v, bool) and abs(v) > 2**53:
        return path, f"number too large ({len(str(abs(v)))} digits)"
    if depth > 32:
        return path, "nested too deeply"
    items = v.items() if isinstance(v, dict) else enumerate(v) if isinstance(v, list) else ()
    for k, x in items:
        found = _bad_number(x, f"{path}[{k}]" if isinstance(k, int) else
                            (f"{path}.{k}" if path != "$" else str(k)), depth + 1)
        if found:
            return found
    return None


def _validate(data: Any, fname: str) -> Script:
    def err(path: str, reason: str) -> ScriptError:
        return ScriptError(reason, file=fname, path=path)

    if not isinstance(data, dict):
        raise err("$", "a scene script is a JSON object")
    # NaN and Infinity parse in Python but are not JSON, and the schema's number type admits them
    bad = _bad_number(data, "$")
    if bad:
        raise err(*bad)
    # The version first: a newer script may legitimately fail this reader's schema.
    fmt = data.get("format")
    if isinstance(fmt, str):
        m = re.fullmatch(r"g2tr-scene/([0-9]+)", fmt)
        if m and int(m.group(1)) > _FORMAT_VERSION:
            raise err("format", f"version {m.group(1)} is newer than this reader ({FORMAT})")
        if m is None or int(m.group(1)) != _FORMAT_VERSION:
            raise err("format", f"expected {FORMAT!r}, got {fmt!r}")
    validator = jsonschema.Draft202012Validator(_schema())
    errors = sorted(validator.iter_errors(data), key=lambda e: (len(e.absolute_path),
                                                                 list(map(str, e.absolute_path))))
    if errors:
        e = errors[0]
        path = _jpath(e.absolute_path)
        if e.validator == "enum" and list(e.absolute_path)[-1:] == ["verb"]:
            raise err(path, f"unknown verb {e.instance!r} (known: {', '.join(VERBS)})")
        if e.validator == "additionalProperties":
            raise err(path, f"unknown key: {e.message}")
        raise err(path, f"schema: {e.message}")

    fps = float(data["fps"])
    W, H = (int(v) for v in data["size"])
    duration = float(data["duration"])
    n_frames = int(round(duration * fps))
    if n_frames < 2:
        raise err("duration", f"{duration} s at {fps} fps gives {n_frames} frame(s); need >= 2")

    objects: list[ObjectSpec] = []
    seen: dict[str, int] = {}
    for i, o in enumerate(data["objects"]):
        p = f"objects[{i}]"
        if o["id"] in seen:
            raise err(f"{p}.id", f"duplicate id {o['id']!r} (first at objects[{seen[o['id']]}])")
        seen[o["id"]] = i
        w, h = (float(v) for v in o["size"])
        if not (w > 0 and h > 0) or not all(math.isfinite(v) for v in (w, h)):
            raise err(f"{p}.size", f"sizes must be positive, got {[w, h]}")
        at = (float(o["at"][0]), float(o["at"][1]))
        box = _box(at, (w, h))
        if box[0] < 0 or box[1] < 0 or box[2] > W or box[3] > H:
            raise err(f"{p}.at", f"box {[round(v, 1) for v in box]} leaves the {W}x{H} image")
        cls = str(o["class"])
        objects.append(ObjectSpec(
            id=o["id"], cls=cls, color=str(o["color"]), size=(w, h), at=at,
            container=bool(o.get("container", False)),
            shape=str(o.get("shape", default_shape(cls))), texture=o.get("texture"),
            inverted=bool(o.get("inverted", False))))
        if objects[-1].inverted and not objects[-1].container:
            raise err(f"{p}.inverted", "only a container can start upside down")
    for i, a in enumerate(objects):
        for j in range(i):
            b = objects[j]
            if _boxes_overlap(_box(a.at, a.size), _box(b.at, b.size)):
                raise err(f"objects[{i}].at", f"box overlaps {b.id!r} at the start")
    by_id = {o.id: o for o in objects}

    actions: list[Action] = []
    for i, a in enumerate(data["actions"]):
        p = f"actions[{i}]"
        verb = a["verb"]
        req, opt = VERB_KEYS[verb]
        for k in ("target", "to", "region"):
            if k in a and k not in req + opt:
                raise err(f"{p}.{k}", f"verb {verb!r} takes no {k!r}")
        for k in ("object", "target"):
            if k in a and a[k] not in by_id:
                raise err(f"{p}.{k}", f"unknown object id {a[k]!r}")
        if a.get("target") == a["object"]:
            raise err(f"{p}.target", "object and target are the same object")
        start, end = float(a["start"]), float(a["end"])
        if start > duration:
            raise err(f"{p}.start", f"{start} s is past the duration {duration} s")
        if end > duration:
            raise err(f"{p}.end", f"{end} s is past the duration {duration} s")
        if not end > start:
            raise err(f"{p}.end", f"end {end} s must be after start {start} s")
        obj = by_id[a["object"]]
        to = None
        if "to" in a:
            to = (float(a["to"][0]), float(a["to"][1]))
            bx = _box(to, obj.size)
            if bx[0] < 0 or bx[1] < 0 or bx[2] > W or bx[3] > H:
                raise err(f"{p}.to", f"puts {obj.id!r} at {[round(v, 1) for v in bx]}, outside "
                                     f"the {W}x{H} image")
        region: tuple[float, float, float, float] | None = None
        if "region" in a:
            r = tuple(float(v) for v in a["region"])
            if not (r[0] < r[2] and r[1] < r[3]):
                raise err(f"{p}.region", "a box needs x1 < x2 and y1 < y2")
            if r[0] < 0 or r[1] < 0 or r[2] > W or r[3] > H:
                raise err(f"{p}.region", f"leaves the {W}x{H} image")
            region = cast("tuple[float, float, float, float]", r)
        if verb in ("put_in", "cover"):
            holder = by_id[a["target"]] if verb == "put_in" else obj
            if not holder.container:
                which = "target" if verb == "put_in" else "object"
                raise err(f"{p}.{which}", f"{verb}: {holder.id!r} is not a container")
            inner = obj if verb == "put_in" else by_id[a["target"]]
            if inner.size[0] > holder.size[0] or inner.size[1] > holder.size[1]:
                which = "object" if verb == "put_in" else "target"
                raise err(f"{p}.{which}", f"{verb}: {inner.id!r} {list(inner.size)} does not fit "
                                          f"{'in' if verb == 'put_in' else 'under'} "
                                          f"{holder.id!r} {list(holder.size)}")
        if verb == "take_out" and not by_id[a["target"]].container:
            raise err(f"{p}.target", f"take_out: {a['target']!r} is not a container")
        if verb == "uncover" and not obj.container:
            raise err(f"{p}.object", f"uncover: {obj.id!r} is not a container")
        if verb == "stack":
            t = by_id[a["target"]]
            if obj.size[0] > t.size[0] or obj.size[1] > t.size[1] or obj.size == t.size:
                raise err(f"{p}.object", f"stack: {obj.id!r} {list(obj.size)} must be no larger "
                                         f"than {t.id!r} {list(t.size)} and smaller in one extent")
        actions.append(Action(verb=verb, object=a["object"], start=start, end=end,
                              target=a.get("target"), to=to, region=region, index=i))

    order = sorted(actions, key=lambda a: (a.start, a.index))
    for prev, cur in zip(order, order[1:], strict=False):
        if cur.start < prev.end:
            raise err(f"actions[{cur.index}].start",
                      f"overlaps actions[{prev.index}] ({prev.verb} {prev.start}-{prev.end} s)")
    if order:
        last = max(order, key=lambda a: a.end)
        t_last = (n_frames - 1) / fps
        if last.end + HAND_TIME > t_last + 1e-9:
            raise err(f"actions[{last.index}].end",
                      f"hand still in view at the end: it needs {HAND_TIME} s after {last.end} s "
                      f"to leave, and the last frame is at {t_last:.3f} s")
    _check_states(order, by_id, err)

    queries: list[QuerySpec] = []
    for i, q in enumerate(data.get("queries", [])):
        ans = q.get("answer")
        if ans is not None and ans not in by_id:
            raise err(f"queries[{i}].answer", f"unknown object id {ans!r}")
        tags = tuple(q.get("tags", []))
        for a_, b_ in _TAG_PAIRS:
            if a_ in tags and b_ in tags:
                raise err(f"queries[{i}].tags", f"{a_} and {b_} exclude each other")
        answers = tuple(q.get("answers", ()))
        for j, a in enumerate(answers):
            if a not in by_id:
                raise err(f"queries[{i}].answers[{j}]", f"unknown object id {a!r}")
        if answers and ans is not None and ans not in answers:
            raise err(f"queries[{i}].answer", f"{ans!r} is not one of its answers")
        queries.append(QuerySpec(instruction=q["instruction"], answer=ans, tags=tags,
                                 answers=answers))

    return Script(format=FORMAT, name=str(data.get("name", Path(fname).stem)), fps=fps,
                  size=(W, H), duration=duration, seed=int(data["seed"]),
                  objects=tuple(objects), actions=tuple(order), queries=tuple(queries),
                  source=fname, raw_json=json.dumps(data, sort_keys=False))


def _check_states(order: list[Action], by_id: Mapping[str, ObjectSpec], err: Any) -> None:
    """Walk the actions keeping who holds, covers and supports whom; refuse impossible acts."""
    # holder[x] = (y, kind) with kind "in" (put_in), "under" (cover) or "on" (stack)
    holder: dict[str, tuple[str, str]] = {}

    def hidden(x: str) -> bool:
        while x in holder:
            y, kind = holder[x]
            if kind in ("in", "under"):
                return True
            x = y
        return False

    def children(y: str, kinds: tuple[str, ...]) -> list[str]:
        return [x for x, (h, k) in holder.items() if h == y and k in kinds]

    def need_free(a: Action, key: str, oid: str) -> None:
        if hidden(oid):
            y, kind = holder[oid]
            raise err(f"actions[{a.index}].{key}", f"{oid!r} is hidden ({kind} {y!r}) at "
                                                   f"{a.start} s; a hand cannot reach it")

    for a in order:
        o, t = a.object, a.target
        if a.verb == "take_out":
            assert t is not None
            if holder.get(o) != (t, "in"):
                raise err(f"actions[{a.index}].object", f"take_out: {o!r} is not in {t!r} at "
                                                        f"{a.start} s")
            need_free(a, "target", t)
            del holder[o]
            continue
        need_free(a, "object", o)
        if t is not None:
            need_free(a, "target", t)
        if a.verb == "uncover":
            if not children(o, ("under",)):
                raise err(f"actions[{a.index}].object", f"uncover: {o!r} covers nothing at "
                                                        f"{a.start} s")
            for x in children(o, ("under",)):
                del holder[x]
        elif a.verb == "put_in":
            assert t is not None
            if children(t, ("under",)) or by_id[t].inverted:
                raise err(f"actions[{a.index}].target", f"put_in: {t!r} is upside down at "
                                                        f"{a.start} s")
            if children(t, ("on",)):
                raise err(f"actions[{a.index}].target", f"put_in: {t!r} has something stacked "
                                                        f"on it at {a.start} s")
        elif a.verb == "cover":
            assert t is not None
            if children(o, ("in",)):
                raise err(f"actions[{a.index}].object", f"cover: {o!r} holds something at "
                                                        f"{a.start} s; it would spill")
            if children(o, ("under",)):
                raise err(f"actions[{a.index}].object", f"cover: {o!r} already covers something")
            if children(t, ("on",)):
                raise err(f"actions[{a.index}].target", f"cover: {t!r} has something stacked on "
                                                        f"it at {a.start} s")
        elif a.verb == "stack":
            assert t is not None
            if children(t, ("on",)):
                raise err(f"actions[{a.index}].target", f"stack: {t!r} already has something "
                                                        f"stacked on it")
        if t is not None and a.verb in ("put_in", "cover", "stack"):
            x = t
            while x in holder:
                x = holder[x][0]
                if x == o:
                    raise err(f"actions[{a.index}].target", f"{a.verb}: {t!r} stands on {o!r}")
        # the acted-on object leaves whatever it stood on
        if o in holder and holder[o][1] == "on":
            del holder[o]
        if a.verb == "swap" and t in holder and holder[t][1] == "on":
            del holder[t]
        if a.verb == "put_in":
            holder[o] = (t, "in")  # type: ignore[assignment]
        elif a.verb == "cover":
            holder[t] = (o, "under")  # type: ignore[index]
        elif a.verb == "stack":
            holder[o] = (t, "on")  # type: ignore[assignment]
    _ = by_id
