"""posterior: answer_query on hand-made tracks and segments with the posterior worked by hand,
and the terms of log p(s) one by one (defaults: p_no_event = p_unseen = 0.02, pad 1 s)."""

import math

import numpy as np
import pytest

from g2tr_belief.history import TrackView
from g2tr_belief.interaction import Segment
from g2tr_belief.posterior import (
    PosteriorParams,
    answer_query,
    near_term,
    order_term,
    ordinal_term,
    replaced_term,
    segment_log_prior_terms,
    source_term,
    time_term,
    verb_term,
)
from g2tr_belief.query import Query, Relation

FPS, N = 10.0, 100
P = PosteriorParams()


def still(tid, x, cls=None, n=N, size=20.0):
    """A track standing at (x, 100) for frames 0 .. n-1."""
    f = np.arange(n)
    b = np.tile([x - size / 2, 100 - size / 2, x + size / 2, 100 + size / 2], (n, 1))
    return TrackView(id=tid, frames=f, boxes=b.astype(np.float64), seen=np.ones(n, dtype=bool),
                     class_logp={} if cls is None else {cls: 0.0})


def moved(tid, start, end):
    """A segment of track ``tid`` whose shape is "moved" (100 px, size 20)."""
    return Segment(track=tid, start=start, end=end, kind="move", displacement=100.0,
                   path=100.0, size=20.0)


def ask(query, tracks, segs, time_ll=None):
    return answer_query(query, tracks, segs, {}, time_ll, {}, frame=N - 1, n_frames=N, fps=FPS)


def test_one_move_segment():
    tracks = [still(0, 100), still(1, 300)]
    post = ask(Query("the thing I moved", verb="move"), tracks, [moved(0, 40, 49)])
    # weights: the segment 1 x 0.98; "none of the segments" 0.02 spread over the two tracks
    # (0.98 x 0.01 each) and the unseen object (0.02 x 0.02); they sum to 1
    assert post.target_p[0] == pytest.approx(0.98 + 0.0098, rel=1e-12)
    assert post.target_p[1] == pytest.approx(0.0098, rel=1e-12)
    assert [c.id for c in post.candidates] == ["t0", "t1", "unseen"]
    assert post.candidates[2].p == pytest.approx(0.0004, rel=1e-9)
    assert post.box == (90.0, 90.0, 110.0, 110.0) and post.p == pytest.approx(0.9898)
    assert post.segment_p[0][1] == pytest.approx(0.98, rel=1e-12)
    # event frame given the answer t0 (its box holds t0's mass alone): the segment 0.98 on its
    # frames 40 .. 49, "none" 0.0098 on every frame (no time answers), over 0.9898
    ev = post.event
    assert ev is not None and post.event_logp is ev.logp
    p_frame = np.exp(post.event_logp)
    assert p_frame[40:50].sum() == pytest.approx((0.98 + 0.00098) / 0.9898, rel=1e-12)
    assert p_frame[0] == pytest.approx(0.000098 / 0.9898, rel=1e-12)
    assert ev.segments[0][1] == pytest.approx(0.98 / 0.9898, rel=1e-12)
    assert ev.p_none == pytest.approx(0.0098 / 0.9898, rel=1e-12)
    # the time: the median frame of the segment (the first holding half); 90%: the segment's ten frames hold 0.9911
    assert ev.frame == 44 and post.event_seconds == 4.4
    assert ev.interval == (40, 49) and post.event_interval == (4.0, 4.9)
    assert post.to_dict()["event_interval"] == [4.0, 4.9]


def test_time_answers_weigh_two_segments():
    tracks = [still(0, 100), still(1, 300)]
    segs = [moved(0, 20, 29), moved(1, 70, 79)]
    # the answers are 4x likelier on frames before 50
    tl = np.where(np.arange(N) < 50, 0.0, math.log(0.25))
    post = ask(Query("the thing I moved", verb="move"), tracks, segs, tl)
    # p(time | A) = 1 (span 10 .. 39), p(time | B) = 0.25 (span 60 .. 89), p(time | none) =
    # (50 + 12.5) / 100 = 0.625: weights 0.98, 0.245, 0.0125 x 0.49 twice, 0.0125 x 0.02
    z = 0.98 + 0.245 + 2 * 0.0125 * 0.49 + 0.0125 * 0.02
    assert z == pytest.approx(1.2375)
    assert post.target_p[0] == pytest.approx((0.98 + 0.006125) / z, rel=1e-12)
    assert post.target_p[1] == pytest.approx((0.245 + 0.006125) / z, rel=1e-12)
    assert [m for _, m in post.segment_p] == pytest.approx([0.98 / z, 0.245 / z], rel=1e-12)


def test_the_second_interaction_is_picked_by_the_ordinal():
    tracks = [still(0, 100), still(1, 300)]
    segs = [moved(0, 20, 29), moved(1, 70, 79)]
    q = Query("the second thing I moved", verb="move", ordinal=2)
    # both segments are events (verb 1 x identity 1); 50 frames apart: two interactions
    w = ordinal_term(segs, q, {0: 0.0, 1: 0.0}, FPS, P)
    assert w is not None and list(w) == [math.log(0.05), 0.0]
    post = ask(q, tracks, segs)
    z = 0.05 * 0.98 + 0.98 + 0.02
    assert post.target_p[1] == pytest.approx((0.98 + 0.0098) / z, rel=1e-12)
    assert post.target_p[0] == pytest.approx((0.049 + 0.0098) / z, rel=1e-12)
    # two events of one interaction (starting 0.3 s apart): "second" picks nothing
    close = [moved(0, 20, 29), moved(1, 23, 32)]
    assert list(ordinal_term(close, q, {0: 0.0, 1: 0.0}, FPS, P)) == [math.log(0.05)] * 2
    assert ordinal_term(segs, Query("x", verb="move"), {}, FPS, P) is None


def test_no_verb_is_identity_alone():
    tracks = [still(0, 100), still(1, 300)]
    contrib = {"class word 'cup'": np.log(np.array([0.9, 0.1]))}
    post = answer_query(Query("the cup", object_class="cup"), tracks, [], contrib, None, {},
                        frame=N - 1, n_frames=N, fps=FPS)
    # 0.98 / 2 x (0.9, 0.1) and the unseen object 0.02 x 1 (a class word fits it): z = 0.51
    assert post.target_p[0] == pytest.approx(0.441 / 0.51, rel=1e-12)
    assert post.target_p[1] == pytest.approx(0.049 / 0.51, rel=1e-12)
    assert post.event_seconds is None


def test_verb_and_time_terms():
    segs = [moved(0, 20, 29), Segment(track=1, start=50, end=55, kind="vanish", size=20.0)]
    assert list(verb_term(segs, "move")) == [0.0, math.log(0.15)]
    assert list(verb_term(segs, "put_in")) == [math.log(0.15), math.log(0.15)]
    tl = np.log(np.where(np.arange(N) < 40, 1.0, 0.5))
    # spans 10 .. 39 (all 1) and 40 .. 65 (all 0.5)
    assert time_term(segs, tl, FPS, P) == pytest.approx([0.0, math.log(0.5)], abs=1e-12)


def test_relation_terms():
    tracks = {0: still(0, 100, "ball"), 1: still(1, 150, "cup"), 2: still(2, 400)}
    segs = [moved(0, 20, 29), moved(2, 20, 29)]
    # near 'cup': from track 0 the cup is 30 px away, scale max(sqrt(400), 10) = 20 px:
    # exp(-1.5); from track 2 the cup is 230 px away (exp(-11.5) < the 0.03 floor)
    assert near_term(segs, "cup", tracks, P) == pytest.approx([-1.5, math.log(0.03)])
    # source 'cup': the acted-on track's fit (ball: class floor 0.02 -> relation floor 0.03;
    # no class evidence: 0.3)
    assert source_term(segs, "cup", tracks, P) == pytest.approx([math.log(0.03), math.log(0.3)])
    rep = [Segment(track=0, start=20, end=29, kind="appear", partners={1: 0.5, 2: 0.5},
                   partner_kind="replaced")]
    # half the partner mass on the cup (fit 1), half on track 2 (no class evidence, 0.3)
    assert replaced_term(rep, "cup", tracks, P) == pytest.approx([math.log(0.5 + 0.15)])
    sub = [(moved(1, 10, 30), 0.7), (moved(1, 60, 80), 0.3)]
    # after: sub-events ending by the start + 1 s (39): 0.7; before: starting from end - 1 s (19)
    assert order_term(segs[:1], "after", sub, FPS) == pytest.approx([math.log(0.7)])
    assert order_term(segs[:1], "before", sub, FPS) == pytest.approx([math.log(0.3)])
    assert order_term(segs[:1], "after", [(moved(1, 60, 80), 1.0)], FPS) == \
        pytest.approx([math.log(0.03)])


def test_log_prior_is_the_sum_of_its_named_terms():
    tracks = {0: still(0, 100, "ball"), 1: still(1, 150, "cup")}
    segs = [moved(0, 20, 29), moved(1, 60, 69)]
    q = Query("the first ball I moved near the cup", verb="move", ordinal=1,
              relations=(Relation("near", "cup"),))
    tl = np.zeros(N)
    terms = segment_log_prior_terms(segs, q, tracks, {0: 0.0, 1: 0.0}, tl, FPS, P)
    assert [name for name, _ in terms] == ["verb", "ordinal", "time answers", "near 'cup'"]
    total = sum(v for _, v in terms)
    assert total[1] == pytest.approx(math.log(0.05) + math.log(0.03))
    # the ball ends 30 px from the cup: exp(-1.5); near for the cup itself: the ball has the
    # class floor 0.02 x exp(-1.5) < 0.03
    assert total[0] == pytest.approx(-1.5)


def test_the_last_thing_i_touched_is_the_last_interaction_of_any_shape():
    from g2tr_belief.query import parse_instruction

    for text, ordinal in (("Give me the last thing I touched", -1),
                          ("Bring me the object I handled last", -1),
                          ("Hand me the first thing I used", 1)):
        q = parse_instruction(text)
        assert (q.verb, q.role, q.object_class, q.ordinal) == ("handle", "object", None, ordinal)
    # a wipe (rubbed back and forth) then a carry: "handle" takes either shape at full weight
    rubbed = Segment(track=0, start=20, end=29, kind="move", displacement=5.0, path=200.0,
                     reversals=4, size=20.0)
    segs = [rubbed, moved(1, 70, 79)]
    assert list(verb_term(segs, "handle")) == [0.0, 0.0]
    assert list(verb_term(segs, "move")) == [math.log(0.05), 0.0]  # a move is no rub
    tracks = [still(0, 100), still(1, 300)]
    q = parse_instruction("Give me the last thing I touched")
    assert list(ordinal_term(segs, q, {0: 0.0, 1: 0.0}, FPS, P)) == [math.log(0.05), 0.0]
    first = ask(parse_instruction("Hand me the first thing I used"), tracks, segs)
    last = ask(q, tracks, segs)
    # the picked interaction 1 x 0.98, the other 0.05 x 0.98, "none" 0.02 (0.49 of it per
    # track, 0.02 of it for the unseen object)
    z = 0.98 + 0.05 * 0.98 + 0.02
    assert last.target_p[1] == pytest.approx((0.98 + 0.0098) / z, rel=1e-12)
    assert first.target_p[0] == pytest.approx((0.98 + 0.0098) / z, rel=1e-12)


def test_a_choice_counts_for_the_event_it_was_shown():
    # A moved at frames 20-29, B at 70-79; the chooser, shown frames 65-85 (B's move, not A's),
    # picked A's box (accuracy 0.9 over two options). If B's move is the event, the chooser
    # meant B and erred (0.1); if A's move is, it was shown B's move, meant B all the same and
    # erred (0.1): the answer tells A from B by the "neither" row only, where the event lies
    # in the 21 frames shown with probability 0.21 (and the chooser answered about it) and
    # elsewhere with 0.79 (and it answered about B's move)
    tracks = [still(0, 100), still(1, 300)]
    segs = [moved(0, 20, 29), moved(1, 70, 79)]
    q = Query("the thing I moved", verb="move")
    term = np.log([0.9, 0.1])
    contrib = {"choice": term}
    base = answer_query(q, tracks, segs, contrib, None, {}, frame=N - 1, n_frames=N, fps=FPS)
    # read as evidence on the track alone: 9 to 1 for A
    assert base.target_p[0] / base.target_p[1] == pytest.approx(9.0, rel=1e-9)
    post = answer_query(q, tracks, segs, contrib, None, {}, frame=N - 1, n_frames=N, fps=FPS,
                        shown={"choice": (65, 85, math.log(0.5))})
    none_a, none_b = 0.21 * 0.9 + 0.79 * 0.1, 0.21 * 0.1 + 0.79 * 0.1
    want = (0.98 * 0.1 + 0.02 * 0.49 * none_a) / (0.98 * 0.1 + 0.02 * 0.49 * none_b)
    assert post.target_p[0] / post.target_p[1] == pytest.approx(want, rel=1e-9)
    # shown frames 40-60, where nothing moved: the chooser picked at random (1/2) whichever
    # move was the event
    blank = answer_query(q, tracks, segs, contrib, None, {}, frame=N - 1, n_frames=N, fps=FPS,
                         shown={"choice": (40, 60, math.log(0.5))})
    none_a, none_b = 0.21 * 0.9 + 0.79 * 0.5, 0.21 * 0.1 + 0.79 * 0.5
    want = (0.98 * 0.5 + 0.02 * 0.49 * none_a) / (0.98 * 0.5 + 0.02 * 0.49 * none_b)
    assert blank.target_p[0] / blank.target_p[1] == pytest.approx(want, rel=1e-9)
    # A moved at 20-39, B at 35-54, the chooser shown 30-40: A's move fills 10 of those
    # frames, B's 6. With A the event, A was the one shown; with B the event, B was shown 6
    # times in 10 and A's move otherwise, when the chooser meant A (and picked it, 0.9):
    # 0.6 x 0.1 + 0.4 x 0.9 = 0.42. Neither: the event in the 11 frames shown (0.11) or the
    # pick about the segments shown, (10 x 0.9 + 6 x 0.1) / 16 = 0.6
    close = [moved(0, 20, 39), moved(1, 35, 54)]
    mixed = answer_query(q, tracks, close, contrib, None, {}, frame=N - 1, n_frames=N,
                         fps=FPS, shown={"choice": (30, 40, math.log(0.5))})
    none_a, none_b = 0.11 * 0.9 + 0.89 * 0.6, 0.11 * 0.1 + 0.89 * 0.6
    want = (0.98 * 0.9 + 0.02 * 0.49 * none_a) / (0.98 * 0.42 + 0.02 * 0.49 * none_b)
    assert mixed.target_p[0] / mixed.target_p[1] == pytest.approx(want, rel=1e-9)
    # shown both moves (frames 0-99): the choice is about whichever was the event, as before
    full = answer_query(q, tracks, segs, contrib, None, {}, frame=N - 1, n_frames=N, fps=FPS,
                        shown={"choice": (0, 99, math.log(0.5))})
    assert full.target_p[0] / full.target_p[1] == pytest.approx(9.0, rel=1e-9)
    # a query with no verb has no event: the choice is evidence on the track as it was
    still_q = answer_query(Query("the thing"), tracks, segs, contrib, None, {}, frame=N - 1,
                           n_frames=N, fps=FPS, shown={"choice": (65, 85, math.log(0.5))})
    assert still_q.target_p[0] / still_q.target_p[1] == pytest.approx(9.0, rel=1e-9)


@pytest.mark.parametrize("text", ["Show me the yellow banana I nudged before stacking the apple",
                                  "Give me the cup I shoved aside", "the box I was pushing",
                                  "Hand me the book I slide across"])
def test_the_rules_parser_reads_pushing_words(text):
    from g2tr_belief.query import parse_instruction

    assert parse_instruction(text).verb == "push"


def test_a_chooser_tied_to_the_last_interaction_reads_a_query_with_no_verb_by_it():
    # "the thing" (no verb); A moved at 20-29, B never. The chooser picked A's box (0.9 over two
    # options), and for an instruction with no verb it answers about the wanted object's last
    # interaction (tied 1). Shown 65-85, where nothing moved: had A been meant, the chooser was
    # not shown A's move and picked at random (1/2); B has no interaction, its own term (0.1)
    tracks = [still(0, 100), still(1, 300)]
    q = Query("the thing")
    contrib = {"choice": np.log([0.9, 0.1])}

    def odds(segs, shown, tie):
        post = answer_query(q, tracks, segs, contrib, None, {}, frame=N - 1, n_frames=N,
                            fps=FPS, shown={"choice": (*shown, math.log(0.5))},
                            tied={"choice": tie})
        return post.target_p[0] / post.target_p[1]

    a_moved = [moved(0, 20, 29)]
    assert odds(a_moved, (65, 85), 1.0) == pytest.approx(0.5 / 0.1, rel=1e-9)
    # tied half the time: 0.5 x 0.9 + 0.5 x 0.5 against 0.1
    assert odds(a_moved, (65, 85), 0.5) == pytest.approx(0.7 / 0.1, rel=1e-9)
    # shown A's move: the answer is about A as it was
    assert odds(a_moved, (15, 35), 1.0) == pytest.approx(9.0, rel=1e-9)
    # B moved at 70-79, shown: had A been meant, the chooser was shown B's move and meant B
    # (its pick of A an error, 0.1), as when B was meant: the answer tells them apart no more
    both = [moved(0, 20, 29), moved(1, 70, 79)]
    assert odds(both, (65, 85), 1.0) == pytest.approx(1.0, rel=1e-9)
    # an untied chooser (the default) reads the answer on the track alone
    plain = answer_query(q, tracks, both, contrib, None, {}, frame=N - 1, n_frames=N, fps=FPS,
                         shown={"choice": (65, 85, math.log(0.5))})
    assert plain.target_p[0] / plain.target_p[1] == pytest.approx(9.0, rel=1e-9)
