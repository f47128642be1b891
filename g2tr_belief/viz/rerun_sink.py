"""An optional sink for the Rerun viewer (``rerun-sdk``): ``--rerun out.rrd``.

Logs a :class:`~g2tr_belief.viz.timeline.Timeline` on a ``frame`` timeline (and ``time`` in
seconds): the video frames, every track's box with its id and class, hidden objects as points on
their carriers with the mass as label, the containment edges as line strips, the target posterior
per candidate and the event-time posterior as scalar series, and the ``explain()`` text. The
recording is written to an ``.rrd`` file that ``rerun out.rrd`` opens.

``rerun-sdk`` (0.41, about 170 MB, numpy/pyarrow/pillow, no torch) is not a dependency of the
engine: install it with ``pip install rerun-sdk==0.41.0``. Without it :func:`write_rrd` raises
:class:`RerunUnavailable`.
"""

from __future__ import annotations

import os
from pathlib import Path
from typing import Any

import cv2
import numpy as np

from ..containment import GONE
from ..likelihoods import Cards
from .overlay import PALETTE, object_color, track_name
from .timeline import Timeline, event_prob

__all__ = ["write_rrd", "RerunUnavailable", "rerun_available"]


class RerunUnavailable(ImportError):
    """``rerun-sdk`` is not installed."""


def rerun_available() -> bool:
    """Whether ``import rerun`` works."""
    try:
        import rerun  # noqa: F401
    except ImportError:
        return False
    return True


def _rgb(bgr: tuple[int, int, int]) -> tuple[int, int, int]:
    return bgr[2], bgr[1], bgr[0]


def write_rrd(path: str | os.PathLike[str], timeline: Timeline,
              video_path: str | os.PathLike[str] | None = None, *, explain: str | None = None,
              cards: Cards | None = None, image_every: int = 1) -> Path:
    """Write ``timeline`` as a Rerun recording to ``path``.

    Parameters
    ----------
    path : the ``.rrd`` file.
    timeline : from :func:`~g2tr_belief.viz.timeline.replay`.
    video_path : the video; its frames are logged as images (every ``image_every``-th frame).
    explain : the belief's explanation, logged as a text document.

    Raises
    ------
    RerunUnavailable : without ``rerun-sdk``.
    OSError : when the video cannot be read.
    """
    try:
        import rerun as rr
    except ImportError as e:
        raise RerunUnavailable("--rerun needs rerun-sdk: pip install rerun-sdk==0.41.0") from e
    out = Path(path)
    out.parent.mkdir(parents=True, exist_ok=True)
    rec: Any = rr.RecordingStream("g2tr_belief")
    rec.save(str(out))
    tl = timeline
    rec.log("query", rr.TextDocument(f"{tl.query.instruction}\n\n{explain or ''}"), static=True)
    p_event, what = event_prob(tl, cards)
    rec.log("posterior/event", rr.SeriesLines(names=what), static=True)
    cap = None
    if video_path is not None:
        cap = cv2.VideoCapture(str(video_path))
        if not cap.isOpened():
            raise OSError(f"{video_path}: cannot open the video")
    try:
        for f in range(tl.n_frames):
            rec.set_time("frame", sequence=f)
            rec.set_time("time", duration=f / tl.fps)
            if cap is not None:
                ok, img = cap.read()
                if ok and f % max(1, image_every) == 0:
                    rec.log("video", rr.Image(cv2.cvtColor(img, cv2.COLOR_BGR2RGB)).compress(jpeg_quality=85))
            rec.log("posterior/event", rr.Scalars(float(p_event[f])))
            st = tl.state_at(f)
            if st is None or st.frame != f:
                continue
            shown = [k for k in st.tracks if k not in st.holders and k in st.current]
            if shown:
                rec.log("video/tracks", rr.Boxes2D(
                    array=np.array([st.tracks[k] for k in shown]),
                    array_format=rr.Box2DFormat.XYXY,
                    labels=[track_name(tl.tracks.get(k), k) for k in shown],
                    colors=[_rgb(PALETTE[k % len(PALETTE)]) for k in shown]))
            else:
                rec.log("video/tracks", rr.Clear(recursive=False))
            pts, labels, cols, strips = [], [], [], []
            for j in st.holders:
                for c, q in st.carriers(j).items():
                    if c == GONE or q < 0.05 or c not in st.current:
                        continue
                    b = st.tracks[int(c)]
                    centre = [(b[0] + b[2]) / 2, (b[1] + b[3]) / 2]
                    pts.append([b[2] - 8, b[1] + 8])
                    labels.append(f"{track_name(tl.tracks.get(j), j)} {q:.0%}")
                    cols.append(_rgb(object_color(tl.tracks.get(j), PALETTE[j % len(PALETTE)])))
                    strips.append([[b[2] - 8, b[1] + 8], centre])
            if pts:
                rec.log("video/hidden", rr.Points2D(pts, radii=8, labels=labels, colors=cols))
                rec.log("video/containment", rr.LineStrips2D(strips, colors=cols))
            else:
                rec.log("video/hidden", rr.Clear(recursive=False))
                rec.log("video/containment", rr.Clear(recursive=False))
        for f, post in zip(tl.checkpoints, tl.prefix, strict=True):
            rec.set_time("frame", sequence=int(f))
            rec.set_time("time", duration=int(f) / tl.fps)
            for k, p in post.target_p.items():
                rec.log(f"posterior/target/t{k}", rr.Scalars(float(p)))
    finally:
        if cap is not None:
            cap.release()
        rec.flush()
        rec.disconnect()
    return out
