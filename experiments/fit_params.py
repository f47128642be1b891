"""Fit the OpenCV perception's parameters on training clips only, one fit per training set.

Training sets: for each of the 5 folds by clip of the authors' split (:func:`clip_folds`), the
other four folds (``authors-fold0`` .. ``authors-fold4``: fitted without the fold's clips, then
scored on them by ``python -m experiments.real_clips``); all of the authors' clips
(``authors-all``: the parameters applied to the other sources, the leave-one-source-out figure);
and, the other way round, all clips of each other source (``edgetam-examples-all``).

The search is coordinate descent from the committed values (``models/opencv/params.json``): for
each parameter with a ``search`` list, in the file's order, every listed value is tried with the
others held at the current point, and the value with the best training objective is kept (ties
keep the current value); ``--sweeps`` passes over the list. The objective is the number of
training items right (IoU >= 0.7), ties broken by the log score of ``p`` (``log p`` for a right
answer, ``log(1 - p)`` for a wrong one, clipped at 1e-3) at weight 1e-3. Answers come from the
cache of :func:`experiments.clip_protocol.answers`: each (clip, parameter set) is run once, the
``decode`` and ``evidence`` stages once per clip.

After the search, the ``answer`` stage (``calib_a``, ``calib_b``: a Platt map of the engine's
``p``, :func:`models.opencv.params.calibrated_p`) is fitted on the same training items as the
fitted parameters answer them (:func:`fit_calibration`); it changes no box, so not the
objective.

Writes ``models/opencv/fitted/<training set>.json`` (parameter files, with a note naming the
training clips) and ``experiments/results/param_search.csv`` (every evaluation).

``--calibrate`` keeps every fitted set's parameters (``models/opencv/fitted/<set>.json``) and
refits only its answer stage on its own training clips as those parameters now answer them
(:func:`fit_calibration`): after a perception change that adds no searched value, the maps
follow the perception's new ``p`` without a new search.

``--ship`` instead fits only the answer stage of the committed set (``models/opencv/params.json``,
what ``g2tr run CLIP.mp4`` perceives with) on all of the authors' clips as that set's perception
answers them, and writes its ``calib_a`` / ``calib_b`` there (:func:`ship_calibration`): the
map a user's answers are reported through. It is in-sample on the authors' clips (the protocol's
figures use the per-fold maps, never this one).

``python -m experiments.fit_params [--sweeps 1] [--sets authors-fold0,...] [--calibrate] [--ship]``
"""

from __future__ import annotations

import argparse
import csv
import math
import sys
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import cv2

from experiments.clip_protocol import Corpus, answers, clip_folds, corpora, platt_fit, score
from models.opencv.params import (
    PARAMS_FILE,
    PerceptionParams,
    load_params,
    param_specs,
    save_params,
)

FITTED = Path(__file__).resolve().parents[1] / "models" / "opencv" / "fitted"
RESULTS = Path(__file__).resolve().parent / "results"

__all__ = ["training_sets", "objective", "coordinate_descent", "fit_calibration",
           "ship_calibration", "recalibrate", "main"]


def _parse() -> Any:
    from g2tr_belief.query import parse_instruction

    return parse_instruction


def training_sets(cs: Sequence[Corpus]) -> dict[str, list[tuple[Corpus, str]]]:
    """Name -> the (corpus, clip) pairs it trains on."""
    out: dict[str, list[tuple[Corpus, str]]] = {}
    for c in cs:
        if c.name == "authors":
            folds = clip_folds(c)
            for k in range(len(folds)):
                out[f"authors-fold{k}"] = [(c, v) for j, f in enumerate(folds) if j != k
                                           for v in f]
        out[f"{c.name}-all"] = [(c, v) for v in c.clips()]
    return out


def clip_rows(c: Corpus, video: str, params: PerceptionParams) -> list[dict[str, Any]]:
    """The scored answers of one clip's items under ``params``."""
    its = [it for it in c.items if it["video"] == video]
    ans = answers(c.video_dir / video, [it["instruction"] for it in its], params, _parse(),
                  "rules")
    rows = []
    for it, a in zip(its, ans, strict=True):
        v, ok = score(a, it["box"])
        rows.append({**a, "id": it["id"], "corpus": c.name, "video": video,
                     "instruction": it["instruction"], "iou": round(v, 3), "right": ok})
    return rows


def objective(rows: Sequence[dict[str, Any]]) -> float:
    """Items right plus 1e-3 times the log score of their ``p`` (see the module docstring)."""
    right = sum(bool(r["right"]) for r in rows)
    ls = sum(math.log(max(1e-3, r["p"] if r["right"] else 1.0 - r["p"])) for r in rows)
    return right + 1e-3 * ls


def coordinate_descent(train: Sequence[tuple[Corpus, str]], start: PerceptionParams,
                       space: Sequence[tuple[str, Sequence[float]]], sweeps: int = 1,
                       log: list[dict[str, Any]] | None = None,
                       name: str = "") -> tuple[PerceptionParams, float]:
    """Coordinate descent over ``space`` (parameter, values) on the clips ``train``."""

    def value(p: PerceptionParams) -> float:
        rows = [r for c, v in train for r in clip_rows(c, v, p)]
        return objective(rows)

    point = start
    best = value(point)
    for sweep in range(sweeps):
        moved = False
        for pname, values in space:
            cur = getattr(point, pname)
            for v in values:
                if v == cur:
                    continue
                cand = point.with_values(**{pname: v})
                s = value(cand)
                if log is not None:
                    log.append({"set": name, "sweep": sweep, "param": pname, "value": v,
                                "from": cur, "objective": round(s, 4),
                                "best_before": round(best, 4)})
                if s > best + 1e-9:
                    best, point, moved = s, cand, True
                    # keep cur: later values of the same parameter are tried against the
                    # original point's value, so order in the list does not matter
            print(f"  {name} {pname} = {getattr(point, pname)} (objective {best:.3f})",
                  flush=True)
        if not moved:
            break
    return point, best


def fit_calibration(train: Sequence[tuple[Corpus, str]],
                    params: PerceptionParams) -> PerceptionParams:
    """``params`` with its ``answer`` stage (``calib_a``, ``calib_b``: the Platt map of ``p``,
    :func:`models.opencv.params.calibrated_p`) fitted on the training clips' items as
    ``params`` answers them (:func:`experiments.clip_protocol.platt_fit`)."""
    rows = [r for c, v in train for r in clip_rows(c, v, params)]
    a, b = platt_fit([r["p"] for r in rows], [bool(r["right"]) for r in rows])
    return params.with_values(calib_a=a, calib_b=b)


def ship_calibration(cs: Sequence[Corpus], path: Path = PARAMS_FILE) -> PerceptionParams:
    """The committed set at ``path`` with its answer stage fitted (:func:`fit_calibration`) on
    all of the authors' clips as its own perception answers them, written back to ``path``
    (entries and note kept, the note told how the map was fitted)."""
    import json

    a = next(c for c in cs if c.name == "authors")
    p = fit_calibration([(a, v) for v in a.clips()], load_params(path))
    note = json.loads(Path(path).read_text(encoding="utf-8"))["note"].split(" The answer stage")[0]
    save_params(p, path, template=path,
                note=note + (f" The answer stage (calib_a {p.calib_a}, calib_b {p.calib_b}) is "
                             f"fitted by `python -m experiments.fit_params --ship` on all "
                             f"{len(a.clips())} of the authors' clips ({len(a.items)} items) as "
                             "this set's perception answers them (in-sample there)."))
    return p


def recalibrate(name: str, train: Sequence[tuple[Corpus, str]]) -> PerceptionParams:
    """The fitted set ``name`` with its answer stage refitted (:func:`fit_calibration`) on its
    training clips ``train``, written back (entries and note kept, the note told of the refit)."""
    import json

    path = FITTED / f"{name}.json"
    p = fit_calibration(train, load_params(path))
    note = json.loads(path.read_text(encoding="utf-8"))["note"].split(" Answer stage refitted")[0]
    save_params(p, path, template=path,
                note=note + (f" Answer stage refitted by `python -m experiments.fit_params "
                             f"--calibrate` on the same clips (calib_a {p.calib_a}, calib_b "
                             f"{p.calib_b})."))
    return p


def main(argv: Sequence[str] | None = None) -> int:
    ap = argparse.ArgumentParser(prog="python -m experiments.fit_params", description=__doc__,
                                 formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--sweeps", type=int, default=1)
    ap.add_argument("--sets", help="comma-separated training sets (default: all)")
    ap.add_argument("--calibrate", action="store_true",
                    help="keep each fitted set's parameters and refit only its answer stage on "
                         "its training clips")
    ap.add_argument("--ship", action="store_true",
                    help="only fit the committed set's answer stage on all of the authors' "
                         "clips and write it into models/opencv/params.json")
    a = ap.parse_args(argv)
    cv2.setNumThreads(1)
    cs = corpora()
    if a.ship:
        p = ship_calibration(cs)
        print(f"params.json calib_a = {p.calib_a}, calib_b = {p.calib_b}", flush=True)
        return 0
    sets = training_sets(cs)
    if a.sets:
        sets = {k: sets[k] for k in a.sets.split(",")}
    if a.calibrate:
        for name, train in sets.items():
            p = recalibrate(name, train)
            print(f"  {name} calib_a = {p.calib_a}, calib_b = {p.calib_b}", flush=True)
        return 0
    start = load_params()
    space = [(e["name"], [float(x) for x in e["search"]]) for e in param_specs()
             if e["search"]]
    FITTED.mkdir(parents=True, exist_ok=True)
    log: list[dict[str, Any]] = []
    for name, train in sets.items():
        print(f"fitting {name} on {len(train)} clips", flush=True)
        p, best = coordinate_descent(train, start, space, a.sweeps, log, name)
        p = fit_calibration(train, p)
        print(f"  {name} calib_a = {p.calib_a}, calib_b = {p.calib_b}", flush=True)
        clips = sorted({f"{c.name}:{v}" for c, v in train})
        save_params(p, FITTED / f"{name}.json", template=PARAMS_FILE,
                    note=(f"Fitted by `python -m experiments.fit_params --sweeps {a.sweeps}` "
                          f"(coordinate descent over the search lists from the committed "
                          f"values), training objective {best:.3f}, on {len(clips)} clips: "
                          + ", ".join(clips)))
    RESULTS.mkdir(parents=True, exist_ok=True)
    out = RESULTS / "param_search.csv"
    old = []
    if a.sets and out.exists():
        with open(out, newline="", encoding="utf-8") as f:
            old = [r for r in csv.DictReader(f) if r["set"] not in sets]
    with open(out, "w", newline="", encoding="utf-8") as f:
        w = csv.DictWriter(f, fieldnames=["set", "sweep", "param", "value", "from", "objective",
                                          "best_before"])
        w.writeheader()
        w.writerows(old + log)
    return 0


if __name__ == "__main__":
    sys.exit(main())
