"""The particle set switched on where the factored holders are ambiguous (lookalikes.py): a ball
under one of two look-alike cups whose tracks swapped at a crossing."""

from __future__ import annotations

import math

import numpy as np

from g2tr_belief.containment import CARRIED_UNSEEN, Holder, HolderBelief
from g2tr_belief.lookalikes import LookalikeParams, lookalike_group, resolve_holders
from g2tr_belief.tracking.particles import ParticleParams

DT = 3


def _box(cx: float, cy: float, s: float) -> list[float]:
    return [cx - s / 2, cy - s / 2, cx + s / 2, cy + s / 2]


def _game(tracker_swaps: bool):
    """Cup A at x=160 covers the ball at frame 9; A and B (x=320) swap places along arcs from
    frame 12 to 27 (every 3rd frame a detector frame). The tracker's views follow the cups, or
    (``tracker_swaps``) trade them at the crossing (frame 21)."""
    frames = np.arange(0, 40, DT)
    a, b = [], []
    for f in frames:
        u = min(max((f - 12) / 15.0, 0.0), 1.0)
        arc = 25.0 * math.sin(math.pi * u)
        a.append(_box(160 + 160 * u, 240 - arc, 70))
        b.append(_box(320 - 160 * u, 240 + arc, 70))
    a, b = np.array(a), np.array(b)
    ball_f = frames[frames <= 9]
    ball = np.array([_box(160, 240, 30)] * len(ball_f))
    frame_boxes = {int(f): np.vstack([a[i], b[i]] + ([ball[i]] if f <= 9 else []))
                   for i, f in enumerate(frames)}
    ta, tb = a.copy(), b.copy()
    if tracker_swaps:
        cut = frames >= 21
        ta[cut], tb[cut] = b[cut], a[cut]
    return frames, ta, tb, ball_f, ball, frame_boxes


def _views(make_view, tracker_swaps: bool):
    frames, ta, tb, ball_f, ball, fb = _game(tracker_swaps)
    cup = {"cup": 0.95}
    A = make_view(1, frames, ta, classes=cup, colors={"red": 1.0})
    B = make_view(2, frames, tb, classes=cup, colors={"red": 1.0})
    ball_v = make_view(3, ball_f, ball, classes={"ball": 0.95}, colors={"yellow": 1.0})
    hb = HolderBelief(track=3, hypotheses=(Holder(1, 0.9), Holder("gone", 0.05),
                                           Holder("in_place", 0.05)), since=9)
    return [A, B, ball_v], {3: hb}, fb, frames


def test_lookalike_group_is_the_holders_and_their_twins(make_view) -> None:
    tracks, _, _, _ = _views(make_view, False)
    assert lookalike_group([1], tracks, after=9) == [1, 2]


def test_particles_follow_the_cup_when_the_tracker_swapped(make_view) -> None:
    tracks, holders, fb, frames = _views(make_view, tracker_swaps=True)
    pp = ParticleParams(p_switch=0.01, p_lost=0.02)
    out = resolve_holders(tracks, holders, fb, frames.tolist(), int(frames[-1]),
                          particle_params=pp, params=LookalikeParams(enabled=True, n_particles=1024))
    hb = out[3]
    assert hb.source == "particles"
    # the factored belief said "in track 1"; the cup that hid the ball ends as track 2
    assert hb.p(2) > 0.75 and hb.p(1) < 0.2
    assert math.isclose(sum(h.p for h in hb.hypotheses), 1.0, abs_tol=1e-9)
    assert hb.p("gone") == 0.05 and hb.p("in_place") == 0.05  # the other hypotheses keep theirs
    assert any(k.startswith("particle set over t1, t2") for k in hb.log_evidence)


def test_factored_belief_kept_where_nothing_is_ambiguous(make_view) -> None:
    tracks, holders, fb, frames = _views(make_view, tracker_swaps=False)
    far = [tracks[0], tracks[2]]  # no look-alike twin: nothing to confuse
    out = resolve_holders(far, holders, fb, frames.tolist(), int(frames[-1]),
                          particle_params=ParticleParams(),
                          params=LookalikeParams(enabled=True))
    assert out[3] is holders[3] and out[3].source == "factored"
    off = resolve_holders(tracks, holders, fb, frames.tolist(), int(frames[-1]),
                          particle_params=ParticleParams(), params=LookalikeParams(enabled=False))
    assert off[3] is holders[3]
    assert LookalikeParams().enabled  # on by default


def test_an_object_carried_off_unseen_keeps_the_factored_split(make_view) -> None:
    # the same swap, but the ball was carried off unseen: the factored belief split it between
    # the cups in view, and the particles' model (the ball stays where it was last seen until a
    # cup comes over it) has nothing to say about which one it was carried into
    tracks, _, fb, frames = _views(make_view, tracker_swaps=True)
    hb = HolderBelief(track=3, hypotheses=(Holder(1, 0.4), Holder(2, 0.4), Holder("gone", 0.2)),
                      since=9, log_evidence={CARRIED_UNSEEN: 2.0})
    out = resolve_holders(tracks, {3: hb}, fb, frames.tolist(), int(frames[-1]),
                          particle_params=ParticleParams(p_switch=0.01, p_lost=0.02),
                          params=LookalikeParams(enabled=True, n_particles=256))
    assert out[3] is hb and out[3].source == "factored"
    # the same split without that evidence is several holders: the particles decide
    plain = HolderBelief(track=3, hypotheses=hb.hypotheses, since=9)
    out = resolve_holders(tracks, {3: plain}, fb, frames.tolist(), int(frames[-1]),
                          particle_params=ParticleParams(p_switch=0.01, p_lost=0.02),
                          params=LookalikeParams(enabled=True, n_particles=256))
    assert out[3].source == "particles"
