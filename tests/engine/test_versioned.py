"""The one reader of versioned JSON (g2tr_belief.versioned) and the readers built on it."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from g2tr_belief.versioned import FormatError, check_format, load_versioned, parse_format, read_json


def test_parse_format() -> None:
    assert parse_format("g2tr-log/12") == ("g2tr-log", 12)
    assert parse_format("g2tr-log") is None
    assert parse_format("g2tr-log/1.0") is None
    assert parse_format(3) is None


@pytest.mark.parametrize(("value", "msg"), [
    ("fam/2", r"f\.json: \$\.format: version 2 is newer than this reader \(fam/1\)"),
    ("other/1", r"f\.json: \$\.format: expected 'fam/1', got 'other/1'"),
    ("fam/x", r"f\.json: \$\.format: expected 'fam/1', got 'fam/x'"),
    (7, r"f\.json: \$\.format: expected a string like 'fam/1', got int"),
    (None, r"f\.json: \$\.format: missing: expected 'fam/1'"),
])
def test_check_format_refusals_name_file_and_field(value: object, msg: str) -> None:
    with pytest.raises(FormatError, match=msg):
        check_format(value, "fam", 1, file="f.json", path="$.format")


def test_check_format_accepts_older_and_current_versions() -> None:
    assert check_format("fam/1", "fam", 3) == 1
    assert check_format("fam/3", "fam", 3) == 3
    assert check_format(None, "fam", 3, required=False) is None
    with pytest.raises(FormatError, match="version 1 is older"):
        check_format("fam/1", "fam", 3, oldest=2)


def test_error_factory_gives_the_readers_own_error() -> None:
    class Mine(ValueError):
        pass

    with pytest.raises(Mine, match=r"^x\.json format version 9"):
        check_format("fam/9", "fam", 1, file="x.json",
                     error=lambda r, f, p: Mine(f"{f} {p} {r}"))


def test_read_json_failures_name_the_file(tmp_path: Path) -> None:
    cases = {"empty.json": b"  \n", "bad.json": b'{"a": ', "bin.json": b'{"a": "\xff"}'}
    for name, raw in cases.items():
        (tmp_path / name).write_bytes(raw)
    with pytest.raises(FormatError, match=r"empty\.json: empty file: expected a thing"):
        read_json(tmp_path / "empty.json", what="a thing")
    with pytest.raises(FormatError, match=r"bad\.json: not valid JSON \(.* at line 1\)"):
        read_json(tmp_path / "bad.json")
    with pytest.raises(FormatError, match=r"bin\.json: not UTF-8 text \(byte 7\)"):
        read_json(tmp_path / "bin.json")
    with pytest.raises(FormatError, match=r"nope\.json: cannot read"):
        read_json(tmp_path / "nope.json")


def test_load_versioned_from_file_and_dict(tmp_path: Path) -> None:
    p = tmp_path / "d.json"
    p.write_text(json.dumps({"format": "fam/1", "x": 3}))
    v = load_versioned(p, "fam", 2)
    assert (v.data["x"], v.version, v.file) == (3, 1, str(p))
    v = load_versioned({"format": "fam/2"}, "fam", 2, file="mem")
    assert (v.version, v.file) == (2, "mem")
    p.write_text("[1, 2]")
    with pytest.raises(FormatError, match=r"d\.json: \$: expected a JSON object"):
        load_versioned(p, "fam", 1, root="$")
