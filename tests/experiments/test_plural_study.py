"""``experiments.plural``: the set scorer, and the study on a few scenes."""

from experiments.plural import evaluate, plural_truths, score_set

A, B = [0.0, 0.0, 10.0, 10.0], [20.0, 20.0, 30.0, 30.0]


def test_a_set_is_right_only_when_paired_one_to_one_at_iou_07():
    assert score_set([A, B], [B, A]) == (True, 2)
    assert score_set([A, A], [A, A]) == (True, 2)  # two balls in one box: the box twice
    assert score_set([A], [A, B]) == (False, 1)  # one missing
    assert score_set([A, B, A], [A, B]) == (False, 2)  # one extra
    assert score_set([A, None], [A, B]) == (False, 1)
    shifted = [1.0, 0.0, 11.0, 10.0]  # IoU (pixel-inclusive) 110/132 = 0.83
    assert score_set([shifted], [A]) == (True, 1)


def test_study_on_three_scenes_scores_every_request():
    truths = plural_truths(3, 0)
    res = evaluate(truths, 1, "rules", ("oracle",))["oracle"]
    assert res["n"] == 3 and res["parsed_plural"] == 100.0
    assert 0.0 <= res["sets_right"] <= 100.0
