"""The instruction parsers on the like-paper corpus: rules alone vs rules plus embeddings.

Gold answers come from each script, not from the parsers' own wording rules:

* the wanted **class** is the answer object's class in the script;
* whether the instruction **names an event** is read off its main clause: a clause with a
  person doing something ("... I wiped", "that I covered ... with", "... I used to pour");
  a request like "I need the cup" or a spatial phrase ("the cup beside the bowl") names none;
* the **(verb, role)** of an event-naming instruction is right when it is one the answer object
  played in the script's actions (``object`` for the moved one, ``target`` for the receiver),
  with ``place`` counted as ``pick_place`` and "handled" (``hold``) as any role of the answer
  in the asked event; for the others, right when the parser names no event, or names one the
  answer did play (a state like "the apple under the bowl" read as its covering).

Usage::

    python -m experiments.parser_eval --pairs 155 --out experiments/results/parser_eval.md
"""

from __future__ import annotations

import argparse
import re
import sys
import time
from collections import Counter
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import Any

import numpy as np

__all__ = ["gold", "score_parser", "main"]

_REQUEST = r"^(please |could you |can you )?(i need|i want|i would like|i'd like)\b"
_EVENT_CLAUSE = re.compile(r"\b(i|you|someone|the person)\s+(\w+ )?(\w+ed|\w+ing|put|set|let|"
                           r"took|threw|held|hid|slid|spun|swapped|switched|shut|cut|got)\b|"
                           r"\bused to\b|\bhandled\b")
_EQUIV = {"place": "pick_place"}


def _main_clause(text: str) -> str:
    low = " ".join(text.lower().split())
    low = re.sub(_REQUEST, "", low)
    return re.split(r"\b(after|before)\b", low, maxsplit=1)[0]


def gold(script: dict[str, Any]) -> dict[str, Any]:
    """The gold class, whether an event is named, and the answer's (verb, role) pairs."""
    q = script["queries"][0]
    ans = q["answer"]
    cls = next(o["class"] for o in script["objects"] if o["id"] == ans)
    pairs = set()
    for a in script["actions"]:
        if a["object"] == ans:
            pairs.add((a["verb"], "object"))
        if a.get("target") == ans:
            pairs.add((a["verb"], "target"))
    named = bool(_EVENT_CLAUSE.search(_main_clause(q["instruction"])))
    return {"instruction": q["instruction"], "class": cls, "event": named, "pairs": pairs,
            "generic": bool(re.search(r"\b(object|thing|item)\b", q["instruction"].lower()))}


def _verb_right(parsed: Any, g: dict[str, Any]) -> bool:
    if not g["event"]:
        # a state ("the apple that is under the bowl") read as the event that made it (covered,
        # target) is not wrong about the scene: right when the answer played that part
        return parsed.verb is None or (_EQUIV.get(parsed.verb, parsed.verb),
                                       parsed.role) in g["pairs"]
    if parsed.verb is None:
        return False
    v = _EQUIV.get(parsed.verb, parsed.verb)
    if v == "hold":
        return bool(g["pairs"])
    return (v, parsed.role) in g["pairs"]


def _class_right(parsed: Any, g: dict[str, Any]) -> bool:
    if g["generic"]:
        return parsed.object_class in (None, g["class"])
    return parsed.object_class == g["class"]


def score_parser(parse: Callable[[str], Any], golds: Sequence[dict[str, Any]]
                 ) -> dict[str, Any]:
    """Verb+role, class and joint accuracy (%) of ``parse`` over ``golds``, and its confusions."""
    vr = cr = both = 0
    conf: Counter[str] = Counter()
    t0 = time.perf_counter()
    for g in golds:
        p = parse(g["instruction"])
        v, c = _verb_right(p, g), _class_right(p, g)
        vr += v
        cr += c
        both += v and c
        if not (v and c):
            conf[f"{g['instruction']!r}: got ({p.verb}, {p.role}, {p.object_class}), want "
                 f"{sorted(g['pairs']) if g['event'] else 'no event'} / {g['class']}"] += 1
    n = max(1, len(golds))
    return {"verb_role": 100.0 * vr / n, "class": 100.0 * cr / n, "both": 100.0 * both / n,
            "n": len(golds), "ms_per_instruction": 1000 * (time.perf_counter() - t0) / n,
            "confusions": conf}


def main(argv: Sequence[str] | None = None) -> int:
    ap = argparse.ArgumentParser(prog="python -m experiments.parser_eval")
    ap.add_argument("--pairs", type=int, default=155)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--out", default="")
    a = ap.parse_args(argv)
    from g2tr_belief.query import parse_instruction
    from models.parser import parse as embed_parse
    from scenes.corpus import generate

    golds = [gold(s) for s in generate(a.pairs, np.random.default_rng(a.seed), like_paper=True)]
    embed_parse("the thing I moved")  # load the model and its banks outside the timing
    res = {"rules": score_parser(parse_instruction, golds),
           "rules+embedding": score_parser(embed_parse, golds)}
    lines = ["| parser | verb+role | class | both | ms / instruction |", "| --- | --- | --- | --- | --- |"]
    for k, r in res.items():
        lines.append(f"| {k} | {r['verb_role']:.1f}% | {r['class']:.1f}% | {r['both']:.1f}% | "
                     f"{r['ms_per_instruction']:.1f} |")
    table = "\n".join(lines)
    print(table)
    for k, r in res.items():
        print(f"\n{k}: {sum(r['confusions'].values())} wrong", file=sys.stderr)
        for c in sorted(r["confusions"]):
            print(f"  {c}", file=sys.stderr)
    if a.out:
        cmd = "python -m experiments.parser_eval " + " ".join(argv if argv is not None
                                                               else sys.argv[1:])
        wrong = "\n".join(f"- {c}" for c in sorted(res["rules+embedding"]["confusions"]))
        Path(a.out).write_text(
            f"# Parsers on the like-paper corpus ({len(golds)} instructions)\n\n"
            f"Command: `{cmd}`. Gold from each script (see the module docstring of "
            f"`experiments/parser_eval.py`): the answer's class, and the (verb, role) pairs it "
            f"played when the main clause names an event.\n\n{table}\n\n"
            f"## Wrong parses of rules+embedding\n{wrong or '- none'}\n", encoding="utf-8")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
