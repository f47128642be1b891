"""Random scene corpora with instructions written from the event log.

A corpus is a list of scene-script dicts (CONTRACT.md §1), one instruction-answer **pair** per
scene. Each scene has 3 to 6 objects of 15 household and healthcare classes in 10 colours, with
distractors of the same class (and often the same colour), and 1 to 5 hand actions. Every script
is validated by :func:`scenes.load_script` and simulated; the instruction is chosen among
descriptions that pick out exactly the answer object in the simulated world, and its tags are
computed from that world, not from the intent.

Tags (one of each pair per query):

- ``SH`` / ``MH``, single or multi-hop: the number of *references* the instruction resolves, the
  answer object counting as one, and each other object or earlier event it is described through
  (``"the cup I moved after pouring"``: the pour, then the move; ``"the ball in the blue cup"``:
  the cup, then the ball; ``"the cup left of the bottle"``: the bottle, then the cup) as one more.
  An ordinal among events of one kind (``"the second thing I moved"``), a verb's own arguments
  (``"the ball I put in the cup"``) and spatial words among objects of the answer's own kind
  (``"the left green cloth"``) add none. ``SH``: one reference; ``MH``: two or more.
- ``SS`` / ``SC``, spatially simple or complex: ``SC`` when another object of the answer's class
  is in the scene (it must be told apart by colour, place or history), else ``SS``.
- ``CO`` / ``PO``, completely or partially observed: ``PO`` when at some frame the answer is
  hidden (inside or under another object) or other objects hide at least 5 % of its silhouette
  (``visible_objects < 0.95``: stacked on, or passed over by a carried object); hands do not
  count. Else ``CO``.
- ``SI`` / ``MI``, single or multiple interactions: ``MI`` when the scene has more than one
  action, else ``SI``.

``python -m scenes.corpus --like-paper --out DIR [--seed S] [--render]`` writes 155 scenes with
the paper's proportions (SH:MH 56:99, SS:SC 98:57, SI:MI 62:93, PO:CO 36:119, clips 6-30 s).
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any, cast

import numpy as np

from .script import ScriptError, load_script
from .world import World, pour_spot, simulate

__all__ = ["generate", "generate_plural", "plural_noun", "CLASSES", "COLOURS", "PAPER_COUNTS",
           "query_tags", "main"]

W, H, FPS = 640, 480, 10

#: class -> (width range px, height range px, container, allowed colours or None for any)
CLASSES: dict[str, tuple[tuple[int, int], tuple[int, int], bool, tuple[str, ...] | None]] = {
    "cup": ((64, 76), (0, 0), True, None),
    "bowl": ((88, 100), (0, 0), True, None),
    "box": ((105, 125), (85, 100), True, None),
    "bottle": ((95, 110), (34, 40), False, ("green", "blue", "red", "white", "brown", "orange")),
    "cloth": ((85, 100), (55, 68), False, None),
    "ball": ((26, 34), (0, 0), False, None),
    "notebook": ((78, 88), (100, 112), False, None),
    "marker": ((75, 88), (13, 16), False, None),
    "apple": ((40, 48), (0, 0), False, ("red", "green", "yellow")),
    "banana": ((85, 100), (36, 44), False, ("yellow", "green")),
    "lemon": ((40, 46), (30, 34), False, ("yellow", "green")),
    "cube": ((32, 40), (0, 0), False, None),
    "medicine": ((38, 44), (46, 54), False, ("white", "pink", "blue", "orange", "red")),
    "can": ((66, 74), (38, 44), False, ("red", "green", "blue", "yellow", "white", "black")),
    "sponge": ((56, 66), (34, 40), False, ("yellow", "green", "pink", "blue", "orange")),
}
COLOURS = ("red", "green", "blue", "yellow", "orange", "purple", "pink", "white", "black",
           "brown")
#: The paper's corpus: (first, second) counts of each tag pair over 155 pairs.
PAPER_COUNTS = {("SH", "MH"): (56, 99), ("SS", "SC"): (98, 57), ("SI", "MI"): (62, 93),
                ("PO", "CO"): (36, 119)}
_STACKABLE = {"cube", "medicine", "sponge", "marker", "can", "apple", "lemon"}
_STACK_BASE = {"notebook", "box", "cloth"}
_POUR_SRC = {"bottle", "cup", "can"}
_WIPERS = {"cloth", "sponge"}
_VERB_TIME = {"move": (1.5, 2.5), "push": (1.5, 2.5), "pick_place": (1.5, 2.5),
              "drop": (1.6, 2.4), "wipe": (2.5, 4.0), "pour": (3.0, 4.5), "put_in": (1.6, 2.6),
              "take_out": (1.6, 2.6), "cover": (1.6, 2.6), "uncover": (1.6, 2.4),
              "stack": (1.6, 2.6), "swap": (1.3, 2.0)}


# ------------------------------------------------------------------------------------------
# Scenes
# ------------------------------------------------------------------------------------------

def _box(c: Sequence[float], s: Sequence[float], pad: float = 0.0) -> tuple[float, ...]:
    return (c[0] - s[0] / 2 - pad, c[1] - s[1] / 2 - pad, c[0] + s[0] / 2 + pad,
            c[1] + s[1] / 2 + pad)


def _overlap(a: Sequence[float], b: Sequence[float]) -> bool:
    return a[0] < b[2] and b[0] < a[2] and a[1] < b[3] and b[1] < a[3]


class _Gen:
    """Draws one random scene with a symbolic world kept along (positions, who holds whom)."""

    def __init__(self, rng: np.random.Generator) -> None:
        self.rng = rng
        self.objects: list[dict[str, Any]] = []
        self.pos: dict[str, tuple[float, float]] = {}
        self.holder: dict[str, tuple[str, str]] = {}

    # symbolic state -------------------------------------------------------------------
    def size(self, oid: str) -> tuple[float, float]:
        return next(tuple(o["size"]) for o in self.objects if o["id"] == oid)  # type: ignore

    def cls(self, oid: str) -> str:
        return next(o["class"] for o in self.objects if o["id"] == oid)

    def hidden(self, x: str) -> bool:
        while x in self.holder:
            y, k = self.holder[x]
            if k in ("in", "under"):
                return True
            x = y
        return False

    def where(self, x: str) -> tuple[float, float]:
        while x in self.holder:
            x = self.holder[x][0]
        return self.pos[x]

    def kids(self, y: str, kinds: tuple[str, ...]) -> list[str]:
        return [x for x, (h, k) in self.holder.items() if h == y and k in kinds]

    def free(self, x: str) -> bool:
        return not self.hidden(x)

    def spot(self, size: Sequence[float], exclude: Sequence[str] = (), tries: int = 200
             ) -> tuple[float, float] | None:
        """A centre where a box of ``size`` fits in the image and clear of every visible
        object (by 12 px)."""
        rng = self.rng
        for _ in range(tries):
            c = (float(rng.uniform(size[0] / 2 + 8, W - size[0] / 2 - 8)),
                 float(rng.uniform(size[1] / 2 + 8, H - size[1] / 2 - 8)))
            c = (round(c[0]), round(c[1]))
            b = _box(c, size, 12)
            if all(not _overlap(b, _box(self.where(o["id"]), o["size"]))
                   for o in self.objects if o["id"] not in exclude and self.free(o["id"])):
                return c
        return None

    # objects --------------------------------------------------------------------------
    def add_object(self, cls: str, color: str | None = None) -> str | None:
        (w0, w1), (h0, h1), container, colours = CLASSES[cls]
        w = int(self.rng.integers(w0, w1 + 1))
        h = w if h0 == 0 else int(self.rng.integers(h0, h1 + 1))
        if cls in ("bottle", "marker", "banana", "can", "sponge", "cloth") and \
                self.rng.random() < 0.3:
            w, h = h, w
        if color is None:
            color = str(self.rng.choice(colours or COLOURS))
        c = self.spot((w, h))
        if c is None:
            return None
        n = sum(1 for o in self.objects if o["class"] == cls)
        oid = f"{cls}_{chr(ord('a') + n)}"
        d: dict[str, Any] = {"id": oid, "class": cls, "color": color, "size": [w, h],
                             "at": [c[0], c[1]]}
        if container:
            d["container"] = True
        self.objects.append(d)
        self.pos[oid] = c
        return oid

    # actions --------------------------------------------------------------------------
    def propose(self, verb: str) -> dict[str, Any] | None:
        rng = self.rng
        ids = [o["id"] for o in self.objects]
        free = [x for x in ids if self.free(x)]
        roots = [x for x in free if x not in self.holder]  # free, not stacked on anything

        def pick(c: list[str]) -> str | None:
            return str(rng.choice(c)) if c else None

        if verb in ("move", "push", "pick_place", "drop"):
            o = pick(free)
            if o is None:
                return None
            to = self.spot(self.size(o), exclude=[o] + self.kids(o, ("on",)))
            return None if to is None else {"verb": verb, "object": o, "to": list(to)}
        if verb == "wipe":
            o = pick([x for x in free if self.cls(x) in _WIPERS])
            return None if o is None else {"verb": "wipe", "object": o}
        if verb == "pour":
            src = pick([x for x in roots if self.cls(x) in _POUR_SRC and not self.kids(x, ("in",
                                                                                        "on"))])
            tgt = pick([x for x in free if self.cls(x) in ("cup", "bowl") and x != src
                        and not self.kids(x, ("under",))])
            if src is None or tgt is None:
                return None
            return {"verb": "pour", "object": src, "target": tgt}
        if verb == "put_in":
            conts = [x for x in free if self.cls(x) in ("cup", "bowl", "box")
                     and not self.kids(x, ("under", "on"))]
            t = pick(conts)
            if t is None:
                return None
            ts = self.size(t)
            o = pick([x for x in roots if x != t and self.size(x)[0] <= ts[0] - 8
                      and self.size(x)[1] <= ts[1] - 8 and not self.kids(x, ("on",))])
            return None if o is None else {"verb": "put_in", "object": o, "target": t}
        if verb == "take_out":
            inside = [x for x, (h, k) in self.holder.items() if k == "in" and self.free(h)]
            o = pick(inside)
            if o is None:
                return None
            to = self.spot(self.size(o))
            return None if to is None else {"verb": "take_out", "object": o,
                                            "target": self.holder[o][0], "to": list(to)}
        if verb == "cover":
            conts = [x for x in roots if self.cls(x) in ("cup", "bowl", "box")
                     and not self.kids(x, ("in", "under", "on"))]
            o = pick(conts)
            if o is None:
                return None
            os_ = self.size(o)
            t = pick([x for x in free if x != o and self.size(x)[0] <= os_[0] - 6
                      and self.size(x)[1] <= os_[1] - 6 and not self.kids(x, ("on",))])
            return None if t is None else {"verb": "cover", "object": o, "target": t}
        if verb == "uncover":
            o = pick([x for x in free if self.kids(x, ("under",))])
            if o is None:
                return None
            to = self.spot(self.size(o), exclude=[o] + self.kids(o, ("under",)))
            return None if to is None else {"verb": "uncover", "object": o, "to": list(to)}
        if verb == "stack":
            t = pick([x for x in free if self.cls(x) in _STACK_BASE and not self.kids(x, ("on",))])
            if t is None:
                return None
            ts = self.size(t)
            o = pick([x for x in roots if x != t and self.cls(x) in _STACKABLE
                      and self.size(x)[0] <= ts[0] and self.size(x)[1] <= ts[1]
                      and tuple(self.size(x)) != tuple(ts) and not self.kids(x, ("on",))])
            return None if o is None else {"verb": "stack", "object": o, "target": t}
        if verb == "swap":
            c = [x for x in roots if not self.kids(x, ("on",))]
            if len(c) < 2:
                return None
            a, b = (str(v) for v in rng.choice(c, 2, replace=False))
            pa, pb = np.array(self.where(a)), np.array(self.where(b))
            r = float(np.hypot(*(pa - pb))) / 2
            mid = (pa + pb) / 2
            m = max(max(self.size(a)), max(self.size(b))) / 2 + 4
            if mid[0] - r < m or mid[0] + r > W - m or mid[1] - r < m or mid[1] + r > H - m:
                return None
            return {"verb": "swap", "object": a, "target": b}
        raise ValueError(verb)

    def apply(self, a: dict[str, Any]) -> None:
        v, o, t = a["verb"], a["object"], cast(str, a.get("target"))
        if v == "take_out":
            self.pos[o] = self.where(t)
            del self.holder[o]
        if o in self.holder and self.holder[o][1] == "on":
            self.pos[o] = self.where(o)
            del self.holder[o]
        if v == "uncover":
            for x in self.kids(o, ("under",)):
                self.pos[x] = self.where(o)
                del self.holder[x]
        if "to" in a:
            self.pos[o] = tuple(a["to"])  # type: ignore[assignment]
        if v == "put_in":
            self.holder[o] = (t, "in")
        elif v == "cover":
            self.pos[o] = self.where(t)
            if t in self.holder:
                self.pos[t] = self.where(t)
                del self.holder[t]
            self.holder[t] = (o, "under")
        elif v == "stack":
            self.holder[o] = (t, "on")
        elif v == "swap":
            if t in self.holder:
                self.pos[t] = self.where(t)
                del self.holder[t]
            self.pos[o], self.pos[t] = self.where(t), self.where(o)


def _random_scene(rng: np.random.Generator, *, n_actions: int, want_po: bool, want_sc: bool,
                  index: int) -> dict[str, Any] | None:
    g = _Gen(rng)
    n_obj = int(rng.integers(3, 7))
    classes = list(CLASSES)
    # a few containers and wipers make the interesting verbs possible
    first = [str(rng.choice(["cup", "bowl", "box"]))]
    if rng.random() < 0.5:
        first.append(str(rng.choice(["cloth", "sponge", "bottle"])))
    if want_po:
        first.append(str(rng.choice(["ball", "cube", "medicine", "apple", "lemon", "marker"])))
    for c in first[:n_obj]:
        g.add_object(c)
    if want_sc or rng.random() < 0.35:
        base = g.objects[int(rng.integers(len(g.objects)))]
        same_colour = rng.random() < 0.6
        g.add_object(base["class"], base["color"] if same_colour else None)
    while len(g.objects) < n_obj:
        if g.add_object(str(rng.choice(classes))) is None:
            break
    if len(g.objects) < 3:
        return None
    verbs = list(_VERB_TIME)
    weights = np.array([1.2, 0.6, 0.8, 0.5, 1.0, 1.2, 1.0, 0.8, 1.0, 0.8, 0.6, 0.6])
    actions: list[dict[str, Any]] = []
    t = float(rng.uniform(0.5, 2.0))
    for k in range(n_actions):
        for _ in range(30):
            p = weights.copy()
            if want_po and k == 0 and n_actions == 1:
                p = np.array([1.0 if v in ("cover", "put_in", "stack") else 0.0 for v in verbs])
            v = str(rng.choice(verbs, p=p / p.sum()))
            a = g.propose(v)
            if a is not None:
                break
        else:
            return None
        lo, hi = _VERB_TIME[v]
        dur = round(float(rng.uniform(lo, hi)), 1)
        a["start"] = round(t, 1)
        a["end"] = round(t + dur, 1)
        g.apply(a)
        actions.append(a)
        t = a["end"] + float(rng.uniform(0.4, 2.5))
    need = actions[-1]["end"] + 0.8
    duration = float(np.clip(round(need + float(rng.uniform(0.5, 8.0)), 1), 6.0, 30.0))
    if duration < need:
        return None
    return {"format": "g2tr-scene/1", "name": f"corpus-{index:04d}", "fps": FPS, "size": [W, H],
            "duration": duration, "seed": int(rng.integers(0, 2**31)), "objects": g.objects,
            "actions": actions}


# ------------------------------------------------------------------------------------------
# Descriptions and instructions
# ------------------------------------------------------------------------------------------

@dataclass(frozen=True)
class _Desc:
    """A way to pick out an object: its text (without the leading imperative), how many
    references it resolves, and which objects it fits in the world."""

    text: str
    hops: int
    kind: str
    matches: frozenset[int]
    wh: bool = False  # a "where is ..." question fits


_PAST = {"move": ["moved", "shifted", "moved to a new spot", "slid across the table"],
         "push": ["pushed", "slid", "nudged"],
         "pick_place": ["picked up and put down", "picked up and placed elsewhere",
                        "lifted and set down somewhere else"],
         "drop": ["dropped", "let fall onto the table"],
         "wipe": ["wiped the table with", "used to wipe the table", "cleaned the table with",
                  "rubbed the table with"],
         "swap": ["swapped", "switched around"],
         "uncover": ["lifted off", "lifted", "took off"]}
_ORD = {1: "first", 2: "second", 3: "third", -1: "last"}
_IMPERATIVES = ["Give me", "Hand me", "Pick up", "Bring me", "Please pass me", "Grab",
                "Could you fetch", "I need", "Point to", "Show me", "Get me", "Take"]


class _Facts:
    def __init__(self, world: World) -> None:
        sc = world.script
        self.world = world
        self.objs = sc.objects
        self.n = len(self.objs)
        self.cls = [o.cls for o in self.objs]
        self.col = [o.color for o in self.objs]
        self.idx = {o.id: i for i, o in enumerate(self.objs)}
        self.events = [(e.verb, self.idx[e.object], None if e.target is None else
                        self.idx[e.target]) for e in world.events]
        last = world.boxes[-1]
        self.cx = (last[:, 0] + last[:, 2]) / 2
        self.cy = (last[:, 1] + last[:, 3]) / 2

    def np_(self, i: int, colour: bool) -> str:
        return f"{self.col[i]} {self.cls[i]}" if colour else self.cls[i]

    def by_np(self, i: int, colour: bool) -> frozenset[int]:
        return frozenset(j for j in range(self.n) if self.cls[j] == self.cls[i]
                         and (not colour or self.col[j] == self.col[i]))

    def ref_np(self, j: int) -> str | None:
        """A phrase that alone picks out object ``j`` (class, or colour and class)."""
        if len(self.by_np(j, False)) == 1:
            return self.cls[j]
        if len(self.by_np(j, True)) == 1:
            return self.np_(j, True)
        return None


def _descriptions(f: _Facts, rng: np.random.Generator) -> list[_Desc]:
    out: list[_Desc] = []
    for i in range(f.n):
        for colour in (False, True):
            base = f.by_np(i, colour)
            np_ = f.np_(i, colour)
            # attributes only
            out.append(_Desc(f"the {np_}", 1, "attr", base, wh=True))
            # left/right/near/far among the same kind
            if len(base) >= 2:
                xs = sorted(base, key=lambda j: f.cx[j])
                ys = sorted(base, key=lambda j: f.cy[j])
                two = len(base) == 2
                if f.cx[xs[1]] - f.cx[xs[0]] > 40:
                    w = [f"the {np_} on the left", f"the left {np_}"] if two else \
                        [f"the leftmost {np_}", f"the {np_} furthest to the left"]
                    out.append(_Desc(str(rng.choice(w)), 1, "spatial", frozenset([xs[0]])))
                if f.cx[xs[-1]] - f.cx[xs[-2]] > 40:
                    w = [f"the {np_} on the right", f"the right {np_}"] if two else \
                        [f"the rightmost {np_}", f"the {np_} furthest to the right"]
                    out.append(_Desc(str(rng.choice(w)), 1, "spatial", frozenset([xs[-1]])))
                if f.cy[ys[-1]] - f.cy[ys[-2]] > 40:
                    out.append(_Desc(str(rng.choice([f"the {np_} closest to me",
                                                     f"the {np_} nearest to me"])),
                                     1, "spatial", frozenset([ys[-1]])))
                if f.cy[ys[1]] - f.cy[ys[0]] > 40:
                    out.append(_Desc(f"the {np_} furthest from me", 1, "spatial",
                                     frozenset([ys[0]])))
            # relative to another object that has a name of its own
            for j in range(f.n):
                if j == i or f.cls[j] == f.cls[i]:
                    continue
                ref = f.ref_np(j)
                if ref is None or f.world.hidden[-1, j] or f.world.hidden[-1, i]:
                    continue
                cands = [k for k in base if k != j and not f.world.hidden[-1, k]]
                d = {k: float(np.hypot(f.cx[k] - f.cx[j], f.cy[k] - f.cy[j])) for k in cands}
                best = sorted(cands, key=lambda k: d[k])
                if best and best[0] == i and (len(best) == 1 or d[best[1]] - d[i] > 60) \
                        and d[i] < 200:
                    near = str(rng.choice([f"the {np_} next to the {ref}",
                                           f"the {np_} nearest the {ref}",
                                           f"the {np_} beside the {ref}"]))
                    out.append(_Desc(near, 2, "near", frozenset([i])))
                left = [k for k in cands if f.cx[k] < f.cx[j] - 30]
                if left == [i]:
                    out.append(_Desc(f"the {np_} to the left of the {ref}", 2, "left-of",
                                     frozenset([i])))
                right = [k for k in cands if f.cx[k] > f.cx[j] + 30]
                if right == [i]:
                    out.append(_Desc(f"the {np_} to the right of the {ref}", 2, "right-of",
                                     frozenset([i])))
            # containment at the current frame: "the ball in the blue cup"
            chain = f.world.holder_chain(f.objs[i].id)
            if chain and chain[0][1] in ("in", "under"):
                j = f.idx[chain[0][0]]
                ref = f.ref_np(j)
                if ref is not None:
                    prep = "in" if chain[0][1] == "in" else "under"
                    match = frozenset(k for k in base if f.world.holder[-1, k] == j
                                      and f.world.hold_kind[-1, k] == f.world.hold_kind[-1, i])
                    out.append(_Desc(str(rng.choice([f"the {np_} {prep} the {ref}",
                                                     f"the {np_} that is {prep} the {ref}"])),
                                     2, "contained", match, wh=True))
            # a container by what it holds: "the cup with the ball under it"
            held = [k for k in range(f.n) if f.world.holder[-1, k] == i
                    and f.world.hold_kind[-1, k] in (1, 2)]
            for k in held:
                ref = f.ref_np(k)
                if ref is None:
                    continue
                prep = "in" if f.world.hold_kind[-1, k] == 1 else "under"
                match = frozenset(m for m in base if any(
                    f.world.holder[-1, q] == m and f.cls[q] == f.cls[k] and
                    (ref == f.cls[k] or f.col[q] == f.col[k]) for q in range(f.n)))
                out.append(_Desc(str(rng.choice([f"the {np_} with the {ref} {prep} it",
                                                 f"the {np_} that has the {ref} {prep} it"])),
                                 2, "holder", match))
        # events (with colour when needed)
        _event_descs(f, i, out, rng)
    return out


def _role_text(f: _Facts, verb: str, role: str, other: int | None, rng: np.random.Generator
               ) -> tuple[str, bool] | None:
    """How "the X I ..." continues for ``verb`` and ``role``, and whether it names the other
    participant."""
    oth = f.ref_np(other) if other is not None else None
    if verb in _PAST and role == "object":
        return str(rng.choice(_PAST[verb])), False
    if verb == "pour":
        if role == "object":
            return str(rng.choice(["poured from", "used to pour", "poured water out of"])), False
        return str(rng.choice(["poured into", "poured water into", "filled"])), False
    if verb == "put_in":
        if role == "object":
            return (f"put in the {oth}", True) if oth else ("put away", False)
        return (f"put the {oth} in", True) if oth else ("put something into", False)
    if verb == "take_out" and role == "object":
        return (f"took out of the {oth}", True) if oth else ("took out", False)
    if verb == "cover":
        if role == "object":
            if oth:
                return str(rng.choice([f"covered the {oth} with", f"used to cover the {oth}",
                                       f"put over the {oth}"])), True
            return "covered something with", False
        if oth:
            return str(rng.choice([f"covered with the {oth}", f"hid under the {oth}"])), True
        return "covered", False
    if verb == "stack":
        if role == "object":
            return (f"stacked on the {oth}", True) if oth else ("stacked", False)
        return (f"stacked the {oth} on", True) if oth else ("stacked something on", False)
    return None


def _event_descs(f: _Facts, i: int, out: list[_Desc], rng: np.random.Generator) -> None:
    """Descriptions of object ``i`` through the events it took part in."""
    ev = f.events

    def who(e: tuple[str, int, int | None], role: str) -> int | None:
        return e[1] if role == "object" else e[2]

    def other_of(e: tuple[str, int, int | None], role: str) -> int | None:
        return e[2] if role == "object" else e[1]

    for colour in (False, True):
        np_ = f.np_(i, colour)
        base = f.by_np(i, colour)
        for k, e in enumerate(ev):
            verb = e[0]
            for role in ("object", "target"):
                if who(e, role) != i or (verb == "swap" and role == "target"):
                    continue
                rt = _role_text(f, verb, role, other_of(e, role), rng)
                if rt is None:
                    continue
                text, names_other = rt
                # events this phrase could mean: same verb and role, the other participant
                # the same when the phrase names it; swap: either participant
                def fits(q: int, role: str = role, names_other: bool = names_other,
                         e: tuple[str, int, int | None] = e, verb: str = verb) -> bool:
                    eq = ev[q]
                    if eq[0] != verb:
                        return False
                    return not names_other or other_of(eq, role) == other_of(e, role)
                same = [q for q in range(len(ev)) if fits(q)]
                if verb == "swap":
                    match = frozenset(x for q in same for x in (ev[q][1], ev[q][2])
                                      if x in base)
                else:
                    match = base.intersection(who(ev[q], role) for q in same)
                out.append(_Desc(f"the {np_} I {text}", 1, "event", match))
                if verb == "swap":
                    continue
                # ordinals: "the second cup I moved", "the first thing I moved"
                for noun in (np_, str(rng.choice(["object", "thing"]))):
                    seq = [q for q in same if noun != np_ or who(ev[q], role) in base]
                    if len(seq) < 2:
                        continue
                    for ordv in (1, 2, 3, -1):
                        if ordv > len(seq):
                            continue
                        sel = seq[ordv - 1] if ordv > 0 else seq[-1]
                        if sel != k or (ordv == len(seq) and rng.random() < 0.5):
                            continue
                        w = _ORD[ordv]
                        t2 = str(rng.choice([f"the {w} {noun} I {text}",
                                             f"the {noun} I {text} {w}"]))
                        out.append(_Desc(t2, 1, "ordinal", frozenset([i])))
                # relative to an event of another kind: multi-hop
                for m, e1 in enumerate(ev):
                    verb1 = e1[0]
                    if verb1 == verb or sum(1 for x in ev if x[0] == verb1) != 1:
                        continue  # the reference event must be the only one of its kind
                    rel = "after" if m < k else "before"
                    if rel == "before" and rng.random() < 0.5:
                        continue  # "before" reads less naturally; use it less
                    seq = [q for q in same if (q > m if rel == "after" else q < m)]
                    objs = base.intersection(who(ev[q], role) for q in seq)
                    ger, past = _event_phrase(f, e1, rng)
                    if rel == "after" and rng.random() < 0.4:
                        t3 = f"the {np_} that I {text} after I {past}"
                    else:
                        t3 = f"the {np_} I {text} {rel} {ger}"
                    out.append(_Desc(t3, 2, rel, objs))
        if not colour:
            touched = [x[1] for x in ev]
            if len(touched) >= 2 and touched[-1] == i:
                out.append(_Desc(str(rng.choice(["the last thing I touched",
                                                 "the object I handled last"])), 1, "ordinal",
                                 frozenset([i])))
            if len(touched) >= 2 and touched[0] == i:
                out.append(_Desc(str(rng.choice(["the first thing I touched",
                                                 "the first object I handled"])), 1,
                                 "ordinal", frozenset([i])))


def _event_phrase(f: _Facts, e: tuple[str, int, int | None], rng: np.random.Generator
                  ) -> tuple[str, str]:
    """A reference event as a gerund and as a simple past: ("pouring into the bowl", "poured
    into the bowl")."""
    verb, o, t = e
    def the(j: int | None) -> str:
        r = f.ref_np(j) if j is not None else None
        return f"the {r}" if r else "something"

    on, tn = the(o), the(t)
    short = rng.random() < 0.35
    forms = {
        "move": (f"moving {on}", f"moved {on}"),
        "push": (f"pushing {on}", f"pushed {on}"),
        "pick_place": (f"picking up {on}", f"picked up {on}"),
        "drop": (f"dropping {on}", f"dropped {on}"),
        "wipe": ("wiping the table", "wiped the table"),
        "pour": (("pouring", "poured") if short else
                 (f"pouring into {tn}", f"poured into {tn}")),
        "put_in": (f"putting {on} in {tn}", f"put {on} in {tn}"),
        "take_out": (f"taking {on} out", f"took {on} out"),
        "cover": (f"covering {tn}", f"covered {tn}"),
        "uncover": (f"lifting {on}", f"lifted {on}"),
        "stack": (f"stacking {on}", f"stacked {on}"),
        "swap": ("swapping things around", "swapped things around"),
    }
    return forms[verb]


_KIND_WEIGHT = {"attr": 1.0, "spatial": 1.5, "near": 0.6, "left-of": 0.45, "right-of": 0.45,
                "contained": 3.0, "holder": 2.0, "event": 3.0, "ordinal": 2.0, "after": 3.0,
                "before": 1.5}


def _instruction(d: _Desc, rng: np.random.Generator) -> str:
    if d.wh and rng.random() < 0.5:
        body = d.text[4:] if d.text.startswith("the ") else d.text
        form = str(rng.choice(["Where is the {}?", "Where is my {}?", "Where did the {} go?",
                               "Find the {}", "Can you find the {}?"]))
        return form.format(body)
    imp = str(rng.choice(_IMPERATIVES))
    if imp.startswith("Could"):
        return f"{imp} {d.text}?"
    if rng.random() < 0.15:
        return f"{imp} {d.text}, please"
    return f"{imp} {d.text}"


def query_tags(world: World, answer: str, hops: int) -> list[str]:
    """Tags of a query with ``answer`` whose description resolves ``hops`` references, computed
    from the simulated world (see the module docstring for the definitions)."""
    i = world.index(answer)
    sc = world.script
    cls = sc.objects[i].cls
    sc_ = sum(1 for o in sc.objects if o.cls == cls) > 1
    po = bool(world.hidden[:, i].any() or (world.visible_objects[:, i] < 0.95).any())
    return ["SH" if hops <= 1 else "MH", "SC" if sc_ else "SS", "PO" if po else "CO",
            "MI" if len(sc.actions) > 1 else "SI"]


def _pick_query(world: World, want: dict[str, str], rng: np.random.Generator
                ) -> dict[str, Any] | None:
    f = _Facts(world)
    descs = _descriptions(f, rng)
    ok = []
    for d in descs:
        if len(d.matches) != 1:
            continue
        (i,) = tuple(d.matches)
        tags = query_tags(world, f.objs[i].id, d.hops)
        if all(t in tags for t in want.values()):
            ok.append((d, i, tags))
    if not ok:
        return None
    # vary the kind of description: pick a kind first, then a description of it
    kinds = sorted({d.kind for d, _, _ in ok})
    wk = np.array([_KIND_WEIGHT[k] for k in kinds])
    kind = str(rng.choice(kinds, p=wk / wk.sum()))
    pool = [x for x in ok if x[0].kind == kind]
    d, i, tags = pool[int(rng.integers(len(pool)))]
    return {"instruction": _instruction(d, rng), "answer": f.objs[i].id, "tags": tags}


def _targets(n: int, like_paper: bool, rng: np.random.Generator) -> list[dict[str, str]]:
    cols: dict[tuple[str, str], list[str]] = {}
    for pair, (a, b) in PAPER_COUNTS.items():
        if like_paper:
            na = int(round(n * a / (a + b)))
            lst = [pair[0]] * na + [pair[1]] * (n - na)
            rng.shuffle(lst)
        else:
            lst = [str(rng.choice(pair)) for _ in range(n)]
        cols[pair] = lst
    return [{"hop": cols[("SH", "MH")][k], "sp": cols[("SS", "SC")][k],
             "int": cols[("SI", "MI")][k], "obs": cols[("PO", "CO")][k]} for k in range(n)]


def _signature(s: dict[str, Any]) -> str:
    return json.dumps([s["objects"], s["actions"], s["duration"]], sort_keys=True)


def generate(n_pairs: int, rng: np.random.Generator, like_paper: bool = False
             ) -> list[dict[str, Any]]:
    """Generate scene scripts with one instruction each.

    Parameters
    ----------
    n_pairs : number of instruction-answer pairs (one scene each).
    rng : the random generator (the corpus is a function of its state).
    like_paper : match the paper's tag proportions exactly (:data:`PAPER_COUNTS`, scaled to
        ``n_pairs``; 155 gives the paper's counts); otherwise each tag is drawn at random.

    Returns
    -------
    list of script dicts, each valid for :func:`scenes.load_script`, whose one query's tags were
    checked against its simulated world. No two scenes are identical.
    """
    if n_pairs < 0:
        raise ValueError(f"n_pairs: must be >= 0, got {n_pairs}")
    seen: set[str] = set()
    out = []
    for k, want in enumerate(_targets(n_pairs, like_paper, rng)):
        def scene(k: int = k, want: dict[str, str] = want) -> tuple[dict[str, Any], Any] | None:
            n_act = 1 if want["int"] == "SI" else int(rng.integers(2, 6))
            s = _random_scene(rng, n_actions=n_act, want_po=want["obs"] == "PO",
                              want_sc=want["sp"] == "SC", index=k)
            return None if s is None else (s, want)
        out.append(_draw_scene(scene, lambda world, want: _pick_query(world, want, rng), seen,
                               f"pair {k}: no scene with tags {sorted(want.values())}"))
    return out


def _draw_scene(scene: Callable[[], tuple[dict[str, Any], Any] | None],
                pick: Callable[[Any, Any], dict[str, Any] | None],
                seen: set[str], what: str, tries: int = 400) -> dict[str, Any]:
    """Draw scenes (``scene()``: a script and what ``pick`` needs of its draw, ``None`` for a
    failed draw) until one, new to ``seen`` and simulating cleanly, has a query
    (``pick(world, that)``, ``None`` for none); it gets that one query and its verbs as tags, and
    joins ``seen``. Raises after ``tries`` draws."""
    for _attempt in range(tries):
        drawn = scene()
        if drawn is None or _signature(drawn[0]) in seen:
            continue
        s, that = drawn
        try:
            world = simulate(load_script(s))
        except ScriptError:
            continue
        q = pick(world, that)
        if q is None:
            continue
        s["queries"] = [q]
        s["tags"] = sorted({a["verb"] for a in s["actions"]})
        seen.add(_signature(s))
        return s
    raise RuntimeError(f"{what} in {tries} tries")


def main(argv: Sequence[str] | None = None) -> int:
    """``python -m scenes.corpus``: write one ``*.scene.json`` per scene (and render them)."""
    ap = argparse.ArgumentParser(prog="python -m scenes.corpus", description=__doc__.split(
        "\n\n")[0])
    ap.add_argument("--like-paper", action="store_true", help="155 pairs, the paper's tags")
    ap.add_argument("--pairs", type=int, default=None, help="number of pairs (default 155)")
    ap.add_argument("--out", required=True, help="output folder")
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--render", action="store_true", help="also render each scene folder")
    args = ap.parse_args(argv)
    n = args.pairs if args.pairs is not None else 155
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    t0 = time.perf_counter()
    scripts = generate(n, np.random.default_rng(args.seed), like_paper=args.like_paper)
    t_gen = time.perf_counter() - t0
    for s in scripts:
        (out / f"{s['name']}.scene.json").write_text(json.dumps(s, indent=1), encoding="utf-8")
    t_render = 0.0
    if args.render:
        from .render import render

        t1 = time.perf_counter()
        for s in scripts:
            render(out / f"{s['name']}.scene.json", out / s["name"])
        t_render = time.perf_counter() - t1
    counts: dict[str, int] = {}
    for s in scripts:
        for t in s["queries"][0]["tags"]:
            counts[t] = counts.get(t, 0) + 1
    print(json.dumps({"scenes": len(scripts), "tags": dict(sorted(counts.items())),
                      "generate_s": round(t_gen, 2), "render_s": round(t_render, 2)}))
    return 0


if __name__ == "__main__":
    sys.exit(main())


# ------------------------------------------------------------------------------------------
# Plural requests: several objects a query
# ------------------------------------------------------------------------------------------

#: Verbs a plural scene repeats on its members (``None``: members by class alone, "all the cups").
PLURAL_VERBS: tuple[str | None, ...] = ("pour", "put_in", "move", "drop", "push", "pick_place",
                                        "wipe", "cover", "stack", None)
_PLURAL_WEIGHTS = (1.4, 1.4, 1.0, 0.8, 0.6, 0.6, 0.8, 0.8, 0.6, 0.8)
#: What a plural phrase's verb covers: "the cups I moved" includes those pushed, dropped or
#: picked up and put down (a person calls all of them moved); every other verb only itself.
_PLURAL_COVERS = {"move": frozenset({"move", "push", "pick_place", "drop"})}
_MOVE_FAMILY = frozenset({"move", "push", "pick_place", "drop", "swap"})
_SMALL = ("ball", "cube", "apple", "lemon", "medicine", "marker", "sponge")


def plural_noun(cls: str) -> str:
    """The plural of a class word ("cup" -> "cups", "box" -> "boxes")."""
    return cls + "es" if cls.endswith(("s", "x", "ch", "sh")) else cls + "s"


@dataclass(frozen=True)
class _PluralDesc:
    """A plural description: the class noun (``None``: any object), what follows it
    ("I poured into"; empty for the class alone) and the objects it fits in the world."""

    noun: str | None
    rest: str
    members: frozenset[int]
    verb: str | None = None  # the verb of the events it names (None: by class alone)


def _plural_descs(f: _Facts, rng: np.random.Generator) -> list[_PluralDesc]:
    """Every plural description of the world with two or more members: the objects of a class,
    and the objects (of a class, or any) that played one role in events one phrase names."""
    out: list[_PluralDesc] = []
    for cls in sorted(set(f.cls)):
        m = frozenset(j for j in range(f.n) if f.cls[j] == cls)
        if len(m) >= 2:
            out.append(_PluralDesc(cls, "", m))
    ev = f.events
    seen: set[tuple[str, frozenset[int]]] = set()
    for e in ev:
        verb = e[0]
        if verb == "swap":
            continue
        for role in ("object", "target"):
            i = e[1] if role == "object" else e[2]
            other = e[2] if role == "object" else e[1]
            if i is None:
                continue
            rt = _role_text(f, verb, role, other, rng)
            if rt is None:
                continue
            text, names_other = rt
            covers = _PLURAL_COVERS.get(verb, frozenset({verb}))
            doers: frozenset[int] = frozenset(
                x for x, y in ((q[1], q[2]) if role == "object" else (q[2], q[1])
                               for q in ev if q[0] in covers)
                if x is not None and (not names_other or y == other))
            if (text, doers) in seen:
                continue
            seen.add((text, doers))
            if len(doers) >= 2:
                out.append(_PluralDesc(None, f"I {text}", doers, verb))
            for cls in sorted({f.cls[x] for x in doers}):
                m = frozenset(x for x in doers if f.cls[x] == cls)
                if len(m) >= 2:
                    out.append(_PluralDesc(cls, f"I {text}", m, verb))
    return out


def _plural_phrase(d: _PluralDesc, rng: np.random.Generator) -> tuple[str, int | str]:
    """The request's words for ``d`` and the count they ask for (``"all"`` or the number)."""
    n = len(d.members)
    num = {2: "two", 3: "three", 4: "four"}.get(n)
    rest = f" {d.rest}" if d.rest else ""
    forms: list[tuple[str, int | str]]
    if d.noun is not None:
        sg, pl = d.noun, plural_noun(d.noun)
        forms = [(f"all the {pl}{rest}", "all"), (f"the {pl}{rest}", "all"),
                 (f"all of the {pl}{rest}", "all"), (f"every {sg}{rest}", "all"),
                 (f"each {sg}{rest}", "all")]
        if n == 2:
            forms += [(f"both {pl}{rest}", 2), (f"the two {pl}{rest}", 2),
                      (f"both of the {pl}{rest}", 2)]
        elif num:
            forms += [(f"the {num} {pl}{rest}", n), (f"all {num} {pl}{rest}", n)]
    else:
        forms = [(f"everything{rest}", "all"), (f"all the things{rest}", "all"),
                 (f"all the objects{rest}", "all"), (f"the things{rest}", "all")]
        if num:
            forms += [(f"the {num} things{rest}", n), (f"the {num} objects{rest}", n)]
        if n == 2:
            forms.append((f"both things{rest}", 2))
    return forms[int(rng.integers(len(forms)))]


def _plural_instruction(phrase: str, rng: np.random.Generator) -> str:
    if phrase.startswith("the ") and rng.random() < 0.25:
        return f"Where are {phrase}?"
    imp = str(rng.choice(_IMPERATIVES))
    if imp.startswith("Could"):
        return f"{imp} {phrase}?"
    if rng.random() < 0.15 and not imp.startswith("Please"):
        return f"{imp} {phrase}, please"
    return f"{imp} {phrase}"


def _forced(g: _Gen, verb: str, want: Any, tries: int = 60) -> dict[str, Any] | None:
    """A proposal of ``verb`` for which ``want(action)`` holds (``None`` after ``tries``)."""
    for _ in range(tries):
        a = g.propose(verb)
        if a is not None and want(a):
            return a
    return None


def _pour_clear(g: _Gen, a: dict[str, Any]) -> bool:
    """Whether the spot a pour's source stands at (:func:`~scenes.world.pour_spot`, its box
    tilted either way) is clear of every visible object but the source and the receiver: a
    source poured from on top of a third object looks like a pour into that one."""
    if a["verb"] != "pour":
        return True
    o, t = a["object"], a["target"]
    so = np.array(g.size(o), dtype=np.float64)
    c, _, ext = pour_spot(so, np.array(g.size(t), dtype=np.float64), np.array(g.where(o)),
                          np.array(g.where(t)), W, H)
    b = _box(c, so, ext)
    return all(not _overlap(b, _box(g.where(x["id"]), x["size"])) for x in g.objects
               if x["id"] not in (o, t) and g.free(x["id"]))


def _moved_clear(g: _Gen, a: dict[str, Any]) -> bool:
    """Whether an action that takes an object somewhere (``to``: move, push, pick_place, drop)
    takes it clear of where it stood: :meth:`_Gen.spot` keeps the new place clear of every
    other object but not of the mover's own old box, so "a cup I moved to a new spot" could be
    shifted by a quarter of its size, which the scene shows as a nudge in place."""
    if "to" not in a or a["verb"] not in _MOVE_FAMILY:
        return True
    size = g.size(a["object"])
    return not _overlap(_box(a["to"], size), _box(g.where(a["object"]), size))


def _plural_scene(rng: np.random.Generator, index: int) -> dict[str, Any] | None:
    """A scene whose actions repeat one verb on two or three objects (the members of a plural
    request), with objects of their class left alone and up to two other actions. The other
    actions never touch a member (a member taken out of the box again would make "everything I
    put in the box" ambiguous), never do the members' verb to an object of their class, and
    beside a verb of moving (move, push, pick_place, drop) they only wipe or pour (a push or a
    stack beside "the things I dropped" is a carry too: a track's shape cannot tell those
    apart, only an answer's time could). The request describes the members through the scene's
    verb (or their class alone), never through the other actions."""
    g = _Gen(rng)
    verb = PLURAL_VERBS[int(rng.choice(len(PLURAL_VERBS),
                                       p=np.array(_PLURAL_WEIGHTS) / sum(_PLURAL_WEIGHTS)))]
    k = 2 if rng.random() < 0.7 else 3
    extra_same = rng.random() < 0.6  # one more object of the members' class, left alone
    if verb == "pour":
        g.add_object(str(rng.choice(["bottle", "can"])))
        cls = str(rng.choice(["cup", "bowl"]))
    elif verb == "put_in":
        g.add_object(str(rng.choice(["box", "bowl"])))
        cls = str(rng.choice(["ball", "cube", "apple", "lemon", "medicine"]))
    elif verb == "cover":
        for _ in range(k):
            g.add_object("cup")
        cls = str(rng.choice(["ball", "cube", "lemon", "apple"]))
    elif verb == "stack":
        for _ in range(k):
            g.add_object(str(rng.choice(sorted(_STACK_BASE))))
        cls = str(rng.choice(["cube", "medicine", "sponge", "can"]))
    elif verb == "wipe":
        cls = str(rng.choice(sorted(_WIPERS)))
    else:
        cls = str(rng.choice([c for c in CLASSES if c not in ("box", "notebook")]))
    members = [g.add_object(cls) for _ in range(k)]
    if any(m is None for m in members):
        return None
    if extra_same:
        g.add_object(cls)
    while len(g.objects) < int(rng.integers(4, 8)):
        if g.add_object(str(rng.choice(list(CLASSES)))) is None:
            break
    role_of = "target" if verb in ("pour", "cover") else "object"
    todo = [str(m) for m in members]
    n_other = int(rng.integers(0, 3))
    plan = [verb] * k + [None] * n_other
    rng.shuffle(plan)
    verbs = list(_VERB_TIME)
    actions: list[dict[str, Any]] = []
    t = float(rng.uniform(0.5, 2.0))
    for v in plan:
        if v is None:
            def other_ok(a: dict[str, Any]) -> bool:
                touched = {a["object"], a.get("target")}
                if touched & set(str(m) for m in members):
                    return False  # taking a member out again would blur what was "put in"
                same = any(x is not None and g.cls(x) == cls for x in touched)
                if verb in _MOVE_FAMILY and a["verb"] not in ("wipe", "pour"):
                    return False  # "the things I dropped" beside a push or a stack: the tracks
                    # show a carry either way, told apart by an answer's time only
                if (verb, a["verb"]) in (("put_in", "take_out"), ("cover", "uncover")):
                    return False  # an object of another class put in and taken out again is
                    # one of "everything I put in the box", no longer in it
                if not (_pour_clear(g, a) and _moved_clear(g, a)):
                    return False
                return not (same and (verb is None or a["verb"] == verb))
            a = _forced(g, str(rng.choice(verbs)), other_ok, tries=20)
            if a is None:
                continue
        elif v is not None and todo:
            def member_ok(a: dict[str, Any]) -> bool:
                who = a.get("target") if role_of == "target" else a["object"]
                return who == todo[0] and _pour_clear(g, a) and _moved_clear(g, a)
            a = _forced(g, v, member_ok)
            if a is None:
                return None
            todo.pop(0)
        else:
            continue
        lo, hi = _VERB_TIME[a["verb"]]
        dur = round(float(rng.uniform(lo, hi)), 1)
        a["start"] = round(t, 1)
        a["end"] = round(t + dur, 1)
        g.apply(a)
        actions.append(a)
        t = a["end"] + float(rng.uniform(0.4, 2.5))
    if not actions:
        return None
    need = actions[-1]["end"] + 0.8
    duration = float(np.clip(round(need + float(rng.uniform(0.5, 6.0)), 1), 6.0, 40.0))
    if duration < need:
        return None
    return {"format": "g2tr-scene/1", "name": f"plural-{index:04d}", "fps": FPS, "size": [W, H],
            "duration": duration, "seed": int(rng.integers(0, 2**31)), "objects": g.objects,
            "actions": actions, "plural_verb": verb}


def _pick_plural_query(world: World, verb: str | None, rng: np.random.Generator
                       ) -> dict[str, Any] | None:
    f = _Facts(world)
    descs = [d for d in _plural_descs(f, rng) if d.verb == verb]
    if not descs:
        return None
    d = descs[int(rng.integers(len(descs)))]
    phrase, count = _plural_phrase(d, rng)
    ids = [f.objs[i].id for i in sorted(d.members)]
    tags = [query_tags(world, a, 1) for a in ids]
    merged = ["SH", "SC" if any("SC" in t for t in tags) else "SS",
              "PO" if any("PO" in t for t in tags) else "CO", tags[0][3]]
    return {"instruction": _plural_instruction(phrase, rng), "answer": ids[0], "answers": ids,
            "tags": merged, "x-count": count, "x-verb": verb or "none"}


def generate_plural(n_pairs: int, rng: np.random.Generator) -> list[dict[str, Any]]:
    """Scene scripts with one plural request each ("all the cups I poured into", "the two
    cloths I dropped", "everything I put in the box", "both cubes"), its truth the objects the
    request's words fit in the simulated world (``answers``; ``answer`` is the first of them),
    ``x-count`` the count its words ask for (``"all"`` or a number) and ``x-verb`` the verb the
    scene repeats (``"none"``: members by class alone). Colour words are left
    out: the detector streams the sources simulate name classes, not colours."""
    if n_pairs < 0:
        raise ValueError(f"n_pairs: must be >= 0, got {n_pairs}")
    seen: set[str] = set()
    out = []
    for k in range(n_pairs):
        def scene(k: int = k) -> tuple[dict[str, Any], Any] | None:
            s = _plural_scene(rng, k)
            return None if s is None else (s, s.pop("plural_verb"))
        out.append(_draw_scene(scene, lambda world, verb: _pick_plural_query(world, verb, rng),
                               seen, f"plural pair {k}: no scene"))
    return out
