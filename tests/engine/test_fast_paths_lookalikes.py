"""The particle set's bounds (lookalikes.py) against the code they replace: the look-alikes that
came close, found for every later frame at once, give the old frame-by-frame loop's answer;
where every look-alike is linked to the holders and the stretch is within ``max_steps``, the
holders are those of the old :func:`resolve_holders`, number for number; a far look-alike is left
out, and a long stretch is stepped at every ``k``-th frame."""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import replace

import numpy as np
import pytest

from g2tr_belief.containment import CARRIED_UNSEEN, Holder, HolderBelief
from g2tr_belief.geometry import box_centre, box_size
from g2tr_belief.history import TrackView
from g2tr_belief.lookalikes import (
    LookalikeParams,
    _came_close,
    _close_pairs,
    _frame_detections,
    _steps,
    default_device,
    lookalike_group,
    resolve_holders,
)
from g2tr_belief.tracking.particles import ParticleParams

DT = 3


# ------------------------------------------------------------------ the replaced code
def _came_close_loop(group: Sequence[TrackView], frames: np.ndarray, gate: float) -> bool:
    """``_came_close`` before: a Python loop over the frames."""
    for f in frames:
        seen = [tv.box_at(int(f)) for tv in group if tv.seen_near(int(f), 0)]
        boxes = np.array([b for b in seen if b is not None]).reshape(-1, 4)
        if len(boxes) < 2:
            continue
        c, s = box_centre(boxes), box_size(boxes)
        size = np.sqrt(np.maximum(s[:, 0] * s[:, 1], 1.0))
        d = np.linalg.norm(c[:, None, :] - c[None, :, :], axis=-1)
        lim = gate * 0.5 * (size[:, None] + size[None, :])
        iu = np.triu_indices(len(boxes), 1)
        if np.any(d[iu] < lim[iu]):
            return True
    return False


def _resolve_holders_before(tracks, holders, frame_boxes, dense_frames, end_frame, *,
                            particle_params, params=None) -> dict[int, HolderBelief]:
    """:func:`resolve_holders` before the bounds: every look-alike, every later frame."""
    import torch

    from g2tr_belief.tracking.particles import ParticleSet
    lp = params or LookalikeParams()
    out = dict(holders)
    by_id = {tv.id: tv for tv in tracks}
    dense = np.asarray(dense_frames, dtype=np.int64)
    dev = default_device()
    for h, hb in holders.items():
        inside = [x for x in hb.hypotheses if x.kind == "in" and isinstance(x.holder, int)
                  and x.holder in by_id]
        if not inside or h not in by_id or CARRIED_UNSEEN in hb.log_evidence:
            continue
        cand = [int(x.holder) for x in inside if x.p > 0.01]
        if not cand:
            continue
        t0 = hb.since
        group = [by_id[k] for k in lookalike_group(cand, tracks, t0)]
        later = dense[(dense > t0) & (dense <= end_frame)]
        several = sum(x.p >= lp.second_holder for x in inside) >= 2
        close = len(group) >= 2 and _came_close_loop(group, later, lp.close_gate)
        if not (several or close):
            continue
        start = [tv for tv in group if tv.box_at(t0) is not None and tv.first_seen <= t0]
        ends = [tv for tv in group if tv.seen_near(end_frame, 0) or tv.last_seen >= end_frame
                or tv.id in cand]
        if not start or not ends:
            continue
        objs = start + [by_id[h]]
        boxes0 = np.array([tv.box_at(t0) for tv in objs], dtype=np.float64)
        g = torch.Generator(device=dev).manual_seed(lp.seed)
        pp = replace(particle_params, n_particles=lp.n_particles)
        ps = ParticleSet(boxes0, g, pp, groups=[0] * len(start) + [1],
                         containers=[True] * len(start) + [False])
        related = group + [by_id[h]]
        prev = t0
        for f in later:
            Z = _frame_detections(int(f), frame_boxes, related, lp.match_iou)
            ps.step(Z, float(f - prev))
            prev = int(f)
        end_boxes = np.array([tv.box_at(end_frame) for tv in ends], dtype=np.float64)
        matched = ps.match_p(end_boxes)[-1][:-1]
        if matched.sum() <= 0:
            continue
        m_in = sum(x.p for x in inside)
        rest = [x for x in hb.hypotheses if x not in inside]
        new_in = [Holder(ends[i].id, float(m_in * matched[i] / matched.sum()))
                  for i in range(len(ends)) if matched[i] > 0]
        ev = dict(hb.log_evidence)
        ev[f"particle set over t{', t'.join(str(tv.id) for tv in start)} "
           f"({'several holders' if several else 'look-alikes came close'})"] = float(ps.n)
        out[h] = HolderBelief(track=h, hypotheses=tuple(sorted(rest + new_in, key=lambda x: -x.p)),
                              since=t0, log_evidence=ev, source="particles")
    return out


# ------------------------------------------------------------------ scenes
def _box(cx: float, cy: float, s: float) -> list[float]:
    return [cx - s / 2, cy - s / 2, cx + s / 2, cy + s / 2]


def _game(make_view, far_cup: bool = False, n: int = 40, span: float = 160.0):
    """Cup A (x=160) covers the ball at frame 9; A and B (x=320) swap places along arcs from frame
    12 to 27, the tracker trading them at the crossing; every ``DT``-th frame a detector frame.
    ``far_cup``: a third look-alike at the image's far corner, never near the others. ``span``:
    the distance between the cups' places (px)."""
    frames = np.arange(0, n, DT)
    a, b = [], []
    for f in frames:
        u = min(max((f - 12) / 15.0, 0.0), 1.0)
        arc = 25.0 * math.sin(math.pi * u)
        a.append(_box(160 + span * u, 240 - arc, 70))
        b.append(_box(160 + span - span * u, 240 + arc, 70))
    a, b = np.array(a), np.array(b)
    c = np.array([_box(600, 60, 70)] * len(frames))
    ball_f = frames[frames <= 9]
    ball = np.array([_box(160, 240, 30)] * len(ball_f))
    fb = {int(f): np.vstack([a[i], b[i]] + ([c[i]] if far_cup else [])
                            + ([ball[i]] if f <= 9 else []))
          for i, f in enumerate(frames)}
    cut = frames >= 21
    ta, tb = a.copy(), b.copy()
    ta[cut], tb[cut] = b[cut], a[cut]
    cup = {"cup": 0.95}
    views = [make_view(1, frames, ta, classes=cup, colors={"red": 1.0}),
             make_view(2, frames, tb, classes=cup, colors={"red": 1.0}),
             make_view(3, ball_f, ball, classes={"ball": 0.95}, colors={"yellow": 1.0})]
    if far_cup:
        views.append(make_view(4, frames, c, classes=cup, colors={"red": 1.0}))
    hb = HolderBelief(track=3, hypotheses=(Holder(1, 0.9), Holder("gone", 0.05),
                                           Holder("in_place", 0.05)), since=9)
    return views, {3: hb}, fb, frames


def _same(a: Mapping[int, HolderBelief], b: Mapping[int, HolderBelief]) -> None:
    assert a.keys() == b.keys()
    for k in a:
        assert a[k].source == b[k].source and a[k].since == b[k].since
        assert [(x.kind, x.holder, x.p) for x in a[k].hypotheses] == \
            [(x.kind, x.holder, x.p) for x in b[k].hypotheses]
        assert dict(a[k].log_evidence) == dict(b[k].log_evidence)


# ------------------------------------------------------------------ tests
@pytest.mark.parametrize("seed", range(8))
def test_close_pairs_give_the_loops_answer(make_view, seed: int) -> None:
    rng = np.random.default_rng(seed)
    K = int(rng.integers(1, 7))
    frames = np.arange(0, 60)
    group = []
    for k in range(K):
        fr = np.sort(rng.choice(frames, size=int(rng.integers(1, 60)), replace=False))
        c = rng.uniform(0, 400, size=(len(fr), 2))
        s = rng.uniform(0.5, 60, size=(len(fr), 2))
        boxes = np.concatenate([c - s / 2, c + s / 2], axis=1)
        seen = rng.random(len(fr)) < 0.7
        group.append(make_view(k, fr, boxes, seen=seen, classes={"cup": 0.9}))
    later = np.sort(rng.choice(frames, size=int(rng.integers(0, 60)), replace=False))
    for gate in (0.5, 2.5, 6.0):
        close, linked, event = _close_pairs(group, later, gate)
        assert bool(close.any()) == _came_close_loop(group, later, gate)
        assert _came_close(group, later, gate) == _came_close_loop(group, later, gate)
        assert (close == close.T).all() and not close.diagonal().any() and not linked.any()
        # the frames of a close pair
        assert event.tolist() == [_came_close_loop(group, later[j:j + 1], gate)
                                  for j in range(len(later))]
        # a pair is close exactly when the loop finds the two of them close
        for i in range(K):
            for j in range(i + 1, K):
                assert close[i, j] == _came_close_loop([group[i], group[j]], later, gate)


def test_links_follow_close_pairs_in_time_order(make_view) -> None:
    # 0 is the holder; 1 comes near 0 at frame 5, 2 near 1 at frame 8 (after 1 joined), 3 near
    # 2 at frame 2 only (before 2 joined), 4 near the hidden object's last box at frame 6
    f = np.arange(10)

    def view(k, at):  # at: frame -> box
        return make_view(k, f, np.array([at.get(int(i), _box(100 * k + 2000, 2000, 20))
                                         for i in f]), classes={"cup": 0.9})
    group = [view(0, {5: _box(0, 0, 20)}), view(1, {5: _box(10, 0, 20), 8: _box(500, 0, 20)}),
             view(2, {8: _box(510, 0, 20), 2: _box(800, 0, 20)}), view(3, {2: _box(810, 0, 20)}),
             view(4, {6: _box(300, 300, 20)})]
    _, linked, event = _close_pairs(group, f, 2.5, box=np.array(_box(305, 300, 20)),
                             seeds=np.array([True, False, False, False, False]))
    assert linked.tolist() == [True, True, True, False, True]
    assert np.flatnonzero(event).tolist() == [2, 5, 6, 8]


def test_steps_every_kth_from_the_last() -> None:
    fr = np.arange(10, 1000, 3)
    assert _steps(fr, 900) is fr
    for most in (1, 7, 100, 329, 330, 331):
        s = _steps(fr, most)
        assert len(s) <= most and s[-1] == fr[-1] and (np.diff(s) > 0).all()
        if most == 1:
            assert s.tolist() == [fr[-1]]
            continue
        k = -(-(len(fr) - 1) // (most - 1))  # the last, then every k-th of the others
        assert np.array_equal(s, np.append(fr[len(fr) - 2::-k][::-1], fr[-1]))
    # the event frames and 5 either side are kept, the others spread over what is left
    ev = np.zeros(len(fr), dtype=bool)
    ev[[3, 100, 101]] = True
    s = _steps(fr, 40, ev)
    assert len(s) <= 40 and s[-1] == fr[-1]
    assert set(fr[list(range(0, 9)) + list(range(95, 107))].tolist()) <= set(s.tolist())
    k = -(-len(fr) // 20)  # the events over the budget: every k-th of all
    assert np.array_equal(_steps(fr, 20, ev), fr[::-1][::k][::-1])


@pytest.mark.parametrize("n_particles", [64, 256])
def test_resolve_holders_as_before_where_every_lookalike_is_linked(make_view,
                                                                   n_particles: int) -> None:
    tracks, holders, fb, frames = _game(make_view)
    pp = ParticleParams(p_switch=0.01, p_lost=0.02)
    lp = LookalikeParams(enabled=True, n_particles=n_particles)
    new = resolve_holders(tracks, holders, fb, frames.tolist(), int(frames[-1]),
                          particle_params=pp, params=lp)
    old = _resolve_holders_before(tracks, holders, fb, frames.tolist(), int(frames[-1]),
                                  particle_params=pp, params=lp)
    assert new[3].source == "particles"
    _same(new, old)
    # several holders, and a holder the hidden object never came near
    two = {3: replace(holders[3], hypotheses=(Holder(1, 0.5), Holder(2, 0.4), Holder("gone", 0.1)))}
    _same(resolve_holders(tracks, two, fb, frames.tolist(), int(frames[-1]), particle_params=pp,
                          params=lp),
          _resolve_holders_before(tracks, two, fb, frames.tolist(), int(frames[-1]),
                                  particle_params=pp, params=lp))


def test_a_far_lookalike_is_left_out(make_view) -> None:
    tracks, holders, fb, frames = _game(make_view, far_cup=True)
    pp = ParticleParams(p_switch=0.01, p_lost=0.02)
    lp = LookalikeParams(enabled=True, n_particles=1024)
    assert lookalike_group([1], tracks, 9) == [1, 2, 4]
    new = resolve_holders(tracks, holders, fb, frames.tolist(), int(frames[-1]),
                          particle_params=pp, params=lp)[3]
    old = _resolve_holders_before(tracks, holders, fb, frames.tolist(), int(frames[-1]),
                                  particle_params=pp, params=lp)[3]
    assert any(k.startswith("particle set over t1, t2 (") for k in new.log_evidence)
    assert any(k.startswith("particle set over t1, t2, t4 (") for k in old.log_evidence)
    # the same answer: the cup that hid the ball ends as track 2, and the far cup takes none
    assert new.p(2) > 0.75 and old.p(2) > 0.75 and new.p(4) == 0.0
    assert abs(new.p(2) - old.p(2)) < 0.05


def test_a_long_stretch_is_stepped_within_max_steps(make_view) -> None:
    tracks, holders, fb, frames = _game(make_view, n=400, span=250.0)
    pp = ParticleParams(p_switch=0.01, p_lost=0.02)
    lp = LookalikeParams(enabled=True, n_particles=256)
    later = frames[frames > 9]
    assert len(later) > 60
    full = resolve_holders(tracks, holders, fb, frames.tolist(), int(frames[-1]),
                           particle_params=pp, params=lp)
    _same(full, _resolve_holders_before(tracks, holders, fb, frames.tolist(), int(frames[-1]),
                                        particle_params=pp, params=lp))
    steps = []
    import g2tr_belief.tracking.particles as particles
    step = particles.ParticleSet.step

    def spy(self, boxes, dt=1.0, *a, **k):
        steps.append(dt)
        return step(self, boxes, dt, *a, **k)
    particles.ParticleSet.step = spy
    try:
        short = resolve_holders(tracks, holders, fb, frames.tolist(), int(frames[-1]),
                                particle_params=pp, params=replace(lp, max_steps=60))[3]
    finally:
        particles.ParticleSet.step = step
    assert 0 < len(steps) <= 60 and sum(steps) == frames[-1] - 9
    assert short.source == "particles" and short.p(2) > 0.5
    with pytest.raises(ValueError, match="max_steps"):
        LookalikeParams(max_steps=0)


def _switch_children_before(self, ps: float) -> None:
    """``ParticleSet._switch_children`` before: a loop over every look-alike pair."""
    import torch
    p = self.params
    N, K = self.n, self.K
    free = self.holder == -1
    iu = torch.triu_indices(K, K, 1, device=self.device)
    a, b = iu[0], iu[1]
    same = (self.groups[a] == self.groups[b]) & (self.groups[a] >= 0)
    if not bool(same.any()):
        return
    a, b = a[same], b[same]
    c = self.x[..., :2]
    d = torch.linalg.vector_norm(c[:, a] - c[:, b], dim=-1)
    sz = self._sizes()
    gate = p.switch_gate * 0.5 * (sz[:, a] + sz[:, b])
    close = (d < gate) & free[:, a] & free[:, b]
    if not bool(close.any()):
        return
    probs = close.to(self.x.dtype) * ps
    stay = (1.0 - probs.sum(-1)).clamp(min=0.0)
    q = torch.cat([stay[:, None], probs], -1)
    q = q / q.sum(-1, keepdim=True)
    rows, slot = torch.nonzero(q > 0, as_tuple=True)
    expand = len(rows) <= p.max_children * N
    if not expand:
        cum = torch.cumsum(q, -1)
        slot = (cum < self._strata(1) * cum[:, -1:]).sum(-1).clamp(max=q.shape[1] - 1)
        rows = torch.arange(N, device=self.device)
    x, P = self.x[rows].clone(), self.P[rows].clone()
    for i in range(len(a)):
        sel = torch.nonzero(slot == i + 1)[:, 0]
        if len(sel):
            ia, ib = int(a[i]), int(b[i])
            x[sel, ia], x[sel, ib] = self.x[rows[sel], ib], self.x[rows[sel], ia]
            P[sel, ia], P[sel, ib] = self.P[rows[sel], ib], self.P[rows[sel], ia]
    self.x, self.P, self.holder = x, P, self.holder[rows]
    if expand:
        self.log_w = self.log_w[rows] + torch.log(q[rows, slot])


@pytest.mark.parametrize("max_children", [1, 2, 8])
def test_switch_children_as_the_loop_over_every_pair(max_children: int) -> None:
    import torch

    from g2tr_belief.tracking.particles import ParticleSet
    rng = np.random.default_rng(max_children)
    K = 12  # a crowd of look-alikes: many close pairs, a few switched in each particle
    c = rng.uniform(100, 220, size=(K, 2))
    boxes = np.concatenate([c - 15, c + 15], axis=1)
    pp = ParticleParams(n_particles=128, p_switch=0.2, p_lost=0.05, max_children=max_children)
    runs = []
    for switch in (ParticleSet._switch_children, _switch_children_before):
        ps = ParticleSet(boxes, torch.Generator().manual_seed(3), pp, groups=[0] * K,
                         containers=[True] * (K - 1) + [False])
        ParticleSet._switch_children, old = switch, ParticleSet._switch_children
        try:
            for t in range(6):
                z = boxes[:-1] + t
                ps.step(z, 1.0)
        finally:
            ParticleSet._switch_children = old
        runs.append((ps.x.clone(), ps.P.clone(), ps.holder.clone(), ps.log_w.clone()))
    for u, v in zip(*runs, strict=True):
        assert torch.equal(u, v)
