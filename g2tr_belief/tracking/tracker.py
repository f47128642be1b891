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

from g2tr_belief.tracking.association import associate
from g2tr_belief.tracking.kalman import cv_model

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
        Squared Mahalanobis gate for live tracks; 18.47 is the 0.999 quantile of chi-square(4).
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
    gate_d2: float = 18.47
    dormant_gate_d2: float = 18.47
    dormant_pos_std: float = 0.5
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


class MultiObjectTracker:
    """Multi-object tracker over box detections; see the module docstring.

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
        self._frame = -1  # last frame stepped (or set_box-ed); -1 before the first
        self._x = np.zeros((cap, 8))
        self._P = np.zeros((cap, 8, 8))
        self._ids = np.zeros(cap, dtype=np.int64)
        self._status = np.zeros(cap, dtype=np.int8)
        self._hits = np.zeros(cap, dtype=np.int64)
        self._first_seen = np.zeros(cap, dtype=np.int64)
        self._last_seen = np.zeros(cap, dtype=np.int64)
        self._frozen = np.zeros(cap, dtype=bool)
        self._run = np.full(cap, -1, dtype=np.int64)
        self._exist = np.zeros(cap)  # existence log-odds
        self._last_box = np.zeros((cap, 4))  # box of the last estimate from a detection
        self._vocab: list[str] = []
        self._label_index: dict[str, int] = {}
        self._counts = np.zeros((cap, 4))  # labelled detections per (track, label)
        self._app_dim = 0
        self._app = np.zeros((cap, 0))
        self._has_app = np.zeros(cap, dtype=bool)
        self._row_of: dict[int, int] = {}
        self._n_still = 0  # rows that are dormant or frozen (not predicted)
        # Append-only history log (frame-major).
        self._h_n = 0
        self._h_frame = np.zeros(256, dtype=np.int64)
        self._h_id = np.zeros(256, dtype=np.int64)
        self._h_box = np.zeros((256, 4))
        self._h_seen = np.zeros(256, dtype=bool)
        self._build_constants()

    # ------------------------------------------------------------------ constants
    def _build_constants(self) -> None:
        p = self.params
        F, Q, _ = cv_model(1.0, (p.accel_std_pos, p.accel_std_pos, p.accel_std_size,
                                 p.accel_std_size))
        self._F1 = F
        self._Qu1 = Q  # process noise per unit size^2 for dt = 1
        self._Qdt: dict[int, tuple[FloatArray, FloatArray]] = {1: (F, Q)}
        self._Ru_diag = np.array([p.meas_std_pos, p.meas_std_pos, p.meas_std_size,
                                  p.meas_std_size]) ** 2
        self._P0u_diag = np.array([p.init_pos_std, p.init_pos_std, p.init_size_std,
                                   p.init_size_std] + [p.init_vel_std] * 4) ** 2
        self._Pdu_diag = np.array([p.dormant_pos_std, p.dormant_pos_std, p.dormant_size_std,
                                   p.dormant_size_std, 0.0, 0.0, 0.0, 0.0]) ** 2
        # Small velocity variance keeps a dormant covariance positive definite.
        self._Pdu_diag[4:] = 1e-6
        self._I8 = np.eye(8)
        a, k = p.class_accuracy, p.class_alternatives
        self._beta = math.log(a * k / (1.0 - a))
        self._log_a = math.log(a)
        self._log_wrong = math.log((1.0 - a) / k)
        self._hit_lo = math.log(p.p_detect / p.p_false)
        self._miss_lo = math.log((1.0 - p.p_detect) / (1.0 - p.p_false))

    def _model(self, dt: int) -> tuple[FloatArray, FloatArray]:
        m = self._Qdt.get(dt)
        if m is None:
            p = self.params
            F, Q, _ = cv_model(float(dt), (p.accel_std_pos, p.accel_std_pos, p.accel_std_size,
                                           p.accel_std_size))
            m = (F, Q)
            if len(self._Qdt) < 64:
                self._Qdt[dt] = m
        return m

    # ------------------------------------------------------------------ storage
    def _grow_rows(self, need: int) -> None:
        cap = self._x.shape[0]
        if need <= cap:
            return
        new = max(need, 2 * cap)
        for name in ("_x", "_P", "_ids", "_status", "_hits", "_first_seen", "_last_seen",
                     "_frozen", "_run", "_exist", "_last_box", "_counts", "_app", "_has_app"):
            old = getattr(self, name)
            arr = np.zeros((new,) + old.shape[1:], dtype=old.dtype)
            if name == "_run":
                arr[:] = -1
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
        ids = self._ids[rows]
        k = ids.shape[0]
        if k == 0:
            return
        h = self._h_n
        if h + k > self._h_frame.shape[0]:
            new = max(h + k, 2 * self._h_frame.shape[0])
            for name in ("_h_frame", "_h_id", "_h_box", "_h_seen"):
                old = getattr(self, name)
                arr = np.zeros((new,) + old.shape[1:], dtype=old.dtype)
                arr[:h] = old[:h]
                setattr(self, name, arr)
        self._h_frame[h:h + k] = frame
        self._h_id[h:h + k] = ids
        x = self._x[rows]
        b = self._h_box[h:h + k]
        b[:, 0] = x[:, 0] - 0.5 * x[:, 2]
        b[:, 1] = x[:, 1] - 0.5 * x[:, 3]
        b[:, 2] = x[:, 0] + 0.5 * x[:, 2]
        b[:, 3] = x[:, 1] + 0.5 * x[:, 3]
        self._h_seen[h:h + k] = seen
        self._h_n = h + k

    def _remove_rows(self, rows: IntArray) -> None:
        """Swap-remove rows (tentative deaths); keeps the rest contiguous."""
        for r in np.sort(rows)[::-1]:
            r = int(r)
            last = self._n - 1
            del self._row_of[int(self._ids[r])]
            if r != last:
                for name in ("_x", "_P", "_ids", "_status", "_hits", "_first_seen",
                             "_last_seen", "_frozen", "_run", "_exist", "_last_box", "_counts",
                             "_app", "_has_app"):
                    arr = getattr(self, name)
                    arr[r] = arr[last]
                self._row_of[int(self._ids[r])] = r
            self._run[last] = -1
            self._n = last

    def _scale(self, x: FloatArray) -> FloatArray:
        s = np.sqrt(np.abs(x[:, 2] * x[:, 3]))
        return np.maximum(s, self.params.min_scale_px, out=s)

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
            if B.size == 0:
                B = B.reshape(0, 4)
            else:
                raise TrackerError(f"step: field 'boxes': expected shape (M, 4), got {B.shape}")
        M = B.shape[0]
        sc = np.asarray(scores, dtype=np.float64).reshape(-1)
        if sc.shape[0] != M:
            raise TrackerError(f"step: field 'scores': expected {M} scores, got {sc.shape[0]}")
        if M and not (np.isfinite(B).all() and (B[:, 2] > B[:, 0]).all() and (B[:, 3] > B[:, 1]).all()):
            raise TrackerError("step: field 'boxes': every box must be finite with x2 > x1 and y2 > y1")
        lab: IntArray | None = None
        if labels is not None:
            if len(labels) != M:
                raise TrackerError(f"step: field 'labels': expected {M} labels, got {len(labels)}")
            li = self._label_index
            for w in labels:
                if w not in li:
                    li[w] = len(self._vocab)
                    self._vocab.append(w)
            self._grow_vocab(len(self._vocab))
            lab = np.fromiter((li[w] for w in labels), dtype=np.int64, count=M)
        app: FloatArray | None = None
        if appearance is not None:
            app = np.array(appearance, dtype=np.float64)
            if app.ndim != 2 or app.shape[0] != M or not np.isfinite(app).all():
                raise TrackerError(f"step: field 'appearance': expected finite (M={M}, K), got {app.shape}")
            if self._app_dim == 0:
                self._app_dim = app.shape[1]
                self._app = np.zeros((self._x.shape[0], self._app_dim))
            elif app.shape[1] != self._app_dim:
                raise TrackerError(f"step: field 'appearance': expected K={self._app_dim}, got {app.shape[1]}")
            nrm = np.linalg.norm(app, axis=1)
            app /= np.where(nrm > 0, nrm, 1.0)[:, None]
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
        status = self._status[:n]

        # --- predict (rows not dormant / frozen), velocity damped while coasting
        if n:
            if self._n_still:
                still = self._frozen[:n] | (status == TrackStatus.DORMANT)
                mov = np.flatnonzero(~still)
            else:
                still = None
                mov = None
            F, Qu = self._model(dt)
            coast = status == TrackStatus.COASTING
            if coast.any():
                d = np.where(coast, p.velocity_damping ** dt, 1.0)
                if still is not None:
                    d[still] = 1.0
                x[:, 4:] *= d[:, None]
                P[:, 4:, :] *= d[:, None, None]
                P[:, :, 4:] *= d[:, None, None]
            if mov is None:
                s = self._scale(x)
                x[:, :4] += dt * x[:, 4:]
                Pn = F @ P @ F.T
                Pn += (s * s)[:, None, None] * Qu
                P[...] = Pn
            elif mov.size:
                xm = x[mov]
                s = self._scale(xm)
                xm[:, :4] += dt * xm[:, 4:]
                x[mov] = xm
                Pn = F @ P[mov] @ F.T
                Pn += (s * s)[:, None, None] * Qu
                P[mov] = Pn

        # --- cost matrix
        if not n:
            still = None
        det_track = np.full(M, -1, dtype=np.int64)
        matched_rows = _EMPTY_I
        matched_cols = _EMPTY_I
        un_cols = np.arange(M)
        z = np.empty((M, 4))
        z[:, 0] = 0.5 * (B[:, 0] + B[:, 2])
        z[:, 1] = 0.5 * (B[:, 1] + B[:, 3])
        z[:, 2] = B[:, 2] - B[:, 0]
        z[:, 3] = B[:, 3] - B[:, 1]
        Sinv = Rd = None
        if n and M:
            s = self._scale(x)
            Rd = (s * s)[:, None] * self._Ru_diag  # (n, 4) diagonal of R
            S = P[:, :4, :4].copy()
            S[:, range(4), range(4)] += Rd
            Sinv = np.linalg.inv(S)
            logdet = np.linalg.slogdet(S)[1]
            y = z[None, :, :] - x[:, None, :4]  # (n, M, 4)
            d2 = np.sum((y @ Sinv) * y, axis=2)  # (n, M)
            cost = 0.5 * (d2 + logdet[:, None])
            if still is not None:
                gate = np.where(still, p.dormant_gate_d2, p.gate_d2)
                cost[still] += p.dormant_cost
                if not p.frozen_matchable:
                    gate[self._frozen[:n]] = -1.0
                feas = d2 <= gate[:, None]
            else:
                feas = d2 <= p.gate_d2
            if lab is not None:
                logp = self._counts[:n, : len(self._vocab)] * self._beta
                logp -= logsumexp(logp, axis=1, keepdims=True)
                pl = np.exp(logp[:, lab])  # p(class = label_j | track i)
                cost -= np.log(pl * math.exp(self._log_a) + (1.0 - pl) * math.exp(self._log_wrong))
            if app is not None:
                ha = self._has_app[:n]
                if ha.any():
                    cd = 1.0 - self._app[:n] @ app.T
                    cost += np.where(ha[:, None], p.appearance_weight * cd, 0.0)
                    if still is not None:
                        feas &= ~((still & ha)[:, None] & (cd > p.dormant_appearance_gate))
            if runs is not None:
                bound = (self._run[:n, None] == runs[None, :]) & (runs >= 0)[None, :]
                if bound.any():
                    ok_run = bound & (d2 <= p.run_gate_d2)
                    # Inside the run gate the run's own continuity replaces the motion distance.
                    cost -= np.where(ok_run, p.run_bonus + 0.5 * d2, 0.0)
                    feas |= ok_run
            cost[~feas] = np.inf
            matches, _, un_cols = associate(cost, p.max_cost)
            matched_rows = matches[:, 0]
            matched_cols = matches[:, 1]
            det_track[matched_cols] = self._ids[matched_rows]

        # --- update matched rows
        reacq = unfrozen = _EMPTY_I
        confirmed_now = _EMPTY_I
        if matched_rows.size:
            r, c = matched_rows, matched_cols
            if still is not None:
                is_still = still[r]
                reinit = r[is_still]
                r_up, c_up = r[~is_still], c[~is_still]
            else:
                reinit = _EMPTY_I
                r_up, c_up = r, c
            if r_up.size:
                Si = Sinv[r_up]
                Pr = P[r_up]
                K = Pr[:, :, :4] @ Si  # (k, 8, 4)
                yv = z[c_up] - x[r_up, :4]
                x[r_up] += (K @ yv[:, :, None])[:, :, 0]
                A = np.broadcast_to(self._I8, Pr.shape).copy()
                A[:, :, :4] -= K
                Pn = A @ Pr @ A.transpose(0, 2, 1)
                Pn += (K * Rd[r_up][:, None, :]) @ K.transpose(0, 2, 1)
                Pn += Pn.transpose(0, 2, 1)
                Pn *= 0.5
                P[r_up] = Pn
            if reinit.size:
                c_re = c[is_still]
                self._init_rows(reinit, z[c_re])
                reacq = self._ids[reinit]
                fz = self._frozen[reinit]
                if fz.any():
                    unfrozen = self._ids[reinit[fz]]
                    self._frozen[reinit] = False
                self._n_still -= int(reinit.size)
                status[reinit] = TrackStatus.CONFIRMED
            self._hits[r] += 1
            self._last_seen[r] = frame
            self._exist[r] += self._hit_lo
            st = status[r]
            promote = (st == TrackStatus.TENTATIVE) & (self._hits[r] >= p.birth_hits)
            if promote.any():
                confirmed_now = self._ids[r[promote]]
            status[r] = np.where(st == TrackStatus.TENTATIVE,
                                 np.where(promote, TrackStatus.CONFIRMED, TrackStatus.TENTATIVE),
                                 TrackStatus.CONFIRMED)
            lb = self._last_box[r]
            xr = x[r]
            lb[:, 0] = xr[:, 0] - 0.5 * xr[:, 2]
            lb[:, 1] = xr[:, 1] - 0.5 * xr[:, 3]
            lb[:, 2] = xr[:, 0] + 0.5 * xr[:, 2]
            lb[:, 3] = xr[:, 1] + 0.5 * xr[:, 3]
            self._last_box[r] = lb
            if lab is not None:
                self._counts[r, lab[c]] += 1.0
            if app is not None:
                ha = self._has_app[r]
                old = self._app[r]
                new = np.where(ha[:, None], (1.0 - p.appearance_rate) * old + p.appearance_rate * app[c],
                               app[c])
                nrm = np.linalg.norm(new, axis=1)
                self._app[r] = new / np.where(nrm > 0, nrm, 1.0)[:, None]
                self._has_app[r] = True

        # --- run bookkeeping (switches)
        switches: tuple[RunSwitch, ...] = ()
        if runs is not None and matched_rows.size:
            switches = self._bind_runs(frame, matched_rows, runs[matched_cols])

        # --- unmatched tracks: existence, coasting -> dormant, tentative deaths
        died = went_dormant = _EMPTY_I
        if n:
            seen_mask = np.zeros(n, dtype=bool)
            seen_mask[matched_rows] = True
            unm = ~seen_mask
            if still is not None:
                unm_live = unm & ~still
            else:
                unm_live = unm
            if unm_live.any():
                rows = np.flatnonzero(unm_live)
                self._exist[rows] += self._miss_lo
                st = status[rows]
                tent = st == TrackStatus.TENTATIVE
                misses = frame - self._last_seen[rows]
                dead = tent & ((self._exist[rows] < p.death_logodds) | (misses > p.tentative_max_misses))
                conf = ~tent
                to_dormant = conf & (misses > p.max_coast)
                status[rows[conf & ~to_dormant]] = TrackStatus.COASTING
                if to_dormant.any():
                    dr = rows[to_dormant]
                    self._make_dormant(dr)
                    went_dormant = self._ids[dr]
                if dead.any():
                    died_rows = rows[dead]
                    died = self._ids[died_rows]
            # history: every row whose box changed this frame (dying rows included)
            if still is None:
                self._log_rows(frame, slice(0, n), seen_mask)
            else:
                ch = np.flatnonzero(seen_mask | ~still)
                self._log_rows(frame, ch, seen_mask[ch])
            if died.size:
                self._remove_rows(died_rows)
                self._run[self._n:n] = -1

        # --- births from unmatched detections, in a canonical (order-free) order
        born = _EMPTY_I
        if un_cols.size:
            cand = un_cols[sc[un_cols] >= p.birth_min_score]
            if cand.size:
                bc = B[cand]
                order = np.lexsort((sc[cand], bc[:, 3], bc[:, 2], bc[:, 1], bc[:, 0]))
                cand = cand[order]
                born = self._birth(frame, z[cand], cand, lab, app)
                det_track[cand] = born
                if runs is not None:
                    rr = runs[cand]
                    if (rr >= 0).any():
                        rows = np.arange(self._n - cand.size, self._n)
                        switches = switches + self._bind_runs(frame, rows, rr)
                        switches = tuple(sorted(switches, key=lambda w: (w.run_id, w.to_track)))

        # --- result
        ids_all = self._ids[: self._n]
        seen_ids = det_track[det_track >= 0]
        seen_ids.sort()
        unseen_mask = np.ones(self._n, dtype=bool)
        if seen_ids.size:
            unseen_mask[[self._row_of[int(i)] for i in seen_ids]] = False
        unseen_ids = np.sort(ids_all[unseen_mask])
        return StepResult(
            frame=frame,
            det_track=det_track,
            seen=seen_ids,
            unseen=unseen_ids,
            born=np.sort(born),
            confirmed=np.sort(confirmed_now),
            reacquired=np.sort(reacq),
            dormant=np.sort(went_dormant),
            died=np.sort(died),
            unfrozen=np.sort(unfrozen),
            switches=switches,
        )

    # ------------------------------------------------------------------ lifecycle helpers
    def _init_rows(self, rows: IntArray, z: FloatArray) -> None:
        """(Re)initialise rows from measurements ``z`` (k, 4): zero velocity, birth covariance."""
        self._x[rows, :4] = z
        self._x[rows, 4:] = 0.0
        s = self._scale(z)
        P = np.zeros((rows.size, 8, 8))
        P[:, range(8), range(8)] = (s * s)[:, None] * self._P0u_diag
        self._P[rows] = P

    def _make_dormant(self, rows: IntArray) -> None:
        """Freeze rows at their last box from a detection with the wide dormant covariance."""
        lb = self._last_box[rows]
        zz = np.empty_like(lb)
        zz[:, 0] = 0.5 * (lb[:, 0] + lb[:, 2])
        zz[:, 1] = 0.5 * (lb[:, 1] + lb[:, 3])
        zz[:, 2] = lb[:, 2] - lb[:, 0]
        zz[:, 3] = lb[:, 3] - lb[:, 1]
        self._x[rows, :4] = zz
        self._x[rows, 4:] = 0.0
        self._set_dormant_cov(rows)
        already = self._frozen[rows]
        self._status[rows] = TrackStatus.DORMANT
        self._n_still += int((~already).sum())

    def _set_dormant_cov(self, rows: IntArray) -> None:
        s = self._scale(self._x[rows])
        P = np.zeros((rows.size, 8, 8))
        P[:, range(8), range(8)] = (s * s)[:, None] * self._Pdu_diag
        self._P[rows] = P

    def _birth(self, frame: int, z: FloatArray, cols: IntArray, lab: IntArray | None,
               app: FloatArray | None) -> IntArray:
        k = z.shape[0]
        n0 = self._n
        self._grow_rows(n0 + k)
        rows = np.arange(n0, n0 + k)
        ids = np.arange(self._next_id, self._next_id + k, dtype=np.int64)
        self._next_id += k
        self._n = n0 + k
        self._ids[rows] = ids
        for i, r in zip(ids.tolist(), rows.tolist(), strict=True):
            self._row_of[i] = r
        self._init_rows(rows, z)
        self._status[rows] = TrackStatus.CONFIRMED if self.params.birth_hits <= 1 else TrackStatus.TENTATIVE
        self._hits[rows] = 1
        self._first_seen[rows] = frame
        self._last_seen[rows] = frame
        self._frozen[rows] = False
        self._run[rows] = -1
        self._exist[rows] = self.params.birth_logodds
        self._last_box[rows, 0] = z[:, 0] - 0.5 * z[:, 2]
        self._last_box[rows, 1] = z[:, 1] - 0.5 * z[:, 3]
        self._last_box[rows, 2] = z[:, 0] + 0.5 * z[:, 2]
        self._last_box[rows, 3] = z[:, 1] + 0.5 * z[:, 3]
        self._counts[rows] = 0.0
        if lab is not None:
            self._counts[rows, lab[cols]] = 1.0
        if self._app_dim:
            self._app[rows] = 0.0
            self._has_app[rows] = False
            if app is not None:
                self._app[rows] = app[cols]
                self._has_app[rows] = True
        self._log_rows(frame, rows, True)
        return ids

    def _bind_runs(self, frame: int, rows: IntArray, run_of_row: IntArray) -> tuple[RunSwitch, ...]:
        """Join each row to the run its detection came from; report runs that changed track."""
        out: list[RunSwitch] = []
        sel = np.flatnonzero((run_of_row >= 0) & (self._run[rows] != run_of_row))
        for i in sel.tolist():
            r = int(rows[i])
            run = int(run_of_row[i])
            prev = np.flatnonzero(self._run[: self._n] == run)
            prev_id = int(self._ids[prev[0]]) if prev.size else -1
            self._run[prev] = -1
            self._run[r] = run
            if prev.size:
                out.append(RunSwitch(frame=frame, run_id=run, from_track=prev_id,
                                     to_track=int(self._ids[r])))
        out.sort(key=lambda w: (w.run_id, w.to_track))
        return tuple(out)

    # ------------------------------------------------------------------ external control
    def _row(self, track_id: int) -> int:
        r = self._row_of.get(int(track_id))
        if r is None:
            raise TrackerError(f"field 'track_id': no live track {track_id}")
        return r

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
            and the track goes on as before with zero velocity.
        frame : int, optional
            Frame recorded in the history; defaults to the last frame stepped.
        """
        r = self._row(track_id)
        b = np.asarray(box, dtype=np.float64).reshape(-1)
        if b.shape != (4,) or not np.isfinite(b).all() or b[2] <= b[0] or b[3] <= b[1]:
            raise TrackerError(f"set_box: field 'box': expected finite [x1, y1, x2, y2] with x2 > x1, y2 > y1, got {b.tolist()}")
        rows = np.array([r])
        z = np.array([[0.5 * (b[0] + b[2]), 0.5 * (b[1] + b[3]), b[2] - b[0], b[3] - b[1]]])
        was_still = bool(self._frozen[r] or self._status[r] == TrackStatus.DORMANT)
        self._x[r, :4] = z[0]
        self._x[r, 4:] = 0.0
        if frozen:
            self._set_dormant_cov(rows)
            self._frozen[r] = True
            if not was_still:
                self._n_still += 1
        elif not self._frozen[r] and self._status[r] != TrackStatus.DORMANT:
            self._P[r, 4:, :] = 0.0
            self._P[r, :, 4:] = 0.0
            self._P[r, range(4, 8), range(4, 8)] = (self._scale(z)[0] ** 2) * self._P0u_diag[4:]
        f = self._frame if frame is None else int(frame)
        self._log_rows(max(f, 0), rows, False)

    def release(self, track_id: int) -> None:
        """Unfreeze a track set by :meth:`set_box`: it waits, dormant, at its current box."""
        r = self._row(track_id)
        if not self._frozen[r]:
            return
        self._frozen[r] = False
        if self._status[r] == TrackStatus.TENTATIVE:
            self._n_still -= 1
            return
        # It stays still (counted in _n_still) as a dormant track at the box it was given.
        self._status[r] = TrackStatus.DORMANT

    def drop(self, track_id: int) -> None:
        """Delete a track (the caller's decision; the tracker never deletes confirmed tracks)."""
        r = self._row(track_id)
        if self._frozen[r] or self._status[r] == TrackStatus.DORMANT:
            self._n_still -= 1
        self._remove_rows(np.array([r]))

    # ------------------------------------------------------------------ accessors
    @property
    def frame(self) -> int:
        """Last frame stepped, -1 before the first."""
        return self._frame

    @property
    def track_ids(self) -> IntArray:
        """Ids of the live tracks, shape (N,), in row order (all per-track arrays follow it)."""
        return _readonly(self._ids[: self._n].copy())

    @property
    def status(self) -> NDArray[np.int8]:
        """:class:`TrackStatus` codes, shape (N,), aligned with :attr:`track_ids`."""
        return _readonly(self._status[: self._n].copy())

    @property
    def frozen(self) -> BoolArray:
        """Whether each track is frozen by :meth:`set_box`, shape (N,)."""
        return _readonly(self._frozen[: self._n].copy())

    @property
    def vocabulary(self) -> tuple[str, ...]:
        """Every label seen so far, in first-seen order."""
        return tuple(self._vocab)

    def boxes_at_current(self) -> FloatArray:
        """Boxes ``[x1, y1, x2, y2]`` px of every live track at the last frame, shape (N, 4)."""
        x = self._x[: self._n]
        b = np.empty((self._n, 4))
        b[:, 0] = x[:, 0] - 0.5 * x[:, 2]
        b[:, 1] = x[:, 1] - 0.5 * x[:, 3]
        b[:, 2] = x[:, 0] + 0.5 * x[:, 2]
        b[:, 3] = x[:, 1] + 0.5 * x[:, 3]
        return b

    def state_of(self, track_id: int) -> tuple[FloatArray, FloatArray]:
        """Mean (8,) and covariance (8, 8) of one track's box state (copies)."""
        r = self._row(track_id)
        return self._x[r].copy(), self._P[r].copy()

    def existence_logodds(self, track_id: int) -> float:
        """Existence log-odds of a track (hits add ``log(p_detect/p_false)``, misses subtract)."""
        return float(self._exist[self._row(track_id)])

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
        if not self._has_app[r]:
            return None
        return self._app[r].copy()

    def run_of(self, track_id: int) -> int:
        """The single-object run the track is joined to, -1 for none."""
        return int(self._run[self._row(track_id)])

    def last_seen(self, track_id: int) -> int:
        """Last frame a detection went to the track."""
        return int(self._last_seen[self._row(track_id)])

    def history(self, track_id: int) -> TrackHistory:
        """Every box the track had, in frame order (see :class:`TrackHistory`).

        Also answers for tracks removed since (dead tentative or dropped).
        """
        h = self._h_n
        sel = np.flatnonzero(self._h_id[:h] == int(track_id))
        return TrackHistory(frames=_readonly(self._h_frame[sel]),
                            boxes=_readonly(self._h_box[sel]),
                            seen=_readonly(self._h_seen[sel]))

    def box_at(self, track_id: int, frame: int) -> FloatArray | None:
        """The track's box ``[x1, y1, x2, y2]`` px at ``frame`` (None before it was born)."""
        h = self._h_n
        hi = int(np.searchsorted(self._h_frame[:h], int(frame), side="right"))
        sel = np.flatnonzero(self._h_id[:hi] == int(track_id))
        if sel.size == 0:
            return None
        return self._h_box[sel[-1]].copy()

    def __len__(self) -> int:
        return self._n

    # ------------------------------------------------------------------ checkpoint
    _ROW_FIELDS = ("_x", "_P", "_ids", "_status", "_hits", "_first_seen", "_last_seen",
                   "_frozen", "_run", "_exist", "_last_box", "_has_app")

    def to_state(self) -> dict[str, Any]:
        """Everything needed to resume exactly, as arrays and scalars (no pickle needed).

        Keys: ``version``, ``frame``, ``next_id``, ``app_dim``, ``param.<name>`` for every
        :class:`TrackerParams` field, ``vocab`` (str array), one array per track field (N rows)
        and the history log (``h_frame``, ``h_id``, ``h_box``, ``h_seen``).
        """
        n, h, L = self._n, self._h_n, len(self._vocab)
        d: dict[str, Any] = {"version": _STATE_VERSION, "frame": self._frame,
                             "next_id": self._next_id, "app_dim": self._app_dim}
        for k, v in asdict(self.params).items():
            d[f"param.{k}"] = v
        d["vocab"] = np.array(self._vocab, dtype=str)
        for name in self._ROW_FIELDS:
            d[name[1:]] = getattr(self, name)[:n].copy()
        d["counts"] = self._counts[:n, :L].copy()
        d["app"] = self._app[:n].copy()
        d["h_frame"] = self._h_frame[:h].copy()
        d["h_id"] = self._h_id[:h].copy()
        d["h_box"] = self._h_box[:h].copy()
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
            for f in fields(TrackerParams):
                v = d[f"param.{f.name}"]
                v = v.item() if isinstance(v, np.ndarray | np.generic) else v
                kw[f.name] = type(getattr(TrackerParams(), f.name))(v)
            t = cls(TrackerParams(**kw))
            n = int(np.asarray(d["ids"]).shape[0])
            t._grow_rows(n)
            t._app_dim = int(d["app_dim"])
            t._app = np.zeros((t._x.shape[0], t._app_dim))
            for name in cls._ROW_FIELDS:
                src = np.asarray(d[name[1:]], dtype=getattr(t, name).dtype)
                getattr(t, name)[:n] = src.reshape((n,) + getattr(t, name).shape[1:])
            vocab = [str(w) for w in np.asarray(d["vocab"], dtype=str).reshape(-1)]
            t._vocab = vocab
            t._label_index = {w: i for i, w in enumerate(vocab)}
            t._grow_vocab(len(vocab))
            if vocab:
                t._counts[:n, : len(vocab)] = np.asarray(d["counts"], dtype=np.float64).reshape(n, len(vocab))
            if t._app_dim:
                t._app[:n] = np.asarray(d["app"], dtype=np.float64).reshape(n, t._app_dim)
            t._n = n
            t._frame = int(d["frame"])
            t._next_id = int(d["next_id"])
            t._row_of = {int(i): r for r, i in enumerate(t._ids[:n].tolist())}
            t._n_still = int((t._frozen[:n] | (t._status[:n] == TrackStatus.DORMANT)).sum())
            hf = np.asarray(d["h_frame"], dtype=np.int64).reshape(-1)
            h = hf.shape[0]
            t._h_frame = np.zeros(max(h, 256), dtype=np.int64)
            t._h_id = np.zeros(max(h, 256), dtype=np.int64)
            t._h_box = np.zeros((max(h, 256), 4))
            t._h_seen = np.zeros(max(h, 256), dtype=bool)
            t._h_frame[:h] = hf
            t._h_id[:h] = np.asarray(d["h_id"], dtype=np.int64).reshape(h)
            t._h_box[:h] = np.asarray(d["h_box"], dtype=np.float64).reshape(h, 4)
            t._h_seen[:h] = np.asarray(d["h_seen"], dtype=bool).reshape(h)
            t._h_n = h
        except KeyError as e:
            raise TrackerError(f"from_state: field {e.args[0]!r}: missing") from None
        except (TypeError, ValueError) as e:
            if isinstance(e, TrackerError):
                raise
            raise TrackerError(f"from_state: bad value: {e}") from None
        return t
