"""Colour names a person would use, and a fixed-length appearance vector, from object pixels."""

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


def pixel_color_ids(hsv: NDArray[np.uint8]) -> NDArray[np.int64]:
    """Colour class per pixel, (N, 3) OpenCV HSV (H in [0, 180)) -> (N,) index into COLOR_NAMES.

    Achromatic first (saturation below 70 of 255, below 90 when value is over 170, or value below 50): black under V 60, white over
    V 170, grey between. Chromatic by hue (OpenCV degrees / 2): red < 8 or >= 165, orange < 20
    (brown when V < 150), yellow < 34, green < 85, blue < 130, purple < 150, pink < 165; light,
    weakly saturated reds are pink.
    """
    h = hsv[:, 0].astype(np.int64)
    s = hsv[:, 1].astype(np.int64)
    v = hsv[:, 2].astype(np.int64)
    out = np.empty(len(h), dtype=np.int64)
    achrom = (s < 70) | (v < 50) | ((v > 170) & (s < 90))
    out[achrom & (v < 60)] = 2
    out[achrom & (v >= 60) & (v <= 170)] = 1
    out[achrom & (v > 170)] = 0
    c = ~achrom
    hue = np.select([(h < 8) | (h >= 165), h < 20, h < 34, h < 85, h < 130, h < 150],
                    [3, 4, 5, 6, 7, 8], default=9)
    hue = np.where((hue == 4) & (v < 150), 10, hue)
    hue = np.where((hue == 3) & (s < 150) & (v > 170), 9, hue)
    out[c] = hue[c]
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
    hsv = cast("NDArray[np.uint8]", cv2.cvtColor(bgr_pixels.reshape(-1, 1, 3).astype(np.uint8),
                                  cv2.COLOR_BGR2HSV))
    ids = pixel_color_ids(hsv.reshape(-1, 3))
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
