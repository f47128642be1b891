"""When, not only what: the event time of the answer, scored against the truth's event intervals.

For every query whose instruction names an event verb and whose answer object took part in at
least one event of the scene, each method's ``event_seconds`` is a *hit* when it falls inside the
true interval of one of the answer's events, widened by ``tol_s`` (0.5 s) on both sides. The
belief's 90% credible interval (``event_interval``) *covers* the truth when it meets one of those
widened intervals. G2TR keeps no posterior: its event second is the localizer's first integer,
and the interval scored for it is the localizer's answer +- the 90% half-width of the
localizer's card (``1.645 sigma``), the interval a method that believed its localizer would give.

Two sets of scenes:

- the like-paper corpus (``experiments.calibrate.like_paper_truths``), simulated models with the
  engine cards, the logs of Table 1 (``experiments.table1``);
- the scene library (``scenes/library``, rendered once into a cache), the ``simulated`` source,
  the belief with its default cards and the video, as ``g2tr run SCENE --models simulated``.

Figures are shares of answers: over all scored answers, among each method's right answers
(IoU >= 0.7 with the answer box), and, to compare on the same answers, among the belief's right
answers. Only this evaluator reads the truth.

``python -m experiments.event_time --pairs 155 --seeds 3 --corpus-seeds 0,1 --library-seeds 2``
prints the JSON and writes ``experiments/results/event_time.md``, ``event_time.json`` (the
figures) and ``event_time_rows.csv`` (one row per method and answer).
"""

from __future__ import annotations

import argparse
import csv
import json
import sys
import time
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

RESULTS = Path(__file__).resolve().parent / "results"
ROOT = Path(__file__).resolve().parents[1]
METHODS = ("belief", "g2tr")
#: Half-width of a normal's central 90% interval, in standard deviations.
Z90 = 1.6448536269514722

__all__ = ["EventRow", "answer_intervals", "hit", "covers", "corpus_rows", "library_rows",
           "summarise", "main"]


@dataclass(frozen=True, slots=True)
class EventRow:
    """One method's event time for one (scene, query, seed)."""

    corpus: str
    scene: str
    query: int
    seed: int
    method: str
    right: bool  # the answer box has IoU >= 0.7 with the truth's
    event_seconds: float | None
    interval: tuple[float, float] | None
    hit: bool
    covered: bool
    truth: tuple[tuple[float, float], ...]  # the answer's event intervals, s, widened by tol


def answer_intervals(truth: Any, qi: int, tol_s: float = 0.5) -> list[tuple[float, float]]:
    """The true intervals, s, of the events the answer object of query ``qi`` took part in,
    widened by ``tol_s`` on both sides (frames ``start .. end`` inclusive span
    ``start / fps .. (end + 1) / fps``)."""
    ans = truth.queries[qi].answer
    return [(e.start_frame / truth.fps - tol_s, (e.end_frame + 1) / truth.fps + tol_s)
            for e in truth.events if ans in e.participants()]


def hit(seconds: float | None, intervals: Sequence[tuple[float, float]]) -> bool:
    """``seconds`` falls inside one of ``intervals``."""
    return seconds is not None and any(a <= seconds <= b for a, b in intervals)


def covers(interval: Sequence[float] | None, intervals: Sequence[tuple[float, float]]) -> bool:
    """The credible ``interval`` ``[s0, s1]`` meets one of ``intervals``."""
    if interval is None:
        return False
    s0, s1 = float(interval[0]), float(interval[1])
    return any(s0 <= b and a <= s1 for a, b in intervals)


def _scored(truth: Any, qi: int) -> bool:
    """Queries that name an event verb and whose answer took part in an event."""
    from g2tr_belief.query import parse_instruction

    q = truth.queries[qi]
    return parse_instruction(q.instruction).verb is not None and bool(answer_intervals(truth, qi))


def _g2tr_interval(seconds: float | None, sigma_s: float) -> tuple[float, float] | None:
    return None if seconds is None else (seconds - Z90 * sigma_s, seconds + Z90 * sigma_s)


def _rows_for(corpus: str, scene: str, truth: Any, qi: int, seed: int,
              answers: dict[str, dict[str, Any]], sigma_s: float) -> list[EventRow]:
    from g2tr_belief.geometry import box_iou_inclusive

    iv = answer_intervals(truth, qi)
    out = []
    for m, a in answers.items():
        es = a.get("event_seconds")
        es = None if es is None else float(es)
        ci = a.get("event_interval") if m == "belief" else _g2tr_interval(es, sigma_s)
        box = a.get("box")
        right = box is not None and box_iou_inclusive(box, truth.queries[qi].answer_box) >= 0.7
        out.append(EventRow(corpus=corpus, scene=scene, query=qi, seed=seed, method=m,
                            right=bool(right), event_seconds=es,
                            interval=None if ci is None else (float(ci[0]), float(ci[1])),
                            hit=hit(es, iv), covered=covers(ci, iv), truth=tuple(iv)))
    return out


def corpus_rows(pairs: int, seeds: int, corpus_seed: int = 0) -> list[EventRow]:
    """The like-paper corpus with the logs of Table 1 (same generator seeds per job)."""
    from experiments.calibrate import like_paper_truths
    from experiments.methods.g2tr import ground
    from g2tr_belief import Belief
    from g2tr_belief.observations import ObservationLog
    from g2tr_belief.query import parse_instruction
    from models.engine_cards import engine_cards
    from models.oracle import video_info
    from models.simulated import SimulatedConfig, simulated_records

    cards = engine_cards()
    rows: list[EventRow] = []
    for ti, t in enumerate(like_paper_truths(pairs, corpus_seed)):
        for qi, q in enumerate(t.queries):
            if not _scored(t, qi):
                continue
            for s in range(seeds):
                rng = np.random.default_rng([ti, qi, s])
                recs = simulated_records(t, qi, rng, config=SimulatedConfig(dense=True,
                                                                            dtvg=True))
                log = ObservationLog(video=video_info(t, None), records=tuple(recs))
                query = parse_instruction(q.instruction)
                post = Belief.from_log(log, cards=cards).posterior(query)
                answers = {"belief": post.to_dict(), "g2tr": ground(log, query)}
                rows += _rows_for(f"like-paper (corpus seed {corpus_seed})", str(ti), t, qi,
                                  s, answers, cards.event_time.sigma_s)
    return rows


def library_rows(seeds: int, cache: Path, names: Sequence[str] = ()) -> list[EventRow]:
    """The scene library, ``simulated`` source, seeds ``0 .. seeds - 1``, the belief with its
    default cards and the video (as ``g2tr run SCENE --query I --models simulated``)."""
    from experiments.library_eval import render_library
    from experiments.methods.g2tr import ground
    from g2tr_belief import Belief
    from g2tr_belief.likelihoods import Cards
    from g2tr_belief.observations import read_log
    from g2tr_belief.query import parse_instruction
    from models import observe
    from models.truth import load_truth

    sigma = Cards().event_time.sigma_s
    rows: list[EventRow] = []
    for d in render_library(cache):
        if names and d.name not in names:
            continue
        t = load_truth(d)
        for qi, q in enumerate(t.queries):
            if not _scored(t, qi):
                continue
            for s in range(seeds):
                log = read_log(observe(d, "simulated", qi, np.random.default_rng(s)))
                query = parse_instruction(q.instruction)
                post = Belief.from_log(log, video_path=d / "video.mp4").posterior(query)
                answers = {"belief": post.to_dict(), "g2tr": ground(log, query)}
                rows += _rows_for("library", d.name, t, qi, s, answers, sigma)
    return rows


def _share(xs: Sequence[bool]) -> dict[str, Any]:
    return {"share": round(100.0 * float(np.mean(xs)), 1) if xs else None, "n": len(xs)}


def summarise(rows: Sequence[EventRow]) -> dict[str, Any]:
    """Per corpus and method: hits and coverage over all scored answers and over right ones."""
    out: dict[str, Any] = {}
    belief_right = {(r.corpus, r.scene, r.query, r.seed) for r in rows
                    if r.method == "belief" and r.right}
    for c in sorted({r.corpus for r in rows}):
        out[c] = {}
        for m in METHODS:
            rs = [r for r in rows if r.corpus == c and r.method == m]
            ok = [r for r in rs if r.right]
            same = [r for r in rs if (r.corpus, r.scene, r.query, r.seed) in belief_right]
            widths = [r.interval[1] - r.interval[0] for r in rs if r.interval is not None]
            out[c][m] = {"hit_right": _share([r.hit for r in ok]),
                         "hit_belief_right": _share([r.hit for r in same]),
                         "hit_all": _share([r.hit for r in rs]),
                         "coverage_all": _share([r.covered for r in rs]),
                         "coverage_right": _share([r.covered for r in ok]),
                         "right": _share([r.right for r in rs]),
                         "interval_s_median": round(float(np.median(widths)), 2)
                         if widths else None}
    return out


def _fmt(d: dict[str, Any]) -> str:
    return "-" if d["share"] is None else f"{d['share']:.1f} ({d['n']})"


def _write(out: dict[str, Any], rows: Sequence[EventRow]) -> None:
    RESULTS.mkdir(parents=True, exist_ok=True)
    (RESULTS / "event_time.json").write_text(json.dumps(out, indent=2) + "\n")
    with (RESULTS / "event_time_rows.csv").open("w", newline="", encoding="utf-8") as f:
        w = csv.writer(f)
        w.writerow(["corpus", "scene", "query", "seed", "method", "right", "event_seconds",
                    "interval_s0", "interval_s1", "hit", "covered", "truth_intervals"])
        for r in rows:
            iv = r.interval or (None, None)
            w.writerow([r.corpus, r.scene, r.query, r.seed, r.method, int(r.right),
                        r.event_seconds, iv[0], iv[1], int(r.hit), int(r.covered),
                        ";".join(f"{a:.2f}-{b:.2f}" for a, b in r.truth)])
    lines = ["# Event time of the answer: belief vs G2TR", "",
             f"Command: `{out['command']}` ({out['wall_s']} s wall).", "",
             "Hit: `event_seconds` inside the true interval (+-0.5 s) of one of the answer's "
             "events. Coverage: the 90% interval `event_interval` meets one (for G2TR, which "
             "keeps no posterior, the localizer's answer +- 1.645 sigma of its card). Shares in "
             "percent (answers). Queries: those naming an event verb whose answer took part in "
             "an event; every seed's answer counts. In-sample: the event-time rules were built "
             "while looking at the misses on the like-paper corpus of corpus seed 0 and on the "
             "library; a corpus of another corpus seed is out of sample.", "",
             "| corpus | method | right answers | hit (its right answers) | hit (the belief's "
             "right answers) | hit (all) | 90% coverage (all) | coverage (right) | median "
             "interval, s |", "|---|---|---|---|---|---|---|---|---|"]
    for c, ms in out["results"].items():
        for m, r in ms.items():
            lines.append(f"| {c} | {m} | {_fmt(r['right'])} | {_fmt(r['hit_right'])} | "
                         f"{_fmt(r['hit_belief_right'])} | {_fmt(r['hit_all'])} | {_fmt(r['coverage_all'])} | "
                         f"{_fmt(r['coverage_right'])} | {r['interval_s_median']} |")
    misses = [r for r in rows if r.method == "belief" and r.right and not r.hit]
    lines += ["", "## Right answers of the belief with the event time outside the truth", ""]
    lines += [f"- {r.corpus} {r.scene} q{r.query} s{r.seed}: {r.event_seconds} s, interval "
              f"{None if r.interval is None else [round(x, 2) for x in r.interval]}, truth "
              f"{[[round(a, 2), round(b, 2)] for a, b in r.truth]}" for r in misses] or ["- none"]
    (RESULTS / "event_time.md").write_text("\n".join(lines) + "\n")


def main(argv: Sequence[str] | None = None) -> int:
    ap = argparse.ArgumentParser(prog="python -m experiments.event_time",
                                 description=__doc__.split("\n\n")[0])
    ap.add_argument("--pairs", type=int, default=155)
    ap.add_argument("--seeds", type=int, default=3, help="seeds of the like-paper corpus")
    ap.add_argument("--corpus-seeds", default="0",
                    help="seeds of the corpus generator, comma-separated (one corpus each)")
    ap.add_argument("--library-seeds", type=int, default=2,
                    help="seeds of the library's simulated source (0 skips the library)")
    ap.add_argument("--scenes", default="", help="library scenes (comma-separated; all)")
    ap.add_argument("--cache", default=str(ROOT / "out" / "library_eval"))
    ap.add_argument("--no-write", action="store_true")
    a = ap.parse_args(argv)
    t0 = time.perf_counter()
    rows = [r for cs in a.corpus_seeds.split(",") if cs and a.pairs > 0
            for r in corpus_rows(a.pairs, a.seeds, int(cs))]
    if a.library_seeds > 0:
        rows += library_rows(a.library_seeds, Path(a.cache),
                             [s for s in a.scenes.split(",") if s])
    args = argv if argv is not None else sys.argv[1:]
    out = {"results": summarise(rows), "wall_s": round(time.perf_counter() - t0, 1),
           "command": "python -m experiments.event_time " + " ".join(args)}
    if not a.no_write:
        _write(out, rows)
    print(json.dumps(out, indent=1))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
