"""Closed-form checks of the likelihood models and the event-time belief."""

import math

import numpy as np
import pytest

from g2tr_belief.event_time import interval_logmass, normalise, time_loglik
from g2tr_belief.likelihoods import (
    CardError,
    Cards,
    ChoiceCard,
    EventTimeCard,
    choice_loglik,
    event_time_loglik,
    label_loglik,
)


def _mixture(t, k, sigma, eps, n):
    g = math.exp(-0.5 * ((k - t) / sigma) ** 2) / (sigma * math.sqrt(2 * math.pi))
    return (1 - eps) * g + eps / n


def test_event_time_two_answers_equal_hand_computed_mixture_product():
    fps, n = 10.0, 120
    card = EventTimeCard(sigma_s=1.5, outlier_p=0.2)
    ll = time_loglik([(3.0, card), (7.5, card)], fps, n)
    post = np.exp(normalise(ll))
    hand = np.array([_mixture(t, 30.0, 15.0, 0.2, n) * _mixture(t, 75.0, 15.0, 0.2, n)
                     for t in range(n)])
    hand /= hand.sum()
    np.testing.assert_allclose(post, hand, rtol=1e-12, atol=1e-15)
    assert post.sum() == pytest.approx(1.0, abs=1e-12)
    # the product peaks between the two answers, nearer neither
    assert 30 < int(np.argmax(post)) < 75


def test_event_time_outlier_keeps_every_frame_possible():
    ll = event_time_loglik(np.arange(100.0), 2.0, 10.0, EventTimeCard(0.5, 0.1), 100)
    assert np.isfinite(ll).all()
    assert ll[99] == pytest.approx(math.log(0.1 / 100), rel=1e-9)


def test_choice_accuracy_09_over_three_options_is_bayes_rule():
    card = ChoiceCard(accuracy=0.9)
    # three candidates shown as options 0, 1, 2; the VLM chose option 1; uniform prior
    ll = choice_loglik(np.array([0, 1, 2]), chosen=1, n_options=3, card=card)
    post = np.exp(normalise(ll))
    np.testing.assert_allclose(post, [0.05, 0.9, 0.05], rtol=1e-12)
    # with a prior 0.5, 0.25, 0.25 Bayes gives 0.5*.05 : .25*.9 : .25*.05
    prior = np.log([0.5, 0.25, 0.25])
    post2 = np.exp(normalise(ll + prior))
    hand = np.array([0.5 * 0.05, 0.25 * 0.9, 0.25 * 0.05])
    np.testing.assert_allclose(post2, hand / hand.sum(), rtol=1e-12)


def test_choice_candidate_not_among_options_is_uninformative():
    ll = choice_loglik(np.array([-1, 0]), chosen=0, n_options=4, card=ChoiceCard(0.8))
    assert ll[0] == pytest.approx(-math.log(4))
    assert ll[1] == pytest.approx(math.log(0.8))


def test_label_channel():
    # a track that is surely a cup, answer "cup" with accuracy 0.85 among 15 words
    assert label_loglik("cup", {"cup": 0.0}, 0.85, 15) == pytest.approx(math.log(0.85))
    assert label_loglik("ball", {"cup": 0.0}, 0.85, 15) == pytest.approx(math.log(0.15 / 14))


def test_interval_logmass_is_log_mean():
    ll = np.log(np.array([0.1, 0.2, 0.3, 0.4]))
    assert interval_logmass(ll, 1, 2) == pytest.approx(math.log(0.25))
    assert interval_logmass(ll, -5, 10) == pytest.approx(math.log(0.25))


def test_cards_overrides_per_source_and_errors_name_the_path(tmp_path):
    cards = Cards.from_dict({"event_time": {"sigma_s": 2.0},
                             "sources": {"cogvlm2": {"event_time": {"outlier_p": 0.4}}}})
    assert cards.for_source("event_time", "x") == EventTimeCard(2.0, 0.25)
    assert cards.for_source("event_time", "cogvlm2") == EventTimeCard(2.0, 0.4)
    assert Cards.from_dict(cards.to_dict()) == cards
    with pytest.raises(CardError, match=r"choice\.accuracy: expected a probability"):
        Cards.from_dict({"choice": {"accuracy": 1.5}})
    with pytest.raises(CardError, match=r"event_time\.sigma: unknown parameter"):
        Cards.from_dict({"event_time": {"sigma": 1.0}})
    p = tmp_path / "c.json"
    p.write_text("{not json")
    with pytest.raises(CardError, match=str(p)):
        Cards.load(p)
