"""The verb lexicon on hand-made frames (no model loaded)."""

from __future__ import annotations

import pytest

from g2tr_belief.query import ROLES, VERBS
from models.verb_lexicon import FAMILIES, PHRASAL, VERB_FAMILY, Frame, family_of, readings


def _top(f: Frame) -> tuple[str, str]:
    v, r, _ = readings(f)[0]
    return v, r


@pytest.mark.parametrize("frame, want", [
    (Frame("pour", "prep:from"), ("pour", "object")),               # the pitcher I poured from
    (Frame("fill", "obj"), ("pour", "target")),                     # the tumbler I filled
    (Frame("top", "obj", frozenset({"up"})), ("pour", "target")),   # the jug I topped up
    (Frame("tip", "obj", frozenset({"over"})), ("drop", "object")),  # the figurine I tipped over
    (Frame("tip", "obj", preps=(("over", "glass"),)), ("pour", "object")),  # tipped over the glass
    (Frame("knock", "obj", frozenset({"off"}), preps=(("off", "table"),)), ("drop", "object")),
    (Frame("take", "subj", dobj="place", extra=frozenset({"place_of"}), replaced="mug"),
     ("replace", "object")),                                        # took the mug's place
    (Frame("put", "prep:on", dobj="teapot", preps=()), ("stack", "target")),
    (Frame("put", "obj", preps=(("on", "jar"),), head="lid"), ("cover", "object")),
    (Frame("hide", "prep:under", dobj="coin"), ("cover", "object")),  # the saucer I hid the coin under
    (Frame("hide", "obj", preps=(("under", "bowl"),)), ("cover", "target")),
    (Frame("put", "obj", preps=(("under", "bowl"),)), ("cover", "target")),
    (Frame("take", "obj", frozenset({"off"}), preps=(("off", "pot"),), head="lid"),
     ("uncover", "object")),
    (Frame("pull", "prep:out", dobj="cookie"), ("take_out", "target")),
    (Frame("set", "obj", frozenset({"down"})), ("place", "object")),
    (Frame("wipe", "prep:with", dobj="table"), ("wipe", "object")),
    (Frame("go", "prep:in", liquid=True), ("pour", "target")),      # the goblet the wine went into
    (Frame("go", "prep:in"), ("put_in", "target")),
    (Frame("be", "subj", extra=frozenset({"bottom"}), preps=(("under", "pile"),)),
     ("stack", "target")),
    (Frame("change", "obj", extra=frozenset({"whose:position"})), ("move", "object")),
])
def test_readings(frame, want):
    assert _top(frame) == want
    rs = readings(frame)
    assert abs(sum(p for _, _, p in rs) - 1.0) < 1e-12
    assert all(v in VERBS and r in ROLES for v, r, _ in rs)


def test_unknown_verb_has_no_reading():
    assert readings(Frame("frobnicate", "obj")) == []
    assert family_of("frobnicate", frozenset()) is None


def test_every_family_is_defined_and_answers_in_the_contracts_verbs():
    fams = set(VERB_FAMILY.values()) | set(PHRASAL.values())
    assert fams <= set(FAMILIES)
    for fam in fams:
        for slot in ("subj", "obj", "instr", "prep:in", "prep:on", "prep:from", "prep:with"):
            for v, r, p in readings(Frame("x", slot), fam):
                assert v in VERBS and r in ROLES and 0 < p <= 1
