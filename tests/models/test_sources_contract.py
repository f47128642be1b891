"""One contract suite over every truth-reading source, on the fixture and the scene library."""

from __future__ import annotations

import numpy as np
import pytest

from g2tr_belief.observations import EventTime, Parse, Track, read_log
from models import log_path, observe
from models.simulated import model_time_s
from models.truth import load_truth

SOURCES = ("oracle", "simulated")


def _queries(scene_dirs):
    return [(d, i) for d in scene_dirs for i in range(len(load_truth(d).queries))]


@pytest.mark.parametrize("source", SOURCES)
def test_every_log_validates_and_starts_with_the_pipeline(scene_dirs, source, tmp_path):
    n = 0
    for d, i in _queries(scene_dirs):
        work = tmp_path / f"{d.name}-{i}"
        work.mkdir()
        for f in ("truth.json", "scene.json"):
            (work / f).write_bytes((d / f).read_bytes())
        out = observe(work, source, i, np.random.default_rng(i))
        assert out == log_path(work, source, i) == work / f"observations-{source}-q{i}.jsonl"
        log = read_log(out)
        truth = load_truth(work)
        assert log.video.n_frames == truth.n_frames and log.video.fps == truth.fps
        assert isinstance(log.records[0], Parse) and isinstance(log.records[1], EventTime)
        assert any(isinstance(r, Track) for r in log.records) or source == "simulated"
        if source == "simulated":
            calls = [r for r in log.records if r.kind != "occluder"]
            assert all(r.latency_s is not None and r.latency_s > 0 for r in calls)
        n += 1
    assert n >= 4


@pytest.mark.parametrize("source", SOURCES)
def test_same_seed_same_bytes(scene_dirs, source, tmp_path):
    d = scene_dirs[0]
    a, b = tmp_path / "a", tmp_path / "b"
    for w in (a, b):
        w.mkdir()
        for f in ("truth.json", "scene.json"):
            (w / f).write_bytes((d / f).read_bytes())
    pa = observe(a, source, 1, np.random.default_rng(7))
    pb = observe(b, source, 1, np.random.default_rng(7))
    assert pa.read_bytes() == pb.read_bytes()
    if source == "simulated":
        c = tmp_path / "c"
        c.mkdir()
        for f in ("truth.json", "scene.json"):
            (c / f).write_bytes((d / f).read_bytes())
        assert observe(c, source, 1, np.random.default_rng(8)).read_bytes() != pa.read_bytes()


def test_simulated_model_time_matches_the_papers_runtime(scene_dirs):
    """Mean G2TR model time a query over the library, s: the paper's 46.98 s (88.57 s under
    partial observability) within a tolerance, with the per-stage means of the cards."""
    from models.simulated import simulated_records

    times, po = [], []
    for d, i in _queries(scene_dirs):
        t = load_truth(d)
        for s in range(5):
            recs = simulated_records(t, i, np.random.default_rng(s), config=_no_extras())
            times.append(model_time_s(recs))
            po.append(any(r.extra.get("step") == "occluder_class" for r in recs))
    times_a = np.array(times)
    po_a = np.array(po)
    assert 35.0 < times_a[~po_a].mean() < 60.0
    if po_a.any():
        assert times_a[po_a].mean() > times_a[~po_a].mean() + 20.0


def _no_extras():
    from models.simulated import SimulatedConfig
    return SimulatedConfig(dense=False, dtvg=False)


@pytest.mark.slow
def test_opencv_over_the_rendered_library(tmp_path):
    """The opencv source on every library scene, rendered, with truth.json moved away while it
    runs: every log validates, and the belief answers at least 80% of the queries with
    IoU >= 0.7 (the issue's done-when; about 60 s on 2 cores, hence slow)."""
    import json

    import scenes
    from experiments.library_eval import iou_inclusive
    from g2tr_belief import Belief

    right = n = 0
    for p in scenes.library_scenes():
        d = scenes.render(p, tmp_path / p.name.replace(".scene.json", ""))
        truth = json.loads((d / "truth.json").read_text())
        (d / "truth.json").rename(tmp_path / f"{d.name}.truth.json")
        for i, q in enumerate(truth["queries"]):
            log = read_log(observe(d, "opencv", i))
            assert log.video.n_frames == truth["n_frames"]
            out = Belief.from_log(log, video_path=str(d / "video.mp4")).posterior(
                q["instruction"]).to_dict()
            right += iou_inclusive(out["box"], q["answer_box"]) >= 0.7
            n += 1
    assert n >= 20 and right >= 0.8 * n, f"{right}/{n}"
