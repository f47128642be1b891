"""The simulated source: the pipeline's constants in closed form, its control flow, its cards."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from g2tr_belief.observations import Choice, ClassAnswer, Detections, EventTime, Occluder, Track
from models.cards import CARD_DIR, CARD_FILES, NoiseCardError, load_card, load_cards
from models.simulated import (
    G2TRPipeline,
    SimulatedConfig,
    interval_frames,
    po_window,
    sampled_frames,
    simulated_records,
)
from models.truth import load_truth

FIXTURE = Path(__file__).parent / "data" / "fixture_scene"

NO_EXTRAS = SimulatedConfig(dense=False, dtvg=False)


def test_interval_is_15_frames_at_30_fps():
    # k = 4 s: frames 91 .. 151, every 4th from the 4th: 94, 98, ..., 150
    fr = interval_frames(4, 30.0, 300)
    assert fr == list(range(94, 151, 4)) and len(fr) == 15


def test_interval_at_10_fps_and_at_the_end():
    assert interval_frames(4, 10.0, 80) == [34, 38, 42, 46, 50]
    assert interval_frames(7, 10.0, 80) == [64, 68, 72, 76]  # clipped at frame 79
    assert interval_frames(0, 10.0, 80) == [4, 8]  # frames 1..11 (frame 0 dropped)
    assert interval_frames(20, 10.0, 80) == []


def test_sampled_frames_every_fifth_before_the_last():
    assert sampled_frames(50, 80) == [50, 55, 60, 65, 70, 75]
    assert sampled_frames(77, 80) == [77, 78, 79]


def test_po_window_literal_and_mapped():
    masked = [True, True, True, True, False, False, False]  # last mask at sample 3
    frames = [10, 15, 20, 25, 30, 35, 40]
    assert po_window(masked, frames, 10) == list(range(11, 16))  # keys 1..5 + 10
    mapped = po_window(masked, frames, 10, G2TRPipeline(po_window_units="tracked_frames"))
    assert mapped == list(range(15, 36))
    assert po_window([False, False, False], [1, 6, 11], 1) == [0, 1]
    assert po_window([False], [1], 1) is None


def test_cards_validate_with_provenance():
    cards = load_cards()
    for slot in CARD_FILES:
        card = getattr(cards, slot)
        assert set(card.provenance) == set(card.param_names())
        assert all(s.strip() for s in card.provenance.values())
    assert cards.event_localizer.latency_s == 5.65 and cards.tracker.latency_s == 6.29
    assert cards.vlm.parse_latency_s == pytest.approx(46.98 - 5.65 - 32.25 - 6.29)


@pytest.mark.parametrize("edit, where", [
    (lambda d: d["parameters"].pop("p_jump"), "$.parameters.p_jump"),
    (lambda d: d["parameters"]["p_jump"].update(value=1.5), "$.parameters.p_jump.value"),
    (lambda d: d["parameters"]["p_jump"].update(source=""), "$.parameters.p_jump.source"),
    (lambda d: d["parameters"].update(bogus={"value": 1, "source": "assumed"}),
     "$.parameters.bogus"),
    (lambda d: d.update(role="oracle"), "$.role"),
])
def test_bad_card_names_the_json_path(tmp_path, edit, where):
    d = json.loads((CARD_DIR / "sam2.json").read_text())
    edit(d)
    p = tmp_path / "sam2.json"
    p.write_text(json.dumps(d))
    with pytest.raises(NoiseCardError) as e:
        load_card(p)
    assert e.value.path == where and str(p) in str(e.value)


def _perfect():
    """Cards with every failure switched off."""
    return load_cards(overrides={
        "event_localizer": {"base_err": 0.0, "mh_err": 0.0, "mi_err": 0.0, "jitter_s": 0.0},
        "vlm": {"class_word_prior": 0.0, "class_accuracy": 1.0, "class_punct_p": 0.0,
                "choice_accuracy_ss": 1.0, "choice_accuracy_sc": 1.0, "choice_no_present": 0.0,
                "occluder_accuracy": 1.0},
        "grounder": {"p_detect": 1.0, "p_confuse": 0.0, "clutter_rate": 0.0, "box_sigma_frac": 0.0,
                     "min_visible": 0.0},
        "tracker": {"box_sigma_px": 0.0, "p_lost_partial": 0.0, "p_jump": 0.0,
                    "p_follow_holder": 0.0, "p_recover": 1.0},
    })


def test_perfect_models_make_the_papers_calls_in_order():
    t = load_truth(FIXTURE)
    # query 1: "Give me the ball", covered by the cup at frames 46-50, the cup moved after
    recs = simulated_records(t, 1, np.random.default_rng(0), cards=_perfect(), config=NO_EXTRAS)
    kinds = [(r.kind, r.extra["step"]) for r in recs]
    assert kinds[:4] == [("parse", "parse"), ("event_time", "event"), ("class", "class"),
                         ("detections", "ground")]
    ev = recs[1]
    # the last event the ball took part in: the cover, frames 35-50, middle 4.3 s
    assert isinstance(ev, EventTime) and ev.seconds == 4.0
    first_track = next(r for r in recs if isinstance(r, Track))
    assert not first_track.visible[-1]  # hidden under the cup: no mask at the end
    occ = next(r for r in recs if isinstance(r, Occluder))
    assert occ.extra["label"] == "cup"
    last = [r for r in recs if isinstance(r, Track)][-1]
    assert last.visible[-1]
    np.testing.assert_allclose(last.boxes[-1], t.queries[1].answer_box)
    assert last.extra["stride"] == 5


def test_punctuated_class_fails_the_exact_label_match():
    t = load_truth(FIXTURE)
    cards = load_cards(overrides={"vlm": {"class_punct_p": 1.0, "class_word_prior": 1.0}})
    recs = simulated_records(t, 3, np.random.default_rng(0), cards=cards, config=NO_EXTRAS)
    classes = [r for r in recs if isinstance(r, ClassAnswer) and r.extra["step"] == "class"]
    grounds = [r for r in recs if isinstance(r, Detections) and r.extra["step"] == "ground"]
    # 11 tries a round, the class asked on tries 1, 5 and 9; "Bottle." never matches "bottle"
    assert all(c.label == "Bottle." for c in classes)
    assert len(grounds) == 11 and len(classes) == 3
    assert [g.frame for g in grounds[:5]] == [grounds[0].frame - 4 * j for j in (0, 1, 2, 3, 0)]
    tr = next(r for r in recs if isinstance(r, Track))
    assert tr.extra["prompt_box"] == [0.0, 0.0, 0.0, 0.0] and not tr.visible.any()


def test_no_replies_retry_the_whole_step_three_times():
    t = load_truth(FIXTURE)
    cards = load_cards(overrides={
        "event_localizer": {"base_err": 0.0, "mh_err": 0.0, "mi_err": 0.0, "jitter_s": 0.0},
        "vlm": {"choice_no_present": 1.0, "class_word_prior": 1.0, "class_punct_p": 0.0},
        "grounder": {"p_detect": 1.0, "min_visible": 0.0, "clutter_rate": 0.0,
                     "visibility_gamma": 0.0, "score_sd": 0.0, "p_confuse": 0.0}})
    # query 0 asks for a cloth: two green cloths, so every grounding needs a choice
    recs = simulated_records(t, 0, np.random.default_rng(0), cards=cards, config=NO_EXTRAS)
    grounds = [r for r in recs if isinstance(r, Detections) and r.extra["step"] == "ground"]
    assert len(grounds) == 3 and all(g.extra["reply"] == "NO" for g in grounds)
    assert not any(isinstance(r, Choice) for r in recs)
    assert not any(isinstance(r, Track) for r in recs)  # the code fails on an unparsed NO


def test_dense_stream_hides_hidden_objects():
    t = load_truth(FIXTURE)
    recs = simulated_records(t, 0, np.random.default_rng(3), config=SimulatedConfig(dtvg=False))
    dense = [r for r in recs if isinstance(r, Detections) and r.extra["step"] == "dense"]
    assert [d.frame for d in dense][:3] == [0, 3, 6] and dense[-1].frame == t.current_frame
    ball = t.objects["ball"]
    for d in dense:
        if d.frame >= 50:  # the ball is under the cup
            near = [b for b in d.boxes if np.abs(b - ball.boxes[d.frame]).max() < 10]
            assert not near or d.frame >= 55  # once the cup moves, the cup's box is elsewhere
    assert all(d.latency_s is not None for d in dense)


def test_the_vlm_reads_on_the_right_in_the_frame_it_is_shown():
    # the library's shell game: at frame 90 cup_a is in the middle (x 308) and cup_b on the
    # right (422); at the end cup_a is on the right (445) and cup_b in the middle (285); cup_c
    # stays on the left (125)
    import scenes
    from g2tr_belief.query import parse_instruction
    from models.cards import load_cards
    from models.simulated import _Sim
    from models.truth import truth_from_dict

    t = truth_from_dict(scenes.truth_dict(scenes.simulate(scenes.library_path("shell-game"))))
    assert t.queries[2].instruction == "Give me the cup on the left"
    right = _Sim(t, 2, load_cards(), SimulatedConfig(), np.random.default_rng(0),
                 parse_instruction("Give me the cup on the right"))
    # "the cup on the right" is cup_a now; shown frame 90, the VLM takes it to be cup_b
    assert right.placed_at("cup_a", 90) == "cup_b"
    assert right.placed_at("cup_a", t.current_frame) == "cup_a"
    assert right.placed_at("cup_c", 90) == "cup_c"  # the leftmost then and now
    left = _Sim(t, 2, load_cards(), SimulatedConfig(), np.random.default_rng(0), None)
    assert left.placed_at("cup_c", 90) == "cup_c"
    # words with an event name the object the event shows, wherever it stands
    moved = _Sim(t, 2, load_cards(), SimulatedConfig(), np.random.default_rng(0),
                 parse_instruction("Give me the cup on the right that I moved"))
    assert moved.placed_at("cup_a", 90) == "cup_a"
