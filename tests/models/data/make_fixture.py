"""Write the hand-made scene folder ``fixture_scene`` (truth.json and scene.json, no video).

Run once: ``python tests/models/data/make_fixture.py``. Piecewise-linear motion, written by hand
from the script below, so tests of the truth-reading sources do not depend on ``scenes``.
"""

import json
from pathlib import Path

FPS, N = 10, 80
SIZE = {"cloth_a": (90, 60), "cloth_b": (90, 60), "cup": (70, 70), "ball": (30, 30),
        "bottle": (30, 80)}
SCRIPT = {
    "format": "g2tr-scene/1", "name": "fixture-wipe-cover", "fps": FPS, "size": [640, 480],
    "duration": 8.0, "seed": 1,
    "objects": [
        {"id": "cloth_a", "class": "cloth", "color": "green", "size": [90, 60], "at": [150, 330]},
        {"id": "cloth_b", "class": "cloth", "color": "green", "size": [90, 60], "at": [470, 330]},
        {"id": "cup", "class": "cup", "color": "red", "size": [70, 70], "at": [320, 150],
         "container": True},
        {"id": "ball", "class": "ball", "color": "yellow", "size": [30, 30], "at": [200, 120]},
        {"id": "bottle", "class": "bottle", "color": "blue", "size": [30, 80], "at": [540, 140]},
    ],
    "actions": [
        {"verb": "wipe", "object": "cloth_a", "start": 1.0, "end": 3.0},
        {"verb": "cover", "object": "cup", "target": "ball", "start": 3.5, "end": 5.0},
        {"verb": "move", "object": "cup", "to": [420, 250], "start": 5.5, "end": 7.0},
    ],
    "queries": [
        {"instruction": "Remove the cloth that I wiped the table with", "answer": "cloth_a",
         "tags": ["SH", "SC", "CO", "MI"]},
        {"instruction": "Give me the ball", "answer": "ball", "tags": ["SH", "SS", "PO", "MI"]},
        {"instruction": "Pick the cup that I moved", "answer": "cup",
         "tags": ["SH", "SS", "CO", "MI"]},
        {"instruction": "Hand me the bottle", "answer": "bottle", "tags": ["SH", "SS", "CO", "MI"]},
    ],
}


def lerp(a, b, u):
    u = min(max(u, 0.0), 1.0)
    return (a[0] + (b[0] - a[0]) * u, a[1] + (b[1] - a[1]) * u)


def box(c, name):
    w, h = SIZE[name]
    return [round(c[0] - w / 2, 3), round(c[1] - h / 2, 3), round(c[0] + w / 2, 3),
            round(c[1] + h / 2, 3)]


def centres(f):
    c = {"cloth_a": (150.0, 330.0), "cloth_b": (470.0, 330.0), "cup": (320.0, 150.0),
         "ball": (200.0, 120.0), "bottle": (540.0, 140.0)}
    if 10 <= f <= 30:  # wipe: two strokes of +-30 px, back where it started
        ph = (f - 10) / 20 * 2
        off = 30 * (1 - abs((ph % 1) * 2 - 1))
        c["cloth_a"] = (150.0 + off, 330.0)
    if f >= 35:
        c["cup"] = lerp((320, 150), (200, 120), (f - 35) / 15)
    if f >= 55:
        c["cup"] = lerp((200, 120), (420, 250), (f - 55) / 15)
        c["ball"] = c["cup"]
    return c


def main():
    out = Path(__file__).parent / "fixture_scene"
    out.mkdir(exist_ok=True)
    objs = {k: {"boxes": [], "visible": [], "carrier": []} for k in SIZE}
    for f in range(N):
        c = centres(f)
        for k in SIZE:
            vis = 1.0
            if k == "cloth_a" and 10 <= f <= 30:
                vis = 0.7  # the hand on it
            if k == "cup" and (35 <= f <= 50 or 55 <= f <= 70):
                vis = 0.8
            car = k
            if k == "ball":
                if 46 <= f < 50:
                    vis = round(1.0 - (f - 45) / 5, 3)
                elif f >= 50:
                    vis, car = 0.0, "cup"
            objs[k]["boxes"].append(box(c[k], k))
            objs[k]["visible"].append(vis)
            objs[k]["carrier"].append(car)
    final = {k: objs[k]["boxes"][-1] for k in SIZE}
    truth = {
        "format": "g2tr-truth/1", "fps": FPS, "size": [640, 480], "n_frames": N,
        "objects": objs,
        "events": [
            {"verb": "wipe", "object": "cloth_a", "start_frame": 10, "end_frame": 30},
            {"verb": "cover", "object": "cup", "target": "ball", "start_frame": 35,
             "end_frame": 50},
            {"verb": "move", "object": "cup", "start_frame": 55, "end_frame": 70},
        ],
        "queries": [
            {"instruction": q["instruction"], "answer": q["answer"],
             "answer_box": final["cup"] if q["answer"] == "ball" else final[q["answer"]],
             "tags": q["tags"]} for q in SCRIPT["queries"]],
    }
    (out / "truth.json").write_text(json.dumps(truth) + "\n")
    (out / "scene.json").write_text(json.dumps(SCRIPT, indent=1) + "\n")


if __name__ == "__main__":
    main()
