"""The belief asking for model calls on demand, against G2TR and the full belief.

On the like-paper corpus of :mod:`experiments.table1` (same scenes, queries and seeds), ``g2tr``
and ``belief`` (Table 1's ``belief+dense``: G2TR's calls and the detector stream) answer from
the simulated pipeline's log (``table1.scene_rows``: the same rows as Table 1), and ``belief-adaptive`` runs the query loop of :mod:`g2tr_belief.active` with the
simulated models answering on demand (:class:`models.ondemand.SimulatedAsker`, its own seeded
generator per query): the detector stream first, then the question of largest expected gain per
second until the MAP ``p`` reaches the threshold or the budget is spent. Accuracy is the share
of answers with IoU >= 0.7 (pixel-inclusive), percent; model seconds are the latencies of the
calls each method used, mean per query. The sweep runs the loop at several budgets; the point
"at g2tr's budget" uses G2TR's measured model seconds per query as the budget.

``python -m experiments.adaptive --pairs 155 --seeds 3`` (about 15 min on 2 shared cores) writes
``experiments/results/adaptive.json``, ``adaptive.md`` and ``adaptive.png`` (accuracy against
model seconds per query).
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from collections.abc import Sequence
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path
from typing import Any

import numpy as np

RESULTS = Path(__file__).resolve().parent / "results"
#: (threshold, budget s) of the sweep; ``None`` budget: G2TR's measured model s per query.
SWEEP: tuple[tuple[float, float | None], ...] = (
    (0.9, 6.0), (0.9, 10.0), (0.9, 17.0), (0.9, None), (0.95, None))
#: The Table 1 row ``belief-adaptive``: ``experiments.methods.adaptive.DEFAULT`` (threshold 0.9,
#: budget 17 s).
ROW = (0.9, 17.0)

__all__ = ["run_adaptive", "adaptive_job", "main", "SWEEP", "ROW"]


def adaptive_job(truth: Any, ti: int, qi: int, s: int, threshold: float,
                 budget_s: float, query: Any = None, noise_cards: Any = None) -> dict[str, Any]:
    """One query of the loop with the simulated models on demand: right, box, p, model s,
    calls. ``query``: the parsed instruction (the rule parser's by default); ``noise_cards``:
    the models' noise cards (``models/cards`` by default)."""
    from experiments.methods.adaptive import ground_on_demand
    from g2tr_belief.active import AdaptiveParams
    from g2tr_belief.geometry import box_iou_inclusive
    from g2tr_belief.query import parse_instruction

    q = truth.queries[qi]
    query = parse_instruction(q.instruction) if query is None else query
    res = ground_on_demand(truth, qi, np.random.default_rng([ti, qi, s, 1]), query,
                           AdaptiveParams(threshold=threshold, budget_s=budget_s), noise_cards)
    box = res.posterior.box
    return {"right": bool(box is not None and box_iou_inclusive(box, q.answer_box) >= 0.7),
            "box": None if box is None else [float(x) for x in box],
            "p": res.posterior.p, "model_s": res.model_s, "n_calls": len(res.calls),
            "kinds": [type(c.question).__name__ for c in res.calls]}


def _table_job(args: tuple[Any, int, int]) -> list[dict[str, Any]]:
    """Table 1's rows of one scene for ``g2tr`` and ``belief+dense`` (the belief over G2TR's
    calls and the detector stream), ``seeds`` runs a query (``table1.scene_rows``)."""
    from experiments.table1 import scene_rows
    from models.engine_cards import engine_cards

    truth, ti, seeds = args
    return scene_rows(truth, ti, seeds, 0, ("g2tr", "belief+dense"),
                      {"belief+dense": engine_cards()})


def _adaptive_star(args: tuple[Any, int, int, int, float, float]) -> dict[str, Any]:
    return adaptive_job(*args)


def _acc(rows: Sequence[dict[str, Any]], seeds: Sequence[int]) -> tuple[float, float]:
    per = [100.0 * float(np.mean([r["right"] for r in rows if r["seed"] == s])) for s in seeds]
    return round(float(np.mean(per)), 2), round(float(np.std(per)), 2)


def run_adaptive(pairs: int = 155, seeds: int = 3, corpus_seed: int = 0, workers: int = 2,
                 write: bool = True) -> dict[str, Any]:
    """Run the study; see the module docstring."""
    from experiments.calibrate import like_paper_truths

    t0 = time.perf_counter()
    truths = like_paper_truths(pairs, corpus_seed)
    jobs = [(truths[ti], ti, qi, s) for ti, t in enumerate(truths)
            for qi in range(len(t.queries)) for s in range(seeds)]
    with ProcessPoolExecutor(max_workers=workers) as ex:
        base = [r for rows in ex.map(_table_job, [(t, ti, seeds) for ti, t in enumerate(truths)])
                for r in rows]
        out: dict[str, Any] = {"methods": {}}
        sd = list(range(seeds))
        for m, name in (("g2tr", "g2tr"), ("belief+dense", "belief")):
            rows = [{"seed": r["seed"], "right": bool(r["right"])} for r in base
                    if r["method"] == m]
            acc, acc_sd = _acc(rows, sd)
            out["methods"][name] = {"overall": acc, "overall_sd": acc_sd, "model_s_per_query":
                                    round(float(np.mean([r["model_s"] for r in base
                                                         if r["method"] == m])), 2)}
        g2tr_s = out["methods"]["g2tr"]["model_s_per_query"]
        sweep = []
        for th, bud in SWEEP:
            b = g2tr_s if bud is None else bud
            rows = list(ex.map(_adaptive_star, [(*j, th, b) for j in jobs], chunksize=8))
            for r, j in zip(rows, jobs, strict=True):
                r["seed"] = j[3]
            acc, acc_sd = _acc(rows, sd)
            kinds: dict[str, float] = {}
            for r in rows:
                for k in r["kinds"]:
                    kinds[k] = kinds.get(k, 0.0) + 1.0 / len(rows)
            sweep.append({"threshold": th, "budget_s": b, "at_g2tr_budget": bud is None,
                          "overall": acc, "overall_sd": acc_sd,
                          "model_s_per_query": round(float(np.mean([r["model_s"]
                                                                    for r in rows])), 2),
                          "calls_per_query": {k: round(v, 2) for k, v in sorted(kinds.items())}})
    row = next(x for x in sweep if (x["threshold"], x["budget_s"]) == ROW)
    out["methods"]["belief-adaptive"] = {k: row[k] for k in ("overall", "overall_sd",
                                                             "model_s_per_query")}
    out["methods"]["belief-adaptive"].update({"threshold": ROW[0], "budget_s": ROW[1]})
    top = next(x for x in sweep if x["at_g2tr_budget"] and x["threshold"] == 0.95)
    bel = out["methods"]["belief"]["overall"]
    out["sweep"] = sweep
    out["checks"] = {
        "row_within_1_point_of_belief": row["overall"] >= bel - 1.0,
        "row_model_s_share_of_g2tr": round(row["model_s_per_query"] / g2tr_s, 3),
        "at_g2tr_budget_minus_belief": round(top["overall"] - bel, 2)}
    out.update({"pairs": pairs, "seeds": seeds, "corpus_seed": corpus_seed,
                "n_answers": len(jobs), "wall_s": round(time.perf_counter() - t0, 1),
                "command": f"python -m experiments.adaptive --pairs {pairs} --seeds {seeds} "
                           f"--corpus-seed {corpus_seed}"})
    if write:
        _write(out)
    return out


def _write(out: dict[str, Any]) -> None:
    RESULTS.mkdir(parents=True, exist_ok=True)
    (RESULTS / "adaptive.json").write_text(json.dumps(out, indent=2) + "\n")
    m = out["methods"]
    lines = ["# Model calls on demand (belief-adaptive) on the like-paper corpus", "",
             f"Command: `{out['command']}` ({out['n_answers']} answers a method, "
             f"{out['wall_s']} s wall). Accuracy in percent (IoU >= 0.7), mean over "
             f"{out['seeds']} seeds (+- sd across seeds); model s: simulated latency of the calls "
             "each method used, mean per query. `g2tr` and `belief` (Table 1's `belief+dense`) "
             "read the simulated pipeline's log (as Table 1); `belief-adaptive` asks the simulated models on demand.",
             "", "| method | overall | model s / query |", "|---|---|---|"]
    for k in ("g2tr", "belief", "belief-adaptive"):
        lines.append(f"| {k} | {m[k]['overall']:.1f} +- {m[k]['overall_sd']:.1f} | "
                     f"{m[k]['model_s_per_query']} |")
    lines += ["", f"`belief-adaptive`: threshold {ROW[0]}, budget {ROW[1]} s.", "",
              "| threshold | budget s | overall | model s / query | calls per query |",
              "|---|---|---|---|---|"]
    for x in out["sweep"]:
        calls = ", ".join(f"{k} {v}" for k, v in x["calls_per_query"].items())
        tag = " (g2tr's)" if x["at_g2tr_budget"] else ""
        lines.append(f"| {x['threshold']} | {x['budget_s']}{tag} | {x['overall']:.1f} +- "
                     f"{x['overall_sd']:.1f} | {x['model_s_per_query']} | {calls} |")
    c = out["checks"]
    lines += ["", f"Checks: within 1 point of belief: {c['row_within_1_point_of_belief']}; "
              f"model s share of g2tr's: {c['row_model_s_share_of_g2tr']}; at g2tr's budget "
              f"(threshold 0.95) minus belief: {c['at_g2tr_budget_minus_belief']} points."]
    (RESULTS / "adaptive.md").write_text("\n".join(lines) + "\n")
    _plot(out, RESULTS / "adaptive.png")


def _plot(out: dict[str, Any], path: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(6, 4))
    for th, mk in ((0.9, "o-"), (0.95, "s")):
        pts = sorted((x["model_s_per_query"], x["overall"]) for x in out["sweep"]
                     if x["threshold"] == th)
        if pts:
            ax.plot(*zip(*pts, strict=True), mk, label=f"belief-adaptive (threshold {th})")
    for k, mk in (("g2tr", "^"), ("belief", "D")):
        r = out["methods"][k]
        ax.plot([r["model_s_per_query"]], [r["overall"]], mk, ms=9, label=k)
    ax.set_xlabel("model seconds per query")
    ax.set_ylabel("accuracy, % (IoU >= 0.7)")
    ax.set_title("Accuracy vs model time (like-paper corpus, simulated models)")
    ax.grid(alpha=0.3)
    ax.legend(fontsize=8)
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)


def main(argv: Sequence[str] | None = None) -> int:
    ap = argparse.ArgumentParser(prog="python -m experiments.adaptive", description=__doc__)
    ap.add_argument("--pairs", type=int, default=155)
    ap.add_argument("--seeds", type=int, default=3)
    ap.add_argument("--corpus-seed", type=int, default=0)
    ap.add_argument("--workers", type=int, default=2)
    ap.add_argument("--no-write", action="store_true")
    a = ap.parse_args(argv)
    out = run_adaptive(a.pairs, a.seeds, a.corpus_seed, a.workers, not a.no_write)
    print(json.dumps({"methods": out["methods"], "checks": out["checks"]}, indent=2))
    return 0


if __name__ == "__main__":
    sys.exit(main())
