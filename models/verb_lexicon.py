"""Verb lexicon: which event a clause names and which part the wanted object played in it.

A clause is reduced to a :class:`Frame` by the parser (``models.parser``) from a dependency
analysis: the verb's lemma and particles, the slot the wanted object fills (the subject, the
direct object, the object of a preposition, the instrument of "used to"), and the clause's other
participants. :func:`readings` maps a frame to weighted ``(verb, role)`` readings with a table of
verb families: the family decides, from the slot and the prepositions, which canonical event
(:data:`g2tr_belief.query.VERBS`) it is and whether the wanted object is the one moved or used
(role ``object``) or the receiver, container, covered one or bottom of a stack (``target``).

Pure functions over plain data; no model is loaded here.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass, field

__all__ = ["Frame", "readings", "FAMILIES", "PHRASAL", "family_of", "LIQUIDS", "COVERS",
           "SURFACES", "prep_group", "VERB_FAMILY"]

#: Liquids: a clause that moves one into a vessel is a pouring.
LIQUIDS = frozenset({
    "water", "wine", "juice", "milk", "tea", "coffee", "soup", "sauce", "oil", "liquid",
    "solution", "soda", "beer", "broth", "syrup", "vinegar", "lemonade", "drink", "cream",
    "contents", "stock", "batter", "honey", "gravy", "dressing", "cola", "whisky", "whiskey",
    "vodka", "rum", "gin", "brandy", "champagne", "smoothie", "yogurt", "yoghurt", "paint",
    "ink", "sand", "rice", "flour", "sugar", "salt", "cereal", "seed", "grain", "espresso",
    "latte", "cocoa", "chocolate", "punch", "cider", "kombucha", "fluid", "potion",
})

#: Things that go over or onto another to close or hide it.
COVERS = frozenset({"lid", "cap", "cover", "top", "cork", "stopper", "dome", "cloche", "hood",
                    "plug", "seal", "topper"})

#: Places a thing is set down on that are not objects of the scene.
SURFACES = frozenset({
    "table", "counter", "countertop", "worktop", "floor", "shelf", "desk", "ground", "surface",
    "bench", "side", "edge", "spot", "place", "corner", "middle", "centre", "center", "left",
    "right", "front", "back", "sink", "stove", "tabletop", "windowsill", "sill", "ledge",
    "drawer", "cupboard", "cabinet", "fridge", "there", "here", "area", "position", "end",
    "hob", "cooker", "workbench", "board", "island", "bar", "nightstand", "dresser",
    "sofa", "couch", "chair", "bed", "stool", "seat", "carpet", "rug", "armchair", "bin",
    "trash", "tile", "tiles", "doormat", "desktop", "top", "way", "room", "kitchen",
})

#: Things one cleans with.
WIPERS = frozenset({"cloth", "towel", "rag", "sponge", "napkin", "dishcloth", "brush", "mop",
                    "wipe", "tissue", "duster", "scrubber", "wipes", "dishrag", "tea towel",
                    "paper", "flannel", "chamois", "squeegee", "washcloth", "serviette"})

#: Canonical groups of prepositions and particles.
_PREP_GROUPS: Mapping[str, str] = {
    "into": "in", "in": "in", "inside": "in", "within": "in",
    "onto": "on", "on": "on", "upon": "on", "atop": "on",
    "over": "over", "across": "over",
    "under": "under", "beneath": "under", "underneath": "under", "below": "under",
    "from": "from", "out": "out", "off": "off",
    "with": "with", "using": "with",
    "next": "near", "beside": "near", "near": "near", "by": "near", "alongside": "near",
    "besides": "near",
    "to": "to", "toward": "to", "towards": "to",
}


def prep_group(word: str) -> str | None:
    """``"into"`` -> ``"in"``, ``"underneath"`` -> ``"under"``; ``None`` for other words."""
    return _PREP_GROUPS.get(word.lower())


@dataclass(frozen=True, slots=True)
class Frame:
    """A clause about the wanted object, as the parser read it.

    Attributes
    ----------
    lemma : the clause's main verb, lemmatised ("poured" -> "pour"; for "the cloth I used to
        wipe the table" the verb of the purpose, "wipe").
    particles : particles and adverbs that make phrasal verbs ("over", "off", "up", "down").
    slot : the wanted object's place in the clause: ``"subj"`` (it did it: "that fell"),
        ``"obj"`` (it was acted on: "I filled", "that was emptied"), ``"instr"`` ("used to"),
        or ``"prep:GROUP"`` for the object of a preposition ("I poured from" -> ``prep:from``).
    dobj : the lemma of the clause's own direct object when the wanted object is not it
        ("the tray I set the teapot on" -> "teapot").
    preps : ``(group, object lemma)`` for the clause's other prepositional phrases.
    head : the wanted object's class word (or ``None``).
    liquid : the clause names a liquid ("the goblet the wine went into").
    replaced : the object a "took the mug's place" / "where the teapot was" names.
    """

    lemma: str
    slot: str
    particles: frozenset[str] = frozenset()
    dobj: str | None = None
    preps: tuple[tuple[str, str], ...] = ()
    head: str | None = None
    liquid: bool = False
    replaced: str | None = None
    extra: frozenset[str] = field(default=frozenset())

    def goal(self) -> str | None:
        """The group of the preposition that places the moved thing ("in", "on", "under")."""
        if self.slot.startswith("prep:"):
            return self.slot[5:]
        for g, _ in self.preps:
            if g in ("in", "on", "over", "under", "near", "to", "from", "out", "off"):
                return g
        return None

    def goal_noun(self) -> str | None:
        for g, n in self.preps:
            if g == self.goal():
                return n
        return None


#: Verb lemma -> family. A family is one way of mapping a clause's slots to (verb, role).
VERB_FAMILY: Mapping[str, str] = {
    **dict.fromkeys(("pour", "decant", "splash", "drizzle", "dribble", "slosh", "ladle",
                     "spoon", "serve", "squirt", "sprinkle", "spill", "dispense", "tilt",
                     "transfer", "empty", "drain"), "pour"),
    **dict.fromkeys(("fill", "refill", "water", "replenish", "top", "brim", "load"), "fill"),
    **dict.fromkeys(("receive", "catch", "collect", "hold_liquid"), "receive"),
    **dict.fromkeys(("go", "end", "land", "wind", "fit", "disappear", "vanish", "sink",
                     "slip_in"), "go"),
    **dict.fromkeys(("put", "place", "set", "lay", "pop", "stick", "leave", "rest", "position",
                     "stand", "park", "plonk", "plop", "deposit", "keep", "station", "sit"),
                    "put"),
    **dict.fromkeys(("toss", "throw", "slip", "stuff", "tuck", "stash", "insert", "dunk",
                     "dip", "chuck", "lob", "shove_in", "cram", "jam", "store", "pack",
                     "bury", "sneak", "tip_in", "load_in", "dump", "feed"), "insert"),
    "drop": "drop",
    **dict.fromkeys(("fall", "topple", "tumble", "tip", "knock", "overturn", "upset",
                     "capsize", "collapse", "slip_off", "roll_off", "crash", "keel",
                     "fell"), "fall"),
    "take": "take",
    **dict.fromkeys(("remove", "pull", "fish", "scoop", "retrieve", "extract", "pluck", "get",
                     "draw", "grab_out", "dig", "yank", "withdraw", "unpack", "lift_out",
                     "tweeze", "free"), "remove"),
    **dict.fromkeys(("lift", "raise", "hoist", "elevate"), "lift"),
    **dict.fromkeys(("cover", "cap", "shield", "seal", "close", "shut", "blanket", "screw",
                     "clip", "snap", "press", "fit_on", "plug", "cork", "shroud", "drape",
                     "tent", "smother"), "cover"),
    **dict.fromkeys(("hide", "conceal", "bury_under", "stow", "secrete", "trap"), "hide"),
    **dict.fromkeys(("uncover", "unveil", "expose", "open", "unscrew", "uncap", "unseal",
                     "unwrap"), "uncover"),
    **dict.fromkeys(("reveal", "show_under", "discover", "unearth"), "reveal"),
    **dict.fromkeys(("stack", "pile", "heap", "balance", "perch", "stack_up", "tower",
                     "mount", "layer", "nest"), "stack"),
    **dict.fromkeys(("swap", "switch", "exchange", "trade", "interchange", "reverse",
                     "transpose", "shuffle", "juggle"), "swap"),
    **dict.fromkeys(("replace", "substitute", "supplant", "supersede", "succeed"), "replace"),
    **dict.fromkeys(("rotate", "spin", "turn", "twist", "flip", "swivel", "pivot",
                     "reorient", "revolve", "twirl", "invert", "upend", "wind_up"), "rotate"),
    **dict.fromkeys(("push", "shove", "nudge", "slide", "bump", "poke", "flick", "scoot",
                     "roll", "prod", "jostle", "budge", "edge", "inch", "kick", "elbow"),
                    "push"),
    **dict.fromkeys(("move", "shift", "relocate", "reposition", "drag", "rearrange",
                     "displace"), "move"),
    **dict.fromkeys(("carry", "bring", "transport", "ferry", "haul", "lug", "walk"), "carry"),
    **dict.fromkeys(("wipe", "clean", "dry", "scrub", "polish", "mop", "dust", "rub", "swab",
                     "buff", "dab", "blot", "sweep", "wash", "towel", "sponge", "scour",
                     "cleanse", "soak", "rinse", "sanitize", "sanitise", "disinfect", "shine",
                     "wring", "smear"), "wipe"),
    **dict.fromkeys(("hold", "grab", "grip", "clutch", "handle", "touch", "use", "pick",
                     "grasp", "seize", "squeeze", "tap", "feel", "cradle", "pat", "finger",
                     "play", "fiddle", "snatch"), "hold"),
    **dict.fromkeys(("be", "sit_on"), "be"),
    **dict.fromkeys(("change", "alter", "adjust", "shift_position"), "change"),
}

#: (lemma, particle) -> family, where the particle changes the event.
PHRASAL: Mapping[tuple[str, str], str] = {
    ("top", "up"): "fill", ("knock", "over"): "fall", ("knock", "off"): "fall",
    ("knock", "down"): "fall", ("tip", "over"): "fall", ("fall", "over"): "fall",
    ("set", "down"): "put_down", ("put", "down"): "put_down", ("lay", "down"): "put_down",
    ("place", "down"): "put_down", ("put", "back"): "put_down", ("set", "back"): "put_down",
    ("take", "out"): "remove", ("take", "off"): "take_off", ("lift", "off"): "take_off",
    ("pull", "off"): "take_off", ("take", "away"): "remove", ("pick", "up"): "hold",
    ("pile", "up"): "stack", ("stack", "up"): "stack", ("switch", "around"): "swap",
    ("swap", "around"): "swap", ("turn", "around"): "rotate", ("turn", "over"): "rotate",
    ("flip", "over"): "rotate", ("spin", "around"): "rotate", ("move", "over"): "move",
    ("empty", "out"): "pour", ("pour", "out"): "pour", ("fill", "up"): "fill",
    ("mop", "up"): "wipe", ("wipe", "up"): "wipe", ("clean", "up"): "wipe",
    ("soak", "up"): "wipe", ("dry", "off"): "wipe", ("wipe", "down"): "wipe",
    ("turn", "upside"): "rotate", ("flip", "upside"): "rotate",
}


def family_of(lemma: str, particles: frozenset[str]) -> str | None:
    """The family of a verb with its particles, ``None`` when the lexicon has neither."""
    for p in sorted(particles):
        f = PHRASAL.get((lemma, p))
        if f is not None:
            return f
    return VERB_FAMILY.get(lemma)


Reading = tuple[str, str, float]  # (canonical verb, role, weight)


def _theme_goal(f: Frame, verb: str, goal_role: str = "target") -> list[Reading]:
    """The moved thing plays ``object``, what it went in, on or under plays ``goal_role``."""
    if f.slot.startswith("prep:") and f.slot[5:] in ("in", "on", "over", "under", "to"):
        return [(verb, goal_role, 1.0)]
    return [(verb, "object", 1.0)]


def _put_like(f: Frame, default: str) -> list[Reading]:
    """Placing verbs: the preposition names the event (in: put_in, on: stack, over: cover,
    under: cover with the roles turned round, beside: near)."""
    goal = f.goal()
    noun = f.goal_noun()
    at_goal = f.slot.startswith("prep:") and f.slot[5:] == goal
    if "where" in f.extra or "instead" in f.extra or "place_of" in f.extra:
        return [("replace", "object", 0.9), ("place", "object", 0.1)]
    if goal == "in":
        if f.liquid:
            return [("pour", "target" if at_goal else "object", 1.0)]
        return [("put_in", "target" if at_goal else "object", 1.0)]
    if goal == "on":
        if noun in SURFACES and not at_goal:
            return [("place", "object", 0.8), ("pick_place", "object", 0.2)]
        role = "target" if at_goal else "object"
        theme = f.head if not at_goal else f.dobj
        if theme in COVERS:
            return [("cover", role, 0.7), ("stack", role, 0.3)]
        return [("stack", role, 0.8), ("cover", role, 0.1), ("place", "object", 0.1)]
    if goal == "over":
        return [("cover", "target" if at_goal else "object", 0.9),
                ("stack", "target" if at_goal else "object", 0.1)]
    if goal == "under":
        # "I hid the coin under the saucer": the moved thing is the covered one; "the coaster
        # I slid under the mug" is the bottom of a stack
        return [("cover", "object" if at_goal else "target", 0.7),
                ("stack", "object" if at_goal else "target", 0.2),
                ("put_in", "object" if not at_goal else "target", 0.1)]
    if goal == "near":
        return [("near", "object", 0.9), ("place", "object", 0.1)]
    if goal in ("to",):
        return [("pick_place", "object", 0.6), ("move", "object", 0.4)]
    return [(default, "object", 0.8), ("pick_place", "object", 0.2)]


def _pour(f: Frame) -> list[Reading]:
    goal = f.goal()
    if f.slot in ("prep:from", "prep:out", "prep:off", "instr", "subj"):
        return [("pour", "object", 1.0)]
    if f.slot in ("prep:in", "prep:on", "prep:over", "prep:to"):
        return [("pour", "target", 1.0)]
    if f.slot == "obj":
        if f.lemma in ("empty", "drain", "tilt", "spill"):
            return [("pour", "object", 1.0)]
        # "the jug I poured into the glass": the one poured, a source, since a place is named
        if goal in ("in", "on", "over", "to") or f.dobj is None:
            return [("pour", "object", 0.9), ("pour", "target", 0.1)]
    return [("pour", "object", 0.7), ("pour", "target", 0.3)]


def _fill(f: Frame) -> list[Reading]:
    if f.slot in ("prep:from", "prep:out", "instr"):
        return [("pour", "object", 1.0)]
    if f.slot == "prep:with":
        return [("pour", "object", 0.6), ("pour", "target", 0.4)]
    return [("pour", "target", 1.0)]


def _receive(f: Frame) -> list[Reading]:
    return [("pour", "target", 0.9), ("put_in", "target", 0.1)] if f.liquid else \
        [("put_in", "target", 0.8), ("pour", "target", 0.2)]


def _go(f: Frame) -> list[Reading]:
    goal = f.goal()
    at_goal = f.slot.startswith("prep:") and f.slot[5:] == goal
    if goal == "in":
        v = "pour" if f.liquid else "put_in"
        return [(v, "target" if at_goal else "object", 0.9),
                ("pour" if v == "put_in" else "put_in", "target" if at_goal else "object", 0.1)]
    if goal == "on":
        return [("stack", "target" if at_goal else "object", 0.8), ("place", "object", 0.2)]
    if goal == "under":
        return [("cover", "object" if at_goal else "target", 1.0)]
    return [("move", "object", 0.6), ("pick_place", "object", 0.4)]


def _insert(f: Frame) -> list[Reading]:
    goal = f.goal()
    if goal in ("in", None):
        at_goal = f.slot == "prep:in"
        return [("pour" if f.liquid else "put_in", "target" if at_goal else "object", 1.0)]
    return _put_like(f, "put_in")


def _drop(f: Frame) -> list[Reading]:
    goal = f.goal()
    if goal == "in":
        return _insert(f)
    if goal in ("on", "over", "under") and f.goal_noun() not in SURFACES:
        return _put_like(f, "drop")
    return [("drop", "object", 1.0)]


def _fall(f: Frame) -> list[Reading]:
    # "the jug I tipped over the glass" pours; "the figurine I tipped over" falls
    if f.lemma in ("tip", "tilt") and f.goal() == "in":
        at_goal = f.slot == "prep:in"  # "the jar I tipped the beans into"
        role = "target" if at_goal else "object"
        return [("pour", role, 1.0)] if f.liquid else [("put_in", role, 0.6),
                                                       ("pour", role, 0.4)]
    if f.lemma in ("tip", "tilt") and (f.liquid or f.goal() in ("in", "over") and
                                       f.goal_noun() is not None):
        return [("pour", "object", 0.8), ("drop", "object", 0.2)]
    if f.lemma == "knock" and not f.particles & {"over", "off", "down"} and \
            not any(g in ("over", "off") for g, _ in f.preps) and \
            f.goal() not in ("off", "from") and f.goal_noun() not in SURFACES:
        return [("push", "object", 0.6), ("drop", "object", 0.4)]
    return [("drop", "object", 0.9), ("rotate", "object", 0.1)]


def _take(f: Frame) -> list[Reading]:
    if "place_of" in f.extra or f.dobj in ("place", "spot", "position"):
        return [("replace", "object", 1.0)]
    if f.particles & {"off"} or f.goal() == "off":
        return _take_off(f)
    if f.particles & {"out", "away"} or f.goal() in ("out", "from", "in"):
        return _remove(f)
    return [("hold", "object", 0.5), ("pick_place", "object", 0.3), ("take_out", "object", 0.2)]


def _remove(f: Frame) -> list[Reading]:
    theme = f.dobj if f.slot.startswith("prep:") else f.head
    if theme in COVERS or f.goal() == "off":
        return _take_off(f)
    source = f.slot in ("prep:from", "prep:out", "prep:in", "prep:off")
    return [("take_out", "target" if source else "object", 1.0)]


def _take_off(f: Frame) -> list[Reading]:
    source = f.slot in ("prep:from", "prep:off", "prep:out")
    return [("uncover", "target" if source else "object", 1.0)]


def _lift(f: Frame) -> list[Reading]:
    if f.goal() in ("out", "from", "in") and f.dobj not in COVERS and f.head not in COVERS:
        return _remove(f)
    if f.goal() in ("on", "to", "near") or "put" in f.extra:
        return [("pick_place", "object", 0.7), ("hold", "object", 0.3)]
    if "reveal" in f.extra or f.goal() == "off" or "off" in f.particles:
        return _take_off(f)
    return [("uncover", "object", 0.6), ("hold", "object", 0.25), ("pick_place", "object", 0.15)]


def _cover(f: Frame) -> list[Reading]:
    if f.lemma in ("screw", "clip", "snap", "press", "fit_on", "plug", "cork"):
        return _theme_goal(f, "cover")
    if f.slot in ("subj", "prep:with", "instr", "prep:under"):
        return [("cover", "object", 1.0)]
    if f.slot in ("prep:on", "prep:over"):
        return [("cover", "target", 1.0)]
    return [("cover", "target", 1.0)]


def _hide(f: Frame) -> list[Reading]:
    if f.goal() == "in":  # "the box I hid the figurine in": a container
        role = "target" if f.slot == "prep:in" else "object"
        return [("put_in", role, 0.7), ("cover", "object" if role == "target" else "target",
                                         0.3)]
    if f.slot in ("prep:under", "prep:with", "prep:in", "prep:behind", "instr", "subj"):
        return [("cover", "object", 1.0)]
    return [("cover", "target", 1.0)]


def _uncover(f: Frame) -> list[Reading]:
    if f.slot in ("prep:from", "prep:off"):
        return [("uncover", "target", 1.0)]
    if f.dobj in COVERS:
        return [("uncover", "target", 1.0)]
    return [("uncover", "object", 0.7), ("uncover", "target", 0.3)]


def _reveal(f: Frame) -> list[Reading]:
    return [("uncover", "object" if f.slot in ("subj", "instr") else "target", 1.0)]


def _stack(f: Frame) -> list[Reading]:
    if f.slot in ("prep:on", "prep:under"):
        return [("stack", "target", 1.0)]
    return [("stack", "object", 1.0)]


def _swap(f: Frame) -> list[Reading]:
    return [("swap", "object", 1.0)]


def _replace(f: Frame) -> list[Reading]:
    if f.lemma == "replace" and f.slot == "obj" and any(g == "with" for g, _ in f.preps):
        return [("replace", "target", 1.0)]  # "the cup I replaced with the bowl": the old one
    return [("replace", "object", 1.0)]


def _rotate(f: Frame) -> list[Reading]:
    if f.goal() in ("over", "on") and f.goal_noun() is not None and \
            f.goal_noun() not in SURFACES:
        # "the bowl I flipped over the coin", "turned upside down on top of the coin"
        return [("cover", "target" if f.slot.startswith("prep:") else "object", 0.8),
                ("rotate", "object", 0.2)]
    return [("rotate", "object", 1.0)]


def _push(f: Frame) -> list[Reading]:
    if f.lemma == "slide" and any(g == "over" for g, _ in f.preps):
        return [("move", "object", 0.6), ("push", "object", 0.4)]  # "slid across the table"
    if f.lemma in ("slide", "roll", "kick") and f.goal() == "in":
        return _insert(f)
    if f.lemma in ("slide", "roll") and f.goal() == "under":
        return _put_like(f, "push")
    return [("push", "object", 0.8), ("move", "object", 0.2)]


def _move(f: Frame) -> list[Reading]:
    if f.goal() == "in":
        return _insert(f)
    return [("move", "object", 0.8), ("push", "object", 0.1), ("pick_place", "object", 0.1)]


def _carry(f: Frame) -> list[Reading]:
    return [("pick_place", "object", 0.8), ("move", "object", 0.2)]


def _put_down(f: Frame) -> list[Reading]:
    if f.goal() in ("in", "under", "over", "near"):
        return _put_like(f, "place")
    if f.goal() == "on" and f.goal_noun() not in SURFACES and f.goal_noun() is not None:
        # "set down on the sofa": mostly a place, a stacking when the other is an object
        return [("place", "object", 0.6), ("stack", "target" if f.slot == "prep:on" else
                                            "object", 0.4)]
    return [("place", "object", 0.8), ("pick_place", "object", 0.2)]


def _wipe(f: Frame) -> list[Reading]:
    if f.slot in ("prep:with", "instr", "subj") or f.head in WIPERS:
        return [("wipe", "object", 1.0)]
    return [("wipe", "target", 0.6), ("wipe", "object", 0.4)]


def _hold(f: Frame) -> list[Reading]:
    if f.lemma == "use" and f.slot == "prep:with":
        return [("hold", "object", 1.0)]
    if f.lemma == "pick" and f.goal() in ("in", "on", "to", "near"):
        return _put_like(f, "pick_place")
    return [("hold", "object", 1.0)]


_PILES = frozenset({"stack", "pile", "heap", "tower"})


def _be(f: Frame) -> list[Reading]:
    """A state ("the marble that is under the bowl", "the tray at the bottom of the pile")."""
    if "bottom" in f.extra:
        return [("stack", "target", 1.0)]
    if "top" in f.extra:
        return [("stack", "object", 1.0)]
    goal = f.goal()
    if goal == "under":
        # "the ball under the cup" was covered; "the coaster under the mug" has it stacked on
        return [("cover", "target", 0.6), ("stack", "target", 0.4)]
    if goal == "in":
        return [("put_in", "object", 1.0)]
    if goal == "on" and f.goal_noun() not in SURFACES and f.goal_noun() is not None:
        return [("stack", "object", 1.0)]
    return []


_POSITION_WORDS = frozenset({"position", "place", "location", "spot", "placement"})
_ORIENTATION_WORDS = frozenset({"orientation", "direction", "angle", "facing", "rotation"})


def _change(f: Frame) -> list[Reading]:
    """"whose position was changed" is a move, "whose orientation changed" a rotation."""
    said = {e.split(":", 1)[1] for e in f.extra if e.startswith("whose:")} | (
        {f.dobj} if f.dobj else set())
    if said & _ORIENTATION_WORDS:
        return [("rotate", "object", 1.0)]
    if said & _POSITION_WORDS:
        return [("move", "object", 0.8), ("pick_place", "object", 0.2)]
    return [("replace", "object", 0.4), ("move", "object", 0.3), ("rotate", "object", 0.3)]


FAMILIES = {
    "pour": _pour, "fill": _fill, "receive": _receive, "go": _go, "put": lambda f: _put_like(
        f, "place"), "insert": _insert, "drop": _drop, "fall": _fall, "take": _take,
    "remove": _remove, "take_off": _take_off, "lift": _lift, "cover": _cover, "hide": _hide,
    "uncover": _uncover, "reveal": _reveal, "stack": _stack, "swap": _swap,
    "replace": _replace, "rotate": _rotate, "push": _push, "move": _move, "carry": _carry,
    "put_down": _put_down, "wipe": _wipe, "hold": _hold, "be": _be, "change": _change,
}

#: The family a canonical verb's clauses follow, for verbs the embedding model chose.
CANONICAL_FAMILY = {"pour": "pour", "put_in": "insert", "take_out": "remove", "cover": "cover",
                    "uncover": "uncover", "stack": "stack", "swap": "swap", "move": "move",
                    "push": "push", "pick_place": "carry", "drop": "drop", "place": "put_down",
                    "rotate": "rotate", "replace": "replace", "hold": "hold", "near": "put",
                    "wipe": "wipe"}


def readings(f: Frame, family: str | None = None) -> list[Reading]:
    """Weighted ``(verb, role, p)`` readings of a frame (p summing to 1), merged by (verb, role);
    empty when the verb is not in the lexicon (and no ``family`` is given)."""
    fam = family or family_of(f.lemma, f.particles)
    if fam is None:
        return []
    if fam in ("put", "be", "go", "insert", "stack") and f.extra & {"bottom", "top"} and \
            any(n in _PILES for _, n in f.preps) | ("pile" in f.extra):
        # "sitting at the bottom of the stack", "the one on top of the pile"
        fam = "be"
    out: dict[tuple[str, str], float] = {}
    for v, r, w in FAMILIES[fam](f):
        out[(v, r)] = out.get((v, r), 0.0) + w
    tot = sum(out.values())
    if tot <= 0:
        return []
    return sorted(((v, r, w / tot) for (v, r), w in out.items()), key=lambda t: -t[2])
