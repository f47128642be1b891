"""The simulated models answering on demand (models.ondemand.SimulatedAsker)."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from g2tr_belief.active import Choose, ClassOf, Detect, EventWhen, TrackFrom, ask_until
from g2tr_belief.observations import Choice, ClassAnswer, Detections, EventTime, Track
from models.cards import load_cards
from models.engine_cards import engine_cards
from models.ondemand import SimulatedAsker
from models.oracle import video_info
from models.truth import load_truth

FIXTURE = Path(__file__).parent / "data" / "fixture_scene"


def _asker(seed: int = 0, qi: int = 2) -> SimulatedAsker:
    return SimulatedAsker(load_truth(FIXTURE), qi, np.random.default_rng(seed))


def test_expected_latencies_are_the_cards_means() -> None:
    c, a = load_cards(), _asker()
    assert a.expected_latency_s(EventWhen("q")) == c.event_localizer.latency_s
    assert a.expected_latency_s(ClassOf("q", (1, 2))) == c.vlm.class_latency_s
    assert a.expected_latency_s(Choose("q", 3, (), (1,))) == c.vlm.choice_latency_s
    assert a.expected_latency_s(Detect((0, 3, 6))) == pytest.approx(3 * c.grounder.dense_latency_s)
    assert a.expected_latency_s(TrackFrom(0, (0.0, 0.0, 5.0, 5.0))) == c.tracker.latency_s


def test_answers_are_records_with_latencies() -> None:
    t = load_truth(FIXTURE)
    a = _asker()
    det = a.ask(Detect((0, 3, 79)))
    assert [r.frame for r in det.records] == [0, 3, 79]
    assert all(isinstance(r, Detections) and r.latency_s > 0 for r in det.records)
    assert det.latency_s == pytest.approx(sum(r.latency_s for r in det.records))
    ev = a.ask(EventWhen("when is the move happening?"))
    (rec,) = ev.records
    assert isinstance(rec, EventTime) and rec.seconds == int(rec.seconds)
    assert 0 <= rec.seconds <= (t.n_frames - 1) / t.fps and rec.latency_s > 0
    cl = a.ask(ClassOf("Pick the cup that I moved", (40, 44)))
    assert isinstance(cl.records[0], ClassAnswer)
    f = 40
    opts = tuple(tuple(float(x) for x in t.objects[o].boxes[f]) for o in ("cup", "ball"))
    ch = a.ask(Choose("Pick the cup that I moved", f, opts, (30, 50)))
    assert ch.latency_s > 0
    if ch.records:
        assert isinstance(ch.records[0], Choice) and ch.records[0].chosen in (0, 1)
        assert np.array_equal(ch.records[0].options, np.array(opts))
    else:
        assert ch.reply == "NO"
    tr = a.ask(TrackFrom(f, opts[0]))
    assert isinstance(tr.records[0], Track) and tr.records[0].start_frame == f


def test_same_seed_same_answers() -> None:
    q = EventWhen("when is the move happening?")
    assert _asker(5).ask(q).records[0].seconds == _asker(5).ask(q).records[0].seconds


def test_query_loop_with_the_simulated_models_stays_in_budget() -> None:
    t = load_truth(FIXTURE)
    from g2tr_belief.active import AdaptiveParams

    for qi in range(len(t.queries)):
        res = ask_until(_asker(1, qi), video_info(t, None), t.queries[qi].instruction,
                        cards=engine_cards(), params=AdaptiveParams(budget_s=17.0))
        # the stream is always asked first; each later call fits: seconds spent before it plus
        # its expected latency stay within the budget
        spent = 0.0
        for i, c in enumerate(res.calls):
            assert i == 0 or spent + c.expected_s <= 17.0
            spent += c.answer.latency_s
        assert res.model_s == pytest.approx(spent)
