"""The report in a real browser: headless Chromium plays the video, shows the plots and the table.

Uses Debian's ``chromium`` (``make setup`` installs it where missing) with ``--dump-dom`` and
``--screenshot``; skipped only when chromium is absent.
"""

from __future__ import annotations

import re
import shutil
import subprocess
from pathlib import Path

import cv2
import pytest

from experiments.report_cli import build_index

from .test_report_cli import make_run

CHROMIUM = shutil.which("chromium") or shutil.which("chromium-browser")
pytestmark = pytest.mark.skipif(CHROMIUM is None, reason="chromium is not installed")


def chromium(url: str, profile: Path, *args: str) -> subprocess.CompletedProcess[str]:
    assert CHROMIUM is not None
    cmd = [CHROMIUM, "--headless", "--no-sandbox", "--disable-gpu",
           "--disable-background-networking", "--disable-quic", "--no-first-run",
           "--disable-component-update", "--disable-sync", f"--user-data-dir={profile}",
           "--hide-scrollbars", "--virtual-time-budget=4000", *args, url]
    return subprocess.run(cmd, capture_output=True, text=True, timeout=60, check=False)


@pytest.fixture(scope="module")
def experiment(tiny, tmp_path_factory):  # type: ignore[no-untyped-def]
    root = tmp_path_factory.mktemp("exp")
    make_run(root / "ok", tiny, correct=True, video=True)
    make_run(root / "bad", tiny, correct=False, video=True)
    build_index(root, overlays="failures", quiet=True)
    return root


def test_report_plays_video_and_shows_plots(experiment, tmp_path) -> None:  # type: ignore[no-untyped-def]
    page = experiment / "bad" / "report.html"
    r = chromium(page.as_uri(), tmp_path / "p1", "--dump-dom")
    dom = r.stdout
    assert r.returncode == 0, r.stderr[-500:]
    video = re.search(r"<video[^>]*id=\"overlay\"[^>]*>", dom)
    assert video is not None, "no video element"
    # the browser decoded the webm: loadeddata fired with the overlay's width
    assert 'data-state="loaded"' in video.group(0), video.group(0)
    assert 'data-width="620"' in video.group(0)
    imgs = re.findall(r"<img class=\"plot\"[^>]*src=\"data:image/png;base64,", dom)
    assert len(imgs) == 4
    assert "Containment: t0 unseen since frame 14" in dom


def test_index_table_sorts_and_links_failures(experiment, tmp_path) -> None:  # type: ignore[no-untyped-def]
    index = experiment / "index.html"
    r = chromium(index.as_uri() + "#sort=run:asc", tmp_path / "p2", "--dump-dom")
    dom = r.stdout
    assert r.returncode == 0, r.stderr[-500:]
    assert re.search(r"<table class=\"sortable\" id=\"results\">", dom)
    res = dom[dom.index('id="results"'):]
    body = res[res.index("<tbody>"):res.index("</tbody>")]
    # failures come first as written; the hash sorted the table by run name in the browser
    assert re.findall(r"<td data-v=\"(bad|ok)\">", body) == ["bad", "ok"]
    r2 = chromium(index.as_uri() + "#sort=run:desc", tmp_path / "p3", "--dump-dom")
    res2 = r2.stdout[r2.stdout.index('id="results"'):]
    body2 = res2[res2.index("<tbody>"):res2.index("</tbody>")]
    assert re.findall(r"<td data-v=\"(bad|ok)\">", body2) == ["ok", "bad"]
    assert re.search(r"<ul id=\"failures\"><li><a href=\"bad/report.html\">bad</a></li>",
                     dom.replace("\n", ""))


def test_screenshot(experiment, tmp_path) -> None:  # type: ignore[no-untyped-def]
    shot = tmp_path / "shot.png"
    r = chromium((experiment / "bad" / "report.html").as_uri(), tmp_path / "p4",
                 f"--screenshot={shot}", "--window-size=1000,1400")
    assert r.returncode == 0, r.stderr[-500:]
    img = cv2.imread(str(shot))
    assert img is not None and img.shape[:2] == (1400, 1000)
    assert img.std() > 10  # a page, not a blank
