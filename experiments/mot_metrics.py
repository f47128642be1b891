"""Standard multi-object tracking metrics (HOTA, MOTA, IDF1) computed by TrackEval itself.

TrackEval (``trackeval==1.3.0``, the MOTChallenge benchmark's own evaluation code) is installed
``--no-deps`` (its metadata asks for the full ``opencv-python``, which would overwrite the
headless OpenCV; see the Makefile); its metrics need only numpy and scipy. We hand it one
sequence the way its MOTChallenge loader does: per frame the truth ids, the tracker ids and
their IoU matrix (``g2tr_belief.geometry.iou_matrix``), ids renumbered from 0.

``clear_counts`` is our own count of the CLEAR figures (TP, FP, FN, identity switches, MOTA)
by TrackEval's rules; the tests check that it and TrackEval agree, so the bench's numbers are
the benchmark's, and ours only where they cross-check.
"""

from __future__ import annotations

import contextlib
import io
from collections.abc import Sequence
from typing import Any

import numpy as np
from numpy.typing import NDArray
from scipy.optimize import linear_sum_assignment

from g2tr_belief.adapters import MotTable
from g2tr_belief.geometry import iou_matrix

__all__ = ["Frames", "frames_of", "sequence_data", "standard_metrics", "clear_counts",
           "TRACKEVAL_VERSION", "MetricsUnavailable"]

TRACKEVAL_VERSION = "1.3.0"
#: per frame: ``(ids (K,), boxes (K, 4))``
Frames = Sequence[tuple[NDArray[np.int64], NDArray[np.float64]]]


class MetricsUnavailable(ImportError):
    """TrackEval is not installed."""


def frames_of(table: MotTable, n_frames: int) -> list[tuple[NDArray[np.int64], NDArray[np.float64]]]:
    """A MOTChallenge table as per-frame ``(ids, boxes)``, frames ``0 .. n_frames - 1``."""
    return [table.at(f) for f in range(n_frames)]


def _frames(x: Frames | MotTable, n: int | None) -> list[tuple[NDArray[np.int64], NDArray[np.float64]]]:
    if isinstance(x, MotTable):
        if n is None:
            n = int(x.frames.max()) + 1 if len(x) else 0
        return frames_of(x, n)
    return [(np.asarray(i, dtype=np.int64).reshape(-1),
             np.asarray(b, dtype=np.float64).reshape(-1, 4)) for i, b in x]


def sequence_data(gt: Frames | MotTable, pred: Frames | MotTable,
                  n_frames: int | None = None) -> dict[str, Any]:
    """One sequence in the form TrackEval's metrics read (``eval_sequence(data)``).

    Both inputs cover the same frames; ids are renumbered ``0 .. n - 1`` in order of first
    appearance, and ``similarity_scores[t]`` is the IoU of truth boxes (rows) with tracker
    boxes (columns).
    """
    g = _frames(gt, n_frames)
    p = _frames(pred, n_frames if n_frames is not None else len(g))
    if len(g) != len(p):
        raise ValueError(f"sequence_data: truth has {len(g)} frames, the tracker {len(p)}")
    gmap: dict[int, int] = {}
    pmap: dict[int, int] = {}
    gt_ids, tr_ids, sims = [], [], []
    for (gi, gb), (pi, pb) in zip(g, p, strict=True):
        for m, ids in ((gmap, gi), (pmap, pi)):
            if len(set(ids.tolist())) != len(ids):
                raise ValueError("sequence_data: an id appears twice in one frame")
            for i in ids.tolist():
                m.setdefault(int(i), len(m))
        gt_ids.append(np.array([gmap[int(i)] for i in gi], dtype=int))
        tr_ids.append(np.array([pmap[int(i)] for i in pi], dtype=int))
        sims.append(iou_matrix(gb, pb))
    return {"num_timesteps": len(g), "num_gt_ids": len(gmap), "num_tracker_ids": len(pmap),
            "num_gt_dets": int(sum(len(x) for x in gt_ids)),
            "num_tracker_dets": int(sum(len(x) for x in tr_ids)),
            "gt_ids": gt_ids, "tracker_ids": tr_ids, "similarity_scores": sims}


def standard_metrics(gt: Frames | MotTable, pred: Frames | MotTable, *,
                     n_frames: int | None = None, iou_min: float = 0.5) -> dict[str, Any]:
    """HOTA, MOTA, IDF1 and their parts by TrackEval.

    Returns
    -------
    dict
        ``hota``, ``deta``, ``assa`` (means over TrackEval's 19 localisation thresholds
        0.05 .. 0.95), ``mota``, ``motp``, ``idf1``, ``recall``, ``precision`` (CLEAR at IoU
        ``iou_min``), ``id_switches``, ``tp``, ``fp``, ``fn``, ``gt``, ``mt``, ``ml``, ``frag``
        and ``by`` (``"trackeval 1.3.0"``).

    Raises
    ------
    MetricsUnavailable : TrackEval is not installed.
    """
    try:
        # TrackEval's package import prints when an optional dataset loader's dependency is
        # missing; none of that is ours to show
        with contextlib.redirect_stdout(io.StringIO()):
            from trackeval.metrics import CLEAR, HOTA, Identity
    except ImportError as e:
        raise MetricsUnavailable(
            f"HOTA/MOTA/IDF1 need TrackEval: pip install --no-deps trackeval=={TRACKEVAL_VERSION} "
            f"pycocotools tabulate ({e})") from None
    data = sequence_data(gt, pred, n_frames)
    cfg = {"THRESHOLD": iou_min, "PRINT_CONFIG": False}
    with np.errstate(divide="ignore", invalid="ignore"):
        h = HOTA().eval_sequence(data)
        c = CLEAR(cfg).eval_sequence(data)
        i = Identity(cfg).eval_sequence(data)
    tp, fp, fn = int(c["CLR_TP"]), int(c["CLR_FP"]), int(c["CLR_FN"])
    return {"hota": float(np.mean(h["HOTA"])), "deta": float(np.mean(h["DetA"])),
            "assa": float(np.mean(h["AssA"])), "mota": float(c["MOTA"]),
            "motp": float(c["MOTP"]), "idf1": float(i["IDF1"]),
            "recall": float(c["CLR_Re"]), "precision": float(c["CLR_Pr"]),
            "id_switches": int(c["IDSW"]), "tp": tp, "fp": fp, "fn": fn, "gt": tp + fn,
            "mt": int(c["MT"]), "ml": int(c["ML"]), "frag": int(c["Frag"]),
            "by": f"trackeval {TRACKEVAL_VERSION}"}


def clear_counts(gt: Frames | MotTable, pred: Frames | MotTable, *, n_frames: int | None = None,
                 iou_min: float = 0.5) -> dict[str, float]:
    """Our own CLEAR-MOT count, by TrackEval's rules, to cross-check it.

    Per frame a truth object keeps the track it was matched to in the previous frame while their
    IoU is at least ``iou_min``; the others are matched by maximum total IoU among pairs of IoU at
    least ``iou_min``. An identity switch is a truth object matched to a different track than the
    last time it was matched (however long ago). ``mota = 1 - (fn + fp + idsw) / gt``.

    Returns
    -------
    dict
        ``recall``, ``precision``, ``id_switches``, ``mota``, ``gt``, ``tp``, ``fp``, ``fn``.
    """
    g = _frames(gt, n_frames)
    p = _frames(pred, n_frames if n_frames is not None else len(g))
    last: dict[int, int] = {}  # truth id -> track id it was last matched to
    prev: dict[int, int] = {}  # truth id -> track id it was matched to in the previous frame
    tp = fp = idsw = n_gt = 0
    for (gi, gb), (pi, pb) in zip(g, p, strict=True):
        iou = iou_matrix(gb, pb)
        n_gt += len(gi)
        col = {int(t): c for c, t in enumerate(pi.tolist())}
        pairs: dict[int, int] = {}
        used = np.zeros(len(pi), dtype=bool)
        for r, gid in enumerate(gi.tolist()):
            c = col.get(prev.get(int(gid), -(2**62)))
            if c is not None and iou[r, c] >= iou_min:
                pairs[r] = c
                used[c] = True
        free_r = [r for r in range(len(gi)) if r not in pairs]
        free_c = np.flatnonzero(~used)
        if free_r and free_c.size:
            sub = iou[np.ix_(np.asarray(free_r), free_c)]
            sub = np.where(sub >= iou_min, sub, 0.0)
            rr, cc = linear_sum_assignment(-sub)
            for a, b in zip(rr.tolist(), cc.tolist(), strict=True):
                if sub[a, b] > 0:
                    pairs[free_r[a]] = int(free_c[b])
        prev = {}
        for r, c in pairs.items():
            gid, tid = int(gi[r]), int(pi[c])
            if gid in last and last[gid] != tid:
                idsw += 1
            last[gid] = tid
            prev[gid] = tid
        tp += len(pairs)
        fp += len(pi) - len(pairs)
    fn = n_gt - tp
    return {"recall": tp / n_gt if n_gt else 1.0,
            "precision": tp / (tp + fp) if tp + fp else 1.0, "id_switches": int(idsw),
            "mota": 1.0 - (fn + fp + idsw) / n_gt if n_gt else 1.0, "gt": int(n_gt),
            "tp": int(tp), "fp": int(fp), "fn": int(fn)}
