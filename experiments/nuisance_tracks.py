"""Where the nuisance flips come from: how many of a clip's stable objects its nuisance copies keep.

``python -m experiments.real_clips`` counts the items whose outcome a nuisance copy (mirrored,
brightness +-20%, re-encoded, 0.75x) changes. This study looks one level down, at the perception
itself: for every clip, the stable objects (the perception's identities, ``ids`` of the
``opencv-objects`` records, parameters ``models/opencv/fitted/authors-all.json``) of the clip and of
each copy, the copy's boxes mapped back into the clip's px (:func:`back_box`), and the share of the
clip's identities the copy reproduces (:func:`kept_share`).

An identity ``a`` of the clip is *kept* by the copy when some identity ``b`` of the copy has box
IoU >= 0.5 with it in at least half of the processed frames either reports, counting the frames of
the longer of the two (a track that the copy splits, merges, starts later or ends sooner is not
kept). The share is over the clip's identities; 1.0 means the copy perceives the same objects over
the same frames.

Two *exact* transforms separate the code's own sensitivity from the codec's: the decoded frames of
the clip flipped left-right in memory (``flip``) and multiplied by 1.2 in memory (``gain1.2``), no
re-encoding. Every nuisance copy of ``real_clips`` is re-encoded (mp4v), so ``reencode`` alone is
the codec's share of the others.

Columns also give each clip's share of processed frames with a hand box (the perception's own) and
the items whose outcome each copy changes (from ``experiments/results/real_clips.csv``, written by
``python -m experiments.real_clips``).

Writes ``experiments/results/nuisance_tracks.md`` (and ``.csv``).

``python -m experiments.nuisance_tracks [--no-exact]``
"""

from __future__ import annotations

import argparse
import csv
import sys
from collections.abc import Sequence
from dataclasses import replace
from pathlib import Path
from typing import Any

import cv2
import numpy as np

from experiments.clip_protocol import (
    NUISANCES,
    Corpus,
    _read,
    corpora,
    nuisance_video,
    perception_log,
)
from experiments.real_clips import FITTED, RESULTS
from g2tr_belief.geometry import box_iou
from g2tr_belief.observations import ObservationLog
from models.opencv.observe import perceive, prepare, to_records
from models.opencv.params import PerceptionParams, load_params

#: In-memory transforms of the decoded frames (no codec).
EXACT: tuple[str, ...] = ("flip", "gain1.2")

__all__ = ["identities", "back_box", "kept_share", "hand_share", "exact_log", "run", "main"]

Tracks = dict[int, dict[int, list[float]]]


def back_box(box: Sequence[float], kind: str, width: float) -> list[float]:
    """A box of a copy of ``kind`` (a nuisance of :data:`NUISANCES` or of :data:`EXACT`) in
    the px of the clip it was made from, ``width`` the clip's width."""
    x1, y1, x2, y2 = (float(v) for v in box)
    if kind in ("mirror", "flip"):
        return [width - x2, y1, width - x1, y2]
    if kind == "scale0.75":
        s = width / round(width * 0.75)
        return [x1 * s, y1 * s, x2 * s, y2 * s]
    return [x1, y1, x2, y2]


def identities(log: ObservationLog, kind: str | None = None,
               width: float | None = None) -> Tracks:
    """Per stable identity (>= 0), its box in each frame it is reported in (clip px of the
    original clip: a copy's boxes mapped back by :func:`back_box`)."""
    out: Tracks = {}
    w = float(log.video.size[0] if width is None else width)
    for r in log.records:
        if r.source != "opencv-objects":
            continue
        for b, i in zip(r.boxes, r.extra.get("ids", [-1] * len(r.boxes)), strict=True):
            if int(i) < 0:
                continue
            bb = [float(v) for v in b]
            out.setdefault(int(i), {})[int(r.frame)] = (bb if kind is None
                                                         else back_box(bb, kind, w))
    return out


def _same(a: dict[int, list[float]], b: dict[int, list[float]]) -> bool:
    common = set(a) & set(b)
    if not common:
        return False
    agree = sum(box_iou(a[f], b[f]) >= 0.5 for f in common)
    return agree >= 0.5 * max(len(a), len(b))


def kept_share(clip: Tracks, copy: Tracks) -> float:
    """Share of the identities of ``clip`` that ``copy`` keeps (see the module docstring);
    1.0 for a clip with none."""
    if not clip:
        return 1.0
    return sum(any(_same(a, b) for b in copy.values()) for a in clip.values()) / len(clip)


def hand_share(log: ObservationLog) -> float:
    """Share of processed frames whose ``opencv-hands`` record has a box."""
    h = [len(r.boxes) > 0 for r in log.records if r.source == "opencv-hands"]
    return float(np.mean(h)) if h else 0.0


def exact_log(path: Path, kind: str, params: PerceptionParams) -> ObservationLog:
    """The perception's log of the clip ``path`` with its decoded frames transformed in memory
    (``flip``: left-right; ``gain1.2``: every pixel times 1.2, saturating), no re-encoding."""
    clip = _read(path, params)
    f = clip.frames
    if kind == "flip":
        g = np.ascontiguousarray(f[:, :, ::-1])
    elif kind == "gain1.2":
        g = cv2.convertScaleAbs(f.reshape(-1, f.shape[2], 3), alpha=1.2).reshape(f.shape)
    else:
        raise ValueError(f"exact_log: unknown kind {kind!r}")
    per = perceive(prepare(replace(clip, frames=g), params), params)
    video, recs = to_records(per)
    return ObservationLog(video=video, records=tuple(recs))


def _flips(path: Path) -> dict[tuple[str, str, str], bool]:
    """(corpus, item id, nuisance) -> whether the copy changed the item's outcome, from the
    rows of ``real_clips.csv`` (empty when the file is missing)."""
    if not path.exists():
        return {}
    with open(path, newline="", encoding="utf-8") as f:
        rows = list(csv.DictReader(f))
    base = {(r["corpus"], r["id"]): r["right"] for r in rows
            if r["protocol"] in ("in-fold:all", "out-of-source")
            and r["params"] == "fitted/authors-all.json"}
    out = {}
    for r in rows:
        if r["protocol"].startswith("nuisance:") and (r["corpus"], r["id"]) in base:
            out[(r["corpus"], r["id"], r["protocol"].split(":", 1)[1])] = \
                r["right"] != base[(r["corpus"], r["id"])]
    return out


def run(cs: Sequence[Corpus], params: PerceptionParams, exact: bool = True) -> list[dict[str, Any]]:
    """One row per clip: identities, hand share, kept share under each copy, changed items."""
    flips = _flips(RESULTS / "real_clips.csv")
    kinds = list(NUISANCES) + (list(EXACT) if exact else [])
    rows = []
    for c in cs:
        for v in c.clips():
            src = c.video_dir / v
            log, _ = perception_log(src, params)
            w = float(log.video.size[0])
            ref = identities(log)
            row: dict[str, Any] = {"corpus": c.name, "clip": v, "items": [
                it["id"] for it in c.items if it["video"] == v],
                "identities": len(ref), "hand_share": round(hand_share(log), 2)}
            for k in kinds:
                if k in NUISANCES:
                    lk, _ = perception_log(nuisance_video(src, k), params, store_prep=False)
                else:
                    lk = exact_log(src, k, params)
                row[k] = round(kept_share(ref, identities(lk, k, w)), 2)
                row[f"changed:{k}"] = [i for i in row["items"]
                                       if flips.get((c.name, i, k), False)]
            rows.append(row)
            print(f"{c.name} {v}: " + ", ".join(f"{k} {row[k]}" for k in kinds), flush=True)
    return rows


def _write(rows: Sequence[dict[str, Any]], kinds: Sequence[str], command: str) -> None:
    RESULTS.mkdir(parents=True, exist_ok=True)
    with open(RESULTS / "nuisance_tracks.csv", "w", newline="", encoding="utf-8") as f:
        w = csv.writer(f)
        w.writerow(["corpus", "clip", "items", "identities", "hand_share", *kinds,
                    *[f"changed:{k}" for k in kinds if k in NUISANCES]])
        for r in rows:
            w.writerow([r["corpus"], r["clip"], " ".join(r["items"]), r["identities"],
                        r["hand_share"], *[r[k] for k in kinds],
                        *[" ".join(r[f"changed:{k}"]) for k in kinds if k in NUISANCES]])
    L = ["# Nuisance copies, one level down: the stable objects each copy keeps", "",
         f"Command: `{command}` (parameters `models/opencv/fitted/authors-all.json`; items "
         "changed from `real_clips.csv` of `python -m experiments.real_clips`). A clip's "
         "identity is kept when an identity of the copy has box IoU >= 0.5 with it in at least "
         "half of the frames either reports (see the module docstring). `flip` and `gain1.2` "
         "transform the decoded frames in memory (no codec); every other copy is re-encoded.",
         "", "## Per clip", "",
         "| corpus | clip | items | identities | hand frames | "
         + " | ".join(kinds) + " | items changed (any copy) |",
         "|" + "---|" * (6 + len(kinds))]
    for r in rows:
        ch = sorted({i for k in kinds if k in NUISANCES for i in r[f"changed:{k}"]},
                    key=lambda s: (len(s), s))
        L.append(f"| {r['corpus']} | {Path(r['clip']).stem} | {', '.join(r['items'])} | "
                 f"{r['identities']} | {r['hand_share']:.2f} | "
                 + " | ".join(f"{r[k]:.2f}" for k in kinds) + f" | {', '.join(ch) or '-'} |")
    L += ["", "## Summary", "",
          "| copy | mean kept share | clips keeping all | kept share, clips with hand frames "
          "< 0.4 | >= 0.4 | items changed in clips with hand frames < 0.4 | >= 0.4 |",
          "|---|---|---|---|---|---|---|"]
    lo = [r for r in rows if r["hand_share"] < 0.4]
    hi = [r for r in rows if r["hand_share"] >= 0.4]
    for k in kinds:
        def mean(sel: Sequence[dict[str, Any]], key: str = k) -> str:
            return f"{np.mean([r[key] for r in sel]):.2f} ({len(sel)} clips)" if sel else "-"
        n_lo = sum(len(r.get(f"changed:{k}", [])) for r in lo) if k in NUISANCES else "-"
        n_hi = sum(len(r.get(f"changed:{k}", [])) for r in hi) if k in NUISANCES else "-"
        L.append(f"| {k} | {np.mean([r[k] for r in rows]):.2f} | "
                 f"{sum(r[k] >= 1.0 for r in rows)}/{len(rows)} | {mean(lo)} | {mean(hi)} | "
                 f"{n_lo} | {n_hi} |")
    (RESULTS / "nuisance_tracks.md").write_text("\n".join(L) + "\n")


def main(argv: Sequence[str] | None = None) -> int:
    ap = argparse.ArgumentParser(prog="python -m experiments.nuisance_tracks", description=__doc__,
                                 formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--no-exact", action="store_true",
                    help="leave out the in-memory transforms (each perceives every clip twice)")
    a = ap.parse_args(argv)
    cv2.setNumThreads(1)
    params = load_params(FITTED / "authors-all.json")
    rows = run(corpora(), params, exact=not a.no_exact)
    kinds = list(NUISANCES) + ([] if a.no_exact else list(EXACT))
    _write(rows, kinds, "python -m experiments.nuisance_tracks"
           + (" --no-exact" if a.no_exact else ""))
    return 0


if __name__ == "__main__":
    sys.exit(main())
