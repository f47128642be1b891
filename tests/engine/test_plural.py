"""Plural requests: the parser's count, the membership model and the answer set, with numbers
recomputed by hand from the module's formulas (g2tr_belief/plural.py)."""

import itertools
import math
from dataclasses import replace

import numpy as np
import pytest

from g2tr_belief import Belief
from g2tr_belief.interaction import verb_likelihood
from g2tr_belief.likelihoods import EventTimeCard
from g2tr_belief.observations import Detections, EventTime, ObservationLog, VideoInfo
from g2tr_belief.history import TrackView
from g2tr_belief.plural import (
    PluralParams,
    _exactly_k,
    _merge_fragments,
    answer_set,
    calibrated,
    time_lr,
)
from g2tr_belief.posterior import PosteriorParams
from g2tr_belief.query import ALL, Query, parse_count, parse_instruction

# ------------------------------------------------------------------------------------------
# The parser
# ------------------------------------------------------------------------------------------
PARSES = [
    # text, count, verb, role, class, partner
    ("Give me all the cups I poured into", ALL, "pour", "target", "cup", None),
    ("Hand me the two cloths I dropped", 2, "drop", "object", "cloth", None),
    ("Bring me everything I put in the box", ALL, "put_in", "object", None, "box"),
    ("Could you fetch both green cups I moved?", 2, "move", "object", "cup", None),
    ("Where are the boxes I put the balls in?", ALL, "put_in", "target", "box", "balls"),
    ("Grab all of the cubes I stacked on the notebook", ALL, "stack", "object", "cube",
     "notebook"),
    ("Pick up the three cubes", 3, None, "object", "cube", None),
    ("Give me each sponge I wiped the table with, please", ALL, "wipe", "object", "sponge", None),
    ("Give me every ball I covered with a cup", ALL, "cover", "target", "ball", "cup"),
    ("the glasses I filled", ALL, "pour", "target", "cup", None),
    ("Get me the jars I switched around", ALL, "swap", "object", None, None),
    ("Grab everything I stacked something on, please", ALL, "stack", "target", None, None),
    ("Give me the two cups I covered something with", 2, "cover", "object", "cup", None),
]


@pytest.mark.parametrize("text,count,verb,role,cls,partner", PARSES)
def test_rule_parser_reads_plural_requests(text, count, verb, role, cls, partner):
    q = parse_instruction(text)
    assert (q.count, q.verb, q.role, q.object_class) == (count, verb, role, cls)
    refs = [r.ref for r in q.relations if r.kind == "partner"]
    assert refs == ([] if partner is None else [partner])
    assert q.to_dict()["count"] == count


@pytest.mark.parametrize("text", [
    "Give me the cup I moved", "Hand me the ball in the box", "Give me the glass",
    "Give me the cup with the balls in it", "Where is the cactus", "Remove the cloth that I "
    "wiped the table with", "Give me the second cup I moved", "Could you fetch the red ball?"])
def test_singular_requests_have_no_count_and_no_count_key(text):
    q = parse_instruction(text)
    assert q.count is None and not q.plural
    assert "count" not in q.to_dict()
    assert q.temporal_question == "" or q.temporal_question.startswith("when is the ")


def test_count_is_validated_and_changes_the_temporal_question():
    with pytest.raises(ValueError, match="Query.count"):
        Query("x", count=1)
    with pytest.raises(ValueError, match="Query.count"):
        Query("x", count="some")
    q = Query("x", verb="pour", count=2)
    assert q.temporal_question == ("when does each pour happen? give the exact timestamp of "
                                   "every one")
    assert parse_count("the ball with the cubes") is None
    assert parse_count("Give me both") == 2


# ------------------------------------------------------------------------------------------
# The model's pieces
# ------------------------------------------------------------------------------------------
def brute_set_p(m: dict[int, float], inside: set[int], pp: PluralParams | None = None) -> float:
    """p(the members are exactly ``inside``) for "all", every subset enumerated: weight
    ``single_weight`` for one member, 0 for none, 1 for more."""
    w1 = (pp or PluralParams()).single_weight
    ks = sorted(m)

    def score(sub: set[int]) -> float:
        w = 0.0 if not sub else w1 if len(sub) == 1 else 1.0
        return w * math.prod(m[k] if k in sub else 1 - m[k] for k in ks)

    z = sum(score({k for k, bit in zip(ks, bits, strict=True) if bit})
            for bits in itertools.product((0, 1), repeat=len(ks)))
    return score(inside) / z


def test_exactly_k_equals_enumeration():
    ps = [0.9, 0.2, 0.65, 0.5]
    for k in range(5):
        brute = sum(math.prod(p if i in s else 1 - p for i, p in enumerate(ps))
                    for s in itertools.combinations(range(4), k))
        assert _exactly_k(ps, k) == pytest.approx(brute, abs=1e-15)


def test_time_lr_is_recall_times_density_ratio_plus_the_miss():
    from g2tr_belief.interaction import Segment

    seg = Segment(track=0, start=40, end=40, kind="move")
    card = EventTimeCard(sigma_s=1.0, outlier_p=0.25)
    # pad 0: one frame; answer at 4 s = frame 40, fps 10, sd 10 frames, 100 frames
    g = 100 / (10 * math.sqrt(2 * math.pi))
    assert time_lr(seg, [(4.0, card)], 10, 100, 0.0) == pytest.approx(0.75 * g + 0.25, rel=1e-12)
    far = 0.75 * 100 * math.exp(-0.5 * 5.0 ** 2) / (10 * math.sqrt(2 * math.pi)) + 0.25
    assert time_lr(seg, [(9.0, card), (4.0 + 5.0, card)], 10, 100, 0.0) == pytest.approx(
        far, rel=1e-12)
    assert time_lr(seg, [], 10, 100, 0.0) == 1.0


# ------------------------------------------------------------------------------------------
# A hand-built log: three cups, the left and the right ones moved down
# ------------------------------------------------------------------------------------------
N, FPS = 100, 10
QUESTION = "when does each move happen? give the exact timestamp of every one"


def _box(cx, cy, s=60.0):
    return [cx - s / 2, cy - s / 2, cx + s / 2, cy + s / 2]


def _ease(a, b, f, f0, f1):
    if f <= f0:
        return a
    if f >= f1:
        return b
    u = (f - f0) / (f1 - f0)
    return a + (b - a) * u * u * (3 - 2 * u)


def three_cups_log(times=(3.0, 7.0)):
    recs = []
    for f in range(N):
        left = _box(100, _ease(100, 300, f, 20, 40))
        right = _box(500, _ease(100, 300, f, 60, 80))
        boxes = np.array([left, _box(300, 100), right])
        recs.append(Detections(source="detector", frame=f, boxes=boxes, scores=np.full(3, 0.9),
                               labels=("cup", "cup", "cup")))
    recs += [EventTime(source="localizer", question=QUESTION, seconds=t) for t in times]
    return ObservationLog(video=VideoInfo(source="video", fps=FPS, size=(640, 480), n_frames=N),
                          records=tuple(recs))


def expected_membership(b, q):
    """m_j from the module docstring's formulas, over the belief's own segments."""
    pp, post = PluralParams(), PosteriorParams()
    answers = b._evidence.time_answers(QUESTION, b.cards)
    tracks = b.track_views()
    chances = {tv.id: 0.0 for tv in tracks}
    for s in b.segments(tracks):
        odds = pp.event_prior / (1 - pp.event_prior) * verb_likelihood(s, "move") / \
            pp.other_shape * time_lr(s, answers, FPS, N, post.pad_s)
        chances[s.track] = max(chances[s.track], odds / (1 + odds))  # one event a track here
    return {k: 1.0 * v for k, v in chances.items()}  # fit: every detection says "cup"


def test_answer_set_of_a_hand_built_log():
    b = Belief.from_log(three_cups_log())
    post = b.posterior("Give me all the cups I moved")
    s = post.answer_set
    assert s is not None and s.count == ALL
    boxes = [[round(x, 3) for x in m.box] for m in s.members]  # the filter, to 1e-5 px
    assert sorted(boxes) == [[70.0, 270.0, 130.0, 330.0], [470.0, 270.0, 530.0, 330.0]]
    m = expected_membership(b, post.query)
    assert s.membership == pytest.approx(m, rel=1e-12)
    # p(set) = w(|S|) prod_S m_j prod_rest (1 - m_j) over that sum for every set (enumerated)
    inside = {int(x.id[1:]) for x in s.members}
    assert s.p_raw == pytest.approx(brute_set_p(m, inside), rel=1e-12)
    d = post.to_dict()
    assert d["answers"] == [x.to_dict() for x in s.members]
    assert d["box"] == list(s.members[0].box) and d["p"] == s.members[0].p
    assert d["answers_p"] == s.p


def test_count_two_takes_the_two_most_probable_and_conditions_on_two():
    b = Belief.from_log(three_cups_log())
    s = b.posterior("Hand me the two cups I moved").answer_set
    assert s is not None and s.count == 2 and len(s.members) == 2
    m = s.membership
    ranked = sorted(m, key=lambda k: -m[k])
    assert {int(x.id[1:]) for x in s.members} == set(ranked[:2])
    joint = m[ranked[0]] * m[ranked[1]] * (1 - m[ranked[2]])
    assert s.p_raw == pytest.approx(joint / _exactly_k(list(m.values()), 2), rel=1e-12)


def test_a_missed_time_answer_costs_one_minus_recall_not_more():
    # only the left cup's move is answered: the right cup's odds keep the factor 1 - recall
    b = Belief.from_log(three_cups_log(times=(3.0,)))
    post = b.posterior("Give me all the cups I moved")
    m = post.answer_set.membership
    assert m == pytest.approx(expected_membership(b, post.query), rel=1e-12)
    right = max((k for k in m if k != min(m, key=lambda k: m[k])), key=lambda k: -m[k])
    assert 0.3 < m[right] < 0.5  # on shape and prior alone: below 1/2
    # ... yet "all the cups" presumes two or more (one weighs single_weight): the two likeliest
    top = sorted(m, key=lambda k: -m[k])[:2]
    assert [x.id for x in post.answer_set.members] == [f"t{k}" for k in top]
    assert post.answer_set.p_raw == pytest.approx(brute_set_p(m, set(top)), rel=1e-12)
    # a higher weight of one member (above m / (1 - m) of the second's odds) answers one
    one = PluralParams(single_weight=0.99)
    s1 = answer_set(ALL, m, b.track_views(), {}, 0, params=one)
    assert [x.id for x in s1.members] == [f"t{top[0]}"]
    assert s1.p_raw == pytest.approx(brute_set_p(m, {top[0]}, one), rel=1e-12)


def test_plural_by_class_alone_is_every_track_of_the_class():
    b = Belief.from_log(three_cups_log())
    s = b.posterior("Give me all the cups").answer_set
    assert [x.p for x in s.members] == [1.0, 1.0, 1.0] and s.p_raw == 1.0
    # no track was ever called a ball: the one the request presumes has membership 0
    assert b.posterior("Give me all the balls").answer_set.members[0].p == 0.0


def _view(k: int, frames: list[int]) -> TrackView:
    fr = np.array(frames, dtype=np.int64)
    return TrackView(id=k, frames=fr, boxes=np.tile([10.0, 10.0, 30.0, 30.0], (len(fr), 1)),
                     seen=np.ones(len(fr), dtype=bool))


def test_two_held_tracks_seen_in_interleaved_spans_are_two_members():
    # two balls carried in turn into one box answer with the box's box and are never seen at
    # the same frame; their spans interleave (0-50 and 18-24): two objects, not fragments
    m = {0: 0.8, 1: 0.7}
    box = (100.0, 100.0, 200.0, 200.0)
    by_id = {0: _view(0, list(range(0, 51, 6))), 1: _view(1, [18, 21, 24])}
    pp = PluralParams()
    two = _merge_fragments(m, {0: box, 1: box}, by_id, pp, 0.9, frozenset({0, 1}))
    assert {k: g for k, (_, g) in two.items()} == {0: [0], 1: [1]}
    # seen one after the other (0-20, then 24-50): one object's fragments, one member
    by_id = {0: _view(0, list(range(0, 21, 4))), 1: _view(1, list(range(24, 51, 4)))}
    one = _merge_fragments(m, {0: box, 1: box}, by_id, pp, 0.9, frozenset({0, 1}))
    assert list(one) == [0] and one[0][1] == [0, 1]
    assert one[0][0] == pytest.approx(1 - 0.2 * 0.3)
    # not held (each its own box): interleaved spans of one object seen in turn still merge
    by_id = {0: _view(0, list(range(0, 51, 6))), 1: _view(1, [19, 20, 23])}
    assert list(_merge_fragments(m, {0: box, 1: box}, by_id, pp, 0.9)) == [0]


def test_a_track_and_its_carrier_are_one_answer_two_balls_in_a_box_stay_two():
    # a medicine (2) in the cup (0), both seen at the same frames before it went in: answered
    # with the cup's box, handed over with the cup: one member, m = 1 - 0.05 * 0.45
    box = (100.0, 100.0, 200.0, 200.0)
    by_id = {0: _view(0, list(range(0, 51, 2))), 2: _view(2, list(range(0, 31, 2)))}
    pp = PluralParams()
    m = {0: 0.95, 2: 0.55}
    one = _merge_fragments(m, {0: box, 2: box}, by_id, pp, 0.9, frozenset({2}), {0: 0, 2: 0})
    assert list(one) == [0] and one[0][1] == [0, 2]
    assert one[0][0] == pytest.approx(1 - 0.05 * 0.45, rel=1e-12)
    # without the carry (each answered alone, the same box) they were seen together: two
    assert list(_merge_fragments(m, {0: box, 2: box}, by_id, pp, 0.9, frozenset({2}))) == [0, 2]
    # two balls (1, 2) in one box (3), seen together before: the box joins the likelier ball,
    # the other ball stays a member of its own
    by_id = {1: _view(1, list(range(0, 31, 2))), 2: _view(2, list(range(0, 41, 2))),
             3: _view(3, list(range(0, 51, 2)))}
    m = {1: 0.9, 2: 0.8, 3: 0.1}
    carriers = {1: 3, 2: 3, 3: 3}
    out = _merge_fragments(m, {1: box, 2: box, 3: box}, by_id, pp, 0.9, frozenset({1, 2}),
                           carriers)
    assert {k: g for k, (_, g) in out.items()} == {1: [1, 3], 2: [2]}
    assert out[1][0] == pytest.approx(1 - 0.1 * 0.9, rel=1e-12) and out[2][0] == 0.8


def test_a_definite_partner_is_one_object_every_member_shares():
    from g2tr_belief.plural import definite_partner, partner_hypotheses

    q = parse_instruction("Grab all the things I put in the brown box")
    assert definite_partner(q, "brown box")
    assert not definite_partner(parse_instruction("Give me every ball I covered with a cup"),
                                "cup")  # a cup of its own for each ball
    assert not definite_partner(parse_instruction("Where are the boxes I put the balls in?"),
                                "balls")
    # two boxes (4, 5), no colour named by any detector: each fits "brown box" 1 * 0.3
    # (words_unknown); a ball fits 0.02 * 0.3, under partner_floor 0.05 of the best: no partner
    def v(k, cls, x):
        fr = np.arange(11)
        return TrackView(id=k, frames=fr, boxes=np.tile([x, 10.0, x + 20.0, 30.0], (11, 1)),
                         seen=np.ones(11, dtype=bool), class_logp={cls: 0.0})

    tracks = [v(1, "ball", 0.0), v(2, "ball", 40.0), v(3, "ball", 80.0), v(4, "box", 120.0),
              v(5, "box", 160.0)]
    hyps = partner_hypotheses(q, tracks)
    assert hyps == [(pytest.approx(0.5, rel=1e-12), {"brown box": 4}),
                    (pytest.approx(0.5, rel=1e-12), {"brown box": 5})]
    # balls 1 and 2 went into box 4, ball 3 into box 5: each hypothesis's memberships
    m4 = {1: 0.9, 2: 0.8, 3: 0.1, 4: 0.0, 5: 0.0}
    m5 = {1: 0.1, 2: 0.1, 3: 0.85, 4: 0.0, 5: 0.0}
    s = answer_set(ALL, m4, tracks, {}, 10, mixture=[(0.5, m4), (0.5, m5)])
    assert [x.id for x in s.members] == ["t1", "t2"]

    def score(m, sub):
        w = 0.0 if not sub else 0.05 if len(sub) == 1 else 1.0
        return w * math.prod(m[k] if k in sub else 1 - m[k] for k in m)

    def z(m):
        return sum(score(m, {k for k, b in zip(m, bits, strict=True) if b})
                   for bits in itertools.product((0, 1), repeat=len(m)))

    # p(S) = sum_h 0.5 w(|S|) P_h(S) / sum_h 0.5 Z_h: box 5 held one ball, so "all the things"
    # (several presumed) makes it the less likely partner
    want = (score(m4, {1, 2}) + score(m5, {1, 2})) / (z(m4) + z(m5))
    assert s.p_raw == pytest.approx(want, rel=1e-12)
    post = [z(m4) / (z(m4) + z(m5)), z(m5) / (z(m4) + z(m5))]
    assert s.members[0].p == pytest.approx(post[0] * 0.9 + post[1] * 0.1, rel=1e-12)
    assert s.membership[3] == pytest.approx(post[0] * 0.1 + post[1] * 0.85, rel=1e-12)
    # a single hypothesis is the plain answer set
    assert answer_set(ALL, m4, tracks, {}, 10, mixture=[(1.0, m4)]) == \
        answer_set(ALL, m4, tracks, {}, 10)
    # a count of two: p(S) = sum_h P_h(S) / sum_h e_2 under h
    s2 = answer_set(2, m4, tracks, {}, 10, mixture=[(0.5, m4), (0.5, m5)])
    e2 = [sum(score(m, {a, b}) for a, b in itertools.combinations(m, 2)) for m in (m4, m5)]
    assert [x.id for x in s2.members] == ["t1", "t2"]
    assert s2.p_raw == pytest.approx((score(m4, {1, 2}) + score(m5, {1, 2})) / sum(e2),
                                     rel=1e-12)


def test_the_set_p_is_its_raw_value_through_the_calibration_map():
    b = Belief.from_log(three_cups_log())
    s = b.posterior("Give me all the cups I moved").answer_set
    pp = PluralParams()
    z = pp.calib_a * math.log(s.p_raw / (1 - s.p_raw)) + pp.calib_b
    assert s.p == pytest.approx(1 / (1 + math.exp(-z)), rel=1e-12)
    # the identity map (1, 0) leaves it as it is, up to the clip to [1e-3, 1 - 1e-3]
    one = PluralParams(calib_a=1.0, calib_b=0.0)
    assert calibrated(0.37, one) == pytest.approx(0.37, rel=1e-12)
    assert calibrated(1.0, one) == pytest.approx(1 - 1e-3, rel=1e-12)


def test_a_vanish_under_cover_has_the_vanished_track_as_its_target():
    # "the things I covered": an apple vanishing under cup 2 is the covered one, the cup not
    from g2tr_belief.interaction import Segment
    from g2tr_belief.plural import _roles

    seg = Segment(track=0, start=36, end=42, kind="vanish", displacement=0.0, path=0.0,
                  reversals=0, aspect_change=0.0, size=40.0, partners={2: 1.0},
                  partner_kind="into")
    q = Query(instruction="Take all the things I covered", verb="cover", role="target",
              count=ALL)
    assert _roles(seg, q, None, None) == {0: 1.0}
    # the object role keeps the role distribution's reading: the cup over it covered it
    assert max(_roles(seg, replace(q, role="object"), None, None).items(),
               key=lambda kv: kv[1])[0] == 2
