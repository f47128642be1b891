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

6. **Brought by a hand** (``touch_s`` > 0). A new object must have been under or next to the
   arm shortly before it is confirmed (after the clip's first ``touch_s`` seconds).
7. **There all along** (``backdate``). A new object whose pixels, wherever no arm covered them,
   look as they do now in every processed frame back to the clip's first was there from the
   start and only found late (cut by an arm resting next to it, below the evidence's high
   level until the light or a neighbour changed): it is reported from the first frame
   (``occluded`` where the arm covered it), so it is no arrival. A thing put down was not
   there before the hand came: in the frames before, its region shows the surface or
   whatever stood there.

At the clip's end nothing later can confirm a proposal, and an arm may still be near what was
just put down: a last-frame proposal found, unchanged, in the frames just before it is an object
with an identity over that run; one seen only in the last frame is reported there (identity -1).
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, replace
from typing import Any

import cv2
import numpy as np
from numpy.typing import NDArray

from g2tr_belief.geometry import box_iou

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
    tmpl: NDArray[np.float32] | None = None  # grey picture over its box, for following it
    held: tuple[float, float, float, float] | None = None  # where it was last followed to
    held_at: int = -1
    follow_n: int = 0
    anchor_at: int = 0  # processed frame from which its current mask and box hold


def _template(gray: NDArray[np.float32], box: tuple[float, float, float, float],
              min_std: float = 8.0) -> NDArray[np.float32] | None:
    """The grey picture of ``box`` for template matching, or None when it is too flat to
    follow (a kraft cup on wood: grey level std below ``min_std``)."""
    x1, y1, x2, y2 = (int(round(v)) for v in box)
    t = gray[y1:y2, x1:x2]
    if t.shape[0] < 8 or t.shape[1] < 8 or float(t.std()) < min_std:
        return None
    return t.copy()


def _follow(tr: _Track, gray: NDArray[np.float32], radius: float,
            match_min: float) -> tuple[tuple[float, float, float, float], float] | None:
    """Where the track's template best matches (normalised cross-correlation) within
    ``radius`` px (at least the object's own size) of where it was last seen or followed to;
    None below ``match_min``."""
    if tr.tmpl is None:
        return None
    th, tw = tr.tmpl.shape
    bx = tr.held if tr.held is not None else tr.blob.box
    r = max(radius, float(max(th, tw)))
    h, w = gray.shape
    x0, y0 = max(0, int(bx[0] - r)), max(0, int(bx[1] - r))
    x1, y1 = min(w, int(bx[0] + tw + r)), min(h, int(bx[1] + th + r))
    if x1 - x0 < tw or y1 - y0 < th:
        return None
    res = cv2.matchTemplate(gray[y0:y1, x0:x1], tr.tmpl, cv2.TM_CCOEFF_NORMED)
    _, mx, _, loc = cv2.minMaxLoc(res)
    if not np.isfinite(mx) or mx < match_min:
        return None
    return (float(x0 + loc[0]), float(y0 + loc[1]), float(x0 + loc[0] + tw),
            float(y0 + loc[1] + th)), float(mx)


_DIS: list[Any] = []


def _dis() -> Any:
    """One DIS optical flow instance (OpenCV's ultrafast preset), made on first use."""
    if not _DIS:
        _DIS.append(cv2.DISOpticalFlow_create(cv2.DISOPTICAL_FLOW_PRESET_ULTRAFAST))
    return _DIS[0]


def _flow_follow(box: tuple[float, float, float, float], prev: NDArray[np.uint8],
                 cur: NDArray[np.uint8], radius: float, min_share: float
                 ) -> tuple[tuple[float, float, float, float], float] | None:
    """Where the content of ``box`` in the grey frame ``prev`` went in ``cur``: the median of
    the DIS optical flow over a grid of points in the box, keeping the points whose forward
    and backward flows agree within 2 px (MedianFlow's check); the box is shifted by it and
    scaled by the median ratio of the kept points' distances to their centre. Returns the box
    and its confidence, the share of points kept times the normalised cross-correlation of the
    box's picture before and after (a flow of zero over a scene that changed altogether is
    consistent too), or None below ``min_share`` (the flow lost it).

    The flow is computed on the box grown by ``radius`` px (or its own size), so a lifted,
    tilted or turned object (a bottle poured from) is followed where a template would not match.
    """
    h, w = prev.shape
    x1, y1, x2, y2 = box
    bw, bh = x2 - x1, y2 - y1
    if bw < 4 or bh < 4:
        return None
    r = max(radius, bw, bh)
    cx0, cy0 = max(0, int(x1 - r)), max(0, int(y1 - r))
    cx1, cy1 = min(w, int(x2 + r) + 1), min(h, int(y2 + r) + 1)
    if cx1 - cx0 < 16 or cy1 - cy0 < 16:
        return None
    a = np.ascontiguousarray(prev[cy0:cy1, cx0:cx1])
    b = np.ascontiguousarray(cur[cy0:cy1, cx0:cx1])
    fwd = _dis().calc(a, b, None)
    bwd = _dis().calc(b, a, None)
    gx, gy = np.meshgrid(np.linspace(x1 + 0.1 * bw, x2 - 0.1 * bw, 10) - cx0,
                         np.linspace(y1 + 0.1 * bh, y2 - 0.1 * bh, 10) - cy0)
    px, py = gx.ravel(), gy.ravel()
    ix = np.clip(np.round(px).astype(int), 0, a.shape[1] - 1)
    iy = np.clip(np.round(py).astype(int), 0, a.shape[0] - 1)
    qx, qy = px + fwd[iy, ix, 0], py + fwd[iy, ix, 1]
    jx = np.clip(np.round(qx).astype(int), 0, a.shape[1] - 1)
    jy = np.clip(np.round(qy).astype(int), 0, a.shape[0] - 1)
    err = np.hypot(qx + bwd[jy, jx, 0] - px, qy + bwd[jy, jx, 1] - py)
    ok = err < 2.0
    if ok.sum() < 5:
        return None
    dx, dy = float(np.median(qx[ok] - px[ok])), float(np.median(qy[ok] - py[ok]))
    d0 = np.hypot(px[ok] - px[ok].mean(), py[ok] - py[ok].mean())
    d1 = np.hypot(qx[ok] - qx[ok].mean(), qy[ok] - qy[ok].mean())
    sel = d0 > 1.0
    sc = float(np.clip(np.median(d1[sel] / d0[sel]), 0.8, 1.25)) if sel.sum() >= 5 else 1.0
    cx, cy = (x1 + x2) / 2 + dx, (y1 + y2) / 2 + dy
    nb = (max(0.0, cx - sc * bw / 2), max(0.0, cy - sc * bh / 2),
          min(float(w), cx + sc * bw / 2), min(float(h), cy + sc * bh / 2))
    if nb[2] - nb[0] < 4 or nb[3] - nb[1] < 4:
        return None
    # the picture must have come along: a flow of zero over a scene that changed altogether
    # is consistent forward and backward too
    old_p = prev[int(y1):int(y2), int(x1):int(x2)].astype(np.float32)
    new_p = cv2.resize(cur[int(nb[1]):int(nb[3]), int(nb[0]):int(nb[2])].astype(np.float32),
                       (old_p.shape[1], old_p.shape[0]), interpolation=cv2.INTER_AREA)
    a0, b0 = old_p - old_p.mean(), new_p - new_p.mean()
    ncc = float((a0 * b0).sum() / max(1e-6, np.sqrt((a0 * a0).sum() * (b0 * b0).sum())))
    conf = float(ok.mean()) * max(0.0, ncc)
    if conf < min_share:
        return None
    return nb, conf


def _displaced(a: tuple[float, ...], b: tuple[float, ...], share: float = 0.3) -> bool:
    """Centres of boxes ``a`` and ``b`` further apart than ``share`` of ``b``'s larger side."""
    ca = ((a[0] + a[2]) / 2, (a[1] + a[3]) / 2)
    cb = ((b[0] + b[2]) / 2, (b[1] + b[3]) / 2)
    return float(np.hypot(ca[0] - cb[0], ca[1] - cb[1])) > share * max(b[2] - b[0], b[3] - b[1])


def _box_share(box: tuple[float, ...], mask: BoolImg) -> float:
    x1, y1, x2, y2 = (int(round(v)) for v in box)
    sub = mask[max(0, y1):y2, max(0, x1):x2]
    return float(sub.mean()) if sub.size else 0.0


def _changed(lab: NDArray[np.float32], picture: NDArray[np.float32], sl: Slice2,
             l_floor: float = 0.0) -> BoolImg:
    """Pixels over ``sl`` where ``lab`` clearly differs from ``picture`` (median-filtered;
    ``l_floor`` of :func:`models.opencv.table.object_evidence`)."""
    return cv2.medianBlur(object_evidence(lab[sl], picture, l_floor), 5) >= 1.0


def _mask_iou(a: BoolImg, b: BoolImg) -> float:
    inter = int((a & b).sum())
    return inter / max(1, int((a | b).sum()))


def _proposals(ev: NDArray[np.float32], frame: NDArray[np.uint8], arm: BoolImg,
               table: BoolImg, explained: BoolImg, table_area: float,
               min_area: int, seg: dict[str, float] | None = None,
               changes: Sequence[BoolImg] = ()) -> list[_Proposal]:
    """Object regions of one frame (its evidence against its wood ``ev`` (h, w)) that no
    stable object explains, cut along ``changes`` (:func:`split_regions`); ``seg`` holds
    :func:`object_mask`'s ``low``/``high``/``arm_margin``."""
    labels = object_mask(ev, table, arm, min_area=min_area, **_seg_kw(seg))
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
            if (ev[y:y + h, x:x + w][sub] >= _seg_kw(seg)["high"]).sum() < 0.15 * area:
                continue
            j += 1
            labels[y:y + h, x:x + w][sub] = j
    labels = split_regions(labels, changes, min_area=min_area)
    blobs = describe(labels, ev, frame, table_area)
    top = _table_top(table)
    out: list[_Proposal] = []
    for k, b in enumerate(blobs, start=1):
        if _edge_strip(b.box, top):
            continue
        m = labels == k
        out.append(_Proposal(mask=m, sl=_crop(m, 6), blob=b))
    return out


def _seg_kw(seg: dict[str, float] | None) -> dict[str, Any]:
    """object_mask's keyword arguments from a ``seg`` dict (defaults where absent)."""
    seg = seg or {}
    return {"low": float(seg.get("low", 0.55)), "high": float(seg.get("high", 1.0)),
            "arm_margin": int(seg.get("arm_margin", 5))}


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


def _refit(ev: NDArray[np.float32], frame: NDArray[np.uint8], arm: BoolImg, table: BoolImg,
           mask: BoolImg, others: BoolImg, table_area: float,
           min_area: int, seg: dict[str, float] | None = None) -> ObjectBlob | None:
    """The object of ``mask`` as this frame's segmentation (its evidence ``ev`` against its
    wood) shows it, other objects' masks taken out, or None when that region does not overlap
    ``mask`` by IoU >= 0.5."""
    labels = object_mask(ev, table, arm, min_area=min_area, **_seg_kw(seg))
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
                    next_id: int, end_iou: float, l_floor: float = 0.0) -> int:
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
            moved = (_changed(labs[g + 1], labs[g][head.sl], head.sl, l_floor)
                     & head.mask[head.sl])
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


def _held(tr: _Track, f: tuple[tuple[float, float, float, float], float],
          i: int) -> ObjectBlob:
    """The blob of a track followed to ``f`` (box, match score) in processed frame ``i``."""
    tr.held, tr.held_at = f[0], i
    tr.follow_n += 1
    # a followed box is as sure as the match: each edge uncertain by up to half its size
    w, h = f[0][2] - f[0][0], f[0][3] - f[0][1]
    u = 0.5 * (1.0 - f[1])
    sd = tr.blob.box_sd
    return replace(tr.blob, box=f[0], occluded=False, held=True,
                   score=float(tr.blob.score * f[1]),
                   box_sd=(max(sd[0], u * w), max(sd[1], u * h), max(sd[2], u * w),
                           max(sd[3], u * h)))


def _same_object(tracks: Sequence[_Track], q: _Proposal, i: int, max_gap: int,
                 max_follow: int, same_app_min: float) -> _Track | None:
    """The track a new promotion ``q`` continues: one followed (held) to where ``q`` is, in
    this or the last ``max_gap`` processed frames; else one that looks the same (appearance
    Bhattacharyya coefficient >= ``same_app_min``) and is gone either from (nearly) where ``q``
    is, at most ``max_gap`` frames ago (a turned object), or while it was being followed, at
    most ``max_follow`` frames ago (carried out of view and put down here)."""
    for old in tracks:
        if old.held is not None and i - old.held_at <= max_gap \
                and box_iou(old.held, q.blob.box) >= 0.3:
            return old
    for old in tracks:
        if old.gone_at < 0:
            continue
        near = i - old.gone_at <= max_gap and box_iou(old.blob.box, q.blob.box) >= 0.3
        carried = old.held is not None and i - old.gone_at <= max_follow
        if (near or carried) and \
                float(np.sqrt(old.blob.appearance * q.blob.appearance).sum()) >= same_app_min:
            return old
    return None


def _there_all_along(tr: _Track, first: int, labs: Sequence[NDArray[np.float32]],
                     arms: Sequence[BoolImg], evs: Sequence[NDArray[np.float32]],
                     cover_px: int, covered_min: float, changed_max: float, wood_low: float,
                     wood_share: float, l_floor: float) -> list[bool] | None:
    """Whether the new track ``tr`` (proposed in processed frame ``first``) was there, as it
    looks now, in every frame before: per frame ``0 .. first - 1``, whether the arm covered it
    (``occluded``), or None when its seen pixels were not it (more than ``changed_max`` of them
    changed against its picture, or what was clearly not surface when it was confirmed is
    surface: fewer than ``wood_share`` of those pixels with evidence ``>= wood_low`` against
    that frame's surface) in two seen frames in a row or in the first frame (one frame of
    grace, as an object is judged: a passing shadow), or when it was covered in all of them."""
    m = tr.mask[tr.sl]
    n = int(m.sum())
    ys, xs = tr.sl
    h, w = tr.mask.shape
    # the crop grown by the dilation's reach, so the arm's dilation near its edge is exact
    pad = (slice(max(0, ys.start - cover_px), min(h, ys.stop + cover_px)),
           slice(max(0, xs.start - cover_px), min(w, xs.stop + cover_px)))
    inner = (slice(ys.start - pad[0].start, ys.stop - pad[0].start),
             slice(xs.start - pad[1].start, xs.stop - pad[1].start))
    k = np.ones((2 * cover_px + 1, 2 * cover_px + 1), np.uint8)
    occ = [False] * first
    seen = miss = 0
    for g in range(first - 1, -1, -1):
        armd = cv2.dilate(arms[g][pad].astype(np.uint8), k).astype(bool)[inner]
        vis = m & ~armd
        nv = int(vis.sum())
        if nv < (1.0 - covered_min) * n:
            occ[g] = True
            continue
        same = ~_changed(labs[g], tr.picture, tr.sl, l_floor)
        ok = (same & vis).sum() >= (1.0 - changed_max) * nv
        sv = tr.strong & vis
        n_sv = int(sv.sum())
        if ok and n_sv >= 20 and (cv2.medianBlur(evs[g][tr.sl], 5)[sv] >= wood_low).sum() \
                < wood_share * n_sv:
            ok = False
        # one frame of grace, as in judging: not it in two seen frames in a row is not there
        miss = 0 if ok else miss + 1
        if miss >= 2 or (not ok and g == 0):
            return None
        seen += ok
    return occ if seen else None


def _reanchor(old: _Track, new: _Track, out: list[list[ObjectBlob]], i: int) -> None:
    """``old`` takes ``new``'s mask, picture and box from processed frame ``i - 1`` on, keeping
    its identity; its reports in frames ``i - 1`` and ``i`` become the new blob."""
    old.mask, old.sl, old.picture, old.strong = new.mask, new.sl, new.picture, new.strong
    old.tmpl, old.held, old.follow_n = new.tmpl, None, 0
    old.gone_at, old.miss, old.last_seen, old.clean_at = -1, 0, i, -1
    old.anchor_at = i - 1
    old.blob = replace(new.blob, ident=old.ident)
    for g in (i - 1, i):
        out[g] = [b for b in out[g] if b.ident != old.ident] + [old.blob]


def stable_objects(frames: NDArray[np.uint8], labs: Sequence[NDArray[np.float32]],
                   arms: Sequence[BoolImg], table: BoolImg,
                   chroma: NDArray[np.float64], *, min_area: int = 60,
                   cover_px: int = 15, clear_px: int = 10, inner_max: float = 0.7,
                   changed_max: float = 0.3, covered_min: float = 0.7,
                   return_s: float = 1.0, fps: float = 30.0, step: int = 1,
                   end_iou: float = 0.7, wood_low: float = 0.55,
                   wood_share: float = 0.5, promote_iou: float = 0.6, moved_max: float = 0.15,
                   seg: dict[str, float] | None = None,
                   evs: Sequence[NDArray[np.float32]] | None = None,
                   follow_held: bool = False, match_min: float = 0.45,
                   follow_flow: bool = False, flow_min: float = 0.3,
                   follow_px: float = 40.0, follow_s: float = 10.0,
                   same_app_min: float = 0.8,
                   changes: Sequence[tuple[int, BoolImg]] = (),
                   l_floor: float = 0.0, touch_s: float = 0.0, backdate: bool = False
                   ) -> list[tuple[ObjectBlob, ...]]:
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
    promote_iou, moved_max : float
        A proposal is confirmed by the next frame's proposal of mask IoU >= ``promote_iou`` when
        at most ``moved_max`` of its pixels changed between the two frames.
    seg : dict, optional
        ``low``, ``high``, ``arm_margin`` of :func:`models.opencv.objects.object_mask`.
    follow_held, match_min, follow_px, follow_s : bool, float, float, float
        When ``follow_held``, an object that leaves its place under or with the arm is followed
        by template matching (its grey picture, normalised cross-correlation at least
        ``match_min``, searched within ``follow_px`` px, or its own size, of where it was last
        seen) for at most ``follow_s`` s, reported there with ``held`` set; with ``follow_flow``
        by DIS optical flow instead (:func:`_flow_follow`, from the previous processed frame,
        at least ``flow_min`` of its points consistent forward and backward), which follows a
        tilted or turned object and a flat one (a kraft cup) that a template cannot; put down and
        promoted again where it was followed to, it keeps its identity (a moved, poured-from or
        rotated object is one track, not one that vanishes and one that appears).
    same_app_min : float
        With ``follow_held``, a promotion overlapping (box IoU >= 0.3) an object gone for at
        most ``return_s`` s whose appearance it shares (Bhattacharyya coefficient at least this)
        is that object, turned or disturbed in place.
    changes : sequence of (int, ndarray (h, w) bool)
        What each interaction changed: the processed frame it ended at and where the arm-free
        scene after it differs from the one before. A frame's proposals are cut along the
        changes of the interactions already over (most recent first;
        :func:`models.opencv.objects.split_regions`): an object put against another differs
        from the scene before it came, its neighbour does not, whatever their colours.
    touch_s : float
        When > 0, a proposal becomes a new object (a new identity) only if its region met the
        arm mask (dilated by ``clear_px``) in one of the processed frames of the last
        ``touch_s`` seconds, from ``touch_s`` into the clip on (what is there from the start
        needs no hand): a placed thing was brought by a hand; a shadow, a glint or a lighting
        change on a still object appears where no arm was.
    backdate : bool
        When set, a new object found unchanged (its seen pixels within ``changed_max`` of its
        picture, its clearly-not-surface pixels not surface by ``wood_low``/``wood_share``, as
        in judging) in every processed frame from the first to the one before its proposal,
        seen in at least one of them, is reported from the first frame on
        (:func:`_there_all_along`).
    l_floor : float
        Of :func:`models.opencv.table.object_evidence`, for every comparison of an object with
        its picture or the previous frame (compression noise on a dark object is no change).
    evs : sequence of ndarray, shape (h, w), float32, optional
        Per frame, the object evidence against that frame's own wood
        (``object_evidence(lab, fit_wood(lab, chroma=chroma))``), when already computed (a
        parameter search caches it); computed here otherwise.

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
    ev_all: list[NDArray[np.float32]] = []
    max_follow = max(1, int(round(follow_s * fps / max(1, step))))
    prev_u8: NDArray[np.uint8] | None = None
    touch_k = (max(1, int(round(touch_s * fps / max(1, step)))) if touch_s > 0 else 0)
    arm_hist: list[BoolImg] = []
    recent = np.zeros(table.shape, bool)

    def follow(tr: _Track, gray: NDArray[np.float32], gray_u8: NDArray[np.uint8]
               ) -> tuple[tuple[float, float, float, float], float] | None:
        f = None
        if follow_flow and prev_u8 is not None:
            # small steps and any deformation (a bottle tilted to pour) by the flow; a jump the
            # flow cannot follow by the template's search
            f = _flow_follow(tr.held if tr.held is not None else tr.blob.box, prev_u8,
                             gray_u8, follow_px, flow_min)
        return f if f is not None else _follow(tr, gray, follow_px, match_min)

    for i in range(t):
        lab, frame, arm = labs[i], frames[i], arms[i]
        gray_u8 = cv2.cvtColor(frame, cv2.COLOR_BGR2GRAY)
        gray = gray_u8.astype(np.float32)
        armd = cv2.dilate(arm.astype(np.uint8), k_cover).astype(bool)
        near = cv2.dilate(arm.astype(np.uint8), k_clear).astype(bool)
        if touch_k:
            arm_hist.append(near)
            del arm_hist[:-(touch_k + 1)]
            recent = np.logical_or.reduce(arm_hist)
        explained = np.zeros(table.shape, bool)
        ev = (object_evidence(lab, fit_wood(lab, chroma=chroma), l_floor) if evs is None
              else evs[i])
        ev_all.append(ev)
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
                explained[tr.sl] |= m
                tr.miss = 0
                if follow_held:
                    f = follow(tr, gray, gray_u8)
                    # lifted with the hand: found away from its place, inside the arm's mask
                    if f is not None and _displaced(f[0], tr.blob.box) \
                            and _box_share(f[0], armd) >= 0.3 and _box_share(f[0], table) >= 0.5:
                        out[i].append(_held(tr, f, i))
                        continue
                out[i].append(replace(tr.blob, occluded=True))
                continue
            same = ~_changed(lab, tr.picture, tr.sl, l_floor)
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
                tr.held, tr.follow_n = None, 0
                tr.last_seen = i
                if not (m & near[tr.sl]).any():
                    tr.clean_at = i
                out[i].append(replace(tr.blob, occluded=nv < 0.75 * n))
            else:
                if follow_held and tr.follow_n < max_follow:
                    f = follow(tr, gray, gray_u8)
                    if f is not None and _displaced(f[0], tr.blob.box) \
                            and _box_share(f[0], table) >= 0.5:
                        tr.miss = 0
                        out[i].append(_held(tr, f, i))
                        continue
                tr.miss += 1
                if tr.miss >= 2:
                    tr.gone_at = i
                else:
                    out[i].append(tr.blob)
        # 1. proposals of what is left; a change inside an object (water poured into a cup, a
        # shadow, a turned label) is that object's business, not a new object
        done = [m for end, m in sorted(changes, key=lambda c: -c[0]) if end < i]
        props = _proposals(ev, frame, arm, table, explained, table_area, min_area, seg, done)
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
                moved = _changed(lab, prev_lab[p.sl], p.sl, l_floor) & p.mask[p.sl]
                if moved.sum() > moved_max * p.mask.sum():
                    continue
                best, bj = 0.0, -1
                for j, q in enumerate(props):
                    if j in used:
                        continue
                    v = _mask_iou(p.mask, q.mask)
                    if v > best:
                        best, bj = v, j
                if best < promote_iou:
                    continue
                used.add(bj)
                q = props[bj]
                tr = _Track(ident=-1, blob=q.blob, mask=q.mask, sl=q.sl,
                            picture=lab[q.sl].copy(), last_seen=i,
                            strong=q.mask[q.sl] & (cv2.medianBlur(ev[q.sl], 5) >= 1.0),
                            tmpl=_template(gray, q.blob.box) if follow_held else None,
                            anchor_at=i - 1)
                if follow_held:
                    old = _same_object(tracks, q, i, max_gap, max_follow, same_app_min)
                    if old is not None:
                        _reanchor(old, tr, out, i)
                        continue
                # 5. an object back from under an undetected hand takes its identity back
                back = None
                for old in tracks:
                    if old.gone_at < 0 or i - old.gone_at > max_gap:
                        continue
                    if _mask_iou(old.mask, q.mask) < 0.7:
                        continue
                    same = ~_changed(lab, old.picture, old.sl, l_floor) & old.mask[old.sl]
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
                # 6. a new object was brought by a hand: its region was under or next to the
                # arm within touch_s before (a shadow, a glint or a lighting change never was)
                if touch_k and i - 1 >= touch_k and not (recent & q.mask).any():
                    continue
                tr.ident = next_id
                next_id += 1
                tr.blob = replace(q.blob, ident=tr.ident)
                tracks.append(tr)
                out[i].append(tr.blob)
                out[i - 1].append(tr.blob)
                # 7. found late, there all along: reported from the first frame
                hidden = (_there_all_along(tr, i - 1, labs, arms, ev_all, cover_px,
                                           covered_min, changed_max, wood_low, wood_share,
                                           l_floor) if backdate and i >= 2 else None)
                if hidden is not None:
                    for g, occ in enumerate(hidden):
                        out[g].append(replace(tr.blob, occluded=occ))
                    tr.anchor_at = 0
        pending = [q for j, q in enumerate(props) if j not in used]
        hist.append(pending)
        for q in pending:
            q.near_arm = bool((q.mask & near).any())
        prev_lab = lab
        prev_u8 = gray_u8
    if t:
        next_id = _confirm_at_end(out, hist, pending, labs, next_id, end_iou, l_floor)
    # 4. each object's box from its last clean view, for all the frames it is reported in
    for tr in tracks:
        if tr.clean_at < 0:
            continue
        g = tr.clean_at
        others = np.zeros(table.shape, bool)
        for o in tracks:
            if o is not tr and o.ident >= 0 and any(b.ident == o.ident for b in out[g]):
                others |= o.mask
        blob = _refit(ev_all[g], frames[g], arms[g], table, tr.mask, others, table_area,
                      min_area, seg)
        if blob is None:
            continue
        for k in range(tr.anchor_at, t):
            out[k] = [replace(blob, ident=tr.ident, occluded=b.occluded)
                      if b.ident == tr.ident and not b.held else b for b in out[k]]
    return [tuple(o) for o in out]
