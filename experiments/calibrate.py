"""Calibrate the noise cards: run the faithful G2TR (and DTVG) on simulated logs of a like-paper
corpus and compare with the paper's Table 1.

``python -m experiments.calibrate --pairs 155 --seeds 5 --corpus-seed 0`` prints a JSON object with the
accuracy (percent, IoU >= 0.7, pixel-inclusive as in the authors' code) overall and per tag, the
paper's figures beside it, and the mean G2TR model time a query (all, CO-only runs, runs with a
re-prompt). Nothing is rendered: the corpus's worlds are simulated and their truth used directly.
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from collections.abc import Sequence
from typing import Any

import numpy as np

from g2tr_belief.geometry import box_iou_inclusive as iou_inclusive
from g2tr_belief.observations import ObservationLog
from models.cards import ModelCards, load_cards
from models.oracle import video_info
from models.simulated import SimulatedConfig, model_time_s, simulated_records
from models.truth import SceneTruth, truth_from_dict

__all__ = ["PAPER", "like_paper_truths", "evaluate", "main"]

#: G2TR's Table 1 (percent) and DTVG's overall figure.
PAPER = {"g2tr": {"overall": 70.10, "SH": 73.73, "MH": 64.28, "SS": 70.41, "SC": 70.17,
                  "CO": 70.59, "PO": 69.44, "SI": 78.49, "MI": 64.87},
         "dtvg": {"overall": 42.15}}
TAGS = ("SH", "MH", "SS", "SC", "CO", "PO", "SI", "MI")


def like_paper_truths(n_pairs: int, seed: int) -> list[SceneTruth]:
    """The corpus generator's ``--like-paper`` scenes, as truths (no video)."""
    import scenes
    from scenes.corpus import generate

    out = []
    for s in generate(n_pairs, np.random.default_rng(seed), like_paper=True):
        world = scenes.simulate(scenes.load_script(s))
        out.append(truth_from_dict(scenes.truth_dict(world), s, file=s.get("name", "<corpus>")))
    return out


def evaluate(truths: Sequence[SceneTruth], seeds: int, cards: ModelCards | None = None
             ) -> dict[str, Any]:
    """Accuracy of G2TR and DTVG on simulated logs, ``seeds`` runs a query."""
    from .methods.g2tr import ground, ground_dtvg

    cards = cards or load_cards()
    cfg = SimulatedConfig(dense=False, dtvg=True)
    right: dict[str, dict[str, list[float]]] = {"g2tr": {}, "dtvg": {}}
    times, po_run = [], []
    for ti, t in enumerate(truths):
        for qi, q in enumerate(t.queries):
            for s in range(seeds):
                rng = np.random.default_rng([ti, qi, s])
                recs = simulated_records(t, qi, rng, cards=cards, config=cfg)
                log = ObservationLog(video=video_info(t, None), records=tuple(recs))
                times.append(model_time_s(recs))
                po_run.append(any(r.extra.get("step") == "occluder_class" for r in recs))
                for name, fn in (("g2tr", ground), ("dtvg", ground_dtvg)):
                    a = fn(log, None)  # type: ignore[arg-type]
                    ok = float(a["box"] is not None and iou_inclusive(a["box"], q.answer_box)
                               >= 0.7)
                    for tag in ("overall", *q.tags):
                        right[name].setdefault(tag, []).append(ok)
    acc = {m: {k: round(100 * float(np.mean(v)), 2) for k, v in d.items()}
           for m, d in right.items()}
    tm, po = np.array(times), np.array(po_run)
    return {"accuracy": acc, "paper": PAPER, "n_queries": len(right["g2tr"]["overall"]),
            "model_time_s": {"all": round(float(tm.mean()), 2),
                             "without_reprompt": round(float(tm[~po].mean()), 2) if (~po).any()
                             else None,
                             "with_reprompt": round(float(tm[po].mean()), 2) if po.any() else None,
                             "reprompt_share": round(float(po.mean()), 3)}}


def main(argv: Sequence[str] | None = None) -> int:
    ap = argparse.ArgumentParser(prog="python -m experiments.calibrate", description=__doc__)
    ap.add_argument("--pairs", type=int, default=155)
    ap.add_argument("--seeds", type=int, default=5)
    ap.add_argument("--corpus-seed", type=int, default=0)
    args = ap.parse_args(argv)
    t0 = time.perf_counter()
    truths = like_paper_truths(args.pairs, args.corpus_seed)
    t1 = time.perf_counter()
    res = evaluate(truths, args.seeds)
    res["runtime_s"] = {"corpus": round(t1 - t0, 2), "evaluate": round(time.perf_counter() - t1, 2)}
    res["command"] = "python -m experiments.calibrate " + " ".join(sys.argv[1:] if argv is None
                                                                else argv)
    print(json.dumps(res, indent=1))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
