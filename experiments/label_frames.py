"""Labelling helper: render frames of a clip to PNG with a pixel grid, to read boxes off them.

Used to write ``experiments/data/real_extra_items.json`` by looking at the frames (the boxes
there were read off these renders and then checked by drawing them, ``--boxes``). It is a tool
for a person labelling, not part of any evaluation.

``python -m experiments.label_frames VIDEO --frames 0,100,-1 [--crop x1,y1,x2,y2] [--grid 50]
[--boxes x1,y1,x2,y2;...] [--out DIR]``

Frame ``-1`` is the clip's last frame. The grid lines are every ``--grid`` clip px, labelled in
clip px; ``--crop`` renders only that region, enlarged to at least 800 px wide; ``--boxes`` draws
boxes (clip px) in magenta.
"""

from __future__ import annotations

import argparse
import sys
from collections.abc import Sequence
from pathlib import Path

import cv2
import numpy as np
from numpy.typing import NDArray


def read_frames(path: Path, wanted: Sequence[int]) -> dict[int, NDArray[np.uint8]]:
    """The frames ``wanted`` (negative: from the end) of the video, BGR, clip px."""
    cap = cv2.VideoCapture(str(path))
    frames: list[NDArray[np.uint8]] = []
    while True:
        ok, f = cap.read()
        if not ok:
            break
        frames.append(np.asarray(f, dtype=np.uint8))
    cap.release()
    n = len(frames)
    return {(w if w >= 0 else n + w): frames[w] for w in wanted if -n <= w < n}


def render(frame: NDArray[np.uint8], grid: int, crop: Sequence[int] | None,
           boxes: Sequence[Sequence[float]]) -> NDArray[np.uint8]:
    """The frame with a labelled grid and ``boxes`` drawn, cropped and enlarged if asked."""
    img = frame.copy()
    h, w = img.shape[:2]
    x0, y0, x1, y1 = crop if crop else (0, 0, w, h)
    scale = max(1.0, 800.0 / (x1 - x0))
    img = np.ascontiguousarray(cv2.resize(img[y0:y1, x0:x1], None, fx=scale, fy=scale,
                                          interpolation=cv2.INTER_CUBIC), dtype=np.uint8)
    step = grid
    for gx in range((x0 // step + 1) * step, x1, step):
        X = int((gx - x0) * scale)
        cv2.line(img, (X, 0), (X, img.shape[0] - 1), (0, 255, 255), 1)
        cv2.putText(img, str(gx), (X + 2, 12), cv2.FONT_HERSHEY_SIMPLEX, 0.4, (0, 255, 255), 1)
    for gy in range((y0 // step + 1) * step, y1, step):
        Y = int((gy - y0) * scale)
        cv2.line(img, (0, Y), (img.shape[1] - 1, Y), (0, 255, 255), 1)
        cv2.putText(img, str(gy), (2, Y - 2), cv2.FONT_HERSHEY_SIMPLEX, 0.4, (0, 255, 255), 1)
    for b in boxes:
        p1 = (int((b[0] - x0) * scale), int((b[1] - y0) * scale))
        p2 = (int((b[2] - x0) * scale), int((b[3] - y0) * scale))
        cv2.rectangle(img, p1, p2, (255, 0, 255), 2)
    return img


def sheet(frames: dict[int, NDArray[np.uint8]], width: int = 400) -> NDArray[np.uint8]:
    """Frames side by side, 4 a row, each ``width`` px wide with its index written on it."""
    tiles = []
    for i, f in sorted(frames.items()):
        t = cv2.resize(f, (width, round(f.shape[0] * width / f.shape[1])),
                       interpolation=cv2.INTER_AREA)
        cv2.putText(t, str(i), (5, 25), cv2.FONT_HERSHEY_SIMPLEX, 0.8, (0, 255, 255), 2)
        tiles.append(t)
    while len(tiles) % 4:
        tiles.append(np.zeros_like(tiles[0]))
    return np.vstack([np.hstack(tiles[k:k + 4]) for k in range(0, len(tiles), 4)])


def main(argv: Sequence[str] | None = None) -> int:
    ap = argparse.ArgumentParser(prog="python -m experiments.label_frames", description=__doc__,
                                 formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("video", type=Path)
    ap.add_argument("--frames", default="0,-1")
    ap.add_argument("--crop")
    ap.add_argument("--grid", type=int, default=50)
    ap.add_argument("--boxes", default="")
    ap.add_argument("--out", type=Path, default=Path("/tmp/label"))
    ap.add_argument("--sheet", type=int, default=0,
                    help="instead: one contact sheet of every N-th frame, 4 a row, numbered")
    a = ap.parse_args(argv)
    if a.sheet:
        a.out.mkdir(parents=True, exist_ok=True)
        allf = read_frames(a.video, list(range(0, 100000, a.sheet)) + [-1])
        p = a.out / f"{a.video.stem}_sheet{a.sheet}.png"
        cv2.imwrite(str(p), sheet(allf))
        print(p)
        return 0
    crop = [int(v) for v in a.crop.split(",")] if a.crop else None
    boxes = [[float(v) for v in b.split(",")] for b in a.boxes.split(";") if b]
    a.out.mkdir(parents=True, exist_ok=True)
    frames = read_frames(a.video, [int(v) for v in a.frames.split(",")])
    for i, f in frames.items():
        p = a.out / f"{a.video.stem}_{i:04d}{'_crop' if crop else ''}.png"
        cv2.imwrite(str(p), render(f, a.grid, crop, boxes))
        print(p)
    return 0


if __name__ == "__main__":
    sys.exit(main())
