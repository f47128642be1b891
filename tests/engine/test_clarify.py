"""Clarifying questions (g2tr_belief.clarify): the gain in closed form, the answer as evidence."""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np
import pytest

from g2tr_belief import Belief
from g2tr_belief.clarify import ClarifyAnswer, ClarifyParams, clarify_loglik, propose, track_id
from g2tr_belief.observations import read_log

VIDEO = {"kind": "video", "fps": 10, "size": [640, 480], "n_frames": 20}
LEFT, RIGHT = [70.0, 70.0, 130.0, 130.0], [470.0, 70.0, 530.0, 130.0]


def two_cups(tmp_path: Path) -> Path:
    """Two cups standing still, left and right: nothing tells them apart but where they are."""
    lines = [json.dumps(VIDEO)] + [json.dumps(
        {"kind": "detections", "source": "detector", "frame": f, "boxes": [LEFT, RIGHT],
         "scores": [0.9, 0.9], "labels": ["cup", "cup"]}) for f in range(20)]
    p = tmp_path / "two_cups.jsonl"
    p.write_text("\n".join(lines) + "\n")
    return p


def test_split_between_two_cups_asks_left_or_right(tmp_path: Path) -> None:
    bel = Belief.from_log(read_log(two_cups(tmp_path)))
    post = bel.posterior("Give me the cup")
    assert post.p < 0.7
    c = propose(post, bel.track_views())
    assert c is not None and c.kind == "position"
    assert c.question == "Which one: on the left or on the right?"
    assert [o.answer for o in c.options] == ["on the left", "on the right"]
    a, b = (o.p for o in c.options)
    # two groups of equal mass: one bit (the class and order kinds cannot split them)
    assert a == pytest.approx(b)
    assert c.gain_bits == pytest.approx(1.0)
    right = c.options[1]
    after = bel.posterior("Give me the cup", (ClarifyAnswer(right.answer, right.ids),))
    assert after.box == pytest.approx(tuple(RIGHT))
    # the answer is a likelihood ratio (1 - error) / error = 19 between the two
    assert after.p / after.candidates[1].p == pytest.approx(0.95 / 0.05, rel=1e-6)
    assert propose(after, bel.track_views()) is None  # settled: nothing more to ask


def test_no_question_when_the_answer_is_clear(tmp_path: Path) -> None:
    log = read_log(Path(__file__).resolve().parents[1] / "data" / "visible_pick.jsonl")
    bel = Belief.from_log(log)
    post = bel.posterior("Give me the cup I moved")
    assert post.p > 0.9 and propose(post, bel.track_views()) is None
    # a threshold above the MAP p would ask; with too little to learn it still does not
    assert propose(post, bel.track_views(), ClarifyParams(ask_below=1.0,
                                                          min_gain_bits=0.5)) is None


def test_clarify_loglik_by_hand(tmp_path: Path) -> None:
    bel = Belief.from_log(read_log(two_cups(tmp_path)))
    bel.advance()
    tracks = bel.track_views()
    ids = [tv.id for tv in tracks]
    ll = clarify_loglik(tracks, [ClarifyAnswer("on the left", (f"t{ids[0]}",), error=0.1)])
    (name, v), = ll.items()
    assert name == "person said 'on the left' #0"
    assert v[0] == 0.0 and v[1] == pytest.approx(math.log(0.1) - math.log(0.9))
    assert track_id("t12") == 12 and track_id("unseen") == -1
    assert np.all(np.isfinite(v))
