"""Colour names a person would use (from CIELAB, a perceptual colour space), and a fixed-length
appearance vector, from object pixels."""

from __future__ import annotations

from typing import cast

import cv2
import numpy as np
from numpy.typing import NDArray

__all__ = ["COLOR_NAMES", "color_names", "pixel_color_ids", "appearance", "APPEARANCE_BINS"]

#: Names in the order of :func:`pixel_color_ids`.
COLOR_NAMES: tuple[str, ...] = ("white", "grey", "black", "red", "orange", "yellow", "green",
                                "blue", "purple", "pink", "brown")
#: Hue bins x saturation bins of :func:`appearance`.
APPEARANCE_BINS: tuple[int, int] = (12, 4)


#: Chromatic prototypes (sRGB) of the names 3.. of COLOR_NAMES; a pixel takes the name of the
#: nearest one in CIELAB (lightness at half weight), so names follow perceived colour, not the
#: camera's RGB axes.
_PROTOTYPES_RGB: tuple[tuple[int, int, int], ...] = (
    (200, 35, 35),    # red
    (235, 125, 25),   # orange
    (230, 205, 40),   # yellow
    (50, 160, 60),    # green
    (35, 90, 200),    # blue
    (120, 50, 160),   # purple
    (235, 130, 175),  # pink
    (125, 75, 35),    # brown
)
#: CIELAB chroma under which a pixel is achromatic (white, grey, black), and the lightness
#: bounds between black, grey and white.
ACHROMATIC_CHROMA = 12.0
BLACK_L, WHITE_L = 28.0, 78.0


def _lab(bgr_pixels: NDArray[np.uint8]) -> NDArray[np.float32]:
    """(N, 3) BGR uint8 -> (N, 3) CIELAB (L in 0..100, a and b signed)."""
    f = bgr_pixels.reshape(-1, 1, 3).astype(np.float32) / 255.0
    return cast("NDArray[np.float32]", cv2.cvtColor(f, cv2.COLOR_BGR2LAB).reshape(-1, 3))


_PROTO_LAB = _lab(np.array([[b, g, r] for r, g, b in _PROTOTYPES_RGB], dtype=np.uint8))


def pixel_color_ids(bgr_pixels: NDArray[np.uint8]) -> NDArray[np.int64]:
    """Colour class per pixel, (N, 3) BGR uint8 -> (N,) index into COLOR_NAMES, in CIELAB.

    Achromatic when the chroma ``C* = hypot(a*, b*)`` is under :data:`ACHROMATIC_CHROMA` (under
    twice that when ``L* < 20``, where the camera's noise is mostly chroma): black under
    :data:`BLACK_L`, white over :data:`WHITE_L`, grey between. Otherwise the nearest chromatic
    prototype (:data:`_PROTOTYPES_RGB`) by the distance over ``(L*/2, a*, b*)``.
    """
    lab = _lab(bgr_pixels)
    L, a, b = lab[:, 0], lab[:, 1], lab[:, 2]
    c = np.hypot(a, b)
    achrom = (c < ACHROMATIC_CHROMA) | ((L < 20.0) & (c < 2 * ACHROMATIC_CHROMA))
    w = np.array([0.5, 1.0, 1.0], dtype=np.float32)
    d = (((lab[:, None, :] - _PROTO_LAB[None, :, :]) * w) ** 2).sum(axis=2)
    out = 3 + np.argmin(d, axis=1).astype(np.int64)
    out[achrom & (L < BLACK_L)] = 2
    out[achrom & (L >= BLACK_L) & (L <= WHITE_L)] = 1
    out[achrom & (L > WHITE_L)] = 0
    return out


def color_names(bgr_pixels: NDArray[np.uint8], *, min_share: float = 0.2,
                max_names: int = 2) -> list[str]:
    """Colour names of a set of pixels (N, 3) BGR, most frequent first.

    A name is listed when at least ``min_share`` of the pixels have it; the most frequent name is
    always listed. Pixels of an achromatic class are counted at half weight when a chromatic class
    is present, since rims, labels and highlights are white or grey on most coloured things.
    """
    if len(bgr_pixels) == 0:
        return []
    ids = pixel_color_ids(np.asarray(bgr_pixels, dtype=np.uint8).reshape(-1, 3))
    counts = np.bincount(ids, minlength=len(COLOR_NAMES)).astype(np.float64)
    chromatic = counts[3:].sum()
    if chromatic > 0.15 * counts.sum():
        counts[:3] *= 0.5
    share = counts / counts.sum()
    order = np.argsort(-share, kind="stable")
    names = [COLOR_NAMES[order[0]]]
    for k in order[1:max_names]:
        if share[k] >= min_share:
            names.append(COLOR_NAMES[k])
    return names


def appearance(bgr_pixels: NDArray[np.uint8]) -> NDArray[np.float64]:
    """Appearance vector, length 12*4 + 3 = 51, of pixels (N, 3) BGR.

    The joint hue x saturation histogram (12 hue bins, 4 saturation bins) of the chromatic pixels
    followed by 3 bins (black, grey, white) of the achromatic ones; L1-normalised (sums to 1;
    all zeros for no pixels). Compare two vectors with the Bhattacharyya coefficient
    ``sum(sqrt(p * q))``.
    """
    nh, ns = APPEARANCE_BINS
    out = np.zeros(nh * ns + 3)
    if len(bgr_pixels) == 0:
        return out
    hsv = cv2.cvtColor(bgr_pixels.reshape(-1, 1, 3).astype(np.uint8),
                       cv2.COLOR_BGR2HSV).reshape(-1, 3).astype(np.int64)
    ach = (hsv[:, 1] < 70) | (hsv[:, 2] < 50) | ((hsv[:, 2] > 170) & (hsv[:, 1] < 90))
    hb = np.minimum(hsv[:, 0] * nh // 180, nh - 1)
    sb = np.minimum((hsv[:, 1] - 70).clip(0) * ns // 186, ns - 1)
    chrom = np.bincount((hb * ns + sb)[~ach], minlength=nh * ns)
    v = hsv[ach, 2]
    out[: nh * ns] = chrom
    out[nh * ns:] = [(v < 60).sum(), ((v >= 60) & (v <= 170)).sum(), (v > 170).sum()]
    return out / out.sum()
