"""Logs written by real models elsewhere, and the G2TR authors' dataset format.

:func:`load_recorded` reads an observation log that a user produced by calling real models (one
record per model call, the contract's kinds), validating it with
``g2tr_belief.observations.read_log`` and checking what a method needs from it.

:func:`convert_g2tr_dataset` turns the authors' released dataset layout
(Project-LPEA/embodied_temporal_reasoning: ``info.json`` keyed by item number with
``video_path`` and ``instruction``; ``ground_truth.json`` keyed the same with the last frame's
box; ``ground_truth/validator.json`` with each item's ``"Expected time instant"``) into our
items file (the ``g2tr-real-items/1`` format of ``/work/shared/data/g2tr-real/items.json``).
"""

from __future__ import annotations

import json
import math
from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from g2tr_belief.observations import ObservationLog, read_log
from g2tr_belief.versioned import load_versioned, read_json

__all__ = ["RecordedError", "load_recorded", "convert_g2tr_dataset", "load_items",
           "ITEMS_FORMAT", "LogSummary", "summarize"]

ITEMS_FAMILY, ITEMS_VERSION = "g2tr-real-items", 1
ITEMS_FORMAT = f"{ITEMS_FAMILY}/{ITEMS_VERSION}"


class RecordedError(ValueError):
    """A recorded log or dataset file we cannot use: ``FILE: JSON_PATH: reason``."""

    def __init__(self, reason: str, *, file: str | None = None, path: str | None = None) -> None:
        self.reason, self.file, self.path = reason, file, path
        super().__init__(f"{file or '<input>'}: {path + ': ' if path else ''}{reason}")


@dataclass(frozen=True, slots=True)
class LogSummary:
    """What a log holds: records per kind and per source, and total model time, s."""

    kinds: Mapping[str, int]
    sources: Mapping[str, int]
    model_time_s: float


def summarize(log: ObservationLog) -> LogSummary:
    kinds: dict[str, int] = {}
    sources: dict[str, int] = {}
    t = 0.0
    for r in log.records:
        kinds[r.kind] = kinds.get(r.kind, 0) + 1
        sources[r.source] = sources.get(r.source, 0) + 1
        t += r.latency_s or 0.0
    return LogSummary(kinds, sources, t)


def load_recorded(path: str | Path, *, require: tuple[str, ...] = (),
                  lenient: bool = False) -> ObservationLog:
    """Read and validate a log written by real models.

    Parameters
    ----------
    path : the ``.jsonl`` log.
    require : kinds the caller needs (e.g. ``("event_time", "track")`` for G2TR); a missing one
        is a :class:`RecordedError` naming it.
    lenient : skip bad lines (kept in ``ObservationLog.dropped``) instead of failing.

    Raises
    ------
    g2tr_belief.observations.LogError
        a bad line (file, line, field, reason).
    RecordedError
        a required kind is missing.
    """
    log = read_log(path, lenient=lenient)
    have = {r.kind for r in log.records}
    missing = [k for k in require if k not in have]
    if missing:
        raise RecordedError(f"no {', '.join(repr(k) for k in missing)} record (the log has: "
                            f"{', '.join(sorted(have)) or 'nothing'})", file=str(path))
    return log


def _recorded_error(reason: str, file: str | None, path: str | None) -> RecordedError:
    return RecordedError(reason, file=file, path=path)


def _read_json(p: Path) -> Any:
    return read_json(p, error=_recorded_error)


def load_items(path: str | Path) -> list[dict[str, Any]]:
    """The items of a ``g2tr-real-items/1`` file (what :func:`convert_g2tr_dataset` writes).

    Each item has a non-empty string ``id``, ``video`` and ``instruction`` and a ``box``
    ``[x1, y1, x2, y2]`` or ``null``; a bad one is a :class:`RecordedError` naming the file and
    the JSON path.
    """
    v = load_versioned(path, ITEMS_FAMILY, ITEMS_VERSION, path="$.format",
                       error=_recorded_error, root="$")
    f = str(path)
    items = v.data.get("items")
    if not isinstance(items, list):
        raise RecordedError("expected a list of items", file=f, path="$.items")
    for i, it in enumerate(items):
        p = f"$.items[{i}]"
        if not isinstance(it, dict):
            raise RecordedError("expected an object", file=f, path=p)
        for key in ("id", "video", "instruction"):
            if not isinstance(it.get(key), str) or not it[key].strip():
                raise RecordedError("expected a non-empty string", file=f, path=f"{p}.{key}")
        if it.get("box") is not None:
            _box(it["box"], f, f"{p}.box")
    return items


def _box(v: Any, file: str, path: str) -> list[float]:
    if not isinstance(v, list) or len(v) != 4 or not all(
            isinstance(c, (int, float)) and not isinstance(c, bool) and math.isfinite(c)
            for c in v):
        raise RecordedError("expected a box [x1, y1, x2, y2]", file=file, path=path)
    if not (v[0] < v[2] and v[1] < v[3]):
        raise RecordedError(f"inverted or empty box {v!r}", file=file, path=path)
    return [float(c) for c in v]


def convert_g2tr_dataset(dataset_dir: str | Path, out: str | Path | None = None, *,
                         video_dir: str = "videos", skip_empty: bool = True) -> dict[str, Any]:
    """Convert the authors' dataset folder into a ``g2tr-real-items/1`` object.

    Parameters
    ----------
    dataset_dir : the folder with ``info.json`` (and optionally ``ground_truth.json`` and
        ``ground_truth/validator.json``).
    out : write the result there as JSON when given.
    video_dir : the videos' folder, relative to ``dataset_dir`` (the authors' ``videos/``).
    skip_empty : leave out items whose ground-truth box is empty or missing (as the shared
        real-clip split does); otherwise keep them with ``"box": null``.

    Returns
    -------
    ``{"format": "g2tr-real-items/1", "box_frame": "last", "items": [{"id", "video",
    "instruction", "box", optional "event_seconds"}, ...]}`` sorted by item number.
    """
    d = Path(dataset_dir)
    info_p = d / "info.json"
    info = _read_json(info_p)
    if not isinstance(info, dict):
        raise RecordedError("expected an object keyed by item number", file=str(info_p), path="$")
    gt_p = d / "ground_truth.json"
    gt = _read_json(gt_p) if gt_p.exists() else {}
    val_p = d / "ground_truth" / "validator.json"
    val = _read_json(val_p) if val_p.exists() else {}

    def order(k: str) -> tuple[int, str]:
        return (int(k), k) if k.isdigit() else (1 << 30, k)

    items = []
    for key in sorted(info, key=order):
        rec = info[key]
        p = f"$.{key}"
        if not isinstance(rec, dict):
            raise RecordedError("expected an object", file=str(info_p), path=p)
        for field in ("video_path", "instruction"):
            if not isinstance(rec.get(field), str) or not rec[field].strip():
                raise RecordedError("expected a non-empty string", file=str(info_p),
                                    path=f"{p}.{field}")
        box = None
        raw = gt.get(key) if isinstance(gt, dict) else None
        if raw not in (None, [], [0, 0, 0, 0]):
            box = _box(raw, str(gt_p), p)
        if box is None and skip_empty and gt:
            continue
        item: dict[str, Any] = {"id": key, "video": f"{video_dir}/{rec['video_path']}",
                                "instruction": " ".join(rec["instruction"].split()), "box": box}
        v = val.get(key) if isinstance(val, dict) else None
        if isinstance(v, dict) and "Expected time instant" in v:
            t = v["Expected time instant"]
            if isinstance(t, (int, float)) and not isinstance(t, bool):
                item["event_seconds"] = float(t)
            elif isinstance(t, str) and t.strip().replace(".", "", 1).isdigit():
                item["event_seconds"] = float(t)
        items.append(item)
    result = {"format": ITEMS_FORMAT, "box_frame": "last", "items": items}
    if out is not None:
        Path(out).write_text(json.dumps(result, indent=1) + "\n", encoding="utf-8")
    return result

