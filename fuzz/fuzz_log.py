"""atheris fuzz target: the observation-log reader (``g2tr_belief.observations``).

Only :class:`~g2tr_belief.observations.LogError` may escape the reader; anything else is a crash.
Every input is read strictly and leniently, and what the lenient reader accepts must round-trip
through ``write_log``'s JSON (finite numbers only). See fuzz/README.md for how to run it.
"""

from __future__ import annotations

import json
import sys

import atheris

with atheris.instrument_imports(include=["g2tr_belief"]):
    from g2tr_belief.observations import LogError, parse_log_lines

VIDEO = b'{"kind": "video", "fps": 10, "size": [64, 48], "n_frames": 20}\n'


def test_one_input(data: bytes) -> None:
    # half the inputs get a valid video line first, so the fuzzer reaches the record readers
    if data[:1] and data[0] & 1:
        data = VIDEO + data[1:]
    lines = data.splitlines()
    try:
        parse_log_lines(lines, file="fuzz.jsonl")
    except LogError:
        pass
    try:
        log = parse_log_lines(lines, file="fuzz.jsonl", lenient=True)
    except LogError:
        return
    for rec in (log.video, *log.records):
        json.dumps(rec.to_dict(), allow_nan=False)  # what we accept, we can write back
    for err in log.dropped:
        assert "\n" not in str(err), str(err)  # one line for the CLI


def main() -> None:
    atheris.Setup(sys.argv, test_one_input)
    atheris.Fuzz()


if __name__ == "__main__":
    main()
