"""Order of observations, checkpoints and the posterior's invariants."""

from pathlib import Path

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from g2tr_belief import Belief, CheckpointError, Detections, Track, read_log

DATA = Path(__file__).resolve().parents[1] / "data"
LOGS = {"visible_pick": "Give me the cup I moved", "cover_then_move": "Give me the ball",
        "wipe_wrong_time": "the cloth I wiped the table with"}


def _same(a, b):
    da, db = a.to_dict(), b.to_dict()
    assert len(da["candidates"]) == len(db["candidates"])
    np.testing.assert_allclose(da["box"], db["box"], atol=1e-9)
    assert da["p"] == pytest.approx(db["p"], abs=1e-9)
    for ca, cb in zip(da["candidates"], db["candidates"], strict=True):
        assert ca["p"] == pytest.approx(cb["p"], abs=1e-9)


@settings(max_examples=8, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(seed=st.integers(0, 2**32 - 1), name=st.sampled_from(sorted(LOGS)))
def test_order_of_observations_does_not_change_the_answer(seed, name):
    log = read_log(DATA / f"{name}.jsonl")
    ref = Belief.from_log(log).posterior(LOGS[name])
    recs = list(log.records)
    np.random.default_rng(seed).shuffle(recs)
    b = Belief(log.video)
    b.feed(recs)
    _same(ref, b.posterior(LOGS[name]))


@pytest.mark.parametrize("name", sorted(LOGS))
@pytest.mark.parametrize("stop", [20, 45, 80])
def test_checkpoint_restored_mid_stream_gives_the_same_answer(tmp_path, name, stop):
    log = read_log(DATA / f"{name}.jsonl")
    ref = Belief.from_log(log).posterior(LOGS[name])
    early = [r for r in log.records if not isinstance(r, Detections) or r.frame <= stop]
    late = [r for r in log.records if isinstance(r, Detections) and r.frame > stop]
    b = Belief(log.video)
    b.feed(early)
    b.advance(stop)
    path = tmp_path / "belief.json"
    b.save(path)
    assert not (tmp_path / "belief.json.tmp").exists()
    restored = Belief.load(path)
    restored.feed(late)
    _same(ref, restored.posterior(LOGS[name]))


def test_late_record_for_a_stepped_frame_is_refused():
    log = read_log(DATA / "visible_pick.jsonl")
    b = Belief(log.video)
    b.feed([r for r in log.records if not isinstance(r, Detections) or r.frame <= 30])
    b.advance(30)
    det = next(r for r in log.records if isinstance(r, Detections) and r.frame == 10)
    with pytest.raises(ValueError, match="frame 10 arrived after"):
        b.observe(det)


def test_bad_checkpoint_names_the_file(tmp_path):
    p = tmp_path / "x.json"
    p.write_text('{"format": "something else"}')
    with pytest.raises(CheckpointError, match="x.json"):
        Belief.load(p)


def test_tracker_run_boxes_join_one_track_and_null_frames_are_kept():
    log = read_log(DATA / "cover_then_move.jsonl")
    # a SAM-2 run of the ball: seen to frame 37, then null (hidden) to the end
    boxes = [[185.0, 285.0, 215.0, 315.0]] * 38 + [None] * 52
    run = Track(source="sam2", start_frame=0,
                boxes=np.array([b if b else [np.nan] * 4 for b in boxes]))
    assert run.visible.sum() == 38 and run.end_frame == 90
    b = Belief(log.video)
    b.feed([*log.records, run])
    post = b.posterior("Give me the ball")
    np.testing.assert_allclose(post.box, [465, 315, 535, 385], atol=0.5)
    # the run did not create a second ball track
    assert len(b.track_views()) == 2


def test_no_object_ever_seen_gives_no_box_and_zero_p():
    log = read_log(DATA / "visible_pick.jsonl")
    b = Belief(log.video)
    post = b.posterior("Give me the ball")
    assert post.box is None and post.p == 0.0 and post.candidates == ()
