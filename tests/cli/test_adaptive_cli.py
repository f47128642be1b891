"""`g2tr ground --method belief-adaptive`: the contract's keys, plus the calls it made."""

import json
from pathlib import Path

from experiments.cli import main

DATA = Path(__file__).resolve().parents[1] / "data"


def test_adaptive_method_json_and_explain(capsys):
    code = main(["ground", str(DATA / "visible_pick.jsonl"), "--instruction",
                 "Give me the cup I moved", "--json", "--method", "belief-adaptive", "--explain"])
    out, err = capsys.readouterr()
    assert code == 0, err
    d = json.loads(out)
    assert [round(x) for x in d["box"]] == [270, 270, 330, 330]
    assert d["p"] >= 0.9 and d["stopped"].startswith("MAP p")
    assert d["calls"][0]["question"] == "detector stream at 34 frames (0..99)"
    assert d["model_s"] == 0.0 and d["dropped_records"] == 0
    assert err.splitlines()[0] == "model calls (1, 0.0 model s):"
    assert err.splitlines()[-1] == "stopped: " + d["stopped"]


def test_belief_json_has_no_new_keys(capsys):
    """A query that needs none of the adaptive keys prints the same keys as before (with the
    event time's credible interval, issue 16)."""
    main(["ground", str(DATA / "visible_pick.jsonl"), "--instruction", "Give me the cup I moved",
          "--json"])
    d = json.loads(capsys.readouterr()[0])
    assert set(d) == {"frame", "box", "p", "candidates", "event_seconds", "event_interval",
                      "dropped_records"}
