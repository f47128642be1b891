"""The hand-written stories of tests/data/ (see make_logs.py for each story and its answer)."""

from pathlib import Path

import numpy as np
import pytest

from g2tr_belief import Belief, read_log

DATA = Path(__file__).resolve().parents[1] / "data"


def answer(name: str, instruction: str):
    b = Belief.from_log(read_log(DATA / f"{name}.jsonl"))
    return b, b.posterior(instruction)


def check_box(box, expected, tol=0.5):
    assert box is not None
    np.testing.assert_allclose(box, expected, atol=tol)


def test_visible_target_by_event_time_and_choice():
    _, post = answer("visible_pick", "Give me the cup I moved")
    check_box(post.box, [270, 270, 330, 330])
    assert post.p > 0.9
    assert post.event_seconds == pytest.approx(4.0, abs=0.5)


def test_covered_ball_answered_with_the_moved_cups_box():
    b, post = answer("cover_then_move", "Give me the ball")
    check_box(post.box, [465, 315, 535, 385])
    assert post.p > 0.7
    # the containment graph has the ball -> cup edge carrying that mass
    g = b.containment_graph()
    (ball,) = [j for j in g.nodes if isinstance(j, int) and g.out_degree(j) > 0]
    holder = max(g.successors(ball), key=lambda k: g.edges[ball, k]["p"])
    assert isinstance(holder, int)
    # the answer's mass: the ball's share through the ball -> cup edge plus the cup's own
    expected = post.target_p[ball] * g.edges[ball, holder]["p"] + post.target_p[holder]
    assert post.p == pytest.approx(expected, rel=1e-9)


def test_nested_ball_in_cup_in_box_answered_with_the_box():
    _, post = answer("nested_move", "Give me the ball")
    check_box(post.box, [375, 75, 525, 225])
    assert post.p > 0.6


def test_released_object_answered_with_its_own_box():
    _, post = answer("released", "Give me the ball")
    check_box(post.box, [185, 285, 215, 315])
    assert post.p > 0.9


def test_object_taken_out_of_a_moved_box_is_answered_where_it_came_out():
    b, post = answer("taken_out", "Give me the ball")
    check_box(post.box, [285, 365, 315, 395])
    assert post.p > 0.7
    g = b.containment_graph()
    kinds = {d["kind"] for _, _, d in g.edges(data=True)}
    assert "as" in kinds


def test_wrong_event_time_is_outvoted_with_lower_p():
    _, right = answer("wipe_right_time", "Remove the cloth that I wiped the table with")
    _, wrong = answer("wipe_wrong_time", "Remove the cloth that I wiped the table with")
    check_box(right.box, [105, 300, 195, 360])
    check_box(wrong.box, [105, 300, 195, 360])
    assert wrong.p < right.p


@pytest.mark.parametrize("name,instruction", [
    ("visible_pick", "Give me the cup I moved"), ("cover_then_move", "Give me the ball"),
    ("nested_move", "Give me the ball"), ("wipe_wrong_time", "the cloth I wiped"),
])
def test_posteriors_sum_to_at_most_one_and_hold_no_nan(name, instruction):
    _, post = answer(name, instruction)
    ps = [c.p for c in post.candidates]
    assert all(np.isfinite(ps)) and all(p >= 0 for p in ps)
    assert sum(ps) <= 1 + 1e-9
    assert ps == sorted(ps, reverse=True)
    assert not np.isnan(post.event_logp).any()
    d = post.to_dict()
    assert set(d) >= {"frame", "box", "p", "candidates", "event_seconds"}
    assert d["frame"] == 89 or d["frame"] == 99


def test_explain_names_the_evidence():
    b, _ = answer("visible_pick", "Give me the cup I moved")
    text = b.explain("Give me the cup I moved")
    assert "choice of option 1" in text and "Event: most likely at 4.2 s" in text
