"""Clarifying questions (:mod:`g2tr_belief.clarify`) answered by a simulated truthful person.

Two corpora from the like-paper scenes of :mod:`experiments.table1`:

* ambiguous: in each scene, for every class with two or more objects fully visible at the last
  frame, the instruction "Give me the <class>" meaning one of them (drawn with a seeded
  generator): two or more candidates fit the words;
* unambiguous: the corpus's own queries (every one names its object by class, attribute, event
  or relation).

Each query gets the simulated log (G2TR's calls and the detector stream, ``models.simulated``;
for an ambiguous query the detector stream alone: the simulated VLM answers for the object meant,
which no model could know from the words) and the belief's answer; when :func:`~g2tr_belief.clarify.propose` offers a question, the
simulated person answers it truthfully: a class or colour question with the words true of the
object they meant, a position or order question with the option whose track is on that object
(its box at the last frame has IoU >= 0.5 with the object's; they see the same table), nothing
when no option fits. The answer goes back into the belief as one more observation. Accuracy is
the share of answers with IoU >= 0.7 (pixel-inclusive) with the truth box, percent.

``python -m experiments.clarify --pairs 155`` writes ``experiments/results/clarify.json`` and
``clarify.md``.
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import sys
import time
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np

RESULTS = Path(__file__).resolve().parent / "results"

__all__ = ["ambiguous_truths", "person_answer", "run_clarify", "main"]


def ambiguous_truths(truths: Sequence[Any], seed: int = 0) -> list[Any]:
    """One scene copy per ambiguous query: "Give me the <class>" with 2+ visible objects of the
    class at the last frame, the wanted one drawn with ``seed``."""
    from models.truth import QueryTruth

    rng = np.random.default_rng(seed)
    out = []
    for t in truths:
        end = t.current_frame
        by_cls: dict[str, list[str]] = {}
        for oid in sorted(t.objects):
            o = t.objects[oid]
            if o.visible[end] >= 0.99 and t.carrier_at(oid, end) == oid:
                by_cls.setdefault(o.cls, []).append(oid)
        for cls, objs in sorted(by_cls.items()):
            if len(objs) < 2:
                continue
            obj = objs[int(rng.integers(len(objs)))]
            q = QueryTruth(index=0, instruction=f"Give me the {cls}", answer=obj,
                           answer_box=tuple(float(x) for x in  # type: ignore[arg-type]
                                            t.answer_box_of(obj, end)),
                           tags=("AMB",))
            out.append(dataclasses.replace(t, queries=(q,)))
    return out


def person_answer(clarify: Any, truth: Any, obj: str, tracks: Any, frame: int) -> Any:
    """The truthful person's answer to ``clarify`` about object ``obj``, or ``None``."""
    from g2tr_belief.clarify import ClarifyAnswer, track_id
    from g2tr_belief.geometry import box_iou

    o = truth.objects[obj]
    for opt in clarify.options:
        if clarify.kind == "class" and opt.answer == f"the {o.cls}":
            return ClarifyAnswer(opt.answer, opt.ids)
        if clarify.kind == "colour" and o.color and opt.answer == f"the {o.color} one":
            return ClarifyAnswer(opt.answer, opt.ids)
    if clarify.kind in ("position", "order"):
        box = truth.answer_box_of(obj, frame)
        tv = {t.id: t for t in tracks}
        for opt in clarify.options:
            for name in opt.ids:
                b = tv[track_id(name)].box_at(frame)
                if b is not None and box_iou(np.asarray(b, dtype=float), box) >= 0.5:
                    return ClarifyAnswer(opt.answer, opt.ids)
    return None


def _job(truth: Any, ti: int, s: int) -> dict[str, Any]:
    from g2tr_belief import Belief
    from g2tr_belief.clarify import propose
    from g2tr_belief.geometry import box_iou_inclusive
    from g2tr_belief.observations import ObservationLog
    from g2tr_belief.query import parse_instruction
    from models.engine_cards import engine_cards
    from models.oracle import video_info
    from models.simulated import SimulatedConfig, simulated_records

    out = []
    for qi, q in enumerate(truth.queries):
        recs = simulated_records(truth, qi, np.random.default_rng([ti, qi, s, 2]),
                                 config=SimulatedConfig(dense=True, dtvg=False))
        if "AMB" in q.tags:  # no model can know which of the fitting objects is meant
            recs = [r for r in recs if r.extra.get("step") == "dense"]
        bel = Belief.from_log(ObservationLog(video=video_info(truth, None), records=tuple(recs)),
                              cards=engine_cards())
        query = parse_instruction(q.instruction)
        post = bel.posterior(query)
        tracks = bel.track_views()

        def right(p: Any, box: Any = q.answer_box) -> bool:
            return bool(p.box is not None and box_iou_inclusive(p.box, box) >= 0.7)

        c = propose(post, tracks)
        row: dict[str, Any] = {"scene": ti, "query": qi, "tags": list(q.tags), "asked": c is not None,
                               "right_before": right(post), "right_after": right(post)}
        if c is not None:
            row.update(kind=c.kind, question=c.question, gain_bits=round(c.gain_bits, 3))
            ans = person_answer(c, truth, q.answer, tracks, post.frame)
            row["answered"] = ans is not None
            if ans is not None:
                row["right_after"] = right(bel.posterior(query, (ans,)))
        out.append(row)
    return {"rows": out}


def _star(args: tuple[Any, int, int]) -> dict[str, Any]:
    return _job(*args)


def _summary(rows: Sequence[dict[str, Any]]) -> dict[str, Any]:
    n = len(rows)
    kinds: dict[str, int] = {}
    for r in rows:
        if r["asked"]:
            kinds[r["kind"]] = kinds.get(r["kind"], 0) + 1
    return {"n": n, "accuracy_before": round(100.0 * float(np.mean([r["right_before"]
                                                                   for r in rows])), 2),
            "accuracy_after": round(100.0 * float(np.mean([r["right_after"] for r in rows])), 2),
            "asked_share": round(100.0 * float(np.mean([r["asked"] for r in rows])), 2),
            "kinds": kinds}


def run_clarify(pairs: int = 155, corpus_seed: int = 0, workers: int = 2,
                write: bool = True) -> dict[str, Any]:
    """Run the study; see the module docstring."""
    from concurrent.futures import ProcessPoolExecutor

    from experiments.calibrate import like_paper_truths

    t0 = time.perf_counter()
    truths = like_paper_truths(pairs, corpus_seed)
    amb = ambiguous_truths(truths, corpus_seed)
    with ProcessPoolExecutor(max_workers=workers) as ex:
        una = [r for d in ex.map(_star, [(t, ti, 0) for ti, t in enumerate(truths)])
               for r in d["rows"]]
        ambr = [r for d in ex.map(_star, [(t, 1000 + ti, 0) for ti, t in enumerate(amb)])
                for r in d["rows"]]
    out: dict[str, Any] = {"ambiguous": _summary(ambr), "unambiguous": _summary(una)}
    out["checks"] = {
        "ambiguous_gain_points": round(out["ambiguous"]["accuracy_after"]
                                       - out["ambiguous"]["accuracy_before"], 2),
        "unambiguous_not_asked_share": round(100.0 - out["unambiguous"]["asked_share"], 2)}
    out.update({"pairs": pairs, "corpus_seed": corpus_seed,
                "wall_s": round(time.perf_counter() - t0, 1),
                "command": f"python -m experiments.clarify --pairs {pairs} "
                           f"--corpus-seed {corpus_seed}"})
    if write:
        RESULTS.mkdir(parents=True, exist_ok=True)
        (RESULTS / "clarify.json").write_text(json.dumps(out, indent=2) + "\n")
        lines = ["# Clarifying questions answered by a simulated truthful person", "",
                 f"Command: `{out['command']}` ({out['wall_s']} s wall). Accuracy in percent "
                 "(IoU >= 0.7) of the belief before and after one clarifying question "
                 "(simulated models, one seed).", "",
                 "| corpus | queries | accuracy before | after | asked | kinds asked |",
                 "|---|---|---|---|---|---|"]
        for k in ("ambiguous", "unambiguous"):
            r = out[k]
            lines.append(f"| {k} | {r['n']} | {r['accuracy_before']:.1f} | "
                         f"{r['accuracy_after']:.1f} | {r['asked_share']:.1f} % | "
                         + ", ".join(f"{a} {b}" for a, b in sorted(r["kinds"].items())) + " |")
        (RESULTS / "clarify.md").write_text("\n".join(lines) + "\n")
    return out


def main(argv: Sequence[str] | None = None) -> int:
    ap = argparse.ArgumentParser(prog="python -m experiments.clarify", description=__doc__)
    ap.add_argument("--pairs", type=int, default=155)
    ap.add_argument("--corpus-seed", type=int, default=0)
    ap.add_argument("--workers", type=int, default=2)
    ap.add_argument("--no-write", action="store_true")
    a = ap.parse_args(argv)
    out = run_clarify(a.pairs, a.corpus_seed, a.workers, not a.no_write)
    print(json.dumps({k: out[k] for k in ("ambiguous", "unambiguous", "checks")}, indent=2))
    return 0


if __name__ == "__main__":
    sys.exit(main())
