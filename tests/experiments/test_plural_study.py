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


def test_every_row_keeps_the_set_p_and_its_raw_value():
    res = evaluate(plural_truths(2, 0), 1, "rules", ("oracle",))["oracle"]
    from g2tr_belief.plural import PluralParams, calibrated

    for r in res["rows"]:
        assert r["p"] == calibrated(r["p_raw"], PluralParams())
    assert res["set_p_raw_ece"] is not None and res["set_p_ece"] is not None


def test_the_engine_map_is_the_one_fitted_on_corpus_seed_1():
    import json
    from pathlib import Path

    from g2tr_belief.plural import PluralParams

    f = json.loads((Path(__file__).resolve().parents[2] / "experiments" / "results" /
                    "plural_calib.json").read_text(encoding="utf-8"))
    assert f["corpus_seed"] == 1 and f["source"] == "simulated"
    pp = PluralParams()
    assert (pp.calib_a, pp.calib_b) == (f["calib_a"], f["calib_b"])


def test_the_fit_recovers_a_map_of_rows_drawn_from_it():
    import numpy as np

    from experiments.plural_calib import fit
    from g2tr_belief.plural import PluralParams, calibrated

    rng = np.random.default_rng(0)
    raw = rng.uniform(0.05, 0.999, 4000)
    true = PluralParams(calib_a=0.5, calib_b=1.0)
    rows = [{"p_raw": float(p), "right": bool(rng.random() < calibrated(float(p), true))}
            for p in raw]
    f = fit(rows)
    assert abs(f["calib_a"] - 0.5) <= 0.1 and abs(f["calib_b"] - 1.0) <= 0.2
    assert f["ece_mapped"] < f["ece_raw"] and f["n"] == 4000
