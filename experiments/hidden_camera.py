"""Hidden objects under a harsher camera: is what a cup or a box hides still handed to its hider?

The library scenes where an object ends hidden (under a cup, in a box, shuffled under cups) are
rendered with the default camera and with harsher ones (:class:`scenes.render.Camera`: extra
sensor noise 6 grey levels, defocus blur 1.5 px and a +-25 % lighting swing, all at once), observed with the OpenCV models for
rendered scenes (``models.observe(..., "opencv", ...)``), answered by the belief, and scored like
``experiments.library_eval``: right at IoU >= 0.7 (pixel-inclusive) with ``truth.json``'s
``answer_box`` at the last frame (for a hidden object, its hider's box).

``python -m experiments.hidden_camera [--cache out/hidden_camera]`` writes
``experiments/results/hidden_camera.md``.
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from collections.abc import Sequence
from pathlib import Path
from typing import cast

import numpy as np

from g2tr_belief.geometry import box_iou_inclusive

RESULTS = Path(__file__).resolve().parent / "results"
SCENES = ("cover-then-move", "cover-uncover", "nested", "put_in-take_out", "shell-game")
#: name -> (noise_sigma grey levels, blur_sigma px, gain fraction)
CAMERAS: dict[str, tuple[float, float, float]] = {
    "default": (0.0, 0.0, 0.0), "all": (6.0, 1.5, 0.25)}


def run(cache: Path) -> list[dict[str, object]]:
    from g2tr_belief import Belief
    from g2tr_belief.observations import read_log
    from models import observe
    from scenes import library_path
    from scenes.render import Camera, render

    rows: list[dict[str, object]] = []
    for cam_name, (ns, bs, g) in CAMERAS.items():
        cam = None if cam_name == "default" else Camera(noise_sigma=ns, blur_sigma=bs, gain=g)
        for name in SCENES:
            d = cache / cam_name / name
            if not (d / "truth.json").exists():
                render(library_path(name), d, camera=cam)
            truth = json.loads((d / "truth.json").read_text(encoding="utf-8"))
            for qi, q in enumerate(truth["queries"]):
                if q["answer_box"] is None:
                    continue
                t0 = time.perf_counter()
                log = read_log(observe(d, "opencv", qi, np.random.default_rng(0)))
                out = Belief.from_log(log, video_path=str(d / "video.mp4")).posterior(
                    q["instruction"]).to_dict()
                v = box_iou_inclusive(cast("Sequence[float] | None", out.get("box")),
                                      q["answer_box"])
                rows.append({"camera": cam_name, "scene": name, "query": qi,
                             "instruction": q["instruction"],
                             "hidden": q.get("answer_carrier") not in (None, ""),
                             "iou": round(float(v), 3), "right": v >= 0.7,
                             "p": round(float(cast("float", out.get("p") or 0.0)), 3),
                             "seconds": round(time.perf_counter() - t0, 2)})
                print(cam_name, name, qi, rows[-1]["iou"], rows[-1]["p"], file=sys.stderr)
    return rows


def write(rows: Sequence[dict[str, object]], command: str) -> None:
    lines = ["# Hidden objects under a harsher camera (rendered library scenes, OpenCV models)",
             "", f"Command: `{command}`. Right = IoU >= 0.7 (pixel-inclusive) with the last "
             "frame's answer box (a hidden object's hider).", "",
             "Cameras (extra noise sigma grey levels / blur sigma px / lighting swing): " +
             ", ".join(f"{k} {v[0]:g}/{v[1]:g}/{v[2]:g}" for k, v in CAMERAS.items()), "",
             "| camera | right | mean p right | mean p wrong |", "|---|---|---|---|"]
    for cam in CAMERAS:
        sel = [r for r in rows if r["camera"] == cam]
        ok = [float(cast("float", r["p"])) for r in sel if r["right"]]
        bad = [float(cast("float", r["p"])) for r in sel if not r["right"]]
        lines.append(f"| {cam} | {len(ok)}/{len(sel)} | "
                     f"{round(float(np.mean(ok)), 2) if ok else '-'} | "
                     f"{round(float(np.mean(bad)), 2) if bad else '-'} |")
    lines += ["", "| camera | scene | query | instruction | IoU | p | right |",
              "|---|---|---|---|---|---|---|"]
    lines += [f"| {r['camera']} | {r['scene']} | {r['query']} | {r['instruction']} | "
              f"{r['iou']} | {r['p']} | {'yes' if r['right'] else 'no'} |" for r in rows]
    RESULTS.mkdir(parents=True, exist_ok=True)
    (RESULTS / "hidden_camera.md").write_text("\n".join(lines) + "\n", encoding="utf-8")


def main(argv: Sequence[str] | None = None) -> int:
    ap = argparse.ArgumentParser(prog="python -m experiments.hidden_camera", description=__doc__,
                                 formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--cache", type=Path, default=Path("out/hidden_camera"))
    a = ap.parse_args(argv)
    rows = run(a.cache)
    write(rows, f"python -m experiments.hidden_camera --cache {a.cache}")
    for cam in CAMERAS:
        sel = [r for r in rows if r["camera"] == cam]
        print(f"{cam}: {sum(bool(r['right']) for r in sel)}/{len(sel)}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
