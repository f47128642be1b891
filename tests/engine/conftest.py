"""Builders of small hand-made track views for the engine's unit tests."""

import math
from collections.abc import Callable, Mapping, Sequence

import numpy as np
import pytest

from g2tr_belief.history import TrackView

ViewMaker = Callable[..., TrackView]


def _make_view(id: int, frames: Sequence[int], boxes: Sequence[float] | np.ndarray,
               seen: Sequence[bool] | None = None, classes: Mapping[str, float] | None = None,
               colors: Mapping[str, float] | None = None, origin: int | None = None) -> TrackView:
    """A view with ``boxes`` (4,) for every frame or (F, 4); ``classes`` maps words to
    probabilities (stored as log-probabilities); every frame seen unless ``seen`` says."""
    f = np.asarray(frames, dtype=np.int64)
    b = np.asarray(boxes, dtype=np.float64)
    b = np.broadcast_to(b, (len(f), 4)).copy() if b.ndim == 1 else b.reshape(len(f), 4)
    s = np.ones(len(f), dtype=bool) if seen is None else np.asarray(seen, dtype=bool)
    return TrackView(id=id, frames=f, boxes=b, seen=s,
                     class_logp={c: math.log(p) for c, p in (classes or {}).items()},
                     colors=dict(colors or {}), origin=origin)


@pytest.fixture
def make_view() -> ViewMaker:
    return _make_view
