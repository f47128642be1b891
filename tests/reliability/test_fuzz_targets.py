"""The fuzz targets of fuzz/ still run (a few hundred inputs each; the long runs are in
fuzz/README.md). Skipped where atheris (the optional ``fuzz`` extra) is not installed."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]


@pytest.mark.parametrize("target", ["log", "scene"])
def test_fuzz_target_runs_clean_on_its_seeds(tmp_path: Path, target: str) -> None:
    pytest.importorskip("atheris")
    r = subprocess.run([sys.executable, str(ROOT / "fuzz" / f"fuzz_{target}.py"),
                        str(tmp_path), str(ROOT / "fuzz" / "seeds" / target), "-runs=300",
                        f"-artifact_prefix={tmp_path}/crash-"], cwd=ROOT, capture_output=True,
                       text=True, timeout=120)
    assert r.returncode == 0, r.stderr[-2000:]
    assert "Done 300 runs" in r.stderr
    assert not list(tmp_path.glob("crash-*"))
