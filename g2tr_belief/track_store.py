"""The tracker stepped on each frame's measurements, and the offline clean-up of its tracks.

:class:`TrackStore` steps :class:`~g2tr_belief.tracking.tracker.MultiObjectTracker` and keeps
what the frames showed beside it: which frames were stepped, which a whole-image detector looked
at, the boxes measured there, the colour words named for each track and where a run jumped
between tracks. :meth:`TrackStore.views` turns the tracker's histories into the
:class:`~g2tr_belief.history.TrackView` objects the reasoning reads: valid boxes, lone clutter
sightings dropped, short tracks dropped, jumps split, fragments stitched and boxes no
track took given to the track they lie beside.
"""

from __future__ import annotations

from collections import defaultdict
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from typing import Annotated, Any

import numpy as np
from numpy.typing import NDArray

from .checkpoint import BOXES
from .history import FrameBoxes, TrackView
from .measurements import EXTERNAL_RUN_BASE, FrameMeasurements
from .params import BeliefParams
from .stitching import attach_orphans, split_jumps, stitch_tracks
from .tracking.tracker import MultiObjectTracker

__all__ = ["TrackStore", "TrackStoreState"]


@dataclass(frozen=True, slots=True)
class TrackStoreState:
    """What :class:`TrackStore` needs to resume (checkpoint fields, see checkpoint.py).

    Attributes
    ----------
    tracker : :meth:`MultiObjectTracker.to_state`.
    dense_frames : frames a whole-image detector looked at, increasing.
    stepped_frames : frames the tracker stepped, increasing (older checkpoints: ``None``, read
        as ``dense_frames``).
    colors : track id -> colour word -> weight of the detections that named it.
    frame_boxes : frame -> (N, 4) px, the boxes measured at each stepped frame.
    jumps : a track a run jumped to -> the track it left.
    run_tracks : tracks that took a single-object run's or a grounder's vouched box (kept
        however few their sightings; older checkpoints: none).
    run_sightings : track id -> frame -> the run whose box that sighting was (older: none).
    """

    tracker: Mapping[str, Any]
    dense_frames: tuple[int, ...]
    colors: Mapping[int, Mapping[str, float]]
    stepped_frames: tuple[int, ...] | None = None
    frame_boxes: Mapping[int, Annotated[NDArray[np.float64], BOXES]] = field(default_factory=dict)
    jumps: Mapping[int, int] = field(default_factory=dict)
    run_tracks: tuple[int, ...] = ()
    run_sightings: Mapping[int, Mapping[int, int]] = field(default_factory=dict)


class TrackStore:
    """The tracker and what the stepped frames showed.

    Parameters
    ----------
    params : the belief's tunables (the tracker's, and the clean-up's ``min_track_seen``,
        ``isolated_gap``, ``stitch`` and ``stitching``).
    """

    def __init__(self, params: BeliefParams) -> None:
        self.params = params
        self.tracker = MultiObjectTracker(params.tracker)
        self._stepped_frames: list[int] = []  # frames the tracker stepped (runs alone too)
        self._dense_frames: list[int] = []  # frames a whole-image detector looked at
        self._frame_boxes = FrameBoxes()
        self._colors: dict[int, dict[str, float]] = defaultdict(dict)
        self._jumps: dict[int, int] = {}  # track a run jumped to -> the track it left
        self._run_tracks: set[int] = set()  # tracks a single-object run's box went to
        self._run_sightings: dict[int, dict[int, int]] = defaultdict(dict)  # tid -> frame -> run

    @property
    def stepped_frames(self) -> Sequence[int]:
        return self._stepped_frames

    @property
    def dense_frames(self) -> Sequence[int]:
        return self._dense_frames

    @property
    def frame_boxes(self) -> FrameBoxes:
        return self._frame_boxes

    @property
    def saw_dense(self) -> bool:
        """A whole-image detector has been stepped: what it did not report was not seen."""
        return bool(self._dense_frames)

    def step(self, m: FrameMeasurements) -> None:
        """Step the tracker on one frame's measurements (``m.steps`` must be true)."""
        res = self.tracker.step(m.frame, m.boxes, m.scores,
                                labels=list(m.labels), appearance=m.appearance,
                                run_ids=m.run_ids, live_runs=m.live_runs, vouched=m.vouched)
        for sw in res.switches:
            if sw.from_track >= 0 and sw.to_track >= 0:
                # a run left its track for another: the tracker says they are two objects
                self._jumps[int(sw.to_track)] = int(sw.from_track)
        if m.vouched is not None:
            self._run_tracks.update(int(t) for t in res.det_track[m.vouched] if t >= 0)
        if (m.run_ids >= 0).any():
            own = (m.run_ids >= 0) & (m.run_ids < EXTERNAL_RUN_BASE)
            for tid, run in zip(res.det_track[own].tolist(), m.run_ids[own].tolist(), strict=True):
                if tid >= 0:
                    self._run_tracks.add(tid)
                    self._run_sightings[tid][m.frame] = run
        self._stepped_frames.append(m.frame)
        if m.dense:
            self._dense_frames.append(m.frame)
        self._frame_boxes.append(m.frame, m.boxes)
        for i, tid in enumerate(res.det_track):
            named = m.colors[i]
            if tid < 0 or named is None:
                continue
            c = self._colors[int(tid)]
            names = (named,) if isinstance(named, str) else named
            for rank, name in enumerate(names):  # a second colour word counts half
                c[name] = c.get(name, 0.0) + (1.0 if rank == 0 else 0.5)

    def views(self, fps: float) -> list[TrackView]:
        """What the tracker knows about every confirmed object (hands and clutter excluded)."""
        p = self.params
        out = []
        stepped = np.asarray(self._stepped_frames, dtype=np.int64)
        for tid in self.tracker.track_ids:
            h = self.tracker.history(int(tid))
            seen = _drop_isolated(h.frames, h.seen, stepped, p.isolated_gap)
            if int(seen.sum()) < p.min_track_seen and int(tid) not in self._run_tracks:
                # few sightings are clutter, unless a run prompted with a grounded box saw it
                continue
            cols = self._colors.get(tid, {})
            tot = sum(cols.values())
            origin = None
            if int(tid) in self._jumps or int(tid) in self._jumps.values():
                origin = self._jumps.get(int(tid), int(tid))
            out.append(TrackView(id=int(tid), frames=h.frames, boxes=_valid_boxes(h.boxes),
                                 seen=seen, class_logp=self.tracker.class_logp(tid),
                                 unlisted_logp=self.tracker.class_unlisted_logp(tid),
                                 colors={k: v / tot for k, v in cols.items()} if tot else {},
                                 origin=origin))
        if p.stitch:
            # tracker hand-overs first (a track jumping between objects), then fragments
            # joined. Each stage gives up its list (``consume``): the fragments and the views
            # without their orphans are freed as the joined and the grown views are made,
            # rather than all kept beside them (an hour: 262 MB at the peak for 88 MB of views)
            out = self._split(out, fps)
            apart = self._apart(out)
            out, _ = stitch_tracks(out, p.stitching, apart=apart, consume=True)
            out = attach_orphans(out, self._frame_boxes, stepped, fps, p.stitching,
                                 consume=True)
        return out

    def _split(self, views: list[TrackView], fps: float) -> list[TrackView]:
        """The views split where the tracker jumped between objects
        (:func:`~.stitching.split_jumps`), the pieces with too few sightings dropped."""
        p = self.params
        next_id = max((v.id for v in views), default=-1) + 1
        pieces: list[TrackView] = []
        for v in views:
            parts = split_jumps(v, fps, p.stitching, next_id, runs=self._sighting_runs(v))
            next_id += len(parts) - 1
            pieces.extend(parts)
        return [v for v in pieces if v.n_seen >= p.min_track_seen or v.id in self._run_tracks]

    # ------------------------------------------------------------------ checkpoint
    def state(self) -> TrackStoreState:
        return TrackStoreState(
            tracker=self.tracker.to_state(), dense_frames=tuple(self._dense_frames),
            stepped_frames=tuple(self._stepped_frames),
            colors={k: dict(v) for k, v in self._colors.items()},
            frame_boxes={k: v.copy() for k, v in self._frame_boxes.items()},
            jumps=dict(self._jumps), run_tracks=tuple(sorted(self._run_tracks)),
            run_sightings={k: dict(v) for k, v in self._run_sightings.items()})

    def _apart(self, views: Sequence[TrackView]) -> set[frozenset[int]]:
        """Pairs of views that two different single-object runs saw while both were following
        their objects (their sightings' spans overlap): two objects, never one."""
        span: dict[int, tuple[int, int]] = {}
        runs_of: dict[int, set[int]] = {}
        for tid, rs in self._run_sightings.items():
            for f, r in rs.items():
                lo, hi = span.get(r, (f, f))
                span[r] = (min(lo, f), max(hi, f))
                runs_of.setdefault(tid, set()).add(r)
        mine = {v.id: runs_of.get(v.id, set()) for v in views}
        out: set[frozenset[int]] = set()
        ids = [v.id for v in views if mine[v.id]]
        for i, a in enumerate(ids):
            for b in ids[i + 1:]:
                if any(ra != rb and span[ra][0] <= span[rb][1] and span[rb][0] <= span[ra][1]
                       for ra in mine[a] for rb in mine[b]):
                    out.add(frozenset((a, b)))
        return out

    def _sighting_runs(self, v: TrackView) -> NDArray[np.int64] | None:
        """(S,) the run each seen frame of ``v`` came from, -1 for none; ``None`` when no run
        box went to it."""
        rs = self._run_sightings.get(v.id)
        if not rs:
            return None
        return np.array([rs.get(int(f), -1) for f in v.seen_frames], dtype=np.int64)

    def restore(self, s: TrackStoreState) -> None:
        """Take the state ``s`` (on a fresh store)."""
        self.tracker = MultiObjectTracker.from_state(s.tracker)
        self._dense_frames = list(s.dense_frames)
        self._stepped_frames = list(s.dense_frames if s.stepped_frames is None
                                    else s.stepped_frames)
        self._colors = defaultdict(dict, {k: dict(v) for k, v in s.colors.items()})
        self._frame_boxes = FrameBoxes()
        for k in sorted(s.frame_boxes):
            self._frame_boxes.append(int(k), np.array(s.frame_boxes[k], dtype=np.float64).reshape(-1, 4))
        self._jumps = dict(s.jumps)
        self._run_tracks = set(s.run_tracks)
        self._run_sightings = defaultdict(dict, {int(k): {int(f): int(r) for f, r in v.items()}
                                                 for k, v in s.run_sightings.items()})


def _valid_boxes(b: NDArray[np.float64], min_px: float = 1e-3) -> NDArray[np.float64]:
    """Filtered boxes with ``x2 > x1`` and ``y2 > y1``: a Kalman estimate of a 1 px detection
    can cross over; keep its centre and give it a minimal size."""
    w, h = b[:, 2] - b[:, 0], b[:, 3] - b[:, 1]
    if (w >= min_px).all() and (h >= min_px).all():
        return b
    out = b.copy()
    cx, cy = (b[:, 0] + b[:, 2]) / 2, (b[:, 1] + b[:, 3]) / 2
    w, h = np.maximum(w, min_px), np.maximum(h, min_px)
    out[:, 0], out[:, 2] = cx - w / 2, cx + w / 2
    out[:, 1], out[:, 3] = cy - h / 2, cy + h / 2
    return out


def _drop_isolated(frames: NDArray[np.int64], seen: NDArray[np.bool_], dense: Sequence[int],
                   gap: int, burst: int = 2) -> NDArray[np.bool_]:
    """``seen`` without lone bursts: at most ``burst`` sightings in a row on consecutive detector
    frames, with at least ``gap`` unseen detector frames before them and after them (the video's
    end counts as after), are clutter that hit a dormant track, not the object coming back."""
    if gap <= 0 or seen.sum() <= burst:
        return seen
    d = np.asarray(dense, dtype=np.int64)
    idx = np.flatnonzero(seen)
    rank = np.searchsorted(d, frames[idx])
    # the sightings in runs on consecutive detector frames: run r is idx[start[r]:end[r]]
    breaks = np.flatnonzero(np.diff(rank) > 1) + 1
    start = np.concatenate([[0], breaks])
    end = np.concatenate([breaks, [len(idx)]])
    before = np.zeros(len(start), dtype=np.int64)
    before[1:] = rank[start[1:]] - rank[end[:-1] - 1] - 1
    after = np.zeros(len(start), dtype=np.int64)
    after[:-1] = rank[start[1:]] - rank[end[:-1] - 1] - 1
    last = np.zeros(len(start), dtype=bool)
    last[-1] = True
    drop = (end - start <= burst) & (before >= gap) & ((after >= gap) | last)
    drop[0] = False
    out = seen.copy()
    out[idx[np.repeat(drop, end - start)]] = False
    return out
