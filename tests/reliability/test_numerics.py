"""Numerical health (issue 6, item 4): covariances stay symmetric positive definite over one hour
of observations with faults, and log-probabilities are never NaN, even under extreme cards.
The suite runs with warnings as errors (pyproject's ``filterwarnings = ["error"]``)."""

from __future__ import annotations

import math

import numpy as np
import pytest

from g2tr_belief import Belief
from g2tr_belief.likelihoods import (
    Cards,
    ChoiceCard,
    EventTimeCard,
    choice_loglik,
    event_time_loglik,
    label_loglik,
)
from g2tr_belief.observations import ObservationLog
from g2tr_belief.tracking import MultiObjectTracker

from ._logs import base_log
from ._stream import assert_spd, fault_stream


def test_warnings_are_errors_in_this_suite() -> None:
    with pytest.raises(RuntimeWarning):
        np.log(np.zeros(1))


def test_covariances_stay_spd_over_one_hour_with_faults() -> None:
    """36 000 frames (1 h at 10 fps), 3 objects, outages, dropped/repeated frames, everything
    hidden every 7.5 min; every live track's covariance checked every 6 min and at the end."""
    rng = np.random.default_rng(20261214)
    t = MultiObjectTracker()
    checked = 0
    worst = math.inf
    for f, boxes, scores in fault_stream(3, 36_000, rng):
        if boxes is None:
            continue
        t.step(f, boxes, scores)
        if f % 3600 == 3599 or f == 35_999:
            for tid in t.track_ids:
                worst = min(worst, assert_spd(t.state_of(int(tid))[1]))
                checked += 1
    assert t.frame >= 35_900
    assert checked >= 30
    assert worst > 1e-6  # no covariance collapsed


CARDS = {
    "certain": {"event_time": {"sigma_s": 0.0, "outlier_p": 0.0}, "choice": {"accuracy": 1.0},
                "class": {"accuracy": 1.0}, "occluder": {"accuracy": 1.0}},
    "useless": {"event_time": {"sigma_s": 100.0, "outlier_p": 1.0}, "choice": {"accuracy": 0.0},
                "class": {"accuracy": 0.0}, "detector": {"p_detect": 1.0, "label_accuracy": 0.0}},
    "blind-detector": {"detector": {"p_detect": 0.0, "clutter_per_frame": 0.0,
                                    "box_sigma_px": 0.0}},
}
LOGS = {"consistent": lambda: base_log(),
        "contradictory": lambda: base_log(seconds=(1.0, 9.0), chosen=((50, 1), (60, 0))),
        "all-hidden": lambda: base_log(range(60))}



@pytest.mark.parametrize("log_name", sorted(LOGS))
@pytest.mark.parametrize("card_name", sorted(CARDS))
def test_no_nan_log_probabilities_under_extreme_cards(request: pytest.FixtureRequest,
                                                      card_name: str, log_name: str) -> None:
    # ("certain", "contradictory") rules every hypothesis out; the answer then says nothing
    # rather than dividing zero by zero (it was a NaN before)
    post = Belief.from_log(LOGS[log_name](), Cards.from_dict(CARDS[card_name])).posterior(
        "Give me the cup I moved")
    assert not np.isnan(post.event_logp).any()
    for name, v in post.contributions.items():
        assert not np.isnan(np.asarray(v, dtype=np.float64)).any(), name
    ps = [c.p for c in post.candidates]
    assert all(math.isfinite(p) and 0 <= p <= 1 for p in ps) and sum(ps) <= 1 + 1e-9


def test_likelihoods_at_their_edges_are_never_nan() -> None:
    frames = np.arange(100, dtype=np.float64)
    for sigma, eps in [(0.0, 0.0), (0.0, 1.0), (1e-9, 0.5), (1e6, 0.0)]:
        ll = event_time_loglik(frames, 4.0, 10.0, EventTimeCard(sigma, eps), 100)
        assert not np.isnan(ll).any() and np.isfinite(ll).any()
    for acc in (0.0, 1.0):
        for n in (1, 2, 5):
            ll = choice_loglik(np.array([-1, 0, n - 1]), 0, n, ChoiceCard(acc))
            assert not np.isnan(ll).any()
    assert math.isfinite(label_loglik("ball", {"cup": 0.0}, 1.0, 1))
    assert math.isfinite(label_loglik("cup", {"cup": -1e308}, 0.0, 15))


def test_an_empty_log_answers_without_nan() -> None:
    from ._logs import video

    post = Belief.from_log(ObservationLog(video(), ())).posterior("give me the cup")
    assert post.box is None and post.p == 0.0 and not np.isnan(post.event_logp).any()
