"""A mask video in: one label image per frame (as SAM-2's video demos write them), as tracker runs.

A label image is ``(H, W)`` integers: 0 is background, ``k > 0`` the pixels of object ``k`` (a
palette PNG as DAVIS and SAM-2 write stores exactly that; a greyscale or 16-bit PNG too). Each
object becomes one ``track`` record (CONTRACT.md §3, "a single-object tracker run (SAM-2)"):
from the first frame its mask appears to the last frame of the video, its box at each frame the
tight box of its mask (:func:`~g2tr_belief.geometry.mask_boxes`), ``null`` where the mask is
empty (the tracker lost it or it is hidden). The object's id is kept in the extra key
``object_id``.

Read with :func:`read_mask_video` (a folder of PNGs, frames named by number or in name order)
or :func:`mask_tracks` (label arrays already in memory, e.g. from ``propagate_in_video``).
"""

from __future__ import annotations

import os
import re
from collections.abc import Iterable, Mapping
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from ..geometry import mask_boxes
from ..observations import Track
from ._common import AdapterError, missing

__all__ = ["mask_tracks", "read_mask_video", "label_image", "write_label_png"]


def label_image(masks: Any, object_ids: Any) -> NDArray[np.uint16]:
    """Per-object masks ``(N, H, W)`` (or ``(N, 1, H, W)``, SAM-2's shape) and their ids ``(N,)``
    as one label image ``(H, W)``; where masks overlap the later object wins."""
    m = np.asarray(masks, dtype=bool)
    if m.ndim == 4 and m.shape[1] == 1:
        m = m[:, 0]
    ids = np.asarray(object_ids, dtype=np.int64).reshape(-1)
    if m.ndim != 3 or len(ids) != len(m):
        raise AdapterError(f"expected masks (N, H, W) and N ids, got {m.shape} and {len(ids)}",
                           where="label_image", field="masks")
    if (ids <= 0).any() or (ids > 65535).any():
        raise AdapterError("object ids must be in 1..65535 (0 is the background)",
                           where="label_image", field="object_ids")
    out = np.zeros(m.shape[1:], dtype=np.uint16)
    for k, mk in zip(ids, m, strict=True):
        out[mk] = k
    return out


def mask_tracks(labels: Iterable[Any], *, source: str = "sam2", start_frame: int = 0,
                n_frames: int | None = None, frames: Iterable[int] | None = None,
                where: str = "<masks>") -> list[Track]:
    """Label images as one ``track`` record per object, sorted by object id.

    Parameters
    ----------
    labels : label images ``(H, W)``, one per frame, in frame order.
    source : the tracker's name (its noise card).
    start_frame : the frame of the first image (when ``frames`` is not given).
    frames : the frame of each image (increasing); frames between them are frames the tracker
        gave nothing for.
    n_frames : the video's length: each run goes to its last frame (default: the last image).
    """
    per_frame: list[tuple[int, NDArray[np.int64], NDArray[np.float64]]] = []
    fr_iter = iter(frames) if frames is not None else None
    prev = -1
    shape: tuple[int, ...] | None = None
    for i, lab in enumerate(labels):
        a = np.asarray(lab)
        if a.ndim != 2 or not (np.issubdtype(a.dtype, np.integer) or a.dtype == bool):
            raise AdapterError(f"expected an (H, W) integer label image, got {a.dtype} "
                               f"{a.shape}", where=where, field=f"frame {i}")
        if shape is not None and a.shape != shape:
            raise AdapterError(f"image {i} is {a.shape}, the first was {shape}", where=where,
                               field=f"frame {i}")
        shape = a.shape
        if fr_iter is not None:
            try:
                f = int(next(fr_iter))
            except StopIteration:
                raise AdapterError("fewer frame numbers than images", where=where,
                                   field="frames") from None
        else:
            f = start_frame + i
        if f <= prev or f < 0:
            raise AdapterError(f"frame {f} after frame {prev}: frames must increase from 0",
                               where=where, field=f"frame {i}")
        prev = f
        a = a.astype(np.int64)
        if (a < 0).any():
            raise AdapterError("negative label", where=where, field=f"frame {i}")
        ids = np.unique(a)
        ids = ids[ids > 0]
        boxes = mask_boxes(a[None] == ids[:, None, None]) if len(ids) else np.zeros((0, 4))
        per_frame.append((f, ids, boxes))
    if not per_frame:
        return []
    last = per_frame[-1][0] if n_frames is None else n_frames - 1
    if last < per_frame[-1][0]:
        raise AdapterError(f"image of frame {per_frame[-1][0]} is past the video ({n_frames} "
                           "frames)", where=where, field="n_frames")
    first: dict[int, int] = {}
    for f, ids, _ in per_frame:
        for k in ids.tolist():
            first.setdefault(int(k), f)
    out = []
    for k in sorted(first):
        f0 = first[k]
        runs = np.full((last - f0 + 1, 4), np.nan)
        for f, ids, boxes in per_frame:
            if f < f0:
                continue
            j = np.searchsorted(ids, k)
            if j < len(ids) and ids[j] == k:
                runs[f - f0] = boxes[j]
        out.append(Track(source=source, start_frame=f0, boxes=runs, extra={"object_id": k}))
    return out


def _read_label_png(p: Path) -> NDArray[np.int64]:
    try:
        from PIL import Image
    except ImportError:
        raise missing("pillow", "video") from None
    try:
        with Image.open(p) as im:
            if im.mode in ("P", "L", "I", "I;16", "I;16B", "I;16L", "1"):
                return np.asarray(im, dtype=np.int64)
            rgb = np.asarray(im.convert("RGB"), dtype=np.int64)
    except OSError as e:
        raise AdapterError(f"cannot read the image: {e}", where=str(p)) from None
    # a colour label image: each colour is one object, numbered by the colour's value
    code = (rgb[..., 0] << 16) | (rgb[..., 1] << 8) | rgb[..., 2]
    return code


_NUMBER = re.compile(r"(\d+)$")


def read_mask_video(folder: str | os.PathLike[str], *, source: str = "sam2",
                    n_frames: int | None = None, pattern: str = "*.png") -> list[Track]:
    """Read a folder of label images (``00000.png``, ``00001.png``, ...) as tracker runs.

    Frames are the numbers ending the file names when every name ends in one (so a missing file
    is a frame the tracker reported nothing for), else the files' order by name. A colour (RGB)
    label image is read with each colour as one object. See :func:`mask_tracks`.
    """
    d = Path(folder)
    if not d.is_dir():
        raise AdapterError("not a folder", where=str(d))
    files = sorted(d.glob(pattern))
    if not files:
        raise AdapterError(f"no {pattern} files", where=str(d))
    nums = [_NUMBER.search(p.stem) for p in files]
    frames: list[int] | None = None
    if all(nums):
        frames = [int(m.group(1)) for m in nums if m is not None]
        order = np.argsort(frames, kind="stable")
        files = [files[i] for i in order]
        frames = [frames[i] for i in order]
        if len(set(frames)) != len(frames):
            raise AdapterError("two files have the same frame number", where=str(d))
    return mask_tracks((_read_label_png(p) for p in files), source=source, n_frames=n_frames,
                       frames=frames, where=str(d))


def write_label_png(path: str | os.PathLike[str], labels: Any,
                    palette: Mapping[int, tuple[int, int, int]] | None = None) -> Path:
    """Write a label image as a palette PNG (ids up to 255), as SAM-2's and DAVIS's tools do."""
    try:
        from PIL import Image
    except ImportError:
        raise missing("pillow", "video") from None
    a = np.asarray(labels)
    if a.ndim != 2 or a.min(initial=0) < 0 or a.max(initial=0) > 255:
        raise AdapterError("expected an (H, W) label image with ids 0..255", where=str(path))
    im = Image.fromarray(a.astype(np.uint8))  # "L"; putpalette makes it "P"
    pal = np.zeros((256, 3), dtype=np.uint8)
    rng = np.random.default_rng(0)  # fixed colours: only for looking at the files
    pal[1:] = rng.integers(40, 256, (255, 3))
    for k, c in (palette or {}).items():
        pal[int(k)] = c
    im.putpalette(pal.reshape(-1).tolist())
    p = Path(path)
    im.save(p)
    return p
