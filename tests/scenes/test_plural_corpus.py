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


def test_a_pour_spot_on_a_third_object_is_refused():
    from scenes.corpus import _Gen, _pour_clear

    g = _Gen(np.random.default_rng(0))
    g.objects = [{"id": "bottle_a", "class": "bottle", "size": [30, 60]},
                 {"id": "cup_a", "class": "cup", "size": [60, 60]},
                 {"id": "cube_a", "class": "cube", "size": [20, 20]}]
    g.pos = {"bottle_a": (100.0, 100.0), "cup_a": (300.0, 100.0), "cube_a": (230.0, 100.0)}
    pour = {"verb": "pour", "object": "bottle_a", "target": "cup_a"}
    # the bottle stands left of the cup (the side facing its start): centre 300 - (30 + 60) / 2
    # - (10.5 + 6) = 238.5, its box tilted either way (ext 0.35 * 30 = 10.5 px) x 213..264,
    # y 59.5..140.5: over the cube at x 220..240
    assert not _pour_clear(g, pour)
    g.pos["cube_a"] = (150.0, 300.0)
    assert _pour_clear(g, pour)
    assert _pour_clear(g, {"verb": "move", "object": "cube_a", "to": [230, 100]})


def test_plural_pours_stand_clear_of_other_objects():
    # in the simulated world, at the middle of every pour the source's box overlaps no object
    # but its receiver (a source poured from on top of a third object looks like a pour into it)
    # (corpus seed 0: before the check, its scene 8 poured cup_c from on top of can_a)
    for s in generate_plural(20, np.random.default_rng(0)):
        w = scenes.simulate(load_script(s))
        for a in s["actions"]:
            if a["verb"] != "pour":
                continue
            f = int(round((a["start"] + 0.5 * (a["end"] - a["start"])) * s["fps"]))
            o, t = w.ids.index(a["object"]), w.ids.index(a["target"])
            b = w.boxes[f, o]
            for k in range(len(w.ids)):
                if k in (o, t) or w.hidden[f, k]:
                    continue
                ob = w.boxes[f, k]
                assert not (b[0] < ob[2] and ob[0] < b[2] and b[1] < ob[3] and ob[1] < b[3]), \
                    (s["name"], a, w.ids[k])


def test_a_move_to_a_spot_overlapping_the_old_one_is_refused():
    from scenes.corpus import _Gen, _moved_clear

    g = _Gen(np.random.default_rng(0))
    g.objects = [{"id": "cup_a", "class": "cup", "size": [60, 60]}]
    g.pos = {"cup_a": (100.0, 100.0)}
    # the cup's box is 70..130: a spot 30 px on overlaps it, one 61 px on does not
    assert not _moved_clear(g, {"verb": "move", "object": "cup_a", "to": [130, 100]})
    assert _moved_clear(g, {"verb": "drop", "object": "cup_a", "to": [161, 100]})
    assert _moved_clear(g, {"verb": "pour", "object": "cup_a", "target": "cup_b"})


def test_plural_moves_end_clear_of_where_the_object_stood():
    # in the simulated world every move, push, pick_place and drop ends with the object's box
    # clear of its box before (before the check: this corpus's scene 8 moved cloth_b onto part
    # of its old place; in the 150 scenes of seed 3, scene 149 moved medicine_b by 11 px, a
    # quarter of its size, and scene 90 dropped cloth_c 14 px from where it lay)
    for s in generate_plural(30, np.random.default_rng(3)):
        w = scenes.simulate(load_script(s))
        for a in s["actions"]:
            if a["verb"] not in ("move", "push", "pick_place", "drop"):
                continue
            o = w.ids.index(a["object"])
            f0 = max(int(round(a["start"] * s["fps"])) - 1, 0)
            f1 = min(int(round(a["end"] * s["fps"])) + 1, len(w.boxes) - 1)
            b0, b1 = w.boxes[f0, o], w.boxes[f1, o]
            assert not (b0[0] < b1[2] and b1[0] < b0[2] and b0[1] < b1[3] and b1[1] < b0[3]), \
                (s["name"], a)
