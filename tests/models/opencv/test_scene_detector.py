"""The rendered-scene detector: boxes against the renderer's own boxes, classes, colour words,
hands, the phrase grounder, and the opencv source on a scene folder with no truth.json."""

from __future__ import annotations

import json
import shutil
from pathlib import Path

import numpy as np
import pytest

scenes = pytest.importorskip("scenes")

from g2tr_belief import Belief  # noqa: E402
from g2tr_belief.observations import Detections, Track, read_log  # noqa: E402
from models import observe  # noqa: E402
from models.opencv.scene_detector import (  # noqa: E402
    CLASSES,
    COLOR_WORDS,
    classify,
    color_words,
    detect_frame,
    ground_phrase,
    phrase_words,
)

#: One object of each of several classes, laid out apart; sizes and colours from the corpus'
#: ranges. Boxes are at - size/2 .. at + size/2.
OBJECTS = [
    {"id": "cup", "class": "cup", "color": "red", "size": [70, 70], "at": [100, 100],
     "container": True},
    {"id": "notebook", "class": "notebook", "color": "blue", "size": [84, 106], "at": [260, 110]},
    {"id": "ball", "class": "ball", "color": "yellow", "size": [30, 30], "at": [400, 80]},
    {"id": "bottle", "class": "bottle", "color": "green", "size": [104, 38], "at": [540, 100]},
    {"id": "cloth", "class": "cloth", "color": "pink", "size": [92, 62], "at": [100, 300]},
    {"id": "cube", "class": "cube", "color": "orange", "size": [36, 36], "at": [250, 300]},
    {"id": "box", "class": "box", "color": "purple", "size": [116, 92], "at": [400, 320]},
    {"id": "banana", "class": "banana", "color": "yellow", "size": [92, 40], "at": [560, 260]},
    {"id": "marker", "class": "marker", "color": "red", "size": [82, 15], "at": [560, 420]},
    {"id": "apple", "class": "apple", "color": "green", "size": [44, 44], "at": [240, 420]},
]


def _script(objects, actions=(), duration=1.0, queries=()):
    return {"format": "g2tr-scene/1", "name": "detector-test", "fps": 10, "size": [640, 480],
            "duration": duration, "seed": 5, "objects": objects, "actions": list(actions),
            "queries": list(queries)}


def _maxdiff(a, b) -> float:
    """Largest coordinate difference of two boxes, px."""
    return float(np.abs(np.asarray(a, float) - np.asarray(b, float)).max())


def _truth_box(o):
    (cx, cy), (w, h) = o["at"], o["size"]
    return (cx - w / 2, cy - h / 2, cx + w / 2, cy + h / 2)


@pytest.fixture(scope="module")
def still_frame():
    return scenes.render_frames(_script(OBJECTS), [0])[0]


def test_every_object_found_with_its_extent_class_and_colour(still_frame):
    det = detect_frame(still_frame)
    assert len(det.objects) == len(OBJECTS)
    assert len(det.hand_boxes) == 0
    for o in OBJECTS:
        tb = _truth_box(o)
        found = min(det.objects, key=lambda d: _maxdiff(d.box, tb))
        # the renderer's silhouette spans its box to half a pixel; the detector's outline is
        # within 2 px of it on every side (mp4 noise, the sprite's dark edge)
        assert _maxdiff(found.box, tb) <= 2.0, (o["id"], found.box, tb)
        assert found.label == o["class"], (o["id"], found.class_p)
        assert found.colors[0] == o["color"], (o["id"], found.colors)
        assert 0.8 <= found.score <= 1.0
        assert abs(sum(found.class_p.values()) - 1.0) < 1e-9
        assert found.appearance.shape == (51,) and abs(found.appearance.sum() - 1.0) < 1e-9


def test_a_cube_on_a_notebook_is_two_objects_and_the_notebook_keeps_its_extent():
    objs = [{"id": "nb", "class": "notebook", "color": "blue", "size": [84, 106],
             "at": [300, 240]},
            {"id": "cube", "class": "cube", "color": "red", "size": [36, 36], "at": [480, 250]}]
    acts = [{"verb": "stack", "object": "cube", "target": "nb", "start": 1.0, "end": 2.5}]
    world = scenes.simulate(scenes.load_script(_script(objs, acts, duration=4.0)))
    last = world.n_frames - 1
    det = detect_frame(scenes.render_frames(world, [last])[0])
    boxes = {d.label: d.box for d in det.objects}
    assert set(boxes) == {"notebook", "cube"}
    for i, o in enumerate(objs):
        tb = world.boxes[last, i]
        assert _maxdiff(boxes[o["class"]], tb) <= 2.0


def test_hand_is_found_at_the_end_of_the_arm_and_cuts_no_object():
    objs = [{"id": "ball", "class": "ball", "color": "blue", "size": [30, 30], "at": [320, 200]},
            {"id": "cup", "class": "cup", "color": "green", "size": [70, 70], "at": [150, 150],
             "container": True}]
    acts = [{"verb": "move", "object": "ball", "to": [420, 200], "start": 1.0, "end": 3.0}]
    sc = _script(objs, acts, duration=5.0)
    world = scenes.simulate(scenes.load_script(sc))
    f = next(i for i in range(world.n_frames) if len(world.hands[i]) == 1
             and world.hands[i][0].center[1] < 300)
    det = detect_frame(scenes.render_frames(world, [f])[0])
    assert len(det.hand_boxes) == 1
    x1, y1, x2, y2 = det.hand_boxes[0]
    cx, cy = world.hands[f][0].center
    assert x1 <= cx <= x2 and y1 <= cy <= y2  # the palm centre is in the hand box
    assert (x2 - x1) <= 110 and (y2 - y1) <= 110  # the hand, not the whole arm
    cup = [d for d in det.objects if d.label == "cup"]
    assert len(cup) == 1 and not cup[0].touches_hand


def test_colour_words_closed_form():
    fam = np.array([3] * 60 + [7] * 40, dtype=np.int8)  # green, and white label pixels
    hsv = np.zeros((100, 3), np.uint8)
    hsv[:60] = (60, 200, 180)
    hsv[60:] = (0, 0, 240)
    # chromatic counts twice: 120 green vs 40 white, white share 40/160 = 0.25 >= 0.2
    assert color_words(fam, hsv) == ("green", "white")
    assert color_words(fam, hsv, min_share=0.3) == ("green",)
    # an orange hue whose brightest tenth is under 175 is brown
    fam2 = np.full(50, 1, np.int8)
    hsv2 = np.tile(np.array([[12, 200, 120]], np.uint8), (50, 1))
    assert color_words(fam2, hsv2) == ("brown",)
    hsv2[:, 2] = 250
    assert color_words(fam2, hsv2) == ("orange",)
    assert color_words(np.zeros(0, np.int8), np.zeros((0, 3), np.uint8)) == ()
    assert set(COLOR_WORDS) >= {"red", "white", "grey", "black", "brown"}


def test_classify_sizes_decide_between_discs():
    cues = {"white": 0.0, "dark_inside": -0.5, "weave": 0.0}
    ball = classify({"long": 30, "short": 30, "fill": 0.81}, cues, ["red"])
    apple = classify({"long": 44, "short": 44, "fill": 0.81}, cues, ["red"])
    cup = classify({"long": 70, "short": 70, "fill": 0.81}, {**cues, "dark_inside": 0.8},
                   ["red"])
    assert max(ball, key=ball.get) == "ball"
    assert max(apple, key=apple.get) == "apple"
    assert max(cup, key=cup.get) == "cup" and cup["cup"] > 0.9
    for p in (ball, apple, cup):
        assert set(p) == set(CLASSES) and abs(sum(p.values()) - 1.0) < 1e-12


def test_phrase_words():
    assert phrase_words("the green mug") == ("cup", ("green",))
    assert phrase_words("two red Blocks") == ("cube", ("red",))
    assert phrase_words("the grey thing") == (None, ("grey",))
    assert phrase_words("yellow fruit") == ("fruit", ("yellow",))


def test_ground_phrase_ranks_class_and_colour(still_frame):
    d = ground_phrase(still_frame, "cup", frame_index=7)
    assert isinstance(d, Detections) and d.phrase == "cup" and d.frame == 7
    assert d.labels[0] == "cup"
    assert _maxdiff(d.boxes[0], _truth_box(OBJECTS[0])) <= 2.0
    assert list(d.scores) == sorted(d.scores, reverse=True)
    # the yellow ball, not the yellow banana; colour words alone leave both
    ball = ground_phrase(still_frame, "the yellow ball")
    assert ball.labels[0] == "ball" and ball.scores[0] > 0.5
    yellow = ground_phrase(still_frame, "the yellow one")
    assert {"ball", "banana"} <= set(yellow.labels[:2])
    # a colour the cup is not: its score drops by the colour factor 0.05
    blue_cup = ground_phrase(still_frame, "blue cup", min_score=0.0)
    red_cup = ground_phrase(still_frame, "red cup", min_score=0.0)
    i_b = int(np.argmax([b[0] < 140 and b[1] < 140 for b in blue_cup.boxes]))
    assert blue_cup.scores[i_b] == pytest.approx(0.05 * red_cup.scores[0], rel=0.02, abs=1e-3)
    # "fruit" names the apple and the banana (labelled with the phrase's word), not the ball
    fruit = ground_phrase(still_frame, "fruit")
    want = {_truth_box(o) for o in OBJECTS if o["id"] in ("apple", "banana")}
    top = fruit.boxes[:2]
    assert list(fruit.labels[:2]) == ["fruit", "fruit"]
    assert all(min(_maxdiff(bx, w) for w in want) <= 2.0 for bx in top)


def test_opencv_source_reads_no_truth(tmp_path):
    """A rendered folder without truth.json (and with the answers scrubbed from scene.json):
    the opencv source runs, its log validates, and the belief finds the green cup."""
    rendered = scenes.render(scenes.library_path("move"), tmp_path / "rendered")
    truth = json.loads((rendered / "truth.json").read_text())
    bare = tmp_path / "bare"
    bare.mkdir()
    shutil.copy(rendered / "video.mp4", bare / "video.mp4")
    script = json.loads((rendered / "scene.json").read_text())
    for q in script["queries"]:
        q.pop("answer")
        q.pop("tags")
    (bare / "scene.json").write_text(json.dumps(script))
    path = observe(bare, "opencv", 1)
    assert not (bare / "truth.json").exists()
    log = read_log(path)
    assert log.video.n_frames == truth["n_frames"]
    dense = [r for r in log.records if isinstance(r, Detections) and r.phrase is None
             and r.source == "opencv-scene-objects"]
    hands = [r for r in log.records if isinstance(r, Detections) and r.source == "opencv-hands"]
    assert len(dense) == len(hands) == truth["n_frames"]
    assert any(len(h.boxes) for h in hands) and all(set(h.labels) <= {"hand"} for h in hands)
    assert all(len(r.extra["colors"]) == len(r.boxes) for r in dense)
    assert any(isinstance(r, Track) for r in log.records)  # the pipeline's tracker run
    q = truth["queries"][1]
    out = Belief.from_log(log, video_path=str(bare / "video.mp4")).posterior(
        q["instruction"]).to_dict()
    box, ab = out["box"], q["answer_box"]
    assert box is not None and _maxdiff(box, ab) <= 3.0


def test_pipeline_calls_for_g2tr(tmp_path):
    """On the same scene the pipeline's calls let the faithful G2TR replay answer the notebook
    query: an event time inside the move, a grounding, and a tracker run to the end."""
    from experiments.registry import get_method
    from g2tr_belief.observations import EventTime
    from g2tr_belief.query import parse_instruction

    d = scenes.render(scenes.library_path("move"), tmp_path / "s")
    truth = json.loads((d / "truth.json").read_text())
    log = read_log(observe(d, "opencv", 0))
    ev = [r for r in log.records if isinstance(r, EventTime)]
    move = truth["events"][0]
    assert len(ev) == 1
    assert move["hand_start_frame"] / 10 <= ev[0].seconds <= move["hand_end_frame"] / 10
    q = truth["queries"][0]
    out = get_method("g2tr")(log, parse_instruction(q["instruction"]), str(d / "video.mp4"))
    assert out["box"] is not None
    assert _maxdiff(out["box"], q["answer_box"]) <= 3.0


def test_missing_query_is_an_input_error(tmp_path):
    from models.opencv.scene_pipeline import InstructionError, instruction_of

    p = Path(tmp_path / "s.json")
    p.write_text(json.dumps({"queries": [{"instruction": "give me the cup"}]}))
    assert instruction_of(p, 0) == "give me the cup"
    with pytest.raises(InstructionError, match=r"\$\.queries\[3\]"):
        instruction_of(p, 3)
    assert issubclass(InstructionError, ValueError)
