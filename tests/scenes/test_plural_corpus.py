"""The plural corpus (``scenes.corpus.generate_plural``) and the ``answers`` truth field."""

import json

import numpy as np
import pytest

import scenes
from models.truth import TruthError, truth_from_dict
from scenes.corpus import generate_plural, plural_noun
from scenes.script import ScriptError, load_script


@pytest.fixture(scope="module")
def corpus():
    return generate_plural(12, np.random.default_rng(5))


def test_plural_scenes_are_valid_and_their_truth_has_every_member(corpus):
    for s in corpus:
        sc = load_script(s)
        (q,) = sc.queries
        assert len(q.answers) >= 2 and q.answer == q.answers[0]
        world = scenes.simulate(sc)
        t = scenes.truth_dict(world)
        tq = t["queries"][0]
        assert tq["answers"] == list(q.answers)
        assert tq["answer_boxes"] == [[round(v, 2) for v in world.answer_box(a, -1)]
                                      for a in q.answers]
        truth = truth_from_dict(json.loads(json.dumps(t)), s)
        assert truth.queries[0].answers == q.answers
        assert len(truth.queries[0].answer_boxes) == len(q.answers)


def test_the_same_seed_gives_the_same_corpus(corpus):
    again = generate_plural(12, np.random.default_rng(5))
    assert json.dumps(again) == json.dumps(corpus)


def test_a_singular_truth_reads_as_before(corpus):
    s = dict(corpus[0])
    s["queries"] = [{"instruction": "Give me the thing", "answer": s["queries"][0]["answer"]}]
    q = truth_from_dict(scenes.truth_dict(scenes.simulate(load_script(s))), s).queries[0]
    assert q.answers == () and q.answer_boxes == ()


def test_bad_answers_are_rejected_with_their_path(corpus):
    s = json.loads(json.dumps(corpus[0]))
    s["queries"][0]["answers"] = ["nobody"]
    with pytest.raises(ScriptError, match=r"queries\[0\]\.answers\[0\]"):
        load_script(s)
    t = scenes.truth_dict(scenes.simulate(load_script(corpus[0])))
    t["queries"][0]["answer_boxes"] = t["queries"][0]["answer_boxes"][:1]
    with pytest.raises(TruthError, match=r"\$\.queries\[0\]\.answer_boxes"):
        truth_from_dict(t, corpus[0])


def test_plural_nouns():
    assert [plural_noun(c) for c in ("cup", "box", "glass", "cloth", "medicine")] == [
        "cups", "boxes", "glasses", "cloths", "medicines"]
