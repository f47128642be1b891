"""Model calls on demand (g2tr_belief.active): the gain in closed form, the recorded asker, the
query loop over a recorded log."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest

from g2tr_belief import Belief
from g2tr_belief.active import (
    AdaptiveParams,
    Choose,
    Detect,
    EventWhen,
    OccluderOf,
    RecordedAsker,
    ask_until,
    describe,
    expected_gain,
    mutual_information,
)
from g2tr_belief.likelihoods import Cards
from g2tr_belief.observations import Choice, Detections, EventTime, ObservationLog, read_log
from g2tr_belief.posterior import Posterior
from g2tr_belief.query import parse_instruction

DATA = Path(__file__).resolve().parents[1] / "data"


def _h(p: float) -> float:
    return -(p * math.log2(p) + (1 - p) * math.log2(1 - p))


def test_mutual_information_closed_forms() -> None:
    prior = np.array([0.5, 0.5])
    assert mutual_information(prior, np.eye(2)) == pytest.approx(1.0)
    assert mutual_information(prior, np.full((2, 2), 0.5)) == pytest.approx(0.0)
    bsc = np.array([[0.9, 0.1], [0.1, 0.9]])
    assert mutual_information(prior, bsc) == pytest.approx(1 - _h(0.9))
    # a sure prior: nothing to learn
    assert mutual_information(np.array([1.0, 0.0]), bsc) == pytest.approx(0.0)


def _split_posterior(log: ObservationLog, a: int, b: int) -> tuple[Posterior, dict]:
    bel = Belief.from_log(log)
    post = bel.posterior("Give me the cup")
    tracks = {tv.id: tv for tv in bel.track_views()}
    half = Posterior(query=post.query, frame=post.frame, fps=post.fps, candidates=post.candidates,
                     target_p={a: 0.5, b: 0.5}, event_logp=post.event_logp, segment_p=(),
                     contributions={}, track_ids=post.track_ids)
    return half, tracks


def _two_cup_choice() -> tuple[Posterior, dict, int, int, Choose]:
    """visible_pick's two cups at 0.5 each, and a choice between their boxes at frame 50."""
    log = read_log(DATA / "visible_pick.jsonl")
    post, tracks = _split_posterior(log, *sorted(Belief.from_log(log).posterior(
        "Give me the cup").target_p)[:2])
    a, b = sorted(post.target_p)
    opts = tuple(tuple(float(x) for x in tracks[j].box_at(50)) for j in (a, b))
    return post, tracks, a, b, Choose("Give me the cup", 50, opts, (40, 50))


def test_choice_gain_is_the_binary_channel_of_the_card() -> None:
    post, tracks, a, b, q = _two_cup_choice()
    f, opts = q.frame, q.options
    acc = Cards().choice.accuracy
    # no verb: the window holds the event surely; two options, the card's accuracy
    assert expected_gain(q, post, tracks, Cards()) == pytest.approx(1 - _h(acc))
    # one option tells nothing; the event localizer tells nothing about a verb-less query
    assert expected_gain(Choose("x", f, opts[:1], (40, 50)), post, tracks, Cards()) == 0.0
    assert expected_gain(EventWhen("when?"), post, tracks, Cards()) == 0.0
    assert expected_gain(OccluderOf(f, opts[0]), post, tracks, Cards()) == 0.0


def test_a_tied_chooser_tells_nothing_of_candidates_whose_last_interaction_it_is_not_shown(
        ) -> None:
    from dataclasses import replace

    post, tracks, a, b, q = _two_cup_choice()
    tied = Cards.from_dict({"choice": {"about_last_event": 1.0}})
    acc = tied.choice.accuracy
    # both last handled at frames 10-20, not shown: the answer is at random whichever is meant
    away = replace(post, last_interaction={a: (10, 20), b: (10, 20)})
    assert expected_gain(q, away, tracks, tied) == pytest.approx(0.0, abs=1e-12)
    # a's last interaction shown, b never handled: each is answered for by itself
    seen = replace(post, last_interaction={a: (38, 45)})
    assert expected_gain(q, seen, tracks, tied) == pytest.approx(1 - _h(acc))
    # a's shown, b's not: b is answered for with a's object, the same row as a's
    one = replace(post, last_interaction={a: (38, 45), b: (10, 20)})
    assert expected_gain(q, one, tracks, tied) == pytest.approx(0.0, abs=1e-12)


def test_recorded_asker_answers_only_what_it_holds() -> None:
    log = read_log(DATA / "visible_pick.jsonl")
    asker = RecordedAsker(log)
    q = Choose("which cup?", 50, ((0.0, 0.0, 1.0, 1.0),), (40, 50))
    assert asker.expected_latency_s(Choose("which cup?", 51, q.options, q.frames)) is None
    ans = asker.ask(q)
    assert len(ans.records) == 1 and isinstance(ans.records[0], Choice)
    assert ans.records[0].chosen == 1
    assert asker.expected_latency_s(q) is None  # given once
    det = asker.ask(Detect((0, 1, 2, 500)))
    assert [r.frame for r in det.records] == [0, 1, 2]
    assert all(isinstance(r, Detections) and r.phrase is None for r in det.records)
    ev = asker.ask(EventWhen("when is the move happening?"))
    assert isinstance(ev.records[0], EventTime) and ev.records[0].seconds == 4.0
    assert describe(q) == "VLM choice among 1 boxes at frame 50 (shown frames 40..50)"


def test_loop_over_a_recorded_log_is_the_belief_over_the_records_it_asked_for() -> None:
    log = read_log(DATA / "visible_pick.jsonl")
    query = parse_instruction("Give me the cup I moved")
    res = ask_until(RecordedAsker(log), log.video, query,
                    params=AdaptiveParams(threshold=0.99, budget_s=100.0))
    assert isinstance(res.calls[0].question, Detect)
    assert res.calls[0].question.frames[-1] == log.video.current_frame
    direct = Belief.from_log(ObservationLog(video=log.video, records=res.records)).posterior(query)
    assert res.posterior.to_dict() == direct.to_dict()
    assert res.calls[-1].p_after == pytest.approx(res.posterior.p)
    assert res.model_s == 0.0  # the hand-made log has no latencies
    # every asked question came from the log, once
    assert len(res.records) == len({id(r) for r in res.records})
    assert set(map(id, res.records)) <= set(map(id, log.records))
    text = res.explain()
    assert text.splitlines()[1].startswith("  1. detector stream at")
    assert "stopped:" in text.splitlines()[-1]
    d = res.to_dict()
    assert d["calls"][0]["question"].startswith("detector stream")
    assert {"frame", "box", "p", "candidates", "event_seconds"} <= set(d)
