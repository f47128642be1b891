"""The nuisance-tracks study: boxes of a copy mapped back exactly, identities read from the
log, and the kept share counting a split, a late start or a moved box as not kept."""

from __future__ import annotations

import numpy as np
import pytest

from experiments.nuisance_tracks import back_box, exact_log, hand_share, identities, kept_share
from g2tr_belief.observations import Detections, ObservationLog, VideoInfo
from models.opencv.params import PerceptionParams


def _log(frames: dict[int, list[tuple[int, list[float]]]], hands: dict[int, int] | None = None,
         width: int = 640) -> ObservationLog:
    recs = []
    for f in sorted(frames):
        objs = frames[f]
        recs.append(Detections(source="opencv-objects", frame=f,
                               boxes=np.array([b for _, b in objs], float).reshape(-1, 4),
                               scores=np.full(len(objs), 0.9), labels=("object",) * len(objs),
                               extra={"ids": [i for i, _ in objs]}))
        k = (hands or {}).get(f, 0)
        recs.append(Detections(source="opencv-hands", frame=f,
                               boxes=np.tile([0.0, 0.0, 10.0, 10.0], (k, 1)),
                               scores=np.full(k, 0.95), labels=("hand",) * k))
    return ObservationLog(video=VideoInfo(source="video", fps=30.0, size=(width, 480),
                                          n_frames=max(frames) + 1), records=tuple(recs))


def test_back_box_inverts_each_copy():
    assert back_box([530, 20, 630, 70], "mirror", 640) == [10, 20, 110, 70]
    assert back_box([530, 20, 630, 70], "flip", 640) == [10, 20, 110, 70]
    assert back_box([75, 30, 225, 150], "scale0.75", 640) == pytest.approx([100, 40, 300, 200])
    assert back_box([1, 2, 3, 4], "reencode", 640) == [1, 2, 3, 4]


def test_identities_and_kept_share():
    a, b = [100.0, 100.0, 200.0, 200.0], [300.0, 100.0, 400.0, 200.0]
    clip = _log({f: [(0, a), (1, b), (-1, [0.0, 0.0, 5.0, 5.0])] for f in range(10)},
                hands={2: 1, 3: 2})
    ids = identities(clip)
    assert sorted(ids) == [0, 1] and len(ids[0]) == 10  # -1 (seen in motion) left out
    assert hand_share(clip) == pytest.approx(0.2)
    # the same objects under other identities, mirrored: all kept
    mirrored = _log({f: [(5, back_box(b, "mirror", 640)), (7, back_box(a, "mirror", 640))]
                     for f in range(10)})
    assert kept_share(ids, identities(mirrored, "mirror", 640)) == 1.0
    # one object found only from frame 6 on (under half of its frames), the other split in
    # three boxes: neither kept
    late = _log({f: ([(0, a)] if f >= 6 else []) + [
        (1, [300.0, 100.0, 333.0, 200.0]), (2, [333.0, 100.0, 366.0, 200.0]),
        (3, [366.0, 100.0, 400.0, 200.0])] for f in range(10)})
    assert kept_share(ids, identities(late)) == 0.0
    # found from frame 4 on: 6 of 10 frames agree, kept
    half = _log({f: [(0, a)] for f in range(4, 10)})
    assert kept_share(ids, identities(half)) == 0.5
    assert kept_share({}, ids) == 1.0


def test_exact_flip_of_a_clip_is_perceived_mirrored(tmp_path, rng, two_box_clip):
    src = tmp_path / "c.mp4"
    two_box_clip(src, rng)
    from models.opencv import observe_video

    video, recs = observe_video(src, params=PerceptionParams())
    ref = identities(ObservationLog(video=video, records=tuple(recs)))
    flipped = identities(exact_log(src, "flip", PerceptionParams()), "flip", video.size[0])
    assert ref and kept_share(ref, flipped) == 1.0
