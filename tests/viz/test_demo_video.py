"""``g2tr demo`` as a user runs it: its terminal output is ours alone, and its ``overlay.mp4``
plays in headless Chromium (a ``<video>`` element reports a duration and draws a decoded frame).

The demo runs once for the module, in a subprocess, so that what C libraries write straight to
the terminal (OpenCV's and FFmpeg's warnings) is caught too.
"""

from __future__ import annotations

import os
import re
import subprocess
import sys
from pathlib import Path

import cv2
import pytest

from .test_browser import CHROMIUM, chromium

#: the beginnings of every line the demo prints (experiments/demo.py)
OURS = re.compile(r"^(g2tr demo: scene |Query \d+: |  Observed by: |  Answered: {4}|"
                  r"  How sure: {4}|  Scored: {6}|  Why:$| {4}\S| {6}\S|\d+/\d+ right\. Wrote )")


@pytest.fixture(scope="module")
def demo(tmp_path_factory: pytest.TempPathFactory) -> tuple[Path, subprocess.CompletedProcess[str]]:
    out = tmp_path_factory.mktemp("demo")
    exe = Path(sys.executable).with_name("g2tr")
    cmd = [str(exe), "demo", "--out", str(out)] if exe.is_file() else \
        [sys.executable, "-m", "experiments.demo", "--out", str(out)]
    env = {**os.environ, "HF_HUB_OFFLINE": "1"}
    r = subprocess.run(cmd, capture_output=True, text=True, timeout=300, env=env, check=False)
    assert r.returncode == 0, r.stderr[-2000:]
    return out, r


def test_demo_prints_nothing_that_is_not_ours(demo) -> None:  # type: ignore[no-untyped-def]
    out, r = demo
    assert r.stderr == ""
    lines = [ln for ln in r.stdout.splitlines() if ln.strip()]
    assert len(lines) > 10
    foreign = [ln for ln in lines if not OURS.match(ln)]
    assert foreign == []
    assert re.search(r"\d/2 right\. Wrote .*overlay\.mp4 \(H\.264\) and .*report\.html", r.stdout)
    assert not (out / "overlay.webm").exists()


@pytest.mark.skipif(CHROMIUM is None, reason="chromium is not installed")
def test_demo_overlay_plays_in_chromium(demo, tmp_path) -> None:  # type: ignore[no-untyped-def]
    out, _ = demo
    mp4 = out / "overlay.mp4"
    cap = cv2.VideoCapture(str(mp4))
    n, fps = cap.get(cv2.CAP_PROP_FRAME_COUNT), cap.get(cv2.CAP_PROP_FPS)
    w, h = int(cap.get(cv2.CAP_PROP_FRAME_WIDTH)), int(cap.get(cv2.CAP_PROP_FRAME_HEIGHT))
    cap.release()
    assert n > 0 and fps > 0
    ok, first = cv2.VideoCapture(str(mp4)).read()
    assert ok
    page = out / "play.html"
    # when the first frame is decoded ('loadeddata') the page draws it on a canvas and sums it
    # (a seek is left out: headless Chromium's virtual time does not wait for one)
    page.write_text("""<!DOCTYPE html><html><body>
<video id="v" muted preload="auto" src="overlay.mp4"></video><script>
var v = document.getElementById('v');
v.addEventListener('loadeddata', function () {
  v.dataset.duration = v.duration; v.dataset.width = v.videoWidth;
  v.dataset.height = v.videoHeight;
  var c = document.createElement('canvas'); c.width = v.videoWidth; c.height = v.videoHeight;
  var g = c.getContext('2d'); g.drawImage(v, 0, 0);
  var d = g.getImageData(0, 0, c.width, c.height).data, s = 0, s2 = 0, k = d.length / 4;
  for (var i = 0; i < d.length; i += 4) { var y = (d[i] + d[i + 1] + d[i + 2]) / 3;
    s += y; s2 += y * y; }
  v.dataset.mean = (s / k).toFixed(2);
  v.dataset.std = Math.sqrt(s2 / k - (s / k) * (s / k)).toFixed(2);
  v.dataset.state = 'decoded'; });
v.addEventListener('error', function () { v.dataset.state = 'error'; }, true);
</script></body></html>""", encoding="utf-8")
    r = chromium(page.as_uri(), tmp_path / "prof", "--allow-file-access-from-files",
                 "--dump-dom")
    assert r.returncode == 0, r.stderr[-500:]
    tag = re.search(r"<video[^>]*id=\"v\"[^>]*>", r.stdout)
    assert tag is not None, r.stdout[-500:]
    attrs = dict(re.findall(r"data-(\w+)=\"([^\"]*)\"", tag.group(0)))
    assert attrs.get("state") == "decoded", tag.group(0)
    assert float(attrs["duration"]) == pytest.approx(n / fps, abs=0.25)
    assert (int(attrs["width"]), int(attrs["height"])) == (w, h)
    # the picture OpenCV decodes there (the title card of query 1: white text on dark grey),
    # not a black or blank frame
    assert float(attrs["std"]) > 5
    assert float(attrs["mean"]) == pytest.approx(float(first.mean()), abs=2.0)
    assert float(attrs["std"]) == pytest.approx(float(first.mean(axis=2).std()), abs=2.0)
