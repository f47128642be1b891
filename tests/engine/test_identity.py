"""Named identity log-likelihood contributions, computed by hand from the cards.

Four tracks seen on frames 0..20, 20 px squares side by side at x = 100, 200, 300, 400.
"""

import math

import numpy as np
import pytest

from g2tr_belief.identity import IdentityEvidence, identity_loglik
from g2tr_belief.likelihoods import ChoiceCard, ClassCard, DetectorCard
from g2tr_belief.observations import Choice, ClassAnswer, Detections
from g2tr_belief.query import Query

FRAMES = np.arange(21)


def _sq(x: float) -> list[float]:
    return [x, 100.0, x + 20.0, 120.0]


def _tracks(make_view, classes=None, colors=None):
    classes = classes or [{}] * 4
    colors = colors or [{}] * 4
    return [make_view(k, FRAMES, _sq(100.0 * (k + 1)), classes=classes[k], colors=colors[k])
            for k in range(len(classes))]


def test_class_word_reads_class_evidence_with_synonyms_floor_and_generic_labels(make_view):
    tracks = _tracks(make_view, classes=[
        {"cup": 0.7, "bowl": 0.3},  # 0.7
        {"mug": 0.4, "ball": 0.6},  # "mug" is a "cup": 0.4
        {"ball": 1.0},  # surely not a cup: CLASS_WORD_FLOOR 1e-3
        {"object": 0.5, "ball": 0.5},  # a generic label counts 0.3 of its mass: 0.15
    ])
    out = identity_loglik(tracks, Query("the cup", object_class="cup"), IdentityEvidence())
    assert list(out) == ["class word 'cup'"]
    np.testing.assert_allclose(out["class word 'cup'"], np.log([0.7, 0.4, 1e-3, 0.15]),
                               rtol=1e-12)
    # the query's own synonym reads the same
    mug = identity_loglik(tracks, Query("the mug", object_class="mug"), IdentityEvidence())
    np.testing.assert_allclose(mug["class word 'mug'"], np.log([0.7, 0.4, 1e-3, 0.15]),
                               rtol=1e-12)


def test_class_word_for_a_track_without_class_evidence_is_005(make_view):
    tracks = _tracks(make_view, classes=[{"cup": 1.0}, {}])
    out = identity_loglik(tracks, Query("the cup", object_class="cup"), IdentityEvidence())
    np.testing.assert_allclose(out["class word 'cup'"], np.log([1.0, 0.05]), rtol=1e-12)
    # no track with class evidence at all: the word says nothing, no contribution
    none = _tracks(make_view, classes=[{}, {}])
    assert identity_loglik(none, Query("the cup", object_class="cup"), IdentityEvidence()) == {}


def test_colour_attribute_reads_colour_shares_with_a_floor(make_view):
    tracks = _tracks(make_view, colors=[{"red": 0.8, "blue": 0.2}, {"blue": 1.0}, {},
                                        {"red": 0.02}])
    q = Query("the big red one", attributes=("big", "red"))  # "big" is no colour
    out = identity_loglik(tracks, q, IdentityEvidence())
    assert list(out) == ["colour 'red'"]
    # share, floored at 0.03; a track with no colour evidence 0.1
    np.testing.assert_allclose(out["colour 'red'"], np.log([0.8, 0.03, 0.1, 0.03]), rtol=1e-12)
    plain = _tracks(make_view)
    assert identity_loglik(plain, q, IdentityEvidence()) == {}


def test_left_ranks_plausible_tracks_by_x(make_view):
    tracks = _tracks(make_view)  # 20 px wide, centres x = 110, 210, 310, 410
    out = identity_loglik(tracks[::-1], Query("the left one", attributes=("left",)),
                          IdentityEvidence())
    # 0.9 at the left, 0.9 exp(-gap / 0.5) for a gap in widths, floored at 0.01: the others are
    # 5, 10 and 15 widths away (all at the floor); the tracks were passed right to left
    np.testing.assert_allclose(out["'left'"], np.log([0.01, 0.01, 0.01, 0.9]), rtol=1e-12)
    right = identity_loglik(tracks, Query("the right one", attributes=("right",)),
                            IdentityEvidence())
    np.testing.assert_allclose(right["'right'"], np.log([0.01, 0.01, 0.01, 0.9]), rtol=1e-12)
    # squeezed to 30 px apart (1.5 widths): 0.9, 0.9 e^-3, 0.9 e^-6 (0.0022: the floor)
    close = [make_view(k, FRAMES, [100.0 + 30 * k, 100.0, 120.0 + 30 * k, 120.0])
             for k in range(3)]
    out = identity_loglik(close, Query("the left one", attributes=("left",)), IdentityEvidence())
    np.testing.assert_allclose(out["'left'"], np.log([0.9, 0.9 * np.exp(-3.0), 0.01]),
                               rtol=1e-12)


def test_left_ranks_only_tracks_within_2_nats_of_the_best(make_view):
    tracks = _tracks(make_view, classes=[{"ball": 1.0}, {"cup": 1.0}, {"cup": 0.5, "ball": 0.5},
                                         {"cup": 1.0}])
    out = identity_loglik(tracks, Query("the left cup", object_class="cup",
                                        attributes=("left",)), IdentityEvidence())
    # class word: log 1e-3 (-6.9) for the ball is more than 2 below the best (0): unranked, at
    # the floor though it is the leftmost; of the three others the leftmost gets 0.9
    np.testing.assert_allclose(out["'left'"], np.log([0.01, 0.9, 0.01, 0.01]), rtol=1e-12)


def test_class_answer_is_a_confusion_channel_with_the_cards_accuracy(make_view):
    tracks = _tracks(make_view, classes=[{"cup": 0.7, "bowl": 0.3}, {"mug": 0.4, "ball": 0.6},
                                         {"ball": 1.0}])
    card = ClassCard(accuracy=0.85, n_alternatives=15)
    ans = ClassAnswer(source="vlm", question="what is it?", label="cup")
    out = identity_loglik(tracks, Query("the thing"), IdentityEvidence(class_answers=((ans,
                                                                                     card),)))
    # p(says "cup" | track) = p_cup * 0.85 + (1 - p_cup) * 0.15 / 14, synonyms ("mug") folded in
    wrong = 0.15 / 14
    lik = np.array([0.7 * 0.85 + 0.3 * wrong, 0.4 * 0.85 + 0.6 * wrong, wrong])
    key = "class answer 'cup' (vlm) #0"
    assert list(out) == [key]
    # reported relative to the best track
    np.testing.assert_allclose(out[key], np.log(lik / lik[0]), rtol=1e-12, atol=1e-15)
    # posterior odds track 0 : track 2 under a flat prior: (0.595 + 0.003214) / 0.010714 = 55.8
    assert math.exp(out[key][0] - out[key][2]) == pytest.approx((0.595 + 0.3 * wrong) / wrong,
                                                                rel=1e-12)


def test_vlm_choice_uses_the_cards_accuracy_and_the_options_iou(make_view):
    tracks = _tracks(make_view)
    far = make_view(9, [100], _sq(100.0))  # first seen at 100: not near frame 10
    opts = np.array([_sq(100.0), _sq(205.0), [600.0, 100.0, 620.0, 120.0]])
    ch = Choice(source="vlm", frame=10, question="which?", options=opts, chosen=1)
    card = ChoiceCard(accuracy=0.85)
    out = identity_loglik(tracks + [far], Query("it"), IdentityEvidence(choices=((ch, card),)))
    ll = out["choice of option 1 at frame 10 (vlm) #0"]
    # track 0 = option 0 (IoU 1): (1 - 0.85) / 2; track 1 = option 1 (IoU 15*20 / 500 = 0.6 >=
    # 0.5): 0.85; tracks 2, 3 are on no option and far is not near the frame: 1 / 3 each
    np.testing.assert_allclose(ll, np.log([0.075, 0.85, 1 / 3, 1 / 3, 1 / 3]), rtol=1e-12)


def test_choice_option_under_min_iou_shows_no_track(make_view):
    tracks = _tracks(make_view)[:2]
    # option 1 shifted 8 px: IoU 12*20 / (800 - 240) = 240 / 560 = 0.43 < 0.5
    opts = np.array([_sq(100.0), _sq(208.0)])
    ch = Choice(source="vlm", frame=10, options=opts, chosen=1)
    ll = identity_loglik(tracks, Query("it"),
                         IdentityEvidence(choices=((ch, ChoiceCard(0.9)),)))
    key = "choice of option 1 at frame 10 (vlm) #0"
    np.testing.assert_allclose(ll[key], np.log([0.1, 0.5]), rtol=1e-12)
    loose = identity_loglik(tracks, Query("it"), IdentityEvidence(choices=((ch, ChoiceCard(0.9)),)),
                            min_iou=0.4)
    np.testing.assert_allclose(loose[key], np.log([0.1, 0.9]), rtol=1e-12)


def test_referring_phrase_is_a_choice_among_the_visible_tracks(make_view):
    tracks = _tracks(make_view)[:3]
    card = DetectorCard(referring_accuracy=0.5)
    det = Detections(source="gdino", frame=10, boxes=np.array([_sq(200.0), _sq(300.0)]),
                     scores=np.array([0.9, 0.4]), labels=("cup", "cup"),
                     phrase="the red cup in the middle")
    out = identity_loglik(tracks, Query("it"), IdentityEvidence(phrases=((det, card),)))
    ll = out["referring phrase 'the red cup in the middle' at frame 10 (gdino) #0"]
    # the top box is track 1's: 0.5; each other of the 3 shown: (1 - 0.5) / 2
    np.testing.assert_allclose(ll, np.log([0.25, 0.5, 0.25]), rtol=1e-12)


def test_tied_top_boxes_share_the_pointing(make_view):
    tracks = _tracks(make_view)[:3]
    det = Detections(source="gdino", frame=10, boxes=np.array([_sq(300.0), _sq(200.0)]),
                     scores=np.array([0.7, 0.7]), labels=("cup", "cup"),
                     phrase="the red cup")
    out = identity_loglik(tracks, Query("it"),
                          IdentityEvidence(phrases=((det, DetectorCard(referring_accuracy=0.5)),)))
    ll = next(iter(out.values()))
    # mean of the two pointings: tracks 1 and 2 (0.5 + 0.25) / 2, track 0 0.25 both times
    np.testing.assert_allclose(ll, np.log([0.25, 0.375, 0.375]), rtol=1e-12)


def test_a_bare_class_word_phrase_adds_nothing(make_view):
    det = Detections(source="gdino", frame=10, boxes=np.array([_sq(200.0)]),
                     scores=np.array([0.9]), labels=("cup",), phrase="the cup")
    ev = IdentityEvidence(phrases=((det, DetectorCard()),))
    assert identity_loglik(_tracks(make_view), Query("it"), ev) == {}
    assert identity_loglik([], Query("the red cup", object_class="cup",
                                     attributes=("red",)), ev) == {}


def test_contributions_add_up_to_the_hand_computed_posterior(make_view):
    tracks = _tracks(make_view, classes=[{"cup": 1.0}, {"cup": 1.0}, {"ball": 1.0}],
                     colors=[{"red": 0.9}, {"green": 1.0}, {"red": 1.0}])
    opts = np.array([_sq(100.0), _sq(200.0), _sq(300.0)])
    ch = Choice(source="vlm", frame=5, options=opts, chosen=0)
    out = identity_loglik(tracks, Query("the red cup", object_class="cup", attributes=("red",)),
                          IdentityEvidence(choices=((ch, ChoiceCard(0.8)),)))
    assert len(out) == 3
    post = np.exp(sum(out.values()))
    post /= post.sum()
    # class 1, 1, 1e-3; colour 0.9, 0.03, 1; choice 0.8, 0.1, 0.1
    hand = np.array([1 * 0.9 * 0.8, 1 * 0.03 * 0.1, 1e-3 * 1 * 0.1])
    np.testing.assert_allclose(post, hand / hand.sum(), rtol=1e-12)


def test_a_class_answer_naming_the_occluder_is_no_evidence_of_the_asked_object() -> None:
    from g2tr_belief.evidence import EvidenceStore, about_occluder
    from g2tr_belief.likelihoods import Cards

    asked = ClassAnswer(source="gpt-4o", question="INTERACTION: wipe OBJECT: cloth (Remove the "
                        "cloth that I wiped the table with). Return that object in 1 word.",
                        label="ball", extra={"step": "class"})
    # G2TR's re-prompt (src/: "Where did {obj} go? ..."): its answer is the occluder's class
    hid = ClassAnswer(source="gpt-4o", question="Where did ball go? Give the object that "
                      "partially or completely hid the ball. Return only the object that hid the "
                      "ball. Return that object in 1 word.", label="cup")
    marked = ClassAnswer(source="gpt-4o", question="Which object?", label="box",
                         extra={"step": "occluder_class"})
    # a record that says it is the class question counts, whatever its wording
    hidden_word = ClassAnswer(source="gpt-4o", question="What is the hidden object?",
                              label="ball", extra={"step": "class"})
    assert [about_occluder(r) for r in (asked, hid, marked, hidden_word)] == \
        [False, True, True, False]
    # the class question quotes the instruction, whatever words it uses; unmarked, it counts
    quoting = ClassAnswer(source="gpt-4o", question="INTERACTION: cover OBJECT: cup (Give me the "
                          "cup I covered the hidden ball with). Return that object in 1 word.",
                          label="cup")
    assert not about_occluder(quoting)
    st = EvidenceStore()
    for r in (asked, hid, marked, hidden_word):
        st.add(r)
    kept = [a for a, _ in st.identity(Cards()).class_answers]
    assert kept == [asked, hidden_word]
