"""Objects are not cut by the surface's outline: a tall thing standing near the far edge of the
table rises past it in the image (a bottle's cap over the floor, a mug in front of a shirt).

The object stage segments against the surface, inside the surface's region; what of an object
lies outside that region is lost and its box is cut there. Outside the surface there is no
surface model to segment against, but there is the clip's long-term reference: what a placed
object covers there differs from the reference (it was not there for most of the clip), while
the floor and the walls do not. So for each stable identity, at its last view clear of hands,
the connected parts of the change against the reference that lie outside the surface, not on the
arm, and touch its box where the box meets the surface's outline, are added to its box, in every
frame it is reported in (one extent per identity, so the box does not flicker).
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import replace

import cv2
import numpy as np
from numpy.typing import NDArray

from .objects import ObjectBlob

__all__ = ["extend_past_surface"]


def _extension(box: tuple[float, float, float, float], off: NDArray[np.bool_],
               table: NDArray[np.bool_], min_overlap: float = 0.5
               ) -> tuple[float, float, float, float]:
    """``box`` grown by the components of ``off`` (changed, off the surface, not arm) that
    touch it along a side where it meets the surface's outline and overlap that side's span by
    at least ``min_overlap``."""
    h, w = off.shape
    x1, y1, x2, y2 = (int(round(v)) for v in box)
    x1, y1 = max(0, x1), max(0, y1)
    x2, y2 = min(w, x2), min(h, y2)
    if x2 - x1 < 2 or y2 - y1 < 2:
        return box
    # the box must meet the surface's outline: off-surface pixels just outside one of its sides
    pad = 3
    sides = {
        "top": (slice(max(0, y1 - pad), y1), slice(x1, x2)),
        "bottom": (slice(y2, min(h, y2 + pad)), slice(x1, x2)),
        "left": (slice(y1, y2), slice(max(0, x1 - pad), x1)),
        "right": (slice(y1, y2), slice(x2, min(w, x2 + pad))),
    }
    n, cc, st, _ = cv2.connectedComponentsWithStats(off.astype(np.uint8), connectivity=8)
    if n <= 1:
        return box
    out = [float(x1), float(y1), float(x2), float(y2)]
    for name, sl in sides.items():
        strip_tab = table[sl]
        if strip_tab.size == 0 or strip_tab.mean() > 0.5:
            continue  # that side lies on the surface: nothing was cut there
        hit = np.unique(cc[sl][off[sl]])
        for k in hit[hit > 0]:
            cx, cy, cw, ch, _ = st[k]
            if name in ("top", "bottom"):
                span = min(x2, cx + cw) - max(x1, cx)
                if span < min_overlap * (x2 - x1) or cw > 1.5 * (x2 - x1):
                    continue
            else:
                span = min(y2, cy + ch) - max(y1, cy)
                if span < min_overlap * (y2 - y1) or ch > 1.5 * (y2 - y1):
                    continue
            out = [min(out[0], cx), min(out[1], cy), max(out[2], cx + cw), max(out[3], cy + ch)]
    return (out[0], out[1], out[2], out[3])


def extend_past_surface(objects: Sequence[Sequence[ObjectBlob]],
                        change: Sequence[NDArray[np.float32]],
                        arms: Sequence[NDArray[np.bool_]], table: NDArray[np.bool_],
                        threshold: float = 1.0, arm_px: int = 5) -> list[tuple[ObjectBlob, ...]]:
    """``objects`` (per processed frame) with each stable identity's box grown past the
    surface's outline (see the module docstring). ``change`` is each frame's change evidence
    against the clip's reference, ``threshold`` the evidence that counts as changed, ``arm_px``
    the arm mask's dilation."""
    last: dict[int, int] = {}
    for i, frame in enumerate(objects):
        for o in frame:
            if o.ident >= 0 and not o.occluded and not o.held:
                last[o.ident] = i
    grown: dict[int, tuple[tuple[float, ...], tuple[float, float, float, float]]] = {}
    k = np.ones((2 * arm_px + 1, 2 * arm_px + 1), np.uint8)
    by_frame: dict[int, list[int]] = {}
    for ident, i in last.items():
        by_frame.setdefault(i, []).append(ident)
    for i, idents in by_frame.items():
        arm = cv2.dilate(arms[i].astype(np.uint8), k).astype(bool)
        off = (cv2.medianBlur(change[i], 5) >= threshold) & ~table & ~arm
        off = cv2.morphologyEx(off.astype(np.uint8), cv2.MORPH_OPEN,
                               np.ones((3, 3), np.uint8)).astype(bool)
        if not off.any():
            continue
        boxes = {o.ident: o.box for o in objects[i] if o.ident in idents}
        for ident in idents:
            b = _extension(boxes[ident], off, table)
            if b != boxes[ident]:
                grown[ident] = (boxes[ident], b)
    if not grown:
        return [tuple(f) for f in objects]

    def grow(o: ObjectBlob) -> ObjectBlob:
        # frames that report the box the extent was found for (a stable object keeps one box;
        # a followed or differently grouped one is left as it is)
        if o.ident not in grown or o.held:
            return o
        ref, b = grown[o.ident]
        if max(abs(u - v) for u, v in zip(o.box, ref, strict=True)) > 2.0:
            return o
        return replace(o, box=b)

    return [tuple(grow(o) for o in frame) for frame in objects]
