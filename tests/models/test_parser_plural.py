"""The spaCy parser's count of a plural request (``models.parser``), beside the rules'."""

import pytest

from g2tr_belief.query import ALL
from models.parser import parse

CASES = [
    ("Give me all the cups I poured into", ALL, "pour", "target", "cup"),
    ("Hand me the two cloths I dropped", 2, "drop", "object", "cloth"),
    ("Bring me everything I put in the box", ALL, "put_in", "object", None),
    ("Could you fetch both green cups I moved?", 2, "move", "object", "cup"),
    ("Grab all of the cubes I stacked on the notebook", ALL, "stack", "object", "cube"),
    ("Pick up the three cubes", 3, None, "object", "cube"),
    ("Hand me the coins I dropped into the piggy bank", ALL, None, None, "coin"),
    ("Bring me the thermos", None, None, "object", "thermos"),
    ("Give me the ball I put in the box", None, "put_in", "object", "ball"),
    ("Grab all of the boxes I stacked something on", ALL, "stack", "target", "box"),
    # "both" hangs on "me" in spaCy's parse: the head phrase's number still counts
    ("Show me both of the cloths I shifted", 2, "move", "object", "cloth"),
    # a plural ending like "canvas", but of a catalogue class: a plural
    ("Show me all the bananas I picked up and placed elsewhere", ALL, "pick_place", "object",
     "banana"),
    ("Pick up the canvas", None, None, "object", "canvas"),
    # the clause hangs on the noun after "of", not on the quantifier: its verb is read (the
    # rules know no "let fall")
    ("Point to all of the cubes I let fall onto the table", ALL, "drop", "object", "cube"),
    ("Show me both of the cloths I let fall onto the table", 2, "drop", "object", "cloth"),
    # "let" read as an auxiliary and the clause hung on the root unlabelled ("dep"): still read
    ("Take everything I let fall onto the table, please", ALL, "drop", "object", None),
]


@pytest.mark.parametrize("text,count,verb,role,cls", CASES)
def test_parser_counts_what_a_request_asks_for(text, count, verb, role, cls):
    q = parse(text)
    assert q.count == count and q.object_class == cls
    if verb is not None:
        assert (q.verb, q.role) == (verb, role)
    assert ("count" in q.to_dict()) == (count is not None)
    if count is not None:
        assert all(r.query.count == count for r in q.readings)


def test_a_plural_request_keeps_its_partner_and_drops_the_ordinal():
    q = parse("Bring me everything I put in the box last")
    assert (q.count, q.verb, q.role, q.ordinal) == (ALL, "put_in", "object", None)
    # the partner's words are read as a noun phrase: "box last" names a box
    assert [r.ref for r in q.relations if r.kind == "partner"] == ["box last"]
