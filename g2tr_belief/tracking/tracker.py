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
from typing import Any, NamedTuple

import numpy as np
from numpy.typing import ArrayLike, NDArray
from scipy.special import logsumexp

from .association import (
    associate,
    class_logp,
    cosine_distance,
    label_nll,
    logsumexp_rows,
    mahalanobis_sq,
)
from .kalman import (
    cv_model,
    damp_velocity_inplace,
    det,
    innovation_cov,
    inv,
    predict_inplace,
    update_inplace,
    z_to_box,
)
from .tracks import HistoryLog, TrackTable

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
#: Parameters added after states were first written, and the value that resumes an older state
#: as the code that wrote it ran (from the parameters read before them).
_LEGACY_PARAMS: dict[str, Any] = {
    "run_birth_hits": lambda kw: kw.get("birth_hits", 3),
    "run_rejoin": lambda kw: False,
    "low_score_gate_d2": lambda kw: kw.get("gate_d2", 40.0),
    "cascade": lambda kw: False,
    "miss_cost": lambda kw: kw.get("max_cost", 1.0e6),
}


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
        Price (nats) of leaving a gated pair unmatched, see :func:`associate`, for the dormant
        and frozen tracks (the cascade's second stage): large means "match as many gated pairs
        as possible, then minimise cost", so a lost object's track takes back what reappears
        within its gate.
    miss_cost : float
        The same price for the tracks followed now (the first stage, or the one assignment
        when no track is still), before the rows and columns it left are matched within the
        gate (:meth:`MultiObjectTracker._priced`): a track given a box costs ``-log(p_d N(z; Hx, S))`` up to the
        ``2 log 2 pi`` the cost leaves out, the track missed and the box clutter
        ``-log((1 - p_d) kappa)``, so a pair is worth matching while its cost is under
        ``-log kappa + log(p_d / (1 - p_d)) - 2 log 2 pi``, plus the log of the vocabulary for
        the class term (a clutter box's label is any word). For the detector card's rates
        (p_d 0.95; 0.2 false boxes a frame over 640 x 480 and sides up to 200 px, ``kappa``
        1.6e-11 per px^4) that is 24.1 plus 1 to 3: 25. With ``max_cost`` here (as before), a
        still cup's box went to a cup coasting past it 60 px off, which pushed the still cup's
        track onto a clutter box 135 px away (the library shell game).
    birth_hits : int
        Hits (frames matched, including the birth) that confirm a tentative track.
    birth_min_score : float
        Detections scoring under this may update tracks but never start one.
    low_score_gate_d2 : float
        Gate of a detection scoring under ``birth_min_score`` (ByteTrack's low-score stage): it
        may continue a track only close to where the track was predicted. A low score says the
        box is as likely clutter as an object, so a far one is not allowed to drag a track (and
        its velocity) across the image. 13.28 is the chi-square(4) 0.99 quantile; the default
        gate ``gate_d2`` applies to the other detections.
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
    run_birth_hits : int
        Hits that confirm a track born from a single-object run's detection: 1 (the default)
        confirms it at birth, since a run is prompted with a grounded box; ``birth_hits`` applies
        when this is larger than 1.
    run_rejoin : bool
        A run's detection no track took stays on its run's track when that track went
        unmatched (the run moved further than the motion model allows), instead of starting a
        new one (:meth:`MultiObjectTracker._rejoin_runs`).
    cascade : bool
        Associate in two stages (DeepSORT's matching cascade): the tracks followed now (and any
        track a run in this frame is joined to) take their detections first, the dormant and
        frozen ones only what is left. In one assignment, which matches as many gated pairs as
        it can, a dormant track could take the box a moving track arrived at, pushing the
        moving track onto a far box (two identical cups swapped while one was unseen).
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
    miss_cost: float = 25.0
    birth_hits: int = 3
    birth_min_score: float = 0.3
    low_score_gate_d2: float = 13.28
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
    run_birth_hits: int = 1
    run_rejoin: bool = True
    cascade: bool = True

    def __post_init__(self) -> None:
        positive = ("accel_std_pos", "accel_std_size", "meas_std_pos", "meas_std_size",
                    "min_scale_px", "init_pos_std", "init_size_std", "init_vel_std", "gate_d2",
                    "low_score_gate_d2",
                    "dormant_gate_d2", "dormant_pos_std", "dormant_size_std", "max_cost",
                    "miss_cost",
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

# Still rows (dormant, frozen) from which on, when they are a quarter of all rows or more, the
# moving rows are predicted and updated apart (MultiObjectTracker._many_still).
_MIN_STILL_APART = 4

# Checkpoint keys of the integer per-track fields, in the order of version 1.
_INT_FIELDS = ("ids", "status", "hits", "first_seen", "last_seen", "frozen", "run", "has_app")


class _Detections(NamedTuple):
    """One frame's detections, checked: ``boxes`` (M, 4) ``[x1, y1, x2, y2]`` px, ``z`` (M, 4)
    ``[cx, cy, w, h]`` px, ``scores`` (M,), ``labels`` (M,) vocabulary indices, ``app`` (M, K)
    unit rows, ``runs`` (M,) run ids (None when no detection has a run)."""

    boxes: FloatArray
    z: FloatArray
    scores: FloatArray
    labels: IntArray | None
    app: FloatArray | None
    runs: IntArray | None
    live: IntArray | None = None
    vouched: BoolArray | None = None


class _Hypotheses(NamedTuple):
    """Pair costs ``cost`` (n, M) nats (``max_cost`` where gated out), and what the update
    reuses: ``S_inv`` (n, 4, 4) inverse innovation covariances, ``r`` (n, 4) diagonal of ``R``."""

    cost: FloatArray
    S_inv: FloatArray
    r: FloatArray


class MultiObjectTracker:
    """Multi-object tracker over box detections; see the module docstring.

    The state is one :class:`~g2tr_belief.tracking.tracks.TrackTable` (a row per track, rows in
    increasing id order: births append, deaths compact, so every per-track array and every id
    list in a :class:`StepResult` comes out sorted without sorting) and one
    :class:`~g2tr_belief.tracking.tracks.HistoryLog`. :meth:`step` runs the roles in turn over
    that state: predict, hypothesise, associate, update, miss, delete, initiate, record.

    Parameters
    ----------
    params : TrackerParams, optional
        All parameters; defaults when omitted.
    capacity : int
        Initial number of track rows allocated (grown by doubling).
    """

    def __init__(self, params: TrackerParams | None = None, capacity: int = 32) -> None:
        self.params = params if params is not None else TrackerParams()
        self._t = TrackTable(capacity)
        self._log = HistoryLog()
        self._next_id = 0
        self._frame = -1  # last frame stepped; -1 before the first
        self._vocab: list[str] = []
        self._label_index: dict[str, int] = {}
        self._app_dim = 0
        self._n_still = 0  # rows that are dormant or frozen (not predicted)
        self._build_constants()

    # ------------------------------------------------------------------ constants
    def _build_constants(self) -> None:
        p = self.params
        self._accel = (p.accel_std_pos, p.accel_std_pos, p.accel_std_size, p.accel_std_size)
        self._Qu: dict[int, FloatArray] = {}
        self._r_unit = np.array([p.meas_std_pos, p.meas_std_pos, p.meas_std_size,
                                 p.meas_std_size]) ** 2
        self._P0u_diag = np.array([p.init_pos_std, p.init_pos_std, p.init_size_std,
                                   p.init_size_std] + [p.init_vel_std] * 4) ** 2
        # A tiny velocity variance keeps a dormant covariance positive definite.
        self._Pdu_diag = np.array([p.dormant_pos_std, p.dormant_pos_std, p.dormant_size_std,
                                   p.dormant_size_std, 1e-3, 1e-3, 1e-3, 1e-3]) ** 2
        self._P0u = np.diag(self._P0u_diag)
        self._min_s2 = p.min_scale_px**2
        self._birth_status = _TENT if p.birth_hits > 1 else _CONF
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

    def _s2(self, x: FloatArray) -> FloatArray:
        """Squared size ``s^2 = |w h|`` (px^2) of rows ``x`` (k, >=4), floored at
        ``min_scale_px^2``, shape (k,)."""
        s2 = x[:, 2] * x[:, 3]
        np.abs(s2, out=s2)
        return np.maximum(s2, self._min_s2, out=s2)

    # ------------------------------------------------------------------ the step
    def step(
        self,
        frame: int,
        boxes: ArrayLike,
        scores: ArrayLike,
        labels: Sequence[str] | None = None,
        appearance: ArrayLike | None = None,
        run_ids: ArrayLike | None = None,
        live_runs: ArrayLike | None = None,
        vouched: ArrayLike | None = None,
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
            Class word per detection; ``""`` for one that names no class.
        appearance : array_like, shape (M, K), optional
            Appearance vector per detection (e.g. an HSV histogram); compared by cosine.
        run_ids : array_like of int, shape (M,), optional
            Single-object run id per detection, -1 for detections from no run.
        live_runs : array_like of int, optional
            The runs still following their object at this frame (whether or not they saw it
            here). A run's detection never goes to a track joined to another live run: two
            runs prompted apart follow two objects, however close their boxes come.
        vouched : array_like of bool, shape (M,), optional
            Detections the caller vouches are objects (a phrase grounder's answer where no
            detector stream runs): one that starts a track starts it confirmed.

        Returns
        -------
        StepResult
        """
        frame = int(frame)
        dets = self._detections(frame, boxes, scores, labels, appearance, run_ids)
        if live_runs is not None and dets.runs is not None:
            dets = dets._replace(live=np.asarray(live_runs, dtype=np.int64).reshape(-1))
        if vouched is not None:
            v = np.asarray(vouched, dtype=bool).reshape(-1)
            if v.shape[0] != dets.z.shape[0]:
                raise TrackerError(f"step: field 'vouched': expected {dets.z.shape[0]} flags, got "
                                   f"{v.shape[0]}")
            dets = dets._replace(vouched=v if v.any() else None)
        dt = frame - self._frame if self._frame >= 0 else 1
        self._frame = frame
        t = self._t
        M = dets.z.shape[0]
        still = self._still() if t.n and self._n_still else None
        s2 = self._predict(dt, still, symmetrise=M == 0)
        rows = cols = _EMPTY_I
        if t.n and M:
            hyp = self._hypothesise(dets, still, s2)
            rows, cols = self._associate(hyp.cost, still, dets.runs)
            self._update(dets, hyp, rows, cols, still)
            if dets.runs is not None and self.params.run_rejoin:
                rows, cols = self._rejoin_runs(dets, rows, cols, still)
        ids_r = t.ids[rows]
        reacquired, unfrozen = self._reacquire(dets, rows, cols, still)
        confirmed = self._score_hits(frame, dets, rows, cols)
        switches: tuple[RunSwitch, ...] = ()
        if dets.runs is not None and rows.size:
            switches = self._bind_runs(frame, rows, dets.runs[cols])
        seen_mask = np.zeros(t.n, dtype=bool)
        seen_mask[rows] = True
        went_dormant, dead_rows = self._miss(frame, seen_mask, still)
        unseen, died, seen_mask, still = self._delete(dead_rows, seen_mask, still)
        det_track = np.full(M, -1, dtype=np.int64)
        det_track[cols] = ids_r
        cand = self._birth_candidates(dets, cols)
        born = self._initiate(frame, dets, cand) if cand.size else _EMPTY_I
        det_track[cand] = born
        if born.size and dets.runs is not None and (dets.runs[cand] >= 0).any():
            rows_b = np.arange(t.n - cand.size, t.n)
            switches = tuple(sorted(switches + self._bind_runs(frame, rows_b, dets.runs[cand]),
                                    key=lambda w: (w.run_id, w.to_track)))
        self._record(frame, seen_mask, still, born.size)
        seen = ids_r if not born.size else np.concatenate([ids_r, born])
        return StepResult(frame=frame, det_track=det_track, seen=seen, unseen=unseen, born=born,
                          confirmed=confirmed, reacquired=reacquired, dormant=went_dormant,
                          died=died, unfrozen=unfrozen, switches=switches)

    # ------------------------------------------------------------------ roles of the step
    def _detections(self, frame: int, boxes: ArrayLike, scores: ArrayLike,
                    labels: Sequence[str] | None, appearance: ArrayLike | None,
                    run_ids: ArrayLike | None) -> _Detections:
        """Check one frame's input (errors name the field) and convert boxes to ``[cx, cy, w, h]``.

        New labels join the vocabulary; the first appearance vector fixes ``K``.
        """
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
        return _Detections(B, z, sc, lab, app, runs)

    def _still(self) -> BoolArray:
        """Rows that are dormant or frozen (not predicted, matched only by re-identification), (n,)."""
        n = self._t.n
        return self._t.frozen[:n] | (self._t.status[:n] == _DORM)  # type: ignore[no-any-return]

    def _predict(self, dt: int, still: BoolArray | None, symmetrise: bool) -> FloatArray:
        """Predict every row ``dt`` frames ahead in place; coasting velocities damped first.

        Still rows have zero velocity, so predicting them leaves ``x`` unchanged; their covariance
        is put back (cheaper than gathering the moving rows). Returns ``s^2`` (n,) of every row
        before the predict: the size both ``Q`` and ``R`` scale with this frame.
        """
        t = self._t
        n = t.n
        if not n:
            return np.zeros(0)
        x, P = t.x[:n], t.P[:n]
        coast = t.status[:n] == _COAST
        if still is not None:
            coast &= ~still
        if coast.any():
            damp_velocity_inplace(x, P, coast.nonzero()[0], self.params.velocity_damping**dt)
        s2 = self._s2(x)
        if still is not None and self._many_still(n):
            # most rows are still: predict the moving ones alone (each row's numbers are the
            # same however many rows go with it; a still row's predict is discarded anyway)
            mv = (~still).nonzero()[0]
            xm, Pm = x[mv], P[mv]
            predict_inplace(xm, Pm, s2[mv][:, None, None] * self._q_unit(dt), dt, symmetrise)
            x[mv], P[mv] = xm, Pm
            return s2
        Q = s2[:, None, None] * self._q_unit(dt)
        if still is None:
            predict_inplace(x, P, Q, dt, symmetrise)
        else:
            sr = still.nonzero()[0]
            P_still = P[sr]
            predict_inplace(x, P, Q, dt, symmetrise)
            P[sr] = P_still
        return s2

    def _many_still(self, n: int) -> bool:
        """Whether enough rows are still (dormant, frozen) that the moving rows are predicted
        and updated alone rather than every row in one batch (the same numbers either way:
        a still row's covariance is diagonal and its velocity zero, so the batch leaves it as
        it was)."""
        return self._n_still >= _MIN_STILL_APART and 4 * self._n_still >= n

    def _hypothesise(self, dets: _Detections, still: BoolArray | None, s2: FloatArray) -> _Hypotheses:
        """Cost (n, M) of every (track, detection) pair, gated pairs set to ``max_cost``.

        ``0.5 (d2 + log |S|)`` (plus ``dormant_cost`` for still rows), then the class, appearance
        and run terms; see the module docstring. ``R`` scales with ``s2`` (n,), the size ``Q`` used.
        """
        p = self.params
        t = self._t
        n = t.n
        r = s2[:, None] * self._r_unit  # (n, 4): diagonal of R per track
        S = innovation_cov(t.P[:n], r)
        S_inv = inv(S)
        d2 = mahalanobis_sq(t.x[:n], S_inv, dets.z)
        row_cost = 0.5 * np.log(det(S))
        if still is None:
            infeasible = d2 > p.gate_d2
        else:
            gate = np.where(still, p.dormant_gate_d2, p.gate_d2)
            if not p.frozen_matchable:
                gate[t.frozen[:n]] = -1.0
            row_cost += p.dormant_cost * still
            infeasible = d2 > gate[:, None]
        low = dets.scores < p.birth_min_score
        if low.any() and p.low_score_gate_d2 < p.gate_d2:
            infeasible[:, low] |= d2[:, low] > p.low_score_gate_d2
        cost = 0.5 * d2
        cost += row_cost[:, None]
        if dets.labels is not None and self._vocab:
            logp = class_logp(t.counts[:n, : len(self._vocab)], self._beta)
            lab = dets.labels
            if (lab < 0).any():  # unlabelled detections: no class term
                nll = label_nll(logp, np.maximum(lab, 0), p.class_accuracy, self._p_wrong)
                nll[:, lab < 0] = 0.0
                cost += nll
            else:
                cost += label_nll(logp, lab, p.class_accuracy, self._p_wrong)
        if dets.app is not None:
            self._appearance_term(cost, infeasible, dets.app, still)
        if dets.runs is not None:
            self._run_term(cost, infeasible, d2, dets.runs, dets.live)
        cost[infeasible] = p.max_cost
        return _Hypotheses(cost, S_inv, r)

    def _associate(self, cost: FloatArray, still: BoolArray | None,
                   runs: IntArray | None) -> tuple[IntArray, IntArray]:
        """Gated assignment (:func:`associate`), in the two stages of ``params.cascade``: the
        rows followed now first, then the still rows (dormant, frozen) on the columns left.
        A still row joined to a run with a detection here goes with the first stage.

        The first stage prices a miss at ``miss_cost``, then matches the rows and columns it
        left within the gate (``max_cost``): a pair worse than a miss and a clutter box is
        matched only where no better-explained pair wanted its row or its column (a track
        back after a long outage still takes the one box near it)."""
        mc = self.params.max_cost
        if still is None or not still.any():
            return self._priced(cost)
        if not self.params.cascade or still.all():
            return associate(cost, mc)
        first = ~still
        if runs is not None:
            run_col = self._t.run[: self._t.n]
            first |= (run_col >= 0) & np.isin(run_col, runs)
        r1 = first.nonzero()[0]
        r2 = (~first).nonzero()[0]
        a_r, a_c = self._priced(cost[r1])
        rows, cols = r1[a_r], a_c
        free = np.ones(cost.shape[1], dtype=bool)
        free[a_c] = False
        if r2.size and free.any():
            fc = free.nonzero()[0]
            b_r, b_c = associate(cost[np.ix_(r2, fc)], mc)
            if b_r.size:
                rows = np.concatenate([rows, r2[b_r]])
                cols = np.concatenate([cols, fc[b_c]])
                order = np.argsort(rows, kind="stable")
                rows, cols = rows[order], cols[order]
        return rows, cols

    def _priced(self, cost: FloatArray) -> tuple[IntArray, IntArray]:
        """The assignment with a miss priced at ``miss_cost``, then the rows and columns it
        left matched within the gate (``max_cost``); (rows, cols) sorted by row."""
        mc = self.params.max_cost
        rows, cols = associate(cost, min(mc, self.params.miss_cost))
        if self.params.miss_cost >= mc or len(rows) == min(cost.shape):
            return rows, cols
        # the rows and columns left, increasing (np.setdiff1d's values, without its sort)
        left_r = np.ones(cost.shape[0], dtype=bool)
        left_r[rows] = False
        left_c = np.ones(cost.shape[1], dtype=bool)
        left_c[cols] = False
        lr, lc = np.flatnonzero(left_r), np.flatnonzero(left_c)
        b_r, b_c = associate(cost[np.ix_(lr, lc)], mc)
        if not b_r.size:
            return rows, cols
        rows = np.concatenate([rows, lr[b_r]])
        cols = np.concatenate([cols, lc[b_c]])
        order = np.argsort(rows, kind="stable")
        return rows[order], cols[order]

    def _appearance_term(self, cost: FloatArray, infeasible: BoolArray, app: FloatArray,
                         still: BoolArray | None) -> None:
        """Add ``appearance_weight * (1 - cos)`` to ``cost`` (n, M) for rows with appearance;
        gate still rows by ``dormant_appearance_gate`` (in ``infeasible``)."""
        n = self._t.n
        ha = self._t.has_app[:n]
        if not ha.any():
            return
        cd = cosine_distance(self._t.app[:n], app)
        cost += np.where(ha[:, None], self.params.appearance_weight * cd, 0.0)
        if still is not None:
            infeasible |= (still & ha)[:, None] & (cd > self.params.dormant_appearance_gate)

    def _run_term(self, cost: FloatArray, infeasible: BoolArray, d2: FloatArray, runs: IntArray,
                  live: IntArray | None = None) -> None:
        """A run's detection on the track it is joined to: inside ``run_gate_d2`` the run's own
        continuity replaces the motion distance, less ``run_bonus``, and the pair is feasible.
        On a track joined to another run of ``live``, it is infeasible."""
        p = self.params
        run_col = self._t.run[: self._t.n]
        bound = (run_col[:, None] == runs[None, :]) & (runs >= 0)[None, :]
        if bound.any():
            ok_run = bound & (d2 <= p.run_gate_d2)
            cost -= np.where(ok_run, p.run_bonus + 0.5 * d2, 0.0)
            infeasible &= ~ok_run
        if live is not None and live.size:
            other = (np.isin(run_col, live) & (run_col >= 0))[:, None] & (runs >= 0)[None, :] \
                & ~bound
            infeasible |= other

    def _rejoin_runs(self, dets: _Detections, rows: IntArray, cols: IntArray,
                     still: BoolArray | None) -> tuple[IntArray, IntArray]:
        """A run's detection that no track took, while the track its run is joined to went
        unmatched: the run followed its object further than the motion model allows (a fast
        move, or frames the run skipped), and nothing else is there, so it stays that object's.
        The row is re-initialised at the detection (moving rows here, still ones by
        :meth:`_reacquire`) and the pair joins the matches. Returns the matches, extended."""
        t = self._t
        runs = dets.runs
        if runs is None:
            return rows, cols
        M = dets.z.shape[0]
        free = np.ones(M, dtype=bool)
        free[cols] = False
        free &= runs >= 0
        if not free.any():
            return rows, cols
        matched = np.zeros(t.n, dtype=bool)
        matched[rows] = True
        run_col = t.run[: t.n]
        add_r: list[int] = []
        add_c: list[int] = []
        for j in free.nonzero()[0].tolist():
            own = (run_col == runs[j]).nonzero()[0]
            if own.size and not matched[own[0]]:
                r = int(own[0])
                matched[r] = True
                add_r.append(r)
                add_c.append(j)
        if not add_r:
            return rows, cols
        ar, ac = np.array(add_r, dtype=np.int64), np.array(add_c, dtype=np.int64)
        moving = ar if still is None else ar[~still[ar]]
        if moving.size:
            self._init_rows(moving, dets.z[ac if still is None else ac[~still[ar]]])
            t.status[moving] = _CONF
        order = np.argsort(np.concatenate([rows, ar]), kind="stable")
        return np.concatenate([rows, ar])[order], np.concatenate([cols, ac])[order]

    def _update(self, dets: _Detections, hyp: _Hypotheses, rows: IntArray, cols: IntArray,
                still: BoolArray | None) -> None:
        """Kalman-update the matched moving rows in place (one batched call over every row, the
        gain zeroed on the others); matched still rows are re-initialised by :meth:`_reacquire`."""
        t = self._t
        n = t.n
        if still is not None and rows.size:
            moving = ~still[rows]
            rows, cols = rows[moving], cols[moving]
        if still is not None and self._many_still(n):
            mv = (~still).nonzero()[0]  # the moving rows alone (see _many_still)
            pos = np.searchsorted(mv, rows)  # each updated row's place among them
            active_m = np.zeros(len(mv))
            active_m[pos] = 1.0
            z = np.zeros((len(mv), dets.z.shape[1]))
            z[pos] = dets.z[cols]
            xm, Pm = t.x[mv], t.P[mv]
            update_inplace(xm, Pm, z, hyp.S_inv[mv], hyp.r[mv],
                           None if len(rows) == len(mv) else active_m)
            t.x[mv], t.P[mv] = xm, Pm
            return
        active = None
        if rows.size < n:
            active = np.zeros(n)
            active[rows] = 1.0
        col_of = np.zeros(n, dtype=np.intp)
        col_of[rows] = cols
        update_inplace(t.x[:n], t.P[:n], dets.z[col_of], hyp.S_inv, hyp.r, active)

    def _reacquire(self, dets: _Detections, rows: IntArray, cols: IntArray,
                   still: BoolArray | None) -> tuple[IntArray, IntArray]:
        """Re-initialise matched still rows at their detection, confirmed and unfrozen.

        Returns the ids re-identified and, of those, the ones that were frozen.
        """
        if still is None or not rows.size:
            return _EMPTY_I, _EMPTY_I
        is_still = still[rows]
        re_r = rows[is_still]
        if not re_r.size:
            return _EMPTY_I, _EMPTY_I
        t = self._t
        self._init_rows(re_r, dets.z[cols[is_still]])
        reacquired = t.ids[re_r]
        fz = t.frozen[re_r]
        unfrozen = _EMPTY_I
        if fz.any():
            unfrozen = reacquired[fz]
            t.frozen[re_r] = False
        self._n_still -= int(re_r.size)
        t.status[re_r] = _CONF
        return reacquired, unfrozen

    def _score_hits(self, frame: int, dets: _Detections, rows: IntArray, cols: IntArray) -> IntArray:
        """Matched rows: hits, last seen, existence, last estimate, confirmation, class counts and
        running appearance. Returns the ids confirmed this frame."""
        if not rows.size:
            return _EMPTY_I
        p = self.params
        t = self._t
        hits = t.hits[rows] + 1
        t.hits[rows] = hits
        t.last_seen[rows] = frame
        t.exist[rows] += self._hit_lo
        t.last_z[rows] = t.x[rows, :4]
        tent = t.status[rows] == _TENT
        promote = tent & (hits >= p.birth_hits)
        confirmed = t.ids[rows][promote] if promote.any() else _EMPTY_I
        t.status[rows] = np.where(tent & ~promote, _TENT, _CONF)
        if dets.labels is not None:
            lab = dets.labels[cols]
            ok = lab >= 0
            t.counts[rows[ok], lab[ok]] += 1.0
        if dets.app is not None:
            a = dets.app[cols]
            new = np.where(t.has_app[rows][:, None],
                           (1.0 - p.appearance_rate) * t.app[rows] + p.appearance_rate * a, a)
            nrm = np.linalg.norm(new, axis=1)
            t.app[rows] = new / np.where(nrm > 0, nrm, 1.0)[:, None]
            t.has_app[rows] = True
        return confirmed

    def _miss(self, frame: int, seen_mask: BoolArray, still: BoolArray | None) -> tuple[IntArray, IntArray]:
        """Unmatched moving rows: existence miss, confirmed ones coast and, after ``max_coast``
        unseen frames, go dormant. Returns the ids gone dormant and the rows of tentative tracks
        that die (too unlikely or missed too often)."""
        p = self.params
        t = self._t
        unm_live = ~seen_mask if still is None else ~seen_mask & ~still
        if not unm_live.any():
            return _EMPTY_I, _EMPTY_I
        rows = unm_live.nonzero()[0]
        ex = t.exist[rows] + self._miss_lo
        t.exist[rows] = ex
        tent = t.status[rows] == _TENT
        misses = frame - t.last_seen[rows]
        dead = tent & ((ex < p.death_logodds) | (misses > p.tentative_max_misses))
        to_dormant = ~tent & (misses > p.max_coast)
        t.status[rows[~tent & ~to_dormant]] = _COAST
        went_dormant = _EMPTY_I
        if to_dormant.any():
            dr = rows[to_dormant]
            self._make_dormant(dr)
            went_dormant = t.ids[dr]
        return went_dormant, (rows[dead] if dead.any() else _EMPTY_I)

    def _delete(self, dead_rows: IntArray, seen_mask: BoolArray,
                still: BoolArray | None) -> tuple[IntArray, IntArray, BoolArray, BoolArray | None]:
        """Remove ``dead_rows``. Returns the ids of the surviving unmatched rows and of the dead,
        and ``seen_mask`` and ``still`` (n,) without the dead rows."""
        t = self._t
        n = t.n
        unm = ~seen_mask
        if not dead_rows.size:
            return t.ids[:n][unm], _EMPTY_I, seen_mask, still
        died = t.ids[dead_rows]
        unm[dead_rows] = False
        unseen = t.ids[:n][unm]
        keep = np.ones(n, dtype=bool)
        keep[dead_rows] = False
        t.compact(keep)
        return unseen, died, seen_mask[keep], (None if still is None else still[keep])

    def _birth_candidates(self, dets: _Detections, cols: IntArray) -> IntArray:
        """Unmatched detections strong enough to start a track, in a canonical (detection-order
        free) order: by box, then score. Shape (k,)."""
        M = dets.z.shape[0]
        if not M:
            return _EMPTY_I
        min_score = self.params.birth_min_score
        if cols.size:
            free = np.ones(M, dtype=bool)
            free[cols] = False
            free &= dets.scores >= min_score
        else:
            free = dets.scores >= min_score
        if not free.any():
            return _EMPTY_I
        cand = free.nonzero()[0]
        if cand.size > 1:
            bc, sc = dets.boxes[cand], dets.scores[cand]
            cand = cand[np.lexsort((sc, bc[:, 3], bc[:, 2], bc[:, 1], bc[:, 0]))]
        return cand

    def _initiate(self, frame: int, dets: _Detections, cand: IntArray) -> IntArray:
        """Start a tentative track (confirmed if ``birth_hits`` is 1) at each detection ``cand``
        (k,): new rows at the end, zero velocity, the birth covariance. Returns the new ids."""
        t = self._t
        k = cand.size
        blk = t.append(k)
        z = dets.z[cand]
        ids = np.arange(self._next_id, self._next_id + k, dtype=np.int64)
        self._next_id += k
        t.x[blk, :4] = z
        t.x[blk, 4:] = 0.0
        t.P[blk] = self._s2(z)[:, None, None] * self._P0u
        t.ids[blk] = ids
        t.status[blk] = self._birth_status
        if dets.runs is not None and self.params.run_birth_hits <= 1:
            # a single-object run is prompted with a grounded box: an object, not clutter
            t.status[np.arange(blk.start, blk.stop)[dets.runs[cand] >= 0]] = _CONF
        if dets.vouched is not None:
            t.status[np.arange(blk.start, blk.stop)[dets.vouched[cand]]] = _CONF
        t.hits[blk] = 1
        t.first_seen[blk] = frame
        t.last_seen[blk] = frame
        t.frozen[blk] = False
        t.run[blk] = -1
        t.exist[blk] = self.params.birth_logodds
        t.last_z[blk] = z
        if self._vocab:  # no row holds label counts before the first label
            t.counts[blk] = 0.0
            if dets.labels is not None:
                lab = dets.labels[cand]
                ok = lab >= 0
                t.counts[np.arange(blk.start, blk.stop)[ok], lab[ok]] = 1.0
        t.has_app[blk] = dets.app is not None and self._app_dim > 0
        if self._app_dim:
            t.app[blk] = dets.app[cand] if dets.app is not None else 0.0
        return ids

    def _record(self, frame: int, seen_mask: BoolArray, still: BoolArray | None, n_born: int) -> None:
        """Log one block for the frame: every row whose box changed (still rows that stayed
        still do not), the ``n_born`` newborn last rows included."""
        t = self._t
        n_old = t.n - n_born
        if still is None:
            if n_born:
                seen = np.concatenate([seen_mask, np.ones(n_born, dtype=bool)]) if n_old else True
                self._log.append(frame, t.ids[: t.n], t.x[: t.n], seen)
            elif n_old:
                self._log.append(frame, t.ids[:n_old], t.x[:n_old], seen_mask)
            return
        ch = (seen_mask | ~still).nonzero()[0]
        if n_born:
            ch = np.concatenate([ch, np.arange(n_old, t.n)])
            seen_ch = np.concatenate([seen_mask, np.ones(n_born, dtype=bool)])[ch]
        else:
            seen_ch = seen_mask[ch]
        self._log.append(frame, t.ids[ch], t.x[ch], seen_ch)

    def _bind_runs(self, frame: int, rows: IntArray, run_of_row: IntArray) -> tuple[RunSwitch, ...]:
        """Join each row to the run its detection came from; report runs that changed track."""
        out: list[RunSwitch] = []
        t = self._t
        run_col = t.run[: t.n]
        sel = ((run_of_row >= 0) & (run_col[rows] != run_of_row)).nonzero()[0]
        for i in sel.tolist():
            row = int(rows[i])
            run = int(run_of_row[i])
            prev = (run_col == run).nonzero()[0]
            run_col[prev] = -1
            run_col[row] = run
            if prev.size:
                out.append(RunSwitch(frame=frame, run_id=run, from_track=int(t.ids[prev[0]]),
                                     to_track=int(t.ids[row])))
        out.sort(key=lambda w: (w.run_id, w.to_track))
        return tuple(out)

    def _label_indices(self, labels: Sequence[str], M: int) -> IntArray:
        """Vocabulary index of each label; ``""`` (a detection that names no class, such as a
        single-object run's box) is -1 and counts for no class."""
        if len(labels) != M:
            raise TrackerError(f"step: field 'labels': expected {M} labels, got {len(labels)}")
        li = self._label_index
        for w in labels:
            if w == "":
                continue
            if w not in li:
                if not isinstance(w, str):
                    raise TrackerError(f"step: field 'labels': expected str, got {type(w).__name__}")
                li[w] = len(self._vocab)
                self._vocab.append(w)
        self._t.grow_labels(len(self._vocab))
        return np.fromiter((-1 if w == "" else li[w] for w in labels),
                           dtype=np.int64, count=M)

    def _unit_appearance(self, appearance: ArrayLike, M: int) -> FloatArray:
        app = np.array(appearance, dtype=np.float64)
        if app.ndim != 2 or app.shape[0] != M or not np.isfinite(app).all():
            raise TrackerError(f"step: field 'appearance': expected finite (M={M}, K), got shape {app.shape}")
        if self._app_dim == 0:
            self._app_dim = app.shape[1]
            self._t.set_appearance_dim(self._app_dim)
        elif app.shape[1] != self._app_dim:
            raise TrackerError(f"step: field 'appearance': expected K={self._app_dim}, got {app.shape[1]}")
        nrm = np.linalg.norm(app, axis=1)
        app /= np.where(nrm > 0, nrm, 1.0)[:, None]
        return app

    # ------------------------------------------------------------------ lifecycle helpers
    def _diag_cov(self, s2: FloatArray, unit_diag: FloatArray) -> FloatArray:
        """Diagonal covariances ``s2_i * diag(unit_diag)``, shape (k, 8, 8)."""
        return s2[:, None, None] * np.diag(unit_diag)  # type: ignore[no-any-return]

    def _init_rows(self, rows: IntArray, z: FloatArray) -> None:
        """(Re)initialise rows from measurements ``z`` (k, 4): zero velocity, birth covariance."""
        t = self._t
        t.x[rows, :4] = z
        t.x[rows, 4:] = 0.0
        t.P[rows] = self._diag_cov(self._s2(z), self._P0u_diag)

    def _make_dormant(self, rows: IntArray) -> None:
        """Freeze rows at their last estimate from a detection, with the wide dormant covariance."""
        t = self._t
        t.x[rows, :4] = t.last_z[rows]
        t.x[rows, 4:] = 0.0
        t.P[rows] = self._diag_cov(self._s2(t.x[rows]), self._Pdu_diag)
        already = t.frozen[rows]
        t.status[rows] = _DORM
        self._n_still += int((~already).sum())

    # ------------------------------------------------------------------ external control
    def _row(self, track_id: int) -> int:
        r = self._t.row_of(track_id)
        if r < 0:
            raise TrackerError(f"field 'track_id': no live track {track_id}")
        return r

    def _is_still(self, r: int) -> bool:
        return bool(self._t.frozen[r] or self._t.status[r] == _DORM)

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
        t = self._t
        rows = np.array([r])
        z = np.array([[0.5 * (b[0] + b[2]), 0.5 * (b[1] + b[3]), b[2] - b[0], b[3] - b[1]]])
        was_still = self._is_still(r)
        t.x[r, :4] = z[0]
        t.x[r, 4:] = 0.0
        if frozen:
            t.P[rows] = self._diag_cov(self._s2(z), self._Pdu_diag)
            t.frozen[r] = True
            if not was_still:
                self._n_still += 1
        elif not was_still:
            t.P[r, 4:, :] = 0.0
            t.P[r, :, 4:] = 0.0
            t.P[r, 4:, 4:] = np.diag(self._s2(z)[0] * self._P0u_diag[4:])
        f = self._frame if frame is None else int(frame)
        self._log.append(max(f, 0), t.ids[rows], t.x[rows], False)

    def release(self, track_id: int) -> None:
        """Unfreeze a track set by :meth:`set_box`: it waits, dormant, at its current box.

        A tentative track goes back to being predicted (and can die) instead.
        """
        r = self._row(track_id)
        t = self._t
        if not t.frozen[r]:
            return
        t.frozen[r] = False
        if t.status[r] == _TENT:
            self._n_still -= 1
            return
        t.status[r] = _DORM  # still counted in _n_still

    def drop(self, track_id: int) -> None:
        """Delete a track (the caller's decision; the tracker never deletes confirmed tracks)."""
        r = self._row(track_id)
        if self._is_still(r):
            self._n_still -= 1
        keep = np.ones(self._t.n, dtype=bool)
        keep[r] = False
        self._t.compact(keep)

    # ------------------------------------------------------------------ accessors
    @property
    def frame(self) -> int:
        """Last frame stepped, -1 before the first."""
        return self._frame

    @property
    def track_ids(self) -> IntArray:
        """Ids of the live tracks, shape (N,), increasing; every per-track array follows it."""
        return _readonly(self._t.ids[: self._t.n].copy())

    @property
    def status(self) -> NDArray[np.int8]:
        """:class:`TrackStatus` codes, shape (N,), aligned with :attr:`track_ids`."""
        return _readonly(self._t.status[: self._t.n].astype(np.int8))

    @property
    def frozen(self) -> BoolArray:
        """Whether each track is frozen by :meth:`set_box`, shape (N,)."""
        return _readonly(self._t.frozen[: self._t.n].copy())

    @property
    def vocabulary(self) -> tuple[str, ...]:
        """Every label seen so far, in first-seen order."""
        return tuple(self._vocab)

    def boxes_at_current(self) -> FloatArray:
        """Boxes ``[x1, y1, x2, y2]`` px of every live track at the last frame, shape (N, 4)."""
        return z_to_box(self._t.x[: self._t.n])

    def state_of(self, track_id: int) -> tuple[FloatArray, FloatArray]:
        """Mean (8,) and covariance (8, 8) of one track's box state (copies)."""
        r = self._row(track_id)
        return self._t.x[r].copy(), self._t.P[r].copy()

    def existence_logodds(self, track_id: int) -> float:
        """Existence log-odds: hits add ``log(p_detect / p_false)``, expected misses
        ``log((1 - p_detect) / (1 - p_false))``; dormant and frozen frames add nothing."""
        return float(self._t.exist[self._row(track_id)])

    def class_logp(self, track_id: int) -> dict[str, float]:
        """Log-probability over the label vocabulary for one track (empty before its first label).

        From the labels of the detections the track received, each right with probability
        ``class_accuracy`` and otherwise spread over ``class_alternatives`` others, under a
        uniform prior over the vocabulary.
        """
        r = self._row(track_id)
        L = len(self._vocab)
        if L == 0 or not self._t.counts[r, :L].any():
            return {}  # no labelled detection: no class evidence
        lp = self._t.counts[r, :L] * self._beta
        lp = lp - self._class_norm(lp)
        return {w: float(v) for w, v in zip(self._vocab, lp, strict=True)}

    def class_unlisted_logp(self, track_id: int) -> float:
        """Log-probability of each class outside the label vocabulary, for one track.

        The label model has ``class_alternatives + 1`` classes at least: while the detectors have
        named fewer words than that, the rest of the mass lies on classes nobody named (a track
        labelled "bottle" once may be the can the user asks for). ``-inf`` when the vocabulary
        is that large or the track has no label."""
        r = self._row(track_id)
        L = len(self._vocab)
        if L == 0 or not self._t.counts[r, :L].any() or L >= self.params.class_alternatives + 1:
            return -math.inf
        return -float(self._class_norm(self._t.counts[r, :L] * self._beta))

    def _class_norm(self, lp: FloatArray) -> float:
        """``log`` of the label posterior's normaliser: the vocabulary's terms plus one per
        class outside it (``class_alternatives + 1`` classes in all, at least)."""
        extra = self.params.class_alternatives + 1 - len(self._vocab)
        z = logsumexp_rows(lp[None])[0, 0]  # scipy's logsumexp(lp), bit for bit
        return float(np.logaddexp(z, math.log(extra))) if extra > 0 else float(z)

    def appearance(self, track_id: int) -> FloatArray | None:
        """Unit-norm running-mean appearance vector (K,) of a track, None if it has none."""
        r = self._row(track_id)
        if not self._t.has_app[r]:
            return None
        return self._t.app[r].copy()

    def run_of(self, track_id: int) -> int:
        """The single-object run the track is joined to, -1 for none."""
        return int(self._t.run[self._row(track_id)])

    def last_seen(self, track_id: int) -> int:
        """Last frame a detection went to the track."""
        return int(self._t.last_seen[self._row(track_id)])

    def history(self, track_id: int) -> TrackHistory:
        """Every box the track had, in frame order (see :class:`TrackHistory`).

        Also answers for tracks removed since (dead tentative or dropped).
        """
        sel = self._log.rows_of(track_id)
        return TrackHistory(frames=_readonly(self._log.frame[sel]),
                            boxes=_readonly(z_to_box(self._log.z[sel])),
                            seen=_readonly(self._log.seen[sel]))

    def box_at(self, track_id: int, frame: int) -> FloatArray | None:
        """The track's box ``[x1, y1, x2, y2]`` px at ``frame`` (None before it was born)."""
        sel = self._log.rows_of(track_id, up_to_frame=frame)
        if sel.size == 0:
            return None
        return z_to_box(self._log.z[sel[-1]])

    @property
    def history_rows(self) -> int:
        """Rows in the history log (it only grows: every box a track had is a row)."""
        return self._log.n

    def __len__(self) -> int:
        return self._t.n

    # ------------------------------------------------------------------ checkpoint
    def to_state(self) -> dict[str, Any]:
        """Everything needed to resume exactly, as arrays and scalars (no pickle needed).

        Keys: ``version``, ``frame``, ``next_id``, ``app_dim``, ``param.<name>`` for every
        :class:`TrackerParams` field, ``vocab`` (str array), per-track arrays (N rows: ``x``,
        ``P``, ``ids``, ``status``, ``hits``, ``first_seen``, ``last_seen``, ``frozen``, ``run``,
        ``has_app`` (int64), ``exist``, ``last_z``, ``counts``, ``app``) and the history log
        (``h_frame``, ``h_id``, ``h_z``, ``h_seen``).
        """
        t, log = self._t, self._log
        n, h, L = t.n, log.n, len(self._vocab)
        d: dict[str, Any] = {"version": _STATE_VERSION, "frame": self._frame,
                             "next_id": self._next_id, "app_dim": self._app_dim}
        for k, v in asdict(self.params).items():
            d[f"param.{k}"] = v
        d["vocab"] = np.array(self._vocab, dtype=str)
        d["x"] = t.x[:n].copy()
        d["P"] = t.P[:n].copy()
        for name in _INT_FIELDS:
            d[name] = getattr(t, name)[:n].astype(np.int64)
        d["exist"] = t.exist[:n].copy()
        d["last_z"] = t.last_z[:n].copy()
        d["counts"] = t.counts[:n, :L].copy()
        d["app"] = t.app[:n].copy()
        d["h_frame"] = log.frame[:h].copy()
        d["h_id"] = log.track[:h].copy()
        d["h_z"] = log.z[:h].copy()
        d["h_seen"] = log.seen[:h].copy()
        return d

    @classmethod
    def from_state(cls, d: Mapping[str, Any]) -> MultiObjectTracker:
        """Rebuild a tracker from :meth:`to_state` output (arrays, or lists from JSON)."""
        try:
            version = int(d["version"])
            if version != _STATE_VERSION:
                raise TrackerError(f"from_state: field 'version': {version} is not {_STATE_VERSION}")
            kw: dict[str, Any] = {}
            defaults = TrackerParams()
            for f in fields(TrackerParams):
                if f"param.{f.name}" not in d and f.name in _LEGACY_PARAMS:
                    # a state from before the parameter: resume as that code ran
                    kw[f.name] = _LEGACY_PARAMS[f.name](kw)
                    continue
                v = d[f"param.{f.name}"]
                v = v.item() if isinstance(v, np.ndarray | np.generic) else v
                kw[f.name] = type(getattr(defaults, f.name))(v)
            tr = cls(TrackerParams(**kw))
            t = tr._t
            ids = np.asarray(d["ids"], dtype=np.int64).reshape(-1)
            n = ids.shape[0]
            t.grow(n)
            t.x[:n] = np.asarray(d["x"], dtype=np.float64).reshape(n, 8)
            t.P[:n] = np.asarray(d["P"], dtype=np.float64).reshape(n, 8, 8)
            for name in _INT_FIELDS:
                col = getattr(t, name)
                col[:n] = np.asarray(d[name], dtype=np.int64).reshape(n) != 0 if col.dtype == bool \
                    else np.asarray(d[name], dtype=np.int64).reshape(n)
            t.exist[:n] = np.asarray(d["exist"], dtype=np.float64).reshape(n)
            t.last_z[:n] = np.asarray(d["last_z"], dtype=np.float64).reshape(n, 4)
            vocab = [str(w) for w in np.asarray(d["vocab"], dtype=str).reshape(-1)]
            tr._vocab = vocab
            tr._label_index = {w: i for i, w in enumerate(vocab)}
            t.grow_labels(len(vocab))
            if vocab:
                t.counts[:n, : len(vocab)] = np.asarray(d["counts"], dtype=np.float64).reshape(n, len(vocab))
            tr._app_dim = int(d["app_dim"])
            t.set_appearance_dim(tr._app_dim)
            if tr._app_dim:
                t.app[:n] = np.asarray(d["app"], dtype=np.float64).reshape(n, tr._app_dim)
            t.n = n
            tr._frame = int(d["frame"])
            tr._next_id = int(d["next_id"])
            if n and not np.all(np.diff(ids) > 0):
                raise TrackerError("from_state: field 'ids': must be strictly increasing")
            tr._n_still = int((t.frozen[:n] | (t.status[:n] == _DORM)).sum())
            hf = np.asarray(d["h_frame"], dtype=np.int64).reshape(-1)
            h = hf.shape[0]
            log = tr._log = HistoryLog(max(h, 1024))
            log.frame[:h] = hf
            log.track[:h] = np.asarray(d["h_id"], dtype=np.int64).reshape(h)
            log.z[:h] = np.asarray(d["h_z"], dtype=np.float64).reshape(h, 4)
            log.seen[:h] = np.asarray(d["h_seen"], dtype=bool).reshape(h)
            log.n = h
        except KeyError as e:
            raise TrackerError(f"from_state: field {e.args[0]!r}: missing") from None
        except TrackerError:
            raise
        except (TypeError, ValueError) as e:
            raise TrackerError(f"from_state: bad value: {e}") from None
        return tr
