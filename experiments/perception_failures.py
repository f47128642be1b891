"""Where the real clips' wrong answers come from, by kind (an evaluator: it reads the boxes).

Every item of every corpus is answered out of fold (the authors' items with the parameters
fitted without their fold, the other sources' with those fitted on all the authors' clips,
as in :mod:`experiments.real_clips`), then put into one of these kinds:

* ``right``: the answer's box has IoU >= 0.7 with the truth;
* ``no proposal``: no object box of the last processed frame overlaps the truth (best IoU < 0.3):
  the perception never offered the object, nothing downstream could answer it;
* ``partial / merged box``: the best last-frame box has IoU 0.3-0.7 (part of the object, or it
  merged with a neighbour or a shadow);
* ``box there, other chosen``: a last-frame box has IoU >= 0.7 but the engine answered another
  one (the events or identities the perception logged point elsewhere);
* ``no answer``: the engine gave no box.

``python -m experiments.perception_failures [--cache DIR]`` writes
``experiments/results/perception_failures.md``.
"""

from __future__ import annotations

import argparse
import sys
from collections import Counter
from pathlib import Path
from typing import Any

from experiments.clip_protocol import CACHE, IOU_RIGHT, clip_folds, corpora, perception_log
from g2tr_belief import Belief
from g2tr_belief.geometry import box_iou
from g2tr_belief.observations import Detections
from g2tr_belief.query import parse_instruction
from models.opencv.observe import OBJECT_SOURCE
from models.opencv.params import load_params

RESULTS = Path(__file__).resolve().parent / "results"
FITTED = Path(__file__).resolve().parents[1] / "models" / "opencv" / "fitted"

__all__ = ["failure_kind", "diagnose", "main"]


def failure_kind(answer_iou: float, best_end_iou: float, has_box: bool) -> str:
    """The kind of an item's outcome (see the module docstring)."""
    if answer_iou >= IOU_RIGHT:
        return "right"
    if not has_box:
        return "no answer"
    if best_end_iou < 0.3:
        return "no proposal"
    if best_end_iou < IOU_RIGHT:
        return "partial / merged box"
    return "box there, other chosen"


def diagnose(cache: Path = CACHE) -> list[dict[str, Any]]:
    """One row per item of every corpus, answered out of fold, with its kind."""
    rows: list[dict[str, Any]] = []
    cs = corpora()
    fold_of: dict[tuple[str, str], str] = {}
    for c in cs:
        if c.name == "authors":
            for k, f in enumerate(clip_folds(c)):
                for v in f:
                    fold_of[(c.name, v)] = f"authors-fold{k}"
        else:
            for v in c.clips():
                fold_of[(c.name, v)] = "authors-all"
    for c in cs:
        for v in c.clips():
            params = load_params(FITTED / f"{fold_of[(c.name, v)]}.json")
            log, _ = perception_log(c.video_dir / v, params, cache)
            belief = Belief.from_log(log)
            objs = [r for r in log.records
                    if isinstance(r, Detections) and r.source == OBJECT_SOURCE]
            last = objs[-1]
            held = sum(any(r.extra.get("held", [])) for r in objs)
            ids = {i for r in objs for i in r.extra.get("ids", []) if i >= 0}
            for it in (i for i in c.items if i["video"] == v):
                post = belief.posterior(parse_instruction(it["instruction"]))
                a_iou = 0.0 if post.box is None else float(box_iou(post.box, it["box"]))
                best = max((float(box_iou(b, it["box"])) for b in last.boxes), default=0.0)
                rows.append({"corpus": c.name, "id": it["id"], "video": v,
                             "instruction": it["instruction"], "iou": round(a_iou, 2),
                             "p": round(float(post.p), 2), "best_end_iou": round(best, 2),
                             "end_boxes": len(last.boxes), "identities": len(ids),
                             "held_frames": held, "frames": len(objs),
                             "kind": failure_kind(a_iou, best, post.box is not None)})
    return rows


def _write(rows: list[dict[str, Any]], command: str) -> None:
    L = ["# Where the wrong answers come from (out of fold)", "",
         f"Command: `{command}`. Kinds: see `experiments/perception_failures.py`.", ""]
    for cname in sorted({r["corpus"] for r in rows}):
        sel = [r for r in rows if r["corpus"] == cname]
        cnt = Counter(r["kind"] for r in sel)
        L.append(f"**{cname}** ({len(sel)} items): " + ", ".join(
            f"{k} {n}" for k, n in cnt.most_common()))
        L.append("")
    L += ["| corpus | id | instruction | kind | answer IoU | p | best last-frame IoU | "
          "last-frame boxes | identities | frames with a held box / processed |",
          "|---|---|---|---|---|---|---|---|---|---|"]
    for r in rows:
        L.append(f"| {r['corpus']} | {r['id']} | {r['instruction']} | {r['kind']} | {r['iou']} "
                 f"| {r['p']} | {r['best_end_iou']} | {r['end_boxes']} | {r['identities']} | "
                 f"{r['held_frames']}/{r['frames']} |")
    RESULTS.mkdir(parents=True, exist_ok=True)
    (RESULTS / "perception_failures.md").write_text("\n".join(L) + "\n")


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(prog="python -m experiments.perception_failures",
                                 description=__doc__,
                                 formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--cache", type=Path, default=CACHE,
                    help="where the decode + evidence stages are cached")
    a = ap.parse_args(argv)
    rows = diagnose(a.cache)
    _write(rows, "python -m experiments.perception_failures")
    for k, n in Counter((r["corpus"], r["kind"]) for r in rows).most_common():
        print(k, n)
    return 0


if __name__ == "__main__":
    sys.exit(main())
