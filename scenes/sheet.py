"""A contact sheet: one frame from the middle of each scene's actions, tiled with captions.

``python -m scenes.sheet OUT.png [SCENE.json ...]`` (default: every library scene).
"""

from __future__ import annotations

import sys
from collections.abc import Sequence
from pathlib import Path

import cv2
import numpy as np

from .render import render_frames
from .script import load_script
from .world import simulate

__all__ = ["contact_sheet"]


def contact_sheet(paths: Sequence[str | Path], out_png: str | Path, *, columns: int = 4,
                  scale: float = 0.5) -> Path:
    """Write a PNG with, for each scene, the frame in the middle of each of its first two
    actions (captioned ``name: verb``). Returns the PNG path."""
    tiles = []
    for p in paths:
        sc = load_script(p)
        world = simulate(sc)
        picks = []
        for e in world.events[:2]:
            picks.append(((e.start_frame + e.end_frame) // 2, e.verb))
        if not picks:
            picks = [(0, "still")]
        frames = render_frames(world, [f for f, _ in picks])
        for (f, verb), img in zip(picks, frames, strict=True):
            small = cv2.resize(img, None, fx=scale, fy=scale, interpolation=cv2.INTER_AREA)
            cv2.rectangle(small, (0, 0), (small.shape[1], 18), (0, 0, 0), -1)
            cv2.putText(small, f"{sc.name}: {verb} (frame {f})", (4, 13),
                        cv2.FONT_HERSHEY_SIMPLEX, 0.42, (255, 255, 255), 1, cv2.LINE_AA)
            tiles.append(small)
    h, w = tiles[0].shape[:2]
    while len(tiles) % columns:
        tiles.append(np.zeros((h, w, 3), np.uint8))
    rows = [np.hstack(tiles[i:i + columns]) for i in range(0, len(tiles), columns)]
    out = Path(out_png)
    cv2.imwrite(str(out), np.vstack(rows))
    return out


if __name__ == "__main__":  # pragma: no cover
    from . import library_scenes

    args = sys.argv[1:]
    if not args:
        print("usage: python -m scenes.sheet OUT.png [SCENE.json ...]", file=sys.stderr)
        raise SystemExit(2)
    contact_sheet(args[1:] or library_scenes(), args[0])
