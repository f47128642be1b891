"""Smoothing a track with everything seen before *and after*: a gtsam factor graph per track.

The tracker filters: its box at frame ``t`` uses the detections up to ``t``. On a recorded video
the whole past is known, so the box at any frame can use the detections that came after it too.
This module poses a track as a factor graph over its box state, one variable per frame,

- **detection factors** ``H x_t - z_t`` with the detector's box noise ``R``, under a robust kernel
  (Huber or Cauchy): a detection far from the rest pulls with bounded force, so one wrong box does
  not drag the track;
- **constant-velocity factors** ``x_{t+1} - F x_t`` with the process noise ``Q``;
- **holder factors** while an object is held: its centre equals its holder's centre (up to
  ``tie_std`` px), so the smoothed box of a hidden ball rides with the cup over it, and the
  ball's last sightings pull the cup's early frames;

and solves it with Levenberg-Marquardt (:func:`smooth_track`, :func:`smooth_chain`, a recorded
video) or incrementally with iSAM2, optionally a fixed-lag smoother (:class:`StreamSmoother`, a
stream). ``gtsam.Marginals`` give the covariance of the box state at every frame.

State and motion model
----------------------
The state is the tracker's ``[cx, cy, w, h, vcx, vcy, vw, vh]`` (px, px / frame, see
:mod:`g2tr_belief.tracking.kalman`). A factor graph needs an invertible process noise: the
tracker's piecewise-constant acceleration ``Q`` has rank 4 of 8 (the velocity change fixes the
position change). Here the acceleration is continuous white noise of density ``q^2`` (the
white-noise-on-acceleration prior of continuous-time trajectory estimation), per coordinate::

    F_i = [[1, dt], [0, 1]],    Q_i = q^2 [[dt^3 / 3, dt^2 / 2], [dt^2 / 2, dt]],

which is full rank and, for one step of length ``dt``, has the same position spread order as the
tracker's model.

Agreement with a Kalman/RTS smoother
------------------------------------
With no robust kernel and no holder the graph is linear-Gaussian, Levenberg-Marquardt reaches the
exact minimum in one step and the marginals are the exact smoothed covariances: the means and
covariances equal a Kalman filter followed by an RTS smoother (``tests/engine/test_smoothing.py``
checks against ``filterpy`` to 1e-6).
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import Any

import gtsam
import numpy as np
from numpy.typing import ArrayLike, NDArray

from .tracking.kalman import MEAS_DIM, STATE_DIM, box_to_z, z_to_box

__all__ = [
    "SmootherParams",
    "Smoothed",
    "SmoothedTrack",
    "HolderTie",
    "wnoa_model",
    "smooth_chain",
    "smooth_track",
    "levenberg_marquardt",
    "StreamSmoother",
    "ROBUST_KERNELS",
]

FloatArray = NDArray[np.float64]

#: Names of the robust kernels a detection factor may use (``None``: plain least squares).
ROBUST_KERNELS = ("huber", "cauchy")

_X = "x"  # the track's own states
_Y = "y"  # its holder's states (joint graph while held)


@dataclass(frozen=True, slots=True)
class SmootherParams:
    """Noise and solver settings of the track smoother.

    Attributes
    ----------
    accel_std : (4,) white acceleration density of ``cx, cy, w, h``, px / frame^2 (per sqrt frame).
    meas_std : (4,) detection noise of ``cx, cy, w, h``, px.
    robust : ``"huber"``, ``"cauchy"`` or ``None`` (plain Gaussian detection factors).
    robust_k : width of the kernel in whitened units (standard deviations): residuals beyond it
        pull with bounded (Huber) or vanishing (Cauchy) force. 1.345 is Huber's 95%-efficiency
        constant; Cauchy's usual 2.385.
    tie_std : px, how far a held object's centre may sit from its holder's.
    prior_std : (8,) the weak prior on the first state around the first detection (px, px/frame).
    max_iterations : Levenberg-Marquardt iteration cap.
    """

    accel_std: tuple[float, float, float, float] = (0.5, 0.5, 0.25, 0.25)
    meas_std: tuple[float, float, float, float] = (3.0, 3.0, 4.0, 4.0)
    robust: str | None = "huber"
    robust_k: float = 1.345
    tie_std: float = 4.0
    prior_std: tuple[float, ...] = (50.0, 50.0, 50.0, 50.0, 10.0, 10.0, 10.0, 10.0)
    max_iterations: int = 100

    def __post_init__(self) -> None:
        for name, n in (("accel_std", MEAS_DIM), ("meas_std", MEAS_DIM), ("prior_std", STATE_DIM)):
            v = np.asarray(getattr(self, name), dtype=np.float64)
            if v.shape != (n,) or not np.all(np.isfinite(v)) or np.any(v <= 0):
                raise ValueError(f"SmootherParams: field '{name}': expected {n} finite values "
                                 f"> 0, got {getattr(self, name)!r}")
        if self.robust is not None and self.robust not in ROBUST_KERNELS:
            raise ValueError(f"SmootherParams: field 'robust': one of {ROBUST_KERNELS} or None, "
                             f"got {self.robust!r}")
        if not (np.isfinite(self.robust_k) and self.robust_k > 0):
            raise ValueError(f"SmootherParams: field 'robust_k': must be > 0, got {self.robust_k}")
        if not (np.isfinite(self.tie_std) and self.tie_std > 0):
            raise ValueError(f"SmootherParams: field 'tie_std': must be > 0, got {self.tie_std}")
        if self.max_iterations < 1:
            raise ValueError("SmootherParams: field 'max_iterations': must be >= 1")


@dataclass(frozen=True, slots=True)
class Smoothed:
    """Smoothed means ``(T, n)`` and marginal covariances ``(T, n, n)`` of a chain."""

    means: FloatArray
    covs: FloatArray


@dataclass(frozen=True, slots=True)
class SmoothedTrack:
    """A smoothed box track: a state at every frame from ``first_frame`` on.

    Attributes
    ----------
    first_frame : frame of ``means[0]``.
    means : (T, 8) smoothed states ``[cx, cy, w, h, vcx, vcy, vw, vh]`` px, px / frame.
    covs : (T, 8, 8) their marginal covariances.
    """

    first_frame: int
    means: FloatArray
    covs: FloatArray

    @property
    def frames(self) -> NDArray[np.int64]:
        return np.arange(self.first_frame, self.first_frame + len(self.means), dtype=np.int64)

    @property
    def boxes(self) -> FloatArray:
        """(T, 4) smoothed boxes ``[x1, y1, x2, y2]`` px."""
        return z_to_box(self.means)

    def _index(self, frame: int) -> int:
        i = int(frame) - self.first_frame
        if i < 0 or i >= len(self.means):
            raise ValueError(f"SmoothedTrack: frame {frame} outside "
                             f"{self.first_frame}..{self.first_frame + len(self.means) - 1}")
        return i

    def box_at(self, frame: int) -> FloatArray:
        """The smoothed box (4,) px at ``frame``."""
        return z_to_box(self.means[self._index(frame)])

    def cov_at(self, frame: int) -> FloatArray:
        """The (8, 8) marginal covariance of the state at ``frame``."""
        return self.covs[self._index(frame)]


@dataclass(frozen=True, slots=True)
class HolderTie:
    """The holder of a track while it holds it: the holder's detections and the held frames.

    Attributes
    ----------
    frames : (K,) int, frames the holder was detected.
    boxes : (K, 4) px, its boxes there.
    held_from, held_to : the frames (inclusive) during which the track is inside or under the
        holder; the track's centre is tied to the holder's centre at each of them.
    """

    frames: NDArray[np.int64]
    boxes: FloatArray
    held_from: int
    held_to: int


def wnoa_model(dt: float = 1.0,
               accel_std: ArrayLike = (0.5, 0.5, 0.25, 0.25)) -> tuple[FloatArray, FloatArray]:
    """Constant velocity under continuous white acceleration: ``F`` (8, 8) and full-rank ``Q``.

    Parameters
    ----------
    dt : step length, frames.
    accel_std : (4,) or scalar, acceleration density of ``cx, cy, w, h`` (px / frame^2).
    """
    if not np.isfinite(dt) or dt <= 0:
        raise ValueError(f"wnoa_model: field 'dt': must be > 0, got {dt}")
    q = np.broadcast_to(np.asarray(accel_std, dtype=np.float64), (MEAS_DIM,))
    if np.any(q <= 0) or not np.all(np.isfinite(q)):
        raise ValueError(f"wnoa_model: field 'accel_std': must be finite and > 0, got {q.tolist()}")
    i = np.arange(MEAS_DIM)
    F = np.eye(STATE_DIM)
    F[i, i + MEAS_DIM] = dt
    Q = np.zeros((STATE_DIM, STATE_DIM))
    q2 = q * q
    Q[i, i] = q2 * dt**3 / 3.0
    Q[i, i + MEAS_DIM] = Q[i + MEAS_DIM, i] = q2 * dt**2 / 2.0
    Q[i + MEAS_DIM, i + MEAS_DIM] = q2 * dt
    return F, Q


# ---------------------------------------------------------------------------- factors
def _linear_factor(keys: Sequence[int], blocks: Sequence[FloatArray], b: FloatArray,
                   noise: Any) -> gtsam.CustomFactor:
    """A factor with error ``sum_i A_i x_i - b`` (linear, so its Jacobians are the ``A_i``)."""
    A = [np.asarray(a, dtype=np.float64) for a in blocks]
    rhs = np.asarray(b, dtype=np.float64)

    def error(this: gtsam.CustomFactor, values: gtsam.Values,
              jacobians: list[FloatArray] | None) -> FloatArray:
        e = -rhs.copy()
        for k, a in zip(this.keys(), A, strict=True):
            e += a @ values.atVector(k)
        if jacobians is not None:
            for i, a in enumerate(A):
                jacobians[i] = a
        return e

    return gtsam.CustomFactor(noise, list(keys), error)


def _kernel(robust: str | None, k: float) -> Any:
    if robust is None:
        return None
    if robust == "huber":
        return gtsam.noiseModel.mEstimator.Huber.Create(k)
    if robust == "cauchy":
        return gtsam.noiseModel.mEstimator.Cauchy.Create(k)
    raise ValueError(f"field 'robust': one of {ROBUST_KERNELS} or None, got {robust!r}")


class _Measurement:
    """Detection factors ``H x - z`` (noise ``R``) as gtsam's own ``PriorFactorVector``.

    A prior factor on the full state ``x`` whose square-root information is ``[L^-1 H; 0]``
    (``R = L L^T``, padded with zero rows) has whitened error ``L^-1 (H x - H x~)``: with
    ``x~ = pinv(H) z`` (``H`` of full row rank) that is the detection's whitened residual, and the
    robust kernel sees exactly its norm. Built-in factors are linearised in C++; a Python factor
    costs about 200 us a call inside gtsam's optimisers (measured), 10x the algebra.
    """

    def __init__(self, H: FloatArray, R: FloatArray, kernel: Any) -> None:
        n = H.shape[1]
        W = np.zeros((n, n))
        W[: H.shape[0]] = np.linalg.solve(np.linalg.cholesky(R), H)
        base = gtsam.noiseModel.Gaussian.SqrtInformation(W, False)
        self.noise = base if kernel is None else gtsam.noiseModel.Robust.Create(kernel, base)
        self.pinv = np.linalg.pinv(H)

    def factor(self, key: int, z: FloatArray) -> gtsam.PriorFactorVector:
        return gtsam.PriorFactorVector(key, self.pinv @ z, self.noise)


@dataclass
class _Graph:
    """A track's factor graph: gtsam's built-in factors (prior, robust detections) in ``nonlinear``
    and the linear ones (constant velocity, holder ties) as whitened blocks ``(keys, A_i, b)``
    with error ``|sum_i A_i x_i - b|^2 / 2``. The linear factors join the linearised graph as
    ``gtsam.JacobianFactor`` at every step; kept apart from ``nonlinear`` because a Python factor
    there costs about 200 us a call inside gtsam's optimisers (measured: 77 s for 3,000 frames)."""

    nonlinear: gtsam.NonlinearFactorGraph = field(default_factory=gtsam.NonlinearFactorGraph)
    values: gtsam.Values = field(default_factory=gtsam.Values)
    linear: list[tuple[tuple[int, ...], tuple[FloatArray, ...], FloatArray]] = \
        field(default_factory=list)
    order: list[int] = field(default_factory=list)  # elimination order (by frame: a chain's best)

    def add_linear(self, keys: Sequence[int], blocks: Sequence[FloatArray], b: ArrayLike,
                   cov: FloatArray) -> None:
        """Add the factor ``sum_i A_i x_i - b ~ N(0, cov)``, whitened once here."""
        L = np.linalg.cholesky(np.asarray(cov, dtype=np.float64))
        white: tuple[FloatArray, ...] = tuple(
            np.asarray(np.linalg.solve(L, np.asarray(A, dtype=np.float64)), dtype=np.float64)
            for A in blocks)
        rhs = np.asarray(np.linalg.solve(L, np.asarray(b, dtype=np.float64)), dtype=np.float64)
        self.linear.append((tuple(keys), white, rhs))

    def _residuals(self, values: gtsam.Values) -> list[FloatArray]:
        """Whitened residuals of the linear factors, computed per group of equal shapes."""
        keys = list(dict.fromkeys(k for ks, _, _ in self.linear for k in ks))
        row = {k: i for i, k in enumerate(keys)}
        X = [values.atVector(k) for k in keys]
        groups: dict[tuple[tuple[int, ...], ...], list[int]] = {}
        for i, (_keys, blocks, _) in enumerate(self.linear):
            groups.setdefault(tuple(a.shape for a in blocks), []).append(i)
        out: list[FloatArray] = [np.empty(0)] * len(self.linear)
        for members in groups.values():
            nk = len(self.linear[members[0]][0])
            r = -np.stack([self.linear[i][2] for i in members])
            for j in range(nk):
                A = np.stack([self.linear[i][1][j] for i in members])
                x = np.stack([X[row[self.linear[i][0][j]]] for i in members])
                r = r + np.einsum("gdn,gn->gd", A, x)
            for i, ri in zip(members, r, strict=True):
                out[i] = ri
        return out

    def error(self, values: gtsam.Values) -> float:
        lin = sum(float(r @ r) for r in self._residuals(values))
        return float(self.nonlinear.error(values)) + 0.5 * lin

    def linearize(self, values: gtsam.Values) -> gtsam.GaussianFactorGraph:
        g = self.nonlinear.linearize(values)
        for (keys, A, _), r in zip(self.linear, self._residuals(values), strict=True):
            d = len(r)
            unit = gtsam.noiseModel.Unit.Create(d)
            if len(keys) == 1:
                g.add(gtsam.JacobianFactor(keys[0], A[0], -r, unit))
            elif len(keys) == 2:
                g.add(gtsam.JacobianFactor(keys[0], A[0], keys[1], A[1], -r, unit))
            else:
                raise ValueError("_Graph: linear factors on one or two keys only")
        return g

    def ordering(self) -> gtsam.Ordering:
        o = gtsam.Ordering()
        for k in self.order:
            o.push_back(k)
        return o


def _add_chain(graph: _Graph, sym: str, zs: FloatArray, F: FloatArray, Q: FloatArray,
               H: FloatArray, R: FloatArray, prior_mean: FloatArray, prior_cov: FloatArray,
               kernel: Any, init: FloatArray) -> list[int]:
    """Factors of one chain (prior, motion, detections) and initial values; returns its keys."""
    T, n = len(zs), F.shape[0]
    keys = [gtsam.symbol(sym, t) for t in range(T)]
    eye = np.eye(n)
    graph.nonlinear.add(gtsam.PriorFactorVector(
        keys[0], np.asarray(prior_mean, dtype=np.float64),
        gtsam.noiseModel.Gaussian.Covariance(np.asarray(prior_cov, dtype=np.float64))))
    zero = np.zeros(n)
    for t in range(T - 1):
        graph.add_linear([keys[t], keys[t + 1]], [-F, eye], zero, Q)
    meas = _Measurement(H, R, kernel)
    for t in range(T):
        if np.all(np.isfinite(zs[t])):
            graph.nonlinear.add(meas.factor(keys[t], zs[t]))
    for t in range(T):
        graph.values.insert(keys[t], np.asarray(init[t], dtype=np.float64))
    return keys


def _initial(zs: FloatArray, F: FloatArray, H: FloatArray, prior_mean: FloatArray) -> FloatArray:
    """Initial guess: the prior propagated, with measured coordinates set from the last seen
    detection (robust kernels need a start near the inliers, not near zero)."""
    T, n = len(zs), F.shape[0]
    x = np.empty((T, n))
    cur = np.asarray(prior_mean, dtype=np.float64).copy()
    Hp = np.linalg.pinv(H)
    for t in range(T):
        if t:
            cur = F @ cur
        if np.all(np.isfinite(zs[t])):
            cur = cur + Hp @ (zs[t] - H @ cur)
        x[t] = cur
    return x


def levenberg_marquardt(graph: _Graph, max_iterations: int = 100, rel_tol: float = 1e-10,
                        lambda0: float = 1e-5) -> gtsam.Values:
    """Levenberg-Marquardt on a track graph: gtsam linearises (robust noise models reweight
    there) and eliminates (``GaussianFactorGraph.optimize`` in the graph's frame order); the
    damping loop is here, as in gtsam's ``LevenbergMarquardtOptimizer`` with its default
    ``lambda I`` damping (``diagonalDamping=false``): ``lambda`` times 10 on a rejected step,
    over 10 on an accepted one, stop when the error falls by less than ``rel_tol`` of itself.
    """
    x = graph.values
    err = graph.error(x)
    lam = lambda0
    keys = list(graph.order)
    dims = {k: len(x.atVector(k)) for k in keys}
    ordering = graph.ordering()
    for _ in range(int(max_iterations)):
        lin = graph.linearize(x)
        while True:
            damped = lin.clone()
            s = float(np.sqrt(lam))
            for k in keys:
                d = dims[k]
                damped.add(gtsam.JacobianFactor(k, s * np.eye(d), np.zeros(d),
                                                gtsam.noiseModel.Unit.Create(d)))
            x_new = x.retract(damped.optimize(ordering))
            new_err = graph.error(x_new)
            if new_err <= err:
                lam = max(lam / 10.0, 1e-12)
                break
            lam *= 10.0
            if lam > 1e12:
                return x
        done = err - new_err <= rel_tol * max(err, 1e-300)
        x, err = x_new, new_err
        if done:
            break
    return x


def _solve(graph: _Graph, max_iterations: int) -> tuple[gtsam.Values, gtsam.Marginals]:
    result = levenberg_marquardt(graph, max_iterations)
    return result, gtsam.Marginals(graph.linearize(result), result)


def smooth_chain(zs: ArrayLike, F: ArrayLike, Q: ArrayLike, H: ArrayLike, R: ArrayLike,
                 prior_mean: ArrayLike, prior_cov: ArrayLike, *, robust: str | None = None,
                 robust_k: float = 1.345, max_iterations: int = 100) -> Smoothed:
    """Fixed-interval smoothing of a linear chain with Levenberg-Marquardt on a gtsam graph.

    Parameters
    ----------
    zs : (T, m) measurements, one per step; a row with a NaN is a step without one.
    F, Q : (n, n) transition and (invertible) process noise of each step.
    H, R : (m, n) measurement matrix and (m, m) measurement noise.
    prior_mean, prior_cov : (n,), (n, n) prior of the state at step 0.
    robust : ``"huber"``, ``"cauchy"`` or None, the kernel of the measurement factors.
    robust_k : kernel width in standard deviations.

    Returns
    -------
    Smoothed
        means (T, n) and marginal covariances (T, n, n) at every step.
    """
    z = np.asarray(zs, dtype=np.float64)
    F_, Q_, H_, R_ = (np.asarray(a, dtype=np.float64) for a in (F, Q, H, R))
    m0 = np.asarray(prior_mean, dtype=np.float64)
    P0 = np.asarray(prior_cov, dtype=np.float64)
    if z.ndim != 2 or z.shape[1] != H_.shape[0] or len(z) == 0:
        raise ValueError(f"smooth_chain: field 'zs': expected (T >= 1, {H_.shape[0]}), "
                         f"got {z.shape}")
    graph = _Graph()
    keys = _add_chain(graph, _X, z, F_, Q_, H_, R_, m0, P0, _kernel(robust, robust_k),
                      _initial(z, F_, H_, m0))
    graph.order = keys
    result, marg = _solve(graph, max_iterations)
    means = np.stack([result.atVector(k) for k in keys])
    covs = np.stack([marg.marginalCovariance(k) for k in keys])
    return Smoothed(means, 0.5 * (covs + np.swapaxes(covs, -1, -2)))


def _box_series(frames: ArrayLike, boxes: ArrayLike, first: int, last: int) -> FloatArray:
    """(last - first + 1, 4) measurements ``[cx, cy, w, h]``, NaN where not detected."""
    f = np.asarray(frames, dtype=np.int64)
    b = np.asarray(boxes, dtype=np.float64).reshape(-1, 4)
    if len(f) != len(b):
        raise ValueError(f"field 'boxes': {len(b)} boxes for {len(f)} frames")
    if len(f) and np.any(np.diff(f) <= 0):
        raise ValueError("field 'frames': must be strictly increasing")
    z = np.full((last - first + 1, MEAS_DIM), np.nan)
    inside = (f >= first) & (f <= last)
    z[f[inside] - first] = box_to_z(b[inside])
    return z


def _box_prior(z: FloatArray, params: SmootherParams) -> tuple[FloatArray, FloatArray]:
    seen = np.flatnonzero(np.all(np.isfinite(z), axis=1))
    m = np.zeros(STATE_DIM)
    if len(seen):
        m[:MEAS_DIM] = z[seen[0]]
    return m, np.diag(np.square(np.asarray(params.prior_std, dtype=np.float64)))


def smooth_track(frames: ArrayLike, boxes: ArrayLike, params: SmootherParams | None = None, *,
                 until: int | None = None, holder: HolderTie | None = None) -> SmoothedTrack:
    """Smooth one box track over a recorded video (Levenberg-Marquardt, then marginals).

    Parameters
    ----------
    frames : (K,) strictly increasing frames with a detection of the track.
    boxes : (K, 4) px, the detections ``[x1, y1, x2, y2]``.
    params : noise and solver settings.
    until : last frame to smooth to (default: the last detection, or the end of the held
        interval); states after the last detection are extrapolated, or carried by the holder.
    holder : the holder while the track is held; its track joins the graph, and the two are
        tied centre to centre over the held frames.

    Returns
    -------
    SmoothedTrack
        A state and its covariance at every frame from the first detection to ``until``.
    """
    p = params or SmootherParams()
    f = np.asarray(frames, dtype=np.int64)
    if len(f) == 0:
        raise ValueError("smooth_track: field 'frames': no detections")
    if np.any(np.diff(f) <= 0):
        raise ValueError("smooth_track: field 'frames': must be strictly increasing")
    first = int(f[0])
    last = int(f[-1]) if until is None else int(until)
    if holder is not None:
        last = max(last, int(holder.held_to)) if until is None else last
        if holder.held_from > holder.held_to:
            raise ValueError("smooth_track: field 'holder': held_from after held_to")
    if last < first:
        raise ValueError(f"smooth_track: field 'until': {last} before the first detection {first}")
    F, Q = wnoa_model(1.0, p.accel_std)
    H = np.zeros((MEAS_DIM, STATE_DIM))
    H[np.arange(MEAS_DIM), np.arange(MEAS_DIM)] = 1.0
    R = np.diag(np.square(np.asarray(p.meas_std, dtype=np.float64)))
    kernel = _kernel(p.robust, p.robust_k)
    z = _box_series(f, boxes, first, last)
    m0, P0 = _box_prior(z, p)
    graph = _Graph()
    keys = _add_chain(graph, _X, z, F, Q, H, R, m0, P0, kernel, _initial(z, F, H, m0))
    graph.order = list(keys)
    if holder is not None:
        zh = _box_series(holder.frames, holder.boxes, first, last)
        if not np.any(np.isfinite(zh)):
            raise ValueError("smooth_track: field 'holder': no holder detection in the track's "
                             "frames")
        mh, Ph = _box_prior(zh, p)
        hkeys = _add_chain(graph, _Y, zh, F, Q, H, R, mh, Ph, kernel, _initial(zh, F, H, mh))
        graph.order = [k for pair in zip(keys, hkeys, strict=True) for k in pair]
        # centre of the held object = centre of its holder
        C = np.zeros((2, STATE_DIM))
        C[0, 0] = C[1, 1] = 1.0
        tie = np.eye(2) * p.tie_std**2
        for t in range(max(holder.held_from, first), min(holder.held_to, last) + 1):
            graph.add_linear([keys[t - first], hkeys[t - first]], [C, -C], np.zeros(2), tie)
    result, marg = _solve(graph, p.max_iterations)
    means = np.stack([result.atVector(k) for k in keys])
    covs = np.stack([marg.marginalCovariance(k) for k in keys])
    return SmoothedTrack(first, means, 0.5 * (covs + np.swapaxes(covs, -1, -2)))


@dataclass
class StreamSmoother:
    """Smoothing a box track as frames arrive: iSAM2, or an incremental fixed-lag smoother.

    Each :meth:`add` puts the frame's state (and its detection, if any) into the graph and
    updates the solution incrementally; :meth:`estimate` answers for any frame still in the
    graph (all of them with ``lag=None``; the last ``lag`` frames otherwise, the older ones
    having been marginalised out).

    Parameters
    ----------
    params : noise and solver settings.
    lag : frames kept in the fixed-lag window, or ``None`` for full iSAM2.
    """

    params: SmootherParams = field(default_factory=SmootherParams)
    lag: float | None = None
    _first: int | None = field(default=None, init=False)
    _last: int | None = field(default=None, init=False)
    _last_x: FloatArray | None = field(default=None, init=False)
    _solver: Any = field(default=None, init=False)

    def __post_init__(self) -> None:
        if self.lag is not None and not (np.isfinite(self.lag) and self.lag >= 1):
            raise ValueError(f"StreamSmoother: field 'lag': must be >= 1 frame, got {self.lag}")
        p = self.params
        self._F, self._Q = wnoa_model(1.0, p.accel_std)
        self._H = np.zeros((MEAS_DIM, STATE_DIM))
        self._H[np.arange(MEAS_DIM), np.arange(MEAS_DIM)] = 1.0
        self._R = np.diag(np.square(np.asarray(p.meas_std, dtype=np.float64)))
        self._meas = _Measurement(self._H, self._R, _kernel(p.robust, p.robust_k))
        if self.lag is None:
            ip = gtsam.ISAM2Params()
            ip.setRelinearizeThreshold(1e-3)
            ip.relinearizeSkip = 1
            self._solver = gtsam.ISAM2(ip)
        else:
            ip = gtsam.ISAM2Params()
            ip.setRelinearizeThreshold(1e-3)
            ip.relinearizeSkip = 1
            self._solver = gtsam.IncrementalFixedLagSmoother(float(self.lag), ip)

    def add(self, frame: int, box: ArrayLike | None) -> None:
        """Add ``frame`` (the next frame after the last one added, gaps filled with states
        that have no detection) with its detected box ``[x1, y1, x2, y2]`` px, or ``None``."""
        frame = int(frame)
        if self._last is not None and frame <= self._last:
            raise ValueError(f"StreamSmoother.add: frame {frame} not after {self._last}")
        z = None if box is None else box_to_z(np.asarray(box, dtype=np.float64))
        if self._first is None:
            if z is None:
                raise ValueError("StreamSmoother.add: the first frame needs a detection")
            self._first = frame
        graph, values = gtsam.NonlinearFactorGraph(), gtsam.Values()
        stamps = gtsam.FixedLagSmootherKeyTimestampMap()
        start = frame if self._last is None else self._last + 1
        eye = np.eye(STATE_DIM)
        for t in range(start, frame + 1):
            k = gtsam.symbol(_X, t - self._first)
            if self._last_x is None:
                m0 = np.zeros(STATE_DIM)
                assert z is not None
                m0[:MEAS_DIM] = z
                P0 = np.diag(np.square(np.asarray(self.params.prior_std, dtype=np.float64)))
                graph.add(gtsam.PriorFactorVector(k, m0, gtsam.noiseModel.Gaussian.Covariance(P0)))
                x0 = m0
            else:
                kp = gtsam.symbol(_X, t - 1 - self._first)
                graph.add(_linear_factor([kp, k], [-self._F, eye], np.zeros(STATE_DIM),
                                         gtsam.noiseModel.Gaussian.Covariance(self._Q)))
                x0 = self._F @ self._last_x
            if t == frame and z is not None:
                graph.add(self._meas.factor(k, z))
                x0 = x0.copy()
                x0[:MEAS_DIM] = z
            values.insert(k, x0)
            stamps.insert((k, float(t)))
            self._last_x = x0
        if self.lag is None:
            self._solver.update(graph, values)
        else:
            self._solver.update(graph, values, stamps)
        self._last = frame
        self._last_x = self._estimate_vector(frame)

    def _estimate_vector(self, frame: int) -> FloatArray:
        assert self._first is not None
        est = self._solver.calculateEstimate()
        return np.asarray(est.atVector(gtsam.symbol(_X, frame - self._first)), dtype=np.float64)

    def estimate(self, frame: int) -> tuple[FloatArray, FloatArray]:
        """The state (8,) and its marginal covariance (8, 8) at ``frame`` given every frame added
        so far."""
        if self._first is None or self._last is None or not self._first <= frame <= self._last:
            raise ValueError(f"StreamSmoother.estimate: frame {frame} not added")
        if self.lag is not None and frame <= self._last - self.lag:
            raise ValueError(f"StreamSmoother.estimate: frame {frame} left the {self.lag}-frame "
                             f"window (marginalised out)")
        k = gtsam.symbol(_X, frame - self._first)
        cov = np.asarray(self._solver.marginalCovariance(k), dtype=np.float64)
        return self._estimate_vector(frame), 0.5 * (cov + cov.T)
