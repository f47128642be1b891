"""``g2tr demo`` end to end (without the videos, which test_overlay covers, to stay fast)."""

from __future__ import annotations

import io
import json

import pytest

from experiments.demo import box_iou_inclusive, run_demo


def test_iou_inclusive_closed_form() -> None:
    assert box_iou_inclusive([0, 0, 9, 9], [0, 0, 9, 9]) == 1.0
    # 10x10 boxes overlapping in 5x10 pixels: 50 / (100 + 100 - 50)
    assert box_iou_inclusive([0, 0, 9, 9], [5, 0, 14, 9]) == pytest.approx(50 / 150)
    assert box_iou_inclusive([0, 0, 9, 9], [10, 0, 19, 9]) == 0.0


def test_demo_prints_answers_and_writes_the_run(tmp_path) -> None:  # type: ignore[no-untyped-def]
    buf = io.StringIO()
    assert run_demo(tmp_path, quiet=True, overlay=False, out=buf) == 0
    text = buf.getvalue()
    assert "Query 1: 'Remove the cloth that I wiped the table with'" in text
    assert "Query 2: 'Give me the ball'" in text
    for head in ("Observed by:", "Answered:", "How sure:", "Scored:", "Why:", "Asked:"):
        assert text.count(head) == 2, head
    run = json.loads((tmp_path / "run.json").read_text())
    assert run["format"] == "g2tr-run/1" and len(run["queries"]) == 2
    assert run["models"] in ("simulated", "oracle", "oracle+simulated")
    for q in run["queries"]:
        assert (tmp_path / q["log"]).is_file()
        assert f"p = {q['answer']['p']:.2f}" in text
        assert isinstance(q["truth"]["correct"], bool)
    page = (tmp_path / "report.html").read_text()
    assert page.count("<section class='query'") == 2
