"""HTML pages: self-contained, escaped, failures first."""

from __future__ import annotations

import base64
import re

from g2tr_belief.viz.report import RunSection, index_page, png_data_uri, run_page

PNG = b"\x89PNG\r\n\x1a\n" + b"0" * 16


def test_run_page_embeds_plots_and_escapes_text() -> None:
    sec = RunSection(instruction="give <b>me</b> the ball",
                     answer={"frame": 9, "box": [1.0, 2.0, 3.0, 4.0], "p": 0.8125,
                             "candidates": [{"id": "t1", "p": 0.8125, "box": [1, 2, 3, 4],
                                             "carrier": "t2"}], "event_seconds": None},
                     explain="Answer: t1 <script>alert(1)</script>",
                     plots={"event": PNG, "identity": PNG}, verdict="right", correct=True)
    page = run_page("run", [sec], video="overlay.mp4")
    assert "<script>alert(1)</script>" not in page
    assert "&lt;script&gt;alert(1)&lt;/script&gt;" in page
    assert "give &lt;b&gt;me&lt;/b&gt;" in page
    uris = re.findall(r"src='data:image/png;base64,([A-Za-z0-9+/=]+)'", page)
    assert [base64.b64decode(u) for u in uris] == [PNG, PNG]
    assert "<source src='overlay.mp4' type='video/mp4'>" in page
    assert "<a href='overlay.mp4'>overlay.mp4</a> (H.264)" in page
    assert "p = <b>0.81</b>" in page and "hidden in t2" in page
    assert png_data_uri(PNG) == "data:image/png;base64," + base64.b64encode(PNG).decode()


def test_video_data_uri_when_given_bytes() -> None:
    page = run_page("r", [], video="x.mp4", video_data=b"\x1aE\xdf\xa3")
    assert "data:video/mp4;base64,GkXfow==" in page and "x.mp4" not in page


def test_mp4v_video_is_linked_not_played() -> None:
    page = run_page("r", [], video="overlay.mp4", playable=False)
    assert "<video" not in page
    assert "<a href='overlay.mp4'>overlay.mp4</a> (mp4v: install PyAV" in page


def test_index_lists_failures_first_with_links() -> None:
    rows = [{"run": "a", "p": 0.9, "correct": True, "report": "a/report.html"},
            {"run": "b", "p": 0.4, "correct": False, "report": "b/report.html"},
            {"run": "c", "p": 0.7, "correct": None}]
    page = index_page("exp", ["run", "p", "correct"], rows)
    assert "3 runs, 2 scored, 1 failures." in page
    fails = re.search(r"<ul id='failures'>(.*?)</ul>", page, re.S)
    assert fails is not None and "href='b/report.html'" in fails.group(1)
    assert "href='a/report.html'" not in fails.group(1)
    body = page[page.index("<tbody>"):page.index("</tbody>")]
    order = re.findall(r"<tr[^>]*><td data-v='([abc])'", body)
    assert order == ["b", "a", "c"]
    assert "<tr class='fail'><td data-v='b'>" in body
    assert "<td data-v='0.4'>0.400</td>" in body
