"""The answer's event time: p(t | answer) from the segments and the time answers, its most probable
event, its credible interval, and the account of which evidence won (all worked by hand)."""

import math

import numpy as np
import pytest

from g2tr_belief.event_time import time_loglik
from g2tr_belief.history import TrackView
from g2tr_belief.interaction import Segment
from g2tr_belief.likelihoods import EventTimeCard
from g2tr_belief.posterior import (
    answer_query,
    credible_interval,
    event_fusion,
    event_posterior,
    hidden_stretches,
)
from g2tr_belief.query import Query

FPS, N = 10.0, 100


def seg(track, start, end, kind="move", disp=100.0, path=100.0, reversals=0):
    return Segment(track=track, start=start, end=end, kind=kind, displacement=disp, path=path,
                   reversals=reversals, size=20.0)


def still(tid, x, seen=None):
    f = np.arange(N)
    b = np.tile([x - 10, 90, x + 10, 110], (N, 1)).astype(np.float64)
    return TrackView(id=tid, frames=f, boxes=b,
                     seen=np.ones(N, dtype=bool) if seen is None else seen, class_logp={})


def test_credible_interval_is_the_shortest_holding_the_mass():
    p = np.zeros(10)
    p[[2, 3, 4]] = [0.3, 0.4, 0.2]
    p[8] = 0.1
    with np.errstate(divide="ignore"):
        lp = np.log(p)
    assert credible_interval(lp, 0.9) == (2, 4)  # 0.9 in three frames
    assert credible_interval(lp, 0.95) == (2, 8)  # needs the far frame too
    assert credible_interval(lp, 0.4) == (3, 3)
    assert credible_interval(np.full(5, -np.inf), 0.9) == (0, 4)


def test_segments_hold_their_frames_and_time_answers_only_weigh_them():
    segs = [seg(0, 20, 29), seg(1, 60, 79)]
    # a time answer at 6.5 s, inside the second segment, does not pull the time within it
    tl = time_loglik([(6.5, EventTimeCard(sigma_s=0.5, outlier_p=0.2))], FPS, N)
    ev = event_posterior(segs, np.array([0.3, 0.6]), 0.1, tl, FPS)
    p = np.exp(ev.logp)
    p_time = np.exp(tl - np.logaddexp.reduce(tl))
    assert p[20] == pytest.approx(0.3 / 10 + 0.1 * p_time[20], rel=1e-12)
    assert p[65] == pytest.approx(0.6 / 20 + 0.1 * p_time[65], rel=1e-12)
    assert p.sum() == pytest.approx(1.0, rel=1e-12)
    # the most probable event is the second segment, its time the first frame holding half
    assert ev.event == (segs[1],) and ev.event_p == pytest.approx(0.6)
    assert ev.frame == 69 and ev.seconds == 6.9
    assert [s for s, _ in ev.segments] == [segs[1], segs[0]] and ev.p_none == pytest.approx(0.1)


def test_fragments_of_one_event_are_one_event():
    # a rub seen as two fragments (tracks 0 and 1 over frames 10..40) against one move of 0.4
    segs = [seg(0, 10, 25), seg(1, 22, 40), seg(2, 70, 80)]
    ev = event_posterior(segs, np.array([0.3, 0.3, 0.4]), 0.0, np.zeros(N), FPS)
    assert ev.event == (segs[0], segs[1]) and ev.event_p == pytest.approx(0.6)
    # its time: half of the 0.6 by frame 24 (0.3 x 15/16 + 0.3 x 3/19 = 0.329 > 0.3)
    d = np.zeros(N)
    d[10:26] += 0.3 / 16
    d[22:41] += 0.3 / 19
    assert ev.frame == int(np.searchsorted(np.cumsum(d), 0.3 - 1e-12)) == 24


def test_no_segment_wins_only_with_more_mass_near_the_time_answers():
    tl = np.full(N, math.log(0.5 / N))
    tl[50] = math.log(0.5 + 0.5 / N)  # the answers put half the mass on frame 50
    segs = [seg(0, 10, 19)]
    # none 0.7: 0.7 x (0.5 + 11 x 0.5 / 100) = 0.3885 near frame 50, more than the segment's 0.3
    ev = event_posterior(segs, np.array([0.3]), 0.7, tl, FPS)
    assert ev.event == () and ev.frame == 50 and ev.event_p == pytest.approx(0.3885)
    ev = event_posterior(segs, np.array([0.4]), 0.6, tl, FPS)  # 0.333 < 0.4
    assert ev.event == (segs[0],) and ev.frame == 14


def test_a_move_does_not_happen_while_its_track_was_hidden():
    seen = np.ones(N, dtype=bool)
    seen[40:70] = False  # inside the box from frame 40 to 69
    tv = still(0, 100, seen)
    assert hidden_stretches(tv, 15) == ((40, 69),)
    assert hidden_stretches(tv, 31) == ()  # sightings 39 and 70: 31 frames apart
    s = seg(0, 30, 79)  # the put-in (30..39) and the take-out (70..79) read as one move
    ev = event_posterior([s], np.array([1.0]), 0.0, np.zeros(N), FPS,
                         hidden={0: hidden_stretches(tv, 15)})
    p = np.exp(ev.logp)
    assert p[35] == pytest.approx(1 / 20) and p[50] == 0.0 and p[75] == pytest.approx(1 / 20)


def test_the_answers_event_and_the_account_of_a_disagreement():
    tracks = [still(0, 100), still(1, 300)]
    # track 0 rubbed (a wipe) at frames 10..39; track 1 moved at 70..79, where the localizer
    # says the event was
    segs = [seg(0, 10, 39, disp=2.0, path=300.0, reversals=6), seg(1, 70, 79)]
    card = EventTimeCard(sigma_s=0.7, outlier_p=0.3)
    tl = time_loglik([(7.5, card)], FPS, N)
    q = Query("the cloth I wiped the table with", verb="wipe", object_class="cloth")
    contrib = {"class word 'cloth'": np.log(np.array([0.9, 0.1]))}
    post = answer_query(q, tracks, segs, contrib, tl, {}, frame=N - 1, n_frames=N, fps=FPS)
    assert post.candidates[0].id == "t0"
    ev = post.event
    assert ev is not None and ev.event == (segs[0],)
    assert post.event_interval is not None
    assert 1.0 <= post.event_seconds <= 3.9  # inside the rub, not at the localizer's 7.5 s
    acc = event_fusion(post)
    assert acc is not None and acc.winner == segs[0] and acc.rival == segs[1]
    terms = dict(acc.terms)
    # the time answers favour the rival; the verb (a rub fits a wipe) and identity outweigh them
    assert terms["time answers"] < 0 < terms["verb"] and terms["identity"] > 0
    assert acc.margin == pytest.approx(sum(terms.values())) and acc.margin > 0
    # the margin is the segment posterior's log-odds
    (s0, m0), (s1, m1) = post.segment_p
    assert acc.margin == pytest.approx(math.log(m0 / m1), rel=1e-9)


def test_a_mixture_of_readings_takes_the_likeliest_readings_event():
    from g2tr_belief.posterior import mix_posteriors

    tracks = [still(0, 100), still(1, 300)]
    a = answer_query(Query("the thing I moved", verb="move"), tracks, [seg(0, 10, 19)], {}, None,
                     {}, frame=N - 1, n_frames=N, fps=FPS)
    b = answer_query(Query("the thing I moved", verb="move"), tracks, [seg(0, 60, 69)], {}, None,
                     {}, frame=N - 1, n_frames=N, fps=FPS)
    m = mix_posteriors(a.query, [(0.7, a), (0.3, b)])
    assert m.event is not None and m.event.event == a.event.event
    assert m.event_seconds == a.event_seconds == 1.4
    # 0.7 x 0.99 on frames 10 .. 19 and 0.3 x 0.99 on 60 .. 69 (0.0297 a frame): 90% takes the
    # first reading's frames, the "none" mass between, and seven frames of the second's
    p = np.exp(m.event_logp)
    assert p[10:20].sum() == pytest.approx(0.7 * a.event.segments[0][1] + 0.7 * a.event.p_none
                                           * 0.1 + 0.3 * b.event.p_none * 0.1, rel=1e-9)
    assert m.event_interval == (1.0, 6.6)
    acc = event_fusion(m)
    assert acc is None  # no time answers: nothing to weigh against
