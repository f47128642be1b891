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

It also scores both parsers on the hand-written open-wording sets
(``tests/models/data/parser_open_eval*.json``: verb, role, the class word as said, ordinal) and
times ``models.parser`` an instruction.
"""

from __future__ import annotations

import argparse
import json
import os
import re
import sys
import time
from collections import Counter
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import Any

import numpy as np

__all__ = ["gold", "score_parser", "score_open", "catalogue_class", "main"]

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


def catalogue_class(parsed: Any) -> str | None:
    """The catalogue class a parse points at: the top of its ``vocab_match`` when that has at
    least half the mass, else its class word (the rules' class words are catalogue words)."""
    vm = getattr(parsed, "vocab_match", ())
    if vm and vm[0][1] >= 0.5:
        return str(vm[0][0])
    return parsed.object_class if not vm else None


def _class_right(parsed: Any, g: dict[str, Any]) -> bool:
    if g["generic"]:
        return catalogue_class(parsed) in (None, g["class"])
    return catalogue_class(parsed) == g["class"]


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


OPEN_SET = Path(__file__).resolve().parents[1] / "tests" / "models" / "data" / "parser_open_eval.json"


def score_open(parse: Callable[[str], Any], items: Sequence[dict[str, Any]]) -> dict[str, Any]:
    """Scores on the open-wording set (gold written by hand, see the file's note): verb+role,
    the class word as said, the ordinal, and the whole query (all four right)."""
    vr = cw = od = whole = 0
    wrong: list[str] = []
    t0 = time.perf_counter()
    for it in items:
        q = parse(it["text"])
        v_ok = q.verb is None if it["verbs"] is None else (q.verb in it["verbs"] and
                                                            q.role == it["role"])
        c_ok = q.object_class == it["class"]
        o_ok = q.ordinal == it["ordinal"]
        vr += v_ok
        cw += c_ok
        od += o_ok
        whole += v_ok and c_ok and o_ok
        if not (v_ok and c_ok and o_ok):
            wrong.append(f"{it['text']!r}: got ({q.verb}, {q.role}, {q.object_class}, "
                         f"{q.ordinal}), want ({'/'.join(it['verbs'] or ['none'])}, "
                         f"{it['role']}, {it['class']}, {it['ordinal']})")
    n = max(1, len(items))
    return {"n": len(items), "verb_role": vr, "class_word": cw, "ordinal": od, "whole": whole,
            "ms_per_instruction": 1000 * (time.perf_counter() - t0) / n, "wrong": wrong}


OPEN_SETS = (OPEN_SET, OPEN_SET.with_name("parser_open_eval_b.json"),
             OPEN_SET.with_name("parser_open_eval_c.json"))


def _timing(parse: Callable[[str], Any], texts: Sequence[str]) -> dict[str, float]:
    """Wall and process-CPU milliseconds an instruction, median and worst, over ``texts``
    (models loaded; the caller decides whether the class words were seen before)."""
    wall, cpu = [], []
    for t in texts:
        w0, c0 = time.perf_counter(), time.process_time()
        parse(t)
        wall.append(1000 * (time.perf_counter() - w0))
        cpu.append(1000 * (time.process_time() - c0))
    return {"wall_median": float(np.median(wall)), "wall_max": float(np.max(wall)),
            "cpu_median": float(np.median(cpu)), "cpu_max": float(np.max(cpu))}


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
    from models.parser import warm_up

    warm_up()  # load the models and their banks outside the timing
    names = {"rules": "rules (`g2tr_belief.query.parse_instruction`)",
             "models.parser": "models.parser (structure + lexicon + embedding)"}
    parsers = {"rules": parse_instruction, "models.parser": embed_parse}
    res = {k: score_parser(f, golds) for k, f in parsers.items()}
    lines = ["| parser | verb+role | class | both |", "| --- | --- | --- | --- |"]
    for k, r in res.items():
        lines.append(f"| {names[k]} | {r['verb_role']:.1f}% | {r['class']:.1f}% | "
                     f"{r['both']:.1f}% |")
    table = "\n".join(lines)
    open_items = {p.name: json.loads(p.read_text())["items"] for p in OPEN_SETS}
    opens = {(k, name): score_open(f, items) for name, items in open_items.items()
             for k, f in parsers.items()}
    olines = ["| set | parser | n | verb+role | class word | ordinal | whole query |",
              "| --- | --- | --- | --- | --- | --- | --- |"]
    for (k, name), r in opens.items():
        olines.append(f"| {name} | {names[k]} | {r['n']} | {r['verb_role']} | "
                      f"{r['class_word']} | {r['ordinal']} | {r['whole']} |")
    otable = "\n".join(olines)
    texts = [it["text"] for items in open_items.values() for it in items] + \
        [g["instruction"] for g in golds]
    from models.parser import clear_word_caches

    clear_word_caches()  # every class word is new to the timing run
    tm = _timing(embed_parse, texts)
    timing = (f"models.parser over {len(texts)} instructions (the open sets and the corpus), "
              f"models loaded, class-word caches cleared first: wall {tm['wall_median']:.1f} ms median, {tm['wall_max']:.1f} ms "
              f"worst; process CPU {tm['cpu_median']:.1f} ms median, {tm['cpu_max']:.1f} ms "
              f"worst (load average {os.getloadavg()[0]:.1f} on {os.cpu_count()} cores).")
    print(table + "\n\n" + otable + "\n\n" + timing)
    for k, r in res.items():
        print(f"\n{k}: {sum(r['confusions'].values())} wrong", file=sys.stderr)
        for c in sorted(r["confusions"]):
            print(f"  {c}", file=sys.stderr)
    for (k, name), r in opens.items():
        print(f"\n{name} / {k}: {len(r['wrong'])} wrong", file=sys.stderr)
        for c in r["wrong"]:
            print(f"  {c}", file=sys.stderr)
    if a.out:
        cmd = "python -m experiments.parser_eval " + " ".join(argv if argv is not None
                                                               else sys.argv[1:])
        wrong = "\n".join(f"- {c}" for c in sorted(res["models.parser"]["confusions"]))
        owrong = "\n".join(f"- {name}: {c}" for (k, name), r in opens.items()
                           if k == "models.parser" for c in r["wrong"])
        Path(a.out).write_text(
            f"# Instruction parsers\n\nCommand: `{cmd}`.\n\n"
            f"## Like-paper corpus ({len(golds)} instructions)\n\n"
            f"Gold from each script (see the module docstring of `experiments/parser_eval.py`): "
            f"the answer's class (a parse's catalogue class is the top of its `vocab_match`), "
            f"and the (verb, role) pairs it played when the main clause names an event.\n\n"
            f"{table}\n\n"
            f"## Open wording (hand-written sets, `tests/models/data/parser_open_eval*.json`)\n\n"
            f"Gold verb (any of), role, the class word as said (lemmatised) and ordinal, written "
            f"before the parser was run on each set (see each file's note). Counts right out of "
            f"n; the whole query is all four right. Both sets were then used to fix the parser, "
            f"so these figures are in-sample; the held-out figures are the first runs in "
            f"`experiments/results/parser_open_first_runs.md`.\n\n{otable}\n\n"
            f"## Speed\n\n{timing}\n\n"
            f"## Wrong parses of models.parser\n{wrong or '- none'}\n{owrong}\n",
            encoding="utf-8")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
