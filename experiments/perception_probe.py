"""Perception probe (an evaluator: it reads ground truth): how good is models.opencv on the real
clips of ../shared/data/g2tr-real?

For each item: the best IoU of any last-frame object detection with the ground-truth box (the
ceiling any reasoning over these detections can reach), whether that detection is an occlusion
carry-over, and its class guess and colours. Per clip: frames with and without a hand, the
stable identities found, and the stability of the detections (see :func:`stability`).

Usage::

    python -m experiments.perception_probe [--data DIR] [--stride 2] [--overlays 1,10,13]

Writes experiments/results/perception_probe.csv (items), perception_probe_clips.csv (clips) and
.md, and overlay PNGs of the last frame.
"""

from __future__ import annotations

import argparse
import csv
import sys
import time
from pathlib import Path

import cv2
import numpy as np

from g2tr_belief.geometry import box_iou as iou
from models.opencv import observe_clip, read_video
from models.recorded import load_items

RESULTS = Path(__file__).resolve().parent / "results"


def stability(per, near_s: float = 0.5) -> dict:
    """Frame-to-frame stability of the object detections of one clip.

    * births: detections with no IoU >= 0.5 match in the previous processed frame (carried
      occluded boxes included: the engine sees them as boxes too); ``births_near_hand`` those
      within ``near_s`` of a processed frame with a hand box;
    * jitter: over pairs of consecutive processed frames, for detections matched at IoU >= 0.5
      (greedy, best first) whose box is at least 20 px (processed) from every hand box of both
      frames (untouched objects), the mean and the 90th percentile of the largest change of a
      box side (clip px), and the share of such pairs whose box did not move at all.
    """
    idx = per.clip.indices
    hand = np.array([len(h.boxes) > 0 for h in per.hands])
    hand_frames = idx[hand]
    births = near = 0
    jit: list[float] = []

    def far(b, hb) -> bool:
        return all(b[2] + 20 < h[0] or h[2] + 20 < b[0] or b[3] + 20 < h[1] or h[3] + 20 < b[1]
                   for h in hb)

    for i in range(1, len(idx)):
        prev, cur = per.objects[i - 1], per.objects[i]
        for o in cur:
            if any(iou(o.box, p.box) >= 0.5 for p in prev):
                continue
            births += 1
            if len(hand_frames) and np.min(np.abs(hand_frames - idx[i])) <= near_s * per.clip.fps:
                near += 1
        pairs = sorted(((iou(o.box, p.box), a, b) for a, o in enumerate(cur)
                        for b, p in enumerate(prev)), reverse=True)
        used_a, used_b = set(), set()
        hb = list(per.hands[i].boxes) + list(per.hands[i - 1].boxes)
        for v, a, b in pairs:
            if v < 0.5:
                break
            if a in used_a or b in used_b:
                continue
            used_a.add(a)
            used_b.add(b)
            if far(cur[a].box, hb) and far(prev[b].box, hb):
                jit.append(max(abs(x - y) for x, y in zip(cur[a].box, prev[b].box, strict=True))
                           / per.clip.scale)
    j = np.array(jit) if jit else np.zeros(1)
    return {"births": births, "births_near_hand": near, "jitter_pairs": len(jit),
            "jitter_mean": float(j.mean()), "jitter_p90": float(np.percentile(j, 90)),
            "still": float((j == 0).mean())}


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
    ap.add_argument("--out", default=str(RESULTS), help="folder for the tables and overlays")
    ap.add_argument("--no-change-split", action="store_true")
    ap.add_argument("--no-carry", action="store_true")
    ap.add_argument("--per-frame", action="store_true",
                    help="segment every frame on its own (the method before stable objects)")
    args = ap.parse_args(argv)
    data = Path(args.data)
    out_dir = Path(args.out)
    items = load_items(data / "items.json")
    by_clip: dict[str, list[dict]] = {}
    for it in items:
        by_clip.setdefault(it["video"], []).append(it)
    out_dir.mkdir(parents=True, exist_ok=True)
    want = {s.strip() for s in args.overlays.split(",") if s.strip()}
    rows, clips = [], []
    t_all = time.perf_counter()
    for video, its in by_clip.items():
        t0 = time.perf_counter()
        clip = read_video(data / video, stride=args.stride)
        per = observe_clip(clip, split_by_change=not args.no_change_split,
                           carry=not args.no_carry, stable=not args.per_frame)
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
        st = stability(per)
        n_gt = len({tuple(it["box"]) for it in its})
        clips.append({"video": video, "frames": clip.n_frames, "processed": len(clip.indices),
                      "hand_frames": int(sum(hand)), "no_hand_frames": len(hand) - int(sum(hand)),
                      "stable_ids": len({o.ident for fr in per.objects for o in fr
                                         if o.ident >= 0}),
                      "n_gt": n_gt, **st, "seconds": round(secs, 2)})
        stem = Path(video).stem
        if stem in want:
            overlay(per, [it["box"] for it in its], out_dir / f"perception_probe_{stem}.png")
        print(f"{video}: {secs:.1f} s, hits "
              f"{sum(r['hit'] for r in rows if r['video'] == video)}/{len(its)}", file=sys.stderr)
    total = time.perf_counter() - t_all
    with open(out_dir / "perception_probe.csv", "w", newline="") as f:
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
    tb = sum(c["births"] for c in clips)
    tg = sum(c["n_gt"] for c in clips)
    jp = sum(c["jitter_pairs"] for c in clips)
    jm = sum(c["jitter_mean"] * c["jitter_pairs"] for c in clips) / max(1, jp)
    still = sum(c["still"] * c["jitter_pairs"] for c in clips) / max(1, jp)
    lines[6:6] = [f"**Stability:** {tb} births over {len(clips)} clips "
                  f"({tb / max(1, tg):.1f} per distinct ground-truth object, {tg} of them); "
                  f"untouched-box jitter {jm:.2f} px mean over {jp} matched pairs, "
                  f"{100 * still:.0f}% of them exactly still.", ""]
    lines += ["", "## Clips (hands, stable identities, stability)", "",
              "A birth is a detection with no IoU >= 0.5 match in the previous processed frame; "
              "near hand = within 0.5 s of a frame with a hand box. gt = distinct ground-truth "
              "boxes of the clip's items (a lower bound on the objects placed). Jitter: largest "
              "side change (clip px) of a box matched at IoU >= 0.5 between consecutive processed "
              "frames, at least 20 px from any hand box; still = share of those pairs that did "
              "not move. ids: distinct stable identities reported in the clip.", "",
              "| clip | frames | processed | hand | ids | gt | births | near hand | "
              "jitter mean | jitter p90 | still | s |",
              "| --- | --- | --- | --- | --- | --- | --- | --- | --- | --- | --- | --- |"]
    for c in clips:
        lines.append(f"| {c['video']} | {c['frames']} | {c['processed']} | {c['hand_frames']} | "
                     f"{c['stable_ids']} | {c['n_gt']} | {c['births']} | {c['births_near_hand']} | "
                     f"{c['jitter_mean']:.2f} | {c['jitter_p90']:.2f} | {c['still']:.2f} | "
                     f"{c['seconds']} |")
    (out_dir / "perception_probe.md").write_text("\n".join(lines) + "\n")
    with open(out_dir / "perception_probe_clips.csv", "w", newline="") as f:
        w = csv.DictWriter(f, fieldnames=list(clips[0]))
        w.writeheader()
        w.writerows(clips)
    print(f"ceiling {hits}/{len(rows)}; births {tb}; jitter {jm:.2f} px, still {still:.2f}; "
          f"{total:.1f} s")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
