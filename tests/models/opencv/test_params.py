"""The perception's parameter set: one file, every entry named and reasoned, loaded exactly."""

from __future__ import annotations

import json

import cv2
import numpy as np
import pytest
from test_opencv_perception import OBJECTS, H, W, draw_arm, draw_objects, wood_frame

from models.opencv import observe_clip
from models.opencv.observe import perceive, prepare
from models.opencv.params import (
    PARAMS_FILE,
    ParamsError,
    PerceptionParams,
    load_params,
    param_specs,
    save_params,
)
from models.opencv.video import Clip


def test_committed_file_lists_every_parameter_with_a_reason():
    entries = param_specs()
    assert [e["name"] for e in entries] == list(PerceptionParams().as_dict())
    assert all(len(e["reason"]) >= 40 for e in entries)
    # the committed perception is the dataclass defaults it was developed with; its answer
    # stage (the Platt map g2tr run reports p through) is fitted by fit_params --ship
    committed = load_params()
    assert committed.with_values(calib_a=1.0, calib_b=0.0) == PerceptionParams()
    note = json.loads(PARAMS_FILE.read_text())["note"]
    assert f"calib_a {committed.calib_a}, calib_b {committed.calib_b}" in note
    assert "python -m experiments.fit_params --ship" in note
    searched = [e for e in entries if e["search"]]
    assert len(searched) >= 4
    for e in searched:
        assert e["value"] not in e["search"]
        for v in e["search"]:  # every value a search may try is a valid parameter set
            PerceptionParams().with_values(**{e["name"]: v})


def test_save_then_load_round_trips(tmp_path):
    p = PerceptionParams().with_values(min_area=35, obj_low=0.45)
    f = tmp_path / "fold.json"
    save_params(p, f, note="fitted on a test")
    assert load_params(f) == p
    assert json.loads(f.read_text())["note"] == "fitted on a test"
    assert load_params(f).min_area == 35 and isinstance(load_params(f).min_area, int)


def test_bad_files_name_the_file_and_field(tmp_path):
    doc = json.loads(PARAMS_FILE.read_text())
    del doc["params"][3]["reason"]
    f = tmp_path / "bad.json"
    f.write_text(json.dumps(doc))
    with pytest.raises(ParamsError, match=r"bad.json: params\[3\]: missing field 'reason'"):
        load_params(f)
    doc = json.loads(PARAMS_FILE.read_text())
    doc["params"] = doc["params"][1:]
    f.write_text(json.dumps(doc))
    with pytest.raises(ParamsError, match=r"bad.json: params: missing \['max_width'\]"):
        load_params(f)
    doc = json.loads(PARAMS_FILE.read_text())
    doc["params"][[e["name"] for e in doc["params"]].index("min_area")]["value"] = 2.5
    f.write_text(json.dumps(doc))
    with pytest.raises(ParamsError, match="min_area: must be a whole number"):
        load_params(f)
    with pytest.raises(ParamsError, match="changed_max: a share"):
        PerceptionParams(changed_max=1.5)


def _clip(rng):
    frames = []
    for t in range(24):
        f = draw_objects(wood_frame(rng), ["green"] if t < 10 else ["green", "blue"])
        if 8 <= t < 14:
            f = draw_arm(f)
        frames.append(f)
    return Clip(path="synthetic", frames=np.stack(frames), indices=np.arange(24), fps=10.0,
                size=(W, H), n_frames=24, scale=1.0)


def test_staged_run_equals_one_call_and_params_act(rng):
    """prepare + perceive (what a search caches) gives exactly observe_clip's objects; a
    min_area between the blue object's area and the green one's removes the blue one only."""
    clip = _clip(rng)
    one = observe_clip(clip)
    staged = perceive(prepare(clip))
    assert [[o.box for o in fr] for fr in one.objects] == \
           [[o.box for o in fr] for fr in staged.objects]
    blue = OBJECTS["blue"][0]
    area = (blue[2] - blue[0]) * (blue[3] - blue[1])  # 3000 px; the green one 4800
    big = perceive(prepare(clip), PerceptionParams().with_values(min_area=area + 500))
    assert len(one.objects[-1]) == 2
    assert [o.box for o in big.objects[-1]] == [tuple(float(v) for v in OBJECTS["green"][0])]


def _moved_clip(rng):
    """A striped object at A lifted by an arm from the top border, carried right and put at B."""
    a, b = (100, 200), (300, 220)
    frames = []
    for t in range(30):
        f = wood_frame(rng)
        if t < 8:
            x, y = a
        elif t < 16:
            s = (t - 8) / 8.0
            x, y = int(a[0] + s * (b[0] - a[0])), int(a[1] + s * (b[1] - a[1]))
        else:
            x, y = b
        cv2.rectangle(f, (x, y), (x + 59, y + 59), (60, 170, 40), -1)
        for k in range(0, 60, 12):  # texture, so its grey picture can be followed
            cv2.rectangle(f, (x + k, y), (x + k + 5, y + 59), (20, 90, 20), -1)
        if 8 <= t < 16:  # the arm reaches down to the object's top edge
            cv2.rectangle(f, (x + 20, 0), (x + 40, y), (40, 40, 40), -1)
            cv2.ellipse(f, (x + 30, y + 10), (22, 14), 0, 0, 360, (120, 150, 220), -1)
        frames.append(f)
    return Clip(path="synthetic", frames=np.stack(frames), indices=np.arange(30), fps=10.0,
                size=(W, H), n_frames=30, scale=1.0)


def test_following_a_held_object_keeps_its_identity(rng):
    clip = _moved_clip(rng)
    prep = prepare(clip)
    ids = {}
    for follow in (0, 1):
        per = perceive(prep, PerceptionParams().with_values(follow_held=follow))
        first = [o for o in per.objects[0] if abs(o.box[0] - 100) <= 3]
        last = [o for o in per.objects[-1] if abs(o.box[0] - 300) <= 3]
        assert len(first) == 1 and len(last) == 1
        ids[follow] = (first[0].ident, last[0].ident)
        held = [o for fr in per.objects for o in fr if o.held]
        if follow:
            assert held and all(o.ident == first[0].ident for o in held)
        else:
            assert not held
    assert ids[1][0] == ids[1][1]  # followed: one object, moved
    assert ids[0][0] != ids[0][1]  # not followed: one vanishes, another appears
