"""mix_posteriors: the answer to an instruction with several readings, worked by hand."""

import math

import numpy as np
import pytest

from g2tr_belief.history import TrackView
from g2tr_belief.interaction import Segment
from g2tr_belief.posterior import Candidate, Posterior, answer_query, mix_posteriors
from g2tr_belief.query import Query, Reading

FPS, N = 10.0, 100


def still(tid, x, cls):
    f = np.arange(N)
    b = np.tile([x - 10, 90, x + 10, 110], (N, 1)).astype(np.float64)
    return TrackView(id=tid, frames=f, boxes=b, seen=np.ones(N, dtype=bool),
                     class_logp={cls: 0.0})


def post(q, cands, target, event_frame):
    ev = np.full(N, -np.inf)
    ev[event_frame] = 0.0
    seg = Segment(track=1, start=10, end=20, kind="move")
    return Posterior(query=q, frame=N - 1, fps=FPS, candidates=tuple(cands), target_p=target,
                     event_logp=ev, segment_p=((seg, 1.0),), contributions={}, track_ids=(1, 2))


BOX1, BOX2 = (0.0, 0.0, 10.0, 10.0), (50.0, 0.0, 60.0, 10.0)


def test_an_answer_right_under_both_readings_keeps_its_p():
    a = post(Query("x", verb="pour"), [Candidate("t1", 0.9, BOX1, "t1"),
                                       Candidate("t2", 0.1, BOX2, "t2")], {1: 0.9, 2: 0.1}, 15)
    b = post(Query("x", verb="put_in"), [Candidate("t1", 0.8, BOX1, "t1"),
                                         Candidate("t2", 0.2, BOX2, "t2")], {1: 0.8, 2: 0.2}, 40)
    m = mix_posteriors(Query("x", verb="pour"), [(0.7, a), (0.3, b)])
    assert [c.id for c in m.candidates] == ["t1", "t2"]
    assert m.p == pytest.approx(0.7 * 0.9 + 0.3 * 0.8)
    assert m.target_p == pytest.approx({1: 0.87, 2: 0.13})
    # the event frame is the readings' mixture: 0.7 on frame 15, 0.3 on frame 40
    assert math.exp(m.event_logp[15]) == pytest.approx(0.7)
    assert math.exp(m.event_logp[40]) == pytest.approx(0.3)
    assert m.event_seconds == pytest.approx(1.5)
    assert m.segment_p[0][1] == pytest.approx(1.0)
    assert [w for w, _ in m.readings] == [0.7, 0.3]


def test_readings_that_disagree_lower_p():
    a = post(Query("x", verb="cover", role="target"),
             [Candidate("t1", 0.95, BOX1, "t1"), Candidate("t2", 0.05, BOX2, "t2")],
             {1: 0.95, 2: 0.05}, 15)
    b = post(Query("x", verb="stack", role="target"),
             [Candidate("t2", 0.9, BOX2, "t2"), Candidate("t1", 0.1, BOX1, "t1")],
             {1: 0.1, 2: 0.9}, 15)
    m = mix_posteriors(a.query, [(0.6, a), (0.4, b)])
    assert m.candidates[0].id == "t1"
    assert m.p == pytest.approx(0.6 * 0.95 + 0.4 * 0.1)  # 0.61, not 0.95
    assert sum(c.p for c in m.candidates) == pytest.approx(1.0)


def test_boxless_answers_merge_only_when_the_same_object():
    a = post(Query("x"), [Candidate("t1", 0.5, None, None), Candidate("unseen", 0.5, None, None)],
             {1: 0.5}, 15)
    m = mix_posteriors(Query("x"), [(0.5, a), (0.5, a)])
    assert sorted((c.id, round(c.p, 9)) for c in m.candidates) == [("t1", 0.5), ("unseen", 0.5)]


def test_weights_must_sum_to_one():
    a = post(Query("x"), [Candidate("t1", 1.0, BOX1, "t1")], {1: 1.0}, 15)
    with pytest.raises(ValueError, match="sum to"):
        mix_posteriors(Query("x"), [(0.5, a)])


def test_on_answer_query_the_mixture_of_one_reading_is_that_reading():
    tracks = [still(1, 100, "cup"), still(2, 300, "bowl")]
    q = Query("the cup", object_class="cup")
    p = answer_query(q, tracks, [], {}, None, {}, frame=N - 1, n_frames=N, fps=FPS)
    m = mix_posteriors(q, [(1.0, p)])
    assert [(c.id, c.p, c.box) for c in m.candidates] == [(c.id, c.p, c.box)
                                                            for c in p.candidates]


def test_query_readings_are_checked():
    r = Reading(Query("x", verb="pour"), 0.6)
    with pytest.raises(ValueError, match="sum to 1"):
        Query("x", verb="pour", alternatives=(r,))
    with pytest.raises(ValueError, match="role"):
        Query("x", role="receiver")
    with pytest.raises(ValueError, match="no alternatives"):
        Reading(Query("x", alternatives=(Reading(Query("x"), 1.0),)), 1.0)
