"""Fitting noise cards by maximum likelihood recovers the parameters a corpus was simulated with."""

from __future__ import annotations

import math

import numpy as np
import pytest

from experiments.calibrate import like_paper_truths
from experiments.fit_cards import collect, fit, fitted_cards
from g2tr_belief.likelihoods import Cards
from models.cards import load_cards


@pytest.fixture(scope="module")
def corpus():
    return like_paper_truths(30, 7)


def _true_mean_p_err(truths, ev) -> float:
    p = []
    for t in truths:
        for q in t.queries:
            tags = set(q.tags)
            p.append(min(1.0, ev.base_err + ev.mh_err * ("MH" in tags) +
                         ev.mi_err * ("MI" in tags) + ev.sc_err * ("SC" in tags)))
    return float(np.mean(p))


def _close(est: float, true: float, rel: float = 0.10) -> bool:
    return abs(est - true) <= rel * abs(true)


def test_fit_recovers_the_simulated_event_localizer_and_chooser(corpus):
    # the event localizer's and chooser's calls only (no dense stream): 30 scenes x 20 seeds
    cards = load_cards()
    lab = collect(corpus, 20, dense=False)
    est = fit(lab)
    ev, c = est["event_localizer"], cards.event_localizer
    assert ev["n"] == 600
    assert _close(ev["jitter_s"], c.jitter_s), ev
    assert _close(ev["mean_p_err"], _true_mean_p_err(corpus, c)), ev
    assert _close(ev["p_other_event"], c.p_other_event), ev
    assert _close(ev["off_sigma_s"], c.off_sigma_s, 0.2), ev  # few offset errors: 20%
    ch, v = est["chooser"], cards.vlm
    true_choice = (ch["n_ss"] * v.choice_accuracy_ss + ch["n_sc"] * v.choice_accuracy_sc) / ch["n"]
    assert ch["n"] >= 50 and _close(ch["accuracy"], true_choice), ch


def test_fit_recovers_the_detector_rates(corpus):
    # the detector stream of 6 scenes x 2 seeds
    cards = load_cards()
    lab = collect(corpus[:6], 2, cards=cards, dense=True)
    d, g = fit(lab)["detector"], cards.grounder
    assert _close(d["p_detect"], g.p_detect), d
    assert _close(d["visibility_gamma"], g.visibility_gamma), d
    assert _close(d["dense_label_accuracy"], g.dense_label_accuracy), d
    assert _close(d["dense_clutter_rate"], g.dense_clutter_rate), d


def test_fitted_card_is_an_engine_card():
    est = {"event_localizer": {"jitter_s": 0.6, "base_err": 0.4, "mh_err": 0.1, "mi_err": 0.1},
           "chooser": {"choice_accuracy_ss": 0.9, "n_ss": 10, "choice_accuracy_sc": 0.95,
                       "n_sc": 10, "accuracy": 0.93, "n": 20},
           "class": {"accuracy": 0.9}, "referring": {"accuracy": float("nan")},
           "detector": {"p_detect": 0.95, "dense_label_accuracy": 0.9,
                        "dense_clutter_rate": 0.2},
           "occluder": {"accuracy": 0.8}, "tracker": {"p_switch": 0.001}}
    card = fitted_cards(est)
    cards = Cards.from_dict(card)
    # the mapping of models.engine_cards: rounding adds 1/12 s^2, outliers at base + (mh+mi)/2
    assert cards.event_time.sigma_s == pytest.approx(np.sqrt(0.36 + 1 / 12), abs=1e-4)
    assert cards.event_time.outlier_p == pytest.approx(0.5)
    assert cards.choice.accuracy == pytest.approx(0.925)
    assert cards.detector.clutter_per_frame == pytest.approx(0.2)
    assert "referring_accuracy" not in card["detector"]  # no data: the engine's default
    assert cards.detector.referring_accuracy == Cards().detector.referring_accuracy
    assert "about_last_event" not in card["choice"]  # not estimated: the engine's default


def test_the_tie_to_the_last_interaction_is_its_maximum_likelihood():
    from experiments.fit_cards import Labelled, _fit_tie

    # shown no event, two options, accuracy 0.9: the answer is picked with 0.9 (1 - tie) +
    # 0.5 tie; 7 of 10 picked it, so tie = (0.9 - 0.7) / 0.4 = 0.5
    lab = Labelled(tie_right=[True] * 7 + [False] * 3, tie_options=[2] * 10, tie_meant=[-1] * 10)
    assert _fit_tie(lab, 0.9) == (pytest.approx(0.5, abs=1e-9), 10)
    # shown another event whose object is among three options: tied, the answer is an error
    # ((1 - 0.9) / 2 = 0.05); 5 of 10 picked it: 0.9 - 0.85 tie = 0.5, tie = 0.4 / 0.85
    lab = Labelled(tie_right=[True] * 5 + [False] * 5, tie_options=[3] * 10, tie_meant=[0] * 10)
    assert _fit_tie(lab, 0.9)[0] == pytest.approx(0.4 / 0.85, abs=1e-3)
    assert math.isnan(_fit_tie(Labelled(), 0.9)[0])


def test_bernoulli_estimate_stays_half_an_answer_inside_zero_and_one():
    from experiments.fit_cards import _bernoulli

    assert _bernoulli([True] * 8) == (1.0 - 0.5 / 8, 8)
    assert _bernoulli([False] * 4) == (0.5 / 4, 4)
    p, n = _bernoulli([True, True, True, False])
    assert n == 4 and abs(p - 0.75) < 1e-6


def test_event_standard_errors_cover_the_truth(corpus):
    # the observed-information standard errors: every localizer parameter the runs were drawn
    # with lies within three of them of its estimate (600 answers), and they shrink with data
    cards = load_cards()
    c = cards.event_localizer
    ev = fit(collect(corpus, 20, dense=False))["event_localizer"]
    small = fit(collect(corpus, 5, dense=False))["event_localizer"]
    for name in ("jitter_s", "base_err", "mh_err", "mi_err", "p_other_event", "off_sigma_s"):
        se = ev["se"][name]
        assert 0 < se < small["se"][name], (name, se, small["se"][name])
        assert abs(ev[name] - getattr(c, name)) <= 3 * se, (name, ev[name], se)
