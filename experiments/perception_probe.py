"""Perception probe (an evaluator: it reads ground truth): how good is models.opencv on the real
clips of ../shared/data/g2tr-real?

For each item: the best IoU of any last-frame object detection with the ground-truth box (the
ceiling any reasoning over these detections can reach), whether that detection is an occlusion
carry-over, and its class guess and colours. Per clip: frames with and without a hand, the
interactions found, and whether object births (a detection with no IoU >= 0.3 match in the
previous processed frame) happen near a hand (within 0.5 s of a hand-present frame).

Usage::

    python -m experiments.perception_probe [--data DIR] [--stride 2] [--overlays 1,10,13]

Writes experiments/results/perception_probe.csv and .md, and overlay PNGs of the last frame.
"""

from __future__ import annotations

import argparse
import csv
import json
import sys
import time
from pathlib import Path

import cv2
import numpy as np

from models.opencv import observe_clip, read_video

RESULTS = Path(__file__).resolve().parent / "results"


def iou(a, b) -> float:
    x1, y1, x2, y2 = max(a[0], b[0]), max(a[1], b[1]), min(a[2], b[2]), min(a[3], b[3])
    inter = max(0.0, x2 - x1) * max(0.0, y2 - y1)
    union = (a[2] - a[0]) * (a[3] - a[1]) + (b[2] - b[0]) * (b[3] - b[1]) - inter
    return inter / union if union > 0 else 0.0


def births_near_hands(per, near_s: float = 0.5) -> tuple[int, int]:
    """(births, births within near_s of a hand-present processed frame)."""
    idx = per.clip.indices
    hand = np.array([len(h.boxes) > 0 for h in per.hands])
    hand_frames = idx[hand]
    n = near = 0
    for i in range(1, len(idx)):
        for o in per.objects[i]:
            if o.occluded:
                continue
            if any(iou(o.box, p.box) >= 0.3 for p in per.objects[i - 1]):
                continue
            n += 1
            if len(hand_frames) and np.min(np.abs(hand_frames - idx[i])) <= near_s * per.clip.fps:
                near += 1
    return n, near


def overlay(per, gts, path: Path) -> None:
    clip = per.clip
    f = clip.frames[-1].copy()
    for o in per.objects[-1]:
        b = [int(round(v)) for v in o.box]
        col = (0, 200, 255) if o.occluded else (0, 255, 0)
        cv2.rectangle(f, (b[0], b[1]), (b[2], b[3]), col, 1)
        cv2.putText(f, f"{o.label[:4]} {'/'.join(o.colors)}", (b[0], max(8, b[1] - 2)),
                    cv2.FONT_HERSHEY_SIMPLEX, 0.3, col, 1)
    for h in per.hands[-1].boxes:
        b = [int(round(v)) for v in h]
        cv2.rectangle(f, (b[0], b[1]), (b[2], b[3]), (255, 0, 255), 1)
    for g in gts:
        b = [int(round(v * clip.scale)) for v in g]
        cv2.rectangle(f, (b[0], b[1]), (b[2], b[3]), (0, 0, 255), 2)
    cv2.imwrite(str(path), f)


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--data", default=str(Path(__file__).resolve().parents[2] / "shared" / "data"
                                          / "g2tr-real"))
    ap.add_argument("--stride", type=int, default=2)
    ap.add_argument("--overlays", default="")
    ap.add_argument("--no-change-split", action="store_true")
    ap.add_argument("--no-carry", action="store_true")
    args = ap.parse_args(argv)
    data = Path(args.data)
    items = json.loads((data / "items.json").read_text())["items"]
    by_clip: dict[str, list[dict]] = {}
    for it in items:
        by_clip.setdefault(it["video"], []).append(it)
    RESULTS.mkdir(parents=True, exist_ok=True)
    want = {s.strip() for s in args.overlays.split(",") if s.strip()}
    rows, clips = [], []
    t_all = time.perf_counter()
    for video, its in by_clip.items():
        t0 = time.perf_counter()
        clip = read_video(data / video, stride=args.stride)
        per = observe_clip(clip, split_by_change=not args.no_change_split,
                           carry=not args.no_carry)
        secs = time.perf_counter() - t0
        last = per.objects[-1]
        boxes = [tuple(v / clip.scale for v in o.box) for o in last]
        for it in its:
            ious = [iou(b, it["box"]) for b in boxes]
            k = int(np.argmax(ious)) if ious else -1
            best = ious[k] if ious else 0.0
            rows.append({"id": it["id"], "video": video, "instruction": it["instruction"],
                         "n_last": len(boxes), "best_iou": round(best, 3), "hit": best >= 0.7,
                         "label": last[k].label if k >= 0 else "",
                         "colors": "/".join(last[k].colors) if k >= 0 else "",
                         "occluded": bool(last[k].occluded) if k >= 0 else False})
        hand = [len(h.boxes) > 0 for h in per.hands]
        nb, near = births_near_hands(per)
        clips.append({"video": video, "frames": clip.n_frames, "processed": len(clip.indices),
                      "hand_frames": int(sum(hand)), "no_hand_frames": len(hand) - int(sum(hand)),
                      "interactions": ";".join(f"{x.start}-{x.end}" for x in per.interactions),
                      "births": nb, "births_near_hand": near, "seconds": round(secs, 2)})
        stem = Path(video).stem
        if stem in want:
            overlay(per, [it["box"] for it in its], RESULTS / f"perception_probe_{stem}.png")
        print(f"{video}: {secs:.1f} s, hits "
              f"{sum(r['hit'] for r in rows if r['video'] == video)}/{len(its)}", file=sys.stderr)
    total = time.perf_counter() - t_all
    with open(RESULTS / "perception_probe.csv", "w", newline="") as f:
        w = csv.DictWriter(f, fieldnames=list(rows[0]))
        w.writeheader()
        w.writerows(rows)
    hits = sum(r["hit"] for r in rows)
    cmd = "python -m experiments.perception_probe " + " ".join(argv if argv is not None
                                                               else sys.argv[1:])
    lines = [
        "# Perception probe: models.opencv on the real clips (development split)", "",
        f"Command: `{cmd.strip()}` (stride {args.stride}; one process on this 2-core machine).", "",
        f"**Ceiling: {hits} of {len(rows)} items** have a last-frame object detection with "
        f"IoU >= 0.7 with the ground-truth box (mean best IoU "
        f"{np.mean([r['best_iou'] for r in rows]):.3f}).", "",
        f"Time: {total:.1f} s for {len(clips)} clips "
        f"({sum(c['processed'] for c in clips)} processed frames of "
        f"{sum(c['frames'] for c in clips)}), including decoding.", "",
        "## Items", "", "| id | clip | instruction | best IoU | hit | class | colours | carried |",
        "| --- | --- | --- | --- | --- | --- | --- | --- |",
    ]
    for r in rows:
        lines.append(f"| {r['id']} | {r['video']} | {r['instruction']} | {r['best_iou']:.2f} | "
                     f"{'yes' if r['hit'] else 'no'} | {r['label']} | {r['colors']} | "
                     f"{'yes' if r['occluded'] else ''} |")
    lines += ["", "## Clips (hands and object births)", "",
              "A birth is a last-frame-style detection with no IoU >= 0.3 match in the previous "
              "processed frame; near hand = within 0.5 s of a frame with a hand box.", "",
              "| clip | frames | processed | hand | no hand | interactions (frames) | births | "
              "births near hand | s |", "| --- | --- | --- | --- | --- | --- | --- | --- | --- |"]
    for c in clips:
        lines.append(f"| {c['video']} | {c['frames']} | {c['processed']} | {c['hand_frames']} | "
                     f"{c['no_hand_frames']} | {c['interactions']} | {c['births']} | "
                     f"{c['births_near_hand']} | {c['seconds']} |")
    (RESULTS / "perception_probe.md").write_text("\n".join(lines) + "\n")
    print(f"ceiling {hits}/{len(rows)}; {total:.1f} s")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
