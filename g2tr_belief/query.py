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

__all__ = ["Query", "Relation", "Reading", "VERBS", "ROLES", "parse_instruction", "canonical_verb"]

#: Canonical event verbs: the contract's verbs plus those of the real clips.
VERBS: tuple[str, ...] = (
    "move", "push", "pick_place", "drop", "wipe", "pour", "put_in", "take_out", "cover",
    "uncover", "stack", "swap", "place", "rotate", "replace", "hold", "near",
)

#: Roles an object can play in an event: the acted-on ``object`` (the hand moved it), the
#: ``target`` (receiver: poured into, put into, covered, stacked on, replaced).
ROLES: tuple[str, ...] = ("object", "target")


@dataclass(frozen=True, slots=True)
class Relation:
    """A constraint to another object or event: ``kind`` in ``near``, ``replaced``, ``source``,
    ``contains`` (the wanted object holds or covers ``ref``), ``after``, ``before``; ``ref`` the
    other object's words or a sub-query."""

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

    def __post_init__(self) -> None:
        if self.role not in ROLES:
            raise ValueError(f"Query.role: {self.role!r} is not one of {ROLES}")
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
    def temporal_question(self) -> str:
        """The question an event localizer is asked (G2TR's Temporal Parser output)."""
        if self.verb is None:
            return ""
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
    (r"\b(pushed|push|slid)\b", "push", "move"),
    (r"\b(kept near|placed near|put near|kept next to|placed next to|put next to|kept beside)\b",
     "near", "object"),
    (r"\b(moved|position was changed|position changed|relocated|shifted|move)\b", "move",
     "object"),
    (r"\b(placed|put down|set down|kept|put)\b", "place", "object"),
    (r"\b(holding|held|picked up|grabbed)\b", "hold", "object"),
)

_ORDINALS = ((r"\b(first|earliest)\b", 1), (r"\bsecond\b", 2), (r"\bthird\b", 3),
             (r"\b(last|latest|just|most recently|recently)\b", -1))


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
        if w in CLASSES or (w.endswith("s") and w[:-1] in CLASSES):
            base = w if w in CLASSES else w[:-1]
            if base == "orange" and attrs and attrs[-1] == "orange" and i + 1 < len(words) and \
                    words[i + 1] in CLASSES:
                continue
            if attrs and attrs[-1] == base:
                attrs.pop()
            return _CLASS_ALIAS.get(base, base), tuple(attrs)
        if w in _GENERIC:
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
    body = re.sub(r"^(please )?(pick( up)?|give( me)?|hand( me)?|remove|point to|bring( me)?|"
                  r"grab|get( me)?|find|show( me)?|where is|where's|fetch|take)\b", "", head).strip()
    obj_part = re.split(r"\b(that|which|i|you|whose|into which|using which|with which|the person)\b",
                        body, maxsplit=1)[0]
    cls, attrs = _noun_phrase(obj_part or body)
    for side in ("left", "right"):
        if side not in attrs and re.search(rf"\b(on|to) the {side}\b|\b{side}(most)?\b", body):
            attrs = attrs + (side,)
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
    pour_src = re.search(r"\bpoured from (the |a )?([a-z ]+?)$", head)
    if pour_src and verb == "pour" and role == "target":
        relations.append(Relation("source", pour_src.group(2).strip()))
    if cls is None and verb == "wipe":
        cls = None
    return Query(instruction=t, verb=verb, role=role, object_class=cls, attributes=attrs,
                 ordinal=ordinal, relations=tuple(relations))
