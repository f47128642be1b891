"""Several objects a query: the answer sets of plural requests on a generated corpus.

``python -m experiments.plural --pairs 120 --seeds 2 --corpus-seed 1 [--parser rules|embed]
[--out experiments/results/plural.json]`` generates plural scenes (``scenes.corpus.
generate_plural``: "all the cups I poured into", "the two cloths I dropped", "everything I put
in the box", "both cubes"), simulates each one's truth (nothing is rendered), and answers each
request with the belief over

- ``simulated``: the simulated models (``models.simulated``: the G2TR calls, the localizer
  listing every event of the request with its card's noise, and the dense detector stream), with
  the engine cards derived from their noise cards (``models.engine_cards``), ``--seeds`` logs a
  request;
- ``oracle``: the oracle's observations (``models.oracle``: the truth as answers).

A set is **right** when it has as many members as the truth and its members' boxes can be
paired one to one with the truth members' answer boxes at IoU >= 0.7 (pixel-inclusive, the
authors' scorer), so nothing extra is given and nothing is missing. Printed and written: the
share of sets exactly right, member precision and recall, the share of requests parsed as
plural, by the verb the scene repeats (``none``: members by class alone) and by count kind, the
mean set ``p`` of right and wrong sets, and the ECE of the set ``p`` (10 bins) and of its raw
value before the engine's calibration map (``p_raw``; the map is fitted by
``experiments.plural_calib`` on a corpus seed of its own). ``--rows PATH`` writes every answer's
row.
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np
from scipy.optimize import linear_sum_assignment

from experiments.reliability import ece

__all__ = ["plural_truths", "score_set", "evaluate", "main"]

RESULTS = Path(__file__).resolve().parent / "results"


def plural_truths(n_pairs: int, seed: int) -> list[tuple[Any, Any, str]]:
    """``(truth, the count the words ask for, the verb the scene repeats)`` of
    ``generate_plural(n_pairs)`` (no video)."""
    import scenes
    from models.truth import truth_from_dict
    from scenes.corpus import generate_plural

    out = []
    for s in generate_plural(n_pairs, np.random.default_rng(seed)):
        world = scenes.simulate(scenes.load_script(s))
        t = truth_from_dict(scenes.truth_dict(world), s, file=s["name"])
        q = s["queries"][0]
        out.append((t, q.get("x-count"), str(q.get("x-verb"))))
    return out


def score_set(boxes: Sequence[Sequence[float] | None], truth: Sequence[Sequence[float]],
              min_iou: float = 0.7) -> tuple[bool, int]:
    """``(exactly right, members matched)``: the largest one-to-one pairing of answer boxes with
    truth boxes at IoU >= ``min_iou``; right when every box on both sides is paired."""
    from g2tr_belief.geometry import box_iou_inclusive

    if not boxes or not truth:
        return (not boxes and not truth), 0
    iou = np.array([[box_iou_inclusive(b, t) if b is not None else 0.0 for t in truth]
                    for b in boxes])
    ok = (iou >= min_iou).astype(float)
    r, c = linear_sum_assignment(-ok)
    matched = int(ok[r, c].sum())
    return matched == len(boxes) == len(truth), matched


def _answer(truth: Any, source: str, seed: int, parse: Any, cards: Any) -> dict[str, Any]:
    from g2tr_belief import Belief
    from g2tr_belief.observations import ObservationLog
    from models.oracle import oracle_records, video_info
    from models.simulated import SimulatedConfig, simulated_records

    qt = truth.queries[0]
    q = parse(qt.instruction)
    if source == "oracle":
        recs = oracle_records(truth, 0, query=q)
        b = Belief.from_log(ObservationLog(video=video_info(truth, None), records=tuple(recs)))
    else:
        recs = simulated_records(truth, 0, np.random.default_rng([seed, 7]), query=q,
                                 config=SimulatedConfig(dense=True, dtvg=False))
        b = Belief.from_log(ObservationLog(video=video_info(truth, None), records=tuple(recs)),
                            cards=cards)
    post = b.posterior(q)
    s = post.answer_set
    boxes = [m.box for m in s.members] if s is not None else [post.box]
    right, matched = score_set(boxes, qt.answer_boxes)
    return {"right": right, "matched": matched, "given": len(boxes),
            "truth": len(qt.answer_boxes), "p": None if s is None else s.p,
            "p_raw": None if s is None else s.p_raw,
            "plural_parse": q.count is not None}


def evaluate(truths: Sequence[Any], seeds: int, parser: str = "rules",
             sources: Sequence[str] = ("simulated", "oracle")) -> dict[str, Any]:
    """The figures of the module docstring for each source."""
    from g2tr_belief.query import parse_instruction
    from models.engine_cards import engine_cards

    parse: Any = parse_instruction
    if parser == "embed":
        from models.parser import parse
    cards = engine_cards()
    out: dict[str, Any] = {}
    for src in sources:
        rows = []
        for ti, (t, count, verb) in enumerate(truths):
            for s in (range(seeds) if src == "simulated" else range(1)):
                r = _answer(t, src, ti * 1000 + s, parse, cards)
                r.update(count="number" if isinstance(count, int) else "all", kind=verb,
                         scene=ti, seed=s)
                rows.append(r)
        out[src] = _summary(rows)
        out[src]["rows"] = rows
    return out


def _summary(rows: Sequence[dict[str, Any]]) -> dict[str, Any]:
    def pct(xs: Sequence[bool]) -> float:
        return round(100.0 * float(np.mean(xs)), 1) if len(xs) else float("nan")

    right = [r["right"] for r in rows]
    ps = np.array([r["p"] for r in rows if r["p"] is not None])
    raw = np.array([r["p_raw"] for r in rows if r["p"] is not None])
    ys = np.array([float(r["right"]) for r in rows if r["p"] is not None])
    by = {}
    for key in ("kind", "count"):
        groups: dict[str, list[bool]] = {}
        for r in rows:
            groups.setdefault(str(r[key]), []).append(r["right"])
        by[key] = {k: {"n": len(v), "right": pct(v)} for k, v in sorted(groups.items())}
    return {"n": len(rows), "sets_right": pct(right),
            "member_precision": round(100.0 * sum(r["matched"] for r in rows) /
                                      max(1, sum(r["given"] for r in rows)), 1),
            "member_recall": round(100.0 * sum(r["matched"] for r in rows) /
                                   max(1, sum(r["truth"] for r in rows)), 1),
            "parsed_plural": pct([r["plural_parse"] for r in rows]),
            "mean_set_p_right": round(float(ps[ys == 1].mean()), 3) if (ys == 1).any() else None,
            "mean_set_p_wrong": round(float(ps[ys == 0].mean()), 3) if (ys == 0).any() else None,
            "set_p_ece": round(ece(ps, ys), 3) if len(ps) else None,
            "set_p_raw_ece": round(ece(raw, ys), 3) if len(ps) else None,
            "mean_set_p": round(float(ps.mean()), 3) if len(ps) else None, "by": by}


def main(argv: Sequence[str] | None = None) -> int:
    ap = argparse.ArgumentParser(prog="python -m experiments.plural", description=__doc__,
                                 formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--pairs", type=int, default=120)
    ap.add_argument("--seeds", type=int, default=2)
    ap.add_argument("--corpus-seed", type=int, default=1)
    ap.add_argument("--parser", choices=("rules", "embed"), default="rules")
    ap.add_argument("--sources", default="simulated,oracle")
    ap.add_argument("--out", default=None, help="write the JSON here too")
    ap.add_argument("--rows", default=None, help="write every answer's row (JSON) here")
    args = ap.parse_args(argv)
    t0 = time.perf_counter()
    truths = plural_truths(args.pairs, args.corpus_seed)
    res: dict[str, Any] = {"pairs": args.pairs, "seeds": args.seeds,
                           "corpus_seed": args.corpus_seed, "parser": args.parser}
    res.update(evaluate(truths, args.seeds, args.parser, args.sources.split(",")))
    rows = {src: res[src].pop("rows") for src in args.sources.split(",")}
    if args.rows:
        Path(args.rows).write_text(json.dumps(rows) + "\n", encoding="utf-8")
    res["runtime_s"] = round(time.perf_counter() - t0, 1)
    res["command"] = "python -m experiments.plural " + " ".join(
        sys.argv[1:] if argv is None else argv)
    text = json.dumps(res, indent=1)
    print(text)
    if args.out:
        Path(args.out).write_text(text + "\n", encoding="utf-8")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
