"""``g2tr parse TEXT --json``: the query and its weighted readings (issue 18)."""

import json

import pytest

from experiments.cli import main


def _run(capsys, *argv):
    rc = main(list(argv))
    out = capsys.readouterr()
    return rc, out.out, out.err


def test_parse_json_has_the_query_and_alternatives(capsys):
    rc, out, _ = _run(capsys, "parse", "Fetch the crock I put the lid on", "--json")
    assert rc == 0
    d = json.loads(out)
    assert {"verb", "role", "object_class", "attributes", "ordinal", "relations",
            "alternatives"} <= set(d)
    assert (d["verb"], d["role"], d["object_class"]) == ("cover", "target", "crock")
    alts = d["alternatives"]
    assert [(a["verb"], a["role"]) for a in alts] == [("cover", "target"), ("stack", "target")]
    assert sum(a["p"] for a in alts) == pytest.approx(1.0)
    assert all(a["object_class"] == "crock" for a in alts)


def test_parse_keeps_the_users_word_and_one_sure_reading(capsys):
    rc, out, _ = _run(capsys, "parse", "Bring me the second pitcher I poured from", "--json")
    d = json.loads(out)
    assert rc == 0 and (d["verb"], d["role"], d["object_class"], d["ordinal"]) == \
        ("pour", "object", "pitcher", 2)
    assert d["vocab_match"][0][0] == "bottle"  # beside the word, not instead of it
    assert [a["p"] for a in d["alternatives"]] == [1.0]
    rc, out, _ = _run(capsys, "parse", "Give me the glass I filled after I wiped the tray",
                      "--json")
    rel = json.loads(out)["relations"]
    assert rel[0]["kind"] == "after" and rel[0]["ref"]["verb"] == "wipe"


def test_parse_text_output_and_rules_parser(capsys):
    rc, out, _ = _run(capsys, "parse", "Give me the tumbler I filled")
    assert rc == 0 and out.startswith("verb=pour role=target class=tumbler")
    rc, out, _ = _run(capsys, "parse", "Give me the cup I filled", "--parser", "rules", "--json")
    assert rc == 0 and json.loads(out)["object_class"] == "cup"


def test_parse_empty_instruction_is_bad_input(capsys):
    rc, _, err = _run(capsys, "parse", "  ")
    assert rc == 2 and err.strip() == "g2tr: error: parse: the instruction is empty"
