"""experiments.adaptive runs end to end on one pair (the study's wiring to Table 1's rows)."""

from experiments.adaptive import SWEEP, run_adaptive


def test_adaptive_study_on_one_pair() -> None:
    out = run_adaptive(pairs=1, seeds=1, workers=1, write=False)
    assert set(out["methods"]) == {"g2tr", "belief", "belief-adaptive"}
    assert len(out["sweep"]) == len(SWEEP)
    for x in out["sweep"]:
        assert 0.0 <= x["overall"] <= 100.0 and x["model_s_per_query"] > 0.0
        assert x["calls_per_query"]["Detect"] == 1.0  # the stream is always asked first
    g2tr_s = out["methods"]["g2tr"]["model_s_per_query"]
    assert [x["budget_s"] for x in out["sweep"] if x["at_g2tr_budget"]] == [g2tr_s, g2tr_s]


def test_table1_row_is_the_study_row() -> None:
    from experiments.adaptive import ROW
    from experiments.methods.adaptive import DEFAULT

    assert ROW == (DEFAULT.threshold, DEFAULT.budget_s) == (0.9, 17.0)
