"""The simulated world against the contract, on hand-written scripts."""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

import numpy as np
import pytest

import scenes
from scenes import load_script, simulate
from scenes.script import HAND_TIME


def script(objects: list[dict[str, Any]], actions: list[dict[str, Any]], duration: float = 12.0,
           queries: list[dict[str, Any]] | None = None) -> dict[str, Any]:
    return {"format": "g2tr-scene/1", "name": "t", "fps": 10, "size": [640, 480],
            "duration": duration, "seed": 5, "objects": objects, "actions": actions,
            "queries": queries or []}


def o(i: str, c: str, size: list[float], at: list[float], container: bool = False,
      color: str = "red") -> dict[str, Any]:
    d: dict[str, Any] = {"id": i, "class": c, "color": color, "size": size, "at": at}
    if container:
        d["container"] = True
    return d


def test_final_boxes_by_hand_match_truth(tmp_path: Path) -> None:
    # Every verb that ends somewhere new, with the final box worked out by hand: a free
    # object's box is its last `to` (or its start) plus and minus half its size.
    s = script(
        [o("cup", "cup", [70, 70], [320, 150], True), o("ball", "ball", [30, 30], [200, 120]),
         o("cloth", "cloth", [90, 60], [150, 330]), o("cube", "cube", [36, 36], [480, 330]),
         o("book", "notebook", [80, 104], [520, 140]), o("bottle", "bottle", [100, 36],
                                                          [300, 420])],
        [{"verb": "wipe", "object": "cloth", "start": 0.5, "end": 2.0},
         {"verb": "pour", "object": "bottle", "target": "cup", "start": 2.5, "end": 4.5},
         {"verb": "cover", "object": "cup", "target": "ball", "start": 5.0, "end": 6.0},
         {"verb": "stack", "object": "cube", "target": "book", "start": 6.5, "end": 7.5},
         {"verb": "move", "object": "cup", "to": [400, 300], "start": 8.0, "end": 9.0},
         {"verb": "drop", "object": "book", "to": [100, 150], "start": 9.5, "end": 10.5}],
        duration=12.0,
        queries=[{"instruction": "Give me the ball", "answer": "ball"},
                 {"instruction": "Give me the cube", "answer": "cube"}])
    out = scenes.render(s, tmp_path / "r")
    truth = json.loads((out / "truth.json").read_text())
    last = {k: np.array(v["boxes"][-1]) for k, v in truth["objects"].items()}
    expect = {
        "cloth": [105, 300, 195, 360],  # wipe ends where it started
        "bottle": [250, 402, 350, 438],  # pour returns the source to its start
        "cup": [365, 265, 435, 335],  # covered the ball at (200, 120), then moved to (400, 300)
        "ball": [385, 285, 415, 315],  # under the cup: travels with it, centred on it
        "book": [60, 98, 140, 202],  # dropped at (100, 150)
        "cube": [82, 132, 118, 168],  # stacked on the book (centred), carried with it
    }
    for k, box in expect.items():
        np.testing.assert_allclose(last[k], box, atol=0.5, err_msg=k)
    q = {d["answer"]: d for d in truth["queries"]}
    np.testing.assert_allclose(q["ball"]["answer_box"], expect["cup"], atol=0.5)
    assert q["ball"]["answer_carrier"] == "cup"
    np.testing.assert_allclose(q["cube"]["answer_box"], expect["cube"], atol=0.5)
    assert truth["format"] == "g2tr-truth/1" and truth["n_frames"] == 120
    for v in truth["objects"].values():
        assert len(v["boxes"]) == len(v["visible"]) == len(v["carrier"]) == 120
    ev = truth["events"][2]
    assert (ev["verb"], ev["object"], ev["target"], ev["start_frame"], ev["end_frame"]) == \
        ("cover", "cup", "ball", 50, 60)
    assert json.loads((out / "scene.json").read_text())["actions"] == s["actions"]


def test_covered_ball_carrier_is_cup_until_uncover() -> None:
    s = script([o("cup", "cup", [70, 70], [320, 150], True), o("ball", "ball", [30, 30],
                                                               [200, 300])],
               [{"verb": "cover", "object": "cup", "target": "ball", "start": 1.0, "end": 3.0},
                {"verb": "move", "object": "cup", "to": [450, 300], "start": 4.0, "end": 6.0},
                {"verb": "uncover", "object": "cup", "to": [450, 120], "start": 7.0,
                 "end": 9.0}], duration=11.0)
    w = simulate(s)
    cup, ball = w.index("cup"), w.index("ball")
    # hidden from u = 0.9 of the cover (t = 2.8 s, about frame 28) to the start of uncover
    assert not w.hidden[27, ball] and w.hidden[29, ball]
    assert (w.carrier[29:70, ball] == cup).all()
    assert (w.visible[29:70, ball] == 0).all()
    assert (w.carrier[70:, ball] == ball).all() and not w.hidden[70:, ball].any()
    # the ball moved with the cup, and stays where the cup was when lifted
    np.testing.assert_allclose(w.boxes[65, ball], [435, 285, 465, 315])
    np.testing.assert_allclose(w.boxes[-1, ball], [435, 285, 465, 315])
    np.testing.assert_allclose(w.boxes[-1, cup], [415, 85, 485, 155])
    assert w.visible[-1, ball] == 1.0
    # as the cup slides off, the ball is partly visible, never more hidden than it was
    assert 0 < w.visible_objects[72, ball] < 1 or w.visible_objects[72, ball] == 0
    assert w.inverted[50, cup] and not w.inverted[-1, cup]


def test_nesting_three_deep_carries_through_a_move() -> None:
    s = script([o("box", "box", [120, 100], [460, 190], True),
                o("cup", "cup", [70, 70], [200, 160], True),
                o("ball", "ball", [30, 30], [180, 360])],
               [{"verb": "put_in", "object": "ball", "target": "cup", "start": 1.0, "end": 3.0},
                {"verb": "put_in", "object": "cup", "target": "box", "start": 4.0, "end": 6.0},
                {"verb": "move", "object": "box", "to": [400, 360], "start": 7.0, "end": 9.0}],
               duration=11.0)
    w = simulate(s)
    box, cup, ball = (w.index(k) for k in ("box", "cup", "ball"))
    assert w.holder_chain("ball") == [("cup", "in"), ("box", "in")]
    np.testing.assert_allclose(w.boxes[-1, box], [340, 310, 460, 410])
    np.testing.assert_allclose(w.boxes[-1, cup], [365, 325, 435, 395])
    np.testing.assert_allclose(w.boxes[-1, ball], [385, 345, 415, 375])
    assert w.carrier_id("ball") == "box" and w.carrier_id("cup") == "box"
    assert w.answer_box("ball") == (340.0, 310.0, 460.0, 410.0)
    # mid-move, everything moves together: same centre
    f = 80
    centres = (w.boxes[f, :, :2] + w.boxes[f, :, 2:]) / 2
    np.testing.assert_allclose(centres[ball], centres[box])
    assert (w.carrier[58:, ball] == box).all()  # the cup goes in at u = 0.85, t = 5.7 s
    assert (w.carrier[50:57, ball] == cup).all()
    # between the two put_ins the ball's carrier is the cup
    assert (w.carrier[30:51, ball] == cup).all()


def test_stack_partly_hides_the_lower_object() -> None:
    s = script([o("book", "notebook", [80, 100], [200, 250]), o("cube", "cube", [40, 40],
                                                                  [450, 150])],
               [{"verb": "stack", "object": "cube", "target": "book", "start": 1.0,
                 "end": 3.0}], duration=5.0)
    w = simulate(s)
    book, cube = w.index("book"), w.index("cube")
    # carrier of a partly visible object is itself; its visible fraction drops by the
    # cube's area over the book's (both rounded-corner rectangles of the silhouette family)
    assert w.carrier[-1, book] == book and w.carrier[-1, cube] == cube
    from scenes.appearance import silhouette
    expected = 1 - silhouette("rect", 40, 40).sum() / silhouette("rect", 80, 100).sum()
    assert w.visible[-1, book] == pytest.approx(expected, abs=1e-9)
    assert w.visible[-1, cube] == 1.0
    assert w.holder_chain("cube") == [("book", "on")]


def test_swap_paths_never_cross_and_end_exchanged() -> None:
    s = script([o("a", "cup", [70, 70], [200, 240], True), o("b", "cup", [70, 70], [360, 240],
                                                             True)],
               [{"verb": "swap", "object": "a", "target": "b", "start": 1.0, "end": 3.0}],
               duration=5.0)
    w = simulate(s)
    c = (w.boxes[..., :2] + w.boxes[..., 2:]) / 2
    d = np.hypot(*(c[:, 0] - c[:, 1]).T)
    np.testing.assert_allclose(d, 160.0, atol=1e-6)  # a half turn about the midpoint
    np.testing.assert_allclose(c[-1, 0], [360, 240], atol=1e-9)
    np.testing.assert_allclose(c[-1, 1], [200, 240], atol=1e-9)
    assert {h.side for h in w.hands[20]} == {"left", "right"}


def test_hand_enters_before_start_and_is_gone_at_the_end() -> None:
    s = script([o("ball", "ball", [30, 30], [200, 200])],
               [{"verb": "move", "object": "ball", "to": [400, 200], "start": 2.0,
                 "end": 4.0}], duration=6.0)
    w = simulate(s)
    assert w.hands[0] == () and w.hands[-1] == ()
    assert len(w.hands[20]) == 1 and len(w.hands[39]) == 1
    e = w.events[0]
    assert e.hand_start_frame == round((2.0 - HAND_TIME) * 10)
    assert e.hand_end_frame == round((4.0 + HAND_TIME) * 10)
    # easing: no motion in the first step, the half-way point at the middle
    c = (w.boxes[:, 0, :2] + w.boxes[:, 0, 2:]) / 2
    np.testing.assert_allclose(c[30], [300, 200])
    assert c[21, 0] - c[20, 0] < c[30, 0] - c[29, 0]


def test_library_scenes_load_and_their_tags_match_the_world() -> None:
    from scenes.corpus import query_tags

    paths = scenes.library_scenes()
    names = {p.name.removesuffix(".scene.json") for p in paths}
    assert {"demo", "shell-game", "nested", "stack", "pour", "cover-then-move",
            "put_in-take_out"} <= names
    verbs = set()
    for p in paths:
        w = simulate(load_script(p))
        verbs |= {e.verb for e in w.events}
        assert w.script.queries, p
        for q in w.script.queries:
            hops = 2 if "MH" in q.tags else 1
            assert sorted(query_tags(w, q.answer, hops)) == sorted(q.tags), (p.name, q)
    assert verbs == set(scenes.script.VERBS)
