"""Pieces that came together are one thing: grouping stable objects by common fate.

A segmentation against the surface cuts a many-coloured object into pieces (a game controller's
grey grips, white body and buttons; a clear bottle's cap and label), whatever the surface is.
Pieces of one object share their fate: they appear together, when the hand that brought the
object lets go, touching one another. Two stable identities (:mod:`.stable`) are joined when

* they were first reported within ``window`` processed frames of each other, and
* at the first frame both are seen (neither carried under a hand nor followed), their boxes are
  at most ``gap_px`` apart;

joined transitively (union-find), each group reported as one box (the union of its pieces' boxes
in each frame), with the smallest identity of the group. Objects present from the clip's start
are pieces of one thing only if they touch and all were there from the start: their births are
the clip's first frame, so ``window`` alone cannot tell them apart, and the gap decides.
No colour, class or surface is assumed.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import replace

import numpy as np

from g2tr_belief.geometry import box_gap

from .objects import ObjectBlob

__all__ = ["group_pieces", "piece_groups"]


def _find(parent: dict[int, int], a: int) -> int:
    while parent[a] != a:
        parent[a] = parent[parent[a]]
        a = parent[a]
    return a


def piece_groups(objects: Sequence[Sequence[ObjectBlob]], window: int,
                 gap_px: float) -> dict[int, int]:
    """Identity -> the identity of its group (the smallest of the group), for every stable
    identity (>= 0) of ``objects`` (per processed frame); see the module docstring."""
    birth: dict[int, int] = {}
    first_clean: dict[int, dict[int, ObjectBlob]] = {}
    for i, frame in enumerate(objects):
        clean = {o.ident: o for o in frame if o.ident >= 0 and not o.occluded and not o.held}
        for o in frame:
            if o.ident >= 0:
                birth.setdefault(o.ident, i)
        first_clean[i] = clean
    parent = {k: k for k in birth}
    if window < 0:
        return parent
    ids = sorted(birth)
    decided: set[tuple[int, int]] = set()
    for i in range(len(objects)):
        clean = first_clean[i]
        present = sorted(clean)
        for x, a in enumerate(present):
            for b in present[x + 1:]:
                if (a, b) in decided:
                    continue
                decided.add((a, b))
                if abs(birth[a] - birth[b]) > window:
                    continue
                gap = box_gap(np.asarray(clean[a].box), np.asarray(clean[b].box))
                if gap <= gap_px:
                    ra, rb = _find(parent, a), _find(parent, b)
                    if ra != rb:
                        parent[max(ra, rb)] = min(ra, rb)
    return {k: _find(parent, k) for k in ids}


def _merge(pieces: Sequence[ObjectBlob], ident: int) -> ObjectBlob:
    """One blob for the pieces of a group seen in one frame."""
    if len(pieces) == 1:
        return replace(pieces[0], ident=ident)
    big = max(pieces, key=lambda o: o.area)
    x1 = min(o.box[0] for o in pieces)
    y1 = min(o.box[1] for o in pieces)
    x2 = max(o.box[2] for o in pieces)
    y2 = max(o.box[3] for o in pieces)
    area = sum(o.area for o in pieces)
    app = sum(o.appearance * o.area for o in pieces) / max(1, area)
    # an edge is as uncertain as the piece that makes it
    sd = (max(o.box_sd[0] for o in pieces if o.box[0] == x1),
          max(o.box_sd[1] for o in pieces if o.box[1] == y1),
          max(o.box_sd[2] for o in pieces if o.box[2] == x2),
          max(o.box_sd[3] for o in pieces if o.box[3] == y2))
    return replace(big, box=(x1, y1, x2, y2), area=area,
                   score=max(o.score for o in pieces), appearance=app, ident=ident,
                   occluded=all(o.occluded for o in pieces),
                   held=any(o.held for o in pieces), box_sd=sd)


def group_pieces(objects: Sequence[Sequence[ObjectBlob]], window: int,
                 gap_px: float) -> list[tuple[ObjectBlob, ...]]:
    """``objects`` (per processed frame) with the pieces of each group (:func:`piece_groups`)
    reported as one blob; objects without an identity (-1) pass unchanged. ``window`` < 0
    switches grouping off."""
    if window < 0:
        return [tuple(f) for f in objects]
    root = piece_groups(objects, window, gap_px)
    out: list[tuple[ObjectBlob, ...]] = []
    for frame in objects:
        groups: dict[int, list[ObjectBlob]] = {}
        rest: list[ObjectBlob] = []
        for o in frame:
            if o.ident >= 0:
                groups.setdefault(root[o.ident], []).append(o)
            else:
                rest.append(o)
        out.append(tuple([_merge(g, r) for r, g in sorted(groups.items())] + rest))
    return out
