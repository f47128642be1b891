"""The tracker stepped on each frame's measurements, and the offline clean-up of its tracks.

:class:`TrackStore` steps :class:`~g2tr_belief.tracking.tracker.MultiObjectTracker` and keeps
what the frames showed beside it: which frames were stepped, which a whole-image detector looked
at, the boxes measured there, the colour words named for each track and where a run jumped
between tracks. :meth:`TrackStore.views` turns the tracker's histories into the
:class:`~g2tr_belief.history.TrackView` objects the reasoning reads: valid boxes, lone clutter
sightings dropped, short tracks dropped, jumps split and fragments stitched.
"""

from __future__ import annotations

from collections import defaultdict
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from typing import Annotated, Any

import numpy as np
from numpy.typing import NDArray

from .checkpoint import BOXES
from .history import TrackView
from .measurements import FrameMeasurements
from .params import BeliefParams
from .stitching import split_jumps, stitch_tracks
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
    """

    tracker: Mapping[str, Any]
    dense_frames: tuple[int, ...]
    colors: Mapping[int, Mapping[str, float]]
    stepped_frames: tuple[int, ...] | None = None
    frame_boxes: Mapping[int, Annotated[NDArray[np.float64], BOXES]] = field(default_factory=dict)
    jumps: Mapping[int, int] = field(default_factory=dict)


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
        self._frame_boxes: dict[int, NDArray[np.float64]] = {}
        self._colors: dict[int, dict[str, float]] = defaultdict(dict)
        self._jumps: dict[int, int] = {}  # track a run jumped to -> the track it left

    @property
    def stepped_frames(self) -> Sequence[int]:
        return self._stepped_frames

    @property
    def dense_frames(self) -> Sequence[int]:
        return self._dense_frames

    @property
    def frame_boxes(self) -> Mapping[int, NDArray[np.float64]]:
        return self._frame_boxes

    @property
    def saw_dense(self) -> bool:
        """A whole-image detector has been stepped: what it did not report was not seen."""
        return bool(self._dense_frames)

    def step(self, m: FrameMeasurements) -> None:
        """Step the tracker on one frame's measurements (``m.steps`` must be true)."""
        res = self.tracker.step(m.frame, m.boxes, m.scores,
                                labels=[lb or "object" for lb in m.labels], appearance=m.appearance,
                                run_ids=m.run_ids)
        for sw in res.switches:
            if sw.from_track >= 0 and sw.to_track >= 0:
                # a run left its track for another: the tracker says they are two objects
                self._jumps[int(sw.to_track)] = int(sw.from_track)
        self._stepped_frames.append(m.frame)
        if m.dense:
            self._dense_frames.append(m.frame)
        self._frame_boxes[m.frame] = m.boxes.copy()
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
        for tid in self.tracker.track_ids:
            h = self.tracker.history(int(tid))
            seen = _drop_isolated(h.frames, h.seen, self._stepped_frames, p.isolated_gap)
            if int(seen.sum()) < p.min_track_seen:
                continue
            cols = self._colors.get(tid, {})
            tot = sum(cols.values())
            origin = None
            if int(tid) in self._jumps or int(tid) in self._jumps.values():
                origin = self._jumps.get(int(tid), int(tid))
            out.append(TrackView(id=int(tid), frames=h.frames, boxes=_valid_boxes(h.boxes),
                                 seen=seen, class_logp=self.tracker.class_logp(tid),
                                 colors={k: v / tot for k, v in cols.items()} if tot else {},
                                 origin=origin))
        if p.stitch:
            # tracker hand-overs first (a track jumping between objects), then fragments joined
            next_id = max((v.id for v in out), default=-1) + 1
            pieces: list[TrackView] = []
            for v in out:
                parts = split_jumps(v, fps, p.stitching, next_id)
                next_id += len(parts) - 1
                pieces.extend(parts)
            out = [v for v in pieces if v.n_seen >= p.min_track_seen]
            out, _ = stitch_tracks(out, p.stitching)
        return out

    # ------------------------------------------------------------------ checkpoint
    def state(self) -> TrackStoreState:
        return TrackStoreState(
            tracker=self.tracker.to_state(), dense_frames=tuple(self._dense_frames),
            stepped_frames=tuple(self._stepped_frames),
            colors={k: dict(v) for k, v in self._colors.items()},
            frame_boxes={k: v.copy() for k, v in self._frame_boxes.items()},
            jumps=dict(self._jumps))

    def restore(self, s: TrackStoreState) -> None:
        """Take the state ``s`` (on a fresh store)."""
        self.tracker = MultiObjectTracker.from_state(s.tracker)
        self._dense_frames = list(s.dense_frames)
        self._stepped_frames = list(s.dense_frames if s.stepped_frames is None
                                    else s.stepped_frames)
        self._colors = defaultdict(dict, {k: dict(v) for k, v in s.colors.items()})
        self._frame_boxes = {k: np.array(v, dtype=np.float64).reshape(-1, 4)
                             for k, v in s.frame_boxes.items()}
        self._jumps = dict(s.jumps)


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
    out = seen.copy()
    # split the sightings into runs on consecutive detector frames
    breaks = np.flatnonzero(np.diff(rank) > 1) + 1
    runs = np.split(np.arange(len(idx)), breaks)
    for r, run in enumerate(runs):
        if r == 0 or len(run) > burst:
            continue
        before = rank[run[0]] - rank[runs[r - 1][-1]] - 1
        after = (rank[runs[r + 1][0]] - rank[run[-1]] - 1) if r + 1 < len(runs) \
            else len(d) - rank[run[-1]] - 1
        if before >= gap and (after >= gap or r + 1 == len(runs)):
            out[idx[run]] = False
    return out
