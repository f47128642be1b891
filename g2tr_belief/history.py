"""Read-only views of what the tracker knows about each object over the whole video.

:class:`TrackView` is the one type the reasoning modules (interaction, containment, identity,
posterior) read: frames where the track had an estimate, its box there, whether it was seen, its
class and colour evidence. They never touch the tracker's mutable state.
"""

from __future__ import annotations

import bisect
import math
from collections.abc import Iterator, Mapping, Sequence
from dataclasses import dataclass, field

import numpy as np
from numpy.typing import NDArray

from .geometry import box_centre, box_size  # re-exported: the old home

__all__ = ["FrameBoxes", "SeenBoxes", "TrackView", "box_centre", "box_size"]


@dataclass(frozen=True, slots=True, eq=False)
class TrackView:
    """One object's history.

    Attributes
    ----------
    id : track id.
    frames : (F,) int, increasing: frames at which the belief stepped while the track existed.
    boxes : (F, 4) px: the box estimate at those frames (the last seen box while unseen).
    seen : (F,) bool: a detection was assigned to the track at that frame.
    class_logp : class word -> log-probability of the track being that class.
    colors : colour word -> share of the track's detections that named it.
    origin : id of the tracker's track this view was cut from where it jumped between objects
        (pieces of one jump are different objects, not one object coming back).
    unlisted_logp : log-probability of each class word no source used (the object may be of a
        class no detector named); ``-inf`` when the named words are all the classes there are.
    """

    id: int
    frames: NDArray[np.int64]
    boxes: NDArray[np.float64]
    seen: NDArray[np.bool_]
    class_logp: Mapping[str, float] = field(default_factory=dict)
    colors: Mapping[str, float] = field(default_factory=dict)
    origin: int | None = None  # the tracker track this piece was split from (a jump), if any
    unlisted_logp: float = -math.inf
    # The seen frames and boxes, taken once: the reasoning asks for them at every frame it
    # looks at, and a view never changes (its arrays are not to be written).
    _seen_frames: NDArray[np.int64] = field(init=False, repr=False, compare=False)
    _seen_boxes: NDArray[np.float64] = field(init=False, repr=False, compare=False)

    def __post_init__(self) -> None:
        sf, sb = self.frames[self.seen], self.boxes[self.seen]
        sf.flags.writeable = sb.flags.writeable = False
        object.__setattr__(self, "_seen_frames", sf)
        object.__setattr__(self, "_seen_boxes", sb)

    @property
    def seen_frames(self) -> NDArray[np.int64]:
        return self._seen_frames

    @property
    def seen_boxes(self) -> NDArray[np.float64]:
        return self._seen_boxes

    @property
    def first_seen(self) -> int:
        s = self._seen_frames
        return int(s[0]) if len(s) else int(self.frames[0])

    @property
    def last_seen(self) -> int:
        s = self._seen_frames
        return int(s[-1]) if len(s) else int(self.frames[0])

    @property
    def n_seen(self) -> int:
        return len(self._seen_frames)

    def box_at(self, frame: int, *, seen_only: bool = True) -> NDArray[np.float64] | None:
        """The box at ``frame``: the last (seen) estimate at or before it, ``None`` before the
        track began."""
        fr = self.seen_frames if seen_only else self.frames
        bx = self.seen_boxes if seen_only else self.boxes
        i = int(np.searchsorted(fr, frame, side="right")) - 1
        return None if i < 0 else bx[i]

    def seen_near(self, frame: int, window: int) -> bool:
        s = self.seen_frames
        i = np.searchsorted(s, frame - window)
        return bool(i < len(s) and s[i] <= frame + window)

    def class_p(self, word: str) -> float:
        lp = self.class_logp.get(word)
        if lp is None:
            return float(np.exp(self.unlisted_logp)) if self.class_logp else 0.0
        return float(np.exp(lp))

    @property
    def top_class(self) -> str | None:
        if not self.class_logp:
            return None
        return max(self.class_logp.items(), key=lambda kv: kv[1])[0]


class SeenBoxes:
    """Every view's seen boxes in one array, to read all views' boxes at a frame in one call.

    ``boxes_at(f)`` gives, for each view (in the order given), what :meth:`TrackView.box_at` of
    ``f`` gives (the last seen box at or before ``f``): the boxes (n, 4) and whether there is one
    (n,) (rows without one are zero). The same rows of the same arrays, so the same numbers.
    """

    __slots__ = ("views", "ids", "last_seen", "n_seen", "last_boxes", "_keys", "_boxes",
                 "_start", "_span", "_lo")

    #: The last one made by :meth:`of` (the views of one query are read by the segments and
    #: by the holders alike; building it is a pass over every seen row).
    _last: SeenBoxes | None = None

    @classmethod
    def of(cls, views: Sequence[TrackView]) -> SeenBoxes:
        """``SeenBoxes(views)``, or the one made last for the same view objects in the same
        order (a view never changes, so its arrays are the same)."""
        last = SeenBoxes._last
        if last is not None and len(last.views) == len(views) and all(
                a is b for a, b in zip(last.views, views, strict=True)):
            return last
        out = cls(views)
        SeenBoxes._last = out
        return out

    def __init__(self, views: Sequence[TrackView]) -> None:
        self.views = list(views)
        n = len(self.views)
        self.ids = np.array([v.id for v in self.views], dtype=np.int64)
        frames = [v.seen_frames for v in self.views]
        self.n_seen = np.array([len(f) for f in frames], dtype=np.int64)
        self.last_seen = np.array([v.last_seen for v in self.views], dtype=np.int64)
        top = max((int(f[-1]) for f in frames if len(f)), default=0)
        lo = min((int(f[0]) for f in frames if len(f)), default=0)
        # one increasing key per seen row: the view's index, then its frame
        self._span = top - min(lo, 0) + 2
        self._start = np.zeros(n + 1, dtype=np.int64)
        np.cumsum(self.n_seen, out=self._start[1:])
        if n and self._start[-1]:
            owner = np.repeat(np.arange(n, dtype=np.int64), self.n_seen)
            self._keys = owner * self._span + (np.concatenate(frames) - min(lo, 0))
            self._boxes = np.concatenate([v.seen_boxes for v in self.views])
        else:
            self._keys = np.zeros(0, dtype=np.int64)
            self._boxes = np.zeros((0, 4))
        self._lo = min(lo, 0)
        # each view's last seen box (zeros for a view never seen)
        self.last_boxes = np.zeros((n, 4))
        has = self.n_seen > 0
        self.last_boxes[has] = self._boxes[self._start[1:][has] - 1]

    def boxes_at(self, frame: int) -> tuple[NDArray[np.float64], NDArray[np.bool_]]:
        n = len(self.views)
        f = min(max(int(frame) - self._lo, -1), self._span - 1)
        q = np.arange(n, dtype=np.int64) * self._span + f
        i = np.searchsorted(self._keys, q, side="right") - 1
        ok = (i >= self._start[:-1]) & (f >= 0)
        out = np.zeros((n, 4))
        out[ok] = self._boxes[i[ok]]
        return out, ok

    def seen_near(self, frame: int, window: int) -> NDArray[np.bool_]:
        """:meth:`TrackView.seen_near` of every view: a seen frame within ``window`` of
        ``frame``, shape (n,)."""
        n = len(self.views)
        a = max(int(frame) - int(window) - self._lo, 0)
        b = min(int(frame) + int(window) - self._lo, self._span - 1)
        if a > b:
            return np.zeros(n, dtype=bool)
        base = np.arange(n, dtype=np.int64) * self._span
        lo = np.searchsorted(self._keys, base + a, side="left")
        hi = np.searchsorted(self._keys, base + b, side="right")
        return hi > lo


class FrameBoxes(Mapping[int, NDArray[np.float64]]):
    """Frame -> (M, 4) px, the boxes measured at each stepped frame, kept as one array grown in
    chunks (frames appended in increasing order): a long video's boxes take 32 bytes each, not
    an array object per frame. Reading a frame gives a read-only view."""

    def __init__(self) -> None:
        self._frames: list[int] = []
        self._start: list[int] = [0]
        self._boxes = np.zeros((1024, 4))
        self._n = 0
        # the frames and row starts again as arrays grown in chunks, for :meth:`flat`
        self._frames_a = np.zeros(1024, dtype=np.int64)
        self._start_a = np.zeros(1025, dtype=np.int64)

    def append(self, frame: int, boxes: NDArray[np.float64]) -> None:
        """Store ``boxes`` (M, 4) for ``frame``, later than every frame stored."""
        if self._frames and frame <= self._frames[-1]:
            raise ValueError(f"FrameBoxes: frame {frame} is not after {self._frames[-1]}")
        b = np.asarray(boxes, dtype=np.float64).reshape(-1, 4)
        e = self._n + len(b)
        if e > len(self._boxes):  # grown by half, as the tracker's history log
            grown = np.zeros((max(e, len(self._boxes) + len(self._boxes) // 2), 4))
            grown[: self._n] = self._boxes[: self._n]
            self._boxes = grown
        self._boxes[self._n:e] = b
        self._n = e
        k = len(self._frames)
        if k == len(self._frames_a):
            self._frames_a = np.concatenate([self._frames_a, np.zeros(k, dtype=np.int64)])
            self._start_a = np.concatenate([self._start_a, np.zeros(k, dtype=np.int64)])
        self._frames_a[k] = int(frame)
        self._start_a[k + 1] = e
        self._frames.append(int(frame))
        self._start.append(e)

    def _index(self, frame: object) -> int:
        if not isinstance(frame, int | np.integer):
            return -1
        i = bisect.bisect_left(self._frames, int(frame))
        return i if i < len(self._frames) and self._frames[i] == frame else -1

    def __getitem__(self, frame: int) -> NDArray[np.float64]:
        i = self._index(frame)
        if i < 0:
            raise KeyError(frame)
        v = self._boxes[self._start[i]:self._start[i + 1]]
        v.flags.writeable = False
        return v

    def __contains__(self, frame: object) -> bool:
        return self._index(frame) >= 0

    def __iter__(self) -> Iterator[int]:
        return iter(self._frames)

    def __len__(self) -> int:
        return len(self._frames)

    def flat(self, frames: NDArray[np.int64]) -> tuple[NDArray[np.float64], NDArray[np.int64]]:
        """Every box at ``frames`` (increasing) in one array (K, 4), and the index in ``frames``
        of each box's frame (K,): the frames' boxes in order, frames without any left out."""
        if len(frames) == len(self._frames) and np.array_equal(frames,
                                                               self._frames_a[: len(frames)]):
            counts = np.diff(self._start_a[: len(frames) + 1])
            idx = np.repeat(np.arange(len(frames), dtype=np.int64), counts)
            flat = self._boxes[: self._n]
            flat.flags.writeable = False
            return flat, idx
        k = len(self._frames)
        fr, st = self._frames_a[:k], self._start_a[: k + 1]
        q = np.asarray(frames, dtype=np.int64)
        at = np.minimum(np.searchsorted(fr, q), max(k - 1, 0))
        ok = (at < k) & (fr[at] == q) if k else np.zeros(len(q), dtype=bool)
        pos = np.flatnonzero(ok)
        lo, hi = st[at[pos]], st[at[pos] + 1]
        rows = _ranges(lo, hi)
        idx = np.repeat(pos.astype(np.int64), hi - lo)
        return self._boxes[rows], idx

    def spans(self, frames: NDArray[np.int64]
              ) -> tuple[NDArray[np.float64], NDArray[np.int64], NDArray[np.int64]]:
        """Every box stored (K, 4), read-only, and for each of ``frames`` the rows ``[lo, hi)``
        of its boxes there (``lo == hi`` for a frame not stored)."""
        k = len(self._frames)
        fr, st = self._frames_a[:k], self._start_a[: k + 1]
        q = np.asarray(frames, dtype=np.int64)
        at = np.minimum(np.searchsorted(fr, q), max(k - 1, 0))
        ok = (fr[at] == q) if k else np.zeros(len(q), dtype=bool)
        lo = np.where(ok, st[at], 0)
        hi = np.where(ok, st[np.minimum(at + 1, k)], 0)
        flat = self._boxes[: self._n]
        flat.flags.writeable = False
        return flat, lo, hi


def _ranges(lo: NDArray[np.int64], hi: NDArray[np.int64]) -> NDArray[np.int64]:
    """``np.concatenate([np.arange(a, b) for a, b in zip(lo, hi)])`` without the loop."""
    n = np.maximum(hi - lo, 0)
    tot = int(n.sum())
    if tot == 0:
        return np.zeros(0, dtype=np.int64)
    first = np.cumsum(n) - n  # where each range starts in the output
    return np.arange(tot, dtype=np.int64) - np.repeat(first - lo, n)
