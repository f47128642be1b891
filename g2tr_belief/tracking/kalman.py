"""Linear-Gaussian (Kalman) filtering and smoothing as pure, batched functions.

Every function takes means ``x`` of shape ``(..., n)`` and covariances ``P`` of shape
``(..., n, n)`` in float64 and broadcasts over the leading (batch) dimensions, so one call
predicts or updates every track of a frame at once. Model matrices ``F``, ``Q``, ``H``, ``R`` may
be shared ``(n, n)`` or per batch element ``(..., n, n)``. Nothing is mutated; new arrays are
returned.

Why our own functions and not filterpy
--------------------------------------
filterpy's ``KalmanFilter`` is one object per track holding ``(n, 1)`` column vectors: updating
ten tracks is ten Python method calls, each doing a dozen small ``numpy`` calls, which alone
costs more than the whole per-frame budget of the tracker (200 us at 5,000 frames per second).
Its free functions (``filterpy.kalman.predict``/``update``) are not batched either. The algebra
is a few lines, so we write it batched here and use filterpy in the tests as the reference
implementation (same inputs, agreement to 1e-10).

Covariance update
-----------------
:func:`update` uses the Joseph form ``P+ = (I - K H) P (I - K H)^T + K R K^T`` and then
symmetrises ``P+ = (P+ + P+^T) / 2``. The short form ``(I - K H) P`` loses symmetry and positive
definiteness through rounding over long streams (an hour at 10 fps is 36,000 updates); the
Joseph form is a sum of two positive semi-definite terms, so it stays SPD to rounding.

State and noise parametrisation (``cv_model``)
----------------------------------------------
The box state is ``[cx, cy, w, h, vcx, vcy, vw, vh]``: centre and size in pixels and their
velocities in pixels per frame. Motion is constant velocity driven by white acceleration noise
held constant over each step (the discrete white-noise-acceleration model): for each of the four
box coordinates with acceleration standard deviation ``q`` (px / frame^2)::

    F_i = [[1, dt], [0, 1]],     Q_i = q^2 [[dt^4 / 4, dt^3 / 2], [dt^3 / 2, dt^2]].

With ``scale`` given, ``q`` is read as a fraction of the object's size ``s`` (px), i.e. the
acceleration standard deviation is ``q * s``. This is the choice ByteTrack/DeepSORT make (they
scale by the box height): an object twice as big on screen is nearer the camera, so the same
physical motion moves it twice as many pixels, and a detector's box error also grows with box
size. One absolute pixel noise would gate too tightly for big objects and too loosely for small
ones. We scale by ``s = sqrt(w h)`` (the geometric mean side), which does not single out
height for objects lying flat on a table.
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np
from numpy.typing import ArrayLike, NDArray

__all__ = [
    "predict",
    "update",
    "cv_model",
    "measurement_cov",
    "box_to_z",
    "z_to_box",
    "rts_smooth",
    "CVModel",
    "STATE_DIM",
    "MEAS_DIM",
]

FloatArray = NDArray[np.float64]

STATE_DIM = 8
"""Length of the box state ``[cx, cy, w, h, vcx, vcy, vw, vh]``."""
MEAS_DIM = 4
"""Length of a box measurement ``[cx, cy, w, h]``."""

_LOG_2PI = float(np.log(2.0 * np.pi))


def _mT(a: FloatArray) -> FloatArray:
    """Transpose of the last two axes."""
    return np.swapaxes(a, -1, -2)


def predict(x: ArrayLike, P: ArrayLike, F: ArrayLike, Q: ArrayLike) -> tuple[FloatArray, FloatArray]:
    """Kalman prediction ``x- = F x``, ``P- = F P F^T + Q``.

    Parameters
    ----------
    x : array_like, shape (..., n)
        State means.
    P : array_like, shape (..., n, n)
        State covariances.
    F : array_like, shape (n, n) or (..., n, n)
        Transition matrix (per step).
    Q : array_like, shape (n, n) or (..., n, n)
        Process-noise covariance added per step.

    Returns
    -------
    x_pred : ndarray, shape (..., n)
    P_pred : ndarray, shape (..., n, n)
    """
    x = np.asarray(x, dtype=np.float64)
    P = np.asarray(P, dtype=np.float64)
    F = np.asarray(F, dtype=np.float64)
    Q = np.asarray(Q, dtype=np.float64)
    x_pred = (F @ x[..., None])[..., 0]
    P_pred = F @ P @ _mT(F) + Q
    return x_pred, 0.5 * (P_pred + _mT(P_pred))


def update(
    x: ArrayLike, P: ArrayLike, z: ArrayLike, H: ArrayLike, R: ArrayLike
) -> tuple[FloatArray, FloatArray, FloatArray]:
    """Kalman measurement update with the Joseph-form covariance.

    Parameters
    ----------
    x : array_like, shape (..., n)
        Predicted state means.
    P : array_like, shape (..., n, n)
        Predicted state covariances (symmetric positive definite).
    z : array_like, shape (..., m)
        Measurements.
    H : array_like, shape (m, n) or (..., m, n)
        Measurement matrix.
    R : array_like, shape (m, m) or (..., m, m)
        Measurement-noise covariance.

    Returns
    -------
    x_post : ndarray, shape (..., n)
    P_post : ndarray, shape (..., n, n)
        ``(I - K H) P (I - K H)^T + K R K^T``, symmetrised.
    log_likelihood : ndarray, shape (...)
        ``log N(z; H x, H P H^T + R)`` in nats.
    """
    x = np.asarray(x, dtype=np.float64)
    P = np.asarray(P, dtype=np.float64)
    z = np.asarray(z, dtype=np.float64)
    H = np.asarray(H, dtype=np.float64)
    R = np.asarray(R, dtype=np.float64)
    n = x.shape[-1]
    m = z.shape[-1]
    y = z - (H @ x[..., None])[..., 0]
    PHt = P @ _mT(H)
    S = H @ PHt + R
    S = 0.5 * (S + _mT(S))
    L = np.linalg.cholesky(S)
    # K = P H^T S^-1, solved rather than inverted: K^T = S^-1 (H P).
    K = _mT(np.linalg.solve(S, _mT(PHt)))
    x_post = x + (K @ y[..., None])[..., 0]
    A = np.eye(n) - K @ H
    P_post = A @ P @ _mT(A) + K @ R @ _mT(K)
    P_post = 0.5 * (P_post + _mT(P_post))
    # log N(y; 0, S) from the Cholesky factor: |S| = prod(diag L)^2, y^T S^-1 y = |L^-1 y|^2.
    w = np.linalg.solve(L, y[..., None])[..., 0]
    maha = np.sum(w * w, axis=-1)
    logdet = 2.0 * np.sum(np.log(np.diagonal(L, axis1=-2, axis2=-1)), axis=-1)
    loglik = -0.5 * (maha + logdet + m * _LOG_2PI)
    return x_post, P_post, loglik


class CVModel(NamedTuple):
    """Constant-velocity box model: ``F`` (8, 8), ``Q`` (..., 8, 8), ``H`` (4, 8)."""

    F: FloatArray
    Q: FloatArray
    H: FloatArray


def cv_model(
    dt: float = 1.0,
    accel_std: ArrayLike = (1.0, 1.0, 0.5, 0.5),
    scale: ArrayLike | None = None,
) -> CVModel:
    """Constant-velocity model over the box state ``[cx, cy, w, h, vcx, vcy, vw, vh]``.

    Parameters
    ----------
    dt : float
        Step length in frames (1 for consecutive frames).
    accel_std : array_like, shape (4,) or scalar
        Standard deviation of the white acceleration of ``cx, cy, w, h``: in px / frame^2 when
        ``scale`` is None, else as a fraction of ``scale`` per frame^2.
    scale : array_like, shape (...), optional
        Object size ``s`` in px (e.g. ``sqrt(w h)``, see the module docstring); ``Q`` then has
        shape ``(..., 8, 8)`` with the acceleration standard deviations multiplied by ``s``.

    Returns
    -------
    CVModel
        ``(F, Q, H)``: transition (8, 8), process noise (8, 8) or (..., 8, 8), measurement
        (4, 8) which reads ``[cx, cy, w, h]`` off the state.
    """
    if not np.isfinite(dt) or dt <= 0:
        raise ValueError(f"cv_model: field 'dt': must be a positive finite number of frames, got {dt}")
    q = np.broadcast_to(np.asarray(accel_std, dtype=np.float64), (MEAS_DIM,))
    if np.any(q < 0) or not np.all(np.isfinite(q)):
        raise ValueError(f"cv_model: field 'accel_std': must be finite and >= 0, got {q.tolist()}")
    F = np.eye(STATE_DIM)
    F[:MEAS_DIM, MEAS_DIM:] = dt * np.eye(MEAS_DIM)
    q2 = q * q
    Q = np.zeros((STATE_DIM, STATE_DIM))
    i = np.arange(MEAS_DIM)
    Q[i, i] = q2 * dt**4 / 4.0
    Q[i, i + MEAS_DIM] = q2 * dt**3 / 2.0
    Q[i + MEAS_DIM, i] = q2 * dt**3 / 2.0
    Q[i + MEAS_DIM, i + MEAS_DIM] = q2 * dt**2
    if scale is not None:
        s = np.asarray(scale, dtype=np.float64)
        if np.any(~np.isfinite(s)) or np.any(s <= 0):
            raise ValueError("cv_model: field 'scale': must be finite and > 0")
        Q = (s * s)[..., None, None] * Q
    H = np.zeros((MEAS_DIM, STATE_DIM))
    H[i, i] = 1.0
    return CVModel(F, Q, H)


def measurement_cov(meas_std: ArrayLike, scale: ArrayLike | None = None) -> FloatArray:
    """Diagonal box measurement noise ``R``.

    Parameters
    ----------
    meas_std : array_like, shape (4,) or scalar
        Standard deviation of the measured ``cx, cy, w, h``: px when ``scale`` is None, else a
        fraction of ``scale``.
    scale : array_like, shape (...), optional
        Object size in px.

    Returns
    -------
    ndarray, shape (4, 4) or (..., 4, 4)
    """
    r = np.broadcast_to(np.asarray(meas_std, dtype=np.float64), (MEAS_DIM,))
    if np.any(r <= 0) or not np.all(np.isfinite(r)):
        raise ValueError(f"measurement_cov: field 'meas_std': must be finite and > 0, got {r.tolist()}")
    R = np.diag(r * r)
    if scale is not None:
        s = np.asarray(scale, dtype=np.float64)
        R = (s * s)[..., None, None] * R
    return R


def box_to_z(boxes: ArrayLike) -> FloatArray:
    """Boxes ``[x1, y1, x2, y2]`` (..., 4) px to measurements ``[cx, cy, w, h]`` (..., 4) px."""
    b = np.asarray(boxes, dtype=np.float64)
    if b.shape[-1] != 4:
        raise ValueError(f"box_to_z: field 'boxes': last axis must have length 4, got shape {b.shape}")
    z = np.empty_like(b)
    z[..., 0] = 0.5 * (b[..., 0] + b[..., 2])
    z[..., 1] = 0.5 * (b[..., 1] + b[..., 3])
    z[..., 2] = b[..., 2] - b[..., 0]
    z[..., 3] = b[..., 3] - b[..., 1]
    return z


def z_to_box(z: ArrayLike) -> FloatArray:
    """``[cx, cy, w, h, ...]`` (..., >=4) px to boxes ``[x1, y1, x2, y2]`` (..., 4) px.

    Only the first four entries of the last axis are read, so a full state (..., 8) works too.
    """
    z = np.asarray(z, dtype=np.float64)
    if z.shape[-1] < 4:
        raise ValueError(f"z_to_box: field 'z': last axis must have length >= 4, got shape {z.shape}")
    b = np.empty(z.shape[:-1] + (4,))
    hw = 0.5 * z[..., 2]
    hh = 0.5 * z[..., 3]
    b[..., 0] = z[..., 0] - hw
    b[..., 1] = z[..., 1] - hh
    b[..., 2] = z[..., 0] + hw
    b[..., 3] = z[..., 1] + hh
    return b


def rts_smooth(
    xs: ArrayLike, Ps: ArrayLike, F: ArrayLike, Q: ArrayLike
) -> tuple[FloatArray, FloatArray]:
    """Rauch-Tung-Striebel fixed-interval smoother over filtered estimates.

    Parameters
    ----------
    xs : array_like, shape (T, ..., n)
        Filtered (posterior) means at steps ``0 .. T-1``.
    Ps : array_like, shape (T, ..., n, n)
        Filtered covariances.
    F : array_like, shape (n, n) or (T, ..., n, n)
        Transition from step ``k`` to ``k + 1`` (entry ``k`` of a stacked ``F`` is used for that
        step; the last entry is unused).
    Q : array_like, shape (n, n) or (T, ..., n, n)
        Process noise of the step from ``k`` to ``k + 1``, indexed like ``F``.

    Returns
    -------
    xs_smooth : ndarray, shape (T, ..., n)
    Ps_smooth : ndarray, shape (T, ..., n, n)
        Smoothed means and covariances (the last step equals the filtered one).
    """
    xs = np.array(xs, dtype=np.float64)
    Ps = np.array(Ps, dtype=np.float64)
    F = np.asarray(F, dtype=np.float64)
    Q = np.asarray(Q, dtype=np.float64)
    T = xs.shape[0]
    if Ps.shape[0] != T:
        raise ValueError(f"rts_smooth: field 'Ps': {Ps.shape[0]} steps but xs has {T}")
    stacked_F = F.ndim == Ps.ndim
    stacked_Q = Q.ndim == Ps.ndim
    for k in range(T - 2, -1, -1):
        Fk = F[k] if stacked_F else F
        Qk = Q[k] if stacked_Q else Q
        Pk = Ps[k]
        P_pred = Fk @ Pk @ _mT(Fk) + Qk
        P_pred = 0.5 * (P_pred + _mT(P_pred))
        # Smoother gain C = P_k F^T P_pred^-1, solved: C^T = P_pred^-1 F P_k.
        C = _mT(np.linalg.solve(P_pred, Fk @ Pk))
        x_pred = (Fk @ xs[k][..., None])[..., 0]
        xs[k] = xs[k] + (C @ (xs[k + 1] - x_pred)[..., None])[..., 0]
        Pn = Pk + C @ (Ps[k + 1] - P_pred) @ _mT(C)
        Ps[k] = 0.5 * (Pn + _mT(Pn))
    return xs, Ps
