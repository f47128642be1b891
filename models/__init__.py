"""Observation sources: the answers the paper's pretrained models would give about a video.

- ``oracle``: the truth as observations, without noise (the ceiling of every method);
- ``simulated``: the G2TR pipeline's calls answered with the noise of the models' cards
  (``models/cards``), plus a dense detector stream;
- ``opencv``: real pixel models that read only the video (``models.opencv``);
- ``recorded``: logs written by real models elsewhere, and the G2TR authors' dataset format;
- ``parser``: instruction -> query, rules plus a sentence-embedding model.

:func:`observe` writes ``SCENE_DIR/observations-<source>-q<I>.jsonl`` (what ``g2tr observe``
calls).
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from g2tr_belief.observations import write_log

from .sources import SOURCES, Source, SourceError, get_source, records_for

__all__ = ["observe", "log_path", "Source", "SOURCES", "SourceError", "get_source", "records_for"]


def log_path(scene_dir: str | Path, source: str, query_index: int) -> Path:
    """``SCENE_DIR/observations-<source>-q<I>.jsonl``."""
    return Path(scene_dir) / f"observations-{source}-q{query_index}.jsonl"


def observe(scene_dir: str | Path, source: str, query_index: int,
            rng: np.random.Generator | None = None, fn: Source | None = None) -> Path:
    """Observe a rendered scene folder with ``source`` for query ``query_index`` and write the log.

    Parameters
    ----------
    scene_dir : a folder from ``scenes.render`` (``truth.json``, ``scene.json``, ``video.mp4``).
    source : ``"oracle"``, ``"simulated"`` or ``"opencv"``.
    query_index : which query of the scene.
    rng : the only randomness; ``numpy.random.default_rng(0)`` when ``None``.
    fn : the source function (from ``experiments.registry``, which also knows third parties'
        sources); the built-in called ``source`` when ``None``.

    Returns
    -------
    the path of the log written.
    """
    gen = rng if rng is not None else np.random.default_rng(0)
    video, records = records_for(scene_dir, source, query_index, gen, fn)
    out = log_path(scene_dir, source, query_index)
    write_log(out, video, records)
    return out
