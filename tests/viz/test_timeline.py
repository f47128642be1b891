"""The replay: causal per-frame holders, prefix logs and posteriors."""

from __future__ import annotations

import numpy as np
import pytest

from g2tr_belief import Belief
from g2tr_belief.observations import Detections, EventTime
from g2tr_belief.viz.timeline import checkpoint_frames, prefix_log

from .conftest import LAST_BALL, N


def test_checkpoint_frames_closed_form() -> None:
    assert checkpoint_frames(10, 4) == (0, 3, 6, 9)
    assert checkpoint_frames(40, 5) == (0, 10, 20, 29, 39)
    assert checkpoint_frames(5, 1) == (4,)
    assert checkpoint_frames(3, 10) == (0, 1, 2)
    with pytest.raises(ValueError, match="checkpoints"):
        checkpoint_frames(10, 0)
    with pytest.raises(ValueError, match="n_frames"):
        checkpoint_frames(0, 3)


def test_prefix_log_keeps_frame_free_and_cuts_at_frame(tiny) -> None:  # type: ignore[no-untyped-def]
    log = tiny[0]
    p = prefix_log(log, 20)
    assert p.video.n_frames == 21
    frames = [r.frame for r in p.records if isinstance(r, Detections)]
    assert frames == list(range(21))
    assert sum(isinstance(r, EventTime) for r in p.records) == 1


def test_every_frame_stepped_and_ball_handed_to_cup(tiny_timeline) -> None:  # type: ignore[no-untyped-def]
    tl = tiny_timeline
    # a track counts from its second sighting, so the first state is at frame 1
    assert [s.frame for s in tl.states] == list(range(1, N))
    assert tl.state_at(0) is None
    ball = next(k for k, tv in tl.tracks.items() if tv.top_class == "ball")
    cup = next(k for k, tv in tl.tracks.items() if tv.top_class == "cup")
    # seen: nobody hidden; from the first frame the ball is missed, it is held by the cup
    assert tl.state_at(LAST_BALL).holders == {}
    for f in (LAST_BALL + 1, 25, N - 1):
        st = tl.state_at(f)
        assert set(st.holders) == {ball}
        hb = st.holders[ball]
        assert hb.hypotheses[0].holder == cup
        assert sum(h.p for h in hb.hypotheses) == pytest.approx(1.0, abs=1e-12)
        assert st.carriers(ball)[cup] == pytest.approx(hb.p(cup), abs=1e-12)
    # the hand-over hardens while the cup carries it away
    assert tl.state_at(N - 1).holders[ball].p(cup) > tl.state_at(LAST_BALL + 1).holders[ball].p(cup)


def test_holders_at_a_frame_equal_a_belief_stopped_there(tiny) -> None:  # type: ignore[no-untyped-def]
    from g2tr_belief.viz.timeline import replay

    log = tiny[0]
    tl = replay(log, "Give me the ball", checkpoints=2)
    for f in (LAST_BALL + 3, 27):
        stopped = Belief.from_log(prefix_log(log, f))
        stopped.advance()
        expect = stopped.holders()
        assert expect  # the ball is hidden at both frames
        got = tl.state_at(f).holders
        assert set(got) == set(expect)
        for k in expect:
            assert [(h.holder, h.kind) for h in got[k].hypotheses] == \
                [(h.holder, h.kind) for h in expect[k].hypotheses]
            np.testing.assert_allclose([h.p for h in got[k].hypotheses],
                                       [h.p for h in expect[k].hypotheses], rtol=0, atol=1e-12)


def test_final_and_prefix_posteriors(tiny, tiny_timeline) -> None:  # type: ignore[no-untyped-def]
    tl = tiny_timeline
    direct = Belief.from_log(tiny[0]).posterior("Give me the ball")
    assert tl.checkpoints == (0, 10, 20, 29, 39)
    assert tl.prefix[-1] is tl.final
    assert [c.to_dict() for c in tl.final.candidates] == [c.to_dict() for c in direct.candidates]
    # at frame 10 the ball is in view: its own box answers
    early = tl.posterior_at(12)
    assert early is tl.prefix[1]
    assert early.candidates[0].box == pytest.approx((70.0, 150.0, 90.0, 170.0))
    frames, ident = tl.identity_over_time()
    assert frames.tolist() == [0, 10, 20, 29, 39]
    ball = next(k for k, tv in tl.tracks.items() if tv.top_class == "ball")
    assert ident[ball][1:] == pytest.approx([p.target_p[ball] for p in tl.prefix[1:]])
    _, carr = tl.carrier_over_time()
    for i, p in enumerate(tl.prefix):
        assert sum(v[i] for v in carr.values()) == pytest.approx(sum(c.p for c in p.candidates))
