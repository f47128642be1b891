"""``g2tr``: the command-line front door (CONTRACT.md §4).

It lives on the top floor (``experiments``), where it may see every package: ``scenes`` to render,
``models`` to observe, the engine to ground, and the studies. Methods (``--method``) and
observation sources (``--models``) are found by name in :mod:`experiments.registry` (entry-point
groups ``g2tr_belief.methods`` and ``g2tr_belief.sources``), so an installed package adds its
own. Heavy packages are imported when a subcommand needs them, to keep ``g2tr --help`` fast. Bad
input exits 2 with one line on stderr naming the file, line and field; nothing here prints a
traceback.
"""

from __future__ import annotations

import argparse
import inspect
import json
import os
import sys
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import Any, NoReturn

from .registry import get_method, get_source, method_names, source_names

__all__ = ["main", "InputError", "parse_json"]


class InputError(ValueError):
    """Bad command-line input (a missing file, a bad argument)."""


def _parse_query(text: str, parser: str) -> Any:
    if parser == "embed":
        try:
            from models.parser import parse as embed_parse
        except ImportError as e:  # pragma: no cover - models is part of the project
            raise InputError(f"--parser embed needs the models package: {e}") from None
        return embed_parse(text)
    from g2tr_belief.query import parse_instruction

    return parse_instruction(text)


def _method(name: str) -> Callable[..., dict[str, Any]]:
    """The method called ``name`` (a RegistryError, exit 2, naming the known ones otherwise)."""
    return get_method(name)


def _takes_cards(method: Callable[..., Any]) -> bool:
    """Whether a method takes likelihood cards (``belief`` does; the baselines do not)."""
    try:
        params = inspect.signature(method).parameters
    except (TypeError, ValueError):
        return False
    return "cards" in params or any(p.kind is p.VAR_KEYWORD for p in params.values())


#: In lenient mode, at most this many skipped records are named one per line on stderr.
MAX_SKIPPED_SHOWN = 20


def _report_dropped(log: Any, out: dict[str, Any]) -> None:
    """Add ``dropped_records`` to the answer and name what lenient reading skipped, on stderr."""
    out.setdefault("dropped_records", len(log.dropped))
    if not log.dropped:
        return
    for e in log.dropped[:MAX_SKIPPED_SHOWN]:
        print(f"g2tr: skipped: {e}", file=sys.stderr)
    more = len(log.dropped) - MAX_SKIPPED_SHOWN
    print(f"g2tr: lenient: dropped {len(log.dropped)} of {len(log.dropped) + len(log.records)} "
          f"records{f' ({more} more not shown)' if more > 0 else ''}; the answer uses the rest",
          file=sys.stderr)


def _check_video(video: str | None, log: Any) -> None:
    """Refuse a ``--video`` that is missing, unreadable, truncated or not the log's video."""
    if video is None:
        return
    from g2tr_belief.appearance import FrameReader

    reader = FrameReader(video)
    try:
        reader.check(log.video.n_frames, log.video.size)
    finally:
        reader.close()


def _cmd_ground(a: argparse.Namespace) -> int:
    from g2tr_belief.likelihoods import Cards
    from g2tr_belief.observations import read_log

    log = read_log(a.observations, lenient=a.lenient)
    _check_video(a.video, log)
    cards = Cards.load(a.cards) if a.cards else None
    query = _parse_query(a.instruction, a.parser)
    method = _method(a.method)
    kwargs: dict[str, Any] = {"video_path": a.video}
    if cards is not None and _takes_cards(method):
        kwargs["cards"] = cards
    out = method(log, query, **kwargs)
    clarified: list[Any] = []
    while a.interactive and "clarify" in out and len(clarified) < 3:
        ans = _ask_person(out["clarify"])
        if ans is None:
            break
        clarified.append(ans)
        out = method(log, query, **kwargs, clarified=tuple(clarified))
    _report_dropped(log, out)
    if a.explain and a.method == "belief":
        from g2tr_belief.belief import Belief

        print(Belief.from_log(log, cards, video_path=a.video).explain(query), file=sys.stderr)
    elif a.explain and "calls" in out:
        from g2tr_belief.active import format_calls

        print(format_calls(out), file=sys.stderr)
    _emit(out, a.json)
    _sinks(a, log, query, a.video, cards)
    return 0


def _ask_person(clarify: dict[str, Any]) -> Any:
    """Ask the clarifying question on the terminal (stderr), read the answer from stdin: an
    option's number or its words. ``None`` on an empty line or end of input."""
    from g2tr_belief.clarify import ClarifyAnswer

    opts = clarify["options"]
    print(clarify["question"], file=sys.stderr)
    for i, o in enumerate(opts, 1):
        print(f"  {i}. {o['answer']}", file=sys.stderr)
    while True:
        print("> ", end="", file=sys.stderr, flush=True)
        line = sys.stdin.readline()
        text = line.strip().lower()
        if not text:
            return None
        pick = next((o for i, o in enumerate(opts, 1)
                     if text == str(i) or text == o["answer"].lower()), None)
        if pick is None:
            pick = next((o for o in opts if text in o["answer"].lower()), None)
        if pick is not None:
            return ClarifyAnswer(pick["answer"], tuple(pick["ids"]))
        print(f"answer with 1..{len(opts)} or the words of an option", file=sys.stderr)


def _emit(out: dict[str, Any], as_json: bool) -> None:
    if as_json:
        print(json.dumps(out))
        return
    box = out.get("box")
    print(f"frame {out.get('frame')}: box {None if box is None else [round(x, 1) for x in box]} "
          f"p={out.get('p', 0):.2f} event at {out.get('event_seconds')} s")
    for c in out.get("candidates", [])[:5]:
        print(f"  {c['id']:>6} p={c['p']:.3f} carrier={c['carrier']} box={c['box']}")


def parse_json(q: Any) -> dict[str, Any]:
    """``g2tr parse --json``'s object: the query (``verb``, ``role``, ``object_class``,
    ``attributes``, ``ordinal``, ``relations``, ``vocab_match``) and ``alternatives``, every
    reading of the instruction with its ``p`` (one reading with p = 1 when the parser had no
    doubt)."""
    d = q.with_(alternatives=()).to_dict()
    d["alternatives"] = [{**r.query.to_dict(), "p": round(r.p, 4)} for r in q.readings]
    return d


def _cmd_parse(a: argparse.Namespace) -> int:
    if not a.text.strip():
        raise InputError("parse: the instruction is empty")
    q = _parse_query(a.text, a.parser)
    out = parse_json(q)
    if a.json:
        print(json.dumps(out))
        return 0
    print(f"verb={out['verb']} role={out['role']} class={out['object_class']} "
          f"attributes={out['attributes']} ordinal={out['ordinal']}")
    if out["vocab_match"]:
        print("  vocabulary: " + ", ".join(f"{w} {p:.2f}" for w, p in out["vocab_match"]))
    for r in out["alternatives"]:
        print(f"  reading p={r['p']:.2f}: {r['verb']}/{r['role']}")
    return 0


def _cmd_render(a: argparse.Namespace) -> int:
    import scenes

    scenes.cli_render(a.scene, a.out_dir)
    print(a.out_dir)
    return 0


def _cmd_observe(a: argparse.Namespace) -> int:
    import numpy as np

    import models

    path = models.observe(a.scene_dir, a.models, a.query, np.random.default_rng(a.seed),
                          get_source(a.models))
    print(path)
    return 0


def _cmd_run(a: argparse.Namespace) -> int:
    import numpy as np

    from g2tr_belief.observations import read_log

    target = Path(a.input)
    if not target.exists():
        raise InputError(f"{target}: no such file")
    if target.suffix.lower() in (".mp4", ".avi", ".mov", ".mkv"):
        if not a.instruction:
            raise InputError("a video needs --instruction TEXT")
        if (a.models or "opencv") != "opencv":
            raise InputError("a recorded video can only be observed with --models opencv")
        from g2tr_belief.observations import ObservationLog
        from models.opencv import observe_video

        video, recs = observe_video(str(target), np.random.default_rng(a.seed))
        log = ObservationLog(video=video, records=tuple(recs), path=str(target))
        query = _parse_query(a.instruction, a.parser)
        out = _method(a.method)(log, query, video_path=None)
        _calibrate_video_answer(out, a.method)
        _emit(out, a.json)
        _sinks(a, log, query, str(target))
        return 0
    import models
    import scenes

    out_dir = Path(a.out) if a.out else Path("out") / "runs" / target.name.split(".")[0]
    scenes.cli_render(str(target), str(out_dir))
    script = scenes.load_script(str(target))
    if a.query is None and not a.instruction:
        raise InputError("give --query I (index into the scene's queries) or --instruction TEXT")
    qi = a.query if a.query is not None else 0
    if a.query is not None and not 0 <= qi < len(script.queries):
        raise InputError(f"{target}: --query {qi} out of range ({len(script.queries)} queries)")
    source = a.models or "simulated"
    obs_path = models.observe(str(out_dir), source, qi, np.random.default_rng(a.seed),
                              get_source(source))
    log = read_log(obs_path, lenient=a.lenient)
    text = a.instruction or script.queries[qi].instruction
    query = _parse_query(text, a.parser)
    out = _method(a.method)(log, query, video_path=str(out_dir / "video.mp4"))
    _report_dropped(log, out)
    _emit(out, a.json)
    _sinks(a, log, query, str(out_dir / "video.mp4"))
    return 0


def _calibrate_video_answer(out: dict[str, Any], method: str) -> None:
    """The belief's answer over the OpenCV perception of a video: ``p`` through the committed
    parameter set's answer stage (``calib_a`` / ``calib_b`` of ``models/opencv/params.json``,
    fitted by ``python -m experiments.fit_params --ship`` on the authors' real clips:
    :func:`models.opencv.params.calibrated_p`), the engine's own beside it as ``p_engine``.
    Other methods' answers are left as they are (the map was fitted on the belief's ``p``)."""
    if method != "belief" or out.get("p") is None:
        return
    from models.opencv.observe import DEFAULT_PARAMS
    from models.opencv.params import calibrated_p

    out["p_engine"] = out["p"]
    out["p"] = calibrated_p(float(out["p"]), DEFAULT_PARAMS)


def _cmd_demo(a: argparse.Namespace) -> int:
    from .demo import run_demo

    return run_demo(Path(a.out), quiet=a.quiet)


def _cmd_report(a: argparse.Namespace) -> int:
    from .report_cli import report_main

    return report_main(a.run_dir, quiet=a.quiet, overlays=a.overlays)


def _sinks(a: argparse.Namespace, log: Any, query: Any, video_path: str | None,
           cards: Any = None) -> None:
    if getattr(a, "overlay", None) is None and getattr(a, "rerun", None) is None:
        return
    from g2tr_belief.viz import write_sinks

    for p in write_sinks(log, query, overlay=a.overlay, rerun=a.rerun, video_path=video_path,
                         cards=cards, quiet=a.quiet):
        print(f"g2tr: wrote {p}", file=sys.stderr)


def _cmd_bench(a: argparse.Namespace) -> int:
    from .bench import run_cli

    return run_cli(a)


def _cmd_watch(a: argparse.Namespace) -> int:
    from .watch import run_cli

    if a.every is not None and not a.instruction:
        raise InputError("--every needs --instruction TEXT")
    if a.every is not None and not a.every > 0:
        raise InputError(f"--every: expected seconds > 0, got {a.every}")
    run_cli(a.video, a.instruction, a.every, a.stride, a.json, sys.stdin, sys.stdout, sys.stderr,
            parse=lambda text: _parse_query(text, a.parser))
    return 0


def _cmd_experiment(a: argparse.Namespace) -> int:
    from .table1 import run_table1

    out = run_table1(pairs=a.pairs, seeds=a.seeds, scheduler=a.scheduler,
                     corpus_seed=a.corpus_seed, fit_seed=a.fit_seed)
    print(json.dumps(out) if a.json else json.dumps(out, indent=2))
    return 0


def _sink_args(p: argparse.ArgumentParser) -> None:
    p.add_argument("--overlay", help="write an overlay video of the belief (.mp4)")
    p.add_argument("--rerun", help="write a Rerun recording (.rrd; needs rerun-sdk)")
    p.add_argument("--quiet", action="store_true", help="no progress bars")


class _Parser(argparse.ArgumentParser):
    """argparse, but a bad argument is one line on stderr (no usage block) and exit status 2."""

    def error(self, message: str) -> NoReturn:
        self.exit(2, f"{self.prog}: error: {message.replace(chr(10), ' ')} (see {self.prog} "
                     f"--help)\n")


def _int_at_least(lo: int) -> Callable[[str], int]:
    def conv(text: str) -> int:
        try:
            v = int(text)
        except ValueError:
            raise argparse.ArgumentTypeError(f"expected a whole number, got {text!r}") from None
        if v < lo:
            raise argparse.ArgumentTypeError(f"expected a whole number >= {lo}, got {v}")
        return v

    conv.__name__ = f"int>={lo}"
    return conv


def _methods_help() -> str:
    return f"grounding method (default belief; known: {', '.join(method_names())})"


def build_parser() -> argparse.ArgumentParser:
    ap = _Parser(prog="g2tr", description=__doc__.splitlines()[0])
    sub = ap.add_subparsers(dest="command", required=True)

    g = sub.add_parser("ground", help="answer an instruction from an observation log")
    g.add_argument("observations")
    g.add_argument("--instruction", required=True)
    g.add_argument("--video")
    g.add_argument("--method", default="belief", help=_methods_help())
    g.add_argument("--cards", help="noise card JSON overriding the defaults")
    g.add_argument("--parser", choices=("rules", "embed"), default="rules")
    g.add_argument("--lenient", action="store_true", help="skip bad records, report them")
    g.add_argument("--explain", action="store_true", help="print the explanation on stderr")
    g.add_argument("--interactive", action="store_true",
                   help="when a clarifying question is worth asking, ask it on the terminal and "
                        "answer again (methods that take clarified answers: belief)")
    g.add_argument("--json", action="store_true")
    _sink_args(g)
    g.set_defaults(fn=_cmd_ground)

    pa = sub.add_parser("parse", help="parse an instruction into a query and its readings")
    pa.add_argument("text")
    pa.add_argument("--parser", choices=("rules", "embed"), default="embed")
    pa.add_argument("--json", action="store_true")
    pa.set_defaults(fn=_cmd_parse)

    r = sub.add_parser("render", help="render a scene script to a scene folder")
    r.add_argument("scene")
    r.add_argument("out_dir")
    r.set_defaults(fn=_cmd_render)

    o = sub.add_parser("observe", help="write an observation log for a rendered scene")
    o.add_argument("scene_dir")
    o.add_argument("--models", choices=source_names(), required=True)
    o.add_argument("--query", type=_int_at_least(0), required=True)
    o.add_argument("--seed", type=_int_at_least(0), default=0)
    o.set_defaults(fn=_cmd_observe)

    u = sub.add_parser("run", help="render, observe and ground in one step")
    u.add_argument("input", help="a scene script (.scene.json) or a video file")
    u.add_argument("--query", type=_int_at_least(0))
    u.add_argument("--instruction")
    u.add_argument("--models", choices=source_names())
    u.add_argument("--method", default="belief", help=_methods_help())
    u.add_argument("--parser", choices=("rules", "embed"), default="rules")
    u.add_argument("--seed", type=_int_at_least(0), default=0)
    u.add_argument("--out", help="scene folder to render into")
    u.add_argument("--lenient", action="store_true", help="skip bad records, report them")
    u.add_argument("--json", action="store_true")
    _sink_args(u)
    u.set_defaults(fn=_cmd_run)

    d = sub.add_parser("demo", help="the built-in demo scene end to end")
    d.add_argument("--out", default="out/demo")
    d.add_argument("--quiet", action="store_true", help="no progress bars")
    d.set_defaults(fn=_cmd_demo)

    rp = sub.add_parser("report", help="HTML report of a run folder, or an index of runs")
    rp.add_argument("run_dir")
    rp.add_argument("--overlays", choices=("all", "failures", "none"), default="failures")
    rp.add_argument("--quiet", action="store_true")
    rp.set_defaults(fn=_cmd_report)

    b = sub.add_parser("bench", help="engine speed on a synthetic stream")
    b.add_argument("--objects", type=_int_at_least(1), default=10)
    b.add_argument("--frames", type=_int_at_least(1), default=2000)
    b.add_argument("--fps", type=float, default=30.0, help="frame rate of the video it stands for")
    b.add_argument("--seed", type=_int_at_least(0), default=0)
    b.add_argument("--motion", choices=("table", "drift"), default="table",
                   help="the stream: table (objects resting and moved by hand, the default) or "
                        "drift (the first bench stream: always moving, speeding up)")
    b.add_argument("--repeats", type=_int_at_least(1), default=3, help="timed runs (medians)")
    b.add_argument("--peers", default="bytetrack,norfair",
                   help="peers on the same stream: comma-separated (bytetrack, norfair) or none")
    b.add_argument("--no-peers", action="store_true", help="same as --peers none")
    b.add_argument("--json", action="store_true")
    b.set_defaults(fn=_cmd_bench)

    w = sub.add_parser("watch", help="watch a video as a live source, answering as it plays")
    w.add_argument("video", help="a video file (.mp4, .avi), read frame by frame")
    w.add_argument("--instruction", help="answer this every --every seconds and at the end "
                   "(without it: instructions typed on standard input, one a line)")
    w.add_argument("--every", type=float, help="seconds of video between answers")
    w.add_argument("--stride", type=_int_at_least(1),
                   help="observe every N-th frame (default: about 7.5 frames per second)")
    w.add_argument("--parser", choices=("rules", "embed"), default="rules")
    w.add_argument("--json", action="store_true", help="one JSON line per answer")
    w.set_defaults(fn=_cmd_watch)

    e = sub.add_parser("experiment", help="studies")
    e.add_argument("name", choices=("table1",))
    e.add_argument("--pairs", type=_int_at_least(1), default=155)
    e.add_argument("--seeds", type=_int_at_least(1), default=3)
    e.add_argument("--corpus-seed", type=_int_at_least(0), default=0)
    e.add_argument("--fit-seed", type=_int_at_least(0), default=1,
                   help="corpus seed the fitted cards and the temperatures are fitted on")
    e.add_argument("--scheduler", default="local",
                   help="'local' (a Dask LocalCluster, the default), a scheduler address "
                        "(tcp://host:8786), or 'inprocess'")
    e.add_argument("--json", action="store_true")
    e.set_defaults(fn=_cmd_experiment)
    return ap


def main(argv: Sequence[str] | None = None) -> int:
    ap = build_parser()
    a = ap.parse_args(argv)
    try:
        return int(a.fn(a))
    except (ValueError, OSError) as e:  # LogError, ScriptError, CardError, InputError, ...
        msg = str(e).replace("\n", " ")
        print(f"g2tr: error: {msg}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print("g2tr: interrupted", file=sys.stderr)
        return 130
    except Exception as e:  # never a traceback on the terminal; say what broke
        print(f"g2tr: internal error: {type(e).__name__}: {e}", file=sys.stderr)
        if os.environ.get("G2TR_DEBUG"):
            raise
        return 1


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
