"""The belief on single-object runs alone (G2TR's calls, no detector stream).

A SAM 2 run that looked at every 5th frame and held its box in between, a run that ends with
its object in view before the video does, a run that loses its object, and an occluder answer
that names a holder the geometry alone would not: each checked by hand.
"""

import math

import numpy as np
import pytest

from g2tr_belief import Belief
from g2tr_belief.containment import GONE, IN_PLACE, ContainmentParams, infer_holders
from g2tr_belief.measurements import MeasurementBuilder
from g2tr_belief.observations import (
    ClassAnswer,
    Detections,
    LogError,
    ObservationLog,
    Occluder,
    Track,
    VideoInfo,
)
from g2tr_belief.query import parse_instruction
from g2tr_belief.stitching import StitchParams, split_jumps

FPS = 10.0
N = 60
CUP = [100.0, 100.0, 140.0, 140.0]


def _held_run(start: int, boxes_at, sampled, source: str = "sam2") -> Track:
    """A run from ``start`` to the last sampled frame, each sampled frame's box (or None)
    held until the next sample, as the G2TR pipeline writes it."""
    rows = []
    last = None
    for f in range(start, sampled[-1] + 1):
        if f in sampled:
            last = boxes_at(f)
        rows.append([np.nan] * 4 if last is None else last)
    return Track(source=source, start_frame=start, boxes=np.array(rows),
                 extra={"step": "track", "sampled_frames": list(sampled)})


def _video(n: int = N) -> VideoInfo:
    return VideoInfo(source="video", fps=FPS, size=(640, 480), n_frames=n)


def test_looked_frames_are_the_sampled_ones() -> None:
    run = _held_run(10, lambda f: CUP, [10, 15, 20])
    assert run.looked.tolist() == [f in (10, 15, 20) for f in range(10, 21)]
    plain = Track(source="sam2", start_frame=0, boxes=np.array([CUP, CUP]))
    assert plain.looked.tolist() == [True, True]
    with pytest.raises(LogError, match="sampled_frames"):
        Track(source="sam2", start_frame=0, boxes=np.array([CUP]), extra={"sampled_frames": "x"})


def test_only_the_sampled_frames_become_measurements() -> None:
    mb = MeasurementBuilder(run_match_iou=0.5)
    mb.add(_held_run(10, lambda f: [100.0 + f, 100.0, 140.0 + f, 140.0], [10, 15, 20]))
    frames = [m.frame for m in mb.due(30, saw_dense=False)]
    assert frames == [10, 15, 20]


def test_run_losses_name_the_last_sighting_and_the_first_empty_look() -> None:
    mb = MeasurementBuilder(run_match_iou=0.5)
    mb.add(_held_run(0, lambda f: CUP if f < 20 else None, [0, 5, 10, 15, 20, 25]))
    mb.add(_held_run(0, lambda f: CUP, [0, 5, 10]))  # still in view at its last look
    (loss,) = mb.run_losses()
    assert (loss.last_seen, loss.lost) == (15, 20)
    np.testing.assert_array_equal(loss.box, CUP)


def test_a_one_frame_run_at_the_end_is_the_answer() -> None:
    """G2TR grounded the cup on the last frames and SAM 2 had one frame left to run on."""
    box = [456.0, 283.0, 496.0, 332.0]
    recs = (ClassAnswer(source="gpt-4o", question="which object?", label="medicine"),
            Detections(source="gdino", frame=58, boxes=np.array([box]), scores=np.array([0.67]),
                       labels=("medicine",), phrase="medicine", extra={"step": "ground"}),
            _held_run(58, lambda f: box, [58]))
    post = Belief.from_log(ObservationLog(video=_video(), records=recs)).posterior(
        "Get me the medicine")
    np.testing.assert_allclose(post.box, box)
    assert post.p > 0.9


def test_a_run_that_still_had_it_at_its_last_look_leaves_it_in_place() -> None:
    """The run stopped before the video's end with the cup in view: nobody looked since, so it
    is where it was last seen, not half gone."""
    recs = (_held_run(10, lambda f: CUP, list(range(10, 56, 5))),)
    b = Belief.from_log(ObservationLog(video=_video(), records=recs))
    assert b.holders() == {}
    post = b.posterior("Give me the cup")
    np.testing.assert_allclose(post.box, CUP)


def test_a_run_that_lost_it_hardens_the_hand_over(make_view) -> None:
    frames = np.arange(0, 41)
    ball = make_view(1, frames, CUP, seen=frames <= 15, classes={"sponge": 1.0})
    cup = make_view(2, frames, [90.0, 90.0, 150.0, 150.0], classes={"cup": 1.0})
    no_dense = np.zeros(0, dtype=np.int64)
    # without the loss nobody looked for the sponge after frame 15: no holder belief
    assert infer_holders([ball, cup], no_dense, FPS, end_frame=40) == {}
    hb = infer_holders([ball, cup], no_dense, FPS, end_frame=40,
                       run_losses=[(15, 20, np.array(CUP))])[1]
    p = ContainmentParams()
    # the cup covers the whole sponge: weight 1 x container 3 x p_real(41 sightings), so gone
    # drops to p_gone_when_covered; held 0.75, in place 0.15 x p_run_lost (one run lost it)
    w = {2: 0.75, IN_PLACE: 0.15 * p.p_run_lost, GONE: 0.02}
    z = sum(w.values())
    assert {h.holder: h.p for h in hb.hypotheses} == pytest.approx(
        {k: v / z for k, v in w.items()}, rel=1e-9)
    assert hb.log_evidence == {"a tracker run lost it (runs)": 1.0}
    # a loss of another object's run (its last box elsewhere) says nothing of the sponge
    assert infer_holders([ball, cup], no_dense, FPS, end_frame=40,
                         run_losses=[(15, 20, np.array([400.0, 400.0, 440.0, 440.0]))]) == {}


def _sponge_lost_beside(make_view, box, cls: str, occluder_frame: int = 16):
    """A sponge (at CUP) seen on frames 0..15 of 0..40 and lost by a run, no detector stream,
    beside a ``cls`` track standing at ``box`` (or with these per-frame boxes): its holder
    beliefs without and with an occluder answer naming that track's box at ``occluder_frame``."""
    frames = np.arange(0, 41)
    sponge = make_view(1, frames, CUP, seen=frames <= 15, classes={"sponge": 1.0})
    other = make_view(2, frames, box, classes={cls: 1.0})
    named = np.asarray(box, dtype=np.float64)
    named = named[occluder_frame] if named.ndim == 2 else named
    kw = {"end_frame": 40, "run_losses": [(15, 20, np.array(CUP))]}
    none = np.zeros(0, dtype=np.int64)
    plain = infer_holders([sponge, other], none, FPS, **kw)[1]
    hb = infer_holders([sponge, other], none, FPS, occluders=[(occluder_frame, named)], **kw)[1]
    return plain, hb


def test_an_occluder_answer_names_a_holder_the_geometry_missed(make_view) -> None:
    # a cup up and to the left: a quarter of the sponge under it (below min_overlap 0.3)
    plain, hb = _sponge_lost_beside(make_view, [80.0, 80.0, 120.0, 120.0], "cup")
    assert {h.holder for h in plain.hypotheses} == {IN_PLACE, GONE}
    p = ContainmentParams()
    p_real = 1 - math.exp(-41 / 3)
    held = p.occluder_named_overlap * p.container_weight * p_real
    # the named holder takes the held share (1 - p_gone - p_in_place); a cup over a quarter of
    # it is no cover, so gone keeps p_gone; then the answer: x 0.75 named, x 0.25 / 2 others
    w = {2: (1 - 0.1 - 0.15) * 0.75, IN_PLACE: 0.15 * p.p_run_lost * 0.125, GONE: 0.1 * 0.125}
    assert held < p.well_inside * p.container_weight
    z = sum(w.values())
    assert {h.holder: h.p for h in hb.hypotheses} == pytest.approx(
        {k: v / z for k, v in w.items()}, rel=1e-9)


def test_an_occluder_answer_naming_a_holder_that_never_came_near_says_nothing(make_view) -> None:
    # "what hid it?" is asked of an object merely missed too, and the VLM then names some
    # container; one that never covered any of the place the object was last seen (a box 200 px
    # away, all along) could not have hidden it there, and does not become a hypothesis
    far_box = [300.0, 80.0, 340.0, 120.0]
    plain, hb = _sponge_lost_beside(make_view, far_box, "box")
    assert {h.holder for h in hb.hypotheses} == {IN_PLACE, GONE}
    assert hb.hypotheses == plain.hypotheses and hb.log_evidence == plain.log_evidence
    # the same box over 8 % of it at one frame of the window (32 x 4 px of 40 x 40) is a
    # hypothesis again
    boxes = np.array([[92.0, 80.0, 132.0, 104.0] if f == 17 else far_box for f in range(41)])
    _, hb2 = _sponge_lost_beside(make_view, boxes, "box", occluder_frame=17)
    assert 2 in {h.holder for h in hb2.hypotheses}


def test_a_run_carrying_its_object_fast_is_one_object_a_teleport_is_two(make_view) -> None:
    f = np.array([0, 5, 10, 15])
    boxes = np.array([CUP, CUP, [220.0, 100.0, 260.0, 140.0], [220.0, 100.0, 260.0, 140.0]])
    tv = make_view(1, f, boxes)
    runs = np.array([3, 3, 3, 3])
    # 120 px = 3 sizes in 0.5 s: 6 sizes/s, a hand carrying it; without the run a jump
    assert len(split_jumps(tv, FPS, next_id=9)) == 2
    assert len(split_jumps(tv, FPS, next_id=9, runs=runs)) == 1
    # the same 3 sizes in one frame (30 sizes/s): the run jumped to another object
    fast = make_view(1, np.array([0, 1, 2, 3]), boxes)
    assert len(split_jumps(fast, FPS, next_id=9, runs=runs)) == 2
    # sightings of two runs are cut as before
    assert len(split_jumps(tv, FPS, next_id=9, runs=np.array([3, 3, 4, 4]))) == 2


def test_a_run_swinging_a_small_object_fast_and_smoothly_is_not_cut(make_view) -> None:
    # a 20 px ball swung to the right: steps of 10, 20, 26, 28, 26, 20, 10 px a frame at 10 fps
    # (the fastest 14 sizes/s > run_max_speed 12); each fast step's neighbours moved within
    # run_smooth 0.5 of its speed of its velocity (26 vs 28: 2 px = 1 size/s of 13 or 14)
    xs = np.cumsum([100.0, 10, 20, 26, 28, 26, 20, 10])
    boxes = np.array([[x, 100.0, x + 20.0, 120.0] for x in xs])
    f = np.arange(len(xs))
    runs = np.full(len(xs), 3)
    tv = make_view(1, f, boxes)
    assert split_jumps(tv, FPS, next_id=9, runs=runs) == [tv]
    # run_smooth 0.05 (1 size/s of 13 is more than 0.65): the steps of 26, 28 and 26 px are
    # jumps, cut after sightings 2, 3 and 4
    pieces = split_jumps(tv, FPS, StitchParams(run_smooth=0.05), next_id=9, runs=runs)
    assert [(int(p.frames[0]), int(p.frames[-1])) for p in pieces] == [(0, 2), (3, 3), (4, 4),
                                                                      (5, 7)]
    # one step of 28 px between rests (0, 28, 0): its neighbours 28 sizes/s off its 14: a jump
    still = np.cumsum([100.0, 0, 0, 28, 0, 0])
    hop = make_view(1, np.arange(6), np.array([[x, 100.0, x + 20.0, 120.0] for x in still]))
    assert [len(p.frames) for p in split_jumps(hop, FPS, next_id=9, runs=np.full(6, 3))] == \
        [3, 3]


def test_a_label_nobody_used_is_not_impossible() -> None:
    """The grounder, asked for a "bottle", boxed the can: a track labelled "bottle" once is
    still possibly the can the user asks for."""
    box = [100.0, 100.0, 140.0, 160.0]
    recs = (Detections(source="gdino", frame=5, boxes=np.array([box]), scores=np.array([0.5]),
                       labels=("bottle",), phrase="bottle", extra={"step": "ground"}),
            _held_run(5, lambda f: box, [5, 10]))
    b = Belief.from_log(ObservationLog(video=_video(12), records=recs))
    b.advance()
    (tv,) = b.track_views()
    # one label of accuracy 0.8 among 10 alternatives: bottle 40, each of 10 others 1
    assert tv.class_p("bottle") == pytest.approx(40 / 50, rel=1e-9)
    assert tv.class_p("can") == pytest.approx(1 / 50, rel=1e-9)


@pytest.mark.parametrize("text, cls", [("Can you find the box?", "box"),
                                       ("Could you pass me the red cup?", "cup"),
                                       ("Can I have the bowl I moved?", "bowl"),
                                       ("Hand me the can", "can")])
def test_a_polite_question_is_not_a_can(text: str, cls: str) -> None:
    assert parse_instruction(text).object_class == cls


def test_occluder_record_feeds_the_hand_over() -> None:
    """End to end: the run loses the sponge, the re-prompt names the cup and tracks it."""
    sponge = [190.0, 98.0, 250.0, 135.0]
    cup = [140.0, 53.0, 211.0, 124.0]
    recs = (ClassAnswer(source="gpt-4o", question="which object?", label="sponge"),
            Detections(source="gdino", frame=10, boxes=np.array([sponge]), scores=np.array([0.5]),
                       labels=("sponge",), phrase="sponge", extra={"step": "ground"}),
            _held_run(10, lambda f: sponge if f < 20 else None, list(range(10, 56, 5))),
            Occluder(source="gpt-4o", frame=12, question="Where did it go?", box=tuple(cup)),
            _held_run(12, lambda f: cup, list(range(12, 58, 5))))
    post = Belief.from_log(ObservationLog(video=_video(), records=recs)).posterior(
        "Give me the sponge")
    np.testing.assert_allclose(post.box, cup, atol=0.05)  # the cup track's filtered box
    assert post.candidates[0].carrier != post.candidates[0].id


@pytest.mark.parametrize("text, cls, ref", [
    ("Point to the ball that is in the brown cup", "ball", "brown cup"),
    ("Hand me the cube in the orange cup", "cube", "orange cup"),
    ("Pick up the pen inside the red box please", "marker", "red box"),
    ("Give me the apple that is under the yellow bowl", "apple", "yellow bowl"),
])
def test_where_the_user_says_it_is_is_a_relation(text: str, cls: str, ref: str) -> None:
    q = parse_instruction(text)
    assert q.object_class == cls
    assert [(r.kind, r.ref) for r in q.relations if r.kind == "in"] == [("in", ref)]


@pytest.mark.parametrize("text", ["Hand me the cloth in the left corner",
                                  "Give me the cloth I wiped the table with in the morning"])
def test_in_a_place_that_is_no_object_is_no_relation(text: str) -> None:
    assert all(r.kind != "in" for r in parse_instruction(text).relations)


def test_the_users_words_put_a_vanished_ball_in_the_cup_they_name(make_view) -> None:
    """The geometry lost the ball on its way (gone 0.9, in place 0.1); the user says it is in
    the brown cup: the brown cup holds it, weighed by hand."""
    from g2tr_belief.containment import Holder, HolderBelief
    from g2tr_belief.posterior import PosteriorParams, inside_evidence

    frames = np.arange(0, 41)
    ball = make_view(1, frames, CUP, seen=frames <= 10, classes={"ball": 1.0})
    brown = make_view(2, frames, [300.0, 100.0, 360.0, 160.0], classes={"cup": 1.0},
                      colors={"brown": 1.0})
    orange = make_view(3, frames, [400.0, 100.0, 460.0, 160.0], classes={"cup": 1.0},
                       colors={"orange": 1.0})
    hb = HolderBelief(track=1, hypotheses=(Holder(GONE, 0.9), Holder(IN_PLACE, 0.1)), since=10)
    pp = PosteriorParams()
    ll, out = inside_evidence("brown cup", [ball, brown, orange], {1: hb}, 40, pp)
    # fits: brown 1 (relative), orange 0.03 / 1 (colour floor); gone and in place x eps
    w = {(GONE, "in"): 0.9 * pp.inside_eps, (IN_PLACE, "in"): 0.1 * pp.inside_eps,
         (2, "in"): pp.inside_new_holder * 1.0,
         (3, "in"): pp.inside_new_holder * pp.words_colour_floor}
    z = sum(w.values())
    assert ll[0] == pytest.approx(math.log(z), rel=1e-12)
    assert {(h.holder, h.kind): h.p for h in out[1].hypotheses} == pytest.approx(
        {k: v / z for k, v in w.items()}, rel=1e-12)
    assert out[1].hypotheses[0].holder == 2
    # the cups are seen at the end and in nothing: the words fit them only at eps
    assert ll[1] == pytest.approx(math.log(pp.inside_eps)) and 2 not in out


def test_the_options_the_chooser_did_not_pick_stay_candidates() -> None:
    """G2TR grounded two cups and its chooser picked the first; SAM 2 followed that one. The
    other option is still a cup the person may mean: a candidate, weighed by the choice card."""
    from g2tr_belief.likelihoods import Cards
    from g2tr_belief.observations import Choice

    a, b = [100.0, 100.0, 140.0, 140.0], [300.0, 100.0, 340.0, 140.0]
    opts = np.array([a, b])
    recs = (Detections(source="gdino", frame=10, boxes=opts, scores=np.array([0.7, 0.6]),
                       labels=("cup", "cup"), phrase="cup", extra={"step": "ground"}),
            Choice(source="gpt-4o", frame=10, question="which cup?", options=opts, chosen=0),
            _held_run(10, lambda f: a, list(range(10, 56, 5))))
    b_ = Belief.from_log(ObservationLog(video=_video(), records=recs))
    post = b_.posterior("Give me the cup")
    by_box = {tuple(round(x) for x in c.box): c.p for c in post.candidates if c.box is not None}
    acc = Cards().choice.accuracy
    # everything else about the two cups is alike: their odds are the chooser's
    assert by_box[(100, 100, 140, 140)] / by_box[(300, 100, 340, 140)] == pytest.approx(
        acc / (1 - acc), rel=1e-6)
    np.testing.assert_allclose(post.box, a, atol=0.5)


@pytest.mark.parametrize("text, kind, ref, attrs", [
    ("Grab the can to the right of the banana", "right_of", "banana", ()),
    ("Get me the orange box to the left of the medicine", "left_of", "medicine", ("orange",)),
    ("Take the cup beside the banana", "beside", "banana", ()),
    ("Give me the cup next to the red bowl", "beside", "red bowl", ()),
])
def test_a_place_beside_another_object_is_a_relation_not_a_side(text, kind, ref, attrs) -> None:
    q = parse_instruction(text)
    assert [(r.kind, r.ref) for r in q.relations] == [(kind, ref)]
    assert q.attributes == attrs


def test_on_the_left_alone_is_still_the_leftmost() -> None:
    q = parse_instruction("Give me the cup on the left")
    assert q.attributes == ("left",) and q.relations == ()


def test_right_of_the_banana_by_hand(make_view) -> None:
    from g2tr_belief.posterior import PosteriorParams, spatial_loglik

    f = np.arange(0, 11)
    banana = make_view(1, f, [200.0, 100.0, 240.0, 140.0], classes={"banana": 1.0})
    left = make_view(2, f, [100.0, 100.0, 140.0, 140.0], classes={"can": 1.0})  # 100 px left
    right = make_view(3, f, [250.0, 100.0, 290.0, 140.0], classes={"can": 1.0})  # 50 px right
    pp = PosteriorParams()
    ll = spatial_loglik("right_of", "banana", [banana, left, right], 10, pp)
    # the cans fit "banana" at the class floor 0.02 against the banana's 1: weights by fit
    size = 40.0

    def g(dx: float, gap: float) -> float:
        return 1 / (1 + math.exp(-dx / (pp.side_scale_sizes * size))) * \
            (0.5 + 0.5 * math.exp(-gap / (pp.beside_gap_sizes * size)))

    w_b, w_c = 1.0 / 1.02, 0.02 / 1.02  # the banana, the other can
    exp_right = w_b * g(50.0, 10.0) + w_c * g(150.0, 110.0)
    exp_left = w_b * g(-100.0, 60.0) + w_c * g(-150.0, 110.0)
    assert ll[2] == pytest.approx(math.log(pp.spatial_floor + (1 - pp.spatial_floor) * exp_right))
    assert ll[1] == pytest.approx(math.log(pp.spatial_floor + (1 - pp.spatial_floor) * exp_left))
    assert ll[2] - ll[1] > 2.0
    # nothing called a banana was seen: the words say nothing
    assert spatial_loglik("right_of", "banana", [left, right], 10, pp).tolist() == [0.0, 0.0]


def test_what_lies_in_the_reference_is_not_beside_it(make_view) -> None:
    from g2tr_belief.posterior import PosteriorParams, spatial_loglik

    f = np.arange(0, 11)
    bowl = make_view(1, f, [40.0, 220.0, 140.0, 320.0], classes={"bowl": 1.0})
    inside = make_view(2, f, [70.0, 240.0, 110.0, 300.0], classes={"sponge": 1.0})  # in it
    half = make_view(3, f, [120.0, 240.0, 160.0, 300.0], classes={"sponge": 1.0})  # half out
    pp = PosteriorParams()
    for kind in ("right_of", "left_of"):
        ll = spatial_loglik(kind, "bowl", [bowl, inside, half], 10, pp)
        # the sponge wholly in the bowl: the bowl (1/1.02 of the reference weight) counts 0;
        # only the other sponge, a reference at the class floor (0.02/1.02), can count
        assert ll[1] <= math.log(pp.spatial_floor + (1 - pp.spatial_floor) * 0.02 / 1.02) + 1e-12
    ll = spatial_loglik("right_of", "bowl", [bowl, inside, half], 10, pp)

    def g(dx: float, gap: float, size: float, outside: float) -> float:
        return 1 / (1 + math.exp(-dx / (pp.side_scale_sizes * size))) * \
            (0.5 + 0.5 * math.exp(-gap / (pp.beside_gap_sizes * size))) * outside

    # the half-out sponge (centre x 140): against the bowl (centre 90, size 100, touching,
    # half of the sponge outside it) and against the other sponge (centre 90, size sqrt(40 x
    # 60), 10 px apart, all of it outside), weighted 1/1.02 and 0.02/1.02
    lik = g(50.0, 0.0, 100.0, 0.5) / 1.02 + g(50.0, 10.0, math.sqrt(2400.0), 1.0) * 0.02 / 1.02
    assert ll[2] == pytest.approx(math.log(pp.spatial_floor + (1 - pp.spatial_floor) * lik))
    assert ll[2] - ll[1] > 2.5
    # "the sponge nearest the bowl": the one in it is nearest (gap 0), as near as one touching
    near = spatial_loglik("beside", "bowl", [bowl, inside, half], 10, pp)
    assert near[1] == pytest.approx(near[2]) and near[1] > math.log(0.95)


@pytest.mark.parametrize("text, attr", [("Point to the box furthest from me", "far"),
                                        ("Give me the cup closest to me", "near"),
                                        ("Hand me the cup nearest to me", "near")])
def test_near_and_far_from_the_person_are_depth_attributes(text: str, attr: str) -> None:
    q = parse_instruction(text)
    assert attr in q.attributes and q.relations == ()


def test_nearest_the_bowl_is_beside_the_bowl() -> None:
    q = parse_instruction("Take the cup nearest the bowl")
    assert [(r.kind, r.ref) for r in q.relations] == [("beside", "bowl")]


def test_the_cup_closest_to_me_is_the_lowest_in_the_image(make_view) -> None:
    from g2tr_belief.identity import IdentityEvidence, IdentityParams, identity_loglik

    f = np.arange(0, 5)
    # 40 px tall cups, their centres 30 px apart in y: 0.75 and 1.5 heights from the nearest
    far = make_view(1, f, [100.0, 280.0, 140.0, 320.0], classes={"cup": 1.0})
    near = make_view(2, f, [300.0, 340.0, 340.0, 380.0], classes={"cup": 1.0})
    mid = make_view(3, f, [200.0, 310.0, 240.0, 350.0], classes={"cup": 1.0})
    ip = IdentityParams()
    for text, order in (("Give me the cup closest to me", [2, 3, 1]),
                        ("Point to the cup furthest from me", [1, 3, 2])):
        out = identity_loglik([far, near, mid], parse_instruction(text), IdentityEvidence())
        term = out["'near'" if "closest" in text else "'far'"]
        ranked = [t.id for _, t in sorted(zip(-term, [far, near, mid], strict=True),
                                          key=lambda x: x[0])]
        assert ranked == order
        # side_top at the asked side, falling by e every side_scale heights from it
        assert sorted(np.exp(term), reverse=True) == pytest.approx(
            [ip.side_top, ip.side_top * np.exp(-0.75 / ip.side_scale),
             ip.side_top * np.exp(-1.5 / ip.side_scale)])


def test_the_cup_on_the_left_of_three_in_a_row_leaves_little_doubt(make_view) -> None:
    from g2tr_belief.identity import IdentityEvidence, IdentityParams, identity_loglik

    f = np.arange(0, 5)
    # 70 px wide cups 160 px apart (the library shell game): the others are 2.3 and 4.6 widths
    # from the left, at the floor
    cups = [make_view(k, f, [x, 200.0, x + 70.0, 270.0], classes={"cup": 1.0})
            for k, x in ((1, 285.0), (2, 125.0), (3, 445.0))]
    ip = IdentityParams()
    out = identity_loglik(cups, parse_instruction("Give me the cup on the left"),
                          IdentityEvidence())
    assert np.exp(out["'left'"]) == pytest.approx([ip.side_floor, ip.side_top, ip.side_floor])
    # two touching cups: "on the left" is a softer word
    pair = [make_view(1, f, [100.0, 200.0, 170.0, 270.0], classes={"cup": 1.0}),
            make_view(2, f, [170.0, 200.0, 240.0, 270.0], classes={"cup": 1.0})]
    out = identity_loglik(pair, parse_instruction("Give me the cup on the left"),
                          IdentityEvidence())
    assert np.exp(out["'left'"]) == pytest.approx(
        [ip.side_top, ip.side_top * np.exp(-1.0 / ip.side_scale)])


def test_a_choice_on_the_left_made_before_two_cups_swapped_means_the_left_one_then(
        make_view) -> None:
    from g2tr_belief.identity import IdentityEvidence, IdentityParams, identity_loglik
    from g2tr_belief.likelihoods import ChoiceCard
    from g2tr_belief.observations import Choice

    # cup 1 is on the left at frame 0 and on the right at frame 9; cup 2 the other way round
    f = np.arange(0, 10)
    x1 = np.where(f < 5, 100.0, 400.0)
    x2 = np.where(f < 5, 400.0, 100.0)
    c1 = make_view(1, f, np.stack([x1, 0 * f + 200, x1 + 70, 0 * f + 270], 1),
                   classes={"cup": 1.0})
    c2 = make_view(2, f, np.stack([x2, 0 * f + 200, x2 + 70, 0 * f + 270], 1),
                   classes={"cup": 1.0})
    # asked "the cup on the left" at frame 0, the chooser picked option 0: cup 1, left then
    ch = Choice(source="vlm", frame=0, question="Which object is it?",
                options=np.array([[100.0, 200.0, 170.0, 270.0], [400.0, 200.0, 470.0, 270.0]]),
                chosen=0)
    ev = IdentityEvidence(choices=((ch, ChoiceCard(0.8)),))
    out = identity_loglik([c1, c2], parse_instruction("Give me the cup on the left"), ev)
    term = next(v for k, v in out.items() if k.startswith("choice"))
    # it picked the cup on the left then, which is the rank cup 2 holds now: the choice
    # supports cup 2 (0.8) over cup 1 (0.2), as the side word does
    assert term == pytest.approx(np.log([0.2, 0.8]))
    assert out["'left'"][1] > out["'left'"][0]
    # a query with an event keeps the choice on the object shown (cup 1)
    out = identity_loglik([c1, c2], parse_instruction("Give me the cup on the left I moved"), ev)
    term = next(v for k, v in out.items() if k.startswith("choice"))
    assert term == pytest.approx(np.log([0.8, 0.2]))
