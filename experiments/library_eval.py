"""Evaluate the belief and the faithful G2TR baseline on every query of the scene library.

For each scene of ``scenes/library/`` (rendered once into a cache folder) and each of its queries,
observe it with a source (``oracle``, ``simulated`` with seeds, ``opencv``), answer with the
belief (``Belief.from_log(log, video_path=...)``) and with G2TR (``experiments.methods``), and
score the box against ``truth.json``'s ``answer_box``: right at IoU >= 0.7 (pixel-inclusive
convention, as the paper scores). Prints and writes per-verb and total accuracy.

The verb of a query is the event verb its instruction names, as the rule parser reads it
(``none`` for "give me the ball"); it groups the figures, it is not scored.

Usage::

    python -m experiments.library_eval --sources oracle,simulated,opencv --seeds 3 \
        --out experiments/results/library_eval.md
"""

from __future__ import annotations

import argparse
import json
import shutil
import sys
import time
from collections import defaultdict
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import cast

import numpy as np

from g2tr_belief.geometry import box_iou_inclusive as iou_inclusive

__all__ = ["QueryResult", "iou_inclusive", "render_library", "evaluate", "format_table", "main"]

ROOT = Path(__file__).resolve().parents[1]


@dataclass(frozen=True, slots=True)
class QueryResult:
    """One (scene, query, source, seed, method) answer and its score."""

    scene: str
    query: int
    instruction: str
    verb: str
    source: str
    seed: int
    method: str
    iou: float
    p: float
    seconds: float  # wall time of observe + ground for this answer, s

    @property
    def right(self) -> bool:
        return self.iou >= 0.7


def render_library(cache: Path) -> list[Path]:
    """Render every library scene into ``cache/<name>`` unless the cached ``scene.json`` is the
    same script; returns the scene folders in name order."""
    import scenes

    out = []
    for p in sorted(scenes.library_scenes()):
        d = cache / p.name.replace(".scene.json", "")
        cached = d / "scene.json"
        if not (cached.is_file() and cached.read_bytes() == p.read_bytes()
                and (d / "video.mp4").is_file() and (d / "truth.json").is_file()):
            if d.exists():
                shutil.rmtree(d)
            scenes.render(p, d)
        out.append(d)
    return out


def _verb(instruction: str) -> str:
    from g2tr_belief.query import parse_instruction

    return parse_instruction(instruction).verb or "none"


def evaluate(scene_dirs: Sequence[Path], sources: Sequence[str], seeds: int,
             methods: Sequence[str] = ("belief", "g2tr"), progress: bool = True
             ) -> list[QueryResult]:
    """Answer every query of every scene with every source, seed and method."""
    from experiments.registry import get_method
    from g2tr_belief import Belief
    from g2tr_belief.observations import read_log
    from g2tr_belief.query import parse_instruction
    from models import observe

    results: list[QueryResult] = []
    for d in scene_dirs:
        truth = json.loads((d / "truth.json").read_text(encoding="utf-8"))
        video = str(d / "video.mp4")
        for qi, q in enumerate(truth["queries"]):
            verb = _verb(q["instruction"])
            for src in sources:
                for seed in (range(seeds) if src == "simulated" else [0]):
                    t0 = time.perf_counter()
                    path = observe(d, src, qi, np.random.default_rng(seed))
                    log = read_log(path)
                    t_obs = time.perf_counter() - t0
                    query = parse_instruction(q["instruction"])
                    for m in methods:
                        t1 = time.perf_counter()
                        if m == "belief":
                            out = Belief.from_log(log, video_path=video).posterior(
                                q["instruction"]).to_dict()
                        else:
                            out = get_method(m)(log, query, video)
                        dt = t_obs + time.perf_counter() - t1
                        r = QueryResult(scene=d.name, query=qi, instruction=q["instruction"],
                                        verb=verb, source=src, seed=seed, method=m,
                                        iou=iou_inclusive(
                                            cast("Sequence[float] | None", out.get("box")),
                                            q["answer_box"]),
                                        p=float(cast("float | None", out.get("p")) or 0.0),
                                        seconds=dt)
                        results.append(r)
                        if progress:
                            print(f"{d.name:18s} q{qi} {src:9s} s{seed} {m:6s} "
                                  f"iou={r.iou:.2f} {'ok ' if r.right else 'BAD'} "
                                  f"{dt:5.1f}s  {q['instruction']}", file=sys.stderr)
    return results


def format_table(results: Sequence[QueryResult]) -> str:
    """Markdown: per source and method, accuracy per verb and in total (right / answers)."""
    groups: dict[tuple[str, str], list[QueryResult]] = defaultdict(list)
    for r in results:
        groups[(r.source, r.method)].append(r)
    verbs = sorted({r.verb for r in results})
    head = "| source | method | " + " | ".join(verbs) + " | total |"
    lines = [head, "|" + " --- |" * (len(verbs) + 3)]
    for (src, m), rs in sorted(groups.items()):
        cells = []
        for v in verbs:
            sub = [r for r in rs if r.verb == v]
            cells.append(f"{sum(r.right for r in sub)}/{len(sub)}" if sub else "-")
        tot = sum(r.right for r in rs)
        lines.append(f"| {src} | {m} | " + " | ".join(cells)
                     + f" | {tot}/{len(rs)} ({100.0 * tot / len(rs):.1f}%) |")
    return "\n".join(lines)


def _failures(results: Sequence[QueryResult]) -> str:
    rows = [f"- {r.source} s{r.seed} {r.method}: {r.scene} q{r.query} \"{r.instruction}\" "
            f"(IoU {r.iou:.2f})" for r in results if not r.right]
    return "\n".join(rows) or "- none"


def main(argv: Sequence[str] | None = None) -> int:
    ap = argparse.ArgumentParser(prog="python -m experiments.library_eval",
                                 description=__doc__.split("\n\n")[0])
    ap.add_argument("--sources", default="oracle,simulated,opencv")
    ap.add_argument("--seeds", type=int, default=3, help="seeds of the simulated source")
    ap.add_argument("--methods", default="belief,g2tr")
    ap.add_argument("--cache", default=str(ROOT / "out" / "library_eval"),
                    help="folder for rendered scenes and logs (not committed)")
    ap.add_argument("--scenes", default="", help="comma-separated scene names (default: all)")
    ap.add_argument("--out", default="", help="markdown file to write the table to")
    a = ap.parse_args(argv)
    t0 = time.perf_counter()
    dirs = render_library(Path(a.cache))
    if a.scenes:
        keep = set(a.scenes.split(","))
        dirs = [d for d in dirs if d.name in keep]
    sources = [s for s in a.sources.split(",") if s]
    results = evaluate(dirs, sources, a.seeds, [m for m in a.methods.split(",") if m])
    table = format_table(results)
    wall = time.perf_counter() - t0
    print(table)
    if a.out:
        cmd = "python -m experiments.library_eval " + " ".join(
            x for x in (argv if argv is not None else sys.argv[1:]))
        per_src = defaultdict(list)
        for r in results:
            per_src[(r.source, r.method)].append(r.seconds)
        timing = "\n".join(f"- {s} / {m}: {np.mean(v):.2f} s a query (observe + ground), "
                           f"{len(v)} answers" for (s, m), v in sorted(per_src.items()))
        Path(a.out).write_text(
            "# Scene library: belief vs G2TR per verb\n\n"
            f"Command: `{cmd}` (wall {wall:.0f} s on this machine).\n\n"
            "Right = IoU >= 0.7 (pixel-inclusive) with `truth.json`'s `answer_box` at the last "
            "frame. Verb = the event verb the instruction names (rule parser), `none` when it "
            "names none. `simulated` counts every seed's answer.\n\n"
            f"{table}\n\n## Timing\n{timing}\n\n## Wrong answers\n{_failures(results)}\n",
            encoding="utf-8")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
