"""One call for the command line: ``g2tr ground/run ... --overlay OUT.mp4 --rerun OUT.rrd``."""

from __future__ import annotations

import os
from pathlib import Path

from ..likelihoods import Cards
from ..observations import ObservationLog
from ..query import Query
from .overlay import write_overlay
from .progress import progress
from .timeline import replay

__all__ = ["write_sinks"]


def write_sinks(log: ObservationLog, query: Query | str, *,
                overlay: str | os.PathLike[str] | None = None,
                rerun: str | os.PathLike[str] | None = None,
                video_path: str | os.PathLike[str] | None = None, cards: Cards | None = None,
                quiet: bool = False) -> list[Path]:
    """Replay ``log`` for ``query`` and write the overlay video and/or the Rerun recording.

    Parameters
    ----------
    overlay : the ``.mp4`` to write (H.264 through PyAV; OpenCV's mp4v without it).
    rerun : the ``.rrd`` to write (needs ``rerun-sdk``; raises ``RerunUnavailable`` without it).
    video_path : the video the log is about; a grey canvas when ``None``.
    quiet : no progress bars (they are off anyway when stdout is not a terminal).

    Returns
    -------
    the paths written.
    """
    if overlay is None and rerun is None:
        return []
    with progress("replay", quiet) as cb:
        tl = replay(log, query, cards=cards, video_path=video_path, progress=cb)
    out: list[Path] = []
    if overlay is not None:
        mp4 = Path(overlay)
        with progress("overlay", quiet) as cb:
            res = write_overlay(mp4, [tl], video_path, cards=cards, progress=cb)
        out.extend(res.paths)
    if rerun is not None:
        from .rerun_sink import write_rrd

        out.append(write_rrd(rerun, tl, video_path, cards=cards))
    return out
