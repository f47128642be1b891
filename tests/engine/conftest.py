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


def _bench_query(objects: int, frames: int, motion: str = "table", seed: int = 0) -> None:
    """Feed a belief the bench's detector stream (``experiments.bench.stream_frames``), frame by
    frame, and ask the bench's query at the end (tests patch the step they compare)."""
    from experiments.bench import IMAGE_H, IMAGE_W, stream_frames
    from g2tr_belief import Belief, Detections, VideoInfo

    b = Belief(VideoInfo(source="bench", fps=30.0, size=(int(IMAGE_W), int(IMAGE_H)),
                         n_frames=frames))
    for f, (bx, sc, _) in enumerate(stream_frames(objects, frames, np.random.default_rng(seed),
                                                  motion=motion)):
        b.observe(Detections(source="bench", frame=f, boxes=bx, scores=sc,
                             labels=("cup",) * len(bx)))
        b.advance(f)
    b.posterior("give me the cup I moved last")


@pytest.fixture
def bench_query() -> Callable[..., None]:
    return _bench_query
