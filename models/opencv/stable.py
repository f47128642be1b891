"""Stable objects: an object keeps one box, one mask and one identity while nobody touches it.

Segmenting every frame on its own makes boxes flicker, split and merge from one frame to the next
(a hand's shadow, camera noise, the arm mask cutting a neighbour). Here a frame's segmentation only
*proposes* objects, and an object, once it is there, is judged against its own picture:

1. **Proposal.** Each frame is segmented against its wood (:func:`models.opencv.objects.object_mask`,
   arm removed); the pixels that an object already tracked explains (its mask, where it still
   looks as it did) are taken out first, so an object put against another is cut along the older
   object's own outline, and one put on a cloth is found on the cloth.
2. **Promotion.** A proposal becomes a stable object when, in the next processed frame, its pixels
   are unchanged and that frame's segmentation finds (nearly) the same region, with no arm near it
   in either frame (an arm close by cuts objects into pieces: wait until it has left). It
   is reported from the frame it was first proposed in, with the box, mask, colours and class of
   the confirming frame, and keeps them.
3. **Judging.** Every frame, a stable object's pixels not under the arm (dilated) are compared with
   its picture (the Lab image of the confirming frame over its box): it is there while at most
   30% of them changed; mostly under the arm it is carried (``occluded``); changed in two
   processed frames in a row it is gone (one frame of grace absorbs a passing shadow).
4. **Box.** An object's box, colours and class are, in every frame it is reported in, those of
   its last view with no arm near it (that frame's segmentation of it, other objects taken out):
   an object reported with one box while it was there is reported with its best-seen box.
5. **Return.** A promotion that matches an object gone for at most a second (mask IoU >= 0.7 and
   its picture still fits) is that object: it gets its identity and box back, and the frames
   between are filled with it, ``occluded`` (a hand hid it without the arm mask knowing).

At the clip's end nothing later can confirm a proposal, and an arm may still be near what was
just put down: a last-frame proposal found, unchanged, in the frames just before it is an object
with an identity over that run; one seen only in the last frame is reported there (identity -1).
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, replace

import cv2
import numpy as np
from numpy.typing import NDArray

from .objects import ObjectBlob, describe, object_mask, split_regions
from .table import fit_wood, object_evidence

__all__ = ["stable_objects"]

BoolImg = NDArray[np.bool_]
Slice2 = tuple[slice, slice]


def _crop(mask: BoolImg, pad: int) -> Slice2:
    """Bounding box of ``mask`` (h, w) grown by ``pad`` px, as slices."""
    ys, xs = np.nonzero(mask)
    h, w = mask.shape
    return (slice(max(0, ys.min() - pad), min(h, ys.max() + 1 + pad)),
            slice(max(0, xs.min() - pad), min(w, xs.max() + 1 + pad)))


@dataclass(slots=True)
class _Proposal:
    mask: BoolImg  # (h, w) full frame
    sl: Slice2
    blob: ObjectBlob
    near_arm: bool = False


@dataclass(slots=True)
class _Track:
    ident: int
    blob: ObjectBlob
    mask: BoolImg  # (h, w) full frame
    sl: Slice2
    picture: NDArray[np.float32]  # Lab over sl
    strong: BoolImg  # over sl: its pixels clearly not wood when it was confirmed
    miss: int = 0
    gone_at: int = -1  # processed frame of its death, -1 while alive
    last_seen: int = 0
    clean_at: int = -1  # last processed frame it was seen with no arm near


def _changed(lab: NDArray[np.float32], picture: NDArray[np.float32], sl: Slice2) -> BoolImg:
    """Pixels over ``sl`` where ``lab`` clearly differs from ``picture`` (median-filtered)."""
    return cv2.medianBlur(object_evidence(lab[sl], picture), 5) >= 1.0


def _mask_iou(a: BoolImg, b: BoolImg) -> float:
    inter = int((a & b).sum())
    return inter / max(1, int((a | b).sum()))


def _proposals(ev: NDArray[np.float32], frame: NDArray[np.uint8], arm: BoolImg,
               table: BoolImg, explained: BoolImg, table_area: float,
               min_area: int) -> list[_Proposal]:
    """Object regions of one frame (its evidence against its wood ``ev`` (h, w)) that no
    stable object explains."""
    labels = object_mask(ev, table, arm, min_area=min_area)
    if explained.any():
        taken = cv2.dilate(explained.astype(np.uint8), np.ones((5, 5), np.uint8)).astype(bool)
        free = cv2.morphologyEx(((labels > 0) & ~taken).astype(np.uint8), cv2.MORPH_OPEN,
                                np.ones((5, 5), np.uint8))
        n, lab_cc, st, _ = cv2.connectedComponentsWithStats(free, connectivity=8)
        labels = np.zeros(labels.shape, np.int32)
        j = 0
        for k in range(1, n):
            x, y, w, h, area = st[k]
            if area < min_area or min(w, h) < 6:
                continue
            sub = lab_cc[y:y + h, x:x + w] == k
            if (ev[y:y + h, x:x + w][sub] >= 1.0).sum() < 0.15 * area:
                continue
            j += 1
            labels[y:y + h, x:x + w][sub] = j
    labels = split_regions(labels, [], min_area=min_area)
    blobs = describe(labels, ev, frame, table_area)
    top = _table_top(table)
    out: list[_Proposal] = []
    for k, b in enumerate(blobs, start=1):
        if _edge_strip(b.box, top):
            continue
        m = labels == k
        out.append(_Proposal(mask=m, sl=_crop(m, 6), blob=b))
    return out


def _table_top(table: BoolImg) -> NDArray[np.int64]:
    """Per column (w,), the first row of the table region (h where the column has none)."""
    has = table.any(axis=0)
    return np.where(has, np.argmax(table, axis=0), table.shape[0]).astype(np.int64)


def _edge_strip(box: tuple[float, float, float, float], top: NDArray[np.int64],
                max_h: float = 14.0, touch_px: float = 4.0) -> bool:
    """A flat region (``max_h`` px tall at most, processed px) lying along the table's far edge
    (its top within ``touch_px`` of the table's first row over its columns): the shadow or legs
    of the person standing behind the table, or the edge's own trim, not an object."""
    x1, y1, x2, y2 = (int(round(v)) for v in box)
    if y2 - y1 > max_h or x2 <= x1:
        return False
    return bool(y1 <= int(top[x1:x2].min()) + touch_px)


def _refit(lab: NDArray[np.float32], frame: NDArray[np.uint8], arm: BoolImg, table: BoolImg,
           chroma: NDArray[np.float64], mask: BoolImg, others: BoolImg, table_area: float,
           min_area: int) -> ObjectBlob | None:
    """The object of ``mask`` as this frame's segmentation shows it (other objects' masks taken
    out), or None when that region does not overlap ``mask`` by IoU >= 0.5."""
    ev = object_evidence(lab, fit_wood(lab, chroma=chroma))
    labels = object_mask(ev, table, arm, min_area=min_area)
    taken = cv2.dilate(others.astype(np.uint8), np.ones((5, 5), np.uint8)).astype(bool)
    region = (labels > 0) & ~taken
    n, cc = cv2.connectedComponents(region.astype(np.uint8), connectivity=8)
    if n <= 1:
        return None
    hit = np.bincount(cc[mask], minlength=n)
    hit[0] = 0
    k = int(np.argmax(hit))
    if hit[k] == 0:
        return None
    parts = split_regions((cc == k).astype(np.int32), [], min_area=min_area)
    hit = np.bincount(parts[mask], minlength=int(parts.max()) + 1)
    hit[0] = 0
    j = int(np.argmax(hit))
    if hit[j] == 0:
        return None
    piece = parts == j
    if _mask_iou(piece, mask) < 0.5:
        return None
    blobs = describe(piece.astype(np.int32), ev, frame, table_area)
    return blobs[0] if blobs else None


def _confirm_at_end(out: list[list[ObjectBlob]], hist: Sequence[Sequence[_Proposal]],
                    pending: Sequence[_Proposal], labs: Sequence[NDArray[np.float32]],
                    next_id: int, end_iou: float) -> int:
    """Report the last frame's unconfirmed proposals; those seen unchanged in the frames before.

    Nothing after the last frame can confirm a proposal, and an arm still near an object put
    down just before the end never lets it be promoted. A last-frame proposal that the frames
    before it proposed too (mask IoU >= ``end_iou`` with the next frame's, its pixels unchanged
    between them), back to where that run breaks, is one object: it gets an identity and is
    reported in all those frames with the last frame's box. One seen only in the last frame is
    reported there alone, identity -1. Appends to ``out`` in place; returns the next free id.
    """
    t = len(out)
    for q in pending:
        run = [t - 1]
        head = q
        for g in range(t - 2, -1, -1):
            best, bq = 0.0, None
            for c in hist[g]:
                v = _mask_iou(head.mask, c.mask)
                if v > best:
                    best, bq = v, c
            if bq is None or best < end_iou:
                break
            moved = _changed(labs[g + 1], labs[g][head.sl], head.sl) & head.mask[head.sl]
            if moved.sum() > 0.15 * head.mask.sum():
                break
            run.append(g)
            head = bq
        if len(run) < 2:
            out[t - 1].append(q.blob)
            continue
        blob = replace(q.blob, ident=next_id)
        next_id += 1
        for g in run:
            out[g].append(blob)
    return next_id


def stable_objects(frames: NDArray[np.uint8], labs: Sequence[NDArray[np.float32]],
                   arms: Sequence[BoolImg], table: BoolImg,
                   chroma: NDArray[np.float64], *, min_area: int = 60,
                   cover_px: int = 15, clear_px: int = 10, inner_max: float = 0.7,
                   changed_max: float = 0.3, covered_min: float = 0.7,
                   return_s: float = 1.0, fps: float = 30.0, step: int = 1,
                   end_iou: float = 0.7, wood_low: float = 0.55,
                   wood_share: float = 0.5) -> list[tuple[ObjectBlob, ...]]:
    """Objects of every processed frame; see the module docstring.

    Parameters
    ----------
    frames : ndarray, shape (T, h, w, 3), uint8
        Gain-normalised processed frames (BGR).
    labs : sequence of ndarray, shape (h, w, 3), float32
        The same in Lab.
    arms : sequence of ndarray, shape (h, w), bool
        Per frame, the arm mask (:func:`models.opencv.hands.detect_hands`).
    table : ndarray, shape (h, w), bool
    chroma : ndarray, shape (2,)
        The wood's (a, b) chroma.
    min_area : int
        Smallest object (px).
    cover_px : int
        The arm mask is dilated by this (px, square) before judging what of an object is seen.
    clear_px : int
        A proposal is promoted only when no arm pixel lies within this distance (px, square) of
        it, in the frame that proposed it and in the one that confirms it.
    inner_max : float
        A proposal with at least this share of its pixels inside a stable object's mask is a
        change of that object, not an object.
    changed_max : float
        A stable object is still there while at most this share of its seen pixels changed.
    covered_min : float
        An object with at least this share of its mask under the dilated arm is carried
        (``occluded``) without judging it.
    return_s, fps, step : float, float, int
        A promotion may take back the identity of an object gone for at most ``return_s`` s;
        ``fps`` of the clip and ``step`` clip frames between processed frames convert it.
    wood_low, wood_share : float
        A stable object is also changed when fewer than ``wood_share`` of its seen pixels that
        were clearly not wood when it was confirmed (evidence >= 1) still have evidence
        ``>= wood_low`` against this frame's wood: what is there now is wood.
    end_iou : float
        At the clip's end, a proposal of the last frame found again, unchanged, in the frames
        just before it (mask IoU >= ``end_iou`` frame to frame) is an object, an arm near it or
        not (:func:`_confirm_at_end`).

    Returns
    -------
    list of tuple of ObjectBlob
        Per processed frame; stable objects carry their ``ident`` (>= 0).
    """
    t = len(frames)
    table_area = float(table.sum())
    k_cover = np.ones((2 * cover_px + 1, 2 * cover_px + 1), np.uint8)
    k_clear = np.ones((2 * clear_px + 1, 2 * clear_px + 1), np.uint8)
    max_gap = max(1, int(round(return_s * fps / max(1, step))))
    out: list[list[ObjectBlob]] = [[] for _ in range(t)]
    tracks: list[_Track] = []
    pending: list[_Proposal] = []
    hist: list[list[_Proposal]] = []  # per processed frame, its proposals not promoted
    prev_lab: NDArray[np.float32] | None = None
    next_id = 0
    for i in range(t):
        lab, frame, arm = labs[i], frames[i], arms[i]
        armd = cv2.dilate(arm.astype(np.uint8), k_cover).astype(bool)
        near = cv2.dilate(arm.astype(np.uint8), k_clear).astype(bool)
        explained = np.zeros(table.shape, bool)
        ev = object_evidence(lab, fit_wood(lab, chroma=chroma))
        ev_m = cv2.medianBlur(ev, 5)
        # 3. judge the stable objects against their pictures
        for tr in tracks:
            if tr.gone_at >= 0:
                continue
            m = tr.mask[tr.sl]
            n = int(m.sum())
            vis = m & ~armd[tr.sl]
            nv = int(vis.sum())
            if nv < (1.0 - covered_min) * n:
                out[i].append(replace(tr.blob, occluded=True))
                explained[tr.sl] |= m
                tr.miss = 0
                continue
            same = ~_changed(lab, tr.picture, tr.sl)
            ok = (same & vis).sum() >= (1.0 - changed_max) * nv
            # an object nearly the wood's colour (a kraft cup) taken away leaves wood that its
            # picture barely tells apart: gone too when most of what was clearly not wood is wood
            sv = tr.strong & vis
            n_sv = int(sv.sum())
            if ok and n_sv >= 20 and (ev_m[tr.sl][sv] >= wood_low).sum() < wood_share * n_sv:
                ok = False
                same &= ~sv
            explained[tr.sl] |= m & (same | armd[tr.sl])
            if ok:
                tr.miss = 0
                tr.last_seen = i
                if not (m & near[tr.sl]).any():
                    tr.clean_at = i
                out[i].append(replace(tr.blob, occluded=nv < 0.75 * n))
            else:
                tr.miss += 1
                if tr.miss >= 2:
                    tr.gone_at = i
                else:
                    out[i].append(tr.blob)
        # 1. proposals of what is left; a change inside an object (water poured into a cup, a
        # shadow, a turned label) is that object's business, not a new object
        props = _proposals(ev, frame, arm, table, explained, table_area, min_area)
        if props:
            inside = np.zeros(table.shape, bool)
            for tr in tracks:
                if tr.gone_at < 0:
                    inside |= tr.mask
            props = [q for q in props if (q.mask & inside).sum() < inner_max * q.mask.sum()]
        # 2. promote yesterday's proposals that this frame confirms
        used: set[int] = set()
        if prev_lab is not None:
            for p in pending:
                # An arm close by may have cut it: wait until the hand has left.
                if p.near_arm or (p.mask & near).any():
                    continue
                moved = _changed(lab, prev_lab[p.sl], p.sl) & p.mask[p.sl]
                if moved.sum() > 0.15 * p.mask.sum():
                    continue
                best, bj = 0.0, -1
                for j, q in enumerate(props):
                    if j in used:
                        continue
                    v = _mask_iou(p.mask, q.mask)
                    if v > best:
                        best, bj = v, j
                if best < 0.6:
                    continue
                used.add(bj)
                q = props[bj]
                tr = _Track(ident=-1, blob=q.blob, mask=q.mask, sl=q.sl,
                            picture=lab[q.sl].copy(), last_seen=i,
                            strong=q.mask[q.sl] & (cv2.medianBlur(ev[q.sl], 5) >= 1.0))
                # 5. an object back from under an undetected hand takes its identity back
                back = None
                for old in tracks:
                    if old.gone_at < 0 or i - old.gone_at > max_gap:
                        continue
                    if _mask_iou(old.mask, q.mask) < 0.7:
                        continue
                    same = ~_changed(lab, old.picture, old.sl) & old.mask[old.sl]
                    if same.sum() >= (1.0 - changed_max) * old.mask.sum():
                        back = old
                        break
                if back is not None:
                    back.gone_at, back.miss, back.last_seen = -1, 0, i
                    seen = {o.ident for o in out[i]}
                    if back.ident not in seen:
                        out[i].append(back.blob)
                    for g in range(i - 1, -1, -1):
                        if any(o.ident == back.ident for o in out[g]):
                            break
                        out[g].append(replace(back.blob, occluded=True))
                    continue
                tr.ident = next_id
                next_id += 1
                tr.blob = replace(q.blob, ident=tr.ident)
                tracks.append(tr)
                out[i].append(tr.blob)
                out[i - 1].append(tr.blob)
        pending = [q for j, q in enumerate(props) if j not in used]
        hist.append(pending)
        for q in pending:
            q.near_arm = bool((q.mask & near).any())
        prev_lab = lab
    if t:
        next_id = _confirm_at_end(out, hist, pending, labs, next_id, end_iou)
    # 4. each object's box from its last clean view, for all the frames it is reported in
    for tr in tracks:
        if tr.clean_at < 0:
            continue
        g = tr.clean_at
        others = np.zeros(table.shape, bool)
        for o in tracks:
            if o is not tr and o.ident >= 0 and any(b.ident == o.ident for b in out[g]):
                others |= o.mask
        blob = _refit(labs[g], frames[g], arms[g], table, chroma, tr.mask, others, table_area,
                      min_area)
        if blob is None:
            continue
        for k in range(t):
            out[k] = [replace(blob, ident=tr.ident, occluded=b.occluded) if b.ident == tr.ident
                      else b for b in out[k]]
    return [tuple(o) for o in out]
