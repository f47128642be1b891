"""The measurement protocol of the real clips: corpora, folds, cached perception, scoring.

An *evaluator*: it is the only code that reads the items' boxes, and only to score an answer
after the perception and the engine have given it. What it provides:

* corpora (:func:`corpora`): the G2TR authors' development split (``../shared/data/g2tr-real``)
  and the clips of other sources whose items are committed here (``experiments/data/``);
* folds (:func:`clip_folds`): 5 folds *by clip* within a corpus (every item of a clip in one
  fold), balanced by item count, deterministic;
* cached perception (:func:`answers`): a clip's ``decode`` + ``evidence`` stages
  (:func:`models.opencv.observe.prepare`) are saved once under ``experiments/runs/cache/``, the
  observation log of one parameter set there too (:func:`perception_log`), and the answers
  under the engine's code hash as well (:func:`engine_key`), so a parameter search costs only
  the ``hands`` + ``objects`` stages and the engine per clip and candidate, and an engine
  change only the engine;
* nuisance copies of a clip (:func:`nuisance_video`): mirrored, brightness +-20%, re-encoded,
  scaled 0.75x, with the items' boxes mapped the same way (:func:`nuisance_box`);
* metrics: :func:`score` (IoU >= 0.7 with the last-frame box, the paper's metric),
  :func:`ece` and :func:`p_bins` (the reliability of ``p``).
"""

from __future__ import annotations

import hashlib
import json
import os
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import cv2
import numpy as np

from experiments.reliability import ece  # noqa: F401  (re-exported: the one ECE)
from g2tr_belief import Belief
from g2tr_belief.geometry import box_iou
from g2tr_belief.observations import ObservationLog
from models.opencv.observe import Prepared, perceive, prepare, to_records
from models.opencv.params import PerceptionParams
from models.opencv.video import Clip, probe_fps, read_video

__all__ = ["Corpus", "corpora", "load_corpus", "clip_folds", "answers", "score", "ece",
           "p_bins", "nuisance_video", "nuisance_box", "NUISANCES", "CACHE", "SHARED_DATA",
           "EXTRA_ITEMS", "IOU_RIGHT", "platt_fit"]

ROOT = Path(__file__).resolve().parents[1]
SHARED_DATA = ROOT.parent / "shared" / "data"
EXTRA_ITEMS = ROOT / "experiments" / "data" / "real_extra_items.json"
CACHE = ROOT / "experiments" / "runs" / "cache"
IOU_RIGHT = 0.7
#: Nuisance transforms of :func:`nuisance_video`.
NUISANCES: tuple[str, ...] = ("mirror", "bright+20", "bright-20", "reencode", "scale0.75")
#: Bumped when the perception's code changes what a cached stage holds (with every parameter
#: added since at its default the perception is what it was at version 2; the keys leave such
#: parameters out, :data:`_LATER`, so change one's default only together with a bump).
CACHE_VERSION = "2"


@dataclass(frozen=True, slots=True)
class Corpus:
    """Items of one source: ``items`` dicts with ``id``, ``video`` (relative to ``video_dir``),
    ``instruction`` and ``box`` (last frame, clip px)."""

    name: str
    video_dir: Path
    items: tuple[dict[str, Any], ...]

    def clips(self) -> list[str]:
        return sorted({it["video"] for it in self.items}, key=_natural)


def _natural(s: str) -> tuple[Any, ...]:
    stem = Path(s).stem
    return (0, int(stem), s) if stem.isdigit() else (1, 0, s)


def load_corpus(name: str, items_path: Path, video_dir: Path) -> Corpus:
    """Read a ``g2tr-real-items/1`` file (:func:`models.recorded.load_items`); every item must
    have a box to be scored (errors name the file and the item)."""
    from models.recorded import load_items

    items = []
    for i, it in enumerate(load_items(items_path)):
        b = it.get("box")
        if b is None or len(b) != 4 or not (b[2] > b[0] and b[3] > b[1]):
            raise ValueError(f"{items_path}: items[{i}].box: no usable box {b!r}")
        items.append(dict(it))
    return Corpus(name=name, video_dir=video_dir, items=tuple(items))


def corpora(shared: Path = SHARED_DATA, extra_items: Path = EXTRA_ITEMS) -> list[Corpus]:
    """The authors' split (``authors``) and, where their videos are present, other sources
    (``edgetam-examples``: the two Apache-2.0 clips of ``../shared/data/real-extra``)."""
    out = [load_corpus("authors", shared / "g2tr-real" / "items.json", shared / "g2tr-real")]
    extra_dir = shared / "real-extra"
    if extra_items.exists() and extra_dir.exists():
        out.append(load_corpus("edgetam-examples", extra_items, extra_dir))
    return out


def clip_folds(corpus: Corpus, k: int = 5) -> list[list[str]]:
    """``k`` folds of the corpus's clips, every item of a clip in one fold, balanced by items:
    clips taken by item count (most first, then by name) each go to the fold with the fewest
    items so far (lowest index on ties)."""
    count: dict[str, int] = {}
    for it in corpus.items:
        count[it["video"]] = count.get(it["video"], 0) + 1
    order = sorted(count, key=lambda v: (-count[v], _natural(v)))
    folds: list[list[str]] = [[] for _ in range(min(k, len(order)))]
    load = [0] * len(folds)
    for v in order:
        j = int(np.argmin(load))
        folds[j].append(v)
        load[j] += count[v]
    return [sorted(f, key=_natural) for f in folds]


# ---------------------------------------------------------------------------------------------
# nuisance copies

def nuisance_video(src: Path, kind: str, out_dir: Path = CACHE / "nuisance") -> Path:
    """A copy of the video ``src`` under the nuisance ``kind`` (one of :data:`NUISANCES`),
    written once (mp4v) and reused.

    Every kind re-encodes (that is all ``reencode`` does); ``mirror`` flips left-right;
    ``bright+20``/``bright-20`` scale every pixel by 1.2 / 0.8 (saturating at 255);
    ``scale0.75`` resizes (area) to 0.75x width and height.
    """
    if kind not in NUISANCES:
        raise ValueError(f"nuisance_video: unknown kind {kind!r}")
    out_dir.mkdir(parents=True, exist_ok=True)
    dst = out_dir / f"{src.parent.name}_{src.stem}_{kind}.mp4"
    if dst.exists() and dst.stat().st_mtime >= src.stat().st_mtime:
        return dst
    fps = probe_fps(src)
    cap = cv2.VideoCapture(str(src))
    tmp = dst.with_suffix(".tmp.mp4")
    writer: cv2.VideoWriter | None = None
    try:
        while True:
            ok, f = cap.read()
            if not ok or f is None:
                break
            if kind == "mirror":
                f = cv2.flip(f, 1)
            elif kind == "bright+20":
                f = cv2.convertScaleAbs(f, alpha=1.2)
            elif kind == "bright-20":
                f = cv2.convertScaleAbs(f, alpha=0.8)
            elif kind == "scale0.75":
                h, w = f.shape[:2]
                f = cv2.resize(f, (round(w * 0.75), round(h * 0.75)), interpolation=cv2.INTER_AREA)
            if writer is None:
                writer = cv2.VideoWriter(str(tmp), cv2.VideoWriter.fourcc(*"mp4v"), fps,
                                         (f.shape[1], f.shape[0]))
            writer.write(f)
    finally:
        cap.release()
        if writer is not None:
            writer.release()
    os.replace(tmp, dst)
    return dst


def nuisance_box(box: Sequence[float], kind: str | None, size: tuple[int, int]) -> list[float]:
    """The ground-truth box ``[x1, y1, x2, y2]`` of a clip of ``size`` (W, H) mapped into its
    nuisance copy (``None``: the clip itself)."""
    x1, y1, x2, y2 = (float(v) for v in box)
    if kind == "mirror":
        return [size[0] - x2, y1, size[0] - x1, y2]
    if kind == "scale0.75":
        sx = round(size[0] * 0.75) / size[0]
        sy = round(size[1] * 0.75) / size[1]
        return [x1 * sx, y1 * sy, x2 * sx, y2 * sy]
    return [x1, y1, x2, y2]


# ---------------------------------------------------------------------------------------------
# cached stages and answers

def _key(*parts: Any) -> str:
    return hashlib.sha1(json.dumps(parts, sort_keys=True, default=str).encode()).hexdigest()[:16]


def _file_id(path: Path) -> list[Any]:
    st = path.stat()
    return [str(path.resolve()), st.st_size, int(st.st_mtime)]


def _upstream(params: PerceptionParams, path: Path | None = None) -> dict[str, float]:
    d = params.as_dict()
    out = {k: d[k] for k in ("max_width", "rate_hz", "wood_chroma_radius", "wood_sigma")}
    if params.l_floor:
        out["l_floor"] = d["l_floor"]
    # upscale changes only clips narrower than max_width: left out of the key for the others
    # (and at its default), so stages cached before it existed stay valid
    if params.upscale and (path is None or _width(path) < params.max_width):
        out["upscale"] = d["upscale"]
    return out


def _width(path: Path) -> int:
    cap = cv2.VideoCapture(str(path))
    try:
        return int(cap.get(cv2.CAP_PROP_FRAME_WIDTH))
    finally:
        cap.release()


#: Parameters added after the answers cache began, left out of its key at their default (so
#: answers cached before they existed, which they do not change at that value, stay valid).
_LATER = ("follow_held", "match_min", "follow_px", "follow_s", "same_app_min", "group_pieces",
          "group_s", "group_gap_px", "extend_off_table", "upscale", "arm_motion_s", "l_floor",
          "appear_touch_s", "backdate")


#: Parameters that change no perception and no engine answer, only how its ``p`` is mapped
#: afterwards (:func:`models.opencv.params.calibrated_p`): never part of a cache key.
_ANSWER_ONLY = ("calib_a", "calib_b")


#: Bumped when the code of the held-object following changes (answers with it on are cached
#: under this version).
FOLLOW_CODE = 3
#: Likewise for the optical-flow following (``follow_flow``).
FLOW_CODE = 2
#: Likewise for the reporting of objects there all along from the first frame (``backdate``).
BACKDATE_CODE = 2


def _params_key(params: PerceptionParams, path: Path | None = None) -> dict[str, float]:
    d = params.as_dict()
    base = PerceptionParams().as_dict()
    if path is not None and d["upscale"] and _width(path) >= params.max_width:
        d["upscale"] = base["upscale"]  # changes nothing on a clip this wide
    key = {k: v for k, v in d.items() if not (k in _LATER and v == base[k])
           and k not in _ANSWER_ONLY}
    if params.follow_held:
        key["follow_code"] = FOLLOW_CODE
    if params.follow_flow:
        key["flow_code"] = FLOW_CODE
    if params.backdate:
        key["backdate_code"] = BACKDATE_CODE
    return key


def _read(path: Path, params: PerceptionParams) -> Clip:
    stride = max(1, round(probe_fps(path) / params.rate_hz))
    return read_video(path, stride=stride, max_width=params.max_width,
                      upscale=bool(params.upscale))


def prepared(path: Path, params: PerceptionParams, cache: Path = CACHE,
             store: bool = True) -> tuple[Prepared, float]:
    """The ``decode`` + ``evidence`` stages of a clip, from the cache when there.

    ``store`` False computes them without writing them (the nuisance copies: each is answered
    with one parameter set, so only its answers are worth keeping).

    Returns the stages and the seconds they took when computed (read from the cache's record
    when loaded). The cached clip's ``frames`` are the gain-normalised frames (only
    :func:`models.opencv.observe.prepare` needs the raw ones).
    """
    d = cache / "prep" / _key(CACHE_VERSION, _file_id(path), _upstream(params, path))
    meta_p = d / "meta.json"
    if meta_p.exists():
        meta = json.loads(meta_p.read_text())
        norm = np.load(d / "norm.npy")
        change = np.load(d / "change.npy")
        evs = np.load(d / "evs.npy")
        labs = [cv2.cvtColor(g, cv2.COLOR_BGR2LAB).astype(np.float32) for g in norm]
        grays = [cv2.GaussianBlur(cv2.cvtColor(g, cv2.COLOR_BGR2GRAY).astype(np.float32),
                                  (5, 5), 0) for g in norm]
        clip = Clip(path=meta["path"], frames=norm, indices=np.array(meta["indices"], np.int64),
                    fps=meta["fps"], size=(meta["size"][0], meta["size"][1]),
                    n_frames=meta["n_frames"], scale=meta["scale"])
        prep = Prepared(clip=clip, norm=norm, labs=labs, change=list(change), evs=list(evs),
                        grays=grays, table=np.load(d / "table.npy"),
                        chroma=np.array(meta["chroma"]), seconds=meta["seconds"])
        return prep, float(meta["seconds"])
    t0 = time.perf_counter()
    clip = _read(path, params)
    prep = prepare(clip, params)
    secs = time.perf_counter() - t0
    if not store:
        return prep, secs
    d.mkdir(parents=True, exist_ok=True)
    np.save(d / "norm.npy", prep.norm)
    np.save(d / "change.npy", np.stack(prep.change))
    np.save(d / "evs.npy", np.stack(prep.evs))
    np.save(d / "table.npy", prep.table)
    meta = {"path": clip.path, "indices": clip.indices.tolist(), "fps": clip.fps,
            "size": list(clip.size), "n_frames": clip.n_frames, "scale": clip.scale,
            "chroma": prep.chroma.tolist(), "seconds": secs}
    (d / "meta.tmp").write_text(json.dumps(meta))
    os.replace(d / "meta.tmp", meta_p)
    return prep, secs


_ENGINE: list[str] = []


def engine_key() -> str:
    """A hash of the engine's code and data (``g2tr_belief/``): answers are cached under it,
    so a change to the engine (landed by others) recomputes them from the cached logs."""
    if not _ENGINE:
        h = hashlib.sha1()
        base = ROOT / "g2tr_belief"
        for f in sorted(base.rglob("*")):
            if f.is_file() and f.suffix in (".py", ".json", ".toml", ".yaml", ".yml", ".csv"):
                h.update(str(f.relative_to(base)).encode())
                h.update(f.read_bytes())
        _ENGINE.append(h.hexdigest()[:16])
    return _ENGINE[0]


def perception_log(path: Path, params: PerceptionParams, cache: Path = CACHE,
                   store_prep: bool = True) -> tuple[ObservationLog, dict[str, Any]]:
    """The perception's observation log of the clip ``path`` under ``params`` (cached by clip
    and parameters: the engine does not enter it) and its ``meta`` (``perceive_s``,
    ``prepare_s``, ``frames``, ``size``)."""
    d = cache / "logs" / _key(CACHE_VERSION, _file_id(path), _params_key(params, path))
    if (d / "meta.json").exists():
        from g2tr_belief.observations import read_log

        return read_log(d / "log.jsonl"), json.loads((d / "meta.json").read_text())
    prep, prep_s = prepared(path, params, cache, store=store_prep)
    t0 = time.perf_counter()
    per = perceive(prep, params)
    perceive_s = time.perf_counter() - t0
    video, recs = to_records(per)
    meta = {"perceive_s": round(perceive_s, 3), "prepare_s": round(prep_s, 3),
            "frames": len(prep.clip.indices), "size": list(prep.clip.size)}
    from g2tr_belief.observations import write_log

    d.mkdir(parents=True, exist_ok=True)
    write_log(d / "log.jsonl", video, recs)
    (d / "meta.tmp").write_text(json.dumps(meta))
    os.replace(d / "meta.tmp", d / "meta.json")
    return ObservationLog(video=video, records=tuple(recs)), meta


def answers(path: Path, instructions: Sequence[str], params: PerceptionParams,
            parse: Callable[[str], Any], parser_name: str,
            cache: Path = CACHE, store_prep: bool = True) -> list[dict[str, Any]]:
    """The engine's answer (``box`` in clip px or None, ``p``) to each instruction on the clip
    ``path`` with the perception under ``params``; cached by clip, parameters, engine code
    (:func:`engine_key`) and parser, the perception's log by clip and parameters
    (:func:`perception_log`).

    Each answer also carries ``perceive_s`` (the clip's ``hands`` + ``objects`` stages, s),
    ``prepare_s`` (its ``decode`` + ``evidence`` stages), ``frames`` (processed frames) and
    ``size`` (W, H).
    """
    key = _key(CACHE_VERSION, _file_id(path), _params_key(params, path), parser_name,
               list(instructions), engine_key())
    f = cache / "answers" / f"{key}.json"
    if f.exists():
        return list(json.loads(f.read_text()))
    log, meta = perception_log(path, params, cache, store_prep)
    belief = Belief.from_log(log)
    out = []
    for ins in instructions:
        post = belief.posterior(parse(ins))
        out.append({"box": None if post.box is None else [round(float(x), 2) for x in post.box],
                    "p": round(float(post.p), 4), **meta})
    f.parent.mkdir(parents=True, exist_ok=True)
    f.with_suffix(".tmp").write_text(json.dumps(out))
    os.replace(f.with_suffix(".tmp"), f)
    return out


def score(answer: dict[str, Any], box: Sequence[float]) -> tuple[float, bool]:
    """IoU of an answer's box with the truth ``box`` and whether it is right (IoU >= 0.7)."""
    v = 0.0 if answer["box"] is None else float(box_iou(answer["box"], box))
    return v, v >= IOU_RIGHT


# ---------------------------------------------------------------------------------------------
# reliability of p

def platt_fit(ps: Sequence[float], right: Sequence[bool]) -> tuple[float, float]:
    """``(a, b)`` of the map ``p -> sigmoid(a * logit(p) + b)`` that maximises the likelihood of
    ``right`` (a grid over a in [0, 2], b in [-3, 3]; ``(1, 0)``, the identity, on ties and for
    fewer than 5 items)."""
    if len(ps) < 5:
        return 1.0, 0.0
    z = np.log(np.clip(ps, 1e-3, 1 - 1e-3)) - np.log1p(-np.clip(ps, 1e-3, 1 - 1e-3))
    y = np.asarray(right, dtype=np.float64)
    best, arg = -np.inf, (1.0, 0.0)
    for a in np.linspace(0.0, 2.0, 41):
        for b in np.linspace(-3.0, 3.0, 61):
            q = np.clip(1.0 / (1.0 + np.exp(-(a * z + b))), 1e-6, 1 - 1e-6)
            ll = float((y * np.log(q) + (1 - y) * np.log1p(-q)).sum())
            if ll > best + 1e-9 or (abs(ll - best) <= 1e-9 and (a, b) == (1.0, 0.0)):
                best, arg = ll, (round(float(a), 4), round(float(b), 4))
    return arg


def p_bins(ps: Sequence[float], right: Sequence[bool],
           edges: Sequence[float] = (0.0, 0.2, 0.4, 0.6, 0.8, 1.0)) -> list[dict[str, Any]]:
    """Per bin of ``p`` (the last bin closed): items, mean p, accuracy."""
    p = np.asarray(ps, dtype=np.float64)
    r = np.asarray(right, dtype=np.float64)
    out = []
    for i, (lo, hi) in enumerate(zip(edges[:-1], edges[1:], strict=True)):
        sel = (p >= lo) & ((p <= hi) if i == len(edges) - 2 else (p < hi))
        if sel.any():
            out.append({"p": f"{lo:.1f}-{hi:.1f}", "n": int(sel.sum()),
                        "mean_p": round(float(p[sel].mean()), 3),
                        "accuracy": round(float(r[sel].mean()), 3)})
    return out
