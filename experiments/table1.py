"""The paper's Table 1 on a generated corpus, like for like: every method on the same simulated
logs, the belief with and without more input than G2TR, with fitted and with wrong cards, and
the calibration of every confidence measured on a corpus it was not fitted on.

Every method reads the same simulated observation log per (scene, query, seed) of the like-paper
corpus (``models.simulated``: the calls the G2TR pipeline makes, the dense detector stream, the
DTVG call and RTVG's conversation, each drawn from its noise card). What each row sees:

- ``belief``: exactly the calls G2TR makes (no dense stream, no DTVG/RTVG call); engine cards
  derived from the noise cards (``models.engine_cards``).
- ``belief+dense``: the same plus the dense Grounding-DINO stream.
- ``belief-fitted``: as ``belief``, with engine cards fitted by maximum likelihood on labelled
  runs of *another* corpus seed (``experiments.fit_cards``).
- ``belief-misspecified``: as ``belief``, with the derived cards made wrong: every sigma doubled,
  every accuracy 0.1 lower, every outlier rate doubled (capped at 0.95).
- ``belief-adaptive``: the query loop of ``g2tr_belief.active`` over the simulated models
  answering on demand (``models.ondemand.SimulatedAsker``, its own generator per query, seeded
  ``[scene, query, seed, 1]`` as in ``experiments.adaptive``): the detector stream first, then
  the call of largest expected gain per second, until the MAP ``p`` reaches the threshold
  (0.9) or the budget (17 model s, 40 % of G2TR's 42.5 s) is spent
  (``experiments.methods.adaptive.DEFAULT``, ``experiments.adaptive.ROW``);
  its model seconds are the calls it made. The budget sweep (accuracy against model seconds as
  the budget grows) is ``experiments.adaptive``'s; ``table1_model_time.png`` puts it beside every
  row of this table.
- ``g2tr``, ``dtvg``, ``rtvg``: the paper's three (``experiments.methods.g2tr``).
- ``bytetrack``, ``norfair``: G2TR's grounding, propagated to the current frame by supervision's
  ByteTrack / norfair on the dense stream instead of SAM 2 and the re-prompt
  (``experiments.methods.propagate``).

Accuracy is the share of answers with IoU >= 0.7 (pixel-inclusive, the authors' scorer), percent,
overall and per tag, mean over seeds (+- sd across seeds). Calibration (belief rows, the only ones
with a confidence; the baselines act on one answer with p = 1): ECE (10 equal-width bins), Brier,
NLL, a reliability diagram, raw and after a temperature ``p' = sigmoid(logit(p) / T)`` fitted (NLL)
on the fit corpus seed and applied to the reported one; ``calibration.NAME.ece`` is the latter.

The jobs (one per scene of each corpus) run on a Dask ``LocalCluster`` by default
(``--scheduler ADDRESS`` for a running one, ``--scheduler inprocess`` for none). Every job seeds
``numpy.random.default_rng([scene, query, seed])``: a rerun gives the same rows. Every row goes to
``experiments/results/table1_rows.csv`` (one per corpus seed, scene, query, method and seed); the
tables, the JSON and the plot are made from that file (``--from-rows`` remakes them without
rerunning).

``python -m experiments.table1 --pairs 155 --seeds 3 --corpus-seed 0 --fit-seed 1 --json``
(``g2tr experiment table1``) writes ``experiments/results/table1.{json,md}``,
``table1_rows.csv``, ``table1_reliability.png``, ``table1_model_time.png`` and
``fitted_cards_seed{FIT}.json`` (``--results DIR`` writes them there instead).
"""

from __future__ import annotations

import argparse
import csv
import json
import math
import sys
import time
from collections.abc import Sequence
from dataclasses import fields, replace
from pathlib import Path
from typing import Any

import numpy as np

RESULTS = Path(__file__).resolve().parent / "results"
TAGS = ("SH", "MH", "SS", "SC", "CO", "PO", "SI", "MI")
BELIEFS = ("belief", "belief+dense", "belief-fitted", "belief-misspecified")
#: The belief asking the simulated models on demand (experiments.adaptive's ROW: threshold and
#: budget); it reads no recorded log, so it has no record filter of its own.
ADAPTIVE = ("belief-adaptive",)
BASELINES = ("g2tr", "dtvg", "rtvg", "bytetrack", "norfair")
METHODS = BELIEFS + ADAPTIVE + BASELINES
#: Which records each belief row reads: the G2TR calls, or those plus the dense stream.
DENSE = {"belief": False, "belief+dense": True, "belief-fitted": False,
         "belief-misspecified": False}
PAPER = {"g2tr": {"overall": 70.10, "SH": 73.73, "MH": 64.28, "SS": 70.41, "SC": 70.17,
                  "CO": 70.59, "PO": 69.44, "SI": 78.49, "MI": 64.87},
         "dtvg": {"overall": 42.15}, "rtvg": {"overall": 44.81}}
#: The steps each method's model time counts (``None``: every G2TR call).
_PROPAGATE_STEPS = ("parse", "event", "class", "ground", "choose", "dense")
ROW_FIELDS = ("corpus_seed", "scene", "query", "seed", "method", "tags", "right", "p", "iou",
              "model_s", "time_s")

__all__ = ["run_table1", "misspecified", "summarize", "read_rows", "main", "METHODS"]


def misspecified(cards: Any) -> Any:
    """``cards`` made wrong: every sigma doubled, every accuracy 0.1 lower (floor 0.05), every
    outlier rate doubled (cap 0.95)."""
    def bend(sec: Any) -> Any:
        kw: dict[str, Any] = {}
        for f in fields(sec):
            v = getattr(sec, f.name)
            if "sigma" in f.name:
                kw[f.name] = 2.0 * v
            elif f.name.endswith("accuracy"):
                kw[f.name] = max(0.05, v - 0.1)
            elif "outlier" in f.name:
                kw[f.name] = min(0.95, 2.0 * v)
        return replace(sec, **kw)
    return replace(cards, event_time=bend(cards.event_time), choice=bend(cards.choice),
                   class_=bend(cards.class_), detector=bend(cards.detector),
                   occluder=bend(cards.occluder))


def _answers(log: Any, recs: Sequence[Any], query: Any, methods: Sequence[str],
             cards: dict[str, Any]) -> dict[str, tuple[dict[str, Any], float]]:
    from experiments.methods.g2tr import NOT_PIPELINE
    from experiments.registry import get_method
    from g2tr_belief import Belief
    from g2tr_belief.observations import ObservationLog

    out: dict[str, tuple[dict[str, Any], float]] = {}
    for m in methods:
        t0 = time.perf_counter()
        if m in BELIEFS:
            drop = set(NOT_PIPELINE) - ({"dense"} if DENSE[m] else set())
            sub = ObservationLog(video=log.video, records=tuple(
                r for r in recs if r.extra.get("step") not in drop))
            a = Belief.from_log(sub, cards=cards[m]).posterior(query).to_dict()
        else:
            a = get_method(m)(log, query, None)
        out[m] = (a, time.perf_counter() - t0)
    return out


def _adaptive_answer(truth: Any, ti: int, qi: int, s: int, query: Any, noise_cards: Any
                     ) -> tuple[dict[str, Any], float]:
    """``belief-adaptive``'s answer (``box``, ``p``, ``model_s``) and its wall time, s: the
    loop at ``experiments.methods.adaptive.DEFAULT``, its generator seeded ``[scene, query,
    seed, 1]`` (as ``experiments.adaptive``'s)."""
    from experiments.methods.adaptive import DEFAULT, ground_on_demand

    t0 = time.perf_counter()
    res = ground_on_demand(truth, qi, np.random.default_rng([ti, qi, s, 1]), query, DEFAULT,
                           noise_cards)
    box = res.posterior.box
    return ({"box": None if box is None else [float(x) for x in box], "p": res.posterior.p,
             "model_s": res.model_s}, time.perf_counter() - t0)


def _model_s(recs: Sequence[Any], m: str) -> float:
    from models.simulated import model_time_s

    if m in ("g2tr", "belief", "belief-fitted", "belief-misspecified"):
        return model_time_s(recs)
    if m == "belief+dense":
        return model_time_s(recs, exclude=("dtvg", "rtvg", "rtvg_describe", "rtvg_validate"))
    if m == "dtvg":
        return model_time_s(recs, ("dtvg",), ())
    if m == "rtvg":
        return model_time_s(recs, ("rtvg", "rtvg_describe", "rtvg_validate"), ())
    return model_time_s(recs, _PROPAGATE_STEPS, ())


def scene_rows(truth: Any, ti: int, seeds: int, corpus_seed: int, methods: Sequence[str],
               cards: dict[str, Any], parser: str = "rules",
               noise: dict[str, dict[str, float]] | None = None) -> list[dict[str, Any]]:
    """The rows of every query of one scene, ``seeds`` runs each (one job). ``noise``: overrides
    of the noise cards the logs are drawn with (the sweeps)."""
    from g2tr_belief.geometry import box_iou_inclusive
    from g2tr_belief.observations import ObservationLog
    from models.cards import load_cards
    from models.oracle import video_info
    from models.simulated import SimulatedConfig, simulated_records

    if parser == "embed":
        from models.parser import parse
    else:
        from g2tr_belief.query import parse_instruction as parse
    noise_cards = load_cards(overrides=noise) if noise else None
    cfg = SimulatedConfig(dense=True, dtvg=True, rtvg=True)
    rows = []
    logged = [m for m in methods if m not in ADAPTIVE]
    for qi, q in enumerate(truth.queries):
        query = parse(q.instruction)
        for s in range(seeds):
            rng = np.random.default_rng([ti, qi, s])
            recs = simulated_records(truth, qi, rng, cards=noise_cards, config=cfg)
            log = ObservationLog(video=video_info(truth, None), records=tuple(recs))
            answers = _answers(log, recs, query, logged, cards)
            if "belief-adaptive" in methods:
                answers["belief-adaptive"] = _adaptive_answer(truth, ti, qi, s, query,
                                                              noise_cards)
            for m, (a, dt) in answers.items():
                box = a.get("box")
                iou = 0.0 if box is None else float(box_iou_inclusive(box, q.answer_box))
                rows.append({"corpus_seed": corpus_seed, "scene": ti, "query": qi, "seed": s,
                             "method": m, "tags": " ".join(q.tags), "right": int(iou >= 0.7),
                             "p": round(float(a.get("p") or 0.0), 6), "iou": round(iou, 4),
                             "model_s": round(float(a["model_s"]) if m in ADAPTIVE
                                              else _model_s(recs, m), 3),
                             "time_s": round(dt, 4)})
    return rows


def write_rows(rows: Sequence[dict[str, Any]], path: Path) -> None:
    path.parent.mkdir(parents=True, exist_ok=True)
    with path.open("w", newline="") as f:
        w = csv.DictWriter(f, fieldnames=ROW_FIELDS)
        w.writeheader()
        for r in sorted(rows, key=lambda r: (r["corpus_seed"], r["scene"], r["query"],
                                             r["seed"], METHODS.index(r["method"])
                                             if r["method"] in METHODS else 99, r["method"])):
            w.writerow({k: r[k] for k in ROW_FIELDS})


def read_rows(path: Path) -> list[dict[str, Any]]:
    """The rows of a results CSV, typed."""
    out = []
    with path.open(newline="") as f:
        for i, r in enumerate(csv.DictReader(f), start=2):
            try:
                out.append({"corpus_seed": int(r["corpus_seed"]), "scene": int(r["scene"]),
                            "query": int(r["query"]), "seed": int(r["seed"]),
                            "method": r["method"], "tags": r["tags"].split(),
                            "right": int(r["right"]), "p": float(r["p"]),
                            "iou": float(r["iou"]), "model_s": float(r["model_s"]),
                            "time_s": float(r["time_s"])})
            except (KeyError, ValueError) as e:
                raise ValueError(f"{path}: line {i}: {e}") from None
    return out


def accuracy(rows: Sequence[dict[str, Any]], method: str) -> dict[str, float]:
    """Accuracy of ``method`` overall and per tag: mean over seeds of the percent right, and the
    overall's sd across seeds."""
    sel = [r for r in rows if r["method"] == method]
    seeds = sorted({r["seed"] for r in sel})
    res: dict[str, float] = {}
    for tag in ("overall", *TAGS):
        per_seed = []
        for s in seeds:
            ok = [r["right"] for r in sel if r["seed"] == s and
                  (tag == "overall" or tag in r["tags"])]
            if ok:
                per_seed.append(100.0 * float(np.mean(ok)))
        if per_seed:
            res[tag] = round(float(np.mean(per_seed)), 2)
            if tag == "overall":
                res["overall_sd"] = round(float(np.std(per_seed)), 2)
    if sel:
        res["model_s_per_query"] = round(float(np.mean([r["model_s"] for r in sel])), 2)
        res["ms_per_query_median"] = round(1000 * float(np.median([r["time_s"] for r in sel])), 2)
    return res


def _clip(p: np.ndarray) -> np.ndarray:
    return np.clip(p, 1e-6, 1 - 1e-6)


def scaled(p: np.ndarray, temperature: float) -> np.ndarray:
    """``sigmoid(logit(p) / T)``."""
    q = _clip(np.asarray(p, dtype=float))
    return 1.0 / (1.0 + np.exp(-np.log(q / (1 - q)) / temperature))


def fit_temperature(p: np.ndarray, ok: np.ndarray) -> float:
    """The temperature minimising the NLL of ``ok`` under ``scaled(p, T)``."""
    from scipy.optimize import minimize_scalar

    def nll(lt: float) -> float:
        q = _clip(scaled(p, math.exp(lt)))
        return float(-np.mean(ok * np.log(q) + (1 - ok) * np.log(1 - q)))
    return float(math.exp(minimize_scalar(nll, bounds=(-3.0, 3.0), method="bounded").x))


def platt(p: np.ndarray, a: float, b: float) -> np.ndarray:
    """``sigmoid(a logit(p) + b)``: a temperature (``1 / a``) and a bias on the log-odds."""
    from scipy.special import expit

    q = _clip(np.asarray(p, dtype=float))
    return expit(a * np.log(q / (1 - q)) + b)  # type: ignore[no-any-return]


def fit_platt(p: np.ndarray, ok: np.ndarray) -> tuple[float, float]:
    """The ``(a, b)`` minimising the NLL of ``ok`` under ``platt(p, a, b)`` (Platt scaling)."""
    from scipy.optimize import minimize

    def nll(ab: np.ndarray) -> float:
        q = _clip(platt(p, float(ab[0]), float(ab[1])))
        return float(-np.mean(ok * np.log(q) + (1 - ok) * np.log(1 - q)))
    res = minimize(nll, np.array([1.0, 0.0]), method="Nelder-Mead",
                   options={"xatol": 1e-6, "fatol": 1e-9, "maxiter": 2000})
    return float(res.x[0]), float(res.x[1])


def calibration(p: np.ndarray, ok: np.ndarray) -> dict[str, Any]:
    """ECE (10 equal-width bins), Brier, NLL, reliability bins, mean p of right/wrong answers."""
    from experiments.reliability import ece as _ece
    from experiments.reliability import reliability_bins

    p, ok = np.asarray(p, dtype=float), np.asarray(ok, dtype=float)
    bins, ece = reliability_bins(p, ok), _ece(p, ok)
    q = _clip(p)
    return {"ece": round(float(ece), 4), "brier": round(float(np.mean((p - ok) ** 2)), 4),
            "nll": round(float(-np.mean(ok * np.log(q) + (1 - ok) * np.log(1 - q))), 4),
            "bins": bins,
            "mean_p_right": round(float(p[ok == 1].mean()), 3) if ok.any() else None,
            "mean_p_wrong": round(float(p[ok == 0].mean()), 3) if (ok == 0).any() else None}


def _arrays(rows: Sequence[dict[str, Any]], m: str, corpus_seed: int
            ) -> tuple[np.ndarray, np.ndarray]:
    sel = [r for r in rows if r["method"] == m and r["corpus_seed"] == corpus_seed]
    return (np.array([r["p"] for r in sel], dtype=float),
            np.array([r["right"] for r in sel], dtype=float))


def summarize(rows: Sequence[dict[str, Any]], corpus_seed: int, fit_seed: int | None
              ) -> dict[str, Any]:
    """Table, calibration and temperatures from the rows (see the module docstring)."""
    rep = [r for r in rows if r["corpus_seed"] == corpus_seed]
    present = [m for m in METHODS if any(r["method"] == m for r in rep)]
    methods = {m: accuracy(rep, m) for m in present}
    calib: dict[str, Any] = {}
    for m in present:
        if m not in BELIEFS + ADAPTIVE:
            continue
        p, ok = _arrays(rows, m, corpus_seed)
        raw = calibration(p, ok)
        c: dict[str, Any] = {"raw": {k: raw[k] for k in ("ece", "brier", "nll")}}
        fp, fok = _arrays(rows, m, fit_seed) if fit_seed is not None else (np.zeros(0),) * 2
        if len(fp):
            temp = fit_temperature(fp, fok)
            c.update(calibration(scaled(p, temp), ok))
            c.update({"temperature": round(temp, 4), "fitted_on": f"corpus seed {fit_seed}",
                      "in_sample": False})
            a, b = fit_platt(fp, fok)
            pl = calibration(platt(p, a, b), ok)
            c["platt"] = {"a": round(a, 4), "b": round(b, 4),
                          **{k: pl[k] for k in ("ece", "brier", "nll")}}
        else:
            c.update(raw)
            c.update({"temperature": 1.0, "fitted_on": None, "in_sample": False})
        calib[m] = c
    return {"methods": methods, "calibration": calib,
            "n_answers": len([r for r in rep if r["method"] == present[0]]) if present else 0}


def reliability_plot(rows: Sequence[dict[str, Any]], summary: dict[str, Any], corpus_seed: int,
                     path: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    names = list(summary["calibration"])
    fig, axes = plt.subplots(1, max(1, len(names)), figsize=(3.6 * max(1, len(names)), 3.6),
                             squeeze=False)
    for ax, m in zip(axes[0], names, strict=False):
        p, ok = _arrays(rows, m, corpus_seed)
        c = summary["calibration"][m]
        for label, q, style in (("raw", p, "o--"),
                                (f"T = {c['temperature']:.2f}", scaled(p, c["temperature"]),
                                 "s-")):
            b = calibration(q, ok)["bins"]
            ax.plot([x["mean_p"] for x in b], [x["accuracy"] for x in b], style, label=label)
        ax.plot([0, 1], [0, 1], color="grey", lw=0.8)
        ax.set_title(f"{m}\nECE {c['raw']['ece']:.3f} -> {c['ece']:.3f}", fontsize=9)
        ax.set_xlabel("p")
        ax.set_ylabel("accuracy")
        ax.legend(fontsize=7)
    fig.suptitle(f"Reliability, corpus seed {corpus_seed} (T fitted on "
                 f"{summary['calibration'][names[0]]['fitted_on'] if names else '-'})",
                 fontsize=9)
    fig.tight_layout()
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=110)
    plt.close(fig)


def belief_cards(fitted: Any) -> dict[str, Any]:
    from models.engine_cards import engine_cards

    derived = engine_cards()
    return {"belief": derived, "belief+dense": derived, "belief-fitted": fitted,
            "belief-misspecified": misspecified(derived)}


def run_table1(pairs: int = 155, seeds: int = 3, scheduler: str | None = "local",
               corpus_seed: int = 0, parser: str = "rules", write: bool = True,
               fit_seed: int = 1, methods: Sequence[str] = METHODS, workers: int = 2,
               progress: bool = True, results: Path | None = None) -> dict[str, Any]:
    """Run the study; see the module docstring. ``scheduler``: ``"local"`` (a ``LocalCluster``),
    a scheduler address, or ``None`` / ``"inprocess"``."""
    from experiments.calibrate import like_paper_truths
    from experiments.cluster import run_jobs
    from experiments.fit_cards import fit_corpus

    if fit_seed == corpus_seed:
        raise ValueError(f"fit_seed: must differ from corpus_seed ({corpus_seed}): cards and "
                         f"temperatures are fitted on another corpus than the one reported")
    for m in methods:
        if m not in METHODS:
            raise ValueError(f"methods: unknown {m!r} (known: {', '.join(METHODS)})")
    t0 = time.perf_counter()
    fitted, fit_report = fit_corpus(pairs, seeds, fit_seed)
    cards = belief_cards(fitted)
    t_fit = time.perf_counter() - t0
    report_truths = like_paper_truths(pairs, corpus_seed)
    fit_truths = like_paper_truths(pairs, fit_seed)
    beliefs = [m for m in methods if m in BELIEFS]
    jobs = [(t, ti, seeds, corpus_seed, tuple(methods), cards, parser)
            for ti, t in enumerate(report_truths)]
    jobs += [(t, ti, seeds, fit_seed, tuple(beliefs), cards, parser)
             for ti, t in enumerate(fit_truths)] if beliefs else []
    chunks = run_jobs(scene_rows, jobs, scheduler, workers=workers, desc="table1",
                      progress=progress)
    rows = [r for c in chunks for r in c]
    res = results or RESULTS
    if write:
        write_rows(rows, res / "table1_rows.csv")
        rows = read_rows(res / "table1_rows.csv")  # every figure from the file
        (res / f"fitted_cards_seed{fit_seed}.json").write_text(
            json.dumps(fit_report["card"], indent=2) + "\n")
    else:
        rows = [{**r, "tags": r["tags"].split()} for r in rows]
    out = summarize(rows, corpus_seed, fit_seed)
    cmd = (f"python -m experiments.table1 --pairs {pairs} --seeds {seeds} --corpus-seed "
           f"{corpus_seed} --fit-seed {fit_seed} --parser {parser}")
    out.update({"pairs": pairs, "seeds": seeds, "corpus_seed": corpus_seed,
                "fit_seed": fit_seed, "parser": parser, "paper": PAPER,
                "fitted_cards": {"file": f"experiments/results/fitted_cards_seed{fit_seed}.json",
                                 "estimates": fit_report["estimates"],
                                 "fit_s": round(t_fit, 1)},
                "scheduler": scheduler or "inprocess",
                "wall_s": round(time.perf_counter() - t0, 1), "command": cmd})
    if write:
        reliability_plot(rows, out, corpus_seed, res / "table1_reliability.png")
        model_time_plot(out, res / "table1_model_time.png")
        _write(out, res)
    return out


def model_time_plot(out: dict[str, Any], path: Path,
                    adaptive_json: Path | None = None) -> None:
    """Accuracy against model seconds per query: every row of the table, and the adaptive
    belief's budget sweep from ``experiments.adaptive``'s JSON when it was run on the same corpus
    (pairs, seeds, corpus seed), labelled with its command."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(6.4, 4.2))
    src = adaptive_json or RESULTS / "adaptive.json"
    sweep_note = "no budget sweep on this corpus"
    if src.exists():
        ad = json.loads(src.read_text())
        if (ad.get("pairs"), ad.get("seeds"), ad.get("corpus_seed")) == \
                (out["pairs"], out["seeds"], out["corpus_seed"]):
            pts = sorted((x["model_s_per_query"], x["overall"], x["budget_s"])
                         for x in ad["sweep"] if x["threshold"] == 0.9)
            ax.plot([p[0] for p in pts], [p[1] for p in pts], ".-", color="tab:blue", alpha=0.6,
                    label="belief-adaptive, budget sweep (threshold 0.9)")
            budgets: dict[tuple[float, float], list[str]] = {}
            for x, y, b in pts:  # budgets that stopped at the same point share one label
                budgets.setdefault((x, y), []).append(f"{b:g}")
            for (x, y), bs in budgets.items():
                ax.annotate(f"budget {', '.join(bs)} s", (x, y), textcoords="offset points",
                            xytext=(4, -10), fontsize=6, color="tab:blue")
            sweep_note = f"sweep: {ad['command']}"
    marks = {"belief-adaptive": ("*", 13), "g2tr": ("^", 9), "belief": ("D", 8),
             "belief+dense": ("D", 8)}
    for m, r in out["methods"].items():
        mk, ms = marks.get(m, ("o", 6))
        ax.plot([r["model_s_per_query"]], [r["overall"]], mk, ms=ms, label=m)
    ax.set_xlabel("model seconds per query (simulated latencies)")
    ax.set_ylabel("accuracy, % (IoU >= 0.7)")
    ax.set_title(f"Table 1 rows: accuracy vs model time\n{out['command']}\n{sweep_note}",
                 fontsize=7)
    ax.grid(alpha=0.3)
    ax.legend(fontsize=6, ncol=2)
    fig.tight_layout()
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=120)
    plt.close(fig)


def _shown(path: Path) -> str:
    """``path`` relative to the repository when it lies in it (``experiments/results/...``)."""
    root = RESULTS.parents[1]
    try:
        return str(path.resolve().relative_to(root))
    except ValueError:
        return str(path)


def _write(out: dict[str, Any], res: Path) -> None:
    res.mkdir(parents=True, exist_ok=True)
    (res / "table1.json").write_text(json.dumps(out, indent=2) + "\n")
    cols = ("overall", *TAGS)
    lines = ["# Table 1 on the generated like-paper corpus, like for like", "",
             f"Command: `{out['command']}` ({out['n_answers']} answers a method on corpus seed "
             f"{out['corpus_seed']}; cards of `belief-fitted` and every temperature fitted on "
             f"corpus seed {out['fit_seed']}; {out['wall_s']} s wall on this machine, "
             f"scheduler {out['scheduler']}). Accuracy in percent (IoU >= 0.7), mean over "
             f"{out['seeds']} seeds (+- sd across seeds); model time is the simulated latency "
             f"of the model calls each method used. Rows: `{_shown(res / 'table1_rows.csv')}`.",
             "", "| method | " + " | ".join(cols) + " | model s / query | ms / query |",
             "|---" * (len(cols) + 3) + "|"]
    for m, r in out["methods"].items():
        cells = [f"{r['overall']:.1f} +- {r['overall_sd']:.1f}"] + \
            [f"{r.get(t, float('nan')):.1f}" for t in TAGS]
        lines.append(f"| {m} | " + " | ".join(cells) +
                     f" | {r['model_s_per_query']} | {r['ms_per_query_median']} |")
    pp = out["paper"]["g2tr"]
    lines.append("| G2TR (paper) | " + " | ".join(f"{pp[c]:.1f}" for c in cols) + " | 46.98 | |")
    lines.append("| DTVG (paper) | 42.15 |" + " |" * (len(cols) + 1))
    lines.append("| RTVG (paper) | 44.81 |" + " |" * (len(cols) + 1))
    lines += ["", "`belief-adaptive`: the query loop over the simulated models asked on demand, "
              "stopping at MAP p >= 0.9 or 17 model s a query (`experiments.adaptive.ROW`); "
              "accuracy against model seconds as its budget grows, beside every row: "
              f"`{_shown(res / 'table1_model_time.png')}` (the sweep is "
              "`python -m experiments.adaptive`'s, drawn when it ran on this corpus).",
              "", "Calibration of p (baselines give no confidence). Raw, and with the "
              "temperature fitted on the other corpus seed (not in-sample; `belief-adaptive` "
              "raw only: it is not run on the fit seed):", "",
              "| method | ECE raw | Brier raw | NLL raw | T (fitted on) | ECE | Brier | NLL | "
              "mean p right | mean p wrong |", "|---|---|---|---|---|---|---|---|---|---|"]
    for m, c in out["calibration"].items():
        lines.append(f"| {m} | {c['raw']['ece']} | {c['raw']['brier']} | {c['raw']['nll']} | "
                     f"{c['temperature']} ({c['fitted_on']}) | {c['ece']} | {c['brier']} | "
                     f"{c['nll']} | {c['mean_p_right']} | {c['mean_p_wrong']} |")
    platts = {m: c["platt"] for m, c in out["calibration"].items() if "platt" in c}
    if platts:
        lines += ["", "With a Platt map instead (`sigmoid(a logit(p) + b)`, a temperature and a "
                  "bias, fitted on the same other corpus seed):", "",
                  "| method | a | b | ECE | Brier | NLL |", "|---|---|---|---|---|---|"]
        lines += [f"| {m} | {c['a']} | {c['b']} | {c['ece']} | {c['brier']} | {c['nll']} |"
                  for m, c in platts.items()]
    lines += ["", f"Reliability diagram: `{_shown(res / 'table1_reliability.png')}`.", "",
              "Fitted cards (`belief-fitted`): "
              f"`{out['fitted_cards']['file']}`, fitted in {out['fitted_cards']['fit_s']} s."]
    (res / "table1.md").write_text("\n".join(lines) + "\n")


def main(argv: Sequence[str] | None = None) -> int:
    ap = argparse.ArgumentParser(prog="python -m experiments.table1", description=__doc__,
                                 formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--pairs", type=int, default=155)
    ap.add_argument("--seeds", type=int, default=3)
    ap.add_argument("--corpus-seed", type=int, default=0)
    ap.add_argument("--fit-seed", type=int, default=1,
                    help="corpus seed the fitted cards and the temperatures are fitted on")
    ap.add_argument("--parser", choices=("rules", "embed"), default="rules")
    ap.add_argument("--scheduler", default="local",
                    help="'local' (a LocalCluster, the default), a scheduler address, or "
                         "'inprocess'")
    ap.add_argument("--workers", type=int, default=2)
    ap.add_argument("--methods", default=",".join(METHODS))
    ap.add_argument("--from-rows", help="remake the summary from a rows CSV (no run)")
    ap.add_argument("--no-write", action="store_true")
    ap.add_argument("--results", default=None,
                    help="folder for the rows, tables and plots (default experiments/results)")
    ap.add_argument("--json", action="store_true")
    a = ap.parse_args(argv)
    if a.from_rows:
        rows = read_rows(Path(a.from_rows))
        out = summarize(rows, a.corpus_seed, a.fit_seed)
    else:
        out = run_table1(a.pairs, a.seeds, a.scheduler, a.corpus_seed, a.parser, not a.no_write,
                         a.fit_seed, tuple(m for m in a.methods.split(",") if m),
                         workers=a.workers, results=Path(a.results) if a.results else None)
    print(json.dumps(out) if a.json else json.dumps(out["methods"], indent=2))
    return 0


if __name__ == "__main__":
    sys.exit(main())
