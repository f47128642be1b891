"""The paper's Table 1 on a generated corpus: our belief against G2TR and DTVG, same inputs.

Every method reads the same simulated observation log per (scene, query, seed): the calls the
G2TR pipeline makes, answered with the models' card noise, plus the dense detector stream and the
DTVG description call (``models.simulated``). G2TR and DTVG use the records their pipelines made;
the belief uses all of them. Nothing is rendered (the worlds are simulated; logs carry no pixels),
so the study runs in about a minute. Accuracy is the share of answers with IoU >= 0.7
(pixel-inclusive, as the authors' scorer) with the answer box, in percent, overall and per tag,
as the mean over seeds with its standard deviation across seeds (the paper's +-). For the belief
also the calibration of ``p`` (reliability bins and expected calibration error) and, for every
method, the model time a query (the latencies of the calls it used).

``python -m experiments.table1 --pairs 155 --seeds 3 --json`` (``g2tr experiment table1``) prints
the JSON and writes ``experiments/results/table1.json`` and ``table1.md``.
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

from g2tr_belief import Belief
from g2tr_belief.observations import ObservationLog

RESULTS = Path(__file__).resolve().parent / "results"
TAGS = ("SH", "MH", "SS", "SC", "CO", "PO", "SI", "MI")
METHODS = ("belief", "g2tr", "dtvg")

__all__ = ["run_table1", "main"]


def _jobs(truths: Sequence[Any], seeds: int) -> list[tuple[int, int, int]]:
    return [(ti, qi, s) for ti, t in enumerate(truths) for qi in range(len(t.queries))
            for s in range(seeds)]


def _run_job(truth: Any, ti: int, qi: int, s: int, parser: str,
             misspecification: float = 0.0) -> dict[str, Any]:
    from experiments.methods.g2tr import ground, ground_dtvg
    from g2tr_belief.geometry import box_iou_inclusive as iou_inclusive
    from models.engine_cards import engine_cards
    from models.oracle import video_info
    from models.simulated import SimulatedConfig, model_time_s, simulated_records

    rng = np.random.default_rng([ti, qi, s])
    recs = simulated_records(truth, qi, rng, config=SimulatedConfig(dense=True, dtvg=True))
    log = ObservationLog(video=video_info(truth, None), records=tuple(recs))
    q = truth.queries[qi]
    if parser == "embed":
        from models.parser import parse
    else:
        from g2tr_belief.query import parse_instruction as parse
    query = parse(q.instruction)
    out: dict[str, Any] = {"scene": ti, "query": qi, "seed": s, "tags": list(q.tags)}
    t0 = time.perf_counter()
    from g2tr_belief import BeliefParams
    from g2tr_belief.posterior import PosteriorParams

    params = BeliefParams(posterior=PosteriorParams(misspecification=misspecification))
    post = Belief.from_log(log, cards=engine_cards(), params=params).posterior(query)
    answers: dict[str, dict[str, Any]] = {"belief": post.to_dict()}
    out["belief_s"] = time.perf_counter() - t0
    answers["g2tr"] = ground(log, query)
    answers["dtvg"] = ground_dtvg(log, query)
    for m, a in answers.items():
        box = a.get("box")
        out[m] = {"right": bool(box is not None and iou_inclusive(box, q.answer_box) >= 0.7),
                  "p": float(a.get("p") or 0.0)}
    out["model_s"] = {"g2tr": model_time_s(recs), "dtvg": model_time_s(recs, ("dtvg",), ()),
                      "belief": model_time_s(recs, exclude=())}
    return out


def _summary(rows: Sequence[dict[str, Any]], seeds: int) -> dict[str, Any]:
    methods: dict[str, Any] = {}
    for m in METHODS:
        res: dict[str, Any] = {}
        for tag in ("overall", *TAGS):
            per_seed = []
            for s in range(seeds):
                sel = [r[m]["right"] for r in rows if r["seed"] == s and
                       (tag == "overall" or tag in r["tags"])]
                if sel:
                    per_seed.append(100.0 * float(np.mean(sel)))
            if per_seed:
                res[tag] = round(float(np.mean(per_seed)), 2)
                if tag == "overall":
                    res["overall_sd"] = round(float(np.std(per_seed)), 2)
        res["model_s_per_query"] = round(float(np.mean([r["model_s"][m] for r in rows])), 2)
        methods[m] = res
    p = np.array([r["belief"]["p"] for r in rows])
    ok = np.array([r["belief"]["right"] for r in rows], dtype=float)
    edges = np.linspace(0, 1, 11)
    bins = []
    ece = 0.0
    for lo, hi in zip(edges[:-1], edges[1:], strict=True):
        sel = (p >= lo) & ((p < hi) | (hi == 1.0))
        if sel.any():
            bins.append({"p_lo": round(lo, 1), "p_hi": round(hi, 1), "n": int(sel.sum()),
                         "mean_p": round(float(p[sel].mean()), 3),
                         "accuracy": round(float(ok[sel].mean()), 3)})
            ece += sel.mean() * abs(p[sel].mean() - ok[sel].mean())
    calib = {"ece": round(float(ece), 4), "bins": bins,
             "mean_p_right": round(float(p[ok == 1].mean()), 3) if ok.any() else None,
             "mean_p_wrong": round(float(p[ok == 0].mean()), 3) if (ok == 0).any() else None}
    return {"methods": methods, "calibration": {"belief": calib}, "n_answers": len(rows),
            "belief_ms_per_query_median": round(1000 * float(np.median(
                [r["belief_s"] for r in rows])), 1)}


def run_table1(pairs: int = 155, seeds: int = 3, scheduler: str | None = None,
               corpus_seed: int = 0, parser: str = "rules", write: bool = True,
               misspecification: float = 0.0) -> dict[str, Any]:
    """Run the study; see the module docstring. ``scheduler``: a dask scheduler address, or
    ``"local"`` for a local two-worker cluster (needs ``dask[distributed]``); in-process when
    ``None``."""
    from experiments.calibrate import like_paper_truths

    t0 = time.perf_counter()
    truths = like_paper_truths(pairs, corpus_seed)
    jobs = _jobs(truths, seeds)
    if scheduler is None:
        rows = [_run_job(truths[ti], ti, qi, s, parser, misspecification)
                for ti, qi, s in jobs]
    else:
        try:
            from dask.distributed import Client, LocalCluster
        except ImportError:
            raise ValueError("--scheduler needs dask[distributed] (pip install "
                             "'g2tr-belief[cluster]')") from None
        cluster = LocalCluster(n_workers=2, threads_per_worker=1) if scheduler == "local" \
            else None
        with Client(cluster if cluster is not None else scheduler) as client:
            futs = [client.submit(_run_job, truths[ti], ti, qi, s, parser, misspecification,
                                  pure=False)
                    for ti, qi, s in jobs]
            rows = client.gather(futs)
        if cluster is not None:
            cluster.close()
    out = _summary(rows, seeds)
    out.update({"pairs": pairs, "seeds": seeds, "corpus_seed": corpus_seed, "parser": parser,
                "paper": {"g2tr": {"overall": 70.10, "SH": 73.73, "MH": 64.28, "SS": 70.41,
                                   "SC": 70.17, "CO": 70.59, "PO": 69.44, "SI": 78.49,
                                   "MI": 64.87}, "dtvg": {"overall": 42.15},
                          "rtvg": {"overall": 44.81}},
                "wall_s": round(time.perf_counter() - t0, 1),
                "misspecification": misspecification,
                "command": f"python -m experiments.table1 --pairs {pairs} --seeds {seeds} "
                           f"--corpus-seed {corpus_seed} --parser {parser}"
                           + (f" --misspecification {misspecification}"
                              if misspecification else "")})
    if write:
        _write(out)
    return out


def _write(out: dict[str, Any]) -> None:
    RESULTS.mkdir(parents=True, exist_ok=True)
    (RESULTS / "table1.json").write_text(json.dumps(out, indent=2) + "\n")
    cols = ("overall", *TAGS)
    lines = ["# Table 1 on the generated like-paper corpus", "",
             f"Command: `{out['command']}` ({out['n_answers']} answers a method, "
             f"{out['wall_s']} s wall). Accuracy in percent (IoU >= 0.7), mean over "
             f"{out['seeds']} seeds (+- sd across seeds); model time is the simulated latency "
             "of the model calls each method used.", "",
             "| method | " + " | ".join(cols) + " | model s / query |",
             "|---" * (len(cols) + 2) + "|"]
    for m in METHODS:
        r = out["methods"][m]
        cells = [f"{r['overall']:.1f} +- {r['overall_sd']:.1f}"] + \
            [f"{r.get(t, float('nan')):.1f}" for t in TAGS]
        lines.append(f"| {m} | " + " | ".join(cells) + f" | {r['model_s_per_query']} |")
    pp = out["paper"]["g2tr"]
    lines.append("| G2TR (paper) | " + " | ".join(f"{pp[c]:.1f}" for c in cols) + " | 46.98 |")
    c = out["calibration"]["belief"]
    lines += ["", f"Belief calibration: ECE {c['ece']}, mean p of "
              f"right answers {c['mean_p_right']}, of wrong ones {c['mean_p_wrong']}. "
              f"Median belief time a query: {out['belief_ms_per_query_median']} ms.", "",
              "| p bin | n | mean p | accuracy |", "|---|---|---|---|"]
    for b in c["bins"]:
        lines.append(f"| {b['p_lo']:.1f}-{b['p_hi']:.1f} | {b['n']} | {b['mean_p']} | "
                     f"{b['accuracy']} |")
    (RESULTS / "table1.md").write_text("\n".join(lines) + "\n")


def main(argv: Sequence[str] | None = None) -> int:
    ap = argparse.ArgumentParser(prog="python -m experiments.table1", description=__doc__)
    ap.add_argument("--pairs", type=int, default=155)
    ap.add_argument("--seeds", type=int, default=3)
    ap.add_argument("--corpus-seed", type=int, default=0)
    ap.add_argument("--parser", choices=("rules", "embed"), default="rules")
    ap.add_argument("--scheduler")
    ap.add_argument("--misspecification", type=float, default=0.0,
                    help="PosteriorParams.misspecification: mass for 'the evidence models are "
                         "wrong' (calibration of p)")
    ap.add_argument("--no-write", action="store_true")
    ap.add_argument("--json", action="store_true")
    a = ap.parse_args(argv)
    out = run_table1(a.pairs, a.seeds, a.scheduler, a.corpus_seed, a.parser, not a.no_write,
                     a.misspecification)
    print(json.dumps(out) if a.json else json.dumps(out["methods"], indent=2))
    return 0


if __name__ == "__main__":
    sys.exit(main())
