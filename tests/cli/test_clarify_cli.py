"""`g2tr ground --json` adds "clarify" when a question is worth asking; `--interactive` asks it."""

import io
import json
import sys
from pathlib import Path

import pytest

from experiments.cli import main

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "engine"))
from test_clarify import RIGHT, two_cups  # noqa: E402


def test_json_adds_clarify_when_split(tmp_path, capsys):
    assert main(["ground", str(two_cups(tmp_path)), "--instruction", "Give me the cup",
                 "--json"]) == 0
    d = json.loads(capsys.readouterr()[0])
    c = d["clarify"]
    assert c["question"] == "Which one: on the left or on the right?"
    assert [o["answer"] for o in c["options"]] == ["on the left", "on the right"]
    assert all(len(o["ids"]) == 1 and o["ids"][0].startswith("t") for o in c["options"])
    assert sum(o["p"] for o in c["options"]) <= 1 + 1e-9


def test_interactive_asks_and_answers_again(tmp_path, capsys, monkeypatch):
    monkeypatch.setattr(sys, "stdin", io.StringIO("2\n"))
    assert main(["ground", str(two_cups(tmp_path)), "--instruction", "Give me the cup",
                 "--json", "--interactive"]) == 0
    out, err = capsys.readouterr()
    d = json.loads(out)
    assert d["box"] == pytest.approx(RIGHT) and "clarify" not in d
    assert "Which one: on the left or on the right?" in err and "  2. on the right" in err
