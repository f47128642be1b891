"""interaction: segments from hand-made tracks with known motion, verb likelihoods and role
distributions from the verb table (g2tr_belief/data/verbs.json), every value worked by hand."""

import json
import math

import numpy as np
import pytest

from g2tr_belief.history import TrackView
from g2tr_belief.interaction import (
    Segment,
    extract_segments,
    hand_factor,
    rest_factor,
    role_distribution,
    segment_shape,
    shape_likelihood,
    verb_likelihood,
)
from g2tr_belief.verbs import DEFAULT_PATH, default_table, load_verb_table

FPS = 10.0


def track(tid, centres, frames, size=20.0, cls=None):
    """A track seen at ``frames`` with square boxes of side ``size`` around ``centres``."""
    c = np.asarray(centres, dtype=np.float64)
    h = size / 2
    boxes = np.stack([c[:, 0] - h, c[:, 1] - h, c[:, 0] + h, c[:, 1] + h], axis=1)
    f = np.asarray(frames, dtype=np.int64)
    return TrackView(id=tid, frames=f, boxes=boxes, seen=np.ones(len(f), dtype=bool),
                     class_logp={} if cls is None else {cls: 0.0})


def carried_right():
    """Track 0 stands at x=100 until frame 10, moves 10 px a frame to x=200 at frame 20 and
    stands there to frame 39; track 1 stands at x=240 (a 20 px gap to the end box)."""
    f = np.arange(40)
    x = np.clip(100 + 10 * (f - 10), 100, 200)
    a = track(0, np.stack([x, np.full(40, 100)], axis=1), f)
    b = track(1, np.tile([240.0, 100.0], (40, 1)), f)
    return a, b


def test_a_carry_is_one_move_segment_with_its_window_and_partner():
    a, b = carried_right()
    (s,) = extract_segments([a, b], 40, FPS)
    # window 5 frames, threshold max(6 px, 0.25 * 20 px) = 6 px: |x(i+5) - x(i-5)| > 6 for
    # i = 6 .. 24, so the interval runs from t[lo[6]] = 1 to t[hi[24]] = 29
    assert (s.track, s.kind, s.start, s.end) == (0, "move", 1, 29)
    assert s.displacement == pytest.approx(100.0) and s.path == pytest.approx(100.0)
    assert s.reversals == 0 and s.size == pytest.approx(20.0)
    # at the far point (frame 20, box [190, 90, 210, 110]) track 1 is 20 px away, scale
    # max(0.5 * 20, 5) = 10: weight exp(-2), the only partner, normalised to 1
    assert s.partner_kind == "beside" and s.partners == {1: pytest.approx(1.0)}
    assert s.hand is None and s.end_visible is None


def test_a_track_that_vanishes_inside_a_cup_is_a_vanish_into_it():
    ball = track(0, np.tile([100.0, 100.0], (20, 1)), np.arange(20))
    cup = track(1, np.tile([100.0, 100.0], (40, 1)), np.arange(40), size=40.0, cls="cup")
    (s,) = extract_segments([ball, cup], 40, FPS)
    # last seen at 19 < 39 - 6 (edge margin 0.6 s): vanish from 19 to min(19 + 6, 39)
    assert (s.track, s.kind, s.start, s.end) == (0, "vanish", 19, 25)
    assert s.partner_kind == "into" and s.partners == {1: 1.0}
    # without a whole-image detector the end of a track says nothing: no segment
    assert extract_segments([ball, cup], 40, FPS, presence_known=False) == []


def test_hands_and_arrivals_fill_hand_and_end_visible():
    a, b = carried_right()
    # a hand box touching track 0's box at frame 10 ([90, 90, 110, 110]): gap 0, exp(0) = 1
    hands = {10: np.array([[110.0, 90.0, 130.0, 110.0]])}
    (s,) = extract_segments([a, b], 40, FPS, hands=hands, arrivals={})
    assert s.hand == 1.0 and s.end_visible is False


def seg(**kw):
    base = dict(track=0, start=0, end=10, kind="move", size=20.0)
    base.update(kw)
    return Segment(**base)


@pytest.mark.parametrize("s, shape", [
    (seg(displacement=100.0, path=100.0), "moved"),
    (seg(displacement=5.0, path=100.0, reversals=1), "returned"),
    (seg(displacement=5.0, path=100.0, reversals=2), "rubbed"),
    (seg(displacement=2.0, aspect_change=0.5), "rotated"),
    (seg(kind="appear"), "appear"),
    (seg(kind="vanish"), "vanish"),
    (seg(displacement=5.0, path=20.0), None),  # moved less than half its size: no shape
])
def test_segment_shapes_by_the_table_thresholds(s, shape):
    # moved: displacement > 0.5 * 20 = 10; returned: path > 30 and displacement < path / 2;
    # rubbed: returned with >= 2 reversals; rotated: |dlog aspect| > 0.2, displacement < 10
    assert segment_shape(s) == shape


MOVED = seg(displacement=100.0, path=100.0)
RUBBED = seg(displacement=5.0, path=100.0, reversals=3)
RETURNED = seg(displacement=5.0, path=100.0, reversals=1)
ROTATED = seg(displacement=2.0, aspect_change=0.5)


@pytest.mark.parametrize("s, verb, expected", [
    (MOVED, "move", 1.0), (MOVED, "wipe", 0.15), (MOVED, "pour", 0.15), (MOVED, "drop", 1.0),
    (MOVED, "put_in", 0.15), (MOVED, "cover", 0.15), (MOVED, "stack", 0.15),
    (MOVED, "not_a_verb", 0.5),
    (RUBBED, "wipe", 1.0), (RUBBED, "pour", 0.15), (RUBBED, "move", 0.05),
    (RETURNED, "pour", 1.0), (RETURNED, "wipe", 0.5), (RETURNED, "move", 0.15),
    (ROTATED, "rotate", 1.0), (ROTATED, "pour", 0.5), (ROTATED, "wipe", 0.05),
    (seg(kind="appear"), "place", 1.0), (seg(kind="appear"), "move", 0.5),
    (seg(kind="appear"), "replace", 0.5),
    (seg(kind="appear", partner_kind="replaced", partners={3: 1.0}), "replace", 1.0),
    (seg(kind="vanish", partners={3: 1.0}, partner_kind="into"), "put_in", 1.0),
    (seg(kind="vanish"), "put_in", 0.15), (seg(kind="vanish"), "drop", 0.05),
    (seg(displacement=100.0, path=100.0, partner_kind="under", partners={3: 1.0}), "put_in", 0.5),
    (seg(displacement=100.0, path=100.0, partner_kind="under", partners={3: 1.0}), "stack", 1.0),
    (seg(displacement=100.0, path=100.0, partner_kind="covered", partners={3: 1.0}), "cover", 1.0),
])
def test_verb_likelihoods_from_the_table(s, verb, expected):
    assert verb_likelihood(s, verb) == expected
    assert shape_likelihood(s, verb) == expected


def test_hand_and_rest_factors_multiply_the_shape():
    assert verb_likelihood(MOVED, None) == 1.0
    # a hand half as close: 0.1 + 0.9 * 0.5 = 0.55
    half = seg(displacement=100.0, path=100.0, hand=0.5)
    assert hand_factor(half) == pytest.approx(0.55, abs=1e-15)
    assert verb_likelihood(half, "move") == pytest.approx(0.55, abs=1e-15)
    # not seen at the end: 0.3 for a verb that leaves it in view (place), 1 for one that
    # need not (hold)
    hidden = seg(displacement=100.0, path=100.0, end_visible=False)
    assert rest_factor(hidden, "place") == 0.3 and rest_factor(hidden, "hold") == 1.0
    assert verb_likelihood(hidden, "place") == 0.3
    # the product is floored: no hand (0.1) x hidden (0.3) x wipe on a move (0.15) = 0.0045
    both = seg(displacement=100.0, path=100.0, end_visible=False, hand=0.0)
    assert verb_likelihood(both, "wipe") == 0.05
    assert verb_likelihood(both, "wipe", floor=0.001) == pytest.approx(0.1 * 0.3 * 0.15)


def test_role_distributions_from_the_table():
    pour = seg(displacement=5.0, path=100.0, partners={1: 0.75, 2: 0.25}, partner_kind="beside")
    assert role_distribution(pour, "move", "object") == {0: 1.0}
    # the partners with 1 - eps = 0.98 of the mass, the acted-on track eps = 0.02
    d = role_distribution(pour, "pour", "target")
    assert d == {1: pytest.approx(0.735), 2: pytest.approx(0.245), 0: pytest.approx(0.02)}
    # replace takes only a "replaced" partner: none fits, and replace has no handled receiver
    assert role_distribution(pour, "replace", "target") == {}
    # pour without a fitting partner: the handled track may be the receiver, weight 0.2
    under = seg(partners={1: 1.0}, partner_kind="under")
    assert role_distribution(under, "pour", "target") == {0: 0.2}
    # cover seen from the covered object's vanish: the coverer is the object, it the target
    covered = seg(kind="vanish", partners={5: 1.0}, partner_kind="into")
    assert role_distribution(covered, "cover", "object") == {5: 0.98, 0: 0.02}
    assert role_distribution(covered, "cover", "target") == {5: 0.98, 0: 0.02}
    assert role_distribution(seg(kind="vanish"), "cover", "target") == {0: 1.0}
    assert role_distribution(covered, "cover", "object", eps=0.1) == {5: 0.9, 0: 0.1}


def test_the_table_has_a_reason_for_every_number_and_every_verb():
    d = json.loads(DEFAULT_PATH.read_text())
    for sec in ("levels", "factors", "roles"):
        for name, item in d[sec].items():
            assert item["reason"], (sec, name)
    for name, item in d["shapes"].items():
        if name != "order":
            assert item["reason"] and item["unit"], name
    for verb, row in d["verbs"].items():
        assert row["reason"], verb
    t = default_table()
    assert t.levels == {"hi": 1.0, "mid": 0.5, "lo": 0.15}
    assert t.row("no such verb") is t.default


def test_an_overridden_table_changes_the_likelihood(tmp_path):
    d = json.loads(DEFAULT_PATH.read_text())
    d["levels"]["lo"]["value"] = 0.2
    d["verbs"]["wipe"]["shapes"]["moved"] = "mid"
    p = tmp_path / "verbs.json"
    p.write_text(json.dumps(d))
    t = load_verb_table(p)
    assert verb_likelihood(MOVED, "wipe", table=t) == 0.5
    assert verb_likelihood(MOVED, "pour", table=t) == 0.2
    assert verb_likelihood(MOVED, "wipe") == 0.15  # the shipped table is untouched
    d["verbs"]["wipe"]["shapes"]["moved"] = "high"
    p.write_text(json.dumps(d))
    with pytest.raises(ValueError, match=r"verbs\.wipe\.shapes\.moved: unknown level 'high'"):
        load_verb_table(p)
    p.write_text("{")
    with pytest.raises(ValueError, match=r"verbs\.json: not valid JSON"):
        load_verb_table(p)
    del d["relations"]["near"]
    d["verbs"]["wipe"]["shapes"]["moved"] = "mid"
    p.write_text(json.dumps(d))
    with pytest.raises(ValueError, match=r"verbs\.json\.relations: missing field 'near'"):
        load_verb_table(p)
    d["format"] = "g2tr-verb-table/2"
    p.write_text(json.dumps(d))
    with pytest.raises(ValueError, match=r"version 2 is newer than this reader"):
        load_verb_table(p)


def test_reversals_of_a_rubbing_track():
    # back and forth 60 px, four legs: three turns of at least 0.2 * 20 px
    f = np.arange(50)
    legs = np.concatenate([np.linspace(100, 160, 11)[:-1], np.linspace(160, 100, 11)[:-1],
                           np.linspace(100, 160, 11)[:-1], np.linspace(160, 100, 11)[:-1],
                           np.full(10, 100.0)])
    a = track(0, np.stack([legs, np.full(50, 100)], axis=1), f)
    (s,) = extract_segments([a], 50, FPS)
    assert s.reversals == 3
    assert segment_shape(s) == "rubbed"
    assert verb_likelihood(s, "wipe") == 1.0
    assert math.isclose(verb_likelihood(s, "pour"), 0.15)
