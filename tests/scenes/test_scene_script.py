"""Loading and validating scene scripts: every rule raises ScriptError naming file and path."""

from __future__ import annotations

import copy
import json
from pathlib import Path
from typing import Any

import pytest

from scenes import ScriptError, load_script

BASE: dict[str, Any] = {
    "format": "g2tr-scene/1", "name": "t", "fps": 10, "size": [640, 480], "duration": 10.0,
    "seed": 1,
    "objects": [
        {"id": "cup", "class": "cup", "color": "red", "size": [70, 70], "at": [320, 150],
         "container": True},
        {"id": "ball", "class": "ball", "color": "yellow", "size": [30, 30], "at": [200, 120]},
        {"id": "cloth", "class": "cloth", "color": "green", "size": [90, 60], "at": [150, 330]},
        {"id": "cube", "class": "cube", "color": "blue", "size": [36, 36], "at": [480, 330]},
    ],
    "actions": [
        {"verb": "wipe", "object": "cloth", "start": 1.0, "end": 3.0},
        {"verb": "cover", "object": "cup", "target": "ball", "start": 4.0, "end": 6.0},
        {"verb": "move", "object": "cup", "to": [500, 160], "start": 6.5, "end": 8.0},
    ],
    "queries": [{"instruction": "Give me the ball", "answer": "ball",
                 "tags": ["SH", "SS", "PO", "MI"]}],
}


def mk(**edits: Any) -> dict[str, Any]:
    d = copy.deepcopy(BASE)
    for path, value in edits.items():
        node: Any = d
        keys = path.split("__")
        for k in keys[:-1]:
            node = node[int(k)] if k.isdigit() else node[k]
        last = keys[-1]
        if value is DELETE:
            del node[int(last) if last.isdigit() else last]
        elif last.isdigit():
            node[int(last)] = value
        else:
            node[last] = value
    return d


DELETE = object()


def test_valid_script_loads_sorted_and_frozen() -> None:
    sc = load_script(BASE)
    assert sc.n_frames == 100
    assert [a.verb for a in sc.actions] == ["wipe", "cover", "move"]
    assert sc.object("cup").container and sc.object("ball").shape == "circle"
    with pytest.raises(AttributeError):
        sc.fps = 5  # type: ignore[misc]


def test_file_errors_name_the_file(tmp_path: Path) -> None:
    p = tmp_path / "bad.scene.json"
    d = mk(actions__1__target="nope")
    p.write_text(json.dumps(d))
    with pytest.raises(ScriptError) as e:
        load_script(p)
    msg = str(e.value)
    assert msg.startswith(str(p)) and "actions[1].target" in msg and "unknown object" in msg
    assert "\n" not in msg
    p.write_text("{not json")
    with pytest.raises(ScriptError, match="not JSON"):
        load_script(p)


CASES = [
    ("unknown id", mk(actions__2__object="mug"), "actions[2].object", "unknown object id"),
    ("duplicate id", mk(objects__3__id="ball"), "objects[3].id", "duplicate id"),
    ("overlap", mk(actions__2__start=5.0), "actions[2].start", "overlaps actions[1]"),
    ("put_in non-container", mk(actions__1={"verb": "put_in", "object": "ball",
                                           "target": "cloth", "start": 4.0, "end": 6.0}),
     "actions[1].target", "not a container"),
    ("cover with non-container", mk(actions__1={"verb": "cover", "object": "cloth",
                                               "target": "ball", "start": 4.0, "end": 6.0}),
     "actions[1].object", "not a container"),
    ("zero size", mk(objects__1__size=[0, 30]), "objects[1].size", "positive"),
    ("negative size", mk(objects__1__size=[30, -3]), "objects[1].size", "positive"),
    ("end past duration", mk(actions__2__end=10.5), "actions[2].end", "past the duration"),
    ("start past duration", mk(actions__2__start=11.0, actions__2__end=12.0),
     "actions[2].start", "past the duration"),
    ("future format", mk(format="g2tr-scene/2"), "format", "newer than this reader"),
    ("hand in view at the end", mk(actions__2__end=9.5), "actions[2].end",
     "hand still in view"),
    ("unknown verb", mk(actions__0__verb="juggle"), "actions[0].verb", "unknown verb"),
    ("missing key", mk(actions__2__to=DELETE), "actions[2]", "'to' is a required property"),
    ("key a verb does not take", mk(actions__0__target="ball"), "actions[0].target",
     "takes no 'target'"),
    ("end before start", mk(actions__0__end=0.5), "actions[0].end", "must be after start"),
    ("does not fit", mk(objects__1__size=[80, 80], objects__1__at=[200, 100]),
     "actions[1].target", "does not fit"),
    ("acting on a hidden object", mk(actions__2={"verb": "move", "object": "ball",
                                                "to": [100, 100], "start": 6.5, "end": 8.0}),
     "actions[2].object", "hidden"),
    ("to outside the image", mk(actions__2__to=[620, 160]), "actions[2].to", "outside"),
    ("start box outside", mk(objects__0__at=[10, 150]), "objects[0].at", "leaves the"),
    ("objects overlap at start", mk(objects__1__at=[300, 150]), "objects[1].at", "overlaps"),
    ("uncover without cover", mk(actions__1={"verb": "uncover", "object": "cup",
                                            "to": [100, 100], "start": 4.0, "end": 6.0}),
     "actions[1].object", "covers nothing"),
    ("take_out not inside", mk(actions__1={"verb": "take_out", "object": "ball",
                                          "target": "cup", "to": [100, 100], "start": 4.0,
                                          "end": 6.0}),
     "actions[1].object", "is not in"),
    ("stack too large", mk(actions__1={"verb": "stack", "object": "cloth", "target": "cube",
                                      "start": 4.0, "end": 6.0}),
     "actions[1].object", "no larger"),
    ("same object and target", mk(actions__1__target="cup"), "actions[1].target",
     "the same object"),
    ("answer unknown", mk(queries__0__answer="mug"), "queries[0].answer", "unknown object id"),
    ("exclusive tags", mk(queries__0__tags=["SH", "MH"]), "queries[0].tags", "exclude"),
    ("inverted non-container", mk(objects__1__inverted=True), "objects[1].inverted",
     "only a container"),
    ("put_in an upside-down container", mk(objects__0__inverted=True, actions__1={
        "verb": "put_in", "object": "ball", "target": "cup", "start": 4.0, "end": 6.0}),
     "actions[1].target", "upside down"),
    ("unknown top-level key", mk(colour="red"), "$", "unknown key"),
]


@pytest.mark.parametrize("name,data,path,rule", CASES, ids=[c[0] for c in CASES])
def test_rule_raises_with_path(name: str, data: dict[str, Any], path: str, rule: str) -> None:
    with pytest.raises(ScriptError) as e:
        load_script(data)
    assert e.value.path == path, str(e.value)
    assert rule in str(e.value)
    assert isinstance(e.value, ValueError)
    assert "\n" not in str(e.value)
