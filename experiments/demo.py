"""``g2tr demo``: the built-in demo scene end to end (CONTRACT.md §4).

Renders ``scenes/library/demo.scene.json`` into ``DIR/scene``, observes every query of it with the
simulated models (the G2TR pipeline's calls with the noise of their cards; the oracle when the
simulated source fails, and the printed answer says so), grounds each query with the belief,
scores the answer against the scene's truth (IoU >= 0.7 with the answer box, pixel-inclusive, as
the paper scores), prints a readable answer, and writes ``DIR/run.json``, ``DIR/overlay.mp4``
(H.264: browsers and players open it) and ``DIR/report.html``.
"""

from __future__ import annotations

import sys
import textwrap
import time
from pathlib import Path
from typing import Any, TextIO, cast

import numpy as np
from numpy.typing import NDArray

import models
import scenes
from experiments.report_cli import build_run_report, save_run
from g2tr_belief.belief import Belief
from g2tr_belief.geometry import box_iou_inclusive
from g2tr_belief.observations import read_log
from g2tr_belief.viz.progress import progress
from g2tr_belief.viz.video import video_codec
from models.truth import load_truth

__all__ = ["run_demo", "box_iou_inclusive", "RIGHT_IOU"]

RIGHT_IOU = 0.7  # the paper's threshold


def _observe(scene_dir: Path, qi: int, seed: int) -> tuple[Path, str, str | None]:
    """The log of query ``qi``: simulated when that works, else the oracle (with the reason)."""
    try:
        return models.observe(scene_dir, "simulated", qi, np.random.default_rng(seed)), \
            "simulated", None
    except Exception as e:  # the oracle still shows the engine end to end
        why = f"{type(e).__name__}: {e}"
        return models.observe(scene_dir, "oracle", qi, np.random.default_rng(seed)), "oracle", why


def run_demo(out_dir: Path, *, seed: int = 0, quiet: bool = False, overlay: bool = True,
             out: TextIO | None = None) -> int:
    """Run the demo into ``out_dir``; returns the exit status (0).

    Parameters
    ----------
    out_dir : folder to write (created).
    seed : seed of the simulated models' noise.
    quiet : no progress bars.
    overlay : write the overlay videos (the report links them).
    out : where the readable answer goes (stdout).
    """
    w = out or sys.stdout
    t0 = time.perf_counter()
    d = Path(out_dir)
    scene_json = scenes.library_path("demo")
    scene_dir = d / "scene"
    scenes.render(scene_json, scene_dir)
    truth = load_truth(scene_dir)
    script = scenes.load_script(scene_json)
    video = scene_dir / "video.mp4"
    print(f"g2tr demo: scene {script.name!r}, {truth.duration_s:.1f} s at {truth.fps:g} fps "
          f"({truth.n_frames} frames), rendered into {scene_dir}", file=w)
    queries: list[dict[str, Any]] = []
    sources: set[str] = set()
    for qi, qt in enumerate(truth.queries):
        log_path, source, why = _observe(scene_dir, qi, seed)
        sources.add(source)
        log = read_log(log_path)
        with progress(f"ground q{qi}", quiet):
            b = Belief.from_log(log, video_path=video)
            post = b.posterior(qt.instruction)
            explain = b.explain(qt.instruction)
        ans = post.to_dict()
        iou = box_iou_inclusive(post.box, qt.answer_box) if post.box is not None else 0.0
        ok = iou >= RIGHT_IOU
        top = post.candidates[0] if post.candidates else None
        print(f"\nQuery {qi + 1}: {qt.instruction!r}", file=w)
        src_line = ("simulated models (the G2TR pipeline's calls with the noise of the models' "
                    f"cards, seed {seed})" if source == "simulated" else
                    f"oracle (the truth as observations; the simulated source failed: {why})")
        print(f"  Observed by: {src_line}; {len(log.records)} records", file=w)
        if top is None:
            print("  Answered:    nothing (no object was tracked)", file=w)
        else:
            name = b.track_views()
            cls = {tv.id: tv.top_class for tv in name}
            k = int(top.id[1:]) if top.id[1:].isdigit() else None
            what = f"{top.id} ({cls.get(k) or 'object'})" if k is not None else top.id
            where = ("it left the view: no box" if top.box is None else
                     "box [" + ", ".join(f"{v:.0f}" for v in top.box) + "] px at the last frame")
            held = "" if top.carrier in (None, top.id) else \
                f", hidden in {top.carrier} ({cls.get(int(top.carrier[1:])) or 'object'})"
            ev = "" if post.event_seconds is None else \
                f"; the event most likely at {post.event_seconds:.1f} s"
            print(f"  Answered:    {what}{held}, {where}{ev}", file=w)
            sure = ("sure" if top.p >= 0.9 else "fairly sure" if top.p >= 0.7 else
                    "unsure" if top.p >= 0.4 else "guessing")
            runner = (f"; runner-up {post.candidates[1].id} at p = {post.candidates[1].p:.2f}"
                      if len(post.candidates) > 1 else "")
            print(f"  How sure:    p = {top.p:.2f} ({sure}){runner}", file=w)
        print(f"  Scored:      {'right' if ok else 'wrong'}: IoU {iou:.2f} with the box of "
              f"{qt.answer!r} (right at >= {RIGHT_IOU})", file=w)
        print("  Why:", file=w)
        for line in explain.splitlines():
            print(textwrap.fill(line, width=100, initial_indent="    ",
                                subsequent_indent="      "), file=w)
        queries.append({"index": qi, "instruction": qt.instruction,
                        "log": str(log_path.relative_to(d)), "models": source,
                        "answer": ans, "explain": explain,
                        "truth": {"object": qt.answer, "iou": iou, "correct": ok,
                                  "tags": list(qt.tags)}})
    save_run(d, {"name": "demo", "scene": str(scene_json.name), "video": "scene/video.mp4",
                 "models": "+".join(sorted(sources)), "method": "belief", "seed": seed,
                 "video_evidence": True, "queries": queries})
    report = build_run_report(d, overlay=overlay, quiet=quiet)
    right = sum(1 for q in queries if q["truth"]["correct"])
    mp4 = d / "overlay.mp4"
    codec = video_codec(mp4) if overlay and mp4.is_file() else None
    wrote = "" if codec is None else f"{mp4} ({'H.264' if codec == 'h264' else codec}" + (
        "" if codec == "h264" else "; pip install av for a video browsers play") + ") and "
    print(f"\n{right}/{len(queries)} right. Wrote {wrote}{report} in "
          f"{time.perf_counter() - t0:.1f} s.", file=w)
    return 0


def shell_game_frames(out_dir: Path, *, source: str = "simulated", seed: int = 0,
                      frames: tuple[int, ...] = (15, 30, 48, 66, 84, 100, 119),
                      work: Path | None = None, full: bool = True) -> list[Path]:
    """Overlay frames of the library's shell game ("Give me the ball") observed by ``source``
    as PNG: each frame full size (``shell_game_<source>_FFF.png``, when ``full``) and a contact
    sheet of them at half size (``shell_game_<source>_sheet.png``). Returns the paths written.

    The ball's badge should ride on the cup that covers it through the three swaps.
    """
    import cv2
    import numpy as np

    from g2tr_belief.viz.overlay import OverlayRenderer
    from g2tr_belief.viz.timeline import replay

    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    wd = Path(work) if work is not None else out / ".shell-game"
    scenes.render(scenes.library_path("shell-game"), wd)
    log_path = models.observe(wd, source, 0, np.random.default_rng(seed))
    log = read_log(log_path)
    video = wd / "video.mp4"
    tl = replay(log, "Give me the ball", video_path=video)
    r = OverlayRenderer(tl)
    cap = cv2.VideoCapture(str(video))
    want = set(frames)
    shots: list[np.ndarray] = []
    paths: list[Path] = []
    last: NDArray[np.uint8] | None = None
    for f in range(tl.n_frames):
        ok, img = cap.read()
        last = cast("NDArray[np.uint8]", img) if ok else last
        if f in want:
            im = r.frame(f, last, final=(f == tl.n_frames - 1))
            if full:
                p = out / f"shell_game_{source}_{f:03d}.png"
                cv2.imwrite(str(p), im)
                paths.append(p)
            shots.append(cv2.resize(im, (im.shape[1] // 2, im.shape[0] // 2),
                                    interpolation=cv2.INTER_AREA))
    cap.release()
    if len(shots) % 2:
        shots.append(np.zeros_like(shots[0]))
    sheet = np.vstack([np.hstack(shots[i:i + 2]) for i in range(0, len(shots), 2)])
    p = out / f"shell_game_{source}_sheet.png"
    cv2.imwrite(str(p), sheet)
    return [*paths, p]


def report_screenshot(report: Path, png: Path, width: int = 1200, height: int = 2000) -> Path:
    """A headless-Chromium screenshot of ``report`` (Debian's ``chromium``)."""
    import shutil
    import subprocess
    import tempfile

    exe = shutil.which("chromium") or shutil.which("chromium-browser")
    if exe is None:
        raise OSError("chromium is not installed (make setup installs it)")
    with tempfile.TemporaryDirectory() as prof:
        subprocess.run([exe, "--headless", "--no-sandbox", "--disable-gpu",
                        "--disable-background-networking", "--disable-quic", "--no-first-run",
                        "--disable-component-update", "--disable-sync",
                        f"--user-data-dir={prof}", "--hide-scrollbars",
                        "--virtual-time-budget=4000", f"--window-size={width},{height}",
                        f"--screenshot={png}", Path(report).resolve().as_uri()],
                       check=True, capture_output=True, timeout=120)
    return png


def main(argv: list[str] | None = None) -> int:
    """``python -m experiments.demo [--out DIR] [--figures DIR]``: the demo, and with
    ``--figures`` the committed pictures (shell-game overlay frames, a screenshot of the demo's
    report)."""
    import argparse

    ap = argparse.ArgumentParser(prog="python -m experiments.demo")
    ap.add_argument("--out", default="out/demo")
    ap.add_argument("--figures", help="write the shell-game frames and the report screenshot")
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--quiet", action="store_true")
    a = ap.parse_args(argv)
    rc = run_demo(Path(a.out), seed=a.seed, quiet=a.quiet)
    if a.figures:
        fig = Path(a.figures)
        for src, full in (("oracle", True), ("simulated", False)):
            for p in shell_game_frames(fig, source=src, seed=a.seed, full=full,
                                       work=Path(a.out) / f"shell-game-{src}"):
                print(p)
        print(report_screenshot(Path(a.out) / "report.html", fig / "demo_report_screenshot.png"))
    return rc


if __name__ == "__main__":
    sys.exit(main())
