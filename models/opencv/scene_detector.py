"""A pixel-only detector and phrase grounder for rendered scenes (``scenes.render``).

The rendered camera looks straight down at a pale wooden table whose planks run along x, so the
wood's colour is nearly a function of the row: the per-row median of a frame (in CIE Lab) is a
wood model that needs no reference frame and follows the lighting drift. Everything that differs
from it by more than the wood's own grain is foreground. Skin-coloured foreground attached to the
image border is an arm (the hand box is its far end); the rest splits into object regions by
connectivity and, where one region holds two saturated colours, by colour (a red cube on a blue
notebook). Each region is named by colour words and classified by shape and colour into one of
:data:`CLASSES`.

What it can tell apart, from pixels only (no ground truth, not even the scene script):

* by size, outline and fill: ball (small disc), apple/lemon (middle-sized disc / ellipse),
  cup (disc with a lighter rim and a darker inside), bowl (larger such disc), box (large
  rectangle with a dark inside), cube (small square with bevels), notebook (upright rectangle
  with a white label), cloth (woven rectangle), sponge (small rectangle with pores and a darker
  strip), medicine (small upright rectangle, white band), can (ellipse, grey ends), bottle
  (long body with a neck and a white label), marker (thin capsule), banana (crescent);
* colour words: red, orange, yellow, green, blue, purple, pink, white, grey, black, brown.

It does not tell a cup upside down from a ball-like disc of the same size by its outline alone
(the inverted cup has no rim); it calls a disc the size of a cup with no rim a ``cup`` all the
same, since nothing else in the catalogue has that size.

:func:`observe_scene_video` turns a video file into observation records (sources
:data:`OBJECT_SOURCE` and :data:`HAND_SOURCE`), like :func:`models.opencv.observe_video`.
:func:`ground_phrase` answers a phrase ("the green cup") on one frame with scored boxes.
"""

from __future__ import annotations

import math
import os
import re
import time
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from typing import cast

import cv2
import numpy as np
from numpy.typing import NDArray
from scipy import ndimage

from g2tr_belief.observations import Detections, VideoInfo

from .video import read_video

__all__ = ["CLASSES", "COLOR_WORDS", "OBJECT_SOURCE", "HAND_SOURCE", "GROUNDER_SOURCE",
           "SceneParams", "SceneObject", "SceneFrame", "wood_evidence", "skin_pixels",
           "color_words", "classify", "detect_frame", "ground_phrase", "ground_objects",
           "observe_scene_video", "phrase_words"]

OBJECT_SOURCE = "opencv-scene-objects"
HAND_SOURCE = "opencv-hands"
GROUNDER_SOURCE = "opencv-scene-grounder"

#: Colour words, in the order of the per-pixel colour family ids.
COLOR_WORDS: tuple[str, ...] = ("red", "orange", "yellow", "green", "blue", "purple", "pink",
                                "white", "grey", "black", "brown")
_N_CHROM = 7  # the first seven are hue families

#: Class -> (long side px, short side px, silhouette family). The long and short sides are the
#: middle of the sizes a person's household objects have in these scenes; the silhouette family
#: is what the outline looks like from above.
CLASSES: Mapping[str, tuple[float, float, str]] = {
    "ball": (30.0, 30.0, "disc"),
    "apple": (44.0, 44.0, "disc"),
    "lemon": (43.0, 32.0, "disc"),
    "cup": (70.0, 70.0, "disc"),
    "bowl": (94.0, 94.0, "disc"),
    "can": (70.0, 41.0, "disc"),
    "cube": (36.0, 36.0, "rect"),
    "medicine": (50.0, 41.0, "rect"),
    "sponge": (61.0, 37.0, "rect"),
    "cloth": (92.0, 61.0, "rect"),
    "notebook": (106.0, 83.0, "rect"),
    "box": (115.0, 92.0, "rect"),
    "marker": (81.0, 14.5, "capsule"),
    "bottle": (102.0, 37.0, "bottle"),
    "banana": (92.0, 40.0, "banana"),
}

#: Words people use for these classes (phrase grounding).
_SYNONYMS: Mapping[str, str] = {
    "mug": "cup", "glass": "cup", "tumbler": "cup", "beaker": "cup", "towel": "cloth",
    "rag": "cloth", "napkin": "cloth", "book": "notebook", "pen": "marker", "block": "cube",
    "pill": "medicine", "pills": "medicine", "tablets": "medicine", "carton": "box",
    "tin": "can", "fruit": "fruit", "grey": "grey", "gray": "grey",
}
_FRUIT = frozenset({"apple", "banana", "lemon"})


@dataclass(frozen=True, slots=True)
class SceneParams:
    """Thresholds of the detector (grey levels are CIE L in [0, 100], chroma a/b in Lab units)."""

    sigma_l: float = 9.0  # |L - wood L| of one unit of evidence
    sigma_c: float = 5.0  # Lab chroma distance from the wood of one unit of evidence
    high: float = 1.6  # evidence of a surely-foreground pixel
    low: float = 0.9  # evidence of a pixel that joins a foreground region
    min_area: int = 90  # px, smallest object region
    min_split_area: int = 120  # px, smallest second-colour part split off as its own object
    hand_radius: float = 52.0  # px, the hand box is the arm's pixels this close to its tip
    min_arm_area: int = 500  # px, a skin region this large is an arm even away from the border
    row_stride: int = 4  # columns sampled for the per-row wood median


@dataclass(frozen=True, slots=True)
class SceneObject:
    """One object region of a frame.

    Attributes
    ----------
    box : (x1, y1, x2, y2), px, x2/y2 exclusive (a region of columns 10..19 has x1=10, x2=20).
    area : region pixels.
    score : in [0, 1], how surely this is an object: the share of its pixels with strong
        evidence, times how solid its outline is, times one minus the share of its outline that
        touches a hand (a region half under a hand is half an object).
    label : the most probable class of :data:`CLASSES`.
    class_p : class -> probability (sums to 1 over :data:`CLASSES`).
    colors : colour words, most frequent first.
    appearance : (51,) joint hue x saturation histogram plus 3 grey-level bins, sums to 1.
    touches_hand : the region borders an arm or hand (its outline may be cut by it).
    """

    box: tuple[float, float, float, float]
    area: int
    score: float
    label: str
    class_p: Mapping[str, float]
    colors: tuple[str, ...]
    appearance: NDArray[np.float64]
    touches_hand: bool = False


@dataclass(frozen=True, slots=True)
class SceneFrame:
    """Everything found in one frame: objects, hand boxes (K, 4) px and their scores (K,)."""

    objects: tuple[SceneObject, ...]
    hand_boxes: NDArray[np.float64]
    hand_scores: NDArray[np.float64]
    arm: NDArray[np.bool_] = field(repr=False)


# ------------------------------------------------------------------------------------------
# Pixels
# ------------------------------------------------------------------------------------------

def _lab(frame: NDArray[np.uint8]) -> NDArray[np.float32]:
    return cast("NDArray[np.float32]",
                cv2.cvtColor(frame.astype(np.float32) * (1.0 / 255.0), cv2.COLOR_BGR2LAB))


def wood_evidence(frame: NDArray[np.uint8], params: SceneParams = SceneParams()
                  ) -> tuple[NDArray[np.float32], NDArray[np.float32]]:
    """Foreground evidence (h, w) float32 of a BGR frame (h, w, 3) against the table, and its Lab.

    The wood of row ``y`` is the median Lab colour of that row (every ``row_stride``-th column).
    Evidence is ``max(|dL| / sigma_l, |d(a, b)| / sigma_c)``: the wood's grain changes L by a few
    units along a row but hardly its chroma, and objects are saturated, white, grey or black.
    """
    lab = _lab(frame)
    wood = np.median(lab[:, ::params.row_stride], axis=1, keepdims=True)
    wood = (cast("NDArray[np.float32]", cv2.GaussianBlur(wood, (1, 3), 0))
            if wood.shape[0] >= 3 else wood)
    d = lab - wood
    dl = np.abs(d[..., 0]) / params.sigma_l
    dc = np.sqrt(d[..., 1] ** 2 + d[..., 2] ** 2) / params.sigma_c
    return np.maximum(dl, dc).astype(np.float32), lab


def skin_pixels(lab: NDArray[np.float32]) -> NDArray[np.bool_]:
    """Skin-coloured pixels (h, w) bool of a Lab frame: light (L 52..86), moderately chromatic
    (chroma 17..42) and orange-hued (hue angle 40..76 degrees), the colour of the scenes'
    arms and hands; saturated oranges and browns are more chromatic or much darker."""
    L, a, b = lab[..., 0], lab[..., 1], lab[..., 2]
    chroma = np.sqrt(a * a + b * b)
    hue = np.degrees(np.arctan2(b, a))
    return (L > 52) & (L < 86) & (chroma > 17) & (chroma < 42) & (hue > 40) & (hue < 76)


def _families(frame: NDArray[np.uint8]) -> tuple[NDArray[np.int8], NDArray[np.uint8]]:
    """Per-pixel colour family (h, w) int8 (index into COLOR_WORDS[:8]; 7 = achromatic) and HSV.

    Hue families (OpenCV hue, 0..180): red < 6 or >= 170, orange < 19, yellow < 34, green < 85,
    blue < 128, purple < 150, pink < 170; achromatic when saturation < 60, value < 45 or the
    spread ``max - min`` of B, G, R (saturation x value / 255) under 25 (dark pixels' hue is
    noise).
    """
    hsv = cast("NDArray[np.uint8]", cv2.cvtColor(frame, cv2.COLOR_BGR2HSV))
    h, s, v = hsv[..., 0], hsv[..., 1], hsv[..., 2]
    fam = np.select([(h < 6) | (h >= 170), h < 19, h < 34, h < 85, h < 128, h < 150],
                    [0, 1, 2, 3, 4, 5], default=6).astype(np.int8)
    fam[(s < 60) | (v < 45) | (s.astype(np.uint16) * v < 25 * 255)] = 7
    return fam, hsv


def color_words(fam: NDArray[np.int8], hsv: NDArray[np.uint8], *, min_share: float = 0.2,
                max_words: int = 2) -> tuple[str, ...]:
    """Colour words of one region from its pixels' families (N,) and HSV values (N, 3).

    Chromatic pixels count twice (white labels, grey caps and bright rims are details on most
    coloured things). The achromatic share is black when its median value is under 80, else white
    when its 90th value percentile is over 200, else grey; an orange-hued share whose 90th value percentile is
    under 175 is brown (a shaded orange object is brighter somewhere). A word is listed when its
    share is at least ``min_share``; the first is always listed.
    """
    if len(fam) == 0:
        return ()
    counts = np.bincount(fam.astype(np.int64), minlength=8).astype(np.float64)
    counts[:_N_CHROM] *= 2.0
    order = np.argsort(-counts, kind="stable")
    share = counts / counts.sum()
    out: list[str] = []
    for k in order[:max_words]:
        if out and share[k] < min_share:
            break
        if counts[k] == 0:
            break
        vals = hsv[fam == k, 2]
        p90 = float(np.percentile(vals, 90)) if len(vals) else 0.0
        if k == 7:
            med = float(np.median(vals))
            word = "black" if med < 80 else ("white" if p90 > 200 else "grey")
        elif k == 1 and p90 < 175:
            word = "brown"
        else:
            word = COLOR_WORDS[int(k)]
        if word not in out:
            out.append(word)
    return tuple(out)


def _appearance(fam: NDArray[np.int8], hsv: NDArray[np.uint8]) -> NDArray[np.float64]:
    """(51,) histogram: 12 hue x 4 saturation bins of chromatic pixels, then black/grey/white."""
    out = np.zeros(51)
    if len(fam) == 0:
        return out
    ch = fam < 7
    hb = np.minimum(hsv[ch, 0].astype(np.int64) * 12 // 180, 11)
    sb = np.minimum((hsv[ch, 1].astype(np.int64) - 60).clip(0) * 4 // 196, 3)
    out[:48] = np.bincount(hb * 4 + sb, minlength=48)
    v = hsv[~ch, 2]
    out[48:] = [(v < 90).sum(), ((v >= 90) & (v <= 200)).sum(), (v > 200).sum()]
    return out / max(out.sum(), 1.0)


# ------------------------------------------------------------------------------------------
# Hands
# ------------------------------------------------------------------------------------------

def _hands(skin: NDArray[np.bool_], fg: NDArray[np.bool_], p: SceneParams
           ) -> tuple[NDArray[np.bool_], NDArray[np.float64], NDArray[np.float64]]:
    """Arm mask, hand boxes (K, 4) and scores (K,): skin-coloured foreground components that touch
    the image border (or are large); the hand is the part within ``hand_radius`` of the point
    farthest from where the arm enters."""
    h, w = skin.shape
    m = (skin & fg).astype(np.uint8)
    m = cast("NDArray[np.uint8]", cv2.morphologyEx(m, cv2.MORPH_CLOSE,
                                  cv2.getStructuringElement(cv2.MORPH_ELLIPSE, (7, 7))))
    n, lab, st, _ = cv2.connectedComponentsWithStats(m, connectivity=8)
    arm = np.zeros((h, w), bool)
    boxes: list[list[float]] = []
    scores: list[float] = []
    for k in range(1, n):
        x, y, bw, bh, area = (int(v) for v in st[k])
        border = x == 0 or y == 0 or x + bw >= w or y + bh >= h
        if area < 150 or not (border or area >= p.min_arm_area):
            continue
        sub = lab[y:y + bh, x:x + bw] == k
        arm[y:y + bh, x:x + bw] |= sub
        ys, xs = np.nonzero(sub)
        xs, ys = xs + x, ys + y
        # where the arm enters: its pixels on the border (else its lowest point)
        edge = (xs == 0) | (ys == 0) | (xs == w - 1) | (ys == h - 1)
        if edge.any():
            ex, ey = float(xs[edge].mean()), float(ys[edge].mean())
        else:
            ex, ey = float(xs.mean()), float(ys.max())
        d2 = (xs - ex) ** 2 + (ys - ey) ** 2
        tip = int(np.argmax(d2))
        near = (xs - xs[tip]) ** 2 + (ys - ys[tip]) ** 2 <= p.hand_radius ** 2
        boxes.append([float(xs[near].min()), float(ys[near].min()),
                      float(xs[near].max() + 1), float(ys[near].max() + 1)])
        # a whole arm from the border is surely a person; a loose skin patch less so
        scores.append(0.95 if border else min(0.9, area / (4.0 * p.min_arm_area)))
    return arm, np.array(boxes, np.float64).reshape(-1, 4), np.array(scores, np.float64)


# ------------------------------------------------------------------------------------------
# Objects
# ------------------------------------------------------------------------------------------

def _regions(ev: NDArray[np.float32], arm: NDArray[np.bool_], p: SceneParams
             ) -> list[tuple[tuple[slice, slice], NDArray[np.bool_]]]:
    """Object regions as (bounding slices, mask within them): hysteresis on the evidence with the
    arm removed, opened (pour streams and seams are thin) and closed."""
    e = cv2.medianBlur(ev, 3)
    keep = ~cv2.dilate(arm.astype(np.uint8), np.ones((5, 5), np.uint8)).astype(bool)
    lo = ((e >= p.low) & keep).astype(np.uint8)
    lo = cv2.morphologyEx(lo, cv2.MORPH_OPEN, np.ones((5, 5), np.uint8))
    lo = cast("NDArray[np.uint8]", cv2.morphologyEx(lo, cv2.MORPH_CLOSE,
                                   cv2.getStructuringElement(cv2.MORPH_ELLIPSE, (5, 5))))
    lo &= keep.astype(np.uint8)
    hi = e >= p.high
    n, lab, st, _ = cv2.connectedComponentsWithStats(lo, connectivity=4)
    out = []
    for k in range(1, n):
        x, y, bw, bh, area = (int(v) for v in st[k])
        if area < p.min_area or min(bw, bh) < 6:
            continue
        sl = (slice(y, y + bh), slice(x, x + bw))
        sub = lab[sl] == k
        if hi[sl][sub].mean() < 0.3:
            continue
        out.append((sl, sub))
    return out


def _split_colours(sl: tuple[slice, slice], sub: NDArray[np.bool_], fam: NDArray[np.int8],
                   p: SceneParams) -> list[tuple[tuple[slice, slice], NDArray[np.bool_]]]:
    """Split off the compact parts of a region that are saturated and not of its main colour (a
    cube on a notebook, a ball going into a cup): each becomes an object and the region keeps
    its full outline (the object below is partly hidden, its box is its whole extent).

    The other-coloured pixels are closed (7 px disc) and their holes filled (a highlight, a
    finger over it); a part is kept when it has ``min_split_area`` px, at most 80% of the region,
    is at least 10 px across and fills at least half its own box (a label stripe across a bottle
    or a cross on a medicine box does not).
    """
    f = fam[sl]
    area = int(sub.sum())
    counts = np.bincount(f[sub].astype(np.int64), minlength=8)[:_N_CHROM]
    if counts.sum() == 0:
        return [(sl, sub)]
    main = int(np.argmax(counts))
    if counts.sum() - counts[main] < p.min_split_area:
        return [(sl, sub)]
    out = [(sl, sub)]
    other = (sub & (f != main) & (f < _N_CHROM)).astype(np.uint8)
    other = cv2.morphologyEx(other, cv2.MORPH_CLOSE,
                             cv2.getStructuringElement(cv2.MORPH_ELLIPSE, (7, 7)))
    other = ndimage.binary_fill_holes(other).astype(np.uint8) & sub.astype(np.uint8)
    other = cv2.morphologyEx(other, cv2.MORPH_OPEN, np.ones((3, 3), np.uint8))
    n, lab, st, _ = cv2.connectedComponentsWithStats(other, connectivity=8)
    for j in range(1, n):
        x, y, bw, bh, a = (int(v) for v in st[j])
        if a < p.min_split_area or a > 0.8 * area or min(bw, bh) < 10 or a < 0.5 * bw * bh:
            continue
        m = lab[y:y + bh, x:x + bw] == j
        out.append(((slice(sl[0].start + y, sl[0].start + y + bh),
                     slice(sl[1].start + x, sl[1].start + x + bw)), m))
    return out


def _merge_across_hand(regions: list[tuple[tuple[slice, slice], NDArray[np.bool_]]],
                       fam: NDArray[np.int8], arm_ring: NDArray[np.bool_], max_gap: int = 12
                       ) -> list[tuple[tuple[slice, slice], NDArray[np.bool_]]]:
    """Join regions that a hand's fingers cut apart: both border the arm, have the same main
    colour family, and their boxes are at most ``max_gap`` px apart."""
    info = []
    for sl, sub in regions:
        counts = np.bincount(fam[sl][sub].astype(np.int64), minlength=8)
        info.append((int(np.argmax(counts)), bool(arm_ring[sl][sub].any()),
                     (sl[1].start, sl[0].start, sl[1].stop, sl[0].stop)))
    parent = list(range(len(regions)))

    def root(i: int) -> int:
        while parent[i] != i:
            parent[i] = parent[parent[i]]
            i = parent[i]
        return i

    for i in range(len(regions)):
        for j in range(i + 1, len(regions)):
            (fi, hi, bi), (fj, hj, bj) = info[i], info[j]
            if not (hi and hj and fi == fj):
                continue
            dx = max(bi[0] - bj[2], bj[0] - bi[2], 0)
            dy = max(bi[1] - bj[3], bj[1] - bi[3], 0)
            if max(dx, dy) <= max_gap:
                parent[root(j)] = root(i)
    groups: dict[int, list[int]] = {}
    for i in range(len(regions)):
        groups.setdefault(root(i), []).append(i)
    out = []
    for members in groups.values():
        if len(members) == 1:
            out.append(regions[members[0]])
            continue
        x0 = min(info[i][2][0] for i in members)
        y0 = min(info[i][2][1] for i in members)
        x1 = max(info[i][2][2] for i in members)
        y1 = max(info[i][2][3] for i in members)
        m = np.zeros((y1 - y0, x1 - x0), bool)
        for i in members:
            sl, sub = regions[i]
            m[sl[0].start - y0:sl[0].stop - y0, sl[1].start - x0:sl[1].stop - x0] |= sub
        out.append(((slice(y0, y1), slice(x0, x1)), m))
    return out


def _shape(sub: NDArray[np.bool_]) -> dict[str, float]:
    """Outline features of a region mask: long and short side of its minimum-area rectangle (px),
    fill of that rectangle, solidity, and whether it is axis-aligned."""
    ys, xs = np.nonzero(sub)
    pts = np.stack([xs, ys], axis=1).astype(np.float32)
    (_, _), (rw, rh), ang = cv2.minAreaRect(pts)
    rw, rh = rw + 1.0, rh + 1.0
    hull = cv2.convexHull(pts)
    area = float(len(xs))
    return {"long": max(rw, rh), "short": min(rw, rh), "fill": area / max(1.0, rw * rh),
            "solidity": area / max(1.0, cv2.contourArea(hull) + 0.5 * cv2.arcLength(hull, True)),
            "area": area}


def _cues(sub: NDArray[np.bool_], lab: NDArray[np.float32], fam: NDArray[np.int8]
          ) -> dict[str, float]:
    """Inside-the-outline cues:

    * ``white``: share of achromatic bright pixels (labels, bands), in [0, 1];
    * ``dark_inside``: how much darker the middle (radius < 0.38 of the box) is than the ring
      near the outline (0.40..0.50), in L units / 20 (cups, bowls and boxes are hollow; balls and
      fruit are lit from above, brighter inside);
    * ``weave``: the correlation of the high-passed luminance with itself 4 px away minus 2 px
      away, along x and y, over the region's core (a cloth's weave repeats every 4 px), in
      [-2, 2].
    """
    h, w = sub.shape
    L = lab[..., 0]
    yy, xx = np.mgrid[0:h, 0:w]
    u = (xx + 0.5) / w - 0.5
    v = (yy + 0.5) / h - 0.5
    r = np.sqrt(u * u + v * v)
    inner = sub & (r < 0.38)
    ring = sub & (r >= 0.40) & (r < 0.50)
    dark = 0.0
    if inner.sum() > 10 and ring.sum() > 10:
        dark = float((np.median(L[ring]) - np.median(L[inner])) / 20.0)
    core = cv2.erode(sub.astype(np.uint8), np.ones((9, 9), np.uint8)).astype(bool)
    weave = 0.0
    if core.sum() > 60:
        hp = L - cv2.blur(L, (7, 7))
        hp = np.where(core, hp - hp[core].mean(), 0.0)
        var = float((hp[core] ** 2).mean()) + 1e-6

        def corr(dy: int, dx: int) -> float:
            a = hp[: h - dy, : w - dx] * hp[dy:, dx:]
            m = core[: h - dy, : w - dx] & core[dy:, dx:]
            return float(a[m].mean()) / var if m.any() else 0.0

        weave = 0.5 * ((corr(0, 4) - corr(0, 2)) + (corr(4, 0) - corr(2, 0)))
    white = float(((fam == 7) & (L > 78))[sub].mean())
    return {"white": white, "dark_inside": dark, "weave": weave}


def classify(shape: Mapping[str, float], cues: Mapping[str, float], colors: Sequence[str]
             ) -> dict[str, float]:
    """Class probabilities over :data:`CLASSES` from outline features and cues.

    Log-likelihood per class: size (log long and short side against the class's, sd 0.13), the
    silhouette family (fill of the minimum-area rectangle, sd 0.05: a disc fills 0.81 of it as
    rendered, a rectangle 0.96, a capsule 0.89, a bottle 0.84, a crescent 0.60), and cues: a
    darker inside for cups, bowls and boxes (a black one is lit inside instead), white details
    for bottles' labels, notebooks' labels, markers' bands and medicine's band (on objects that
    are not white themselves), a 4-px weave for cloth. Normalised to sum to 1.
    """
    L, S, fill = shape["long"], shape["short"], shape["fill"]
    dark, white, weave = cues["dark_inside"], cues["white"], cues["weave"]
    main = colors[0] if colors else ""
    if main == "black":
        dark = -dark
    if main == "white":
        white = 0.0  # a white thing's white says nothing of labels
    lls: dict[str, float] = {}
    for cls, (cl, cs, fam) in CLASSES.items():
        ll = -0.5 * ((math.log(L / cl) / 0.13) ** 2 + (math.log(S / cs) / 0.13) ** 2)
        want = {"disc": 0.81, "rect": 0.96, "capsule": 0.89, "bottle": 0.84,
                "banana": 0.60}[fam]
        ll += -0.5 * ((fill - want) / 0.05) ** 2
        if cls in ("cup", "bowl", "box"):
            ll += 2.0 * min(dark, 1.0) - 0.6
        elif fam in ("disc", "rect"):
            ll += -2.0 * max(dark - 0.25, 0.0)
        if cls in ("bottle", "marker", "medicine", "notebook"):
            ll += 3.0 * min(white, 0.06) / 0.06 - 2.0
        elif cls != "can":
            ll += -4.0 * max(white - 0.12, 0.0) / 0.25
        if cls == "cloth":
            ll += 3.0 * (min(weave, 0.5) - 0.15) / 0.2
        if cls == "banana" and main not in ("yellow", "green"):
            ll -= 2.0
        lls[cls] = ll
    m = max(lls.values())
    z = sum(math.exp(v - m) for v in lls.values())
    return {k: math.exp(v - m) / z for k, v in lls.items()}


def detect_frame(frame: NDArray[np.uint8], params: SceneParams = SceneParams()) -> SceneFrame:
    """Objects and hands in one BGR frame (h, w, 3) of a rendered scene; see the module docstring.

    Boxes are in the frame's px, ``[x1, y1, x2, y2)`` (the region's columns ``x1..x2-1``).
    """
    p = params
    ev, lab = wood_evidence(frame, p)
    fg = ev >= p.low
    skin = skin_pixels(lab)
    arm, hboxes, hscores = _hands(skin, fg, p)
    fam, hsv = _families(frame)
    arm_ring = cv2.dilate(arm.astype(np.uint8), np.ones((9, 9), np.uint8)).astype(bool)
    objs: list[SceneObject] = []
    regions = _merge_across_hand(_regions(ev, arm, p), fam, arm_ring)
    for sl0, sub0 in regions:
        for sl, sub in _split_colours(sl0, sub0, fam, p):
            ys, xs = np.nonzero(sub)
            if len(xs) < p.min_area:
                continue
            f = fam[sl][sub]
            hv = hsv[sl][sub]
            cols = color_words(f, hv)
            shp = _shape(sub)
            cues = _cues(sub, lab[sl], fam[sl])
            cp = classify(shp, cues, cols)
            label = max(cp, key=cp.__getitem__)
            # outline pixels next to the arm: the region is cut by a hand
            outline = sub & ~cv2.erode(sub.astype(np.uint8), np.ones((3, 3), np.uint8),
                                       borderValue=0).astype(bool)
            cut = float(arm_ring[sl][outline].mean()) if outline.any() else 0.0
            strong = float((ev[sl][sub] >= p.high).mean())
            score = strong * min(1.0, shp["solidity"] / 0.8) * (1.0 - cut)
            y0, x0 = sl[0].start, sl[1].start
            objs.append(SceneObject(
                box=(float(x0 + xs.min()), float(y0 + ys.min()), float(x0 + xs.max() + 1),
                     float(y0 + ys.max() + 1)),
                area=int(len(xs)), score=float(np.clip(score, 0.0, 1.0)), label=label,
                class_p=cp, colors=cols, appearance=_appearance(f, hv), touches_hand=cut > 0.0))
    return SceneFrame(objects=tuple(objs), hand_boxes=hboxes, hand_scores=hscores, arm=arm)


# ------------------------------------------------------------------------------------------
# Phrases
# ------------------------------------------------------------------------------------------

def phrase_words(phrase: str) -> tuple[str | None, tuple[str, ...]]:
    """The class and colour words of a phrase: ``"the green mug"`` -> (``"cup"``, (``"green"``,)).
    ``"fruit"`` names any of apple, banana and lemon; ``None`` when no class word is in it."""
    words = re.findall(r"[a-z]+", phrase.lower())
    cls = None
    colours: list[str] = []
    for w in words:
        base = w[:-1] if w.endswith("s") and (w[:-1] in CLASSES or w[:-1] in _SYNONYMS) else w
        if base in ("gray", "grey"):
            colours.append("grey")
            continue
        if base in COLOR_WORDS:
            colours.append(base)
            continue
        if base in CLASSES or base in _SYNONYMS:
            cls = _SYNONYMS.get(base, base)
    return cls, tuple(colours)


def _phrase_p(obj: SceneObject, cls: str | None, colours: Sequence[str]) -> float:
    """How well one object fits a class word and colour words, in [0, 1]."""
    p = 1.0
    if cls == "fruit":
        p *= sum(obj.class_p.get(c, 0.0) for c in _FRUIT)
    elif cls is not None:
        p *= obj.class_p.get(cls, 0.0)
    for c in colours:
        if obj.colors and obj.colors[0] == c:
            continue
        p *= 0.6 if c in obj.colors else 0.05
    return p


def ground_objects(objects: Sequence[SceneObject], phrase: str, *, frame_index: int = 0,
                   min_score: float = 0.05) -> Detections:
    """:func:`ground_phrase` over regions already found in a frame (see there)."""
    cls, colours = phrase_words(phrase)
    rows = []
    for o in objects:
        fit = _phrase_p(o, cls, colours)
        s = o.score * fit
        if s < min_score:
            continue
        rows.append((s, o, fit))
    rows.sort(key=lambda r: -r[0])
    labels = []
    for _, o, _ in rows:
        if cls is not None and (o.label == cls or (cls == "fruit" and o.label in _FRUIT)):
            labels.append(cls)
        else:
            labels.append(o.label)
    return Detections(source=GROUNDER_SOURCE, frame=int(frame_index),
                      boxes=np.array([o.box for _, o, _ in rows], np.float64).reshape(-1, 4),
                      scores=np.array([round(s, 4) for s, _, _ in rows], np.float64),
                      labels=tuple(labels), phrase=phrase,
                      extra={"colors": [list(o.colors) for _, o, _ in rows],
                             "class_p": [round(f, 4) for _, _, f in rows]})


def ground_phrase(frame: NDArray[np.uint8], phrase: str, *, frame_index: int = 0,
                  params: SceneParams = SceneParams(), min_score: float = 0.05) -> Detections:
    """The regions of one frame that show ``phrase``, as a phrase-grounder answer.

    Parameters
    ----------
    frame : (h, w, 3) uint8 BGR.
    phrase : e.g. ``"cup"``, ``"the green cup"``, ``"yellow fruit"``.
    frame_index : the frame number to record.
    min_score : boxes scoring lower are left out.

    Returns
    -------
    Detections (source :data:`GROUNDER_SOURCE`) with ``phrase`` set, boxes sorted by score:
    score = objectness x fit, where fit = p(class word) x colour fit (a colour word that is the
    region's first colour 1, its second 0.6, neither 0.05); the label is the phrase's class word
    where the region's best class is that class, else the region's own best class. Extra keys
    ``colors`` (list of lists of words per box) and ``class_p`` (each box's fit).
    """
    return ground_objects(detect_frame(frame, params).objects, phrase, frame_index=frame_index,
                          min_score=min_score)


# ------------------------------------------------------------------------------------------
# Video
# ------------------------------------------------------------------------------------------

def observe_scene_video(path: str | os.PathLike[str], rng: np.random.Generator | None = None,
                        stride: int = 1, params: SceneParams = SceneParams()
                        ) -> tuple[VideoInfo, list[Detections]]:
    """Observe a rendered scene's ``video.mp4`` with the scene detector.

    Parameters
    ----------
    path : the video file.
    rng : unused (the detector is deterministic); accepted for the sources' common signature.
    stride : process every ``stride``-th frame (plus the last).
    params : detector thresholds.

    Returns
    -------
    video : VideoInfo (fps, size, frame count, path).
    records : per processed frame, one :data:`OBJECT_SOURCE` record (labels = classes; extra keys
        ``colors`` (list of lists of words), ``appearance`` (list of 51-float lists),
        ``class_p`` (list of {class: p} with the three most probable classes) and ``occluded``
        (list of bool: the region borders a hand)), then one :data:`HAND_SOURCE` record (label
        ``"hand"``). ``latency_s`` is the detector's wall time for that frame.

    Raises
    ------
    VideoReadError : when the file cannot be read.
    """
    del rng
    clip = read_video(path, stride=stride)
    info = VideoInfo(source="video", fps=clip.fps, size=clip.size, n_frames=clip.n_frames,
                     path=clip.path)
    recs: list[Detections] = []
    for fi, frame in zip(clip.indices, clip.frames, strict=True):
        t0 = time.perf_counter()
        det = detect_frame(frame, params)
        lat = time.perf_counter() - t0
        objs = det.objects
        boxes = clip.to_clip_px(np.array([o.box for o in objs], np.float64).reshape(-1, 4))
        recs.append(Detections(
            source=OBJECT_SOURCE, frame=int(fi), boxes=boxes,
            scores=np.array([round(o.score, 4) for o in objs], np.float64),
            labels=tuple(o.label for o in objs), latency_s=round(lat, 5),
            extra={"colors": [list(o.colors) for o in objs],
                   "appearance": [[round(float(v), 4) for v in o.appearance] for o in objs],
                   "class_p": [{k: round(v, 3) for k, v in sorted(
                       o.class_p.items(), key=lambda kv: -kv[1])[:3]} for o in objs],
                   "occluded": [bool(o.touches_hand) for o in objs]}))
        hb = clip.to_clip_px(det.hand_boxes)
        recs.append(Detections(source=HAND_SOURCE, frame=int(fi), boxes=hb,
                               scores=det.hand_scores, labels=("hand",) * len(hb),
                               latency_s=round(lat, 5)))
    return info, recs
