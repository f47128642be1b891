"""The engine needs none of the libraries the adapters read or write, and says which to install."""

from __future__ import annotations

import subprocess
import sys

import pytest

from g2tr_belief.adapters import AdapterError, to_supervision

OPTIONAL = ("supervision", "ultralytics", "av", "trackeval", "motmetrics", "sam2", "torch")


def test_engine_imports_no_optional_library() -> None:
    code = ("import sys, g2tr_belief, g2tr_belief.adapters, g2tr_belief.viz; "
            f"print(sorted({{m.split('.')[0] for m in sys.modules}} & set({OPTIONAL!r})))")
    r = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120,
                       check=True)
    assert r.stdout.strip() == "[]" and r.stderr == ""


def test_missing_supervision_is_named(monkeypatch) -> None:  # type: ignore[no-untyped-def]
    monkeypatch.setitem(sys.modules, "supervision", None)
    with pytest.raises(AdapterError, match=r"needs the optional library 'supervision': pip "
                                           r"install 'g2tr-belief\[peers\]'"):
        to_supervision([], 0)
