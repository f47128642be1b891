"""Contract: a singular request prints the same ``g2tr ground --json`` object as before plurals
(``tests/data/golden/ground_singular.json``, written by the CLI before ``Query.count`` existed),
and only a plural request adds ``answers`` / ``answers_p``.

An engine change that moves these answers on purpose rewrites the file with
``PYTHONPATH=. python tests/cli/test_plural_contract.py --write`` (and says so in its commit)."""

import json
import math
from pathlib import Path

import pytest

from experiments.cli import main

DATA = Path(__file__).resolve().parents[1] / "data"
GOLDEN = json.loads((DATA / "golden" / "ground_singular.json").read_text())


def _same(a, b, path="$"):
    """Equal JSON, floats to 1e-9 relative (the engine's arithmetic, not its format)."""
    if isinstance(a, float) or isinstance(b, float):
        assert isinstance(a, (int, float)) and isinstance(b, (int, float)), path
        assert math.isclose(a, b, rel_tol=1e-9, abs_tol=1e-12), f"{path}: {a} != {b}"
    elif isinstance(a, dict):
        assert isinstance(b, dict) and list(a) == list(b), f"{path}: keys {list(a)} != {list(b)}"
        for k in a:
            _same(a[k], b[k], f"{path}.{k}")
    elif isinstance(a, list):
        assert isinstance(b, list) and len(a) == len(b), f"{path}: lengths"
        for i, (x, y) in enumerate(zip(a, b, strict=True)):
            _same(x, y, f"{path}[{i}]")
    else:
        assert a == b, f"{path}: {a!r} != {b!r}"


def ground(capsys, name, instruction):
    code = main(["ground", str(DATA / f"{name}.jsonl"), "--instruction", instruction, "--json"])
    out, err = capsys.readouterr()
    assert code == 0, err
    return json.loads(out)


@pytest.mark.parametrize("key", sorted(GOLDEN))
def test_singular_request_prints_the_json_it_printed_before_plurals(capsys, key):
    name, instruction = key.split("|", 1)
    got = ground(capsys, name, instruction)
    assert "answers" not in got and "answers_p" not in got
    _same(got, GOLDEN[key])


def test_plural_request_adds_answers_and_keeps_the_contract_keys(capsys):
    d = ground(capsys, "visible_pick", "Give me all the cups")
    assert set(GOLDEN["visible_pick|Give me the cup I moved"]) <= set(d)
    # three cups, each seen as a cup in every frame: every one is a member, p = 1
    assert [[round(x) for x in a["box"]] for a in d["answers"]] == [
        [70, 70, 130, 130], [270, 270, 330, 330], [470, 70, 530, 130]]
    assert [a["p"] for a in d["answers"]] == [1.0, 1.0, 1.0]
    assert d["box"] == d["answers"][0]["box"] and d["p"] == d["answers"][0]["p"]
    # the set's p is its raw 1 through the calibration map (PluralParams.calib_a, calib_b)
    from g2tr_belief.plural import PluralParams, calibrated

    assert d["answers_p"] == calibrated(1.0, PluralParams())


if __name__ == "__main__":  # pragma: no cover
    import subprocess
    import sys

    if sys.argv[1:] != ["--write"]:
        raise SystemExit("usage: python tests/cli/test_plural_contract.py --write")
    out = {}
    for key in GOLDEN:
        name, instruction = key.split("|", 1)
        r = subprocess.run([sys.executable, "-m", "experiments.cli", "ground",
                            str(DATA / f"{name}.jsonl"), "--instruction", instruction, "--json"],
                           capture_output=True, text=True, check=True)
        out[key] = json.loads(r.stdout)
    (DATA / "golden" / "ground_singular.json").write_text(json.dumps(out, indent=1) + "\n")
