"""Objects on the table: regions that are not wood (nor shadow, nor arm), split where they touch.

Each frame's object mask is the hysteresis of the object evidence against the local wood colour
(:func:`models.opencv.table.object_evidence`) inside the table region, minus the arm mask. Touching
objects are split in two ways: by the change blobs of past interactions (an object placed next to
another differs from the scene before it came), and by necks of the distance transform (two cups
that touch). Each region is described by its box, a score, colour names, a coarse class and an
appearance histogram.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from typing import cast

import cv2
import numpy as np
from numpy.typing import NDArray
from scipy import ndimage

from .colors import appearance, color_names

__all__ = ["ObjectBlob", "object_mask", "split_regions", "describe", "guess_class"]


@dataclass(frozen=True, slots=True)
class ObjectBlob:
    """One object region in processed px.

    Attributes
    ----------
    box : tuple of float
        ``(x1, y1, x2, y2)``, processed px, x2/y2 exclusive.
    area : int
        Region pixels.
    score : float
        In [0, 1]: ``1 - exp(-mean evidence)`` of the region times its solidity; see
        :func:`describe`.
    label : str
        Coarse class guess: "bottle", "cup", "cloth", "cube" or "object".
    colors : tuple of str
        Colour names, most frequent first.
    appearance : ndarray, shape (51,)
        :func:`models.opencv.colors.appearance` of the region.
    occluded : bool
        True when the box is carried over from an earlier frame because a hand covers the object.
    ident : int
        The perception's identity of a stable object (the same in every frame it is reported
        in; see :mod:`models.opencv.epochs`); -1 for a per-frame detection (an object in motion).
    held : bool
        True when the box is where the object was followed to while a hand held it (template
        matching, :mod:`models.opencv.stable`), not a segmentation of it.
    box_sd : tuple of float
        Standard deviation (processed px) of each of the box's four edges: half the distance
        between the edge of the region and that of its clearly-object core (evidence >= 1), at
        least 1 px; a faint or shadow-stretched edge is an uncertain one (see :func:`describe`).
    """

    box: tuple[float, float, float, float]
    area: int
    score: float
    label: str
    colors: tuple[str, ...]
    appearance: NDArray[np.float64]
    occluded: bool = False
    ident: int = -1
    held: bool = False
    box_sd: tuple[float, float, float, float] = (1.0, 1.0, 1.0, 1.0)


def object_mask(evidence: NDArray[np.float32], table: NDArray[np.bool_],
                arm: NDArray[np.bool_] | None = None, *, low: float = 0.55,
                high: float = 1.0, min_area: int = 60, arm_margin: int = 5) -> NDArray[np.int32]:
    """Labelled object regions (h, w) int32 (0 = none) of one frame.

    Hysteresis on the median-filtered evidence: a region of pixels ``>= low`` (opened 3x3, closed
    with a 7 px disc) is kept when at least 15% of it is ``>= high``, it has ``min_area`` px and
    is at least 6 px across (thin strips along the table's far edge are not objects).
    Arm pixels (dilated ``arm_margin`` px) are removed first.
    """
    e = cv2.medianBlur(evidence, 5)
    keep = table.copy()
    if arm is not None and arm.any():
        k = 2 * arm_margin + 1
        keep &= ~cv2.dilate(arm.astype(np.uint8), np.ones((k, k), np.uint8)).astype(bool)
    lo = ((e >= low) & keep).astype(np.uint8)
    hi = (e >= high) & keep
    lo = cast("NDArray[np.uint8]", cv2.morphologyEx(lo, cv2.MORPH_OPEN, np.ones((3, 3), np.uint8)))
    lo = cast("NDArray[np.uint8]", cv2.morphologyEx(lo, cv2.MORPH_CLOSE,
                                   cv2.getStructuringElement(cv2.MORPH_ELLIPSE, (7, 7))))
    lo &= keep.astype(np.uint8)
    n, lab, st, _ = cv2.connectedComponentsWithStats(lo, connectivity=8)
    out = np.zeros(lab.shape, dtype=np.int32)
    j = 0
    for k in range(1, n):
        x, y, w, h, area = st[k]
        if area < min_area or min(w, h) < 6:
            continue
        sub = lab[y:y + h, x:x + w] == k
        if hi[y:y + h, x:x + w][sub].sum() < 0.15 * area:
            continue
        j += 1
        out[y:y + h, x:x + w][sub] = j
    return out


def _neck_split(m: NDArray[np.uint8], neck: float = 0.45, min_peak: float = 3.0) -> NDArray[np.int32]:
    """Split one binary region (h, w) at narrow necks of its distance transform.

    Peaks of the distance transform (local maxima above 30% of the largest) seed a watershed; two
    peaks stay one region unless the distance along the segment between them falls below
    ``neck`` times the smaller peak (a waist, as between two touching cups).
    """
    dt = cv2.distanceTransform(np.pad(m, 1), cv2.DIST_L2, 5)[1:-1, 1:-1]
    mx = float(dt.max())
    if mx < min_peak:
        return m.astype(np.int32)
    k = int(max(3, int(mx) | 1))
    dil = cv2.dilate(dt, cv2.getStructuringElement(cv2.MORPH_ELLIPSE, (k, k)))
    pk = (dt >= dil - 1e-3) & (dt >= max(min_peak, 0.3 * mx))
    n, pl, _, cen = cv2.connectedComponentsWithStats(pk.astype(np.uint8), connectivity=8)
    if n > 2:
        vals = ndimage.maximum(dt, pl, index=np.arange(1, n))
    else:
        vals = [mx] * (n - 1)
    peaks = sorted(((float(vals[i - 1]), cen[i]) for i in range(1, n)), key=lambda t: -t[0])
    kept: list[tuple[float, NDArray[np.float64]]] = []
    t = np.linspace(0.0, 1.0, 30)
    for v, c in peaks:
        separate = True
        for v2, c2 in kept:
            xs = (c[0] + (c2[0] - c[0]) * t).round().astype(int)
            ys = (c[1] + (c2[1] - c[1]) * t).round().astype(int)
            if dt[ys, xs].min() >= neck * min(v, v2):
                separate = False
                break
        if separate:
            kept.append((v, c))
    if len(kept) <= 1:
        return m.astype(np.int32)
    markers = np.zeros(m.shape, np.int32)
    for i, (v, c) in enumerate(kept):
        cv2.circle(markers, (int(c[0]), int(c[1])), max(1, int(v * 0.5)), i + 1, -1)
    bg = len(kept) + 1
    markers[m == 0] = bg
    img = cv2.cvtColor((255 - np.clip(dt / mx * 255, 0, 255)).astype(np.uint8), cv2.COLOR_GRAY2BGR)
    cv2.watershed(img, markers)
    markers[(markers == bg) | (markers < 0) | (m == 0)] = 0
    return markers


def split_regions(labels: NDArray[np.int32], blobs: Sequence[NDArray[np.bool_]] = (),
                  min_area: int = 60) -> NDArray[np.int32]:
    """Split labelled regions (h, w) by change blobs, then at distance-transform necks.

    A region that a blob (h, w, bool) covers by 10-85% is cut into the part under the blob and the
    rest (each kept when ``>= min_area`` px); blobs are applied in the order given (most recent
    interaction first). Returns a new labelling.
    """
    # Work on each region's bounding-box crop: full-frame masks per region are slow.
    parts: list[tuple[int, int, NDArray[np.bool_]]] = []
    for k, sl in enumerate(ndimage.find_objects(labels), start=1):
        if sl is None:
            continue
        y0, x0 = sl[0].start, sl[1].start
        r = labels[sl] == k
        pieces = [r]
        for b in blobs:
            bc = b[sl]
            if not bc.any():
                continue
            nxt = []
            for p in pieces:
                inter = p & bc
                n_int = int(inter.sum())
                share = n_int / max(1, int(p.sum()))
                if 0.15 <= share <= 0.85 and n_int >= 2 * min_area:
                    rest = cv2.morphologyEx((p & ~bc).astype(np.uint8), cv2.MORPH_OPEN,
                                            np.ones((5, 5), np.uint8)).astype(bool)
                    nxt.append(inter)
                    if rest.sum() >= min_area:
                        nxt.append(rest)
                else:
                    nxt.append(p)
            pieces = nxt
        parts.extend((y0, x0, p) for p in pieces)
    out = np.zeros(labels.shape, dtype=np.int32)
    j = 0
    for y0, x0, p in parts:
        if p.sum() < min_area:
            continue
        sp = _neck_split(p.astype(np.uint8))
        for i in range(1, int(sp.max()) + 1):
            q = sp == i
            qy, qx = np.nonzero(q)
            if len(qx) < min_area or min(np.ptp(qx), np.ptp(qy)) < 5:
                continue
            j += 1
            out[y0:y0 + p.shape[0], x0:x0 + p.shape[1]][q] = j
    return out


def guess_class(mask: NDArray[np.bool_], frame: NDArray[np.uint8], table_area: float) -> str:
    """Coarse class of one region (h, w) bool from shape and colour.

    * cloth: large (over 4% of the table) and low saturation texture or an outline, or large and
      of low solidity;
    * bottle: elongated (minimum-area rectangle aspect >= 2.2);
    * cup: roughly square (aspect < 1.6) with bright neutral pixels (a rim) in its top third;
    * cube: roughly square, solid (>= 0.85), one dominant saturated or white colour;
    * otherwise "object".
    """
    ys, xs = np.nonzero(mask)
    area = len(xs)
    if area == 0:
        return "object"
    pts = np.stack([xs, ys], axis=1).astype(np.float32)
    (_, _), (rw, rh), _ = cv2.minAreaRect(pts)
    aspect = max(rw, rh) / max(1.0, min(rw, rh))
    hull = cv2.convexHull(pts)
    solidity = area / max(1.0, cv2.contourArea(hull))
    px = frame[ys, xs]
    hsv = cv2.cvtColor(px.reshape(-1, 1, 3), cv2.COLOR_BGR2HSV).reshape(-1, 3)
    if area > 0.04 * table_area and (aspect < 2.2 or solidity < 0.8):
        return "cloth"
    if aspect >= 2.2:
        return "bottle"
    top = ys < ys.min() + (ys.max() - ys.min() + 1) / 3
    bright = (hsv[:, 1] < 50) & (hsv[:, 2] > 170)
    if aspect < 1.6 and bright[top].mean() > 0.35 and bright[~top].mean() < 0.5:
        return "cup"
    sat = hsv[:, 1] > 90
    if aspect < 1.5 and solidity >= 0.85 and (sat.mean() > 0.6 or bright.mean() > 0.7):
        return "cube"
    return "object"


def describe(labels: NDArray[np.int32], evidence: NDArray[np.float32],
             frame: NDArray[np.uint8], table_area: float) -> list[ObjectBlob]:
    """One :class:`ObjectBlob` per label of ``labels`` (h, w), described from ``frame`` (BGR).

    Score: ``(1 - exp(-mean(min(evidence, 3)))) * solidity``: high for regions that clearly
    differ from wood and are compact, low for faint or ragged ones (texture, shadow remnants).
    """
    out: list[ObjectBlob] = []
    for k, sl in enumerate(ndimage.find_objects(labels), start=1):
        if sl is None:
            continue
        y0, x0 = sl[0].start, sl[1].start
        m = labels[sl] == k
        ys, xs = np.nonzero(m)
        if len(xs) == 0:
            continue
        pts = np.stack([xs, ys], axis=1).astype(np.float32)
        solidity = len(xs) / max(1.0, cv2.contourArea(cv2.convexHull(pts)))
        evc = evidence[sl][ys, xs]
        ev = float(np.minimum(evc, 3.0).mean())
        score = float(np.clip((1.0 - np.exp(-ev)) * min(1.0, solidity), 0.0, 1.0))
        fc = frame[sl]
        px = fc[ys, xs]
        # Colour from the clearly non-wood pixels, so kraft bodies and shadows do not dominate.
        strong = evc >= 1.0
        cpx = px[strong] if strong.sum() >= 20 else px
        box = (float(x0 + xs.min()), float(y0 + ys.min()), float(x0 + xs.max() + 1),
               float(y0 + ys.max() + 1))
        if strong.any():
            core = (float(x0 + xs[strong].min()), float(y0 + ys[strong].min()),
                    float(x0 + xs[strong].max() + 1), float(y0 + ys[strong].max() + 1))
        else:  # no clear core: every edge as uncertain as half the box
            core = ((box[0] + box[2]) / 2, (box[1] + box[3]) / 2) * 2
        sd = tuple(max(1.0, 0.5 * abs(b - c)) for b, c in zip(box, core, strict=True))
        out.append(ObjectBlob(box=box, area=int(len(xs)), score=score,
                              label=guess_class(m, fc, table_area),
                              colors=tuple(color_names(cpx)), appearance=appearance(cpx),
                              box_sd=(sd[0], sd[1], sd[2], sd[3])))
    return out
