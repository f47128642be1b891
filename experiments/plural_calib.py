"""The plural set ``p``'s calibration map, fitted on a corpus seed of its own.

``python -m experiments.plural_calib --pairs 150 --seeds 2 --corpus-seed 1 [--parser embed]
[--out experiments/results/plural_calib.json]`` answers the plural corpus of ``--corpus-seed``
(:func:`experiments.plural.evaluate`, the simulated models, ``--seeds`` logs a request), takes
each answer set's raw ``p`` (``AnswerSet.p_raw``: the probability under the membership model,
before the map) and whether the set is exactly right, and fits the Platt map
``sigmoid(a * logit(p) + b)`` by maximum likelihood
(:func:`experiments.clip_protocol.platt_fit`: a grid over a in [0, 2], b in [-3, 3]). The
engine's defaults ``PluralParams.calib_a`` / ``calib_b`` are the values this writes for corpus
seed 1, a seed none of the plural study's figures is scored on (development seeds 3 and 0,
report seed 2, fresh seed 5); ``tests/experiments/test_plural_study.py`` checks that they are.
Printed and written: ``a``, ``b``, the items, and the fit corpus's ECE before and after.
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

from experiments.clip_protocol import platt_fit
from experiments.plural import evaluate, plural_truths
from experiments.reliability import ece

__all__ = ["fit", "main"]


def fit(rows: Sequence[dict[str, Any]]) -> dict[str, Any]:
    """``{"calib_a", "calib_b", "n", "ece_raw", "ece_mapped"}`` from answer rows (``p_raw``,
    ``right``) of :func:`experiments.plural.evaluate`."""
    from g2tr_belief.plural import PluralParams, calibrated

    use = [r for r in rows if r.get("p_raw") is not None]
    ps = [float(r["p_raw"]) for r in use]
    ys = [bool(r["right"]) for r in use]
    a, b = platt_fit(ps, ys)
    pp = PluralParams(calib_a=a, calib_b=b)
    mapped = [calibrated(p, pp) for p in ps]
    return {"calib_a": a, "calib_b": b, "n": len(use),
            "ece_raw": round(ece(np.array(ps), np.array(ys)), 3),
            "ece_mapped": round(ece(np.array(mapped), np.array(ys)), 3)}


def main(argv: Sequence[str] | None = None) -> int:
    ap = argparse.ArgumentParser(prog="python -m experiments.plural_calib", description=__doc__,
                                 formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--pairs", type=int, default=150)
    ap.add_argument("--seeds", type=int, default=2)
    ap.add_argument("--corpus-seed", type=int, default=1)
    ap.add_argument("--parser", choices=("rules", "embed"), default="embed")
    ap.add_argument("--out", default=None, help="write the JSON here too")
    args = ap.parse_args(argv)
    t0 = time.perf_counter()
    res = evaluate(plural_truths(args.pairs, args.corpus_seed), args.seeds, args.parser,
                   ("simulated",))
    out: dict[str, Any] = {"pairs": args.pairs, "seeds": args.seeds,
                           "corpus_seed": args.corpus_seed, "parser": args.parser,
                           "source": "simulated", "sets_right": res["simulated"]["sets_right"]}
    out.update(fit(res["simulated"]["rows"]))
    out["runtime_s"] = round(time.perf_counter() - t0, 1)
    out["command"] = "python -m experiments.plural_calib " + " ".join(
        sys.argv[1:] if argv is None else argv)
    text = json.dumps(out, indent=1)
    print(text)
    if args.out:
        Path(args.out).write_text(text + "\n", encoding="utf-8")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
