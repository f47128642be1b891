"""HOTA/MOTA/IDF1 by TrackEval: closed forms on hand-made sequences, and our CLEAR counts equal
TrackEval's on the bench's stream for every tracker."""

from __future__ import annotations

import sys

import numpy as np
import pytest

from experiments.bench import _run_bytetrack, _run_norfair, _run_ours, make_stream, quality
from experiments.mot_metrics import clear_counts, sequence_data, standard_metrics
from g2tr_belief.adapters import MotTable, format_mot, parse_mot

BOX = np.array([[0.0, 0.0, 10.0, 10.0]])


def test_closed_forms_of_an_identity_switch() -> None:
    """One object seen 4 frames, tracked exactly, by track 5 then track 6 from frame 2."""
    gt = [(np.array([0]), BOX)] * 4
    pred = [(np.array([5]), BOX)] * 2 + [(np.array([6]), BOX)] * 2
    m = standard_metrics(gt, pred)
    assert m["by"] == "trackeval 1.3.0"
    assert m["mota"] == pytest.approx(1 - 1 / 4)  # one switch in 4 truth boxes
    assert m["id_switches"] == 1 and m["tp"] == 4 and m["fp"] == 0 and m["fn"] == 0
    # IDF1: the best one-to-one id map keeps 2 of 4 boxes: 2*2 / (2*2 + 2 + 2)
    assert m["idf1"] == pytest.approx(0.5)
    # HOTA: every box is a detection TP at every threshold (IoU 1), DetA = 1; each match's
    # association is 2 / (2 + 2 missed + 0), AssA = 1/2; HOTA = sqrt(DetA * AssA)
    assert m["deta"] == pytest.approx(1.0) and m["assa"] == pytest.approx(0.5)
    assert m["hota"] == pytest.approx(np.sqrt(0.5))
    ours = clear_counts(gt, pred)
    assert ours["mota"] == pytest.approx(m["mota"]) and ours["id_switches"] == 1


def test_misses_and_false_positives_closed_form() -> None:
    gt = [(np.array([0, 1]), np.array([[0, 0, 10, 10], [50, 50, 60, 60]], float))] * 2
    # frame 0: both found; frame 1: the second missed, a false box far away
    pred = [(np.array([1, 2]), gt[0][1]),
            (np.array([1, 3]), np.array([[0, 0, 10, 10], [200, 200, 210, 210]], float))]
    m = standard_metrics(gt, pred)
    assert (m["tp"], m["fp"], m["fn"], m["id_switches"]) == (3, 1, 1, 0)
    assert m["mota"] == pytest.approx(1 - 2 / 4)
    assert m["recall"] == pytest.approx(3 / 4) and m["precision"] == pytest.approx(3 / 4)
    # IDF1 = 2 IDTP / (2 IDTP + IDFP + IDFN) = 6 / (6 + 1 + 1)
    assert m["idf1"] == pytest.approx(6 / 8)
    ours = clear_counts(gt, pred)
    assert {k: ours[k] for k in ("tp", "fp", "fn", "id_switches")} == \
        {"tp": 3, "fp": 1, "fn": 1, "id_switches": 0}


def test_mot_files_in_equal_frames_in() -> None:
    gt = parse_mot(["1,1,0,0,10,10,1,1,1", "2,1,0,0,10,10,1,1,1", "3,1,0,0,10,10,1,1,1"])
    res = parse_mot(["1,7,0,0,10,10,1,-1,-1,-1", "3,7,1,0,10,10,1,-1,-1,-1"])
    a = standard_metrics(gt, res, n_frames=3)
    b = standard_metrics([(np.array([1]), BOX)] * 3,
                         [(np.array([7]), BOX), (np.zeros(0, np.int64), np.zeros((0, 4))),
                          (np.array([7]), BOX + [1, 0, 1, 0])])
    assert a == b and a["fn"] == 1 and a["tp"] == 2
    assert isinstance(res, MotTable) and format_mot(res).startswith("1,7,0,0,10,10,1,")
    d = sequence_data(gt, res, 3)
    assert d["num_gt_ids"] == 1 and d["num_tracker_ids"] == 1 and d["num_tracker_dets"] == 2


@pytest.mark.parametrize("run", [_run_ours, _run_bytetrack, _run_norfair],
                         ids=["ours", "bytetrack", "norfair"])
def test_our_clear_counts_equal_trackevals(run) -> None:  # type: ignore[no-untyped-def]
    stream = make_stream(6, 250, np.random.default_rng(7))
    _, _, reported = run(stream, True)
    gt = [(np.arange(6), stream.truth[f]) for f in range(250)]
    te, ours = standard_metrics(gt, reported), clear_counts(gt, reported)
    for k in ("mota", "recall", "precision"):
        assert ours[k] == pytest.approx(te[k], abs=1e-3), k
    for k in ("tp", "fp", "fn", "id_switches"):
        assert ours[k] == te[k], k
    assert 0 < te["hota"] <= 1 and 0 < te["idf1"] <= 1


def test_bench_quality_without_trackeval(monkeypatch) -> None:  # type: ignore[no-untyped-def]
    stream = make_stream(2, 30, np.random.default_rng(1))
    _, _, reported = _run_ours(stream, True)
    full = quality(stream.truth, reported)
    monkeypatch.setitem(sys.modules, "trackeval", None)
    monkeypatch.setitem(sys.modules, "trackeval.metrics", None)
    fall = quality(stream.truth, reported)
    assert fall["by"].startswith("g2tr (HOTA/MOTA/IDF1 need TrackEval") and "hota" not in fall
    assert fall["mota"] == pytest.approx(full["mota"], abs=1e-3)


def test_belief_tracks_out_are_scored_by_trackeval(tmp_path) -> None:  # type: ignore[no-untyped-def]
    """The tiny story's noise-free detections: the belief's tracks written as a MOTChallenge
    results file and scored by TrackEval against the story's gt.txt find every box, no switch."""
    from viz.conftest import N, frames, write_tiny

    from g2tr_belief import Belief, read_log
    from g2tr_belief.adapters import read_mot, tracks_to_mot, write_mot

    log_path, _ = write_tiny(tmp_path)
    b = Belief.from_log(read_log(log_path))
    b.advance()
    fr = frames()
    rows = [(f, 1 if name == "cup" else 2, bx) for f in range(N) for name, bx in fr[f]]
    gt = MotTable.from_rows([r[0] for r in rows], [r[1] for r in rows], [r[2] for r in rows])
    write_mot(tmp_path / "gt.txt", gt, kind="gt")
    write_mot(tmp_path / "res.txt", tracks_to_mot(b))
    m = standard_metrics(read_mot(tmp_path / "gt.txt"), read_mot(tmp_path / "res.txt"),
                         n_frames=N)
    assert (m["gt"], m["tp"], m["fp"], m["fn"], m["id_switches"]) == (55, 55, 0, 0, 0)
    assert m["mota"] == 1.0 and m["idf1"] == 1.0
    # HOTA is below 1: the tracks' boxes are the Kalman estimates, which trail the moving cup
    assert 0.9 < m["hota"] < 1.0 and m["motp"] < 1.0
