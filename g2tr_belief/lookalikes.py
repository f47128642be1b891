"""Where the factored belief is ambiguous, the particle set decides which holder hides an object.

The factored containment (:mod:`g2tr_belief.containment`) hands a hidden object to the *track*
it vanished under, and the tracker's one association decides which cup that track ends on. Among
look-alike containers that later came close (a shell game's swaps) that one association is a
guess the belief cannot doubt: a swap at a crossing moves all the mass to the wrong cup.

:func:`resolve_holders` finds those cases, a hidden object whose holder hypotheses are several
(two or more tracks with real mass) or are look-alikes that came close together after it
vanished, and replays the detections around them through a Rao-Blackwellised
:class:`~g2tr_belief.tracking.particles.ParticleSet`: the hidden object and every look-alike of
its holders, from the last frame the object was seen to the answer frame. The particles' mass on
"the object's carrier ends at track ``j``'s box" replaces the factored belief's split of the
"inside / under a track" mass; the "gone", "in place" and "came back as" hypotheses keep theirs.
Everywhere else the factored belief stands; each :class:`HolderBelief` says which made it
(``source``), and :func:`~g2tr_belief.explain.format_explanation` prints it.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, replace
from typing import TYPE_CHECKING

import numpy as np
from numpy.typing import NDArray

from .containment import CARRIED_UNSEEN, Holder, HolderBelief
from .geometry import box_centre, box_size, iou_matrix
from .history import TrackView

if TYPE_CHECKING:  # torch is imported only when the particle set runs
    import torch

    from .tracking.particles import ParticleParams

__all__ = ["LookalikeParams", "resolve_holders", "lookalike_group", "default_device"]


@dataclass(frozen=True, slots=True)
class LookalikeParams:
    """When the particle set is switched on, and how it runs.

    Attributes
    ----------
    enabled : switch the particle set on where the factored belief is ambiguous (on by
        default; a checkpoint written before this section existed resumes with it off). It
        turns the library shell game's "Pick up the cup with the ball under it" from 9/10 to
        10/10 over seeds 0-9 (seed 7: the tracker swapped two crossing cups, the particles put
        the ball back under the right one) and changes no answer of Table 1's belief+dense and
        belief-adaptive rows (corpus seed 0, fit seed 1, rules parser). An object carried off
        unseen is left to the factored belief (see :func:`resolve_holders`).
    n_particles : particles per ambiguous object.
    close_gate : centre distance, in sizes, under which two look-alikes "came close".
    second_holder : mass a second holder hypothesis needs for the holders to be ambiguous.
    match_iou : a detection this close to a track's box at a frame is that track's.
    seed : seed of the particle set's ``torch.Generator`` (answers are reproducible).
    max_steps : detector frames the particle set steps at most. In a longer stretch since the
        object was hidden (an hour's stream: 63,000 frames, about 110 CPU s) the frames where
        two look-alikes came close or one came near the hidden object's last box (where a
        switch or a hide can happen) and five frames either side of each are stepped, and
        every ``k``-th of the others, ``k`` the least that keeps it within ``max_steps``, each
        step moving the set on by the frames between (:func:`_steps`). 900 is 30 s of 30 fps
        video; every scene of the corpora (at most 40 s at 10 fps) and every real clip is
        stepped frame by frame.
    """

    enabled: bool = True
    n_particles: int = 1024
    close_gate: float = 2.5
    second_holder: float = 0.05
    match_iou: float = 0.3
    seed: int = 0
    max_steps: int = 900

    def __post_init__(self) -> None:
        if self.n_particles < 1:
            raise ValueError(f"LookalikeParams: field 'n_particles': must be >= 1, "
                             f"got {self.n_particles}")
        if self.max_steps < 1:
            raise ValueError(f"LookalikeParams: field 'max_steps': must be >= 1, "
                             f"got {self.max_steps}")
        for name in ("close_gate", "second_holder", "match_iou"):
            v = getattr(self, name)
            if not (v >= 0 and math.isfinite(v)):
                raise ValueError(f"LookalikeParams: field '{name}': must be >= 0, got {v}")


def default_device() -> torch.device:
    """The GPU where torch sees one, else the CPU."""
    import torch

    return torch.device("cuda" if torch.cuda.is_available() else "cpu")


def _top_colour(tv: TrackView) -> str | None:
    return max(tv.colors.items(), key=lambda kv: kv[1])[0] if tv.colors else None


def _alike(a: TrackView, b: TrackView) -> bool:
    """Same most likely class and no differing colour: the detector cannot tell them apart."""
    if a.top_class != b.top_class:
        return False
    ca, cb = _top_colour(a), _top_colour(b)
    return ca is None or cb is None or ca == cb


def lookalike_group(holder_ids: Sequence[int], tracks: Sequence[TrackView],
                    after: int) -> list[int]:
    """The holders and every track alike to one of them seen after frame ``after``."""
    by_id = {tv.id: tv for tv in tracks}
    group = [k for k in holder_ids if k in by_id]
    for tv in tracks:
        if tv.id in group or tv.n_seen == 0 or tv.last_seen <= after:
            continue
        if any(_alike(tv, by_id[k]) for k in holder_ids if k in by_id):
            group.append(tv.id)
    return sorted(group)


def _came_close(group: Sequence[TrackView], frames: NDArray[np.int64], gate: float) -> bool:
    """Two tracks of the group seen at one frame with centres within ``gate`` sizes."""
    close, _, _ = _close_pairs(group, frames, gate)
    return bool(close.any())


def _close_pairs(group: Sequence[TrackView], frames: NDArray[np.int64], gate: float,
                 box: NDArray[np.float64] | None = None,
                 seeds: NDArray[np.bool_] | None = None
                 ) -> tuple[NDArray[np.bool_], NDArray[np.bool_], NDArray[np.bool_]]:
    """Whether two tracks of the group came close at one of ``frames`` (increasing): both seen
    at one frame with centres within ``gate`` sizes (the mean of their ``sqrt(w h)``, at least
    1 px each), as (K, K) bool over the pairs; and (K,) bool, the tracks linked to ``seeds``
    (K,) bool: the seeds, a track seen within ``gate`` sizes of ``box`` (``[x1, y1, x2, y2]``,
    the hidden object's last box), and, frame after frame, a track close to one linked before
    that frame (each frame's links made from those of the frames before it). ``seeds``
    ``None``: no links are followed (all false). Third, (F,) bool: the frames where a pair
    came close or a track was near ``box`` (where a switch or a hide can happen).

    Every frame at once, in runs of frames that keep the pair arrays near 2^20 entries (an
    hour's later frames are tens of thousands); only the frames with a close pair or a track
    near ``box`` are walked in order for the links."""
    K = len(group)
    close = np.zeros((K, K), dtype=bool)
    linked = np.zeros(K, dtype=bool) if seeds is None else np.asarray(seeds, dtype=bool).copy()
    fr = np.asarray(frames, dtype=np.int64)
    event = np.zeros(len(fr), dtype=bool)
    if K == 0 or len(fr) == 0:
        return close, linked, event
    if box is not None:
        bb = np.asarray(box, dtype=np.float64)[None]
        bc, bs = box_centre(bb)[0], box_size(bb)[0]
        bsize = np.sqrt(np.maximum(bs[0] * bs[1], 1.0))
    run = max(1, (1 << 20) // max(K * K, 1))
    for a in range(0, len(fr), run):
        f = fr[a:a + run]
        seen = np.zeros((len(f), K), dtype=bool)
        boxes = np.zeros((len(f), K, 4))
        for k, tv in enumerate(group):
            sf = tv.seen_frames
            if not len(sf):
                continue
            i = np.searchsorted(sf, f, side="right") - 1  # :meth:`TrackView.box_at`'s row
            ok = (i >= 0) & (sf[np.maximum(i, 0)] == f)  # seen at that very frame
            seen[:, k] = ok
            boxes[ok, k] = tv.seen_boxes[i[ok]]
        keep = seen.any(axis=1)
        if not keep.any():
            continue
        seen, boxes = seen[keep], boxes[keep]
        c, s = box_centre(boxes), box_size(boxes)
        size = np.sqrt(np.maximum(s[..., 0] * s[..., 1], 1.0))
        d = np.linalg.norm(c[:, :, None, :] - c[:, None, :, :], axis=-1)
        lim = gate * 0.5 * (size[:, :, None] + size[:, None, :])
        hit = (d < lim) & seen[:, :, None] & seen[:, None, :]
        hit &= ~np.eye(K, dtype=bool)[None]
        close |= hit.any(axis=0)
        if box is not None:
            near = (np.linalg.norm(c - bc, axis=-1) < gate * 0.5 * (size + bsize)) & seen
        else:
            near = np.zeros_like(seen)
        ev = hit.any(axis=(1, 2)) | near.any(axis=1)
        event[a + np.flatnonzero(keep)[ev]] = True
        if seeds is None:
            continue
        for j in np.flatnonzero(ev).tolist():
            linked |= near[j] | hit[j][linked].any(axis=0)
    return close, linked, event


def _steps(frames: NDArray[np.int64], most: int,
           event: NDArray[np.bool_] | None = None, margin: int = 5) -> NDArray[np.int64]:
    """The frames (increasing) to step: all of them when they are at most ``most``; else every
    ``event`` frame (F,) bool and the ``margin`` frames either side of it, and every ``k``-th of
    the others counted back from the last, ``k`` the least that keeps the whole within
    ``most`` (every ``k``-th of all of them when the events alone are more). The last frame is
    always one."""
    n = len(frames)
    if n <= most:
        return frames
    must = np.zeros(n, dtype=bool)
    must[-1] = True
    if event is not None and event.any():
        at = np.flatnonzero(event)
        grow = np.zeros(n + 1, dtype=np.int64)  # +1 from each event - margin, -1 after + margin
        np.add.at(grow, np.maximum(at - margin, 0), 1)
        np.add.at(grow, np.minimum(at + margin + 1, n), -1)
        must |= np.cumsum(grow[:n]) > 0
    left = most - int(must.sum())
    if left < 0:
        k = -(-n // most)
        return frames[::-1][::k][::-1]
    quiet = np.flatnonzero(~must)
    keep = must.copy()
    if left > 0 and len(quiet):
        k = -(-len(quiet) // left)
        keep[quiet[::-1][::k]] = True
    return frames[keep]


def _frame_detections(f: int, frame_boxes: Mapping[int, NDArray[np.float64]],
                      related: Sequence[TrackView], iou: float) -> NDArray[np.float64]:
    """The frame's measured boxes that belong to one of ``related`` (by IoU with its box)."""
    B = frame_boxes.get(f)
    if B is None or len(B) == 0:
        return np.zeros((0, 4))
    mine = [tv.box_at(f) for tv in related if tv.seen_near(f, 0)]
    ref = np.array([b for b in mine if b is not None]).reshape(-1, 4)
    if len(ref) == 0:
        return np.zeros((0, 4))
    keep = iou_matrix(B, ref).max(axis=1) >= iou
    return np.asarray(B[keep], dtype=np.float64)


def resolve_holders(tracks: Sequence[TrackView], holders: Mapping[int, HolderBelief],
                    frame_boxes: Mapping[int, NDArray[np.float64]],
                    dense_frames: Sequence[int] | NDArray[np.int64],
                    end_frame: int, *, particle_params: ParticleParams | None, params: LookalikeParams | None = None,
                    device: torch.device | None = None) -> dict[int, HolderBelief]:
    """Holder beliefs with the ambiguous ones decided by the particle set.

    Parameters
    ----------
    tracks : every object track.
    holders : the factored holder beliefs at ``end_frame`` (:func:`~g2tr_belief.containment.
        infer_holders`).
    frame_boxes : frame -> (M, 4) px, every box measured at each stepped frame.
    dense_frames : frames a whole-image detector looked at (the particle set's steps).
    end_frame : the answer frame.
    particle_params : the particle set's model (the cards' rates).
    params : when to switch it on.
    device : where the particles live (default: :func:`default_device`).

    Returns
    -------
    dict
        ``holders`` with the ambiguous entries replaced; each replaced one has ``source``
        ``"particles"`` and says over which tracks in ``log_evidence``.
    """
    lp = params or LookalikeParams()
    out = dict(holders)
    if not lp.enabled or particle_params is None:
        return out
    import torch

    from .tracking.particles import ParticleSet
    by_id = {tv.id: tv for tv in tracks}
    dense = np.asarray(dense_frames, dtype=np.int64)
    dev = default_device() if device is None else device
    for h, hb in holders.items():
        inside = [x for x in hb.hypotheses if x.kind == "in" and isinstance(x.holder, int)
                  and x.holder in by_id]
        if not inside or h not in by_id:
            continue
        if CARRIED_UNSEEN in hb.log_evidence:
            # carried off unseen: which container it went into was not watched, and the
            # particles' model (it stays at its last box until a container comes over it)
            # would pick the container nearest that box; the factored split stands
            continue
        cand = [int(x.holder) for x in inside if x.p > 0.01]  # type: ignore[arg-type]
        if not cand:
            continue
        t0 = hb.since
        group_ids = lookalike_group(cand, tracks, t0)
        group = [by_id[k] for k in group_ids]
        later = dense[(dense > t0) & (dense <= end_frame)]
        several = sum(x.p >= lp.second_holder for x in inside) >= 2
        pairs, mine, event = _close_pairs(
            group, later, lp.close_gate, by_id[h].box_at(t0),
            seeds=np.isin(np.asarray(group_ids, dtype=np.int64), cand))
        close = len(group) >= 2 and bool(pairs.any())
        if not (several or close):
            continue
        # the particle set over the holders, the look-alikes that came close to the hidden
        # object's last box, and those that came close to one of them after it did: the
        # others never came within reach of them (nor their detections), and each step costs
        # particles x objects x detections (84 cups of a 100-cup table: 4 s a step)
        group = [tv for tv, keep in zip(group, mine.tolist(), strict=True) if keep]
        start = [tv for tv in group if tv.box_at(t0) is not None and tv.first_seen <= t0]
        ends = [tv for tv in group if tv.seen_near(end_frame, 0) or tv.last_seen >= end_frame
                or tv.id in cand]
        if not start or not ends:
            continue
        objs = start + [by_id[h]]
        boxes0 = np.array([tv.box_at(t0) for tv in objs], dtype=np.float64)
        g = torch.Generator(device=dev).manual_seed(lp.seed)
        pp = replace(particle_params, n_particles=lp.n_particles)
        ps = ParticleSet(boxes0, g, pp, groups=[0] * len(start) + [1],
                         containers=[True] * len(start) + [False])
        related = group + [by_id[h]]
        prev = t0
        for f in _steps(later, lp.max_steps, event):
            Z = _frame_detections(int(f), frame_boxes, related, lp.match_iou)
            ps.step(Z, float(f - prev))
            prev = int(f)
        end_boxes = np.array([tv.box_at(end_frame) for tv in ends], dtype=np.float64)
        mp = ps.match_p(end_boxes)[-1]  # the hidden object's carrier over the end boxes
        matched = mp[:-1]
        if matched.sum() <= 0:
            continue
        m_in = sum(x.p for x in inside)
        rest = [x for x in hb.hypotheses if x not in inside]
        new_in = [Holder(ends[i].id, float(m_in * matched[i] / matched.sum()))
                  for i in range(len(ends)) if matched[i] > 0]
        hyps = tuple(sorted(rest + new_in, key=lambda x: -x.p))
        ev = dict(hb.log_evidence)
        ev[f"particle set over t{', t'.join(str(tv.id) for tv in start)} "
           f"({'several holders' if several else 'look-alikes came close'})"] = float(ps.n)
        out[h] = HolderBelief(track=h, hypotheses=hyps, since=t0, log_evidence=ev,
                              source="particles")
    return out
