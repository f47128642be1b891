"""Plural pours read trip by trip: a bottle carried to one cup, tilted towards it, brought
back, then to the next cup, in one motion of the tracks (g2tr_belief/plural.py: trips, stops,
lean, the tilt's likelihood ratio, an appearance in place)."""

import math

import numpy as np
import pytest

from g2tr_belief import Belief
from g2tr_belief.interaction import Segment, verb_likelihood
from g2tr_belief.observations import Detections, ObservationLog, VideoInfo
from g2tr_belief.plural import PluralParams, _back_in_place, lean, stops, tilt_lr, trips

N, FPS = 130, 10
HOME = (320.0, 400.0)
STOP_A, STOP_B = (300.0, 200.0), (340.0, 200.0)  # beside cup A's right side, cup B's left side
TILT_PX = 14.0


def _ease(a, b, f, f0, f1):
    u = min(max((f - f0) / (f1 - f0), 0.0), 1.0)
    s = u * u * (3 - 2 * u)
    return (a[0] + (b[0] - a[0]) * s, a[1] + (b[1] - a[1]) * s)


def _bottle(f, tilt=True):
    """The bottle's box (100 x 40) at frame f: two trips home -> stop -> home; at each stop it
    tilts towards the cup (its far edge out by up to TILT_PX, the near one still)."""
    legs = [(10, 25, HOME, STOP_A), (36, 51, STOP_A, HOME), (58, 73, HOME, STOP_B),
            (84, 99, STOP_B, HOME)]
    c = HOME
    for f0, f1, a, b in legs:
        if f >= f0:
            c = _ease(a, b, f, f0, f1)
    box = [c[0] - 50, c[1] - 20, c[0] + 50, c[1] + 20]
    if tilt and 26 <= f <= 35:
        box[0] -= TILT_PX * math.sin(math.pi * (f - 26) / 9)  # towards cup A (left)
    if tilt and 74 <= f <= 83:
        box[2] += TILT_PX * math.sin(math.pi * (f - 74) / 9)  # towards cup B (right)
    return box


def _sq(cx, cy, s=60.0):
    return [cx - s / 2, cy - s / 2, cx + s / 2, cy + s / 2]


def pour_log(tilt=True):
    """Cups A (left of the stops), B (right), D (just below both stops: a bystander)."""
    recs = []
    for f in range(N):
        boxes = np.array([_bottle(f, tilt), _sq(200, 200), _sq(440, 200), _sq(300, 265)])
        recs.append(Detections(source="detector", frame=f, boxes=boxes, scores=np.full(4, 0.9),
                               labels=("bottle", "cup", "cup", "cup")))
    return ObservationLog(video=VideoInfo(source="video", fps=FPS, size=(640, 480), n_frames=N),
                          records=tuple(recs))


def _ids(b):
    """Track ids of the bottle and cups A, B, D (by their first box)."""
    out = {}
    for tv in b.track_views():
        x0, y0, x1, y1 = (float(v) for v in np.asarray(tv.seen_boxes)[0])
        name = "bottle" if x1 - x0 > 90 else {200: "A", 440: "B", 300: "D"}[round((x0 + x1) / 2)]
        out[name] = tv.id
    return out


@pytest.fixture(scope="module")
def tilted():
    b = Belief.from_log(pour_log())
    b.advance()
    return b, b.track_views()


def _bottle_segment(b, tracks, name="bottle"):
    ids = _ids(b)
    segs = [s for s in b.segments(tracks) if s.track == ids[name] and s.kind == "move"]
    assert len(segs) == 1  # the two trips are one motion of the tracks
    return segs[0], ids


def test_two_trips_in_one_segment_are_cut_into_two_round_trips(tilted):
    b, tracks = tilted
    seg, _ = _bottle_segment(b, tracks)
    by_id = {tv.id: tv for tv in tracks}
    pieces = trips(seg, by_id, FPS, PluralParams())
    assert [rt for _, rt in pieces] == [True, True]
    (first, _), (second, _) = pieces
    # each trip holds its own stop and none of the other's: the stops are frames 26-35, 74-83
    assert first.start < 26 and 35 < first.end < 58 and first.end <= second.start
    assert second.start < 74 and 83 < second.end
    for piece, _ in pieces:  # there and back: a return, one reversal, not a rub
        assert piece.displacement < 0.5 * piece.path and piece.reversals == 1


def test_lean_points_at_the_cup_and_not_for_a_growth_both_ways(tilted):
    b, tracks = tilted
    seg, ids = _bottle_segment(b, tracks)
    tv = {t.id: t for t in tracks}[ids["bottle"]]
    pp = PluralParams()
    wh = np.median(np.asarray(tv.seen_boxes)[:, 2:] - np.asarray(tv.seen_boxes)[:, :2], axis=0)
    np.testing.assert_allclose(wh, [100.0, 40.0], atol=1e-6)
    a = lean(tv, 26, 35, wh, pp)
    bb = lean(tv, 74, 83, wh, pp)
    assert a is not None and bb is not None
    assert a[1].tolist() == [-1.0, 0.0] and bb[1].tolist() == [1.0, 0.0]
    assert lean(tv, 0, 9, wh, pp) is None  # at rest at home: no growth
    # a box drawn larger both ways (a lift or a fall) is no tilt
    from g2tr_belief.history import TrackView

    frames = np.arange(20)
    grow = 10.0 * np.sin(np.pi * frames / 19)[:, None]
    boxes = np.array([[100.0, 100.0, 200.0, 140.0]] * 20) + np.hstack([-grow, -grow, grow, grow])
    lifted = TrackView(id=9, frames=frames, boxes=boxes, seen=np.ones(20, bool))
    assert lean(lifted, 0, 19, np.array([100.0, 40.0]), pp) is None


def test_the_tilted_cup_is_the_receiver_the_bystander_keeps_lean_miss(tilted):
    b, tracks = tilted
    seg, ids = _bottle_segment(b, tracks)
    by_id = {tv.id: tv for tv in tracks}
    pp = PluralParams()
    (first, _), (second, _) = trips(seg, by_id, FPS, pp)
    sa, sb = stops(first, by_id, FPS, pp), stops(second, by_id, FPS, pp)
    assert sa is not None and sb is not None
    assert set(sa) == {ids["A"], ids["D"]} and set(sb) == {ids["B"], ids["D"]}
    assert sa[ids["A"]][0] == 1.0 and sa[ids["A"]][3] == pytest.approx(0.7 / 0.05, rel=1e-12)
    assert sb[ids["B"]][0] == 1.0 and sb[ids["B"]][3] == pytest.approx(14.0, rel=1e-12)
    q, f0, f1, lr = sa[ids["D"]]
    n = f1 - f0 + 1  # beside D at every frame of the stop
    assert lr == 1.0 and q == pytest.approx(0.05 * (1 - math.exp(-n / 10)), rel=1e-12)
    assert tilt_lr(True, pp) == pytest.approx(14.0, rel=1e-12)
    assert tilt_lr(False, pp) == pytest.approx(0.3 / 0.95, rel=1e-12)


def test_membership_of_the_cups_poured_into(tilted):
    b, tracks = tilted
    seg, ids = _bottle_segment(b, tracks)
    by_id = {tv.id: tv for tv in tracks}
    pp = PluralParams()
    s = b.posterior("Give me all the cups I poured into").answer_set
    assert s is not None
    m = s.membership
    # the whole motion reads as a rub (three reversals); each trip as a return
    assert verb_likelihood(seg, "pour") == 0.15
    (first, _), (second, _) = trips(seg, by_id, FPS, pp)
    assert verb_likelihood(first, "pour") == verb_likelihood(second, "pour") == 1.0
    # odds of each trip's pour: prior 1 * shape 1 / other_shape 0.5 * tilt 14 (no time answers)
    odds = 1.0 * 1.0 / pp.other_shape * 14.0
    assert m[ids["A"]] == pytest.approx(odds / (1 + odds), rel=1e-12)
    assert m[ids["B"]] == pytest.approx(odds / (1 + odds), rel=1e-12)
    # D: beside both stops, off both tilts: two events (far apart), each 2/3 * its chance
    qd = [stops(p, by_id, FPS, pp)[ids["D"]][0] * (2.0 / 3.0) for p in (first, second)]
    assert m[ids["D"]] == pytest.approx(1 - (1 - qd[0]) * (1 - qd[1]), rel=1e-12)
    assert m[ids["D"]] < 0.1
    assert sorted(int(x.id[1:]) for x in s.members) == sorted([ids["A"], ids["B"]])


def test_without_a_tilt_every_cup_beside_a_stop_is_a_candidate():
    b = Belief.from_log(pour_log(tilt=False))
    b.advance()
    tracks = b.track_views()
    seg, ids = _bottle_segment(b, tracks)
    by_id = {tv.id: tv for tv in tracks}
    pp = PluralParams()
    (first, _), _ = trips(seg, by_id, FPS, pp)
    sa = stops(first, by_id, FPS, pp)
    assert sa is not None
    for k in (ids["A"], ids["D"]):
        q, f0, f1, lr = sa[k]
        assert lr == pytest.approx(0.3 / 0.95, rel=1e-12)
        assert q == pytest.approx(1 - math.exp(-(f1 - f0 + 1) / 10), rel=1e-12)


def test_an_appearance_where_the_track_was_seen_before_is_no_arrival():
    from g2tr_belief.history import TrackView

    frames = np.arange(40)
    seen = np.ones(40, bool)
    seen[15:25] = False  # a hand over it
    boxes = np.tile([100.0, 100.0, 140.0, 140.0], (40, 1))
    tv = TrackView(id=3, frames=frames, boxes=boxes, seen=seen)
    seg = Segment(track=3, start=19, end=25, kind="appear")
    pp = PluralParams()
    assert _back_in_place(seg, {3: tv}, pp)
    moved = boxes.copy()
    moved[25:] += 80.0  # seen again elsewhere: it was brought there
    tv2 = TrackView(id=3, frames=frames, boxes=moved, seen=seen)
    assert not _back_in_place(seg, {3: tv2}, pp)


def test_partner_words_fit_relative_to_the_best_track():
    from g2tr_belief.history import TrackView
    from g2tr_belief.plural import _ref_fit
    from g2tr_belief.posterior import PosteriorParams, _words_match

    frames = np.arange(3)
    box = np.tile([0.0, 0.0, 10.0, 10.0], (3, 1))
    bowl = TrackView(id=0, frames=frames, boxes=box, seen=np.ones(3, bool),
                     class_logp={"bowl": math.log(0.9), "cup": math.log(0.1)})
    cup = TrackView(id=1, frames=frames, boxes=box, seen=np.ones(3, bool),
                    class_logp={"bowl": math.log(0.2), "cup": math.log(0.8)})
    # no detector named a colour: "white" is unknown on every track (0.3), and cannot tell
    pp = PosteriorParams()
    assert _words_match(bowl, "white bowl") == pytest.approx(0.9 * pp.words_unknown, rel=1e-12)
    top = {"white bowl": 0.9 * pp.words_unknown}
    assert _ref_fit(bowl, "white bowl", top) == pytest.approx(1.0, rel=1e-12)
    assert _ref_fit(cup, "white bowl", top) == pytest.approx(0.2 / 0.9, rel=1e-12)
    assert _ref_fit(cup, "white bowl", {}) == 0.0


def test_a_can_that_tilts_where_it_stands_poured_into_the_bowl_it_leans_to(make_view):
    from g2tr_belief.plural import membership, tilts
    from g2tr_belief.query import Query

    # a can (44 x 72) already beside the bowl: it never moves, its left edge goes out by 17 px
    # (0.39 of its 44 px side >= lean_min 0.2) on frames 15..25, the right edge stays. The
    # bowl's right edge is 22 px from the can (<= beside_sizes 0.4 x sqrt(44 x 72) = 22.5); a
    # cup 8 px to its right is beside it but off the tilt
    frames = np.arange(41)
    can = np.array([[271.0 if 15 <= f <= 25 else 288.0, 276.0, 332.0, 348.0] for f in frames])
    views = [make_view(1, frames, can, classes={"can": 1.0}),
             make_view(2, frames, [168.0, 257.0, 266.0, 355.0], classes={"bowl": 1.0}),
             make_view(3, frames, [340.0, 276.0, 384.0, 348.0], classes={"cup": 1.0})]
    pp = PluralParams()
    (t,) = tilts(views[0], FPS, pp)
    assert t[:2] == (15, 25)
    np.testing.assert_array_equal(t[2], [310.0, 312.0])  # its box at rest
    np.testing.assert_array_equal(t[3], [-1.0, 0.0])  # towards the left
    # no trip and no time answer: odds 1 * tilt_seen / tilt_other = 14 for the bowl alone
    into = Query(instruction="all the things I poured into", verb="pour", role="target",
                 count="all")
    m = membership(into, views, [], {}, [], FPS, len(frames))
    assert m == pytest.approx({1: 0.0, 2: 14.0 / 15.0, 3: 0.0}, rel=1e-12)
    src = Query(instruction="all the things I poured from", verb="pour", role="object",
                count="all")
    assert membership(src, views, [], {}, [], FPS, len(frames)) == \
        pytest.approx({1: 14.0 / 15.0, 2: 0.0, 3: 0.0}, rel=1e-12)
    # a growth both ways (lifted, or drawn larger as it falls) is no tilt
    both = can.copy()
    both[15:26, 2] = 349.0
    assert tilts(make_view(1, frames, both), FPS, pp) == []


def test_a_tilt_pours_into_the_one_object_it_points_at_most(make_view):
    from g2tr_belief.plural import membership
    from g2tr_belief.query import Query

    # the can of the test above, with a second bowl up-left of it, also beside it (gap
    # hypot(3, 6) px) and also within the tilt's cone: its centre (239, 235) lies at cosine
    # 71 / hypot(71, 77) = 0.68 >= lean_cos 0.5 of the leftward tilt from (310, 312); the first
    # bowl's centre (217, 306) at cosine 93 / hypot(93, 6) = 0.998: the tilt's one receiver
    frames = np.arange(41)
    can = np.array([[271.0 if 15 <= f <= 25 else 288.0, 276.0, 332.0, 348.0] for f in frames])
    views = [make_view(1, frames, can, classes={"can": 1.0}),
             make_view(2, frames, [168.0, 257.0, 266.0, 355.0], classes={"bowl": 1.0}),
             make_view(4, frames, [210.0, 200.0, 268.0, 270.0], classes={"bowl": 1.0})]
    into = Query(instruction="all the things I poured into", verb="pour", role="target",
                 count="all")
    m = membership(into, views, [], {}, [], FPS, len(frames))
    assert m == pytest.approx({1: 0.0, 2: 14.0 / 15.0, 4: 0.0}, rel=1e-12)


def _stop_scene(make_view):
    """A 40 px mover carried from x=100 to a stop at x=300 (frames 10-19), resting there to 39
    (its right edge out by up to 14 px on frames 25-33: a tilt to the right), back at x=100 by
    49. Cup R right of the stop (gap 10 px), cup U up-right (gap hypot(2, 10) px, centre at
    cosine 42 / hypot(42, 50) = 0.64 of the tilt), a ball H below the stop (gap 5 px) last seen
    at frame 5: hidden since (in a holder), its last box stale."""
    frames = np.arange(61)
    x = np.interp(frames, [0, 10, 20, 39, 49, 60], [100, 100, 300, 300, 100, 100])
    mover = np.stack([x - 20, np.full(61, 80.0), x + 20, np.full(61, 120.0)], axis=1)
    tilt = (frames >= 25) & (frames <= 33)
    mover[tilt, 2] += 14.0 * np.sin(np.pi * (frames[tilt] - 25) / 8)
    views = {1: make_view(1, frames, mover),
             2: make_view(2, frames, [330.0, 80.0, 370.0, 120.0], classes={"cup": 1.0}),
             3: make_view(3, frames, [322.0, 30.0, 362.0, 70.0], classes={"cup": 1.0}),
             5: make_view(5, frames, [280.0, 125.0, 300.0, 145.0], seen=frames <= 5,
                          classes={"ball": 1.0})}
    seg = Segment(track=1, start=10, end=49, kind="move", displacement=0.0, path=400.0,
                  reversals=1, aspect_change=0.0, size=40.0)
    return views, seg


def test_a_stop_pours_into_the_object_its_tilt_points_at_most_and_not_into_a_hidden_one(
        make_view):
    views, seg = _stop_scene(make_view)
    pp = PluralParams()
    st = stops(seg, views, FPS, pp)
    assert st is not None
    # H, unseen from frame 6 on (the stop is 20-39, padded by rest_s 5 frames), is not beside
    assert set(st) == {2, 3}
    # beside the mover at all 20 frames of the stop; R aimed at (cosine 1): chance 1, the
    # tilt's ratio 0.7 / 0.05; U in the cone but less aimed at: lean_miss of its dwell chance
    assert st[2] == pytest.approx((1.0, 20, 39, 14.0), rel=1e-12)
    assert st[3] == pytest.approx((0.05 * (1 - math.exp(-20 / 10)), 20, 39, 1.0), rel=1e-12)
    # without the tilt's reading (a verb that does not tilt) both are candidates, H still not
    plain = stops(seg, views, FPS, pp, tilting=False)
    assert set(plain) == {2, 3}
    for k in (2, 3):
        assert plain[k] == pytest.approx((1 - math.exp(-2.0), 20, 39, 1.0), rel=1e-12)


def test_a_partner_hidden_for_good_before_a_move_began_is_no_partner_of_it(make_view):
    from dataclasses import replace

    from g2tr_belief.plural import _seen_partners

    # a medicine (2) last seen at frame 108 inside the cup (3); the next one carried onto the
    # cup from frame 126: the extraction read the stale box as covered (0.69) beside the cup
    views = {2: make_view(2, np.arange(109), [292.0, 30.0, 332.0, 84.0]),
             3: make_view(3, np.arange(172), [276.0, 20.0, 348.0, 94.0])}
    seg = Segment(track=6, start=126, end=150, kind="move", displacement=300.0, path=300.0,
                  reversals=0, aspect_change=0.0, size=48.0, partners={2: 0.69, 3: 0.31},
                  partner_kind="covered")
    # 108 < 126 - partner_window_s 1 s (10 frames): dropped, the cup's weight renormalised
    out = _seen_partners(seg, views, FPS)
    assert out.partners == {3: 1.0} and out.partner_kind == "covered"
    # last seen at 116 = 126 - 10: kept
    views[2] = make_view(2, np.arange(117), [292.0, 30.0, 332.0, 84.0])
    assert _seen_partners(seg, views, FPS) is seg
    # every partner hidden before: beside none
    alone = replace(seg, partners={2: 1.0})
    views[2] = make_view(2, np.arange(109), [292.0, 30.0, 332.0, 84.0])
    assert _seen_partners(alone, views, FPS) == replace(seg, partners={}, partner_kind="beside")
