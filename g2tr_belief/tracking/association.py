"""Data association: box overlap, Gaussian detection costs and gated optimal assignment.

Pure functions over arrays. Rows are tracks (N), columns are detections (M).

Gating in :func:`associate`
---------------------------
Costs at or above ``max_cost`` are clipped to ``max_cost`` before
``scipy.optimize.linear_sum_assignment``, and assigned pairs at ``max_cost`` are dropped. A
full rectangular assignment has exactly ``min(N, M)`` pairs, so its total is
``min(N, M) * max_cost + sum over kept pairs of (cost - max_cost)``: the solver therefore finds the
matching that maximises ``sum (max_cost - cost)`` over pairs under the gate, i.e. ``max_cost`` is the
price of leaving a pair unmatched (for a negative log-likelihood cost, the log-likelihood of the
"clutter / not detected" explanation). A pair over the gate never matches.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
from numpy.typing import ArrayLike, NDArray
from scipy.optimize import linear_sum_assignment

from ..geometry import box_iou, box_iou_inclusive, iou_matrix  # re-exported: the old home

__all__ = ["box_iou", "box_iou_inclusive", "iou_matrix", "mahalanobis_sq", "nll_cost", "associate", "gated_assignment"]

FloatArray = NDArray[np.float64]
IntArray = NDArray[np.int64]

_LOG_2PI = float(np.log(2.0 * np.pi))


def mahalanobis_sq(
    x: ArrayLike, P: ArrayLike, H: ArrayLike, R: ArrayLike, z: ArrayLike
) -> tuple[FloatArray, FloatArray]:
    """Squared Mahalanobis distance of every detection from every track's predicted measurement.

    Parameters
    ----------
    x : array_like, shape (N, n)
        Predicted track states.
    P : array_like, shape (N, n, n)
        Predicted track covariances.
    H : array_like, shape (m, n)
        Measurement matrix.
    R : array_like, shape (m, m) or (N, m, m)
        Measurement noise, shared or per track.
    z : array_like, shape (M, m)
        Detections in measurement space.

    Returns
    -------
    d2 : ndarray, shape (N, M)
        ``(z_j - H x_i)^T S_i^-1 (z_j - H x_i)`` with ``S_i = H P_i H^T + R_i``.
    logdet : ndarray, shape (N,)
        ``log |S_i|``.
    """
    x = np.asarray(x, dtype=np.float64)
    P = np.asarray(P, dtype=np.float64)
    H = np.asarray(H, dtype=np.float64)
    R = np.asarray(R, dtype=np.float64)
    z = np.asarray(z, dtype=np.float64)
    if x.ndim != 2 or P.ndim != 3 or z.ndim != 2:
        raise ValueError(
            f"mahalanobis_sq: expected x (N, n), P (N, n, n), z (M, m); got {x.shape}, {P.shape}, {z.shape}"
        )
    S = H @ P @ H.T + R
    S = 0.5 * (S + np.swapaxes(S, -1, -2))
    L = np.linalg.cholesky(S)  # (N, m, m)
    y = z[None, :, :] - (x @ H.T)[:, None, :]  # (N, M, m)
    # Solve L w = y for every (track, detection): stack detections as right-hand sides.
    w = np.linalg.solve(L, np.swapaxes(y, -1, -2))  # (N, m, M)
    d2 = np.sum(w * w, axis=-2)
    logdet = 2.0 * np.sum(np.log(np.diagonal(L, axis1=-2, axis2=-1)), axis=-1)
    return d2, logdet


def nll_cost(x: ArrayLike, P: ArrayLike, H: ArrayLike, R: ArrayLike, z: ArrayLike) -> FloatArray:
    """Gaussian negative log-likelihood of every detection under every track.

    Parameters are as in :func:`mahalanobis_sq`.

    Returns
    -------
    ndarray, shape (N, M)
        ``-log N(z_j; H x_i, H P_i H^T + R_i)`` in nats.
    """
    d2, logdet = mahalanobis_sq(x, P, H, R, z)
    m = np.asarray(z).shape[-1]
    return 0.5 * (d2 + logdet[:, None] + m * _LOG_2PI)


def gated_assignment(cost: FloatArray, max_cost: float) -> tuple[IntArray, IntArray]:
    """The core of :func:`associate` without validation: matched ``(rows, cols)``, rows sorted.

    ``cost`` (N, M) float64 with N, M >= 1 is clipped at ``max_cost`` in place.
    """
    np.minimum(cost, max_cost, out=cost)
    r, c = linear_sum_assignment(cost)
    keep = cost[r, c] < max_cost
    if not keep.all():
        r, c = r[keep], c[keep]
    return r, c


def associate(cost: ArrayLike, max_cost: float) -> tuple[IntArray, IntArray, IntArray]:
    """Gated minimum-cost assignment of rows (tracks) to columns (detections).

    Parameters
    ----------
    cost : array_like, shape (N, M)
        Pair costs; ``inf`` or anything ``>= max_cost`` marks a pair that must not match.
    max_cost : float
        The gate (see the module docstring for what it means in the optimisation).

    Returns
    -------
    matches : ndarray of int64, shape (K, 2)
        ``(row, col)`` pairs, sorted by row, every one with ``cost < max_cost``.
    unmatched_rows : ndarray of int64, shape (N - K,)
    unmatched_cols : ndarray of int64, shape (M - K,)

    """
    c = np.asarray(cost, dtype=np.float64)
    if c.ndim != 2:
        raise ValueError(f"associate: field 'cost': expected shape (N, M), got {c.shape}")
    if np.isnan(c).any():
        raise ValueError("associate: field 'cost': contains NaN")
    if not np.isfinite(max_cost):
        raise ValueError(f"associate: field 'max_cost': must be finite, got {max_cost}")
    n, m = c.shape
    empty = np.empty((0, 2), dtype=np.int64)
    if n == 0 or m == 0:
        return empty, np.arange(n, dtype=np.int64), np.arange(m, dtype=np.int64)
    r, col = gated_assignment(c.copy(), max_cost)
    matches = np.stack([r, col], axis=1).astype(np.int64)
    um_r = np.ones(n, dtype=bool)
    um_r[matches[:, 0]] = False
    um_c = np.ones(m, dtype=bool)
    um_c[matches[:, 1]] = False
    return matches, np.flatnonzero(um_r).astype(np.int64), np.flatnonzero(um_c).astype(np.int64)
