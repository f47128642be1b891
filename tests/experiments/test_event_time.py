"""The event-time evaluator's scoring, and the demo's explanations naming the wipe at its time."""

from __future__ import annotations

import re
from pathlib import Path
from types import SimpleNamespace

import numpy as np
import pytest

from experiments.event_time import answer_intervals, covers, hit

ROOT = Path(__file__).resolve().parents[2]
WIPE = (1.0, 4.0)  # s: the demo's wipe of cloth_a (scenes/library/demo.scene.json)


def _truth():
    ev = [SimpleNamespace(start_frame=10, end_frame=39, participants=lambda: ("cloth",)),
          SimpleNamespace(start_frame=50, end_frame=69, participants=lambda: ("cup", "ball")),
          SimpleNamespace(start_frame=80, end_frame=99, participants=lambda: ("cup",))]
    return SimpleNamespace(fps=10.0, events=ev,
                           queries=[SimpleNamespace(answer="cloth"), SimpleNamespace(answer="cup")])


def test_answer_intervals_hits_and_coverage() -> None:
    t = _truth()
    # frames 10 .. 39 span 1.0 .. 4.0 s, widened by 0.5 s
    assert answer_intervals(t, 0) == [(0.5, 4.5)]
    assert answer_intervals(t, 1) == [(4.5, 7.5), (7.5, 10.5)]
    assert hit(4.5, [(0.5, 4.5)]) and not hit(4.6, [(0.5, 4.5)]) and not hit(None, [(0, 9)])
    assert covers([4.4, 9.0], [(0.5, 4.5)]) and not covers([4.6, 9.0], [(0.5, 4.5)])
    assert covers((0.0, 0.5), [(0.5, 4.5)]) and not covers(None, [(0.5, 4.5)])


@pytest.fixture(scope="module")
def demo_dir(tmp_path_factory: pytest.TempPathFactory) -> Path:
    import scenes

    d = tmp_path_factory.mktemp("demo") / "demo"
    scenes.render(ROOT / "scenes" / "library" / "demo.scene.json", d)
    return d


def _explain(d: Path, qi: int, seed: int) -> tuple[str, object]:
    import models
    from g2tr_belief import Belief
    from g2tr_belief.observations import read_log
    from models.truth import load_truth

    q = load_truth(d).queries[qi].instruction
    b = Belief.from_log(read_log(models.observe(d, "simulated", qi, np.random.default_rng(seed))),
                        video_path=d / "video.mp4")
    return b.explain(q), b.posterior(q)


@pytest.mark.parametrize("seed", range(5))
def test_demo_explains_the_wipe_at_its_time(demo_dir: Path, seed: int) -> None:
    from g2tr_belief.geometry import box_iou_inclusive
    from models.truth import load_truth

    text, post = _explain(demo_dir, 0, seed)
    truth = load_truth(demo_dir)
    want = truth.answer_box_of("cloth_a", truth.current_frame)
    assert box_iou_inclusive(np.asarray(post.to_dict()["box"]), want) >= 0.7, text
    m = re.search(r"Event: most likely at ([\d.]+) s \(90% interval ([\d.]+)-([\d.]+) s\); (.*) "
                  r"\(p=", text)
    assert m is not None, text
    t, s0, s1 = float(m.group(1)), float(m.group(2)), float(m.group(3))
    assert WIPE[0] - 0.5 <= t <= WIPE[1] + 0.5
    assert s0 <= WIPE[1] + 0.5 and WIPE[0] - 0.5 <= s1
    # every segment the explanation names lies in the wipe (+- 0.5 s)
    spans = re.findall(r"(\w+) of t\d+ at ([\d.]+)-([\d.]+) s", m.group(4))
    assert spans
    for _, a, b in spans:
        assert float(a) <= WIPE[1] + 0.5 and WIPE[0] - 0.5 <= float(b), text
    assert post.to_dict()["event_interval"] == pytest.approx([s0, s1], abs=0.05)


@pytest.mark.parametrize("seed", range(5))
def test_demo_names_no_event_for_a_query_without_one(demo_dir: Path, seed: int) -> None:
    text, post = _explain(demo_dir, 1, seed)  # "Give me the ball"
    assert "Event:" not in text
    assert post.to_dict()["event_seconds"] is None and post.to_dict()["event_interval"] is None
