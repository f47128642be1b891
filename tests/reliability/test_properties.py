"""Property tests (issue 6, item 6): random valid logs never crash the engine, the readers refuse
junk only with their documented error, and permuting detections within a frame does not change
the answer."""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from g2tr_belief import Belief, read_log
from g2tr_belief.observations import (
    Choice,
    ClassAnswer,
    Detections,
    EventTime,
    LogError,
    ObservationLog,
    Occluder,
    Parse,
    Track,
    VideoInfo,
    parse_log_lines,
    write_log,
)
from scenes.script import ScriptError, load_script

DATA = Path(__file__).resolve().parents[1] / "data"
WORDS = ["cup", "ball", "cloth", "box", "green cup", "red ball", "hand", "object"]
INSTRUCTIONS = ["give me the cup", "Give me the cup I moved", "give me the ball",
                "the cloth I wiped the table with", "the second cup I moved",
                "give me the green cup", "the ball under the cup", "pick up the red box"]


MIN_PX = 8.0


@st.composite
def boxes_in(draw: st.DrawFn, w: int, h: int) -> list[float]:
    x1 = draw(st.floats(-20, w - 2, allow_nan=False))
    y1 = draw(st.floats(-20, h - 2, allow_nan=False))
    # at least MIN_PX; the 1 px case has its own test below (test_one_pixel_boxes_...)
    bw = draw(st.floats(MIN_PX, w / 2, allow_nan=False))
    bh = draw(st.floats(MIN_PX, h / 2, allow_nan=False))
    return [x1, y1, x1 + bw, y1 + bh]


@st.composite
def logs(draw: st.DrawFn) -> ObservationLog:
    n = draw(st.integers(2, 40))
    w, h = draw(st.sampled_from([(64, 48), (640, 480)]))
    video = VideoInfo(source="video", fps=draw(st.sampled_from([5.0, 10.0, 30.0])), size=(w, h),
                      n_frames=n)
    frame = st.integers(0, n - 1)
    recs: list[object] = []
    dense_frames = draw(st.lists(frame, unique=True, max_size=n))
    for f in dense_frames:
        k = draw(st.integers(0, 5))
        recs.append(Detections(source="det", frame=f,
                               boxes=np.array([draw(boxes_in(w, h)) for _ in range(k)]),
                               scores=np.array([draw(st.floats(0, 1)) for _ in range(k)]),
                               labels=tuple(draw(st.sampled_from(WORDS)) for _ in range(k))))
    for _ in range(draw(st.integers(0, 3))):
        k = draw(st.integers(1, 3))
        recs.append(Detections(source="gdino", frame=draw(frame),
                               boxes=np.array([draw(boxes_in(w, h)) for _ in range(k)]),
                               scores=np.full(k, 0.5), labels=("cup",) * k,
                               phrase=draw(st.sampled_from(WORDS))))
    for _ in range(draw(st.integers(0, 3))):
        recs.append(EventTime(source="cogvlm2", question=draw(st.sampled_from(["when?", "q2"])),
                              seconds=draw(st.floats(0, n / video.fps))))
    for _ in range(draw(st.integers(0, 2))):
        recs.append(ClassAnswer(source="gpt-4o", question="which?",
                                label=draw(st.sampled_from(WORDS))))
    for _ in range(draw(st.integers(0, 3))):
        k = draw(st.integers(1, 4))
        recs.append(Choice(source="gpt-4o", frame=draw(frame), question="which?",
                           options=np.array([draw(boxes_in(w, h)) for _ in range(k)]),
                           chosen=draw(st.integers(0, k - 1))))
    for _ in range(draw(st.integers(0, 2))):
        start = draw(frame)
        m = draw(st.integers(1, n - start))
        bx = [draw(st.one_of(st.none(), boxes_in(w, h))) for _ in range(m)]
        recs.append(Track(source="sam2", start_frame=start,
                          boxes=np.array([b or [np.nan] * 4 for b in bx]).reshape(-1, 4)))
    for _ in range(draw(st.integers(0, 2))):
        recs.append(Occluder(source="gpt-4o", frame=draw(frame), question="what hid it?",
                             box=tuple(draw(boxes_in(w, h)))))  # type: ignore[arg-type]
    if draw(st.booleans()):
        recs.append(Parse(source="gpt-4o", instruction=draw(st.sampled_from(INSTRUCTIONS)),
                          temporal_question="when?", object_question="which?", action="give"))
    # a repeated identical record is refused by the reader (a duplicate); keep the first
    uniq = {json.dumps(r.to_dict(), sort_keys=True): r for r in reversed(recs)}  # type: ignore[attr-defined]
    recs = list(reversed(list(uniq.values())))
    order = draw(st.permutations(range(len(recs))))
    return ObservationLog(video=video, records=tuple(recs[i] for i in order))  # type: ignore[misc]


def _healthy(post) -> None:  # type: ignore[no-untyped-def]
    ps = [c.p for c in post.candidates]
    assert all(math.isfinite(p) and 0.0 <= p <= 1.0 + 1e-12 for p in ps)
    assert sum(ps) <= 1.0 + 1e-9 and ps == sorted(ps, reverse=True)
    assert not np.isnan(post.event_logp).any()
    for name, v in post.contributions.items():
        assert not np.isnan(np.asarray(v, dtype=np.float64)).any(), name
    assert all(math.isfinite(p) for p in post.target_p.values())
    assert all(math.isfinite(m) for _, m in post.segment_p)
    json.dumps(post.to_dict(), allow_nan=False)


@settings(max_examples=60, deadline=None, suppress_health_check=[HealthCheck.too_slow,
                                                                 HealthCheck.data_too_large])
@given(log=logs(), instruction=st.sampled_from(INSTRUCTIONS))
def test_random_valid_logs_never_crash_the_engine(tmp_path_factory: pytest.TempPathFactory,
                                                  log: ObservationLog, instruction: str) -> None:
    post = Belief.from_log(log).posterior(instruction)
    _healthy(post)
    # what the engine accepts, the writer and the reader agree on
    p = tmp_path_factory.mktemp("log") / "o.jsonl"
    write_log(p, log.video, log.records)
    back = read_log(p)
    assert back.video == log.video and back.records == log.records


@settings(max_examples=200, deadline=None)
@given(lines=st.lists(st.one_of(
    st.binary(max_size=80),
    st.text(max_size=80),
    st.builds(json.dumps, st.recursive(
        st.none() | st.booleans() | st.floats() | st.integers() | st.text(max_size=8),
        lambda c: st.lists(c, max_size=4) | st.dictionaries(
            st.sampled_from(["kind", "source", "frame", "boxes", "scores", "labels", "fps",
                             "size", "n_frames", "seconds", "question", "options", "chosen",
                             "start_frame", "box", "label", "phrase", "format"]), c,
            max_size=6), max_leaves=12))),
    max_size=6), video_first=st.booleans(), lenient=st.booleans())
def test_the_log_reader_raises_only_log_error(lines: list[bytes | str], video_first: bool,
                                              lenient: bool) -> None:
    if video_first:
        lines = ['{"kind": "video", "fps": 10, "size": [64, 48], "n_frames": 20}', *lines]
    try:
        log = parse_log_lines(lines, file="x.jsonl", lenient=lenient)
    except LogError as e:
        assert str(e).startswith("x.jsonl") and "\n" not in str(e)
        return
    for rec in log.records:
        json.dumps(rec.to_dict(), allow_nan=False)


@settings(max_examples=100, deadline=None)
@given(doc=st.recursive(
    st.none() | st.booleans() | st.floats() | st.integers() | st.text(max_size=8),
    lambda c: st.lists(c, max_size=4) | st.dictionaries(st.text(max_size=8), c, max_size=5),
    max_leaves=20), mutate=st.sampled_from(["raw", "into_demo"]))
def test_the_scene_reader_raises_only_script_error(tmp_path_factory: pytest.TempPathFactory,
                                                   doc: object, mutate: str) -> None:
    import scenes

    if mutate == "into_demo":  # a valid script with one key replaced by junk
        d = json.loads(scenes.library_path().read_text())
        key = sorted(d)[hash(json.dumps(doc, default=str)) % len(d)]
        d[key] = doc
        doc = d
    p = tmp_path_factory.mktemp("scene") / "s.scene.json"
    p.write_text(json.dumps(doc))
    try:
        load_script(p)
    except ScriptError as e:
        assert "\n" not in str(e)


def _permuted(log: ObservationLog, rng: np.random.Generator) -> ObservationLog:
    out = []
    for r in log.records:
        if isinstance(r, Detections) and len(r.boxes) > 1:
            k = rng.permutation(len(r.boxes))
            r = Detections(source=r.source, frame=r.frame, boxes=r.boxes[k], scores=r.scores[k],
                           labels=tuple(r.labels[i] for i in k), phrase=r.phrase,
                           latency_s=r.latency_s, extra=dict(r.extra))
        out.append(r)
    order = rng.permutation(len(out))
    return ObservationLog(video=log.video, records=tuple(out[i] for i in order))


STORIES = {"visible_pick": "Give me the cup I moved", "cover_then_move": "Give me the ball",
           "wipe_wrong_time": "the cloth I wiped the table with", "taken_out": "give me the ball"}


@settings(max_examples=12, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(seed=st.integers(0, 2**32 - 1), name=st.sampled_from(sorted(STORIES)))
def test_permuting_detections_within_a_frame_does_not_change_the_answer(seed: int,
                                                                        name: str) -> None:
    log = read_log(DATA / f"{name}.jsonl")
    ref = Belief.from_log(log).posterior(STORIES[name]).to_dict()
    got = Belief.from_log(_permuted(log, np.random.default_rng(seed))).posterior(
        STORIES[name]).to_dict()
    np.testing.assert_allclose(got["box"], ref["box"], atol=1e-6)
    assert got["p"] == pytest.approx(ref["p"], abs=1e-6)
    assert [c["p"] for c in got["candidates"]] == pytest.approx(
        [c["p"] for c in ref["candidates"]], abs=1e-6)


@settings(max_examples=15, deadline=None, suppress_health_check=[HealthCheck.too_slow,
                                                                 HealthCheck.data_too_large])
@given(log=logs(), seed=st.integers(0, 2**32 - 1), instruction=st.sampled_from(INSTRUCTIONS))
def test_permuting_random_logs_keeps_the_answer_box_and_p(log: ObservationLog, seed: int,
                                                          instruction: str) -> None:
    ref = Belief.from_log(log).posterior(instruction)
    got = Belief.from_log(_permuted(log, np.random.default_rng(seed))).posterior(instruction)
    assert (ref.box is None) == (got.box is None)
    if ref.box is not None:
        np.testing.assert_allclose(got.box, ref.box, atol=1e-6)
    assert got.p == pytest.approx(ref.p, abs=1e-6)


TINY = [  # found by test_random_valid_logs_never_crash_the_engine (hypothesis), then shrunk
    (12, [[0, 0, 1, 1]] * 4 + [[0, 0, 292.8, 1]], [1.0] * 5, ["ball", "ball", "cup", "cup", "cup"]),
    (0, [[0, 0, 1, 1]] * 4 + [[183, 320, 503, 560]], [1.0] * 5, ["box"] + ["cup"] * 4),
    (7, [[0, 0, 1, 1]] * 4, [0.0] * 4, ["cup"] * 4),
    (8, [[0, 0, 1, 1]] * 3, [0.0] * 3, ["cup"] * 3),
    (5, [[0, 0, 1, 1]] * 4 + [[0, 40, 320, 66]], [1.0, 1.0, 1.0, 0.0, 0.0], ["cup"] * 5),
    (1, [[0, 0, 1, 1], [274, 169, 562, 279]], [0.0, 0.0], ["cup", "cup"]),
] + [(f, [], [], []) for f in (2, 6, 13, 14, 15)]


def test_one_pixel_boxes_do_not_make_nan_sizes() -> None:
    video = VideoInfo(source="video", fps=5.0, size=(640, 480), n_frames=16)
    recs = tuple(Detections(source="det", frame=f, boxes=np.array(b, dtype=np.float64),
                            scores=np.array(s), labels=tuple(lab)) for f, b, s, lab in TINY)
    _healthy(Belief.from_log(ObservationLog(video=video, records=recs)).posterior(
        "give me the cup"))
