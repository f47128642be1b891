"""Scene folders for the truth-reading sources: the hand-made fixture and the scene library's
truth (simulated by ``scenes``, written without video, so the tests stay fast)."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

FIXTURE = Path(__file__).parent / "data" / "fixture_scene"


def _library_dirs(root: Path) -> list[Path]:
    try:
        import scenes
    except ImportError:  # scenes not importable: the fixture alone
        return []
    out = []
    for p in scenes.library_scenes():
        d = root / p.name.replace(".scene.json", "")
        d.mkdir()
        world = scenes.simulate(p)
        (d / "truth.json").write_text(json.dumps(scenes.truth_dict(world)))
        (d / "scene.json").write_text(p.read_text())
        out.append(d)
    return out


@pytest.fixture(scope="session")
def scene_dirs(tmp_path_factory: pytest.TempPathFactory) -> list[Path]:
    """The fixture scene and every library scene, as folders with truth.json and scene.json."""
    return [FIXTURE, *_library_dirs(tmp_path_factory.mktemp("library"))]


@pytest.fixture
def rng() -> np.random.Generator:
    return np.random.default_rng(20240607)
