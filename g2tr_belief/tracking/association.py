"""Hypothesise and associate: pair costs between tracks and detections, gated optimal assignment.

Pure functions over arrays. Rows are tracks (N), columns are detections (M). The tracker's cost
of giving detection ``j`` to track ``i`` is a sum of these terms, each in nats (see
:mod:`g2tr_belief.tracking.tracker`): the Gaussian box term ``0.5 (d2_ij + log |S_i|)`` from
:func:`mahalanobis_sq`, the class term :func:`label_nll` and the appearance term
:func:`cosine_distance` (times a weight).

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

import math

import numpy as np
from numpy.typing import ArrayLike, NDArray
from scipy.optimize import linear_sum_assignment
from scipy.special import logsumexp

from ..geometry import box_iou, box_iou_inclusive, iou_matrix  # re-exported: the old home

__all__ = ["box_iou", "box_iou_inclusive", "iou_matrix", "mahalanobis_sq", "class_logp",
           "label_nll", "cosine_distance", "associate", "logsumexp_rows"]

FloatArray = NDArray[np.float64]
IntArray = NDArray[np.int64]


def mahalanobis_sq(x: FloatArray, S_inv: FloatArray, z: FloatArray) -> FloatArray:
    """Squared Mahalanobis distance of every detection from every track's predicted box.

    Parameters
    ----------
    x : ndarray, shape (N, >=4)
        Predicted track states; ``[cx, cy, w, h]`` is read off the first four entries.
    S_inv : ndarray, shape (N, 4, 4)
        Inverse innovation covariances (:func:`~g2tr_belief.tracking.kalman.innovation_cov`).
    z : ndarray, shape (M, 4)
        Detections ``[cx, cy, w, h]`` px.

    Returns
    -------
    ndarray, shape (N, M)
        ``(z_j - H x_i)^T S_i^-1 (z_j - H x_i)``.
    """
    y = z[None, :, :] - x[:, None, :4]  # (N, M, 4)
    d2 = np.matmul(y, S_inv)
    d2 *= y
    return d2.sum(axis=2)  # type: ignore[no-any-return]


def class_logp(counts: FloatArray, beta: float) -> FloatArray:
    """Log-posterior over the labels of each track from its label counts, shape (N, L).

    ``counts`` (N, L): labelled detections per (track, label). Each label is right with
    probability ``a`` and otherwise one of ``k`` others, so under a uniform prior
    ``log p(class = l) = beta * counts_l - logsumexp``, ``beta = log(a k / (1 - a))``.
    """
    logp = counts * beta
    logp -= logsumexp_rows(logp)
    return logp


def logsumexp_rows(a: FloatArray) -> FloatArray:
    """``scipy.special.logsumexp(a, axis=1, keepdims=True)`` for a finite (N, L) array, bit for
    bit (the same steps: the maxima taken out of the sum, ``log1p`` of the rest over their
    count), without its array-API dispatch, which costs more than the sum at tracker sizes.
    Falls back to scipy for an empty or non-finite input."""
    if a.size == 0 or not np.isfinite(a).all():
        return logsumexp(a, axis=1, keepdims=True)  # type: ignore[no-any-return]
    a_max = a.max(axis=1, keepdims=True)
    top = a == a_max
    m = top.sum(axis=1, keepdims=True, dtype=np.float64)
    e = a - a_max
    e[top] = -np.inf
    np.exp(e, out=e)
    s = e.sum(axis=1, keepdims=True)
    s /= m
    return np.log1p(s) + np.log(m) + a_max  # type: ignore[no-any-return]


def label_nll(logp: FloatArray, labels: IntArray, accuracy: float, p_wrong: float) -> FloatArray:
    """``-log p(label_j | track i)``, shape (N, M).

    ``logp`` (N, L) from :func:`class_logp`; ``labels`` (M,) label indices; a label is the
    object's class with probability ``accuracy``, a given other class with ``p_wrong``.
    """
    pl = np.exp(logp[:, labels])  # p(class = label_j | track i)
    return -np.log(pl * accuracy + (1.0 - pl) * p_wrong)  # type: ignore[no-any-return]


def cosine_distance(a: FloatArray, b: FloatArray) -> FloatArray:
    """``1 - a_i . b_j`` for unit rows ``a`` (N, K) and ``b`` (M, K), shape (N, M)."""
    return 1.0 - a @ b.T  # type: ignore[no-any-return]


def associate(cost: ArrayLike, max_cost: float) -> tuple[IntArray, IntArray]:
    """Gated minimum-cost assignment of rows (tracks) to columns (detections).

    Parameters
    ----------
    cost : array_like, shape (N, M)
        Pair costs; ``inf`` or anything ``>= max_cost`` marks a pair that must not match. Not
        modified.
    max_cost : float
        The gate (see the module docstring for what it means in the optimisation).

    Returns
    -------
    rows, cols : ndarray of int64, shape (K,)
        Matched pairs, sorted by row, every one with ``cost < max_cost``.
    """
    if not math.isfinite(max_cost):
        raise ValueError(f"associate: field 'max_cost': must be finite, got {max_cost}")
    c = np.minimum(cost, max_cost)
    if c.ndim != 2:
        raise ValueError(f"associate: field 'cost': expected shape (N, M), got {c.shape}")
    if c.size == 0:
        return np.empty(0, dtype=np.int64), np.empty(0, dtype=np.int64)
    try:
        r, col = linear_sum_assignment(c)
    except ValueError as e:  # NaN or -inf
        raise ValueError(f"associate: field 'cost': {e}") from None
    keep = c[r, col] < max_cost
    if not keep.all():
        r, col = r[keep], col[keep]
    return r, col
