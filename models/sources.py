"""Observation sources by name: each turns a scene folder and a query into a log's records.

``oracle`` and ``simulated`` read the scene's ``truth.json``; ``opencv`` reads only
``video.mp4``: on a folder from ``scenes.render`` (it has ``scene.json``) the rendered-scene
detector of ``models.opencv.scene_detector`` and the pipeline calls built on it
(``models.opencv.scene_pipeline``, which takes the query's instruction text from ``scene.json``
and nothing else), on any other folder ``models.opencv.observe_video``.
"""

from __future__ import annotations

from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np

from g2tr_belief.observations import VideoInfo

__all__ = ["Source", "SourceError", "SOURCES", "get_source", "records_for", "oracle", "simulated",
           "opencv"]

Source = Callable[[Path, int, np.random.Generator], tuple[VideoInfo, list[Any]]]


class SourceError(ValueError):
    """An unknown source name or a scene folder a source cannot use."""


def oracle(scene_dir: Path, query_index: int, rng: np.random.Generator
           ) -> tuple[VideoInfo, list[Any]]:
    """The truth as observations (no noise; ``rng`` unused)."""
    from .oracle import oracle_log
    return oracle_log(scene_dir, query_index)


def simulated(scene_dir: Path, query_index: int, rng: np.random.Generator
              ) -> tuple[VideoInfo, list[Any]]:
    """The G2TR pipeline's calls answered with the noise of the models' cards."""
    from .simulated import simulated_log
    return simulated_log(scene_dir, query_index, rng)


def opencv(scene_dir: Path, query_index: int, rng: np.random.Generator
           ) -> tuple[VideoInfo, list[Any]]:
    """Real pixel models on ``video.mp4`` (never the truth)."""
    video = scene_dir / "video.mp4"
    if not video.exists():
        raise SourceError(f"{scene_dir}: no video.mp4 for the opencv models")
    if (scene_dir / "scene.json").exists():
        # a folder from scenes.render: the detector for rendered tables (reads the video only)
        from .opencv.scene_pipeline import scene_log
        return scene_log(scene_dir, query_index)
    from .opencv import observe_video
    return observe_video(video, rng)


#: The built-in sources, name -> function(scene_dir, query_index, rng) -> (video line, records).
#: The command line finds sources by name through ``experiments.registry`` (entry-point group
#: ``g2tr_belief.sources``, where these are declared too), so a third party adds one there.
SOURCES: dict[str, Source] = {"oracle": oracle, "simulated": simulated, "opencv": opencv}


def get_source(name: str) -> Source:
    """The source called ``name``; a :class:`SourceError` naming the known ones otherwise."""
    try:
        return SOURCES[name]
    except KeyError:
        raise SourceError(f"unknown source {name!r} (known: {', '.join(SOURCES)})") from None


def records_for(scene_dir: str | Path, source: str, query_index: int,
                rng: np.random.Generator, fn: Source | None = None
                ) -> tuple[VideoInfo, list[Any]]:
    """Run source ``source`` (the function ``fn`` when given, else the built-in of that name) on
    a scene folder for one query."""
    d = Path(scene_dir)
    if not d.is_dir():
        raise SourceError(f"{d}: not a scene folder")
    return (fn or get_source(source))(d, query_index, rng)
