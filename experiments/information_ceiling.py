"""How much of Table 1 any method could get from the calls it is given: the information ceiling.

A method that answers with a box can only be right when some model answer it saw put a box on
the right object where it is now. For every (scene, query, seed) of the like-paper corpus this
study asks, of the simulated log's records: does any box in them have IoU >= 0.7 with the
answer's box at the current frame? Two readings of the log, as Table 1's rows see it:

- ``g2tr calls``: the calls the G2TR pipeline makes (event, class, grounding, choice, SAM 2
  runs, occluder re-prompts), what Table 1's ``belief`` and ``g2tr`` rows read;
- ``+ dense``: those and the dense detector stream, what ``belief+dense`` reads.

Two ceilings each: ``any box`` (a box anywhere in the log on the answer's current place: an
object that never moved after it was boxed counts) and ``last look`` (a box on it at the last
frame its source looked, within ``--recent-s`` seconds of the end). No method under comparison
reads this: it is an evaluator (it reads the truth), run beside Table 1 to say how far above
G2TR a method on the same calls can possibly be.

``python -m experiments.information_ceiling --pairs 155 --seeds 3 --corpus-seed 0`` writes
``experiments/results/information_ceiling.{json,md}``.
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from collections.abc import Iterator, Sequence
from pathlib import Path
from typing import Any

import numpy as np

RESULTS = Path(__file__).resolve().parent / "results"
READINGS = ("g2tr calls", "+ dense")


def _boxes(rec: Any) -> Iterator[tuple[int, np.ndarray]]:
    """``(frame, box)`` of every box a record holds (a run's boxes at the frames it looked)."""
    from g2tr_belief.observations import Choice, Detections, Occluder, Track

    if isinstance(rec, Track):
        for i in np.flatnonzero(rec.visible & rec.looked):
            yield rec.start_frame + int(i), rec.boxes[i]
    elif isinstance(rec, Detections):
        for b in rec.boxes:
            yield rec.frame, b
    elif isinstance(rec, Choice):
        for b in rec.options:
            yield rec.frame, b
    elif isinstance(rec, Occluder):
        yield rec.frame, np.asarray(rec.box, dtype=np.float64)


def item_ceilings(recs: Sequence[Any], answer_box: Sequence[float], end: int, recent: int
                  ) -> dict[str, dict[str, bool]]:
    """Per reading, whether ``any box`` / the ``last look`` of the log is on the answer."""
    from experiments.methods.g2tr import NOT_PIPELINE
    from g2tr_belief.geometry import box_iou_inclusive

    out = {}
    for reading in READINGS:
        drop = set(NOT_PIPELINE) - ({"dense"} if reading == "+ dense" else set())
        hits = [(f, box_iou_inclusive(b, answer_box) >= 0.7)
                for r in recs if r.extra.get("step") not in drop for f, b in _boxes(r)]
        out[reading] = {"any box": any(h for _, h in hits),
                        "last look": any(h for f, h in hits if f >= end - recent)}
    return out


def run(pairs: int, seeds: int, corpus_seed: int, recent_s: float) -> dict[str, Any]:
    from experiments.calibrate import like_paper_truths
    from models.simulated import SimulatedConfig, simulated_records

    t0 = time.perf_counter()
    cfg = SimulatedConfig(dense=True, dtvg=True, rtvg=True)
    counts = {r: {"any box": 0, "last look": 0} for r in READINGS}
    by_tag: dict[str, dict[str, list[int]]] = {}
    n = 0
    for ti, truth in enumerate(like_paper_truths(pairs, corpus_seed)):
        recent = int(round(recent_s * truth.fps))
        for qi, q in enumerate(truth.queries):
            for s in range(seeds):
                # the same draw as Table 1's row for (scene, query, seed)
                recs = simulated_records(truth, qi, np.random.default_rng([ti, qi, s]),
                                         config=cfg)
                c = item_ceilings(recs, q.answer_box, truth.n_frames - 1, recent)
                n += 1
                for reading, v in c.items():
                    for k, hit in v.items():
                        counts[reading][k] += int(hit)
                        for tag in q.tags:
                            by_tag.setdefault(f"{reading}|{k}", {}).setdefault(tag, []).append(
                                int(hit))
    pct = {r: {k: round(100.0 * v / max(n, 1), 1) for k, v in d.items()}
           for r, d in counts.items()}
    tags = {key: {t: round(100.0 * sum(v) / len(v), 1) for t, v in sorted(d.items())}
            for key, d in by_tag.items()}
    return {"pairs": pairs, "seeds": seeds, "corpus_seed": corpus_seed, "recent_s": recent_s,
            "n_answers": n, "ceiling": pct, "by_tag": tags,
            "wall_s": round(time.perf_counter() - t0, 1),
            "command": f"python -m experiments.information_ceiling --pairs {pairs} --seeds "
                       f"{seeds} --corpus-seed {corpus_seed} --recent-s {recent_s}"}


def _markdown(out: dict[str, Any]) -> str:
    tags = ("SH", "MH", "SS", "SC", "CO", "PO", "SI", "MI")
    lines = ["# Information ceiling of Table 1's inputs", "",
             f"Command: `{out['command']}` ({out['n_answers']} answers, {out['wall_s']} s). "
             "Percent of answers for which some box in the log lies on the right object's "
             "current place (IoU >= 0.7): the most any method reading that log can get right. "
             "`last look`: such a box within "
             f"{out['recent_s']} s of the end.", "",
             "| reading | ceiling | overall | " + " | ".join(tags) + " |",
             "|---|---|---|" + "---|" * len(tags)]
    for r in READINGS:
        for k in ("any box", "last look"):
            bt = out["by_tag"].get(f"{r}|{k}", {})
            lines.append(f"| {r} | {k} | {out['ceiling'][r][k]} | "
                         + " | ".join(str(bt.get(t, "")) for t in tags) + " |")
    return "\n".join(lines) + "\n"


def main(argv: Sequence[str] | None = None) -> int:
    ap = argparse.ArgumentParser(prog="python -m experiments.information_ceiling",
                                 description=__doc__,
                                 formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--pairs", type=int, default=155)
    ap.add_argument("--seeds", type=int, default=3)
    ap.add_argument("--corpus-seed", type=int, default=0)
    ap.add_argument("--recent-s", type=float, default=1.0)
    ap.add_argument("--no-write", action="store_true")
    a = ap.parse_args(argv)
    out = run(a.pairs, a.seeds, a.corpus_seed, a.recent_s)
    if not a.no_write:
        RESULTS.mkdir(parents=True, exist_ok=True)
        (RESULTS / "information_ceiling.json").write_text(json.dumps(out, indent=2) + "\n")
        (RESULTS / "information_ceiling.md").write_text(_markdown(out))
    print(json.dumps(out["ceiling"], indent=2))
    return 0


if __name__ == "__main__":
    sys.exit(main())
