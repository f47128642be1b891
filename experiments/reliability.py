"""Calibration measures shared by every study: the expected calibration error and its bins.

One definition for Table 1, the real clips and the plural sets: ``n_bins`` equal-width bins of
``p`` in [0, 1], bin ``min(floor(p * n_bins), n_bins - 1)`` (the last bin closed), and the ECE
the item-weighted mean of ``|accuracy - mean p|`` over the bins that hold items.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import numpy as np

__all__ = ["bin_index", "ece", "reliability_bins"]


def bin_index(p: np.ndarray, n_bins: int = 10) -> np.ndarray:
    """The bin of each ``p``: ``min(floor(p * n_bins), n_bins - 1)``."""
    return np.minimum((np.asarray(p, dtype=np.float64) * n_bins).astype(int), n_bins - 1)


def ece(ps: Sequence[float] | np.ndarray, right: Sequence[bool] | np.ndarray,
        n_bins: int = 10) -> float:
    """Expected calibration error (0 for no items)."""
    p = np.asarray(ps, dtype=np.float64)
    r = np.asarray(right, dtype=np.float64)
    if len(p) == 0:
        return 0.0
    b = bin_index(p, n_bins)
    tot = 0.0
    for k in range(n_bins):
        sel = b == k
        if sel.any():
            tot += sel.sum() * abs(r[sel].mean() - p[sel].mean())
    return float(tot / len(p))


def reliability_bins(ps: Sequence[float] | np.ndarray, right: Sequence[bool] | np.ndarray,
                     n_bins: int = 10) -> list[dict[str, Any]]:
    """Per bin that holds items: its edges, items, mean ``p`` and accuracy."""
    p = np.asarray(ps, dtype=np.float64)
    r = np.asarray(right, dtype=np.float64)
    b = bin_index(p, n_bins)
    out = []
    for k in range(n_bins):
        sel = b == k
        if sel.any():
            out.append({"p_lo": round(k / n_bins, 1), "p_hi": round((k + 1) / n_bins, 1),
                        "n": int(sel.sum()), "mean_p": round(float(p[sel].mean()), 3),
                        "accuracy": round(float(r[sel].mean()), 3)})
    return out
