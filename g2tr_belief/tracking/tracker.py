"""The multi-object tracker: struct-of-arrays Kalman tracks with birth, coasting, dormancy.

One :class:`MultiObjectTracker` holds every track as rows of a few arrays (states ``x`` (N, 8),
covariances ``P`` (N, 8, 8), ids, status, counters, class evidence, appearance). A frame costs
one batched predict, one cost matrix over all tracks and detections, one gated assignment and one
batched update; there is no Python loop over tracks.

Lifecycle
---------
``TENTATIVE`` (born from an unmatched detection) becomes ``CONFIRMED`` after ``birth_hits`` hits;
a tentative track dies (is removed) when its existence log-odds falls under ``death_logodds`` or
it misses more than ``tentative_max_misses`` frames in a row. A confirmed track that is not seen
is ``COASTING``: it moves on its prediction with the velocity damped by ``velocity_damping`` per
frame. After ``max_coast`` unseen frames it becomes ``DORMANT``: its box is frozen at its last
estimate from a detection, velocity zero, and it is given a wide covariance (``dormant_pos_std``,
``dormant_size_std``) so that the object hidden under a cup or behind a hand is re-identified when
it reappears at or near the same place, by location, class and appearance, at an extra cost
``dormant_cost``. Confirmed tracks are never deleted by the tracker; :meth:`drop` is the caller's.

Costs
-----
For track ``i`` and detection ``j`` the cost (nats) is the Gaussian negative log-likelihood of the
box, ``0.5 (d2_ij + log |S_i|)``, plus ``-log p(label_j | track i)`` when labels are given, plus
``appearance_weight * (1 - cos(a_i, a_j))`` when appearance vectors are given. Pairs with
``d2_ij`` over the track's gate (``gate_d2``, or ``dormant_gate_d2`` for dormant/frozen tracks)
never match. A detection from a single-object tracker run (``run_ids``) gets ``-run_bonus`` on
the track its run was joined to, and that pair's gate widens to ``run_gate_d2`` with the
Mahalanobis term dropped inside it (the run's own continuity is the evidence); if the run's
detection lands on another track (it jumped implausibly far), the step records a
:class:`RunSwitch`.

Noise
-----
Process and measurement noise scale with the track's size ``s = sqrt(w h)`` (px, floored at
``min_scale_px``), as explained in :mod:`g2tr_belief.tracking.kalman`.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import asdict, dataclass, fields
from enum import IntEnum
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray
from scipy.special import logsumexp

from g2tr_belief.tracking.association import gated_assignment
from g2tr_belief.tracking.kalman import cv_model, z_to_box

__all__ = [
    "TrackStatus",
    "TrackerParams",
    "RunSwitch",
    "StepResult",
    "TrackHistory",
    "MultiObjectTracker",
    "TrackerError",
]

FloatArray = NDArray[np.float64]
IntArray = NDArray[np.int64]
BoolArray = NDArray[np.bool_]

_STATE_VERSION = 1


class TrackerError(ValueError):
    """Bad input to the tracker: names the argument (field) and the reason."""


class TrackStatus(IntEnum):
    """Lifecycle state of a track (stored as int8 in :attr:`MultiObjectTracker.status`)."""

    TENTATIVE = 0
    CONFIRMED = 1
    COASTING = 2
    DORMANT = 3


@dataclass(frozen=True, slots=True)
class TrackerParams:
    """Every parameter of :class:`MultiObjectTracker`.

    Sizes are fractions of the track's size ``s = sqrt(w h)`` px unless the name says px.

    Attributes
    ----------
    accel_std_pos : float
        White acceleration std of the centre, fraction of ``s`` per frame^2.
    accel_std_size : float
        White acceleration std of width and height, fraction of ``s`` per frame^2.
    meas_std_pos : float
        Detection centre error std, fraction of ``s``.
    meas_std_size : float
        Detection width/height error std, fraction of ``s``.
    min_scale_px : float
        Floor on ``s`` (px) so tiny boxes keep a usable noise.
    init_pos_std, init_size_std : float
        Std of a newborn track's centre and size, fraction of ``s``.
    init_vel_std : float
        Std of a newborn track's velocities (unknown at birth), fraction of ``s`` per frame.
    gate_d2 : float
        Squared Mahalanobis gate for live tracks. 40 is far out in the chi-square(4) tail
        (p ~ 1e-7), wider than the usual 0.999 quantile (18.5) so that a track survives an
        instant manoeuvre the constant-velocity model cannot predict (a bounce, a push by a
        hand); the cost still ranks candidates by likelihood. On the bench stream, 18.5 lost
        tracks at wall bounces (5 identity switches in 2,000 frames at seed 0), 40 lost none.
    dormant_gate_d2 : float
        Gate for dormant and frozen tracks (on their wide covariance).
    dormant_pos_std, dormant_size_std : float
        Std of the centre and size of a dormant or frozen track, fraction of ``s``: how far from
        where it vanished it may reappear and still be re-identified.
    dormant_cost : float
        Extra cost (nats) of giving a detection to a dormant/frozen track rather than a live one.
    max_cost : float
        Price (nats) of leaving a gated pair unmatched, see :func:`associate`; large means
        "match as many gated pairs as possible, then minimise cost".
    birth_hits : int
        Hits (frames matched, including the birth) that confirm a tentative track.
    birth_min_score : float
        Detections scoring under this may update tracks but never start one.
    tentative_max_misses : int
        A tentative track missing more consecutive frames than this dies.
    max_coast : int
        Frames a confirmed track coasts unseen before it becomes dormant.
    velocity_damping : float
        Factor on a coasting track's velocity per unseen frame, in (0, 1].
    p_detect : float
        Probability an existing object is detected in a frame (existence update).
    p_false : float
        Probability a clutter source yields a detection again in a frame (existence update).
    birth_logodds : float
        Existence log-odds of a newborn track.
    death_logodds : float
        A tentative track whose existence log-odds falls below this dies.
    class_accuracy : float
        Probability a detector's label is the object's class.
    class_alternatives : int
        Number of other labels a wrong label spreads over (uniformly).
    appearance_weight : float
        Cost (nats) per unit of cosine distance between appearance vectors.
    appearance_rate : float
        Weight of a new appearance vector in a track's running mean, in (0, 1].
    dormant_appearance_gate : float
        Largest cosine distance at which a dormant/frozen track can be re-identified (when both
        sides have appearance).
    run_bonus : float
        Cost reduction (nats) for a run's detection on the track that run was joined to; inside
        ``run_gate_d2`` that pair's cost also drops the Mahalanobis term (a run is one object).
    run_gate_d2 : float
        Gate for a run's detection on its own track (400: 20 standard deviations); beyond it the
        run is taken to have jumped to another object and a :class:`RunSwitch` is recorded.
    frozen_matchable : bool
        Whether a detection can re-identify a frozen (held) track, which then unfreezes.
    """

    accel_std_pos: float = 0.02
    accel_std_size: float = 0.01
    meas_std_pos: float = 0.05
    meas_std_size: float = 0.05
    min_scale_px: float = 4.0
    init_pos_std: float = 0.1
    init_size_std: float = 0.1
    init_vel_std: float = 0.1
    gate_d2: float = 40.0
    dormant_gate_d2: float = 18.47
    dormant_pos_std: float = 0.3
    dormant_size_std: float = 0.25
    dormant_cost: float = 3.0
    max_cost: float = 1.0e6
    birth_hits: int = 3
    birth_min_score: float = 0.3
    tentative_max_misses: int = 1
    max_coast: int = 10
    velocity_damping: float = 0.9
    p_detect: float = 0.9
    p_false: float = 0.3
    birth_logodds: float = 0.0
    death_logodds: float = -1.5
    class_accuracy: float = 0.8
    class_alternatives: int = 10
    appearance_weight: float = 4.0
    appearance_rate: float = 0.1
    dormant_appearance_gate: float = 0.5
    run_bonus: float = 10.0
    run_gate_d2: float = 400.0
    frozen_matchable: bool = True

    def __post_init__(self) -> None:
        positive = ("accel_std_pos", "accel_std_size", "meas_std_pos", "meas_std_size",
                    "min_scale_px", "init_pos_std", "init_size_std", "init_vel_std", "gate_d2",
                    "dormant_gate_d2", "dormant_pos_std", "dormant_size_std", "max_cost",
                    "run_gate_d2")
        for name in positive:
            v = getattr(self, name)
            if not (isinstance(v, int | float) and math.isfinite(v) and v > 0):
                raise TrackerError(f"TrackerParams: field '{name}': must be finite and > 0, got {v!r}")
        for name in ("dormant_cost", "appearance_weight", "run_bonus"):
            v = getattr(self, name)
            if not (math.isfinite(v) and v >= 0):
                raise TrackerError(f"TrackerParams: field '{name}': must be finite and >= 0, got {v!r}")
        for name in ("birth_hits", "max_coast", "class_alternatives"):
            if int(getattr(self, name)) < 1:
                raise TrackerError(f"TrackerParams: field '{name}': must be >= 1")
        if int(self.tentative_max_misses) < 0:
            raise TrackerError("TrackerParams: field 'tentative_max_misses': must be >= 0")
        for name in ("velocity_damping", "appearance_rate"):
            v = getattr(self, name)
            if not 0 < v <= 1:
                raise TrackerError(f"TrackerParams: field '{name}': must be in (0, 1], got {v!r}")
        for name in ("p_detect", "p_false", "class_accuracy"):
            v = getattr(self, name)
            if not 0 < v < 1:
                raise TrackerError(f"TrackerParams: field '{name}': must be in (0, 1), got {v!r}")
        if not 0 <= self.dormant_appearance_gate <= 2:
            raise TrackerError("TrackerParams: field 'dormant_appearance_gate': must be in [0, 2]")


@dataclass(frozen=True, slots=True)
class RunSwitch:
    """A single-object run whose detection went to a track other than the one it was joined to.

    ``from_track`` is -1 when the run was not joined to any live track; ``to_track`` is the track
    the detection went to (possibly newborn).
    """

    frame: int
    run_id: int
    from_track: int
    to_track: int


@dataclass(frozen=True, slots=True)
class StepResult:
    """What one :meth:`MultiObjectTracker.step` did.

    Attributes
    ----------
    frame : int
    det_track : ndarray of int64, shape (M,)
        Track id each detection went to (a newborn tentative track included), -1 for a detection
        that matched nothing and was too weak to start a track.
    seen : ndarray of int64
        Ids of tracks that received a detection this frame (sorted).
    unseen : ndarray of int64
        Ids of the other tracks alive after the step (sorted).
    born, confirmed, reacquired, dormant, died, unfrozen : ndarray of int64
        Tracks born, newly confirmed, re-identified from dormant/frozen, newly dormant,
        removed (tentative only) and unfrozen by a detection, this frame (sorted).
    switches : tuple of RunSwitch
        Runs whose detection left the track they were joined to (sorted by run id).
    """

    frame: int
    det_track: IntArray
    seen: IntArray
    unseen: IntArray
    born: IntArray
    confirmed: IntArray
    reacquired: IntArray
    dormant: IntArray
    died: IntArray
    unfrozen: IntArray
    switches: tuple[RunSwitch, ...]


@dataclass(frozen=True, slots=True)
class TrackHistory:
    """Boxes one track had, in frame order: ``frames`` (T,), ``boxes`` (T, 4) px, ``seen`` (T,).

    A row is written on every frame the track's box changed (predicted, updated or set); between
    rows the box stayed where the earlier row put it (dormant or frozen).
    """

    frames: IntArray
    boxes: FloatArray
    seen: BoolArray


def _readonly(a: np.ndarray) -> np.ndarray:
    a.setflags(write=False)
    return a


_EMPTY_I = _readonly(np.empty(0, dtype=np.int64))

# Status codes as plain ints: enum attribute lookups cost microseconds on the hot path.
_TENT, _CONF, _COAST, _DORM = (int(s) for s in TrackStatus)

# Integer columns of the per-track int table ``_iv`` (N, 8).
_ID, _ST, _HITS, _FIRST, _LAST, _FROZEN, _RUN, _HASAPP = range(8)
_NI = 8
_INT_NAMES = ("ids", "status", "hits", "first_seen", "last_seen", "frozen", "run", "has_app")
# Float columns of ``_fv`` (N, 5): existence log-odds, then the last [cx, cy, w, h] estimated
# from a detection (where a dormant track is frozen).
_EXIST = 0
_NF = 5

try:  # The batched LAPACK gufuncs without numpy.linalg's per-call wrapper (2-3x cheaper on 4x4).
    from numpy.linalg import _umath_linalg as _ul

    def _inv(a: FloatArray) -> FloatArray:
        return _ul.inv(a, signature="d->d")

    def _det(a: FloatArray) -> FloatArray:
        return _ul.det(a, signature="d->d")

    _inv(np.eye(4)[None])
except Exception:  # pragma: no cover - other numpy layouts
    _inv = np.linalg.inv  # type: ignore[assignment]
    _det = np.linalg.det  # type: ignore[assignment]


class MultiObjectTracker:
    """Multi-object tracker over box detections; see the module docstring.

    Rows are kept in increasing id order (births append, deaths compact), so every per-track
    array and every id list in a :class:`StepResult` comes out sorted without sorting.

    Parameters
    ----------
    params : TrackerParams, optional
        All parameters; defaults when omitted.
    capacity : int
        Initial number of track rows allocated (grown by doubling).
    """

    def __init__(self, params: TrackerParams | None = None, capacity: int = 32) -> None:
        self.params = params if params is not None else TrackerParams()
        cap = max(int(capacity), 1)
        self._n = 0
        self._next_id = 0
        self._frame = -1  # last frame stepped; -1 before the first
        self._x = np.zeros((cap, 8))
        self._P = np.zeros((cap, 8, 8))
        self._iv = np.zeros((cap, _NI), dtype=np.int64)
        self._fv = np.zeros((cap, _NF))
        self._vocab: list[str] = []
        self._label_index: dict[str, int] = {}
        self._counts = np.zeros((cap, 4))  # labelled detections per (track, label)
        self._app_dim = 0
        self._app = np.zeros((cap, 0))
        self._n_still = 0  # rows that are dormant or frozen (not predicted)
        self._s2_last = np.zeros(0)  # s^2 of every row before this frame's predict
        # Append-only history log, frame-major: frame, id, [cx, cy, w, h], seen.
        self._h_n = 0
        self._h_frame = np.zeros(1024, dtype=np.int64)
        self._h_id = np.zeros(1024, dtype=np.int64)
        self._h_z = np.zeros((1024, 4))
        self._h_seen = np.zeros(1024, dtype=bool)
        self._build_constants()

    # ------------------------------------------------------------------ constants
    def _build_constants(self) -> None:
        p = self.params
        self._accel = (p.accel_std_pos, p.accel_std_pos, p.accel_std_size, p.accel_std_size)
        self._Qu: dict[int, FloatArray] = {}
        self._Fdt: dict[int, tuple[FloatArray, FloatArray]] = {}
        self._Ru_diag = np.array([p.meas_std_pos, p.meas_std_pos, p.meas_std_size,
                                  p.meas_std_size]) ** 2
        self._P0u_diag = np.array([p.init_pos_std, p.init_pos_std, p.init_size_std,
                                   p.init_size_std] + [p.init_vel_std] * 4) ** 2
        # A tiny velocity variance keeps a dormant covariance positive definite.
        self._Pdu_diag = np.array([p.dormant_pos_std, p.dormant_pos_std, p.dormant_size_std,
                                   p.dormant_size_std, 1e-3, 1e-3, 1e-3, 1e-3]) ** 2
        self._P0u = np.diag(self._P0u_diag)
        self._min_s2 = p.min_scale_px**2
        self._row_template = np.array([0, _TENT if p.birth_hits > 1 else _CONF, 1, 0, 0, 0, -1, 0],
                                      dtype=np.int64)
        a, k = p.class_accuracy, p.class_alternatives
        self._beta = math.log(a * k / (1.0 - a))
        self._p_wrong = (1.0 - a) / k
        self._hit_lo = math.log(p.p_detect / p.p_false)
        self._miss_lo = math.log((1.0 - p.p_detect) / (1.0 - p.p_false))

    def _q_unit(self, dt: int) -> FloatArray:
        """Process noise per unit size^2 for a step of ``dt`` frames (cached)."""
        q = self._Qu.get(dt)
        if q is None:
            q = cv_model(float(dt), self._accel).Q
            if len(self._Qu) < 64:
                self._Qu[dt] = q
        return q

    # ------------------------------------------------------------------ storage
    def _arrays(self) -> tuple[str, ...]:
        return ("_x", "_P", "_iv", "_fv", "_counts", "_app")

    def _grow_rows(self, need: int) -> None:
        cap = self._x.shape[0]
        if need <= cap:
            return
        new = max(need, 2 * cap)
        for name in self._arrays():
            old = getattr(self, name)
            arr = np.zeros((new,) + old.shape[1:], dtype=old.dtype)
            arr[:cap] = old
            setattr(self, name, arr)

    def _grow_vocab(self, need: int) -> None:
        L = self._counts.shape[1]
        if need <= L:
            return
        arr = np.zeros((self._counts.shape[0], max(need, 2 * L)))
        arr[:, :L] = self._counts
        self._counts = arr

    def _log_rows(self, frame: int, rows: IntArray | slice, seen: BoolArray | bool) -> None:
        ids = self._iv[rows, _ID]
        k = ids.shape[0]
        if k == 0:
            return
        h = self._h_n
        if h + k > self._h_frame.shape[0]:
            new = max(h + k, 2 * self._h_frame.shape[0])
            for name in ("_h_frame", "_h_id", "_h_z", "_h_seen"):
                old = getattr(self, name)
                arr = np.zeros((new,) + old.shape[1:], dtype=old.dtype)
                arr[:h] = old[:h]
                setattr(self, name, arr)
        e = h + k
        self._h_frame[h:e] = frame
        self._h_id[h:e] = ids
        self._h_z[h:e] = self._x[rows, :4]
        self._h_seen[h:e] = seen
        self._h_n = e

    def _compact(self, keep: BoolArray) -> None:
        """Remove the rows where ``keep`` is False, preserving order (so ids stay sorted)."""
        n = self._n
        m = int(keep.sum())
        if keep[:m].all():  # only tail rows go (the usual case: last frame's clutter births)
            self._n = m
            return
        for name in self._arrays():
            arr = getattr(self, name)
            if arr.shape[1]:
                arr[:m] = arr[:n][keep]
        self._n = m

    def _s2(self, x: FloatArray) -> FloatArray:
        """Squared size ``s^2 = |w h|`` (px^2), floored at ``min_scale_px^2``, shape (N,)."""
        s2 = x[:, 2] * x[:, 3]
        np.abs(s2, out=s2)
        return np.maximum(s2, self._min_s2, out=s2)

    def _predict_inplace(self, x: FloatArray, P: FloatArray, dt: int, symmetrise: bool) -> None:
        """Constant-velocity predict of rows ``x`` (k, 8), ``P`` (k, 8, 8), in place.

        ``symmetrise=False`` leaves ``F P F^T`` symmetric only to rounding; the step does that
        when the Joseph update (which symmetrises) follows for every row.
        """
        s2 = self._s2(x)
        self._s2_last = s2
        F, FT = self._F(dt)
        if dt == 1:
            x[:, :4] += x[:, 4:]
        else:
            x[:, :4] += dt * x[:, 4:]
        Pn = np.matmul(np.matmul(F, P), FT)
        if symmetrise:
            Pn += np.swapaxes(Pn, 1, 2)
            Pn *= 0.5
        Pn += s2[:, None, None] * self._q_unit(dt)
        P[...] = Pn

    def _F(self, dt: int) -> tuple[FloatArray, FloatArray]:
        m = self._Fdt.get(dt)
        if m is None:
            F = cv_model(float(dt)).F
            m = (F, np.ascontiguousarray(F.T))
            if len(self._Fdt) < 64:
                self._Fdt[dt] = m
        return m

    # ------------------------------------------------------------------ the hot path
    def step(
        self,
        frame: int,
        boxes: ArrayLike,
        scores: ArrayLike,
        labels: Sequence[str] | None = None,
        appearance: ArrayLike | None = None,
        run_ids: ArrayLike | None = None,
    ) -> StepResult:
        """Advance to ``frame`` and assign its detections.

        Parameters
        ----------
        frame : int
            Frame index, strictly greater than the last one stepped.
        boxes : array_like, shape (M, 4)
            Detections ``[x1, y1, x2, y2]`` px, finite, ``x2 > x1`` and ``y2 > y1``.
        scores : array_like, shape (M,)
            Detector confidences in [0, 1].
        labels : sequence of str, length M, optional
            Class word per detection.
        appearance : array_like, shape (M, K), optional
            Appearance vector per detection (e.g. an HSV histogram); compared by cosine.
        run_ids : array_like of int, shape (M,), optional
            Single-object run id per detection, -1 for detections from no run.

        Returns
        -------
        StepResult
        """
        p = self.params
        frame = int(frame)
        if frame <= self._frame:
            raise TrackerError(f"step: field 'frame': {frame} is not after the last frame {self._frame}")
        B = np.asarray(boxes, dtype=np.float64)
        if B.ndim != 2 or B.shape[1] != 4:
            if B.size != 0:
                raise TrackerError(f"step: field 'boxes': expected shape (M, 4), got {B.shape}")
            B = B.reshape(0, 4)
        M = B.shape[0]
        sc = np.asarray(scores, dtype=np.float64).reshape(-1)
        if sc.shape[0] != M:
            raise TrackerError(f"step: field 'scores': expected {M} scores, got {sc.shape[0]}")
        z = np.empty((M, 4))
        np.subtract(B[:, 2:], B[:, :2], out=z[:, 2:])
        np.add(B[:, :2], B[:, 2:], out=z[:, :2])
        z[:, :2] *= 0.5
        # One reduction finds any NaN/inf (a sum of pixel coordinates cannot overflow).
        if M and not (math.isfinite(z.sum()) and z[:, 2:].min() > 0):
            raise TrackerError("step: field 'boxes': every box must be finite with x2 > x1 and y2 > y1")
        lab = self._label_indices(labels, M) if labels is not None else None
        app = self._unit_appearance(appearance, M) if appearance is not None else None
        runs: IntArray | None = None
        if run_ids is not None:
            runs = np.asarray(run_ids, dtype=np.int64).reshape(-1)
            if runs.shape[0] != M:
                raise TrackerError(f"step: field 'run_ids': expected {M} ids, got {runs.shape[0]}")
            if not (runs >= 0).any():
                runs = None

        dt = frame - self._frame if self._frame >= 0 else 1
        self._frame = frame
        n = self._n
        x = self._x[:n]
        P = self._P[:n]
        iv = self._iv[:n]
        st = iv[:, _ST]
        still: BoolArray | None = None

        # --- predict every row that is not dormant or frozen; coasting velocity damped
        if n:
            if self._n_still:
                still = (iv[:, _FROZEN] != 0) | (st == _DORM)
            coast = st == _COAST
            if still is not None:
                coast &= ~still
            if coast.any():
                ci = coast.nonzero()[0]
                d = p.velocity_damping**dt
                x[ci, 4:] *= d
                P[ci, 4:, :] *= d
                P[ci, :, 4:] *= d
            # With detections, the masked Joseph update below symmetrises every row.
            sym = M == 0
            if still is None:
                self._predict_inplace(x, P, dt, sym)
            else:
                # Still rows have zero velocity, so predicting them leaves x unchanged; their
                # covariance is put back. Cheaper than gathering the moving rows.
                sr = still.nonzero()[0]
                P_still = P[sr]
                self._predict_inplace(x, P, dt, sym)
                P[sr] = P_still

        # --- one cost matrix, one assignment
        r: IntArray = _EMPTY_I
        c: IntArray = _EMPTY_I
        if n and M:
            # R scales with the track's size at its last estimate (the size Q used too).
            s2 = self._s2_last
            Rd = s2[:, None] * self._Ru_diag  # (n, 4): diagonal of R per track
            S = P[:, :4, :4].copy()
            S.reshape(n, 16)[:, ::5] += Rd
            Sinv = _inv(S)
            y = z[None, :, :] - x[:, None, :4]  # (n, M, 4)
            d2 = np.matmul(y, Sinv)
            d2 *= y
            d2 = d2.sum(axis=2)  # (n, M) squared Mahalanobis distances
            row_cost = 0.5 * np.log(_det(S))
            if still is None:
                infeasible = d2 > p.gate_d2
            else:
                gate = np.where(still, p.dormant_gate_d2, p.gate_d2)
                if not p.frozen_matchable:
                    gate[iv[:, _FROZEN] != 0] = -1.0
                row_cost += p.dormant_cost * still
                infeasible = d2 > gate[:, None]
            cost = 0.5 * d2
            cost += row_cost[:, None]
            if lab is not None and self._vocab:
                logp = self._counts[:n, : len(self._vocab)] * self._beta
                logp -= logsumexp(logp, axis=1, keepdims=True)
                pl = np.exp(logp[:, lab])  # p(class = label_j | track i), (n, M)
                cost -= np.log(pl * p.class_accuracy + (1.0 - pl) * self._p_wrong)
            if app is not None:
                ha = iv[:, _HASAPP] != 0
                if ha.any():
                    cd = 1.0 - self._app[:n] @ app.T
                    cost += np.where(ha[:, None], p.appearance_weight * cd, 0.0)
                    if still is not None:
                        infeasible |= (still & ha)[:, None] & (cd > p.dormant_appearance_gate)
            if runs is not None:
                bound = (iv[:, _RUN, None] == runs[None, :]) & (runs >= 0)[None, :]
                if bound.any():
                    ok_run = bound & (d2 <= p.run_gate_d2)
                    # Inside the run gate the run's own continuity replaces the motion distance.
                    cost -= np.where(ok_run, p.run_bonus + 0.5 * d2, 0.0)
                    infeasible &= ~ok_run
            cost[infeasible] = p.max_cost
            r, c = gated_assignment(cost, p.max_cost)

        # --- update the matched rows (Joseph form), re-initialise re-identified still rows.
        # All rows go through one batched update with the gain of unmatched rows set to zero:
        # for them A = I and K R K^T = 0, so P and x come out unchanged (and symmetrised),
        # which is cheaper than gathering and scattering the matched rows.
        reacq = unfrozen = confirmed_now = _EMPTY_I
        ids_r = iv[r, _ID]
        if n and M:
            if still is not None and r.size:
                is_still = still[r]
                re_r, re_c = r[is_still], c[is_still]
                ru, cu = r[~is_still], c[~is_still]
            else:
                re_r = _EMPTY_I
                ru, cu = r, c
            K = np.matmul(P[:, :, :4], Sinv)  # (n, 8, 4)
            if ru.size < n:
                gain_on = np.zeros(n)
                gain_on[ru] = 1.0
                K *= gain_on[:, None, None]
            col_of = np.zeros(n, dtype=np.intp)
            col_of[ru] = cu
            innov = z[col_of]
            innov -= x[:, :4]
            x += np.matmul(K, innov[:, :, None])[:, :, 0]
            A = np.zeros((n, 8, 8))
            np.negative(K, out=A[:, :, :4])
            A.reshape(n, 64)[:, ::9] += 1.0  # A = I - K H
            Pn = np.matmul(np.matmul(A, P), A.transpose(0, 2, 1))
            Pn += np.matmul(K * Rd[:, None, :], K.transpose(0, 2, 1))
            np.add(Pn, Pn.transpose(0, 2, 1), out=P)
            P *= 0.5
        if r.size:
            if re_r.size:
                self._init_rows(re_r, z[re_c])
                reacq = iv[re_r, _ID]
                fz = iv[re_r, _FROZEN] != 0
                if fz.any():
                    unfrozen = reacq[fz]
                    iv[re_r, _FROZEN] = 0
                self._n_still -= int(re_r.size)
                iv[re_r, _ST] = _CONF
            hits = iv[r, _HITS] + 1
            iv[r, _HITS] = hits
            iv[r, _LAST] = frame
            self._fv[r, _EXIST] += self._hit_lo
            self._fv[r, 1:5] = x[r, :4]
            st_r = iv[r, _ST]
            tent = st_r == _TENT
            promote = tent & (hits >= p.birth_hits)
            if promote.any():
                confirmed_now = ids_r[promote]
            iv[r, _ST] = np.where(tent & ~promote, _TENT, _CONF)
            if lab is not None:
                self._counts[r, lab[c]] += 1.0
            if app is not None:
                had = iv[r, _HASAPP] != 0
                new = np.where(had[:, None],
                               (1.0 - p.appearance_rate) * self._app[r] + p.appearance_rate * app[c],
                               app[c])
                nrm = np.linalg.norm(new, axis=1)
                self._app[r] = new / np.where(nrm > 0, nrm, 1.0)[:, None]
                iv[r, _HASAPP] = 1

        switches: tuple[RunSwitch, ...] = ()
        if runs is not None and r.size:
            switches = self._bind_runs(frame, r, runs[c])

        # --- unmatched rows: existence, coasting -> dormant, tentative deaths
        died = went_dormant = unseen = _EMPTY_I
        seen_mask = np.zeros(0, dtype=bool)
        if n:
            seen_mask = np.zeros(n, dtype=bool)
            seen_mask[r] = True
            unm = ~seen_mask
            unm_live = unm if still is None else unm & ~still
            dead_rows = _EMPTY_I
            if unm_live.any():
                rows = unm_live.nonzero()[0]
                ex = self._fv[rows, _EXIST] + self._miss_lo
                self._fv[rows, _EXIST] = ex
                tent = iv[rows, _ST] == _TENT
                misses = frame - iv[rows, _LAST]
                dead = tent & ((ex < p.death_logodds) | (misses > p.tentative_max_misses))
                to_dormant = ~tent & (misses > p.max_coast)
                iv[rows[~tent & ~to_dormant], _ST] = _COAST
                if to_dormant.any():
                    dr = rows[to_dormant]
                    self._make_dormant(dr)
                    went_dormant = iv[dr, _ID]
                if dead.any():
                    dead_rows = rows[dead]
                    died = iv[dead_rows, _ID]
            if dead_rows.size:
                unm[dead_rows] = False
                unseen = iv[unm, _ID]
                keep_rows = np.ones(n, dtype=bool)
                keep_rows[dead_rows] = False
                self._compact(keep_rows)
                seen_mask = seen_mask[keep_rows]
                if still is not None:
                    still = still[keep_rows]
            else:
                unseen = iv[unm, _ID]

        # --- births from unmatched detections, in a canonical (detection-order-free) order
        det_track = np.full(M, -1, dtype=np.int64)
        det_track[c] = ids_r
        born = _EMPTY_I
        if M:
            if r.size:
                free = np.ones(M, dtype=bool)
                free[c] = False
                free &= sc >= p.birth_min_score
            else:
                free = sc >= p.birth_min_score
            if free.any():
                cand = free.nonzero()[0]
                if cand.size > 1:
                    bc = B[cand]
                    cand = cand[np.lexsort((sc[cand], bc[:, 3], bc[:, 2], bc[:, 1], bc[:, 0]))]
                born = self._birth(frame, z[cand], cand, lab, app)
                det_track[cand] = born
                if runs is not None:
                    rr = runs[cand]
                    if (rr >= 0).any():
                        rows_b = np.arange(self._n - cand.size, self._n)
                        switches = tuple(sorted(switches + self._bind_runs(frame, rows_b, rr),
                                                key=lambda w: (w.run_id, w.to_track)))
        # --- history: one block per frame, every row whose box changed (born ones included)
        n_old = self._n - born.size
        if still is None:
            if born.size:
                self._log_rows(frame, slice(0, self._n), np.concatenate([seen_mask, np.ones(born.size, dtype=bool)]) if n_old else True)
            elif n_old:
                self._log_rows(frame, slice(0, n_old), seen_mask)
        else:
            ch = (seen_mask | ~still).nonzero()[0]
            if born.size:
                ch = np.concatenate([ch, np.arange(n_old, self._n)])
                seen_ch = np.concatenate([seen_mask, np.ones(born.size, dtype=bool)])[ch]
            else:
                seen_ch = seen_mask[ch]
            self._log_rows(frame, ch, seen_ch)
        seen = ids_r if not born.size else np.concatenate([ids_r, born])
        return StepResult(frame=frame, det_track=det_track, seen=seen, unseen=unseen, born=born,
                          confirmed=confirmed_now, reacquired=reacq, dormant=went_dormant,
                          died=died, unfrozen=unfrozen, switches=switches)

    def _label_indices(self, labels: Sequence[str], M: int) -> IntArray:
        if len(labels) != M:
            raise TrackerError(f"step: field 'labels': expected {M} labels, got {len(labels)}")
        li = self._label_index
        for w in labels:
            if w not in li:
                if not isinstance(w, str):
                    raise TrackerError(f"step: field 'labels': expected str, got {type(w).__name__}")
                li[w] = len(self._vocab)
                self._vocab.append(w)
        self._grow_vocab(len(self._vocab))
        return np.fromiter((li[w] for w in labels), dtype=np.int64, count=M)

    def _unit_appearance(self, appearance: ArrayLike, M: int) -> FloatArray:
        app = np.array(appearance, dtype=np.float64)
        if app.ndim != 2 or app.shape[0] != M or not np.isfinite(app).all():
            raise TrackerError(f"step: field 'appearance': expected finite (M={M}, K), got shape {app.shape}")
        if self._app_dim == 0:
            self._app_dim = app.shape[1]
            self._app = np.zeros((self._x.shape[0], self._app_dim))
        elif app.shape[1] != self._app_dim:
            raise TrackerError(f"step: field 'appearance': expected K={self._app_dim}, got {app.shape[1]}")
        nrm = np.linalg.norm(app, axis=1)
        app /= np.where(nrm > 0, nrm, 1.0)[:, None]
        return app

    # ------------------------------------------------------------------ lifecycle helpers
    def _diag_cov(self, s2: FloatArray, unit_diag: FloatArray) -> FloatArray:
        """Diagonal covariances ``s2_i * diag(unit_diag)``, shape (k, 8, 8)."""
        return s2[:, None, None] * np.diag(unit_diag)

    def _init_rows(self, rows: IntArray, z: FloatArray) -> None:
        """(Re)initialise rows from measurements ``z`` (k, 4): zero velocity, birth covariance."""
        self._x[rows, :4] = z
        self._x[rows, 4:] = 0.0
        self._P[rows] = self._diag_cov(self._s2(z), self._P0u_diag)

    def _make_dormant(self, rows: IntArray) -> None:
        """Freeze rows at their last estimate from a detection, with the wide dormant covariance."""
        self._x[rows, :4] = self._fv[rows, 1:5]
        self._x[rows, 4:] = 0.0
        self._P[rows] = self._diag_cov(self._s2(self._x[rows]), self._Pdu_diag)
        already = self._iv[rows, _FROZEN] != 0
        self._iv[rows, _ST] = _DORM
        self._n_still += int((~already).sum())

    def _birth(self, frame: int, z: FloatArray, cols: IntArray, lab: IntArray | None,
               app: FloatArray | None) -> IntArray:
        k = z.shape[0]
        n0 = self._n
        self._grow_rows(n0 + k)
        e = n0 + k
        ids = np.arange(self._next_id, self._next_id + k, dtype=np.int64)
        self._next_id += k
        self._n = e
        xb = self._x[n0:e]
        xb[:, :4] = z
        xb[:, 4:] = 0.0
        self._P[n0:e] = self._s2(z)[:, None, None] * self._P0u
        blk = self._iv[n0:e]
        blk[:] = self._row_template
        blk[:, _ID] = ids
        blk[:, _FIRST : _LAST + 1] = frame
        fv = self._fv[n0:e]
        fv[:, _EXIST] = self.params.birth_logodds
        fv[:, 1:5] = z
        if self._vocab:  # no row holds label counts before the first label
            self._counts[n0:e] = 0.0
            if lab is not None:
                self._counts[np.arange(n0, e), lab[cols]] = 1.0
        if self._app_dim:
            if app is not None:
                self._app[n0:e] = app[cols]
                blk[:, _HASAPP] = 1
            else:
                self._app[n0:e] = 0.0
        return ids

    def _bind_runs(self, frame: int, rows: IntArray, run_of_row: IntArray) -> tuple[RunSwitch, ...]:
        """Join each row to the run its detection came from; report runs that changed track."""
        out: list[RunSwitch] = []
        run_col = self._iv[: self._n, _RUN]
        sel = ((run_of_row >= 0) & (run_col[rows] != run_of_row)).nonzero()[0]
        for i in sel.tolist():
            row = int(rows[i])
            run = int(run_of_row[i])
            prev = (run_col == run).nonzero()[0]
            run_col[prev] = -1
            run_col[row] = run
            if prev.size:
                out.append(RunSwitch(frame=frame, run_id=run, from_track=int(self._iv[prev[0], _ID]),
                                     to_track=int(self._iv[row, _ID])))
        out.sort(key=lambda w: (w.run_id, w.to_track))
        return tuple(out)

    # ------------------------------------------------------------------ external control
    def _row(self, track_id: int) -> int:
        ids = self._iv[: self._n, _ID]
        r = int(np.searchsorted(ids, int(track_id)))
        if r >= self._n or ids[r] != int(track_id):
            raise TrackerError(f"field 'track_id': no live track {track_id}")
        return r

    def _is_still(self, r: int) -> bool:
        return bool(self._iv[r, _FROZEN] != 0 or self._iv[r, _ST] == _DORM)

    def set_box(self, track_id: int, box: ArrayLike, frozen: bool = True,
                frame: int | None = None) -> None:
        """Put a track's box where the caller says (e.g. a held object at its holder's box).

        Parameters
        ----------
        track_id : int
        box : array_like, shape (4,)
            ``[x1, y1, x2, y2]`` px.
        frozen : bool
            When True the track stops moving on its own prediction and keeps this box (with the
            wide dormant covariance) until :meth:`release`, another ``set_box``, or (with
            ``frozen_matchable``) a detection re-identifies it. When False only the box is moved
            (velocity zeroed) and the track goes on as before.
        frame : int, optional
            Frame recorded in the history; defaults to the last frame stepped.
        """
        r = self._row(track_id)
        b = np.asarray(box, dtype=np.float64).reshape(-1)
        if b.shape != (4,) or not np.isfinite(b).all() or b[2] <= b[0] or b[3] <= b[1]:
            raise TrackerError("set_box: field 'box': expected finite [x1, y1, x2, y2] with "
                               f"x2 > x1, y2 > y1, got {b.tolist()}")
        rows = np.array([r])
        z = np.array([[0.5 * (b[0] + b[2]), 0.5 * (b[1] + b[3]), b[2] - b[0], b[3] - b[1]]])
        was_still = self._is_still(r)
        self._x[r, :4] = z[0]
        self._x[r, 4:] = 0.0
        if frozen:
            self._P[rows] = self._diag_cov(self._s2(z), self._Pdu_diag)
            self._iv[r, _FROZEN] = 1
            if not was_still:
                self._n_still += 1
        elif not was_still:
            self._P[r, 4:, :] = 0.0
            self._P[r, :, 4:] = 0.0
            self._P[r, 4:, 4:] = np.diag(self._s2(z)[0] * self._P0u_diag[4:])
        f = self._frame if frame is None else int(frame)
        self._log_rows(max(f, 0), rows, False)

    def release(self, track_id: int) -> None:
        """Unfreeze a track set by :meth:`set_box`: it waits, dormant, at its current box.

        A tentative track goes back to being predicted (and can die) instead.
        """
        r = self._row(track_id)
        if self._iv[r, _FROZEN] == 0:
            return
        self._iv[r, _FROZEN] = 0
        if self._iv[r, _ST] == _TENT:
            self._n_still -= 1
            return
        self._iv[r, _ST] = _DORM  # still counted in _n_still

    def drop(self, track_id: int) -> None:
        """Delete a track (the caller's decision; the tracker never deletes confirmed tracks)."""
        r = self._row(track_id)
        if self._is_still(r):
            self._n_still -= 1
        keep = np.ones(self._n, dtype=bool)
        keep[r] = False
        self._compact(keep)

    # ------------------------------------------------------------------ accessors
    @property
    def frame(self) -> int:
        """Last frame stepped, -1 before the first."""
        return self._frame

    @property
    def track_ids(self) -> IntArray:
        """Ids of the live tracks, shape (N,), increasing; every per-track array follows it."""
        return _readonly(self._iv[: self._n, _ID].copy())

    @property
    def status(self) -> NDArray[np.int8]:
        """:class:`TrackStatus` codes, shape (N,), aligned with :attr:`track_ids`."""
        return _readonly(self._iv[: self._n, _ST].astype(np.int8))

    @property
    def frozen(self) -> BoolArray:
        """Whether each track is frozen by :meth:`set_box`, shape (N,)."""
        return _readonly(self._iv[: self._n, _FROZEN] != 0)

    @property
    def vocabulary(self) -> tuple[str, ...]:
        """Every label seen so far, in first-seen order."""
        return tuple(self._vocab)

    def boxes_at_current(self) -> FloatArray:
        """Boxes ``[x1, y1, x2, y2]`` px of every live track at the last frame, shape (N, 4)."""
        return z_to_box(self._x[: self._n])

    def state_of(self, track_id: int) -> tuple[FloatArray, FloatArray]:
        """Mean (8,) and covariance (8, 8) of one track's box state (copies)."""
        r = self._row(track_id)
        return self._x[r].copy(), self._P[r].copy()

    def existence_logodds(self, track_id: int) -> float:
        """Existence log-odds: hits add ``log(p_detect / p_false)``, expected misses
        ``log((1 - p_detect) / (1 - p_false))``; dormant and frozen frames add nothing."""
        return float(self._fv[self._row(track_id), _EXIST])

    def class_logp(self, track_id: int) -> dict[str, float]:
        """Log-probability over the label vocabulary for one track (empty before any label).

        From the labels of the detections the track received, each right with probability
        ``class_accuracy`` and otherwise spread over ``class_alternatives`` others, under a
        uniform prior over the vocabulary.
        """
        r = self._row(track_id)
        L = len(self._vocab)
        if L == 0:
            return {}
        lp = self._counts[r, :L] * self._beta
        lp = lp - logsumexp(lp)
        return {w: float(v) for w, v in zip(self._vocab, lp, strict=True)}

    def appearance(self, track_id: int) -> FloatArray | None:
        """Unit-norm running-mean appearance vector (K,) of a track, None if it has none."""
        r = self._row(track_id)
        if self._iv[r, _HASAPP] == 0:
            return None
        return self._app[r].copy()

    def run_of(self, track_id: int) -> int:
        """The single-object run the track is joined to, -1 for none."""
        return int(self._iv[self._row(track_id), _RUN])

    def last_seen(self, track_id: int) -> int:
        """Last frame a detection went to the track."""
        return int(self._iv[self._row(track_id), _LAST])

    def history(self, track_id: int) -> TrackHistory:
        """Every box the track had, in frame order (see :class:`TrackHistory`).

        Also answers for tracks removed since (dead tentative or dropped).
        """
        sel = (self._h_id[: self._h_n] == int(track_id)).nonzero()[0]
        return TrackHistory(frames=_readonly(self._h_frame[sel]),
                            boxes=_readonly(z_to_box(self._h_z[sel])),
                            seen=_readonly(self._h_seen[sel]))

    def box_at(self, track_id: int, frame: int) -> FloatArray | None:
        """The track's box ``[x1, y1, x2, y2]`` px at ``frame`` (None before it was born)."""
        hi = int(np.searchsorted(self._h_frame[: self._h_n], int(frame), side="right"))
        sel = (self._h_id[:hi] == int(track_id)).nonzero()[0]
        if sel.size == 0:
            return None
        return z_to_box(self._h_z[sel[-1]])

    def __len__(self) -> int:
        return self._n

    # ------------------------------------------------------------------ checkpoint
    def to_state(self) -> dict[str, Any]:
        """Everything needed to resume exactly, as arrays and scalars (no pickle needed).

        Keys: ``version``, ``frame``, ``next_id``, ``app_dim``, ``param.<name>`` for every
        :class:`TrackerParams` field, ``vocab`` (str array), per-track arrays (N rows: ``x``,
        ``P``, ``ids``, ``status``, ``hits``, ``first_seen``, ``last_seen``, ``frozen``, ``run``,
        ``has_app``, ``exist``, ``last_z``, ``counts``, ``app``) and the history log
        (``h_frame``, ``h_id``, ``h_z``, ``h_seen``).
        """
        n, h, L = self._n, self._h_n, len(self._vocab)
        d: dict[str, Any] = {"version": _STATE_VERSION, "frame": self._frame,
                             "next_id": self._next_id, "app_dim": self._app_dim}
        for k, v in asdict(self.params).items():
            d[f"param.{k}"] = v
        d["vocab"] = np.array(self._vocab, dtype=str)
        d["x"] = self._x[:n].copy()
        d["P"] = self._P[:n].copy()
        for j, name in enumerate(_INT_NAMES):
            d[name] = self._iv[:n, j].copy()
        d["exist"] = self._fv[:n, _EXIST].copy()
        d["last_z"] = self._fv[:n, 1:5].copy()
        d["counts"] = self._counts[:n, :L].copy()
        d["app"] = self._app[:n].copy()
        d["h_frame"] = self._h_frame[:h].copy()
        d["h_id"] = self._h_id[:h].copy()
        d["h_z"] = self._h_z[:h].copy()
        d["h_seen"] = self._h_seen[:h].copy()
        return d

    @classmethod
    def from_state(cls, d: Mapping[str, Any]) -> MultiObjectTracker:
        """Rebuild a tracker from :meth:`to_state` output (arrays, or lists from JSON)."""
        try:
            version = int(d["version"])
            if version != _STATE_VERSION:
                raise TrackerError(f"from_state: field 'version': {version} is not {_STATE_VERSION}")
            kw = {}
            defaults = TrackerParams()
            for f in fields(TrackerParams):
                v = d[f"param.{f.name}"]
                v = v.item() if isinstance(v, np.ndarray | np.generic) else v
                kw[f.name] = type(getattr(defaults, f.name))(v)
            t = cls(TrackerParams(**kw))
            ids = np.asarray(d["ids"], dtype=np.int64).reshape(-1)
            n = ids.shape[0]
            t._grow_rows(n)
            t._x[:n] = np.asarray(d["x"], dtype=np.float64).reshape(n, 8)
            t._P[:n] = np.asarray(d["P"], dtype=np.float64).reshape(n, 8, 8)
            for j, name in enumerate(_INT_NAMES):
                t._iv[:n, j] = np.asarray(d[name], dtype=np.int64).reshape(n)
            t._fv[:n, _EXIST] = np.asarray(d["exist"], dtype=np.float64).reshape(n)
            t._fv[:n, 1:5] = np.asarray(d["last_z"], dtype=np.float64).reshape(n, 4)
            vocab = [str(w) for w in np.asarray(d["vocab"], dtype=str).reshape(-1)]
            t._vocab = vocab
            t._label_index = {w: i for i, w in enumerate(vocab)}
            t._grow_vocab(len(vocab))
            if vocab:
                t._counts[:n, : len(vocab)] = np.asarray(d["counts"], dtype=np.float64).reshape(n, len(vocab))
            t._app_dim = int(d["app_dim"])
            t._app = np.zeros((t._x.shape[0], t._app_dim))
            if t._app_dim:
                t._app[:n] = np.asarray(d["app"], dtype=np.float64).reshape(n, t._app_dim)
            t._n = n
            t._frame = int(d["frame"])
            t._next_id = int(d["next_id"])
            if n and not np.all(np.diff(ids) > 0):
                raise TrackerError("from_state: field 'ids': must be strictly increasing")
            t._n_still = int(((t._iv[:n, _FROZEN] != 0) | (t._iv[:n, _ST] == _DORM)).sum())
            hf = np.asarray(d["h_frame"], dtype=np.int64).reshape(-1)
            h = hf.shape[0]
            cap = max(h, 1024)
            t._h_frame = np.zeros(cap, dtype=np.int64)
            t._h_id = np.zeros(cap, dtype=np.int64)
            t._h_z = np.zeros((cap, 4))
            t._h_seen = np.zeros(cap, dtype=bool)
            t._h_frame[:h] = hf
            t._h_id[:h] = np.asarray(d["h_id"], dtype=np.int64).reshape(h)
            t._h_z[:h] = np.asarray(d["h_z"], dtype=np.float64).reshape(h, 4)
            t._h_seen[:h] = np.asarray(d["h_seen"], dtype=bool).reshape(h)
            t._h_n = h
        except KeyError as e:
            raise TrackerError(f"from_state: field {e.args[0]!r}: missing") from None
        except TrackerError:
            raise
        except (TypeError, ValueError) as e:
            raise TrackerError(f"from_state: bad value: {e}") from None
        return t
