"""Verb shapes and relation kinds as data: the table behind ``verb_likelihood`` and the relation
terms of the posterior.

The table is ``g2tr_belief/data/verbs.json`` (format ``g2tr-verb-table/1``), shipped with the
package; :func:`load_verb_table` reads it, or any copy of it with other numbers. Every number in
it has a name and a reason. Its sections:

``levels``
    ``hi`` / ``mid`` / ``lo``: the likelihood values a verb's shape row may use; ``floor`` (value
    ``null``) is the caller's floor.
``shapes``
    The thresholds that name a segment's shape (``moved``, ``returned``, ``rubbed``, ``rotated``,
    ``appear``, ``vanish``) and the order in which they are tried (first that fits wins).
``factors``
    ``no_hand`` (no hand came near: the likelihood scales from this to 1 with the hand's
    closeness) and ``hidden_at_end`` (a verb that leaves the object in view, on a track not seen
    at the end).
``roles``
    ``eps``: mass kept on the acted-on track when the partner is the target.
``verbs``
    Per verb: ``shapes`` (shape -> a level, or ``{"when": condition, "then": level, "else":
    level}`` with a condition of the ``conditions`` section), ``leaves_in_view``, and optionally
    ``partner_kinds`` (which partner kinds can be the target), ``handled_receiver`` (target weight
    of the handled track when no partner fits) and ``covered_reads_reversed`` (a vanish segment is
    the event seen from the target). ``default`` is the row of a verb the table does not know.
``relations``
    Per relation kind of a query (``near``, ``source``, ``replaced``, ``after``, ``before``,
    ``contains``): its floor / eps and scales.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass
from functools import lru_cache
from pathlib import Path
from typing import Any

from .versioned import check_format, load_versioned

__all__ = ["FORMAT", "SHAPES", "CONDITIONS", "ShapeThresholds", "VerbRow", "RelationTerms",
           "VerbTable", "load_verb_table", "default_table"]

FORMAT = "g2tr-verb-table/1"
DEFAULT_PATH = Path(__file__).resolve().parent / "data" / "verbs.json"

#: The segment shapes a verb row scores.
SHAPES = ("rubbed", "returned", "rotated", "moved", "appear", "vanish")
#: Conditions a shape entry may depend on.
CONDITIONS = ("has_partners", "on_top", "covered", "replaced_partner")
_LEVELS = ("hi", "mid", "lo", "floor")

#: A shape entry: a level name, or (condition, level if true, level if false).
Entry = str | tuple[str, str, str]


@dataclass(frozen=True, slots=True)
class ShapeThresholds:
    """What names a segment's shape (see the table's ``shapes`` section for each reason)."""

    moved_sizes: float  # object sizes of end-to-start displacement for "moved"
    returned_path_sizes: float  # object sizes of path for "returned"
    returned_disp_of_path: float  # displacement under this share of the path for "returned"
    rubbed_reversals: int  # direction reversals for "rubbed"
    rotated_log_aspect: float  # |log(w/h)| change for "rotated"
    rotated_disp_sizes: float  # object sizes of displacement under which a turn is in place


@dataclass(frozen=True, slots=True)
class VerbRow:
    """One verb's row: its shape entries and role rules."""

    verb: str
    shapes: Mapping[str, Entry]
    leaves_in_view: bool
    partner_kinds: tuple[str, ...] | None = None  # None: any partner kind is the target
    handled_receiver: float | None = None  # target weight of the handled track, no partner
    covered_reads_reversed: bool = False
    reason: str = ""


@dataclass(frozen=True, slots=True)
class RelationTerms:
    """The numbers of the query-relation terms of ``log p(s)`` (table section ``relations``)."""

    near_floor: float
    near_min_scale_px: float
    source_floor: float
    replaced_floor: float
    after_floor: float
    after_slack_s: float
    before_floor: float
    before_slack_s: float
    contains_eps: float


@dataclass(frozen=True, slots=True)
class VerbTable:
    """The whole table, read by :func:`load_verb_table`."""

    levels: Mapping[str, float]  # hi / mid / lo
    thresholds: ShapeThresholds
    order: tuple[str, ...]
    no_hand: float
    hidden_at_end: float
    role_eps: float
    verbs: Mapping[str, VerbRow]
    default: VerbRow
    relations: RelationTerms

    def row(self, verb: str) -> VerbRow:
        """The row of ``verb`` (the ``default`` row for a verb the table does not know)."""
        return self.verbs.get(verb, self.default)

    def level(self, entry: Entry, conditions: Mapping[str, bool], floor: float) -> float:
        """The value of a shape entry, given the segment's conditions and the caller's floor."""
        name = entry if isinstance(entry, str) else entry[1] if conditions[entry[0]] else entry[2]
        return floor if name == "floor" else self.levels[name]


def _field(sec: Mapping[str, Any], key: str, where: str) -> Any:
    if not isinstance(sec, Mapping) or key not in sec:
        raise ValueError(f"{where}: missing field {key!r}")
    return sec[key]


def _value(sec: Mapping[str, Any], key: str, where: str) -> Any:
    item = _field(sec, key, where)
    if isinstance(item, Mapping):
        return _field(item, "value", f"{where}.{key}")
    return item


def _entry(e: Any, where: str) -> Entry:
    if isinstance(e, str):
        if e not in _LEVELS:
            raise ValueError(f"{where}: unknown level {e!r} (one of {_LEVELS})")
        return e
    if isinstance(e, Mapping) and set(e) == {"when", "then", "else"}:
        if e["when"] not in CONDITIONS:
            raise ValueError(f"{where}: unknown condition {e['when']!r} (one of {CONDITIONS})")
        return (str(e["when"]), str(_entry(e["then"], where)), str(_entry(e["else"], where)))
    raise ValueError(f"{where}: a shape entry is a level name or {{when, then, else}}, got {e!r}")


def _row(verb: str, d: Mapping[str, Any], where: str) -> VerbRow:
    shapes = d.get("shapes")
    if not isinstance(shapes, Mapping):
        raise ValueError(f"{where}: field 'shapes' must be an object")
    for s in shapes:
        if s not in SHAPES:
            raise ValueError(f"{where}.shapes: unknown shape {s!r} (one of {SHAPES})")
    pk = d.get("partner_kinds")
    hr = d.get("handled_receiver")
    return VerbRow(verb=verb, shapes={s: _entry(e, f"{where}.shapes.{s}") for s, e in shapes.items()},
                   leaves_in_view=bool(d.get("leaves_in_view", False)),
                   partner_kinds=None if pk is None else tuple(str(k) for k in pk),
                   handled_receiver=None if hr is None else float(hr),
                   covered_reads_reversed=bool(d.get("covered_reads_reversed", False)),
                   reason=str(d.get("reason", "")))


def parse_verb_table(d: Mapping[str, Any], where: str = "verb table") -> VerbTable:
    """A :class:`VerbTable` from the table's JSON object; errors name the field."""
    check_format(d.get("format"), FORMAT.split("/")[0], 1, file=where)
    lv = _field(d, "levels", where)
    levels = {k: float(_value(lv, k, f"{where}.levels")) for k in ("hi", "mid", "lo")}
    sh = _field(d, "shapes", where)
    w = f"{where}.shapes"
    th = ShapeThresholds(
        moved_sizes=float(_value(sh, "moved_sizes", w)),
        returned_path_sizes=float(_value(sh, "returned_path_sizes", w)),
        returned_disp_of_path=float(_value(sh, "returned_disp_of_path", w)),
        rubbed_reversals=int(_value(sh, "rubbed_reversals", w)),
        rotated_log_aspect=float(_value(sh, "rotated_log_aspect", w)),
        rotated_disp_sizes=float(_value(sh, "rotated_disp_sizes", w)))
    order = tuple(str(s) for s in sh.get("order", SHAPES))
    if sorted(order) != sorted(SHAPES):
        raise ValueError(f"{w}.order: must list each of {SHAPES} once")
    fa, ro = _field(d, "factors", where), _field(d, "roles", where)
    rel = {k: _field(_field(d, "relations", where), k, f"{where}.relations")
           for k in ("near", "source", "replaced", "after", "before", "contains")}
    w = f"{where}.relations"
    relations = RelationTerms(
        near_floor=float(_value(rel["near"], "floor", f"{w}.near")),
        near_min_scale_px=float(_value(rel["near"], "min_scale_px", f"{w}.near")),
        source_floor=float(_value(rel["source"], "floor", f"{w}.source")),
        replaced_floor=float(_value(rel["replaced"], "floor", f"{w}.replaced")),
        after_floor=float(_value(rel["after"], "floor", f"{w}.after")),
        after_slack_s=float(_value(rel["after"], "slack_s", f"{w}.after")),
        before_floor=float(_value(rel["before"], "floor", f"{w}.before")),
        before_slack_s=float(_value(rel["before"], "slack_s", f"{w}.before")),
        contains_eps=float(_value(rel["contains"], "eps", f"{w}.contains")))
    verbs = {str(v): _row(str(v), r, f"{where}.verbs.{v}")
             for v, r in _field(d, "verbs", where).items()}
    return VerbTable(levels=levels, thresholds=th, order=order,
                     no_hand=float(_value(fa, "no_hand", f"{where}.factors")),
                     hidden_at_end=float(_value(fa, "hidden_at_end", f"{where}.factors")),
                     role_eps=float(_value(ro, "eps", f"{where}.roles")),
                     verbs=verbs, default=_row("*", _field(d, "default", where), f"{where}.default"),
                     relations=relations)


def load_verb_table(path: str | Path | None = None) -> VerbTable:
    """Read a verb table (the shipped ``data/verbs.json`` by default)."""
    p = Path(path) if path is not None else DEFAULT_PATH
    doc = load_versioned(p, FORMAT.split("/")[0], 1)
    return parse_verb_table(doc.data, str(p))


@lru_cache(maxsize=1)
def default_table() -> VerbTable:
    """The shipped table, read once."""
    return load_verb_table()
