"""A Rao-Blackwellised particle set over the discrete hypotheses the factored belief cannot hold.

The factored belief keeps one association of detections to tracks and one holder distribution
per hidden track. Among look-alikes that cross, swap or are hidden together (the shell game) that
is not enough: *which track is which object* and *which holder each hidden object is in* are
joint discrete variables, and one wrong association at a crossing hands the ball's cup to the
wrong track with near certainty. Here each particle carries a full joint hypothesis of those
discrete variables, and, given it, an exact Kalman filter per object (the Rao-Blackwellisation:
the continuous states are integrated analytically, only the discrete ones are sampled).

Model (per frame stepped, for one particle)
-------------------------------------------
Objects ``k = 0 .. K-1`` each have a box state ``[cx, cy, w, h, vcx, vcy, vw, vh]`` (a Gaussian,
constant velocity, :func:`g2tr_belief.tracking.kalman.cv_model`) and a holder: free, or inside /
under object ``j``. Before the frame's detections the discrete state moves (the transition
model, from the tracker card):

- *switch* (``p_switch``): two free objects of the same look-alike group whose centres are within
  ``switch_gate`` sizes of each other exchange their states (the tracker follows the wrong one),
  at most one pair a frame, each close pair with probability ``p_switch``;
- *hide* (``p_lost``): a free object overlapping a free container (by at least ``min_overlap``
  of its box, the container at least ``container_ratio`` times its area) goes inside / under it with probability ``p_lost``, the container chosen in
  proportion to the overlap; a held object is not detected and its box is its holder's;
- *release* (``p_release``): a held object comes free at its holder's place.

The detections ``Z`` of the frame then have the usual point-process likelihood over one-to-one
assignments ``theta`` of detections to free objects or clutter::

    p(Z, theta | X) = prod_{k free} (1 - p_d) * prod_{m -> k} p_d N(z_m; H x_k, S_k) / (1 - p_d)
                      * prod_{m -> clutter} kappa,

with ``kappa`` the clutter density (false boxes per frame per px^4 of ``(cx, cy, w, h)``). ``theta`` is drawn one
detection at a time from ``q(m -> c) ~ r_m(c)`` among the objects not yet taken (``r_m(k)`` the
per-object factor above, ``r_m(clutter) = kappa``), and the particle's weight multiplies by
``p(Z, theta) / q(theta) = prod_k (1 - p_d) * prod_m sum_c r_m(c)``: a proper importance weight,
so the weighted particles converge to the exact posterior of this model
(``tests/tracking/test_particles.py`` checks against exact enumeration of every hypothesis).

The hide and switch transitions are not drawn: a particle in which an object can hide, or two
look-alikes can switch, is replaced by *all* its children (stays free / in each container; no
switch / each close pair switched), each weighted by its transition probability, and the frame's
detections weigh them; the set, grown at most ``max_children`` times, is then brought back to
``N`` by Fearnhead and Clifford's optimal resampling (children above a threshold weight kept as
they are, the others drawn systematically, none twice). Rare hypotheses (the ball's cup switched
twice) are then carried by exactly the mass the model gives them rather than by the few particles
a random draw happened to put there: on the shell games of the tests, the total-variation
distance to exact enumeration fell 2 to 3 times at the same particle count. Past
``max_children`` the transitions are drawn (stratified over the particles) as a fallback.

Weights are kept in log space and normalised with ``logsumexp``; when the effective sample size
falls under ``resample_ess * N`` the set is resampled systematically with the caller's
``torch.Generator``. Every tensor lives on the generator's device: a CUDA generator runs the
whole filter on the GPU, with no other change. Everything is vectorised over particles and
objects; the only Python loop in a step is over the frame's detections (a handful).
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np
import torch
from numpy.typing import ArrayLike, NDArray

from .kalman import MEAS_DIM, STATE_DIM, box_to_z, cv_model

__all__ = ["ParticleParams", "ParticleSet", "systematic_resample", "clutter_density",
           "groups_from_labels", "FREE"]

#: Holder value of an object that is not inside or under another.
FREE = -1
_LOG_2PI = math.log(2.0 * math.pi)


@dataclass(frozen=True, slots=True)
class ParticleParams:
    """Tunables of the particle set (probabilities per frame stepped unless said).

    Attributes
    ----------
    n_particles : number of particles. 8192: on a 3-cup game with 2 swaps whose exact posterior
        leaves real doubt (top answer 0.53), the total-variation distance to exact enumeration
        was 0.0092 on average over generator seeds 0-7 (at most 0.0141; 0.0135 and 0.023 when
        the transitions were drawn instead of expanded).
    p_detect : chance a free object is detected (detector card).
    clutter_density : density of false boxes per frame over the measurement space
        ``(cx, cy, w, h)``, per px^4: the card's clutter per frame over the image area and over
        the range of box sizes (:func:`clutter_density`; 0.2 a frame on 640 x 480 with sides up
        to 200 px is 1.6e-11).
    p_switch : per close look-alike pair, the chance the tracker swaps them (tracker card).
    p_lost : chance a free object overlapping a container goes inside / under it (tracker card:
        the single-object tracker loses it).
    p_release : chance a held object comes free.
    switch_gate : centre distance, in object sizes (``sqrt(w h)``), under which two look-alikes
        can be swapped.
    min_overlap : share of an object's box a container must cover for it to hide there.
    container_ratio : a container must be at least this many times the object's area (a ball
        under a cup, not one cup under another passing by).
    accel_std, meas_std : (4,) Kalman noise of ``cx, cy, w, h`` as fractions of the object size
        (``cv_model`` with ``scale``; the detection noise standard deviation).
    resample_ess : resample when the effective sample size is under this share of N.
    max_children : the hide and switch children of a frame are all kept while the set stays
        within this many times N (beyond it they are drawn). 2 kept every child in the tests'
        shell games; more only costs time there.
    """

    n_particles: int = 8192
    p_detect: float = 0.9
    clutter_density: float = 1.6e-11
    p_switch: float = 0.01
    p_lost: float = 0.02
    p_release: float = 0.01
    switch_gate: float = 1.0
    min_overlap: float = 0.3
    container_ratio: float = 1.5
    accel_std: tuple[float, float, float, float] = (0.1, 0.1, 0.02, 0.02)
    meas_std: tuple[float, float, float, float] = (0.06, 0.06, 0.08, 0.08)
    resample_ess: float = 0.5
    max_children: int = 2

    def __post_init__(self) -> None:
        if self.n_particles < 1:
            raise ValueError(f"ParticleParams: field 'n_particles': must be >= 1, "
                             f"got {self.n_particles}")
        if self.max_children < 1:
            raise ValueError(f"ParticleParams: field 'max_children': must be >= 1, "
                             f"got {self.max_children}")
        for name in ("p_detect", "p_switch", "p_lost", "p_release", "resample_ess"):
            v = getattr(self, name)
            if not (0.0 <= v <= 1.0):
                raise ValueError(f"ParticleParams: field '{name}': must be in [0, 1], got {v}")
        if not 0.0 < self.p_detect < 1.0:
            raise ValueError(f"ParticleParams: field 'p_detect': must be in (0, 1), "
                             f"got {self.p_detect}")
        if not (self.clutter_density > 0 and math.isfinite(self.clutter_density)):
            raise ValueError(f"ParticleParams: field 'clutter_density': must be > 0, "
                             f"got {self.clutter_density}")
        for name in ("switch_gate", "min_overlap", "container_ratio"):
            v = getattr(self, name)
            if not (v >= 0 and math.isfinite(v)):
                raise ValueError(f"ParticleParams: field '{name}': must be >= 0, got {v}")


def clutter_density(per_frame: float, image_size: tuple[float, float],
                    max_side: float = 200.0) -> float:
    """False boxes per frame per px^4 of ``(cx, cy, w, h)``: ``per_frame`` of them spread
    uniformly over the image ``(w, h)`` px and over sides up to ``max_side`` px."""
    w, h = image_size
    if not (per_frame > 0 and w > 0 and h > 0 and max_side > 0):
        raise ValueError("clutter_density: per_frame, image_size and max_side must be > 0")
    return float(per_frame / (w * h) / (max_side * max_side))


def systematic_resample(log_w: torch.Tensor, generator: torch.Generator) -> torch.Tensor:
    """Indices (N,) of a systematic resample of normalised log weights (N,).

    One uniform draw ``u ~ U[0, 1/N)`` and the points ``u + i/N``: each particle is copied
    ``floor(N w)`` or ``ceil(N w)`` times, the least variance of the standard schemes.
    """
    n = log_w.shape[0]
    w = torch.exp(log_w - torch.logsumexp(log_w, 0))
    c = torch.cumsum(w, 0)
    c[-1] = 1.0  # rounding: the last edge is exactly one
    u = torch.rand((), generator=generator, device=log_w.device, dtype=log_w.dtype)
    pts = (u + torch.arange(n, device=log_w.device, dtype=log_w.dtype)) / n
    return torch.searchsorted(c, pts).clamp_(max=n - 1)


def _overlap(a: torch.Tensor, b: torch.Tensor) -> torch.Tensor:
    """Share of each box ``a`` (..., K, 4 as cx, cy, w, h) covered by each ``b``: (..., K, K)."""
    ax1, ay1 = a[..., 0] - a[..., 2] / 2, a[..., 1] - a[..., 3] / 2
    ax2, ay2 = a[..., 0] + a[..., 2] / 2, a[..., 1] + a[..., 3] / 2
    bx1, by1 = b[..., 0] - b[..., 2] / 2, b[..., 1] - b[..., 3] / 2
    bx2, by2 = b[..., 0] + b[..., 2] / 2, b[..., 1] + b[..., 3] / 2
    iw = (torch.minimum(ax2[..., :, None], bx2[..., None, :])
          - torch.maximum(ax1[..., :, None], bx1[..., None, :])).clamp(min=0)
    ih = (torch.minimum(ay2[..., :, None], by2[..., None, :])
          - torch.maximum(ay1[..., :, None], by1[..., None, :])).clamp(min=0)
    area = (a[..., 2] * a[..., 3]).clamp(min=1e-9)
    return iw * ih / area[..., :, None]


class ParticleSet:
    """Weighted joint hypotheses over identities and holders, Kalman states per particle.

    Parameters
    ----------
    boxes : (K, 4) px, each object's box ``[x1, y1, x2, y2]`` when the set starts.
    generator : draws every random number; its device is the device of the whole set.
    params : tunables.
    groups : (K,) int, look-alike group of each object (-1: like no other); only objects of one
        group can be switched.
    containers : (K,) bool, which objects can hold others.
    holders : (K,) int, each object's holder at the start (:data:`FREE` or an object index);
        a hidden object's box then is its holder's.
    velocities : (K, 4) px / frame of ``cx, cy, w, h`` at the start (default 0).
    box_std : (K, 4) or (4,) px, the start uncertainty of ``cx, cy, w, h`` (default: the
        measurement noise).
    """

    def __init__(self, boxes: ArrayLike, generator: torch.Generator,
                 params: ParticleParams | None = None, *, groups: ArrayLike | None = None,
                 containers: ArrayLike | None = None, holders: ArrayLike | None = None,
                 velocities: ArrayLike | None = None, box_std: ArrayLike | None = None) -> None:
        self.params = p = params or ParticleParams()
        self.generator = generator
        self.device = generator.device
        b = np.asarray(boxes, dtype=np.float64).reshape(-1, 4)
        K = len(b)
        if K == 0:
            raise ValueError("ParticleSet: field 'boxes': no objects")
        if not np.all(np.isfinite(b)) or np.any(b[:, 2] <= b[:, 0]) or np.any(b[:, 3] <= b[:, 1]):
            raise ValueError("ParticleSet: field 'boxes': need finite boxes with x2 > x1, y2 > y1")
        self.K = K
        N = p.n_particles
        dd: dict[str, Any] = {"dtype": torch.float64, "device": self.device}
        self._dd = dd
        g = np.full(K, -1) if groups is None else np.asarray(groups, dtype=np.int64)
        c = np.zeros(K, dtype=bool) if containers is None else np.asarray(containers, dtype=bool)
        h = np.full(K, FREE) if holders is None else np.asarray(holders, dtype=np.int64)
        for name, arr in (("groups", g), ("containers", c), ("holders", h)):
            if arr.shape != (K,):
                raise ValueError(f"ParticleSet: field '{name}': expected {K} entries, "
                                 f"got shape {arr.shape}")
        if np.any((h != FREE) & ((h < 0) | (h >= K) | (h == np.arange(K)))):
            raise ValueError("ParticleSet: field 'holders': FREE or another object's index")
        self.groups = torch.as_tensor(g, device=self.device)
        self.containers = torch.as_tensor(c, device=self.device)
        z = box_to_z(b)
        x0 = np.zeros((K, STATE_DIM))
        x0[:, :MEAS_DIM] = z
        if velocities is not None:
            x0[:, MEAS_DIM:] = np.asarray(velocities, dtype=np.float64).reshape(K, MEAS_DIM)
        self._size0 = np.sqrt(z[:, 2] * z[:, 3])
        P0 = np.zeros((K, STATE_DIM, STATE_DIM))
        if box_std is None:  # the measurement noise
            s = np.asarray(p.meas_std, dtype=np.float64)[None, :] * self._size0[:, None]
        else:
            s = np.broadcast_to(np.asarray(box_std, dtype=np.float64), (K, MEAS_DIM))
        P0[:, np.arange(4), np.arange(4)] = s * s
        # velocity: about the size per 10 frames unless given
        vs = 0.1 * self._size0[:, None] * np.ones((1, MEAS_DIM))
        P0[:, np.arange(4, 8), np.arange(4, 8)] = vs * vs
        self.x = torch.as_tensor(x0, **dd).expand(N, K, STATE_DIM).clone()
        self.P = torch.as_tensor(P0, **dd).expand(N, K, STATE_DIM, STATE_DIM).clone()
        self.holder = torch.as_tensor(h, device=self.device).expand(N, K).clone()
        self.log_w = torch.full((N,), -math.log(N), **dd)
        self._H = torch.as_tensor(np.eye(MEAS_DIM, STATE_DIM), **dd)
        self.n_resampled = 0
        self.log_evidence = 0.0  # log p(all detections so far), the model's marginal likelihood

    # ------------------------------------------------------------------ state views
    @property
    def n(self) -> int:
        return int(self.log_w.shape[0])

    @property
    def weights(self) -> torch.Tensor:
        """(N,) normalised weights."""
        return torch.exp(self.log_w - torch.logsumexp(self.log_w, 0))

    @property
    def ess(self) -> float:
        """Effective sample size ``1 / sum w^2``."""
        w = self.weights
        return float(1.0 / torch.sum(w * w))

    def _sizes(self) -> torch.Tensor:
        return torch.sqrt((self.x[..., 2] * self.x[..., 3]).clamp(min=1.0))  # (N, K)

    def _carrier_index(self) -> torch.Tensor:
        """(N, K) index of the outermost free object up each object's holder chain (itself when
        free); a chain that loops ends where it closes."""
        c = torch.where(self.holder == FREE,
                        torch.arange(self.K, device=self.device).expand_as(self.holder),
                        self.holder)
        for _ in range(self.K):
            up = torch.gather(self.holder, 1, c)
            c = torch.where(up == FREE, c, up)
        return c

    def boxes(self) -> torch.Tensor:
        """(N, K, 4) as ``cx, cy, w, h``: each object's box, a held object's centre at its
        carrier's."""
        z = self.x[..., :MEAS_DIM].clone()
        car = self._carrier_index()
        held = self.holder != FREE
        cz = torch.gather(self.x[..., :2], 1, car[..., None].expand(-1, -1, 2))
        z[..., :2] = torch.where(held[..., None], cz, z[..., :2])
        return z

    # ------------------------------------------------------------------ one frame
    def step(self, boxes: ArrayLike, dt: float = 1.0, extra_loglik: ArrayLike | None = None,
             clutter_density: float | None = None) -> None:
        """Move the hypotheses on by ``dt`` frames and weigh them by the frame's detections.

        Parameters
        ----------
        boxes : (M, 4) px, every detection of the frame (a detector that looked at the whole
            image: an object it did not report was missed).
        dt : frames since the last step.
        extra_loglik : (M, K) log-likelihood of detection ``m`` being object ``k`` beyond its
            box (class word, colour, appearance), the same for every particle; 0 if omitted.
        clutter_density : this frame's clutter density, if not the params'.
        """
        p = self.params
        Z = np.asarray(boxes, dtype=np.float64).reshape(-1, 4)
        M = len(Z)
        if extra_loglik is not None:
            E = np.asarray(extra_loglik, dtype=np.float64)
            if E.shape != (M, self.K):
                raise ValueError(f"ParticleSet.step: field 'extra_loglik': expected "
                                 f"({M}, {self.K}), got {E.shape}")
        N = self.n
        self._predict(dt)
        self._transition(dt)
        self._weigh(Z, None if extra_loglik is None else E,
                    p.clutter_density if clutter_density is None else clutter_density)
        if self.n > N:  # hide / switch children were kept: back to N without duplicates
            self._optimal_resample(N)
        if self.ess < p.resample_ess * self.n:
            self.resample()

    def _predict(self, dt: float) -> None:
        """Constant-velocity prediction, written in blocks (``F = [[I, dt I], [0, I]]``): tens
        of thousands of 8x8 products a frame are slow as batched matmuls on a CPU."""
        p = self.params
        _, Q, _ = cv_model(dt, p.accel_std)  # Q per unit size, scaled below
        s2 = (self._sizes() ** 2)[..., None, None]
        Qt = torch.as_tensor(Q, **self._dd) * s2
        m = MEAS_DIM
        x, P = self.x, self.P
        xn = torch.cat([x[..., :m] + dt * x[..., m:], x[..., m:]], -1)
        Ppp, Ppv = P[..., :m, :m], P[..., :m, m:]
        Pvp, Pvv = P[..., m:, :m], P[..., m:, m:]
        top = torch.cat([Ppp + dt * (Ppv + Pvp) + dt * dt * Pvv, Ppv + dt * Pvv], -1)
        bot = torch.cat([Pvp + dt * Pvv, Pvv], -1)
        Pn = torch.cat([top, bot], -2) + Qt
        # a held object stays as it was hidden: its box is its carrier's until it comes free
        free = (self.holder == FREE)[..., None]
        self.x = torch.where(free, xn, x)
        self.P = torch.where(free[..., None], 0.5 * (Pn + Pn.transpose(-1, -2)), P)

    def _rand(self, *shape: int) -> torch.Tensor:
        return torch.rand(shape, generator=self.generator, **self._dd)

    def _strata(self, cols: int) -> torch.Tensor:
        """(N, cols) uniforms stratified over the particles: column ``k`` holds one draw in each
        of ``[i/N, (i+1)/N)``, in random order. Each is uniform, as the transition needs, and a
        transition of probability ``q`` then moves ``floor(N q)`` or ``ceil(N q)`` of the
        particles sharing a state, not a binomial number of them: the variance of systematic
        resampling rather than of independent draws."""
        N = self.n
        ranks = torch.stack([torch.randperm(N, generator=self.generator, device=self.device)
                             for _ in range(cols)], 1).to(self.x.dtype)
        return (ranks + self._rand(N, cols)) / N

    def _transition(self, dt: float) -> None:
        p = self.params
        K = self.K
        steps = max(1.0, float(dt))
        free = self.holder == FREE
        # release: a held object comes free at its carrier's place
        if p.p_release > 0:
            pr = 1.0 - (1.0 - p.p_release) ** steps
            rel = (~free) & (self._strata(K) < pr)
            if bool(rel.any()):
                bz = self.boxes()
                newx = self.x.clone()
                newx[..., :2] = torch.where(rel[..., None], bz[..., :2], self.x[..., :2])
                newx[..., MEAS_DIM:] = torch.where(rel[..., None], 0.0, self.x[..., MEAS_DIM:])
                self.x = newx
                self.holder = torch.where(rel, FREE, self.holder)
        # hide: a free object overlapping a free container goes in / under it; every
        # particle where one can is replaced by its children (stays free, in each container),
        # as the switches below
        if p.p_lost > 0:
            self._hide_children(1.0 - (1.0 - p.p_lost) ** steps)
        # switch: one close look-alike pair a frame exchanges states. Every particle with a
        # close pair is replaced by all its children (no switch, each pair switched), each
        # weighted by its transition probability, and the frame's weighing then picks among
        # them (Fearnhead and Clifford's scheme for discrete states: no child is left to a
        # random draw, and :meth:`_optimal_resample` brings the set back to N)
        if p.p_switch > 0 and K > 1:
            self._switch_children(1.0 - (1.0 - p.p_switch) ** steps)

    def _hide_children(self, ph: float) -> None:
        """Objects in turn (an object hidden first is no free container for the next): each
        particle where object ``k`` overlaps free containers becomes ``k`` staying free
        (``1 - ph``) and ``k`` in each container ``j`` (``ph`` in proportion to the overlap).
        Past ``max_children`` times N rows the remaining objects are drawn instead."""
        p = self.params
        K = self.K
        N0 = self.n
        z = self.x[..., :MEAS_DIM]
        eye = torch.eye(K, dtype=torch.bool, device=self.device)
        area = z[..., 2] * z[..., 3]
        big = area[:, None, :] >= p.container_ratio * area[:, :, None]
        ov = _overlap(z, z)  # (N, K, K): share of k under j
        ov = torch.where((ov >= p.min_overlap) & big & ~eye & self.containers[None, None, :],
                         ov, torch.zeros((), **self._dd))
        for k in range(K):
            free = self.holder == FREE
            w = torch.where(free[:, k:k + 1] & free, ov[:, k], torch.zeros((), **self._dd))
            tot = w.sum(-1)
            can = tot > 0
            if not bool(can.any()):
                continue
            q = torch.cat([torch.where(can, 1.0 - ph, 1.0)[:, None],
                           ph * w / tot.clamp(min=1e-300)[:, None]], -1)  # (N, 1 + K)
            rows, slot = torch.nonzero(q > 0, as_tuple=True)
            if len(rows) > p.max_children * N0:  # too many: draw this object's hide
                u = self._rand(self.n)[:, None]
                pick = (torch.cumsum(q, -1) < u).sum(-1).clamp(max=K)
                self.holder[:, k] = torch.where(pick > 0, pick - 1, self.holder[:, k])
                continue
            self.x, self.P, ov = self.x[rows], self.P[rows], ov[rows]
            h = self.holder[rows].clone()
            h[:, k] = torch.where(slot > 0, slot - 1, h[:, k])
            self.holder = h
            self.log_w = self.log_w[rows] + torch.log(q[rows, slot])

    def _switch_children(self, ps: float) -> None:
        """Every particle with close free look-alikes becomes its children: no switch, and each
        close pair switched (``ps`` each, at most one pair a frame). Past ``max_children``
        times N rows one child per particle is drawn instead, stratified over the particles."""
        p = self.params
        N, K = self.n, self.K
        free = self.holder == FREE
        iu = torch.triu_indices(K, K, 1, device=self.device)
        a, b = iu[0], iu[1]
        same = (self.groups[a] == self.groups[b]) & (self.groups[a] >= 0)
        if not bool(same.any()):
            return
        a, b = a[same], b[same]
        c = self.x[..., :2]
        d = torch.linalg.vector_norm(c[:, a] - c[:, b], dim=-1)  # (N, Pairs)
        sz = self._sizes()
        gate = p.switch_gate * 0.5 * (sz[:, a] + sz[:, b])
        close = (d < gate) & free[:, a] & free[:, b]
        if not bool(close.any()):
            return
        probs = close.to(self.x.dtype) * ps
        stay = (1.0 - probs.sum(-1)).clamp(min=0.0)
        q = torch.cat([stay[:, None], probs], -1)
        q = q / q.sum(-1, keepdim=True)  # (N, 1 + Pairs): at most one pair a frame
        rows, slot = torch.nonzero(q > 0, as_tuple=True)  # the children that can be
        expand = len(rows) <= p.max_children * N
        if not expand:  # too many: draw one child per particle
            cum = torch.cumsum(q, -1)
            slot = (cum < self._strata(1) * cum[:, -1:]).sum(-1).clamp(max=q.shape[1] - 1)
            rows = torch.arange(N, device=self.device)
        x, P = self.x[rows].clone(), self.P[rows].clone()
        # only the pairs some child switches (each child is one row: the pairs' rows are
        # disjoint, so their order does not matter); a loop over every look-alike pair was
        # most of a step among tens of look-alikes
        for s in torch.unique(slot[slot > 0]).tolist():
            i = int(s) - 1
            sel = torch.nonzero(slot == s)[:, 0]
            if len(sel):
                ia, ib = int(a[i]), int(b[i])
                x[sel, ia], x[sel, ib] = self.x[rows[sel], ib], self.x[rows[sel], ia]
                P[sel, ia], P[sel, ib] = self.P[rows[sel], ib], self.P[rows[sel], ia]
        self.x, self.P, self.holder = x, P, self.holder[rows]
        if expand:
            self.log_w = self.log_w[rows] + torch.log(q[rows, slot])

    def _weigh(self, Z: NDArray[np.float64], extra: NDArray[np.float64] | None,
               kappa: float) -> None:
        p = self.params
        N, K = self.n, self.K
        free = self.holder == FREE
        log_miss = math.log1p(-p.p_detect)
        # every free object missed, corrected below for the ones that take a detection
        inc = log_miss * free.sum(-1).to(self.x.dtype)
        M = len(Z)
        if M:
            sz = self._sizes()  # (N, K)
            R = torch.diag(torch.as_tensor(p.meas_std, **self._dd) ** 2) * (sz ** 2)[..., None, None]
            S = self.P[..., :MEAS_DIM, :MEAS_DIM] + R  # H P H^T + R, H picks the box
            S = 0.5 * (S + S.transpose(-1, -2))
            L = torch.linalg.cholesky(S)
            logdet = 2.0 * torch.log(torch.diagonal(L, dim1=-2, dim2=-1)).sum(-1)
            hx = self.x[..., :MEAS_DIM]
            zt = torch.as_tensor(box_to_z(Z), **self._dd)  # (M, 4)
            # innovation log-likelihoods of every detection under every object: (N, K, M)
            y = zt[None, None, :, :] - hx[:, :, None, :]
            w = torch.linalg.solve_triangular(L, y.transpose(-1, -2), upper=False)  # (N,K,4,M)
            maha = (w * w).sum(-2)
            ll = -0.5 * (maha + logdet[..., None] + MEAS_DIM * _LOG_2PI)
            ll = ll + (math.log(p.p_detect) - log_miss)
            if extra is not None:
                ll = ll + torch.as_tensor(extra.T, **self._dd)[None]
            avail = free.clone()
            assigned = torch.full((N, K), -1, dtype=torch.long, device=self.device)
            log_k = math.log(kappa)
            ar = torch.arange(N, device=self.device)
            for m in range(M):
                r = torch.where(avail, ll[..., m], torch.full_like(ll[..., m], -math.inf))
                r = torch.cat([r, torch.full((N, 1), log_k, **self._dd)], -1)  # clutter last
                lse = torch.logsumexp(r, -1)
                inc = inc + lse
                # Gumbel-max draw from q(m -> c) = softmax(r)
                g = -torch.log(-torch.log(self._rand(N, K + 1).clamp(min=1e-300)))
                c = torch.argmax(r + g, -1)
                hit = c < K
                rows = ar[hit]
                assigned[rows, c[hit]] = m
                avail[rows, c[hit]] = False
            # Kalman update of every object that took a detection
            took = assigned >= 0
            if bool(took.any()):
                zi = zt[assigned.clamp(min=0)]  # (N, K, 4)
                PHt = self.P[..., :, :MEAS_DIM]  # P H^T: (N, K, 8, 4)
                # S^-1 H P, then K = P H^T S^-1 and P+ = P - K S K^T = P - P H^T S^-1 H P
                SiHP = torch.cholesky_solve(PHt.transpose(-1, -2), L)  # (N, K, 4, 8)
                innov = zi - hx
                xn = self.x + (SiHP.transpose(-1, -2) @ innov[..., None])[..., 0]
                Pn = self.P - PHt @ SiHP
                Pn = 0.5 * (Pn + Pn.transpose(-1, -2))
                self.x = torch.where(took[..., None], xn, self.x)
                self.P = torch.where(took[..., None, None], Pn, self.P)
        lw = self.log_w + inc
        z = torch.logsumexp(lw, 0)
        self.log_evidence += float(z)
        self.log_w = lw - z

    def _optimal_resample(self, N: int) -> None:
        """Back to ``N`` particles with Fearnhead and Clifford's optimal resampling: with ``c``
        solving ``sum_i min(c w_i, 1) = N``, every particle with ``w_i >= 1 / c`` is kept with
        its weight, and ``N - kept`` of the others are drawn by systematic sampling with
        spacing ``1 / c`` (each at most once, as each ``w_i < 1 / c``), weighing ``1 / c``.
        Unbiased, and no particle is duplicated."""
        w = self.weights
        n = len(w)
        ws, order = torch.sort(w, descending=True)
        tail = torch.flip(torch.cumsum(torch.flip(ws, [0]), 0), [0])  # sum of ws[k:]
        k = torch.arange(N, device=self.device, dtype=w.dtype)
        cs = (N - k) / tail[:N].clamp(min=1e-300)
        ok = cs * ws[:N] < 1.0  # ws[k] goes to the draw
        kk = int(torch.nonzero(ok)[0, 0]) if bool(ok.any()) else N
        keep = order[:kk]
        if kk < N:
            c = float(cs[kk])
            rest = order[kk:]
            cum = torch.cumsum(ws[kk:], 0)
            u = float(self._rand(1)[0]) / c
            pos = u + torch.arange(N - kk, device=self.device, dtype=w.dtype) / c
            pick = rest[torch.searchsorted(cum, pos).clamp(max=n - kk - 1)]
            idx = torch.cat([keep, pick])
            lw = torch.cat([torch.log(ws[:kk]),
                            torch.full((N - kk,), -math.log(c), **self._dd)])
        else:
            idx, lw = keep, torch.log(ws[:kk])
        self.x, self.P, self.holder = self.x[idx], self.P[idx], self.holder[idx]
        self.log_w = lw - torch.logsumexp(lw, 0)

    def resample(self) -> None:
        """Systematic resampling with the set's generator; weights become uniform."""
        idx = systematic_resample(self.log_w, self.generator)
        self.x, self.P, self.holder = self.x[idx], self.P[idx], self.holder[idx]
        self.log_w = torch.full_like(self.log_w, -math.log(self.n))
        self.n_resampled += 1

    # ------------------------------------------------------------------ answers
    def holder_p(self) -> NDArray[np.float64]:
        """(K, K + 1): ``p(holder of k = j)``, the last column ``p(k is free)``."""
        w = self.weights
        oh = torch.nn.functional.one_hot(torch.where(self.holder == FREE, self.K, self.holder),
                                         self.K + 1).to(w.dtype)
        return (w[:, None, None] * oh).sum(0).cpu().numpy()

    def carrier_p(self) -> NDArray[np.float64]:
        """(K, K): ``p(the carrier of k is object j)`` (outermost free object up its chain)."""
        w = self.weights
        oh = torch.nn.functional.one_hot(self._carrier_index(), self.K).to(w.dtype)
        return (w[:, None, None] * oh).sum(0).cpu().numpy()

    def match_p(self, boxes: ArrayLike, gate: float = 1.0) -> NDArray[np.float64]:
        """(K, B + 1): ``p(object k's carrier is at box b)`` for boxes ``[x1, y1, x2, y2]``
        (B, 4) px, e.g. where the tracks are at the last frame; the last column is "at none"
        (nearest box farther than ``gate`` sizes).

        In each particle every object's carrier is matched to the box nearest its (carrier's)
        centre, in units of the carrier's size.
        """
        bz = torch.as_tensor(box_to_z(np.asarray(boxes, dtype=np.float64).reshape(-1, 4)),
                             **self._dd)
        B = len(bz)
        w = self.weights
        if B == 0:
            out = np.zeros((self.K, 1))
            out[:, 0] = 1.0
            return out
        car = self._carrier_index()
        cz = self.x[..., :2]  # free objects' centres; carriers are free
        cc = torch.gather(cz, 1, car[..., None].expand(-1, -1, 2))  # (N, K, 2)
        sz = torch.gather(self._sizes(), 1, car)  # (N, K)
        d = torch.linalg.vector_norm(cc[:, :, None, :] - bz[None, None, :, :2], dim=-1) / \
            sz[..., None]
        best = torch.argmin(d, -1)
        near = torch.gather(d, -1, best[..., None])[..., 0] <= gate
        idx = torch.where(near, best, torch.full_like(best, B))
        oh = torch.nn.functional.one_hot(idx, B + 1).to(w.dtype)
        return (w[:, None, None] * oh).sum(0).cpu().numpy()

    def hypotheses(self, top: int = 5) -> list[tuple[tuple[int, ...], float]]:
        """The ``top`` most probable holder assignments ``(holder of each object, p)``."""
        w = self.weights.cpu().numpy()
        h = self.holder.cpu().numpy()
        acc: dict[tuple[int, ...], float] = {}
        for row, wi in zip(map(tuple, h.tolist()), w, strict=True):
            acc[row] = acc.get(row, 0.0) + float(wi)
        return sorted(acc.items(), key=lambda kv: -kv[1])[:top]


def groups_from_labels(labels: Sequence[str]) -> NDArray[np.int64]:
    """Look-alike groups from one label per object (equal labels, one group)."""
    ids: dict[str, int] = {}
    return np.array([ids.setdefault(lb, len(ids)) for lb in labels], dtype=np.int64)
