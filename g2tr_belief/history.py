"""Read-only views of what the tracker knows about each object over the whole video.

:class:`TrackView` is the one type the reasoning modules (interaction, containment, identity,
posterior) read: frames where the track had an estimate, its box there, whether it was seen, its
class and colour evidence. They never touch the tracker's mutable state.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass, field

import numpy as np
from numpy.typing import NDArray

from .geometry import box_centre, box_size  # re-exported: the old home

__all__ = ["TrackView", "box_centre", "box_size"]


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
