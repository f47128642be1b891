"""Box geometry: the one place that computes centres, sizes, areas, overlaps and gaps.

Boxes are ``[x1, y1, x2, y2]`` in pixels (``x2 > x1``, ``y2 > y1`` for a proper box). Functions
named in the plural take arrays of shape ``(N, 4)`` (or ``(..., 4)``) and return one value per
box; the others take two single boxes of shape ``(4,)``. Every module of the engine, the models
and the experiments uses these rather than its own copy.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
from numpy.typing import ArrayLike, NDArray

__all__ = [
    "BoxLike",
    "box_area",
    "box_centre",
    "box_gap",
    "box_iou",
    "box_iou_inclusive",
    "iou_matrix",
    "mask_boxes",
    "overlap_fraction",
    "overlap_fractions",
    "box_size",
]

FloatArray = NDArray[np.float64]


def box_centre(b: ArrayLike) -> NDArray[np.float64]:
    """Centres ``(..., 2)`` of boxes ``(..., 4)`` (an array, or one box as a list/tuple), px."""
    b = np.asarray(b, dtype=np.float64)
    return np.stack([(b[..., 0] + b[..., 2]) / 2, (b[..., 1] + b[..., 3]) / 2], axis=-1)


def box_size(b: ArrayLike) -> NDArray[np.float64]:
    """Sizes ``(..., 2)`` (w, h) of boxes ``(..., 4)``, at least 1e-3 px (a filtered box of a
    tiny detection can cross over)."""
    b = np.asarray(b, dtype=np.float64)
    return np.maximum(np.stack([b[..., 2] - b[..., 0], b[..., 3] - b[..., 1]], axis=-1), 1e-3)


def box_area(b: NDArray[np.float64]) -> NDArray[np.float64]:
    """Areas ``(...)`` of boxes ``(..., 4)``, px^2 (not floored: an inverted box is negative)."""
    return (b[..., 2] - b[..., 0]) * (b[..., 3] - b[..., 1])


def overlap_fraction(a: NDArray[np.float64], b: NDArray[np.float64]) -> float:
    """Area of ``a`` inside ``b`` over the area of ``a`` (boxes (4,))."""
    iw = min(a[2], b[2]) - max(a[0], b[0])
    ih = min(a[3], b[3]) - max(a[1], b[1])
    if iw <= 0 or ih <= 0:
        return 0.0
    return float(iw * ih / max((a[2] - a[0]) * (a[3] - a[1]), 1e-9))


def overlap_fractions(a: NDArray[np.float64], b: NDArray[np.float64]) -> NDArray[np.float64]:
    """:func:`overlap_fraction` of box ``a`` (4,) in each of the boxes ``b`` (N, 4), shape (N,)
    (the same arithmetic, so the same numbers)."""
    iw = np.minimum(a[2], b[:, 2]) - np.maximum(a[0], b[:, 0])
    ih = np.minimum(a[3], b[:, 3]) - np.maximum(a[1], b[:, 1])
    out = np.zeros(len(b))
    ok = (iw > 0) & (ih > 0)
    out[ok] = iw[ok] * ih[ok] / max((a[2] - a[0]) * (a[3] - a[1]), 1e-9)
    return out


def box_gap(a: NDArray[np.float64], b: NDArray[np.float64]) -> float:
    """Distance between two boxes' edges (0 when they touch or overlap), px."""
    dx = max(a[0] - b[2], b[0] - a[2], 0.0)
    dy = max(a[1] - b[3], b[1] - a[3], 0.0)
    return float(np.hypot(dx, dy))


BoxLike = Sequence[float] | NDArray[np.float64]


def iou_matrix(a: ArrayLike, b: ArrayLike) -> FloatArray:
    """Intersection over union of every box in ``a`` with every box in ``b``.

    Parameters
    ----------
    a : array_like, shape (N, 4)
        Boxes ``[x1, y1, x2, y2]`` in px.
    b : array_like, shape (M, 4)
        Boxes ``[x1, y1, x2, y2]`` in px.

    Returns
    -------
    ndarray, shape (N, M)
        IoU in [0, 1]; 0 where the union is empty (two degenerate boxes).
    """
    a = np.asarray(a, dtype=np.float64).reshape(-1, 4)
    b = np.asarray(b, dtype=np.float64).reshape(-1, 4)
    iw = np.minimum(a[:, None, 2], b[None, :, 2]) - np.maximum(a[:, None, 0], b[None, :, 0])
    ih = np.minimum(a[:, None, 3], b[None, :, 3]) - np.maximum(a[:, None, 1], b[None, :, 1])
    inter = np.clip(iw, 0.0, None) * np.clip(ih, 0.0, None)
    area_a = (a[:, 2] - a[:, 0]) * (a[:, 3] - a[:, 1])
    area_b = (b[:, 2] - b[:, 0]) * (b[:, 3] - b[:, 1])
    union = area_a[:, None] + area_b[None, :] - inter
    out = np.zeros_like(inter)
    np.divide(inter, union, out=out, where=union > 0)
    return out


def box_iou(a: BoxLike | None, b: BoxLike | None, *, inclusive: bool = False) -> float:
    """IoU of two boxes ``[x1, y1, x2, y2]`` (0 when either is ``None`` or the union is empty).

    ``inclusive=True`` counts pixels as the G2TR authors' scorer does: a box spans
    ``x2 - x1 + 1`` pixels (their ``bb_intersection_over_union``).
    """
    if a is None or b is None:
        return 0.0
    e = 1.0 if inclusive else 0.0
    iw = min(float(a[2]), float(b[2])) - max(float(a[0]), float(b[0])) + e
    ih = min(float(a[3]), float(b[3])) - max(float(a[1]), float(b[1])) + e
    if iw <= 0 or ih <= 0:
        return 0.0
    inter = iw * ih
    union = (float(a[2]) - float(a[0]) + e) * (float(a[3]) - float(a[1]) + e) + \
        (float(b[2]) - float(b[0]) + e) * (float(b[3]) - float(b[1]) + e) - inter
    return inter / union if union > 0 else 0.0


def box_iou_inclusive(a: BoxLike | None, b: BoxLike | None) -> float:
    """:func:`box_iou` with the pixel-inclusive convention of the paper's scorer."""
    return box_iou(a, b, inclusive=True)


def mask_boxes(masks: ArrayLike) -> FloatArray:
    """The tight box of every mask, its pixels' outer edges: ``[x_min, y_min, x_max + 1, y_max + 1]``.

    Parameters
    ----------
    masks : array_like of bool, shape (N, H, W)
        One mask per object; pixel ``(row y, column x)`` covers ``[x, x + 1) x [y, y + 1)``.

    Returns
    -------
    ndarray, shape (N, 4)
        Boxes in px (supervision's ``mask_to_xyxy(..., "exclusive")``, as floats), so that a
        one-pixel mask has a box of area 1; NaN rows for empty masks.
    """
    m = np.asarray(masks, dtype=bool)
    if m.ndim != 3:
        raise ValueError(f"masks: expected shape (N, H, W), got {m.shape}")
    n, h, w = m.shape
    out = np.full((n, 4), np.nan)
    if n == 0 or h == 0 or w == 0:
        return out
    rows: NDArray[np.bool_] = np.asarray(m.any(axis=2))  # (N, H)
    cols: NDArray[np.bool_] = np.asarray(m.any(axis=1))  # (N, W)
    some = rows.any(axis=1)
    out[some, 0] = cols[some].argmax(axis=1)
    out[some, 1] = rows[some].argmax(axis=1)
    out[some, 2] = w - cols[some, ::-1].argmax(axis=1)
    out[some, 3] = h - rows[some, ::-1].argmax(axis=1)
    return out
