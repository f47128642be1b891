"""What things look like from a camera straight above the table.

Everything here is drawn in pixels of the final image. An object's **silhouette** is a boolean
mask exactly the size of its box (``w_px = round(x2) - round(x1)`` columns), and it touches all four
sides of the box, so the rendered extent equals the box to within half a pixel. The same silhouette
serves the world's visibility computation (:mod:`scenes.world`) and the renderer, which keeps the
``visible`` fraction in ``truth.json`` and the pixels consistent.

Colours are BGR ``uint8`` (OpenCV's order). Object colours are saturated; the table is a pale,
low-saturation wood; the hand and arm are skin-coloured.
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import lru_cache
from typing import cast

import cv2
import numpy as np
from numpy.typing import NDArray

__all__ = [
    "PALETTE", "SKIN", "Hand", "silhouette", "sprite", "table_texture", "hand_polygons",
    "hand_mask_into", "draw_hands", "sprite_kind",
]

U8 = NDArray[np.uint8]

#: Colour words and their BGR values (saturated where the word allows).
PALETTE: dict[str, tuple[int, int, int]] = {
    "red": (40, 35, 215),
    "green": (50, 170, 40),
    "blue": (215, 95, 25),
    "yellow": (25, 215, 240),
    "orange": (15, 125, 250),
    "purple": (165, 45, 125),
    "pink": (185, 105, 250),
    "white": (242, 242, 242),
    "black": (38, 36, 34),
    "brown": (30, 65, 125),
    "gray": (140, 140, 140),
    "grey": (140, 140, 140),
    "cyan": (220, 200, 30),
}
SKIN: tuple[int, int, int] = (135, 170, 226)
_WATER = np.array([235, 200, 150], np.float32)


def _color(word: str) -> NDArray[np.float32]:
    return np.array(PALETTE.get(word, (160, 160, 160)), np.float32)


def sprite_kind(cls: str, shape: str) -> str:
    """The silhouette family used for a class: ``ellipse``, ``rect``, ``banana``, ``bottle`` or
    ``capsule``."""
    if cls == "banana":
        return "banana"
    if cls == "bottle":
        return "bottle"
    if cls in ("marker", "pen"):
        return "capsule"
    if shape in ("circle", "ellipse"):
        return "ellipse"
    return "rect"


def _grid(w: int, h: int) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """Normalised pixel-centre coordinates in [0, 1], shapes (1, w) and (h, 1)."""
    u = (np.arange(w) + 0.5) / w
    v = (np.arange(h) + 0.5) / h
    return u[None, :], v[:, None]


def _rounded_rect(w: int, h: int, r: float) -> NDArray[np.bool_]:
    x = np.arange(w) + 0.5
    y = np.arange(h) + 0.5
    dx = np.maximum(np.maximum(r - x, x - (w - r)), 0)[None, :]
    dy = np.maximum(np.maximum(r - y, y - (h - r)), 0)[:, None]
    return (dx * dx + dy * dy) <= r * r + 1e-9


@lru_cache(maxsize=4096)
def silhouette(kind: str, w: int, h: int) -> NDArray[np.bool_]:
    """Boolean mask ``(h, w)`` of an object of silhouette family ``kind`` filling a ``w x h`` px
    box; it touches all four sides. Read-only."""
    w, h = max(int(w), 1), max(int(h), 1)
    u, v = _grid(w, h)
    if kind == "ellipse":
        m = (u - 0.5) ** 2 / 0.25 + (v - 0.5) ** 2 / 0.25 <= 1.0
        # pixel centres miss the extreme rows/columns of small ellipses: keep the middle ones
        m[h // 2, :] = True
        m[:, w // 2] = True
    elif kind == "banana":
        horiz = w >= h
        a, b = (u, v) if horiz else (v.T, u.T)
        s = 2 * a - 1
        yc = 0.34 + 0.6 * s * s
        ht = 0.28 * np.sqrt(np.clip(1 - s * s, 0, None)) + 0.06
        m = np.abs(b - yc) <= ht
        if not horiz:
            m = m.T
        m = np.ascontiguousarray(m.reshape(h, w))
    elif kind == "bottle":
        horiz = w >= h
        L, T = (w, h) if horiz else (h, w)
        body = _rounded_rect(int(round(L * 0.74)), T, 0.2 * T)
        neck_t = max(2, int(round(T * 0.42)))
        neck_l = L - body.shape[1]
        full = np.zeros((T, L), bool)
        bl = body.shape[1]
        full[:, :bl] = body
        full[:, bl - 2:] |= _taper(T, neck_l + 2, neck_t)
        m = full if horiz else full.T
        m = np.ascontiguousarray(m)
    elif kind == "capsule":
        m = _rounded_rect(w, h, 0.5 * min(w, h))
    else:
        m = _rounded_rect(w, h, max(1.0, 0.1 * min(w, h)))
    # guarantee the extent: the middle row and column reach the edges for convex families
    if kind in ("rect", "capsule"):
        m[h // 2, :] = True
        m[:, w // 2] = True
    m.setflags(write=False)
    return m


def _taper(T: int, n: int, neck_t: int) -> NDArray[np.bool_]:
    """Neck of a bottle lying along x: shoulders that narrow from the body to the neck."""
    x = (np.arange(n) + 0.5) / n
    y = np.arange(T) + 0.5
    half = np.where(x < 0.25, T / 2 - (T / 2 - neck_t / 2) * (x / 0.25), neck_t / 2)
    return np.abs(y[:, None] - T / 2) <= half[None, :]


def _shade(w: int, h: int, light: float = 0.18) -> NDArray[np.float32]:
    """A soft top-left light: a multiplicative gain ``(h, w, 1)`` around 1."""
    u, v = _grid(w, h)
    g = 1.0 + light * (0.5 - 0.5 * (u + v)) * 2
    return g.astype(np.float32)[..., None]


def _radial(w: int, h: int, cx: float = 0.38, cy: float = 0.35) -> NDArray[np.float32]:
    u, v = _grid(w, h)
    d = np.sqrt((u - cx) ** 2 + (v - cy) ** 2)
    return (1.25 - 0.55 * d / 0.75).astype(np.float32)[..., None]


@lru_cache(maxsize=512)
def _sprite_cached(cls: str, shape: str, color: str, w: int, h: int, inverted: bool,
                   filled: bool, seed: int) -> tuple[U8, NDArray[np.bool_]]:
    kind = sprite_kind(cls, shape)
    mask = silhouette(kind, w, h)
    rng = np.random.default_rng(seed)
    col = _color(color)
    img = np.empty((h, w, 3), np.float32)
    img[:] = col
    u, v = _grid(w, h)
    uu = np.broadcast_to(u, (h, w))
    vv = np.broadcast_to(v, (h, w))
    dist = np.sqrt((uu - 0.5) ** 2 + (vv - 0.5) ** 2)  # 0.5 at the rim of a circle
    dark = 0.55 if color != "black" else 1.6
    if cls in ("cup", "mug", "glass", "bowl", "jar") and kind == "ellipse":
        if inverted:
            img *= _radial(w, h, 0.45, 0.42)
            ring = (dist > 0.26) & (dist < 0.30)
            img[ring] = col * 0.8
        else:
            inner_r = 0.43 if cls == "bowl" else 0.40
            img *= _shade(w, h, 0.15)
            rim = (dist > 0.45) & (dist < 0.5)
            img[rim] = np.minimum(col * 1.18 + 20, 255)
            inside = dist <= inner_r
            lit = np.clip((uu - 0.5) + (vv - 0.5), -0.5, 0.5)  # inner shadow at the top-left
            inner = col[None, None, :] * (dark + 0.3 * (lit[..., None] + 0.5))
            if cls == "bowl":
                inner = col * 0.72 + 0.28 * inner
            img[inside] = inner[inside]
            if filled:
                liquid = dist <= inner_r * 0.85
                img[liquid] = 0.35 * img[liquid] + 0.65 * _WATER
                hl = (np.abs(uu - 0.42) < 0.08) & (np.abs(vv - 0.4) < 0.03) & liquid
                img[hl] = 250
    elif cls == "box" or (cls in ("cup", "bowl") and kind == "rect"):
        img *= _shade(w, h, 0.12)
        if inverted:
            seam = np.abs(vv - 0.5) < 0.02
            img[seam] = col * 0.7
            tape = (np.abs(vv - 0.5) < 0.09) & (np.abs(uu - 0.5) < 0.45)
            img[tape] = 0.5 * img[tape] + 0.5 * np.array([200, 215, 225], np.float32)
        else:
            t = 0.12
            inner_m = (uu > t) & (uu < 1 - t) & (vv > t) & (vv < 1 - t)
            top_wall = (vv <= t) | (uu <= t)
            img[top_wall & ~inner_m] = col * 1.1 + 10
            img[inner_m] = col * 0.5 * _shade(w, h, 0.3)[inner_m]
    elif cls == "ball":
        img *= _radial(w, h)
        hl = np.sqrt((uu - 0.34) ** 2 + (vv - 0.32) ** 2) < 0.09
        img[hl] = np.minimum(col * 0.5 + 140, 255)
    elif cls in ("apple", "orange", "tomato"):
        img *= _radial(w, h)
        cx = w / 2
        cv2.line(img, (int(cx), int(h * 0.5)), (int(cx + w * 0.05), int(h * 0.28)),
                 (20, 50, 90), max(1, w // 16))
        cv2.ellipse(img, (int(cx + w * 0.15), int(h * 0.27)), (max(2, w // 8), max(1, h // 16)),
                    -30, 0, 360, (40, 140, 40), -1)
    elif cls in ("lemon", "egg", "pear", "potato"):
        img *= _radial(w, h, 0.4, 0.4)
        dots = rng.random((h, w)) < 0.05
        img[dots] *= 0.9
    elif kind == "banana":
        img *= _shade(w, h, 0.25)
        tip = (uu < 0.07) | (uu > 0.93) if w >= h else (vv < 0.07) | (vv > 0.93)
        img[tip] = (30, 60, 90)
    elif kind == "bottle":
        horiz = w >= h
        a = uu if horiz else vv
        b = vv if horiz else uu
        img *= (1.15 - 0.5 * np.abs(b - 0.5))[..., None]
        label = (a > 0.22) & (a < 0.52)
        img[label] = (235, 235, 235)
        img[label & (np.abs(b - 0.5) < 0.12)] = col * 0.8
        cap = a > 0.9
        img[cap] = (200, 200, 205) if color not in ("white", "gray") else (60, 60, 60)
    elif kind == "capsule":
        horiz = w >= h
        a = uu if horiz else vv
        b = vv if horiz else uu
        img *= (1.2 - 0.7 * np.abs(b - 0.5))[..., None]
        img[a < 0.28] *= 0.6
        band = (a > 0.45) & (a < 0.75)
        img[band] = 0.3 * img[band] + 0.7 * 235
        img[a > 0.95] = col * 0.4
    elif cls == "notebook":
        img *= _shade(w, h, 0.12)
        spiral_x = 0.07
        n = max(3, h // 10)
        for k in range(n):
            y = int((k + 0.5) * h / n)
            cv2.circle(img, (int(w * spiral_x), y), max(1, min(w, h) // 28), (70, 70, 70), -1)
        cv2.rectangle(img, (int(w * 0.3), int(h * 0.18)), (int(w * 0.85), int(h * 0.36)),
                      (240, 240, 240), -1)
        for yf in (0.24, 0.30):
            cv2.line(img, (int(w * 0.35), int(h * yf)), (int(w * 0.78), int(h * yf)),
                     (120, 120, 120), 1)
    elif cls in ("cloth", "towel", "rag"):
        yy, xx = np.mgrid[0:h, 0:w]
        weave = ((xx % 4 == 0) | (yy % 4 == 0)).astype(np.float32) * 0.1
        ph = rng.uniform(0, 6.28, 3)
        wr = 0.08 * np.sin(xx / max(w, 1) * 9 + ph[0] + 3 * np.sin(yy / max(h, 1) * 4 + ph[1]))
        img *= (1.0 - weave + wr)[..., None].astype(np.float32)
        hem = (uu < 0.04) | (uu > 0.96) | (vv < 0.05) | (vv > 0.95)
        img[hem] *= 0.85
    elif cls in ("cube", "block"):
        e = 0.14
        img *= 1.0
        img[(vv < e) & (vv < uu) & (vv < 1 - uu)] = np.minimum(col * 1.25 + 15, 255)
        img[(uu < e) & (uu <= vv) & (uu < 1 - vv)] = np.minimum(col * 1.12 + 8, 255)
        img[(vv > 1 - e) & (1 - vv < uu) & (1 - vv < 1 - uu)] = col * 0.62
        img[(uu > 1 - e) & (1 - uu <= vv) & (1 - uu < 1 - vv)] = col * 0.75
    elif cls in ("medicine", "pill"):
        img *= _shade(w, h, 0.12)
        band = (vv > 0.3) & (vv < 0.7)
        img[band] = (238, 238, 238)
        cross_c = col if color != "white" else np.array([40, 40, 215], np.float32)
        arm = 0.06
        cross = ((np.abs(uu - 0.5) < arm * h / max(w, 1) * 1.5) & (np.abs(vv - 0.5) < 0.16)) | \
                ((np.abs(vv - 0.5) < arm) & (np.abs(uu - 0.5) < 0.16 * h / max(w, 1) * 1.3))
        img[cross] = cross_c
    elif cls == "can":
        horiz = w >= h
        a = uu if horiz else vv
        b = vv if horiz else uu
        img *= (1.25 - 0.8 * np.abs(b - 0.5))[..., None]
        ends = (a < 0.08) | (a > 0.92)
        img[ends] = np.array([200, 200, 200], np.float32) * (1.2 - 0.6 * np.abs(b - 0.5))[ends,
                                                                                         None]
    elif cls == "sponge":
        img *= _shade(w, h, 0.1)
        pores = rng.random((h, w)) < 0.08
        img[pores] *= 0.75
        strip = (vv > 0.72) if w >= h else (uu > 0.72)
        img[strip] = col * 0.45
    else:
        img *= _shade(w, h, 0.15)
    # a thin darker edge inside the silhouette separates touching objects
    er = cv2.erode(mask.astype(np.uint8), np.ones((3, 3), np.uint8), borderValue=0).astype(bool)
    edge = mask & ~er
    img[edge] *= 0.75
    out = np.clip(img, 0, 255).astype(np.uint8)
    out[~mask] = 0
    out.setflags(write=False)
    return out, mask


def sprite(cls: str, shape: str, color: str, w: int, h: int, *, inverted: bool = False,
           filled: bool = False, seed: int = 0) -> tuple[U8, NDArray[np.bool_]]:
    """An object's picture ``(h, w, 3)`` BGR uint8 and its silhouette ``(h, w)`` bool, for a box
    of ``w x h`` px. ``inverted`` draws a container upside down (covering something), ``filled``
    one that was poured into. Cached and read-only."""
    return _sprite_cached(cls, shape, color, max(int(w), 1), max(int(h), 1), bool(inverted),
                          bool(filled), int(seed))


def table_texture(width: int, height: int, rng: np.random.Generator) -> U8:
    """A pale wooden table top ``(height, width, 3)`` BGR: planks along x with grain, low
    saturation (about 0.15) so saturated objects stand out."""
    y = np.arange(height, dtype=np.float32)[:, None]
    x = np.arange(width, dtype=np.float32)[None, :]
    plank_h = float(rng.uniform(90, 130))
    offset = float(rng.uniform(0, plank_h))
    plank = np.floor((y + offset) / plank_h)
    tone = (rng.normal(0, 6, 64).astype(np.float32))[(plank.astype(int) % 64)]
    ph = rng.uniform(0, 6.28, 4).astype(np.float32)
    grain = (5.0 * np.sin(y * 0.55 + 2.5 * np.sin(x * 0.011 + ph[0]) + ph[1])
             + 3.0 * np.sin(y * 1.7 + x * 0.004 + ph[2])
             + 2.0 * np.sin(x * 0.03 + y * 0.2 + ph[3]))
    fine = rng.normal(0, 2.0, (height, width)).astype(np.float32)
    fine = cast("NDArray[np.float32]", cv2.GaussianBlur(fine, (0, 0), sigmaX=3.0, sigmaY=0.6))
    lum = 172 + tone + grain + fine * 2
    seam = (((y + offset) % plank_h) < 1.5).astype(np.float32)
    lum = lum - 35 * seam
    base = np.array([0.86, 0.95, 1.05], np.float32)  # B, G, R: warm, faintly saturated
    img = lum[..., None] * base[None, None, :]
    return np.clip(img, 0, 255).astype(np.uint8)


@dataclass(frozen=True, slots=True)
class Hand:
    """A person's arm and hand in one frame.

    Attributes
    ----------
    side : ``"left"`` or ``"right"`` arm.
    center : ``(2,)`` palm centre, px.
    shoulder : ``(2,)`` the shoulder, below the image, px.
    """

    side: str
    center: tuple[float, float]
    shoulder: tuple[float, float]


PALM = (24.0, 20.0)  # palm half-length along the arm and half-width, px
ARM_WIDTH = 40.0  # px


def hand_polygons(hand: Hand) -> list[NDArray[np.int32]]:
    """Polygons ``(N, 2)`` int32 px of the arm, palm, fingers and thumb (drawing and masks use
    the same ones)."""
    c = np.array(hand.center, np.float64)
    s = np.array(hand.shoulder, np.float64)
    d = c - s
    n = float(np.hypot(*d)) or 1.0
    d /= n
    p = np.array([-d[1], d[0]])
    wrist = c - d * PALM[0] * 0.9
    arm = np.array([s + p * ARM_WIDTH * 0.6, wrist + p * ARM_WIDTH * 0.45,
                    wrist - p * ARM_WIDTH * 0.45, s - p * ARM_WIDTH * 0.6])
    ang = float(np.degrees(np.arctan2(d[1], d[0])))
    palm = cv2.ellipse2Poly((int(round(c[0])), int(round(c[1]))),
                            (int(PALM[0]), int(PALM[1])), int(round(ang)), 0, 360, 15)
    polys = [np.round(arm).astype(np.int32), cast("NDArray[np.int32]", palm).astype(np.int32)]
    for k, off in enumerate((-0.72, -0.25, 0.22, 0.66)):
        base = c + d * PALM[0] * 0.7 + p * PALM[1] * off
        length = (14, 17, 16, 12)[k]
        tip = base + d * length
        polys.append(np.round(np.array([base + p * 4, tip + p * 3.5, tip - p * 3.5,
                                        base - p * 4])).astype(np.int32))
    side = 1.0 if hand.side == "left" else -1.0
    tb = c + p * PALM[1] * 0.8 * side
    tt = tb + (d * 0.6 + p * side * 0.8) * 16
    polys.append(np.round(np.array([tb + d * 5, tt + d * 3, tt - d * 3, tb - d * 5]))
                 .astype(np.int32))
    return polys


def hand_mask_into(mask: NDArray[np.uint8], hand: Hand, origin: tuple[int, int]) -> None:
    """Rasterise ``hand`` into ``mask`` (set to 1), whose pixel (0, 0) is image pixel
    ``origin = (x0, y0)``."""
    cv2.fillPoly(mask, hand_polygons(hand), 1, offset=(-origin[0], -origin[1]))


def draw_hands(frame: U8, hands: tuple[Hand, ...]) -> None:
    """Draw arms and hands, skin-coloured with a little shading, in place."""
    for hand in hands:
        polys = hand_polygons(hand)
        arm_col = tuple(int(v * 0.93) for v in SKIN)
        cv2.fillPoly(frame, [polys[0]], arm_col, lineType=cv2.LINE_8)
        cv2.fillPoly(frame, polys[1:], SKIN, lineType=cv2.LINE_8)
        edge = tuple(int(v * 0.88) for v in SKIN)
        for poly in polys[2:6]:
            cv2.polylines(frame, [poly], True, edge, 1, cv2.LINE_AA)
