"""Robustness sweeps: accuracy of ``g2tr`` and ``belief`` (on exactly G2TR's calls) as the event
localizer's outlier rate goes from 0 to 60% and as the chooser's accuracy drops from 0.95 to 0.5.

Each point draws the like-paper corpus's logs from the noise cards with one parameter changed
(outlier rate: ``base_err`` = x and the MH/MI/SC increments 0; chooser: ``choice_accuracy_ss`` =
``choice_accuracy_sc`` = x); the belief keeps the engine cards derived from the default noise
cards, so it does *not* know the noise changed. Seeds and jobs as Table 1 (``experiments.table1``,
one Dask job per scene and point; a rerun gives the same rows). Every row goes to
``experiments/results/sweeps_rows.csv``; ``sweeps.json``, ``sweeps.md``, ``sweep_outlier.png``
and ``sweep_chooser.png`` are made from it.

``python -m experiments.sweeps --pairs 155 --seeds 1 --corpus-seed 0``
"""

from __future__ import annotations

import argparse
import csv
import json
import sys
import time
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np

from experiments.table1 import RESULTS, scene_rows

__all__ = ["OUTLIER", "CHOOSER", "run_sweeps", "main"]

OUTLIER = (0.0, 0.1, 0.2, 0.3, 0.4, 0.5, 0.6)
CHOOSER = (0.95, 0.85, 0.75, 0.65, 0.5)
METHODS = ("g2tr", "belief")
FIELDS = ("sweep", "value", "scene", "query", "seed", "method", "right")


def noise_for(sweep: str, x: float) -> dict[str, dict[str, float]]:
    """The noise-card overrides of one sweep point."""
    if sweep == "outlier":
        return {"event_localizer": {"base_err": x, "mh_err": 0.0, "mi_err": 0.0, "sc_err": 0.0}}
    if sweep == "chooser":
        return {"vlm": {"choice_accuracy_ss": x, "choice_accuracy_sc": x}}
    raise ValueError(f"sweep: expected 'outlier' or 'chooser', got {sweep!r}")


def point_rows(truth: Any, ti: int, seeds: int, corpus_seed: int, sweep: str, x: float,
               cards: dict[str, Any]) -> list[dict[str, Any]]:
    """One job: the rows of one scene at one sweep point."""
    rows = scene_rows(truth, ti, seeds, corpus_seed, METHODS, cards, noise=noise_for(sweep, x))
    return [{"sweep": sweep, "value": x, **{k: r[k] for k in FIELDS[2:]}} for r in rows]


def _summary(rows: Sequence[dict[str, Any]]) -> dict[str, Any]:
    out: dict[str, Any] = {}
    for sweep, values in (("outlier", OUTLIER), ("chooser", CHOOSER)):
        out[sweep] = {}
        for m in METHODS:
            pts = []
            for x in values:
                sel = [r for r in rows if r["sweep"] == sweep and r["value"] == x and
                       r["method"] == m]
                if sel:
                    seeds = sorted({r["seed"] for r in sel})
                    acc = [100 * float(np.mean([r["right"] for r in sel if r["seed"] == s]))
                           for s in seeds]
                    pts.append({"value": x, "accuracy": round(float(np.mean(acc)), 2),
                                "n": len(sel)})
            out[sweep][m] = pts
    return out


def _plot(summary: dict[str, Any], sweep: str, xlabel: str, path: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(4.5, 3.4))
    for m, style in (("belief", "o-"), ("g2tr", "s--")):
        pts = summary[sweep][m]
        ax.plot([p["value"] for p in pts], [p["accuracy"] for p in pts], style, label=m)
    ax.set_xlabel(xlabel)
    ax.set_ylabel("accuracy, % (IoU >= 0.7)")
    ax.set_ylim(0, 100)
    ax.grid(alpha=0.3)
    ax.legend()
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def run_sweeps(pairs: int = 155, seeds: int = 1, corpus_seed: int = 0,
               scheduler: str | None = "local", workers: int = 2, write: bool = True,
               results: Path | None = None, progress: bool = True) -> dict[str, Any]:
    from experiments.calibrate import like_paper_truths
    from experiments.cluster import run_jobs
    from models.engine_cards import engine_cards

    t0 = time.perf_counter()
    truths = like_paper_truths(pairs, corpus_seed)
    cards = {"belief": engine_cards()}
    jobs = [(t, ti, seeds, corpus_seed, sweep, x, cards)
            for sweep, values in (("outlier", OUTLIER), ("chooser", CHOOSER))
            for x in values for ti, t in enumerate(truths)]
    rows = [r for c in run_jobs(point_rows, jobs, scheduler, workers=workers, desc="sweeps",
                                progress=progress) for r in c]
    res = results or RESULTS
    if write:
        res.mkdir(parents=True, exist_ok=True)
        with (res / "sweeps_rows.csv").open("w", newline="") as f:
            w = csv.DictWriter(f, fieldnames=FIELDS)
            w.writeheader()
            w.writerows(rows)
        with (res / "sweeps_rows.csv").open(newline="") as f:
            rows = [{**r, "value": float(r["value"]), "seed": int(r["seed"]),
                     "right": int(r["right"])} for r in csv.DictReader(f)]
    out = {"sweeps": _summary(rows), "pairs": pairs, "seeds": seeds,
           "corpus_seed": corpus_seed, "wall_s": round(time.perf_counter() - t0, 1),
           "command": f"python -m experiments.sweeps --pairs {pairs} --seeds {seeds} "
                      f"--corpus-seed {corpus_seed}"}
    if write:
        _plot(out["sweeps"], "outlier", "event localizer outlier rate", res / "sweep_outlier.png")
        _plot(out["sweeps"], "chooser", "chooser accuracy", res / "sweep_chooser.png")
        (res / "sweeps.json").write_text(json.dumps(out, indent=2) + "\n")
        lines = ["# Robustness sweeps", "", f"Command: `{out['command']}` ({out['wall_s']} s "
                 "wall). The belief keeps the cards derived from the default noise cards.", ""]
        for sweep, label in (("outlier", "outlier rate"), ("chooser", "chooser accuracy")):
            lines += [f"| {label} | " + " | ".join(f"{p['value']:g}"
                                                  for p in out["sweeps"][sweep]["g2tr"]) + " |",
                      "|---" * (1 + len(out["sweeps"][sweep]["g2tr"])) + "|"]
            for m in METHODS:
                lines.append(f"| {m} | " + " | ".join(f"{p['accuracy']:.1f}"
                                                      for p in out["sweeps"][sweep][m]) + " |")
            lines += ["", f"Plot: `experiments/results/sweep_{sweep}.png`.", ""]
        (res / "sweeps.md").write_text("\n".join(lines))
    return out


def main(argv: Sequence[str] | None = None) -> int:
    ap = argparse.ArgumentParser(prog="python -m experiments.sweeps", description=__doc__,
                                 formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--pairs", type=int, default=155)
    ap.add_argument("--seeds", type=int, default=1)
    ap.add_argument("--corpus-seed", type=int, default=0)
    ap.add_argument("--scheduler", default="local")
    ap.add_argument("--workers", type=int, default=2)
    ap.add_argument("--no-write", action="store_true")
    a = ap.parse_args(argv)
    out = run_sweeps(a.pairs, a.seeds, a.corpus_seed, a.scheduler, a.workers, not a.no_write)
    print(json.dumps(out["sweeps"], indent=2))
    return 0


if __name__ == "__main__":
    sys.exit(main())
