"""The box Kalman filter: batched constant-velocity predict and Joseph-form update.

Every function works on a batch of ``N`` tracks at once: means ``x`` of shape ``(N, 8)`` and
covariances ``P`` of shape ``(N, 8, 8)`` in float64, over the box state
``[cx, cy, w, h, vcx, vcy, vw, vh]`` (px, px/frame), measured as ``z = H x = [cx, cy, w, h]``
(``H = [I 0]``) with a diagonal measurement noise ``R = diag(r)``, ``r`` of shape ``(N, 4)``.

Two layers, the same algebra:

- :func:`predict_inplace`, :func:`innovation_cov` and :func:`update_inplace` are the kernels the
  tracker runs, in place on its track arrays (no per-track Python loop, no copies of the state);
- :func:`predict` and :func:`update` are pure wrappers (copy, run the kernels, return), as
  filterpy's free functions sit beside its class. The tests compare them with hand-worked
  formulas and with filterpy, and the tracker's state with them bit for bit.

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
:func:`update_inplace` uses the Joseph form ``P+ = (I - K H) P (I - K H)^T + K R K^T`` and then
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

from functools import lru_cache
from typing import NamedTuple

import numpy as np
from numpy.typing import ArrayLike, NDArray

__all__ = [
    "CVModel",
    "MEAS_DIM",
    "STATE_DIM",
    "box_to_z",
    "cv_model",
    "cv_transition",
    "damp_velocity_inplace",
    "det",
    "innovation_cov",
    "inv",
    "predict",
    "predict_inplace",
    "update",
    "update_inplace",
    "z_to_box",
]

FloatArray = NDArray[np.float64]

STATE_DIM = 8
"""Length of the box state ``[cx, cy, w, h, vcx, vcy, vw, vh]``."""
MEAS_DIM = 4
"""Length of a box measurement ``[cx, cy, w, h]``."""

_LOG_2PI = float(np.log(2.0 * np.pi))

try:  # The batched LAPACK gufuncs without numpy.linalg's per-call wrapper (2-3x cheaper on 4x4);
    # the numbers are the same gufunc's (numpy.linalg.inv/det call it).
    from numpy.linalg import _umath_linalg as _ul

    def inv(a: FloatArray) -> FloatArray:
        """Inverses of a stack of square matrices ``a`` (..., m, m) (``numpy.linalg.inv``)."""
        return _ul.inv(a, signature="d->d")  # type: ignore[no-any-return]

    def det(a: FloatArray) -> FloatArray:
        """Determinants of a stack of square matrices ``a`` (..., m, m) (``numpy.linalg.det``)."""
        return _ul.det(a, signature="d->d")  # type: ignore[no-any-return]

    inv(np.eye(4)[None])
except Exception:  # pragma: no cover - other numpy layouts
    inv = np.linalg.inv  # type: ignore[assignment]
    det = np.linalg.det  # type: ignore[assignment]


# --------------------------------------------------------------------------- the kernels
@lru_cache(maxsize=64)
def cv_transition(dt: int) -> tuple[FloatArray, FloatArray]:
    """``F`` and ``F^T`` (8, 8) of the constant-velocity model for a step of ``dt`` frames
    (cached, read-only)."""
    F = cv_model(float(dt)).F
    FT = np.ascontiguousarray(F.T)
    F.setflags(write=False)
    FT.setflags(write=False)
    return F, FT


def damp_velocity_inplace(x: FloatArray, P: FloatArray, rows: NDArray[np.intp], factor: float) -> None:
    """Scale the velocities of ``rows`` by ``factor``, in place: ``x_v *= d``, ``P = D P D``.

    ``x`` (N, 8), ``P`` (N, 8, 8); ``D = diag(1, 1, 1, 1, d, d, d, d)``, so the velocity block of
    ``P`` is scaled by ``d^2`` and the position-velocity blocks by ``d``.
    """
    x[rows, 4:] *= factor
    P[rows, 4:, :] *= factor
    P[rows, :, 4:] *= factor


def predict_inplace(x: FloatArray, P: FloatArray, Q: FloatArray, dt: int = 1,
                    symmetrise: bool = True) -> None:
    """Constant-velocity prediction ``x- = F x``, ``P- = F P F^T + Q``, in place.

    Parameters
    ----------
    x : ndarray, shape (N, 8)
        State means, overwritten by the predicted ones.
    P : ndarray, shape (N, 8, 8)
        State covariances, overwritten by the predicted ones.
    Q : ndarray, shape (8, 8) or (N, 8, 8)
        Process noise of the step (see :func:`cv_model`).
    dt : int
        Step length in frames.
    symmetrise : bool
        Symmetrise ``F P F^T`` (before ``Q`` is added). ``False`` leaves it symmetric only to
        rounding; the tracker does that when :func:`update_inplace` (which symmetrises) follows
        for every row.
    """
    F, FT = cv_transition(dt)
    if dt == 1:
        x[:, :4] += x[:, 4:]
    else:
        x[:, :4] += dt * x[:, 4:]
    Pn = np.matmul(np.matmul(F, P), FT)
    if symmetrise:
        Pn += np.swapaxes(Pn, 1, 2)
        Pn *= 0.5
    Pn += Q
    P[...] = Pn


def innovation_cov(P: FloatArray, r: FloatArray) -> FloatArray:
    """Innovation covariances ``S = H P H^T + R``, shape (N, 4, 4).

    ``P`` (N, 8, 8) predicted covariances; ``r`` (N, 4) the diagonal of ``R`` per track.
    """
    n = P.shape[0]
    S = P[:, :4, :4].copy()
    S.reshape(n, 16)[:, ::5] += r
    return S


def update_inplace(x: FloatArray, P: FloatArray, z: FloatArray, S_inv: FloatArray, r: FloatArray,
                   active: FloatArray | None = None) -> None:
    """Kalman measurement update with the Joseph-form covariance, in place.

    ``K = P H^T S^-1``, ``x+ = x + K (z - H x)``,
    ``P+ = sym((I - K H) P (I - K H)^T + K R K^T)``.

    Parameters
    ----------
    x : ndarray, shape (N, 8)
        Predicted means, overwritten by the posterior ones.
    P : ndarray, shape (N, 8, 8)
        Predicted covariances, overwritten by the posterior ones.
    z : ndarray, shape (N, 4)
        The measurement of each row (any finite value where ``active`` is 0).
    S_inv : ndarray, shape (N, 4, 4)
        Inverse innovation covariances (:func:`innovation_cov`, :func:`inv`).
    r : ndarray, shape (N, 4)
        Diagonal of ``R`` per row.
    active : ndarray of float, shape (N,), optional
        1 for rows to update, 0 for rows to leave alone: their gain is zeroed, so ``A = I`` and
        ``K R K^T = 0`` and ``x``, ``P`` come out unchanged (``P`` symmetrised). One batched call
        over every row is cheaper than gathering and scattering the updated ones.
    """
    n = x.shape[0]
    K = np.matmul(P[:, :, :4], S_inv)  # (N, 8, 4)
    if active is not None:
        K *= active[:, None, None]
    innov = z - x[:, :4]
    x += np.matmul(K, innov[:, :, None])[:, :, 0]
    A = np.zeros((n, 8, 8))
    np.negative(K, out=A[:, :, :4])
    A.reshape(n, 64)[:, ::9] += 1.0  # A = I - K H
    Pn = np.matmul(np.matmul(A, P), A.transpose(0, 2, 1))
    Pn += np.matmul(K * r[:, None, :], K.transpose(0, 2, 1))
    np.add(Pn, Pn.transpose(0, 2, 1), out=P)
    P *= 0.5


# --------------------------------------------------------------------------- pure wrappers
def _batch(a: ArrayLike, tail: tuple[int, ...]) -> tuple[FloatArray, tuple[int, ...]]:
    """A float64 copy of ``a`` (..., *tail) reshaped to (N, *tail), and its batch shape."""
    b = np.array(a, dtype=np.float64)
    if b.shape[b.ndim - len(tail):] != tail:
        raise ValueError(f"expected trailing shape {tail}, got {b.shape}")
    batch = b.shape[: b.ndim - len(tail)]
    return np.ascontiguousarray(b.reshape((-1,) + tail)), batch


def predict(x: ArrayLike, P: ArrayLike, Q: ArrayLike, dt: int = 1,
            symmetrise: bool = True) -> tuple[FloatArray, FloatArray]:
    """Constant-velocity prediction, pure: :func:`predict_inplace` on copies.

    Parameters
    ----------
    x : array_like, shape (..., 8)
    P : array_like, shape (..., 8, 8)
    Q : array_like, shape (8, 8) or (..., 8, 8)
    dt : int
    symmetrise : bool

    Returns
    -------
    x_pred : ndarray, shape (..., 8)
    P_pred : ndarray, shape (..., 8, 8)
    """
    xb, batch = _batch(x, (STATE_DIM,))
    Pb, _ = _batch(P, (STATE_DIM, STATE_DIM))
    Qb = np.asarray(Q, dtype=np.float64)
    if Qb.ndim > 2:
        Qb = np.broadcast_to(Qb, batch + (STATE_DIM, STATE_DIM)).reshape(-1, STATE_DIM, STATE_DIM)
    predict_inplace(xb, Pb, Qb, dt, symmetrise)
    return xb.reshape(batch + (STATE_DIM,)), Pb.reshape(batch + (STATE_DIM, STATE_DIM))


def update(x: ArrayLike, P: ArrayLike, z: ArrayLike,
           r: ArrayLike) -> tuple[FloatArray, FloatArray, FloatArray]:
    """Kalman box update, pure: :func:`innovation_cov`, :func:`inv`, :func:`update_inplace` on
    copies, with the measurement's log-likelihood.

    Parameters
    ----------
    x : array_like, shape (..., 8)
        Predicted means.
    P : array_like, shape (..., 8, 8)
        Predicted covariances (symmetric positive definite).
    z : array_like, shape (..., 4)
        Measurements ``[cx, cy, w, h]``.
    r : array_like, shape (4,) or (..., 4)
        Diagonal of the measurement noise ``R``.

    Returns
    -------
    x_post : ndarray, shape (..., 8)
    P_post : ndarray, shape (..., 8, 8)
        ``(I - K H) P (I - K H)^T + K R K^T``, symmetrised.
    log_likelihood : ndarray, shape (...)
        ``log N(z; H x, S)`` in nats, ``S = H P H^T + R``.
    """
    xb, batch = _batch(x, (STATE_DIM,))
    Pb, _ = _batch(P, (STATE_DIM, STATE_DIM))
    n = xb.shape[0]
    zb = np.broadcast_to(np.asarray(z, dtype=np.float64), batch + (MEAS_DIM,)).reshape(n, MEAS_DIM)
    rb = np.broadcast_to(np.asarray(r, dtype=np.float64), batch + (MEAS_DIM,)).reshape(n, MEAS_DIM)
    S = innovation_cov(Pb, rb)
    S_inv = inv(S)
    y = zb - xb[:, :4]
    maha = np.einsum("ni,nij,nj->n", y, S_inv, y)
    loglik = -0.5 * (maha + np.log(det(S)) + MEAS_DIM * _LOG_2PI)
    update_inplace(xb, Pb, zb, S_inv, rb)
    return (xb.reshape(batch + (STATE_DIM,)), Pb.reshape(batch + (STATE_DIM, STATE_DIM)),
            loglik.reshape(batch))


# --------------------------------------------------------------------------- the model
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
