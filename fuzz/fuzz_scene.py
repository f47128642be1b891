"""atheris fuzz target: the scene-script reader (``scenes.script.load_script``).

The input bytes are written to a file and read back with :func:`load_script`, so the decoding
path (UTF-8, JSON, numbers) is fuzzed too. Only :class:`~scenes.script.ScriptError` may escape;
anything else is a crash. See fuzz/README.md for how to run it.
"""

from __future__ import annotations

import os
import sys
import tempfile

import atheris

with atheris.instrument_imports(include=["scenes"]):
    from scenes.script import ScriptError, load_script

_DIR = tempfile.mkdtemp(prefix="fuzz-scene-", dir="/dev/shm" if os.path.isdir("/dev/shm")
                        else None)
_PATH = os.path.join(_DIR, "input.scene.json")


def test_one_input(data: bytes) -> None:
    with open(_PATH, "wb") as f:
        f.write(data)
    try:
        s = load_script(_PATH)
    except ScriptError as e:
        assert "\n" not in str(e), str(e)  # one line for the CLI
        return
    assert s.n_frames >= 2 and len(set(s.ids)) == len(s.ids)


def main() -> None:
    atheris.Setup(sys.argv, test_one_input)
    atheris.Fuzz()


if __name__ == "__main__":
    main()
