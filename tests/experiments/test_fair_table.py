"""The fair Table 1: RTVG, ByteTrack/norfair propagation, misspecified cards, calibration figures,
the Dask runner and the rows file (tiny corpora; the table itself is an experiment)."""

from __future__ import annotations

import json
import math
import warnings
from pathlib import Path

import numpy as np
import pytest

from experiments.methods.g2tr import MethodInputError, grounded_prompt
from experiments.registry import get_method
from g2tr_belief.observations import ObservationLog, parse_log_lines
from g2tr_belief.query import parse_instruction
from models.cards import load_cards
from models.oracle import video_info
from models.simulated import SimulatedConfig, simulated_records
from models.truth import load_truth

FIXTURE = Path(__file__).parents[1] / "models" / "data" / "fixture_scene"
HEAD = '{"kind": "video", "fps": 10, "size": [640, 480], "n_frames": 80}\n'


def _lines(*recs):
    return [HEAD] + [json.dumps(r) + "\n" for r in recs]


def _log(truth, records):
    return ObservationLog(video=video_info(truth, None), records=tuple(records))


# ------------------------------------------------------------------------------ RTVG


def test_rtvg_answers_the_grounding_of_the_last_description():
    log = parse_log_lines(_lines(
        {"kind": "class", "source": "cogvlm2-video", "question": "describe",
         "label": "the red cup in the middle of the table", "step": "rtvg_describe"},
        {"kind": "class", "source": "gpt-4o", "question": "unique?", "label": "Which one?",
         "step": "rtvg_validate"},
        {"kind": "class", "source": "cogvlm2-video", "question": "describe",
         "label": "the red cup on the left of the table", "step": "rtvg_describe"},
        {"kind": "class", "source": "gpt-4o", "question": "unique?", "label": "YES",
         "step": "rtvg_validate"},
        {"kind": "detections", "source": "cogvlm-grounding", "frame": 79,
         "phrase": "the red cup on the left of the table", "boxes": [[10, 20, 60, 80]],
         "scores": [1.0], "labels": ["cup"], "step": "rtvg"}))
    ans = get_method("rtvg")(log, parse_instruction("Give me the cup"))
    assert ans["box"] == [10.0, 20.0, 60.0, 80.0] and ans["p"] == 1.0
    assert ans["rounds"] == 2 and ans["frame"] == 79
    assert ans["description"] == "the red cup on the left of the table"
    with pytest.raises(MethodInputError, match="rtvg"):
        get_method("rtvg")(parse_log_lines(_lines()), parse_instruction("Give me the cup"))


def _rtvg_cards(validate: float, keep: float = 0.0):
    return load_cards(overrides={
        "event_localizer": {"describe_accuracy": 1.0, "describe_mh_penalty": 0.0,
                            "describe_mi_penalty": 0.0, "describe_po_penalty": 0.0,
                            "followup_keep_p": keep},
        "describe_grounder": {"accuracy_ss": 1.0, "accuracy_sc": 1.0, "box_sigma_frac": 0.0},
        "vlm": {"validate_accuracy": validate}})


def _rtvg_steps(recs):
    return [(r.extra["step"], getattr(r, "label", None)) for r in recs
            if str(r.extra.get("step", "")).startswith("rtvg")]


def test_rtvg_conversation_stops_at_yes_for_a_unique_description():
    # query 0: the cloth I wiped with, cloth_a; its look-alike cloth_b is on the other side, so
    # "the green cloth on the left" picks out one object: the validator says YES at once
    t = load_truth(FIXTURE)
    recs = simulated_records(t, 0, np.random.default_rng(0), cards=_rtvg_cards(1.0),
                             config=SimulatedConfig(dense=False, dtvg=False, rtvg=True))
    steps = _rtvg_steps(recs)
    assert steps[0] == ("rtvg_describe", "the green cloth on the left of the table")
    assert steps[1:] == [("rtvg_validate", "YES"), ("rtvg", None)]
    ans = get_method("rtvg")(_log(t, recs), parse_instruction(t.queries[0].instruction))
    np.testing.assert_allclose(ans["box"], t.queries[0].answer_box)
    assert ans["rounds"] == 1


def test_rtvg_conversation_runs_seven_rounds_when_never_unique():
    # query 1: the ball, hidden under the cup at the end: no description picks it out in the
    # last frame, the validator asks again; a video-LLM that never takes up the follow-up
    # question (followup_keep_p 0) runs 7 rounds (count >= 7), and the grounder boxes the
    # ball's carrier, the cup
    t = load_truth(FIXTURE)
    recs = simulated_records(t, 1, np.random.default_rng(0), cards=_rtvg_cards(1.0),
                             config=SimulatedConfig(dense=False, dtvg=False, rtvg=True))
    steps = _rtvg_steps(recs)
    assert [s for s, _ in steps].count("rtvg_describe") == 7
    assert all(lab != "YES" for s, lab in steps if s == "rtvg_validate")
    ans = get_method("rtvg")(_log(t, recs), parse_instruction(t.queries[1].instruction))
    np.testing.assert_allclose(ans["box"], t.queries[1].answer_box)
    assert ans["rounds"] == 7
    # a validator always wrong says "not unique" to the unique cloth: also 7 rounds
    recs = simulated_records(t, 0, np.random.default_rng(0), cards=_rtvg_cards(0.0),
                             config=SimulatedConfig(dense=False, dtvg=False, rtvg=True))
    assert [s for s, _ in _rtvg_steps(recs)].count("rtvg_validate") == 7


def test_rtvg_follow_up_keeps_the_object_and_resolves_it():
    # the same hidden ball, with a video-LLM that answers the follow-up about the object it
    # described (followup_keep_p 1): round 2 tells it apart (where it went), the validator says
    # YES, and the grounder boxes its holder, the cup
    t = load_truth(FIXTURE)
    recs = simulated_records(t, 1, np.random.default_rng(0), cards=_rtvg_cards(1.0, keep=1.0),
                             config=SimulatedConfig(dense=False, dtvg=False, rtvg=True))
    steps = _rtvg_steps(recs)
    assert [s for s, _ in steps] == ["rtvg_describe", "rtvg_validate"] * 2 + ["rtvg"]
    assert steps[1][1] != "YES" and steps[3][1] == "YES"
    assert steps[0][1] == steps[2][1]  # the same object described again
    ans = get_method("rtvg")(_log(t, recs), parse_instruction(t.queries[1].instruction))
    np.testing.assert_allclose(ans["box"], t.queries[1].answer_box)
    assert ans["rounds"] == 2


def test_rtvg_calls_leave_the_other_records_unchanged():
    t = load_truth(FIXTURE)
    base = simulated_records(t, 2, np.random.default_rng(5))
    more = simulated_records(t, 2, np.random.default_rng(5),
                             config=SimulatedConfig(rtvg=True))
    assert [r.to_dict() for r in more[:len(base)]] == [r.to_dict() for r in base]
    assert all(str(r.extra["step"]).startswith("rtvg") for r in more[len(base):])


# ------------------------------------------------------------------------------ ByteTrack, norfair

def _dense(frames, boxes_at):
    out = []
    for f in frames:
        bx = boxes_at(f)
        out.append({"kind": "detections", "source": "gdino", "frame": f, "boxes": bx,
                    "scores": [0.8] * len(bx), "labels": ["cup"] * len(bx), "step": "dense"})
    return out


def _cup(f):  # the cup slides right 4 px a frame
    return [100 + 4 * f, 200, 160 + 4 * f, 260]


BOWL = [400, 100, 470, 160]


def _pipeline_then(dense):
    """G2TR's calls: the event at 3 s, one cup kept at frame 24 (a bowl fails the label),
    SAM 2 prompted with it; then the dense stream."""
    return _lines(
        {"kind": "event_time", "source": "cogvlm2-video", "question": "q", "seconds": 3.0,
         "step": "event"},
        {"kind": "class", "source": "gpt-4o", "question": "q", "label": "cup", "step": "class"},
        {"kind": "detections", "source": "gdino", "frame": 24, "phrase": "cup",
         "boxes": [_cup(24), BOWL], "scores": [0.7, 0.6], "labels": ["cup", "bowl"],
         "step": "ground"},
        {"kind": "track", "source": "sam2", "start_frame": 24, "boxes": [_cup(24), None],
         "step": "track", "prompt_box": _cup(24)},
        *dense)


@pytest.mark.parametrize("name", ["bytetrack", "norfair"])
def test_propagation_follows_the_grounded_identity_to_the_last_frame(name):
    frames = list(range(0, 80, 3)) + [79]
    log = parse_log_lines(_pipeline_then(_dense(frames, lambda f: [BOWL, _cup(f)])))
    assert grounded_prompt(log) == (24, [float(x) for x in _cup(24)])
    ans = get_method(name)(log, parse_instruction("Give me the cup"))
    # the grounded cup, not the bowl, at the last frame; the trackers' constant-velocity
    # estimate runs one step (12 px) a stream frame, and 78 -> 79 is one video frame: within 6 px
    assert ans["tracked_frame"] == 79 and ans["grounded_frame"] == 24
    np.testing.assert_allclose(ans["box"], _cup(79), atol=6.0)
    assert ans["event_seconds"] == 3 and ans["p"] == 1.0


def test_propagation_when_the_object_is_no_longer_detected():
    # the cup is not detected after frame 51, and nothing re-prompts: ByteTrack reports only
    # matched tracks, so its last box is the cup's at 51; norfair keeps reporting the coasting
    # track to the end, extrapolated at the cup's last velocity (4 px a frame)
    frames = list(range(0, 80, 3)) + [79]
    log = parse_log_lines(_pipeline_then(_dense(
        frames, lambda f: [BOWL] + ([_cup(f)] if f <= 51 else []))))
    bt = get_method("bytetrack")(log, parse_instruction("Give me the cup"))
    assert bt["tracked_frame"] == 51
    np.testing.assert_allclose(bt["box"], _cup(51), atol=1.0)
    nf = get_method("norfair")(log, parse_instruction("Give me the cup"))
    assert nf["tracked_frame"] == 79
    assert _cup(51)[0] + 50 < nf["box"][0] < _cup(79)[0] + 15


@pytest.mark.parametrize("name", ["bytetrack", "norfair"])
def test_propagation_without_a_grounded_box_or_stream(name):
    frames = list(range(0, 80, 3))
    lines = _lines(
        {"kind": "track", "source": "sam2", "start_frame": 24, "boxes": [None],
         "step": "track", "prompt_box": [0, 0, 0, 0]},
        *_dense(frames, lambda f: [_cup(f)]))
    assert get_method(name)(parse_log_lines(lines), parse_instruction("cup"))["box"] is None
    with pytest.raises(MethodInputError, match="dense"):
        get_method(name)(parse_log_lines(_lines()), parse_instruction("cup"))


# ------------------------------------------------------------------------------ cards, calibration

def test_misspecified_cards():
    from experiments.table1 import misspecified
    from models.engine_cards import engine_cards

    c = engine_cards()
    m = misspecified(c)
    assert m.event_time.sigma_s == pytest.approx(2 * c.event_time.sigma_s)
    assert m.event_time.outlier_p == pytest.approx(min(0.95, 2 * c.event_time.outlier_p))
    assert m.choice.accuracy == pytest.approx(c.choice.accuracy - 0.1)
    assert m.detector.label_accuracy == pytest.approx(c.detector.label_accuracy - 0.1)
    assert m.detector.box_sigma_px == pytest.approx(2 * c.detector.box_sigma_px)
    assert m.occluder.accuracy == pytest.approx(c.occluder.accuracy - 0.1)
    assert m.detector.p_detect == c.detector.p_detect


def test_calibration_figures_by_hand():
    from experiments.table1 import calibration, fit_temperature, scaled

    p = np.array([0.9, 0.9, 0.9, 0.9, 0.2])
    ok = np.array([1, 1, 0, 1, 0])
    c = calibration(p, ok)
    # bins: 0.9 (4 answers, 3 right) and 0.2 (1, none right): 0.8 |0.9 - 0.75| + 0.2 |0.2 - 0|
    assert c["ece"] == pytest.approx(0.8 * 0.15 + 0.2 * 0.2, abs=1e-4)
    assert c["brier"] == pytest.approx((3 * 0.01 + 0.81 + 0.04) / 5, abs=1e-4)
    assert c["nll"] == pytest.approx(-(3 * math.log(0.9) + math.log(0.1) + math.log(0.8)) / 5,
                                     abs=1e-4)
    # all p = 0.9 and 60% right: the NLL temperature takes p to 0.6
    pp = np.full(10, 0.9)
    t = fit_temperature(pp, np.array([1] * 6 + [0] * 4, dtype=float))
    assert scaled(pp, t)[0] == pytest.approx(0.6, abs=1e-3)


# ------------------------------------------------------------------------------ runner, rows

def _square(x):
    return x * x


def test_run_jobs_on_a_local_cluster_keeps_the_order():
    from experiments.cluster import run_jobs

    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        out = run_jobs(_square, [(i,) for i in range(6)], "local", workers=1, progress=False)
    assert out == [0, 1, 4, 9, 16, 25]
    assert run_jobs(_square, [(3,)], None, progress=False) == [9]


def test_tiny_table_has_every_row_and_reruns_the_same(tmp_path):
    from experiments.table1 import METHODS, read_rows, run_table1

    out = run_table1(pairs=2, seeds=1, scheduler=None, corpus_seed=0, fit_seed=1,
                     progress=False, results=tmp_path)
    assert set(out["methods"]) == set(METHODS)
    for m in METHODS:
        assert 0.0 <= out["methods"][m]["overall"] <= 100.0
    for m in ("belief", "belief+dense", "belief-fitted", "belief-misspecified"):
        c = out["calibration"][m]
        assert c["fitted_on"] == "corpus seed 1" and 0.0 <= c["ece"] <= 1.0
    rows = read_rows(tmp_path / "table1_rows.csv")
    rep = [r for r in rows if r["corpus_seed"] == 0]
    assert len(rep) == out["n_answers"] * len(METHODS)
    assert {r["method"] for r in rows if r["corpus_seed"] == 1} == \
        {"belief", "belief+dense", "belief-fitted", "belief-misspecified"}
    assert (tmp_path / "table1_reliability.png").stat().st_size > 0
    assert (tmp_path / "table1_model_time.png").stat().st_size > 0
    # belief-adaptive asks on demand: its model seconds are its own calls', not the log's
    ad = [r for r in rep if r["method"] == "belief-adaptive"]
    g2 = [r for r in rep if r["method"] == "g2tr"]
    assert len(ad) == len(g2) and all(r["model_s"] > 0 for r in ad)
    assert out["methods"]["belief-adaptive"]["model_s_per_query"] == pytest.approx(
        sum(r["model_s"] for r in ad) / len(ad), abs=0.01)
    assert out["calibration"]["belief-adaptive"]["fitted_on"] is None
    first = (tmp_path / "table1_rows.csv").read_text()
    run_table1(pairs=2, seeds=1, scheduler=None, corpus_seed=0, fit_seed=1, progress=False,
               results=tmp_path)
    strip = [line.rsplit(",", 1)[0] for line in first.splitlines()]  # time_s is wall time
    again = [line.rsplit(",", 1)[0] for line in
             (tmp_path / "table1_rows.csv").read_text().splitlines()]
    assert again == strip
    with pytest.raises(ValueError, match="fit_seed"):
        run_table1(pairs=2, seeds=1, scheduler=None, corpus_seed=1, fit_seed=1)


def test_sweeps_tiny(tmp_path):
    from experiments.sweeps import CHOOSER, OUTLIER, noise_for, run_sweeps

    assert noise_for("outlier", 0.3) == {"event_localizer": {
        "base_err": 0.3, "mh_err": 0.0, "mi_err": 0.0, "sc_err": 0.0}}
    out = run_sweeps(pairs=2, seeds=1, scheduler=None, results=tmp_path, progress=False)
    for sweep, values in (("outlier", OUTLIER), ("chooser", CHOOSER)):
        for m in ("g2tr", "belief"):
            pts = out["sweeps"][sweep][m]
            assert [p["value"] for p in pts] == list(values)
            assert all(0.0 <= p["accuracy"] <= 100.0 and p["n"] >= 2 for p in pts)
    assert (tmp_path / "sweep_outlier.png").stat().st_size > 0
    assert (tmp_path / "sweep_chooser.png").stat().st_size > 0


def test_platt_map_recovers_the_map_answers_were_drawn_with() -> None:
    from experiments.table1 import fit_platt, platt

    rng = np.random.default_rng(3)
    p = rng.uniform(0.05, 0.99, 20000)
    truth_a, truth_b = 0.4, 0.5  # an overconfident model, biased low
    ok = (rng.uniform(size=p.size) < platt(p, truth_a, truth_b)).astype(float)
    a, b = fit_platt(p, ok)
    assert a == pytest.approx(truth_a, abs=0.05) and b == pytest.approx(truth_b, abs=0.08)
    # the identity map is platt(p, 1, 0)
    np.testing.assert_allclose(platt(p, 1.0, 0.0), np.clip(p, 1e-6, 1 - 1e-6), rtol=1e-9)
