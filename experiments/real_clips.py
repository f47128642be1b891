"""The real robot clips (``../shared/data/g2tr-real``): ground every instruction on the CPU.

For each clip the OpenCV models (``models.opencv.observe_video``: stable objects, hands) observe
the video once; the belief answers each of the clip's instructions from that log; the evaluator
(this file, the only reader of the items' boxes) scores the last-frame box against the ground
truth at IoU >= 0.7, the paper's metric. Writes ``experiments/results/real_clips.csv`` (one row
an item: instruction, our box, IoU, p, right) and ``real_clips.md`` (totals, the reliability of
``p``, seconds per clip, the command).

``python -m experiments.real_clips [--data DIR] [--stride N] [--parser rules|embed]``
"""

from __future__ import annotations

import argparse
import csv
import sys
import time
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np

from g2tr_belief import Belief
from g2tr_belief.geometry import box_iou as iou
from g2tr_belief.observations import ObservationLog
from models.recorded import load_items

RESULTS = Path(__file__).resolve().parent / "results"
DEFAULT_DATA = Path(__file__).resolve().parents[2] / "shared" / "data" / "g2tr-real"

__all__ = ["run_real_clips", "iou", "main"]


def _parser(name: str) -> Any:
    if name == "embed":
        from models.parser import parse

        return parse
    from g2tr_belief.query import parse_instruction

    return parse_instruction


def run_real_clips(data: Path = DEFAULT_DATA, stride: int | None = None, parser: str = "rules",
                   ids: Sequence[str] | None = None, write: bool = True) -> dict[str, Any]:
    """Score the split; ``ids`` limits it to those items (the CI baseline)."""
    from models.opencv import observe_video

    items = load_items(data / "items.json")
    if ids is not None:
        items = [it for it in items if it["id"] in set(ids)]
    parse = _parser(parser)
    logs: dict[str, tuple[ObservationLog, float]] = {}
    rows = []
    for it in items:
        if it["video"] not in logs:
            t0 = time.perf_counter()
            video, recs = observe_video(str(data / it["video"]), stride=stride)
            logs[it["video"]] = (ObservationLog(video=video, records=tuple(recs)),
                                 time.perf_counter() - t0)
        log, _ = logs[it["video"]]
        t0 = time.perf_counter()
        post = Belief.from_log(log).posterior(parse(it["instruction"]))
        dt = time.perf_counter() - t0
        v = 0.0 if post.box is None else iou(post.box, it["box"])
        rows.append({"id": it["id"], "video": it["video"], "instruction": it["instruction"],
                     "box": None if post.box is None else [round(x, 1) for x in post.box],
                     "iou": round(v, 3), "p": round(post.p, 3), "right": v >= 0.7,
                     "ground_s": round(dt, 3)})
    right = [r for r in rows if r["right"]]
    wrong = [r for r in rows if not r["right"]]
    per_clip = [s for _, s in logs.values()]
    out = {
        "items": len(rows), "right": len(right),
        "accuracy": round(100.0 * len(right) / max(len(rows), 1), 1),
        "mean_p_right": round(float(np.mean([r["p"] for r in right])), 3) if right else None,
        "mean_p_wrong": round(float(np.mean([r["p"] for r in wrong])), 3) if wrong else None,
        "reliability": _bins(rows),
        "seconds_per_clip": round(float(np.mean(per_clip)), 2) if per_clip else None,
        "seconds_total": round(float(sum(per_clip) + sum(r["ground_s"] for r in rows)), 1),
        "clips": len(logs), "stride": stride, "parser": parser, "rows": rows,
        "command": "python -m experiments.real_clips" + (f" --stride {stride}" if stride else "")
                   + (f" --parser {parser}" if parser != "rules" else ""),
    }
    if write:
        _write(out)
    return out


def _bins(rows: Sequence[dict[str, Any]]) -> list[dict[str, Any]]:
    out = []
    for lo, hi in ((0.0, 0.5), (0.5, 0.8), (0.8, 1.01)):
        sel = [r for r in rows if lo <= r["p"] < hi]
        if sel:
            out.append({"p": f"{lo:.1f}-{min(hi, 1.0):.1f}", "n": len(sel),
                        "accuracy": round(float(np.mean([r["right"] for r in sel])), 3)})
    return out


def _write(out: dict[str, Any]) -> None:
    RESULTS.mkdir(parents=True, exist_ok=True)
    with open(RESULTS / "real_clips.csv", "w", newline="", encoding="utf-8") as f:
        w = csv.writer(f)
        w.writerow(["id", "video", "instruction", "box", "iou", "p", "right"])
        for r in out["rows"]:
            w.writerow([r["id"], r["video"], r["instruction"], r["box"], r["iou"], r["p"],
                        r["right"]])
    lines = ["# Real robot clips (development split)", "",
             f"Command: `{out['command']}`. {out['right']} of {out['items']} right "
             f"({out['accuracy']}%, IoU >= 0.7 with the last-frame box); the authors' GPU "
             "pipeline got 24 of these 35.", "",
             f"Mean p of right answers {out['mean_p_right']}, of wrong ones "
             f"{out['mean_p_wrong']}. Perception {out['seconds_per_clip']} s a clip "
             f"({out['clips']} clips, {out['seconds_total']} s in all, on this 2-core machine).",
             "", "| p | n | accuracy |", "|---|---|---|"]
    lines += [f"| {b['p']} | {b['n']} | {b['accuracy']} |" for b in out["reliability"]]
    lines += ["", "| id | instruction | IoU | p | right |", "|---|---|---|---|---|"]
    lines += [f"| {r['id']} | {r['instruction']} | {r['iou']:.2f} | {r['p']:.2f} | "
              f"{'yes' if r['right'] else 'no'} |" for r in out["rows"]]
    (RESULTS / "real_clips.md").write_text("\n".join(lines) + "\n")


def main(argv: Sequence[str] | None = None) -> int:
    ap = argparse.ArgumentParser(prog="python -m experiments.real_clips", description=__doc__)
    ap.add_argument("--data", type=Path, default=DEFAULT_DATA)
    ap.add_argument("--stride", type=int)
    ap.add_argument("--parser", choices=("rules", "embed"), default="rules")
    ap.add_argument("--no-write", action="store_true")
    a = ap.parse_args(argv)
    if not (a.data / "items.json").exists():
        print(f"real_clips: error: {a.data}/items.json not found", file=sys.stderr)
        return 2
    out = run_real_clips(a.data, a.stride, a.parser, write=not a.no_write)
    print(f"{out['right']}/{out['items']} right ({out['accuracy']}%), mean p right "
          f"{out['mean_p_right']} wrong {out['mean_p_wrong']}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
