"""What an instruction asks for: the parsed query the belief answers.

A :class:`Query` names the event (a canonical verb), the role the wanted object played in it, its
class and attributes, an ordinal ("first", "second", "last"/"just") and relations to other objects
or events ("near the green cube", "after pouring"). :func:`parse_instruction` is a small rule-based
parser, enough for the scene library's wording; ``models.parser`` adds an embedding model for free
wording and produces the same record.
"""

from __future__ import annotations

import re
from dataclasses import dataclass, field, replace

__all__ = ["Query", "Relation", "Reading", "VERBS", "ROLES", "ALL", "parse_instruction",
           "canonical_verb", "parse_count", "partner_reading", "NUMBER_WORDS"]

#: Canonical event verbs: the contract's verbs plus those of the real clips.
VERBS: tuple[str, ...] = (
    "move", "push", "pick_place", "drop", "wipe", "pour", "put_in", "take_out", "cover",
    "uncover", "stack", "swap", "place", "rotate", "replace", "hold", "near", "handle",
)

#: ``Query.count`` of a request for every object that fits ("all the cups I poured into").
ALL = "all"

#: Roles an object can play in an event: the acted-on ``object`` (the hand moved it), the
#: ``target`` (receiver: poured into, put into, covered, stacked on, replaced).
ROLES: tuple[str, ...] = ("object", "target")


@dataclass(frozen=True, slots=True)
class Relation:
    """A constraint to another object or event: ``kind`` in ``near``, ``replaced``, ``source``,
    ``contains`` (the wanted object holds or covers ``ref``), ``in`` (the wanted object is in or
    under ``ref``: "the ball in the brown cup"), ``left_of`` / ``right_of`` / ``beside`` (where
    it is now beside ``ref``: "the can to the right of the banana"), ``after``, ``before``,
    ``partner``
    (the other participant of the event is ``ref``: "everything I put in *the box*", "the cups I
    covered *the balls* with"; read by the answer set of a plural request); ``ref`` the other
    object's words or a sub-query."""

    kind: str
    ref: str | Query


@dataclass(frozen=True, slots=True)
class Query:
    """A parsed instruction.

    Attributes
    ----------
    instruction : the text as heard.
    verb : canonical verb of the event the object took part in, or ``None`` ("give me the ball").
    role : ``"object"`` or ``"target"`` in that event.
    object_class : class word of the wanted object, ``None`` for "object"/"thing".
    attributes : colour and other adjectives ("green", "dirty", "left").
    ordinal : 1 for "first", 2 for "second", -1 for "last"/"just", ``None`` when unsaid.
    relations : constraints to other objects or events (multi-hop queries put the earlier hop in a
        ``Relation("after", Query(...))``).
    vocab_match : a soft match of ``object_class`` to a source's vocabulary (the renderer's
        catalogue, a detector's classes): ``(word, p)`` pairs, ``p`` descending, summing to at
        most 1. It never replaces ``object_class`` ("pitcher" stays "pitcher", with
        ``(("bottle", 0.6), ("cup", 0.3), ...)`` beside it); empty when nothing was matched.
    alternatives : the readings of the instruction a parser found, each a :class:`Reading`
        (a query without alternatives of its own, and its probability); the first is this query's
        own reading. Empty when the parser gave one reading (taken as certain).
    count : how many objects are asked for: ``None`` for one (a singular request), an int ``k``
        for "the two cloths I dropped" / "both cups" / "the three cubes", or :data:`ALL` for
        "all the cups", "every cup", "everything I put in the box", "the cups I poured into".
    """

    instruction: str
    verb: str | None = None
    role: str = "object"
    object_class: str | None = None
    attributes: tuple[str, ...] = ()
    ordinal: int | None = None
    relations: tuple[Relation, ...] = field(default=())
    vocab_match: tuple[tuple[str, float], ...] = ()
    alternatives: tuple[Reading, ...] = ()
    count: int | str | None = None

    def __post_init__(self) -> None:
        if self.role not in ROLES:
            raise ValueError(f"Query.role: {self.role!r} is not one of {ROLES}")
        if not (self.count is None or self.count == ALL or
                (isinstance(self.count, int) and not isinstance(self.count, bool)
                 and self.count >= 2)):
            raise ValueError(f"Query.count: {self.count!r} is not None, {ALL!r} or an int >= 2")
        for w, p in self.vocab_match:
            if not (0.0 <= p <= 1.0 + 1e-9):
                raise ValueError(f"Query.vocab_match: p of {w!r} is {p}, not in [0, 1]")
        if self.alternatives and abs(sum(r.p for r in self.alternatives) - 1.0) > 1e-6:
            raise ValueError("Query.alternatives: the readings' p must sum to 1, not "
                             f"{sum(r.p for r in self.alternatives)}")

    @property
    def readings(self) -> tuple[Reading, ...]:
        """The weighted readings to marginalise over: :attr:`alternatives`, or this query alone
        with p = 1."""
        return self.alternatives or (Reading(replace(self, alternatives=()), 1.0),)

    @property
    def plural(self) -> bool:
        """Several objects are asked for (:attr:`count` is set)."""
        return self.count is not None

    @property
    def temporal_question(self) -> str:
        """The question an event localizer is asked (G2TR's Temporal Parser output); a plural
        request asks for the time of every such event."""
        if self.verb is None:
            return ""
        if self.plural:
            return (f"when does each {self.verb.replace('_', ' ')} happen? give the exact "
                    f"timestamp of every one")
        return f"when is the {self.verb.replace('_', ' ')} happening? give the exact timestamp"

    @property
    def hops(self) -> int:
        return 1 + sum(r.ref.hops for r in self.relations if isinstance(r.ref, Query))

    def with_(self, **kw: object) -> Query:
        return replace(self, **kw)  # type: ignore[arg-type]

    def to_dict(self) -> dict[str, object]:
        """The query as JSON-ready data (``alternatives`` each with its ``p``)."""
        d: dict[str, object] = {
            "instruction": self.instruction, "verb": self.verb, "role": self.role,
            "object_class": self.object_class, "attributes": list(self.attributes),
            "ordinal": self.ordinal,
            "relations": [{"kind": r.kind, "ref": r.ref.to_dict() if isinstance(r.ref, Query)
                           else r.ref} for r in self.relations],
            "vocab_match": [[w, round(p, 4)] for w, p in self.vocab_match]}
        if self.count is not None:  # absent for a singular request, as before plurals
            d["count"] = self.count
        if self.alternatives:
            d["alternatives"] = [{**r.query.to_dict(), "p": round(r.p, 4)}
                                 for r in self.alternatives]
        return d


@dataclass(frozen=True, slots=True)
class Reading:
    """One reading of an instruction: a :class:`Query` (without alternatives) and its
    probability ``p`` in [0, 1]."""

    query: Query
    p: float

    def __post_init__(self) -> None:
        if not (0.0 <= self.p <= 1.0 + 1e-9):
            raise ValueError(f"Reading.p: {self.p} is not in [0, 1]")
        if self.query.alternatives:
            raise ValueError("Reading.query: a reading has no alternatives of its own")


# ------------------------------------------------------------------------------------------
# Rule-based parser
# ------------------------------------------------------------------------------------------

COLOURS = ("red", "green", "blue", "yellow", "orange", "purple", "pink", "white", "black",
           "brown", "grey", "gray")
CLASSES = ("cup", "mug", "bottle", "cloth", "towel", "rag", "ball", "box", "notebook", "book",
           "marker", "pen", "apple", "banana", "orange", "lemon", "fruit", "cube", "block", "bowl",
           "medicine", "pill", "can", "plate", "spoon", "phone", "remote", "sponge", "glass")
_CLASS_ALIAS = {"mug": "cup", "glass": "cup", "towel": "cloth", "rag": "cloth", "book": "notebook",
                "pen": "marker", "block": "cube", "pill": "medicine"}
_GENERIC = ("object", "thing", "item", "one", "stack")

# (regex, verb, role). Order matters: the first match wins.
_VERB_RULES: tuple[tuple[str, str, str], ...] = (
    (r"\b(into which|in which)\b.*\bpour", "pour", "target"),
    (r"\b(used to pour|used for pouring|poured from|pour(ed)? (water )?(out )?(of|from)|"
     r"i poured with)\b", "pour", "object"),
    (r"\b(poured into|pour(ed)? (water |it |something )?in(to)?|was poured|last poured|"
     r"water was poured|filled)\b", "pour", "target"),
    (r"\b(pouring|poured|pour)\b", "pour", "target"),
    (r"\b(wiped|wipe|wiping|clean(ed|ing)?|dirty|rubbed)\b", "wipe", "object"),
    (r"\b(put|placed|dropped|kept) (the \w+ |it |something )?(in|into|inside)\b", "put_in",
     "target"),
    (r"\b(in|into|inside) (the|a) \w+\b.*\b(put|placed)\b", "put_in", "object"),
    (r"\b(took out|taken out|take out|removed from)\b", "take_out", "object"),
    (r"\b(covered with|used to cover|put over|placed over)\b", "cover", "object"),
    (r"\b(was covered|got covered|hidden under|under the)\b", "cover", "target"),
    (r"\b(uncovered|lifted)\b", "uncover", "object"),
    (r"\b(stack(ed)? on|put on top of|placed on top of)\b", "stack", "target"),
    (r"\b(stack|stacked)\b", "stack", "object"),
    (r"\b(swapped|swap|switched|exchanged)\b", "swap", "object"),
    (r"\b(replaced|replacing)\b", "replace", "object"),
    (r"\b(rotated|turned|orientation)\b", "rotate", "object"),
    (r"\b(dropped|fell|drop)\b", "drop", "object"),
    (r"\b(pushed|push|pushing|slid|slide|sliding|nudged|nudge|nudging|shoved|shove|shoving)\b",
     "push", "move"),
    (r"\b(kept near|placed near|put near|kept next to|placed next to|put next to|kept beside)\b",
     "near", "object"),
    (r"\b(moved|position was changed|position changed|relocated|shifted|move)\b", "move",
     "object"),
    (r"\b(placed|put down|set down|kept|put)\b", "place", "object"),
    (r"\b(holding|held|picked up|grabbed)\b", "hold", "object"),
    # any manipulation ("the last thing I touched", "the first object I handled")
    (r"\b(touched|touch|handled|handle|used|interacted with|manipulated|played with|"
     r"fiddled with)\b", "handle", "object"),
)

#: "the can to the right of the banana", "the cup beside the bowl": a place beside another object.
_SPATIAL = re.compile(r"\b((?:to the |on the )?(?:left|right) of|beside|next to|by the side of|"
                      r"alongside|(?:close|closest|nearest|near) to|nearest|near)\s+"
                      r"(the |a |my |your )"
                      r"([a-z]+(?: [a-z]+)?)")

#: "the ball (that is) in the brown cup": where the wanted object is, in words.
_INSIDE = re.compile(r"\b(that is |which is |that's |now )?(in|inside|within|under|underneath|"
                     r"beneath|covered by|hidden (in|under|by)) (?:the |a |my |your )"
                     r"([a-z]+(?: [a-z]+)?)")

_ORDINALS = ((r"\b(first|earliest)\b", 1), (r"\bsecond\b", 2), (r"\bthird\b", 3),
             (r"\b(last|latest|just|most recently|recently)\b", -1))


#: Number words of "the two cloths", "the three cubes".
NUMBER_WORDS = {"two": 2, "three": 3, "four": 4, "five": 5, "six": 6, "2": 2, "3": 3, "4": 4, "5": 5,
            "6": 6}
_PLURAL_GENERIC = ("objects", "things", "items", "ones", "stuff")
#: Words that ask for every object that fits; "everything" is one with no class.
_ALL_WORDS = ("all", "every", "each", "everything", "any", "anything", "everyone")
#: Where the head phrase of a request ends: a relative clause or a preposition after the noun.
_HEAD_END = re.compile(r"\b(that|which|who|i|you|we|whose|the person|someone|with|in|into|inside|"
                       r"on|onto|from|near|next|beside|under|to|of the|at|by|after|before)\b")


def _plural_of(word: str) -> str | None:
    """The class word (or ``"object"``) whose plural ``word`` is; ``None`` if it is not one
    ("cups" -> "cup", "boxes" -> "box", "glasses" -> "glass", "things" -> "object")."""
    if word in _PLURAL_GENERIC:
        return "object"
    if word in CLASSES:
        return None
    if word.endswith("es") and word[:-2] in CLASSES and word[:-2].endswith(("s", "x", "ch", "sh")):
        return word[:-2]
    if word.endswith("s") and word[:-1] in CLASSES:
        return word[:-1]
    return None


def _head_phrase(text: str) -> str:
    """The words naming the wanted objects: the request without its politeness and imperative,
    up to a relative clause or a preposition ("could you fetch both green cups I moved" ->
    "both green cups")."""
    low = " ".join(text.lower().split())
    low = re.sub(r"^(please |could you |can you |would you |will you |i need |i want |"
                 r"where are |where did |where is |find me |show me )+", "", low)
    low = re.sub(r"^(please )?(pick( up)?|give( me)?|hand( me)?|remove|point to|bring( me)?|"
                 r"grab|get( me)?|find|show( me)?|fetch|take|pass( me)?|collect|gather)\b", "",
                 low).strip()
    end = _HEAD_END.search(low)
    return low[:end.start()] if end and end.start() > 0 else low


def parse_count(text: str) -> int | str | None:
    """How many objects a request asks for (see :attr:`Query.count`): ``None`` for one, an int
    for "the two cloths", "both cups", :data:`ALL` for "all the cups", "every cup",
    "everything I ...", or a plural head noun ("the cups I poured into").

    Only the head phrase counts (the words up to the relative clause or a preposition), so
    "the cup with the balls in it" asks for one cup.

    >>> [parse_count(t) for t in ("Give me the cup", "Give me both cups", "Hand me everything I "
    ...  "put in the box", "the two cloths I dropped", "all the balls", "the ball with the cubes")]
    [None, 2, 'all', 2, 'all', None]
    """
    words = re.findall(r"[a-z0-9]+", _head_phrase(text))
    count: int | str | None = None
    for w in words:
        if w in NUMBER_WORDS:
            count = NUMBER_WORDS[w]
        elif w == "both":
            count = 2
        elif w in _ALL_WORDS and count is None:
            count = ALL
        if w in ("everything", "anything", "everyone"):
            return count if count is not None else ALL
        if w in CLASSES or w in _GENERIC:
            return count if w != "ones" else (count or ALL)
        if _plural_of(w) is not None:
            return count if count is not None else ALL
    if count is None and words and len(words[-1]) > 3 and words[-1].endswith("s") and \
            not words[-1].endswith(("ss", "us", "is", "os", "as")) and words[0] in (
                "the", "my", "those", "these", "some"):
        return ALL  # a plural noun the catalogue does not know ("the jars", "my keys")
    return count


def canonical_verb(word: str) -> str | None:
    """Map a verb as written to a canonical verb (``None`` when it names no event)."""
    for pat, verb, _ in _VERB_RULES:
        if re.search(pat, word.lower()):
            return verb
    return None


def _noun_phrase(text: str) -> tuple[str | None, tuple[str, ...]]:
    """Class and attributes of the first object phrase in ``text``."""
    words = re.findall(r"[a-z]+", text.lower())
    attrs: list[str] = []
    for i, w in enumerate(words):
        if w in COLOURS and not (w == "orange" and i + 1 < len(words) and words[i + 1] in
                                 _GENERIC + CLASSES):
            attrs.append("gray" if w == "grey" else w)
        elif w == "orange":
            attrs.append("orange")
        if w in ("left", "right", "leftmost", "rightmost", "top", "bottom", "dirty", "big",
                 "small", "large"):
            attrs.append(w.replace("most", ""))
        plural = _plural_of(w)
        if w in CLASSES or (plural is not None and plural != "object"):
            base = w if w in CLASSES else str(plural)
            if base == "orange" and attrs and attrs[-1] == "orange" and i + 1 < len(words) and \
                    words[i + 1] in CLASSES:
                continue
            if attrs and attrs[-1] == base:
                attrs.pop()
            return _CLASS_ALIAS.get(base, base), tuple(attrs)
        if w in _GENERIC or plural == "object" or w in ("everything", "anything"):
            return None, tuple(attrs)
    return None, tuple(attrs)


def parse_instruction(text: str) -> Query:
    """Parse an instruction with rules (verbs, roles, ordinals, relations, two-hop "after").

    >>> q = parse_instruction("Hand me the cup that was last poured into")
    >>> (q.verb, q.role, q.object_class, q.ordinal)
    ('pour', 'target', 'cup', -1)
    """
    t = " ".join(text.strip().split())
    low = t.lower()
    m = re.search(r"^(.*?)\b(after|before)\b (i |you |the person |someone )?(.+)$", low)
    relations: list[Relation] = []
    head = low
    if m and canonical_verb(m.group(4)) is not None:
        head = m.group(1)
        relations.append(Relation(m.group(2), parse_instruction(m.group(4))))
    # The object phrase is what the action word governs: skip the leading imperative.
    # a polite question's modal is no object: "Can you find the box?" asks for the box
    lead = re.sub(r"^((can|could|would|will) (you|u) (please )?|(can|could|may) i (have|get) |"
                  r"please )+", "", head)
    body = re.sub(r"^(please )?(pick( up)?|give( me)?|hand( me)?|remove|point to|bring( me)?|"
                  r"grab|get( me)?|find|show( me)?|where is|where's|fetch|take)\b", "", lead).strip()
    obj_part = re.split(r"\b(that|which|i|you|whose|into which|using which|with which|the person)\b",
                        body, maxsplit=1)[0]
    cls, attrs = _noun_phrase(obj_part or body)
    # "the can to the right of the banana": a place relative to another object, not "the
    # rightmost can"
    spatial = _SPATIAL.search(body)
    placed_near = canonical_verb(head) == "near"  # "the cup I placed near the bowl": the event's
    if spatial and _noun_phrase(spatial.group(3))[0] is not None and not (
            placed_near and "left" not in spatial.group(1) and "right" not in spatial.group(1)):
        word = spatial.group(1)
        kind = "left_of" if "left" in word else "right_of" if "right" in word else "beside"
        relations.append(Relation(kind, spatial.group(3).strip()))
        attrs = tuple(a for a in attrs if a not in ("left", "right"))
        body_sides = body[:spatial.start()] + body[spatial.end():]
    else:
        body_sides = body
    for side in ("left", "right"):
        if side not in attrs and re.search(rf"\b(on|to) the {side}\b|\b{side}(most)?\b",
                                           body_sides):
            attrs = attrs + (side,)
    # depth from the camera's point of view (the person's, who looks with it): "the cup closest
    # to me" is the nearest the camera, lowest in the image; "furthest from me" the farthest
    if re.search(r"\b(closest|nearest|close) to (me|you|us)\b", body_sides):
        attrs = attrs + ("near",)
    elif re.search(r"\b(furthest|farthest|far(thest)? away|furthest away) from (me|you|us)\b",
                   body_sides):
        attrs = attrs + ("far",)
    verb: str | None = None
    role = "object"
    for pat, v, r in _VERB_RULES:
        if re.search(pat, head):
            verb, role = v, ("object" if r == "move" else r)
            break
    if verb == "wipe" and "dirty" in head and "dirty" not in attrs:
        attrs = attrs + ("dirty",)
    ordinal = None
    for pat, k in _ORDINALS:
        if re.search(pat, head):
            ordinal = k
            break
    near = re.search(r"\b(near|next to|beside) (the |a )?([a-z ]+?)( first| second| last|$)", head)
    if near and verb == "near":
        relations.append(Relation("near", near.group(3).strip()))
    rep = re.search(r"\breplaced (the |a )?([a-z ]+?)$", head)
    if rep and verb == "replace":
        relations.append(Relation("replaced", rep.group(2).strip()))
    holds = re.search(r"\b(with|that has|which has|that holds|holding|hiding|that hides|that covers|"
                      r"covering|containing|that contains)( the| a| my)? ([a-z]+)( under it| in it|"
                      r" inside( it)?| beneath it)?", head)
    if holds and (holds.group(4) or holds.group(1) not in ("with",)) and \
            _noun_phrase(holds.group(3))[0] is not None:
        relations.append(Relation("contains", holds.group(3)))
        if verb == "hold" and holds.group(1) in ("holding",):
            verb = None
    inside = _INSIDE.search(obj_part or body) or (_INSIDE.search(body) if cls else None)
    if inside and _noun_phrase(inside.group(4))[0] is not None:
        relations.append(Relation("in", inside.group(4).strip()))
    pour_src = re.search(r"\bpoured from (the |a )?([a-z ]+?)$", head)
    if pour_src and verb == "pour" and role == "target":
        relations.append(Relation("source", pour_src.group(2).strip()))
    if cls is None and verb == "wipe":
        cls = None
    count = parse_count(t)
    if count is not None:
        # a plural request's objects are named by its head phrase (politeness and all)
        hc, ha = _noun_phrase(_head_phrase(t))
        if hc is not None or cls is None:
            cls, attrs = hc, ha + tuple(a for a in attrs if a in ("left", "right") and a not in ha)
        verb, role, ordinal, relations = _plural_reading(head, verb, role, ordinal, relations)
    return Query(instruction=t, verb=verb, role=role, object_class=cls, attributes=attrs,
                 ordinal=ordinal, relations=tuple(relations), count=count)


#: "(I) put in the box", "stacked on the notebook", "covered with the cup": the wanted objects
#: are the event's ``object`` or ``target`` and the phrase names the other participant.
_PARTNER_RULES: tuple[tuple[str, str, str], ...] = (
    (r"\b(?:put|placed|dropped|kept|set) (?:in|into|inside) (?:the |a |my )?([a-z]+(?: [a-z]+)?)$",
     "put_in", "object"),
    (r"\b(?:put|placed|dropped|kept|set) (?:the |a |my )([a-z]+(?: [a-z]+)?) (?:in|into|inside)$",
     "put_in", "target"),
    (r"\b(?:took|taken|take|removed) out of (?:the |a |my )?([a-z]+(?: [a-z]+)?)$", "take_out",
     "object"),
    (r"\b(?:stacked|put|placed) on(?: top of)? (?:the |a |my )?([a-z]+(?: [a-z]+)?)$", "stack",
     "object"),
    (r"\bstacked (?:the |a |my )([a-z]+(?: [a-z]+)?) on$", "stack", "target"),
    (r"\b(?:covered|hid|hidden) (?:with|under) (?:the |a |my )?([a-z]+(?: [a-z]+)?)$", "cover",
     "target"),
    (r"\b(?:covered|used to cover|put over) (?:the |a |my )([a-z]+(?: [a-z]+)?)(?: with)?$",
     "cover", "object"),
    # the other participant unnamed: "everything I stacked something on"
    (r"\b(?:put|placed|dropped|kept|set) (?:something|things|stuff|it) (?:in|into|inside)$",
     "put_in", "target"),
    (r"\b(?:stacked|put|placed|set) (?:something|things|stuff|it) on(?: top)?$", "stack",
     "target"),
    (r"\bcovered (?:something|things|stuff|it) with$", "cover", "object"),
)


def _plural_reading(head: str, verb: str | None, role: str, ordinal: int | None,
                    relations: list[Relation]
                    ) -> tuple[str | None, str, int | None, list[Relation]]:
    """A plural request's event reading: the other participant named in the clause becomes a
    ``partner`` relation (its role read from where the phrase stands: "everything I put in the
    box" asks for the objects put in, "the boxes I put the balls in" for the containers), and
    ordinals do not apply ("all the cups I moved last" asks for every cup moved)."""
    found = partner_reading(head)
    if found is not None:
        return found[0], found[1], None, relations + ([found[2]] if found[2] else [])
    return verb, role, None, relations


def partner_reading(text: str) -> tuple[str, str, Relation | None] | None:
    """``(verb, role, Relation("partner", words))`` when the clause ends naming the event's
    other participant ("... I put in the box" -> ``("put_in", "object", partner 'box')``),
    ``(verb, role, None)`` when it ends with an unnamed one ("... I stacked something on" ->
    ``("stack", "target", None)``), else ``None``."""
    clause = re.sub(r"[,.?!]+|\bplease\b", " ", text.lower())
    clause = " ".join(clause.split())
    for pat, v, r in _PARTNER_RULES:
        m = re.search(pat, clause)
        if m and not m.groups():
            return v, r, None
        if m and _noun_phrase(m.group(1))[0] is not None:
            return v, r, Relation("partner", m.group(1))
    return None
