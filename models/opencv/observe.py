"""``observe_video``: the OpenCV perception of a video file as observation records.

Steps, all on frames downscaled to at most 640 px wide:

1. the long-term reference (per-pixel median) of the clip, the wood model and table region on it;
2. per frame: gain normalisation to the reference, change against it, motion against the previous
   processed frame, the arm mask and hand boxes (:mod:`.hands`);
3. interactions = runs of frames with a hand over the table; a snapshot of the scene before and
   after each, and their difference (the change blob of that interaction);
4. stable objects (:mod:`.stable`): each frame's segmentation against its wood only proposes
   objects; an object confirmed in two processed frames with no arm near keeps one box and one
   identity while its pixels look as they did, carried (``occluded``) under a hand, gone when
   they change. (``stable=False``: the earlier per-frame segmentation, split by the change blobs
   of the interactions already over, with boxes kept through hand occlusion.)
"""

from __future__ import annotations

import os
import time
from collections.abc import Sequence
from dataclasses import dataclass, replace
from typing import cast

import cv2
import numpy as np
from numpy.typing import NDArray

from g2tr_belief.geometry import box_iou
from g2tr_belief.observations import Detections, VideoInfo

from .background import gain_normalise, median_background, snapshot
from .extent import extend_past_surface
from .grouping import group_pieces
from .hands import HandFrame, detect_hands
from .objects import ObjectBlob, describe, object_mask, split_regions
from .params import PerceptionParams, load_params
from .stable import stable_objects
from .table import fit_wood, object_evidence, table_region, to_lab
from .video import Clip, probe_fps, read_video

__all__ = ["observe_video", "observe_clip", "prepare", "perceive", "perceive_hands", "Prepared",
           "Perception", "Interaction", "OBJECT_SOURCE", "HAND_SOURCE", "DEFAULT_PARAMS"]

OBJECT_SOURCE = "opencv-objects"
HAND_SOURCE = "opencv-hands"
#: The committed parameter set (``params.json``).
DEFAULT_PARAMS = load_params()


@dataclass(frozen=True, slots=True)
class Interaction:
    """A run of processed frames with a hand over the table.

    ``start``/``end`` are clip frame indices (inclusive); ``change`` (h, w) bool is where the scene
    after differs from the scene before (None when no quiet frame precedes or follows it).
    """

    start: int
    end: int
    change: NDArray[np.bool_] | None


@dataclass(frozen=True, slots=True)
class Perception:
    """Everything :func:`observe_clip` computed, in processed px (see ``clip.scale``)."""

    clip: Clip
    table: NDArray[np.bool_]
    hands: tuple[HandFrame, ...]
    objects: tuple[tuple[ObjectBlob, ...], ...]
    interactions: tuple[Interaction, ...]
    seconds: float


def _segments(flags: NDArray[np.bool_], max_gap: int) -> list[tuple[int, int]]:
    """Runs (i0, i1) inclusive of True in ``flags`` (T,), joining gaps of <= max_gap."""
    runs: list[list[int]] = []
    for i in np.flatnonzero(flags):
        if runs and i - runs[-1][1] <= max_gap + 1:
            runs[-1][1] = int(i)
        else:
            runs.append([int(i), int(i)])
    return [(a, b) for a, b in runs]


def _carry_occluded(prev: Sequence[ObjectBlob], cur: list[ObjectBlob],
                    arm: NDArray[np.bool_]) -> list[ObjectBlob]:
    """Keep the last unoccluded box of objects a hand now covers (amodal-ish boxes)."""
    if not prev:
        return cur
    arm_d = cv2.dilate(arm.astype(np.uint8), np.ones((9, 9), np.uint8)).astype(bool)
    integ = cv2.integral(arm_d.astype(np.uint8))

    def arm_share(b: Sequence[float]) -> float:
        x1, y1, x2, y2 = (int(round(v)) for v in b)
        s = integ[y2, x2] - integ[y1, x2] - integ[y2, x1] + integ[y1, x1]
        return float(s) / max(1, (x2 - x1) * (y2 - y1))

    out = list(cur)
    for p in prev:
        share = arm_share(p.box)
        best = max((box_iou(p.box, c.box) for c in out), default=0.0)
        if share >= 0.10 and best < 0.3:
            # Only when the hand covers much of it; an uncovered miss means it is gone.
            if share >= 0.25:
                out.append(replace(p, occluded=True, score=p.score * 0.9))
    return out


@dataclass(frozen=True, slots=True)
class Prepared:
    """The stages of :func:`observe_clip` that the hand and object parameters do not change
    (``decode`` and ``evidence`` of :mod:`.params`): what a parameter search caches per clip.

    Attributes
    ----------
    clip : Clip
    norm : ndarray, shape (T, h, w, 3), uint8
        Gain-normalised processed frames (BGR).
    labs : list of ndarray, shape (h, w, 3), float32
        The same in Lab.
    change : list of ndarray, shape (h, w), float32
        Change evidence of each frame against the clip's reference.
    evs : list of ndarray, shape (h, w), float32
        Object evidence of each frame against its own surface model.
    grays : list of ndarray, shape (h, w), float32
        Blurred grey frames (for motion).
    table : ndarray, shape (h, w), bool
    chroma : ndarray, shape (2,)
        The surface's (a, b) chroma.
    seconds : float
        Wall time of these stages.
    """

    clip: Clip
    norm: NDArray[np.uint8]
    labs: list[NDArray[np.float32]]
    change: list[NDArray[np.float32]]
    evs: list[NDArray[np.float32]]
    grays: list[NDArray[np.float32]]
    table: NDArray[np.bool_]
    chroma: NDArray[np.float64]
    seconds: float


def prepare(clip: Clip, params: PerceptionParams = DEFAULT_PARAMS) -> Prepared:
    """Reference, surface model, table, gain normalisation and per-frame evidence of a clip."""
    t0 = time.perf_counter()
    frames = clip.frames
    ref = median_background(frames)
    ref_lab = to_lab(ref)
    wood = fit_wood(ref_lab, chroma_radius=params.wood_chroma_radius, sigma=params.wood_sigma)
    table = table_region(wood.mask)
    norm = np.empty_like(frames)
    labs: list[NDArray[np.float32]] = []
    change: list[NDArray[np.float32]] = []
    evs: list[NDArray[np.float32]] = []
    grays: list[NDArray[np.float32]] = []
    for i, f in enumerate(frames):
        g, _ = gain_normalise(f, ref, wood.mask)
        norm[i] = g
        lab = to_lab(g)
        labs.append(lab)
        change.append(object_evidence(lab, ref_lab, params.l_floor))
        evs.append(object_evidence(lab, fit_wood(lab, chroma=wood.chroma,
                                                 chroma_radius=params.wood_chroma_radius,
                                                 sigma=params.wood_sigma), params.l_floor))
        grays.append(cast("NDArray[np.float32]",
                          cv2.GaussianBlur(cv2.cvtColor(g, cv2.COLOR_BGR2GRAY).astype(np.float32),
                                           (5, 5), 0)))
    return Prepared(clip=clip, norm=norm, labs=labs, change=change, evs=evs, grays=grays,
                    table=table, chroma=wood.chroma, seconds=time.perf_counter() - t0)


def perceive_hands(prep: Prepared, params: PerceptionParams = DEFAULT_PARAMS
                   ) -> list[HandFrame]:
    """The ``hands`` stage: arm mask and hand boxes of every processed frame."""
    hands: list[HandFrame] = []
    t = len(prep.norm)
    motions = [None] + [np.abs(prep.grays[i] - prep.grays[i - 1]) > params.motion_threshold
                        for i in range(1, t)]
    links = _motion_links(motions, prep.table, _frames_of(params.arm_motion_s, prep.clip))
    for i in range(t):
        hands.append(detect_hands(prep.change[i], prep.norm[i], prep.table, motions[i],
                                  threshold=params.hand_threshold,
                                  min_area=params.hand_min_area,
                                  min_table_area=params.hand_min_table_area,
                                  neck_px=params.hand_neck_px, link=links[i]))
    return hands


def _frames_of(seconds: float, clip: Clip) -> int:
    """Processed frames in ``seconds`` of ``clip`` (0 for 0 s, else at least 1)."""
    if seconds <= 0:
        return 0
    step = max(1, int(np.median(np.diff(clip.indices)))) if len(clip.indices) > 1 else 1
    return max(1, int(round(seconds * clip.fps / step)))


def _motion_links(motions: Sequence[NDArray[np.bool_] | None], table: NDArray[np.bool_],
                  k: int) -> list[NDArray[np.bool_] | None]:
    """Per processed frame, the pixels off the table that moved in any processed frame within
    ``k`` of it (None for all frames when ``k`` is 0): the body behind the table, which a
    reference that holds the person does not show as changed (:func:`detect_hands`' ``link``)."""
    t = len(motions)
    if k <= 0 or t == 0:
        return [None] * t
    off = ~table
    m = np.stack([np.zeros(table.shape, bool) if x is None else x & off for x in motions])
    # the OR over a sliding window of 2k+1 frames, by prefix counts
    c = np.concatenate([np.zeros((1, *table.shape), np.int32),
                        np.cumsum(m, axis=0, dtype=np.int32)])
    lo = np.clip(np.arange(t) - k, 0, t)
    hi = np.clip(np.arange(t) + k + 1, 0, t)
    return [(c[hi[i]] - c[lo[i]]) > 0 for i in range(t)]


def perceive(prep: Prepared, params: PerceptionParams = DEFAULT_PARAMS, *,
             hand_gap_s: float = 0.3, min_hand_px: int = 80, split_by_change: bool = True,
             carry: bool = True, stable: bool = True) -> Perception:
    """The ``hands`` and ``objects`` stages on a :class:`Prepared` clip; see the module
    docstring and :func:`observe_clip`."""
    t0 = time.perf_counter()
    clip, norm, table = prep.clip, prep.norm, prep.table
    hands = perceive_hands(prep, params)
    on_table = np.array([(h.arm & table).sum() >= min_hand_px for h in hands])
    step = max(1, int(np.median(np.diff(clip.indices)))) if len(clip.indices) > 1 else 1
    gap = max(1, int(round(hand_gap_s * clip.fps / step)))
    min_len = max(1, int(round(0.2 * clip.fps / step)))
    segs = [sg for sg in _segments(on_table, gap) if sg[1] - sg[0] + 1 >= min_len]
    quiet = ~on_table
    win = max(2, int(round(1.0 * clip.fps / step)))
    inter: list[Interaction] = []
    t = len(norm)
    for k, (a, b) in enumerate(segs):
        lo = segs[k - 1][1] + 1 if k > 0 else 0
        hi = segs[k + 1][0] - 1 if k + 1 < len(segs) else t - 1
        sel_b = np.zeros(t, bool)
        sel_b[max(lo, a - win):a] = True
        sel_a = np.zeros(t, bool)
        sel_a[b + 1:min(hi, b + win) + 1] = True
        before = snapshot(norm, sel_b & quiet)
        after = snapshot(norm, sel_a & quiet)
        change_mask: NDArray[np.bool_] | None = None
        if before is not None and after is not None:
            ev = cv2.medianBlur(object_evidence(to_lab(after), to_lab(before), params.l_floor), 5)
            m = ((ev >= 1.0) & table).astype(np.uint8)
            m = cast("NDArray[np.uint8]",
                     cv2.morphologyEx(m, cv2.MORPH_OPEN, np.ones((5, 5), np.uint8)))
            m = cast("NDArray[np.uint8]", cv2.morphologyEx(m, cv2.MORPH_CLOSE,
                                          cv2.getStructuringElement(cv2.MORPH_ELLIPSE, (7, 7))))
            change_mask = m.astype(bool)
        inter.append(Interaction(start=int(clip.indices[a]), end=int(clip.indices[b]),
                                 change=change_mask))
    seg = {"low": params.obj_low, "high": params.obj_high, "arm_margin": params.obj_arm_margin_px}
    if stable:
        objects = stable_objects(norm, prep.labs, [h.arm for h in hands], table, prep.chroma,
                                 fps=clip.fps, step=step, min_area=params.min_area,
                                 cover_px=params.cover_px, clear_px=params.clear_px,
                                 inner_max=params.inner_max, changed_max=params.changed_max,
                                 covered_min=params.covered_min, return_s=params.return_s,
                                 end_iou=params.end_iou, wood_low=params.wood_low,
                                 wood_share=params.wood_share, promote_iou=params.promote_iou,
                                 moved_max=params.moved_max, seg=seg, evs=prep.evs,
                                 follow_held=bool(params.follow_held or params.follow_flow),
                                 match_min=params.match_min, follow_px=params.follow_px,
                                 follow_s=params.follow_s, same_app_min=params.same_app_min,
                                 follow_flow=bool(params.follow_flow),
                                 flow_min=params.flow_min,
                                 changes=_change_masks(inter, clip.indices)
                                 if params.change_split else (), l_floor=params.l_floor,
                                 touch_s=params.appear_touch_s,
                                 backdate=bool(params.backdate))
        if params.group_pieces:
            window = int(round(params.group_s * clip.fps / step))
            objects = group_pieces(objects, window, params.group_gap_px)
        if params.extend_off_table:
            objects = extend_past_surface(objects, prep.change, [h.arm for h in hands], table,
                                          threshold=params.hand_threshold)
    else:
        objects = _per_frame_objects(norm, prep.labs, hands, table, prep.chroma, inter,
                                     clip.indices, split_by_change, carry)
    return Perception(clip=clip, table=table, hands=tuple(hands), objects=tuple(objects),
                      interactions=tuple(inter),
                      seconds=prep.seconds + time.perf_counter() - t0)


def _change_masks(inter: Sequence[Interaction], indices: NDArray[np.int64]
                  ) -> list[tuple[int, NDArray[np.bool_]]]:
    """(processed frame index an interaction ended at, its change mask) of the interactions
    whose before and after scenes were both seen."""
    return [(int(np.searchsorted(indices, it.end)), it.change) for it in inter
            if it.change is not None and it.change.any()]


def observe_clip(clip: Clip, *, params: PerceptionParams | None = None,
                 hand_gap_s: float = 0.3, min_hand_px: int = 80,
                 split_by_change: bool = True, carry: bool = True,
                 stable: bool = True) -> Perception:
    """Run the perception over a decoded clip; see the module docstring.

    ``params`` (default: the committed ``params.json``) holds every tunable number.
    ``stable`` False switches from stable objects (:mod:`.stable`) to an independent
    segmentation of every frame (the earlier method; ``split_by_change`` and ``carry`` switch
    off its change-blob splitting and occlusion carry-over, for ablations).
    """
    p = DEFAULT_PARAMS if params is None else params
    return perceive(prepare(clip, p), p, hand_gap_s=hand_gap_s, min_hand_px=min_hand_px,
                    split_by_change=split_by_change, carry=carry, stable=stable)


def _per_frame_objects(norm: NDArray[np.uint8], labs: Sequence[NDArray[np.float32]],
                       hands: Sequence[HandFrame], table: NDArray[np.bool_],
                       chroma: NDArray[np.float64], inter: Sequence[Interaction],
                       indices: NDArray[np.int64], split_by_change: bool,
                       carry: bool) -> list[tuple[ObjectBlob, ...]]:
    """Per-frame segmentation against each frame's own wood, each frame on its own."""
    table_area = float(table.sum())
    objects: list[tuple[ObjectBlob, ...]] = []
    prev: list[ObjectBlob] = []
    for i, g in enumerate(norm):
        lab = labs[i]
        # The wood of this very frame (its chroma from the reference): a fit on the reference
        # would mix in wherever things moved during the clip.
        ev = object_evidence(lab, fit_wood(lab, chroma=chroma))
        labels = object_mask(ev, table, hands[i].arm)
        done = [it.change for it in reversed(inter)
                if split_by_change and it.change is not None and it.end < indices[i]]
        labels = split_regions(labels, done)
        cur = describe(labels, ev, g, table_area)
        if carry:
            cur = _carry_occluded(prev, cur, hands[i].arm)
        objects.append(tuple(cur))
        prev = cur
    return objects


#: Processed frames per second when ``observe_video`` picks the stride itself.
AUTO_RATE_HZ = 7.5


def observe_video(path: str | os.PathLike[str], rng: np.random.Generator | None = None,
                  stride: int | None = None, params: PerceptionParams | None = None
                  ) -> tuple[VideoInfo, list[Detections]]:
    """Observe a video file with the OpenCV models.

    Parameters
    ----------
    path : path-like
        The video (``.mp4``/``.avi``).
    rng : numpy.random.Generator, optional
        Unused: the perception is deterministic; accepted for the models' common signature.
    stride : int, optional
        Process every ``stride``-th frame (plus the last one). Default: about ``rate_hz`` of
        ``params`` processed frames per second, ``max(1, round(fps / 7.5))`` (4 at 30 fps).
    params : PerceptionParams, optional
        Every tunable number (default: the committed ``params.json``).

    Returns
    -------
    video : VideoInfo
        fps, the clip's own size and frame count, and the path.
    records : list of Detections
        Per processed frame, in frame order: one ``source="opencv-objects"`` record (labels =
        class guesses; extra keys ``colors`` (list of lists of str), ``appearance`` (list of
        51-float lists), ``occluded`` (list of bool), ``ids`` (list of int: the perception's
        identity of a stable object, the same in every frame it is reported in, -1 for an object
        seen in motion), ``held`` (list of bool: the box is where a held object was followed
        to), ``exist_p`` (list of float: the probability that the box is an object, the same as
        ``scores``), ``box_sd`` (list of 4-float lists: the standard deviation of each box edge,
        clip px; wider for faint edges, followed and carried boxes)) then one
        ``source="opencv-hands"`` record
        (label "hand"). Boxes are in the clip's own px; ``latency_s`` is the perception's wall time
        per processed frame.

    Raises
    ------
    VideoReadError
        When the file cannot be read (missing, not a video, truncated).
    """
    del rng
    p = DEFAULT_PARAMS if params is None else params
    if stride is None:
        stride = max(1, round(probe_fps(path) / p.rate_hz))
    clip = read_video(path, stride=stride, max_width=p.max_width, upscale=bool(p.upscale))
    per = observe_clip(clip, params=p)
    return to_records(per)


def to_records(per: Perception) -> tuple[VideoInfo, list[Detections]]:
    """Convert a :class:`Perception` to a :class:`VideoInfo` and Detections records."""
    clip = per.clip
    info = VideoInfo(source="video", fps=clip.fps, size=clip.size, n_frames=clip.n_frames,
                     path=clip.path)
    lat = per.seconds / max(1, len(clip.indices))
    recs: list[Detections] = []
    for i, fi in enumerate(clip.indices):
        objs = per.objects[i]
        boxes = clip.to_clip_px(np.array([o.box for o in objs], dtype=np.float64).reshape(-1, 4))
        ok = (boxes[:, 2] > boxes[:, 0]) & (boxes[:, 3] > boxes[:, 1])
        objs = tuple(o for o, k in zip(objs, ok, strict=True) if k)
        recs.append(Detections(
            source=OBJECT_SOURCE, frame=int(fi), boxes=boxes[ok],
            scores=np.array([o.score for o in objs]), labels=tuple(o.label for o in objs),
            latency_s=lat,
            extra={"colors": [list(o.colors) for o in objs],
                   "appearance": [[round(float(v), 4) for v in o.appearance] for o in objs],
                   "occluded": [bool(o.occluded) for o in objs],
                   "ids": [int(o.ident) for o in objs],
                   "held": [bool(o.held) for o in objs],
                   "exist_p": [round(float(o.score), 4) for o in objs],
                   "box_sd": [[round(float(v) / clip.scale, 2) for v in o.box_sd]
                              for o in objs]}))
        h = per.hands[i]
        hb = clip.to_clip_px(h.boxes)
        okh = (hb[:, 2] > hb[:, 0]) & (hb[:, 3] > hb[:, 1])
        recs.append(Detections(source=HAND_SOURCE, frame=int(fi), boxes=hb[okh],
                               scores=h.scores[okh], labels=("hand",) * int(okh.sum()),
                               latency_s=lat))
    return info, recs
