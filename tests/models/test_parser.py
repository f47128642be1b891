"""The instruction parser with the real dependency parser and sentence-embedding model."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from experiments.parser_eval import OPEN_SETS, catalogue_class, score_open
from g2tr_belief.query import Query, Reading, parse_instruction
from models.parser import (
    load_embedder,
    load_nlp,
    parse,
    parse_detailed,
    parse_record,
    vocab_match,
)

DATA = Path(__file__).parent / "data"
REAL = Path("/work/shared/data/g2tr-real/items.json")


def _right(q, it) -> bool:
    """Verb (any of), role and the catalogue class the parse points at."""
    verb = q.verb is None if it["verbs"] is None else q.verb in it["verbs"]
    role = it["verbs"] is None or q.role == it["role"]
    return verb and role and catalogue_class(q) == it["class"]


@pytest.fixture(scope="module")
def models():
    return load_embedder(), load_nlp()


def test_models_are_loaded_once(models):
    emb, nlp = models
    assert load_embedder() is emb and load_nlp() is nlp
    assert emb.encode(["a cup"], normalize_embeddings=True).shape == (1, 384)
    assert [t.dep_ for t in nlp("Give me the cup")][:1] == ["ROOT"]


@pytest.mark.parametrize("text, verb, role, word, catalogue", [
    ("Pick up the thing I cleaned the table with", "wipe", "object", None, None),
    ("Bring me the flask I poured into the beaker", "pour", "object", "flask", "bottle"),
    ("Show me the box I dropped the keys into", "put_in", "target", "box", "box"),
    ("Pass me the carton I put the apple in", "put_in", "target", "carton", "box"),
    ("Show me the ball I tossed into the bowl", "put_in", "object", "ball", "ball"),
    ("Grab the dish I covered the apple with", "cover", "object", "dish", "bowl"),
    ("Give me the cup", None, "object", "cup", "cup"),
    # the examples
    ("Bring me the pitcher I poured from", "pour", "object", "pitcher", "bottle"),
    ("Give me the tumbler I filled", "pour", "target", "tumbler", "cup"),
    ("Hand me the figurine I tipped over", "drop", "object", "figurine", None),
    ("Grab the coaster that took the mug's place", "replace", "object", "coaster", None),
    ("Pick up the thing I knocked off the table", "drop", "object", None, None),
])
def test_open_wording(models, text, verb, role, word, catalogue):
    q = parse(text)
    assert (q.verb, q.role, q.object_class) == (verb, role, word)
    if catalogue is not None:
        assert catalogue_class(q) == catalogue


def test_class_word_is_kept_and_lemmatised(models):
    q = parse("Get me the jars I switched around")
    assert q.object_class == "jar" and q.verb == "swap"
    assert parse("Give me the thermos I carried over to the sink").object_class == "thermos"
    # "can" the noun, not the modal
    assert parse("Bring me the red can beside the ball").object_class == "can"


def test_vocab_match_is_beside_the_word_never_instead(models):
    q = parse("Give me the tumbler I filled")
    assert q.object_class == "tumbler"
    assert q.vocab_match[0][0] == "cup"
    assert sum(p for _, p in q.vocab_match) <= 1.0 + 1e-9
    assert vocab_match("cup") == (("cup", 1.0),)
    assert vocab_match("mug") == (("cup", 1.0),)  # a synonym the engine's identity knows
    fig = vocab_match("figurine")
    assert sum(p for _, p in fig) < 0.9  # like nothing in the catalogue: mass left on "none"
    assert vocab_match("tumbler", ("bowl", "plate"))[0][0] in ("bowl", "plate")


def test_ambiguous_instruction_has_weighted_readings(models):
    q = parse("Fetch the crock I put the lid on")
    assert q.alternatives, "putting a lid on is a covering or a stacking"
    assert abs(sum(r.p for r in q.alternatives) - 1.0) < 1e-9
    assert q.alternatives[0].query == q.with_(alternatives=())
    assert {(r.query.verb, r.query.role) for r in q.alternatives} == {("cover", "target"),
                                                                       ("stack", "target")}
    assert all(r.query.object_class == "crock" for r in q.alternatives)
    assert q.readings == q.alternatives
    single = parse("Give me the tumbler I filled")
    assert single.alternatives == () and single.readings == (Reading(single, 1.0),)


def test_frame_slot_from_structure(models):
    d = parse_detailed("Bring me the pitcher I poured from")
    assert d.verb_from == "structure" and d.frame is not None and d.frame.slot == "prep:from"
    d = parse_detailed("Get me the tray I set the teapot on")
    assert d.frame is not None and d.frame.slot == "prep:on" and d.frame.dobj == "teapot"
    assert (d.query.verb, d.query.role) == ("stack", "target")


def test_relations_and_two_hop(models):
    q = parse("Give me the glass I poured the water into after I wiped the tray")
    assert (q.verb, q.role, q.object_class) == ("pour", "target", "glass")
    after = [r for r in q.relations if r.kind == "after"]
    assert len(after) == 1 and isinstance(after[0].ref, Query) and after[0].ref.verb == "wipe"
    q = parse("Grab the coaster that took the mug's place")
    assert [(r.kind, r.ref) for r in q.relations] == [("replaced", "mug")]


def test_implied_class_is_a_hint_not_the_class(models):
    d = parse_detailed("Pick up the thing I cleaned the table with")
    assert d.query.object_class is None and d.implied_class == "cloth"
    assert d.verb_from == "structure"


def test_to_dict_has_the_query_and_alternatives(models):
    d = parse("Fetch the crock I put the lid on").to_dict()
    assert {"verb", "role", "object_class", "attributes", "ordinal", "relations",
            "vocab_match", "alternatives"} <= set(d)
    assert all("p" in a for a in d["alternatives"])  # type: ignore[union-attr]


@pytest.mark.parametrize("path, whole, verb_role", [
    (OPEN_SETS[0], 63, 63),  # measured 65/65 after development on it (first run 62, 63)
    (OPEN_SETS[1], 48, 48),  # measured 50/50 after two fixes (first run, held out: 48, 48)
    (OPEN_SETS[2], 30, 30),  # measured 32/32 after three fixes (first run, held out: 29, 29)
])
def test_open_sets_committed_baseline(models, path, whole, verb_role):
    items = json.loads(path.read_text())["items"]
    r = score_open(parse, items)
    assert r["whole"] >= whole and r["verb_role"] >= verb_role, r["wrong"]
    # the rules alone keep no class word they do not know: the open sets are beyond them
    assert score_open(parse_instruction, items)["whole"] <= 5


def test_heldout_accuracy_beats_the_rules(models):
    items = json.loads((DATA / "parser_heldout.json").read_text())["items"]
    ours = sum(_right(parse(it["text"]), it) for it in items)
    rules = sum(_right(parse_instruction(it["text"]), it) for it in items)
    assert len(items) == 60
    assert rules == 28  # measured (27 before the rules read "nudged" / "shoved")
    assert ours >= 58  # measured 60/60; the list is not blind (its confusions were named)


@pytest.mark.skipif(not REAL.exists(), reason="the real-clip split is not on this machine")
def test_real_clip_instructions_all_parse(models):
    labels = json.loads((DATA / "parser_real_labels.json").read_text())["items"]
    items = json.loads(REAL.read_text())["items"]
    assert sum(_right(parse(it["instruction"]), labels[it["id"]]) for it in items) == len(items)


def test_parse_record_carries_the_readings(models):
    rec = parse_record("Fetch the crock I put the lid on")
    assert rec.instruction == "Fetch the crock I put the lid on"
    assert [(a.verb, a.role) for a in rec.alternatives] == [("cover", "target"),
                                                            ("stack", "target")]
    assert rec.temporal_question == parse("Fetch the crock I put the lid on").temporal_question
    assert parse_record("Give me the tumbler I filled").alternatives == ()
