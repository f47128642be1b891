"""The speed-ups give the same numbers as the code they replace (cross-implementation checks)."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.special import logsumexp

from g2tr_belief import Detections
from g2tr_belief.geometry import overlap_fraction, overlap_fractions
from g2tr_belief.history import TrackView
from g2tr_belief.measurements import MeasurementBuilder
from g2tr_belief.tracking.association import logsumexp_rows
from g2tr_belief.tracking.tracks import HistoryLog


def test_logsumexp_rows_is_scipys_bit_for_bit(rng: np.random.Generator) -> None:
    for _ in range(300):
        n, k = int(rng.integers(1, 20)), int(rng.integers(1, 6))
        a = rng.integers(0, 30, (n, k)).astype(float) * 2.1972245773362196  # ties in each row
        if rng.random() < 0.5:
            a = rng.normal(0.0, 40.0, (n, k))
        np.testing.assert_array_equal(logsumexp_rows(a), logsumexp(a, axis=1, keepdims=True))
    inf = np.array([[-np.inf, 0.0], [-np.inf, -np.inf]])  # non-finite rows go to scipy
    np.testing.assert_array_equal(logsumexp_rows(inf), logsumexp(inf, axis=1, keepdims=True))


@pytest.mark.parametrize("labels", [("cup",), ("Green cup",), ("hand",)])
def test_one_record_frames_build_as_the_general_path_does(rng: np.random.Generator,
                                                         labels: tuple[str, ...]) -> None:
    mb = MeasurementBuilder(0.5)
    for m in (0, 1, 2, 7):
        xy = rng.integers(0, 50, (m, 2)).astype(float)  # repeated corners: ties broken by score
        boxes = np.concatenate([xy, xy + rng.integers(5, 9, (m, 2))], axis=1)
        det = Detections(source="hand-detector" if labels == ("hand",) else "det", frame=3,
                         boxes=boxes, scores=rng.random(m).round(1), labels=labels * m)
        fast = mb._build_one(3, det)
        slow = mb._build_general(3, [det], True)
        assert fast is not None
        for f in ("frame", "labels", "colors", "dense", "steps", "hands", "hand_detector"):
            assert getattr(fast, f) == getattr(slow, f), f
        for f in ("boxes", "scores", "run_ids"):
            np.testing.assert_array_equal(getattr(fast, f), getattr(slow, f))
        assert fast.appearance is None and slow.appearance is None
    mixed = Detections(source="d", frame=3, boxes=np.zeros((2, 4)) + [0, 0, 1, 1],
                       scores=np.ones(2), labels=("cup", "hand"))
    assert mb._build_one(3, mixed) is None  # two kinds of label: the general path


def test_overlap_fractions_equal_overlap_fraction(rng: np.random.Generator) -> None:
    a = np.array([10.0, 10.0, 30.0, 25.0])
    xy = rng.uniform(0, 40, (200, 2))
    b = np.concatenate([xy, xy + rng.uniform(0.5, 20, (200, 2))], axis=1)
    np.testing.assert_array_equal(overlap_fractions(a, b), [overlap_fraction(a, x) for x in b])


def test_history_rows_by_track_follow_appends() -> None:
    log = HistoryLog(2)
    log.append(0, np.array([1, 2]), np.zeros((2, 4)), True)
    assert log.rows_of(2).tolist() == [1]
    log.append(1, np.array([2, 5]), np.ones((2, 4)), False)  # the index is rebuilt after this
    assert log.rows_of(2).tolist() == [1, 2] and log.rows_of(5).tolist() == [3]
    assert log.rows_of(9).tolist() == [] and log.rows_of(2, up_to_frame=0).tolist() == [1]


def test_track_view_seen_arrays_are_taken_once_and_read_only() -> None:
    tv = TrackView(id=1, frames=np.arange(4), boxes=np.arange(16.0).reshape(4, 4),
                   seen=np.array([True, False, True, False]))
    assert tv.seen_frames.tolist() == [0, 2] and tv.n_seen == 2 and tv.last_seen == 2
    with pytest.raises(ValueError):
        tv.seen_boxes[0, 0] = 1.0


def test_hysteresis_turns_equal_the_walk(rng: np.random.Generator) -> None:
    from g2tr_belief.interaction import _hysteresis_turns, _hysteresis_walk

    for _ in range(400):
        n = int(rng.integers(1, 400))
        x = np.cumsum(rng.normal(0.0, 1.0, n)) if rng.random() < 0.7 else \
            rng.integers(0, 5, n).astype(float)  # ties and exact steps of h
        h = float(rng.choice([0.0, 0.5, 1.0, 3.0]))
        assert _hysteresis_turns(x, h) == _hysteresis_walk(x.tolist(), h)


def test_final_run_start_equals_the_walk_back(rng: np.random.Generator) -> None:
    from g2tr_belief.arrival import _final_run_start

    for _ in range(400):
        n = int(rng.integers(1, 60))
        d = np.cumsum(rng.integers(1, 4, n))
        present, unknown = rng.random(n) < 0.6, rng.random(n) < 0.2
        present &= ~unknown
        gap = int(rng.integers(0, 6))
        start = None
        for i in range(n - 1, -1, -1):
            if present[i]:
                start = i
            elif not unknown[i] and start is not None and int(d[start]) - int(d[i]) > gap:
                break
        assert _final_run_start(present, unknown, d, gap) == start


def test_seen_boxes_at_equal_box_at(rng: np.random.Generator) -> None:
    from g2tr_belief.history import SeenBoxes

    views = []
    for k in range(6):
        f = np.sort(rng.choice(np.arange(3, 60), int(rng.integers(1, 30)), replace=False))
        xy = rng.uniform(0, 100, (len(f), 2))
        views.append(TrackView(id=k, frames=f, boxes=np.concatenate([xy, xy + 5], axis=1),
                               seen=rng.random(len(f)) < 0.7))
    sb = SeenBoxes(views)
    for frame in range(-2, 70):
        boxes, ok = sb.boxes_at(frame)
        for v, b, o in zip(views, boxes, ok, strict=True):
            want = v.box_at(frame)
            assert o == (want is not None)
            if want is not None:
                np.testing.assert_array_equal(b, want)


def test_frame_boxes_read_as_the_dict_they_replace(rng: np.random.Generator) -> None:
    from g2tr_belief.arrival import arrivals
    from g2tr_belief.history import FrameBoxes

    fb, plain = FrameBoxes(), {}
    for f in range(0, 40, 2):
        xy = rng.uniform(0, 50, (int(rng.integers(0, 4)), 2))
        b = np.concatenate([xy, xy + 20], axis=1)
        fb.append(f, b)
        plain[f] = b
    assert list(fb) == list(plain) and len(fb) == len(plain) and 3 not in fb and 4 in fb
    for f in plain:
        np.testing.assert_array_equal(fb[f], plain[f])
    frames = np.arange(0, 40, 2)
    views = [TrackView(id=0, frames=frames, boxes=np.tile([10.0, 10.0, 30.0, 30.0], (20, 1)),
                       seen=np.ones(20, dtype=bool))]
    for d in (frames, frames[::2]):
        a, b = arrivals(views, fb, d, 10.0), arrivals(views, plain, d, 10.0)
        assert a.keys() == b.keys()
        for k in a:
            assert a[k].frame == b[k].frame
            np.testing.assert_array_equal(a[k].present, b[k].present)


def test_moving_rows_apart_give_the_batch_numbers(monkeypatch: pytest.MonkeyPatch) -> None:
    """Predicting and updating the moving rows alone (many still rows) changes no number."""
    from g2tr_belief.tracking import tracker as trk

    rng = np.random.default_rng(3)
    start = rng.uniform(50, 500, (8, 2))
    vel = rng.normal(0, 1.5, (8, 2))
    frames = []
    for f in range(600):  # object i leaves at 60 + 50 i (dormant then), the odd ones come back
        on = [i for i in range(8) if f < 60 + 50 * i or (i % 2 and f > 450)]
        c = start[on] + vel[on] * min(f, 40) + rng.normal(0, 0.5, (len(on), 2))
        frames.append((np.concatenate([c - 15, c + 15], axis=1), rng.uniform(0.5, 1, len(on))))
    states = []
    for least in (10**9, 1):  # never apart, apart whenever a quarter of the rows are still
        monkeypatch.setattr(trk, "_MIN_STILL_APART", least)
        t = trk.MultiObjectTracker()
        for f, (b, sc) in enumerate(frames):
            t.step(f, b, sc, labels=["cup"] * len(b))
            if f == 300 and len(t):
                t.set_box(int(t.track_ids[0]), [10.0, 10.0, 40.0, 40.0])  # a frozen row
        states.append(t.to_state())
    assert int((np.asarray(states[1]["status"]) == int(trk.TrackStatus.DORMANT)).sum()) >= 2
    for k, v in states[0].items():
        np.testing.assert_array_equal(np.asarray(v), np.asarray(states[1][k]), err_msg=k)


def test_history_index_merged_on_appends_equals_a_full_sort(rng: np.random.Generator) -> None:
    log = HistoryLog(4)
    for f in range(200):
        ids = np.sort(rng.choice(30, int(rng.integers(0, 6)), replace=False)).astype(np.int64)
        log.append(f, ids, np.zeros((len(ids), 4)), True)
        if rng.random() < 0.2:  # the index brought up to date now and then
            for k in rng.integers(0, 30, 3).tolist():
                want = np.flatnonzero(log.track[: log.n] == k)
                np.testing.assert_array_equal(log.rows_of(k), want)
    log.rows_of(0)
    np.testing.assert_array_equal(log._by_track, np.argsort(log.track[: log.n], kind="stable"))
