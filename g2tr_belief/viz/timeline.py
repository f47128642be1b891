"""What the belief knew at each frame: the data every picture of a run is drawn from.

:func:`replay` answers, for one observation log and one query,

* at every frame the belief stepped, the tracks as they were then and the holder (containment)
  beliefs of the tracks unseen then, from one belief stepped forward frame by frame. The tracker is
  causal and :meth:`~g2tr_belief.belief.Belief.holders` uses only frames up to its answer frame,
  so these are exactly what a belief stopped at that frame would hold;
* at a few evenly spaced *checkpoint* frames, the posterior of a belief fed the prefix of the log
  (every frame-free answer, and the framed records up to that frame): the identity posterior over
  time;
* the posterior of the whole log (the answer).
"""

from __future__ import annotations

import os
from collections.abc import Callable, Mapping
from dataclasses import dataclass, replace

import numpy as np
from numpy.typing import NDArray

from ..belief import Belief, BeliefParams
from ..containment import HolderBelief, carrier_distribution
from ..history import TrackView
from ..likelihoods import Cards
from ..observations import EventTime, Observation, ObservationLog, Track
from ..posterior import Posterior
from ..query import Query, parse_instruction

__all__ = ["FrameState", "Timeline", "replay", "prefix_log", "checkpoint_frames"]


@dataclass(frozen=True, slots=True, eq=False)
class FrameState:
    """The belief at one stepped frame.

    Attributes
    ----------
    frame : the frame (index into the video).
    tracks : track id -> the box (4,) px the belief held for it then (for a track the belief no
        longer steps, its last box).
    seen : track id -> whether a detection was assigned to it at this frame.
    current : ids of the tracks the belief stepped at this frame.
    holders : track id -> holder belief, for the tracks not seen at this frame.
    """

    frame: int
    tracks: Mapping[int, NDArray[np.float64]]
    seen: Mapping[int, bool]
    holders: Mapping[int, HolderBelief]
    current: frozenset[int] = frozenset()

    def carriers(self, track: int) -> dict[int | str, float]:
        """Carrier distribution of ``track`` at this frame (itself when it is seen)."""
        return carrier_distribution(track, self.holders)


@dataclass(frozen=True, slots=True, eq=False)
class Timeline:
    """Everything the pictures of one run need.

    Attributes
    ----------
    query : the parsed instruction.
    n_frames, fps, size : the video's length (frames), rate (frames/s) and (width, height) px.
    states : (S,) the belief at each stepped frame, in frame order.
    checkpoints : (K,) frames of the prefix posteriors, increasing, each a stepped frame (the
        one at or before an evenly spaced frame); the last is the last frame.
    prefix : (K,) the posterior of the log's prefix up to each checkpoint.
    final : the posterior of the whole log (``prefix[-1]`` is computed the same way).
    tracks : the whole log's track views (id -> view).
    answers : the log's event-time answers (the model answers to mark on the time axis).
    """

    query: Query
    n_frames: int
    fps: float
    size: tuple[int, int]
    states: tuple[FrameState, ...]
    checkpoints: tuple[int, ...]
    prefix: tuple[Posterior, ...]
    final: Posterior
    tracks: Mapping[int, TrackView]
    answers: tuple[EventTime, ...]

    def state_at(self, frame: int) -> FrameState | None:
        """The belief at the last stepped frame at or before ``frame`` (``None`` before the first)."""
        fr = np.fromiter((s.frame for s in self.states), dtype=np.int64, count=len(self.states))
        i = int(np.searchsorted(fr, frame, side="right")) - 1
        return None if i < 0 else self.states[i]

    def posterior_at(self, frame: int) -> Posterior | None:
        """The prefix posterior of the last checkpoint at or before ``frame``."""
        i = int(np.searchsorted(np.asarray(self.checkpoints), frame, side="right")) - 1
        return None if i < 0 else self.prefix[i]

    def identity_over_time(self) -> tuple[NDArray[np.int64], dict[int, NDArray[np.float64]]]:
        """``(frames (K,), {track id: p(target = track) at each checkpoint (K,)})``; a track that
        did not exist yet at a checkpoint has 0 there."""
        ids = sorted({k for p in self.prefix for k in p.target_p})
        out = {k: np.array([p.target_p.get(k, 0.0) for p in self.prefix]) for k in ids}
        return np.asarray(self.checkpoints, dtype=np.int64), out

    def carrier_over_time(self) -> tuple[NDArray[np.int64], dict[str, NDArray[np.float64]]]:
        """``(frames (K,), {carrier: answer mass carried by it (K,)})`` summed over candidates;
        ``"gone"`` collects the mass of answers that left the view."""
        keys = sorted({c.carrier or "gone" for p in self.prefix for c in p.candidates})
        out = {k: np.array([sum(c.p for c in p.candidates if (c.carrier or "gone") == k)
                            for p in self.prefix]) for k in keys}
        return np.asarray(self.checkpoints, dtype=np.int64), out


def checkpoint_frames(n_frames: int, k: int) -> tuple[int, ...]:
    """``k`` evenly spaced frames from ``0`` to ``n_frames - 1`` (both ends included), distinct."""
    if n_frames < 1:
        raise ValueError(f"n_frames: expected >= 1, got {n_frames}")
    if k < 1:
        raise ValueError(f"checkpoints: expected >= 1, got {k}")
    if k == 1:
        return (n_frames - 1,)
    return tuple(sorted({int(round(x)) for x in np.linspace(0, n_frames - 1, k)}))


def _frame_of(rec: Observation) -> int | None:
    if isinstance(rec, Track):
        return rec.start_frame
    return rec.frame


def prefix_log(log: ObservationLog, frame: int) -> ObservationLog:
    """The log as it stood at ``frame``: every frame-free record, the framed ones at or before
    ``frame`` (tracker runs that started by then, cut at ``frame``), and a video of
    ``frame + 1`` frames."""
    recs: list[Observation] = []
    for r in log.records:
        f = _frame_of(r)
        if f is None:
            recs.append(r)
        elif f <= frame:
            if isinstance(r, Track) and r.end_frame > frame:
                n = frame - r.start_frame + 1
                r = replace(r, boxes=r.boxes[:n],
                            scores=None if r.scores is None else r.scores[:n])
            recs.append(r)
    return ObservationLog(video=replace(log.video, n_frames=frame + 1), records=tuple(recs),
                          path=log.path)


def replay(log: ObservationLog, query: Query | str, *, cards: Cards | None = None,
           params: BeliefParams | None = None,
           video_path: str | os.PathLike[str] | None = None, checkpoints: int = 10,
           progress: Callable[[int, int], None] | None = None) -> Timeline:
    """The belief of ``log`` about ``query`` over time (see the module docstring).

    Parameters
    ----------
    log : the observation log.
    query : a parsed query or an instruction.
    cards, params, video_path : as for :meth:`Belief.from_log`.
    checkpoints : number of prefix posteriors (evenly spaced, snapped back to stepped frames, the
        last frame included; fewer when two snap to one frame).
    progress : called as ``progress(done, total)`` after each frame stepped.

    Returns
    -------
    Timeline
    """
    q = parse_instruction(query) if isinstance(query, str) else query
    full = log.video
    n = full.n_frames
    if n < 1:
        raise ValueError(f"{log.path or '<log>'}: video has no frames")
    final = Belief.from_log(log, cards, params, video_path=video_path)
    post = final.posterior(q)
    views = {tv.id: tv for tv in final.track_views()}

    # one belief stepped forward; its answer frame is moved with it
    b = Belief(full, cards, params, video_path=video_path)
    b.feed(log.records)
    states: list[FrameState] = []
    last = -1
    for f in range(n):
        b.advance(f)
        tv = b.track_views()
        stepped = max((int(t.frames[-1]) for t in tv), default=-1)
        if stepped == f and f > last:
            b.video = replace(full, n_frames=f + 1)
            hold = b.holders(tv)
            states.append(FrameState(
                frame=f,
                tracks={t.id: np.array(t.boxes[-1]) for t in tv},
                seen={t.id: bool(t.seen[-1]) and int(t.frames[-1]) == f for t in tv},
                holders=hold,
                current=frozenset(t.id for t in tv if int(t.frames[-1]) == f)))
            last = f
        if progress is not None:
            progress(f + 1, n)
    b.video = full

    # a prefix must end on a frame the belief stepped, or every object would look unseen there
    stepped_frames = np.array([s.frame for s in states], dtype=np.int64)
    cps_set = set()
    for f in checkpoint_frames(n, checkpoints):
        i = int(np.searchsorted(stepped_frames, f, side="right")) - 1
        cps_set.add(int(stepped_frames[i]) if i >= 0 else f)
    cps_set.add(n - 1)
    cps = tuple(sorted(cps_set))
    prefix: list[Posterior] = []
    for f in cps:
        if f == n - 1:
            prefix.append(post)
            continue
        pb = Belief.from_log(prefix_log(log, f), cards, params, video_path=video_path)
        prefix.append(pb.posterior(q))
    answers = tuple(r for r in log.records if isinstance(r, EventTime))
    return Timeline(query=q, n_frames=n, fps=full.fps, size=(int(full.size[0]), int(full.size[1])),
                    states=tuple(states), checkpoints=cps, prefix=tuple(prefix), final=post,
                    tracks=views, answers=answers)


def event_answer_prob(timeline: Timeline, cards: Cards | None = None) -> NDArray[np.float64]:
    """(n_frames,) the event-time answers' own likelihood over frames, normalised: what the
    answers say when the query has no event of its own to locate."""
    from ..event_time import normalise, time_loglik

    c = cards or Cards()
    if not timeline.answers:
        return np.full(timeline.n_frames, 1.0 / timeline.n_frames)
    ll = time_loglik(((r.seconds, c.for_source("event_time", r.source))
                      for r in timeline.answers), timeline.fps, timeline.n_frames)
    return np.exp(normalise(ll))


def event_prob(timeline: Timeline, cards: Cards | None = None) -> tuple[NDArray[np.float64], str]:
    """``(p (n_frames,), what)``: the posterior of the event frame, or the answers' likelihood
    when the query names no event (``what`` says which)."""
    lp = timeline.final.event_logp
    if timeline.final.query.verb is not None and np.isfinite(lp).any():
        return np.exp(lp), "event-time posterior"
    return event_answer_prob(timeline, cards), "event-time answers (query names no event)"
