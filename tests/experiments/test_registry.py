"""Methods and observation sources by entry point (experiments.registry): the built-ins, a third
party's distribution appearing in ``g2tr ground --method`` and ``g2tr observe --models``, and
clashes."""

from __future__ import annotations

import importlib.metadata
import json
import sys
import textwrap
import tomllib
from pathlib import Path

import pytest

from experiments import registry
from experiments.cli import main
from experiments.methods import belief, g2tr
from models import sources

ROOT = Path(__file__).resolve().parents[2]
DATA = ROOT / "tests" / "data"

PLUGIN = '''
from g2tr_belief.observations import Detections, VideoInfo


def ground(log, query, video_path=None):
    """Answers the first detection's box, whatever the instruction says."""
    d = next(r for r in log.records if isinstance(r, Detections))
    box = [float(x) for x in d.boxes[0]]
    return {"frame": log.video.current_frame, "box": box, "p": 0.25,
            "candidates": [{"id": "first", "p": 0.25, "box": box, "carrier": None}],
            "event_seconds": None, "method": "first-box", "noun": query.object_class}


def records(scene_dir, query_index, rng):
    """One detection on the last frame, at a box set by the query index."""
    k = 10 * (query_index + 1)
    return (VideoInfo(source="video", fps=10.0, size=(64, 48), n_frames=5),
            [Detections(source="plugin", frame=4, boxes=[[k, k, k + 8, k + 6]], scores=[0.9],
                        labels=["cup"])])
'''


def _fake_distribution(root: Path, name: str, entry_points: str, module: str = "") -> None:
    """A distribution on ``root`` as pip would install it: ``NAME-1.0.dist-info`` with its
    METADATA and entry_points.txt, and optionally the module ``NAME_plugin.py``."""
    info = root / f"{name}-1.0.dist-info"
    info.mkdir(parents=True)
    (info / "METADATA").write_text(f"Metadata-Version: 2.1\nName: {name}\nVersion: 1.0\n")
    (info / "entry_points.txt").write_text(textwrap.dedent(entry_points))
    if module:
        (root / f"{name}_plugin.py").write_text(module)


@pytest.fixture
def third_party(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> Path:
    site = tmp_path / "site"
    _fake_distribution(site, "acme", """
        [g2tr_belief.methods]
        first-box = acme_plugin:ground

        [g2tr_belief.sources]
        acme-cam = acme_plugin:records
        """, PLUGIN)
    monkeypatch.syspath_prepend(str(site))
    yield site
    sys.modules.pop("acme_plugin", None)


def _declared(group: str) -> dict[str, str]:
    doc = tomllib.loads((ROOT / "pyproject.toml").read_text(encoding="utf-8"))
    return dict(doc["project"]["entry-points"][group])


def test_pyproject_declares_exactly_the_builtins() -> None:
    """The fallback for an uninstalled checkout is the same table as the installed metadata."""
    assert _declared(registry.METHODS_GROUP) == dict(registry.BUILTIN_METHODS)
    assert _declared(registry.SOURCES_GROUP) == dict(registry.BUILTIN_SOURCES)
    doc = tomllib.loads((ROOT / "pyproject.toml").read_text(encoding="utf-8"))
    assert doc["project"]["scripts"]["g2tr"] == "experiments.cli:main"


def test_installed_metadata_matches_pyproject() -> None:
    try:
        dist = importlib.metadata.distribution(registry.PROJECT)
    except importlib.metadata.PackageNotFoundError:
        pytest.skip("g2tr-belief is not installed (the built-in fallback is used)")
    eps = {(e.group, e.name): e.value for e in dist.entry_points}
    if not any(g == registry.METHODS_GROUP for g, _ in eps):
        pytest.skip("the installed metadata predates the entry points: pip install -e . again")
    for group in (registry.METHODS_GROUP, registry.SOURCES_GROUP):
        installed = {n: v for (g, n), v in eps.items() if g == group}
        if installed != _declared(group) and installed.items() <= _declared(group).items():
            pytest.skip("the installed metadata predates entry points added since: "
                        "pip install -e . again")
        assert installed == _declared(group)
    assert eps[("console_scripts", "g2tr")] == "experiments.cli:main"


def test_builtins_resolve_to_the_project_functions() -> None:
    assert registry.get_method("belief") is belief.ground
    assert registry.get_method("g2tr") is g2tr.ground
    assert registry.get_method("dtvg") is g2tr.ground_dtvg
    assert registry.method_names()[:7] == ["belief", "belief-adaptive", "bytetrack", "dtvg",
                                           "g2tr", "norfair", "rtvg"]
    assert registry.get_method("rtvg") is g2tr.ground_rtvg
    assert registry.source_names()[:3] == ["oracle", "simulated", "opencv"]
    assert registry.get_source("simulated") is sources.simulated
    with pytest.raises(registry.RegistryError, match=r"unknown source 'nope' \(known: oracle, "
                                                     r"simulated, opencv\)"):
        registry.get_source("nope")


def test_builtins_without_any_installed_metadata(monkeypatch: pytest.MonkeyPatch) -> None:
    """A source checkout never installed: no entry points at all, the fallback still works."""
    monkeypatch.setattr(importlib.metadata, "entry_points", lambda **kw: ())
    assert registry.method_names() == ["belief", "belief-adaptive", "bytetrack", "dtvg", "g2tr",
                                       "norfair", "rtvg"]
    assert registry.get_method("dtvg") is g2tr.ground_dtvg
    assert registry.source_names() == ["oracle", "simulated", "opencv"]


def test_a_third_party_method_appears_in_g2tr_ground(third_party: Path, capsys) -> None:
    assert registry.entries(registry.METHODS_GROUP)["first-box"].dists == ("acme",)
    code = main(["ground", str(DATA / "visible_pick.jsonl"), "--instruction",
                 "Give me the cup I moved", "--method", "first-box", "--json"])
    out, err = capsys.readouterr()
    assert code == 0, err
    d = json.loads(out)
    assert (d["method"], d["p"], d["noun"], d["frame"]) == ("first-box", 0.25, "cup", 99)
    assert d["dropped_records"] == 0
    # it is listed where the methods are named: --help, and an unknown name's message
    with pytest.raises(SystemExit):
        main(["ground", "--help"])
    assert "first-box" in capsys.readouterr().out
    code = main(["ground", str(DATA / "visible_pick.jsonl"), "--instruction", "x",
                 "--method", "nope"])
    assert code == 2
    assert ("unknown method 'nope' (known: belief, belief-adaptive, bytetrack, dtvg, first-box, "
            "g2tr, norfair, rtvg)") in \
        capsys.readouterr().err


def test_a_third_party_source_appears_in_g2tr_observe(third_party: Path, tmp_path: Path,
                                                      capsys) -> None:
    scene = tmp_path / "scene"
    scene.mkdir()
    assert main(["observe", str(scene), "--models", "acme-cam", "--query", "1"]) == 0
    path = Path(capsys.readouterr().out.strip())
    assert path == scene / "observations-acme-cam-q1.jsonl"
    lines = [json.loads(x) for x in path.read_text().splitlines()]
    assert lines[0]["kind"] == "video" and lines[1]["boxes"] == [[20, 20, 28, 26]]
    assert main(["ground", str(path), "--instruction", "the cup", "--method", "first-box",
                 "--json"]) == 0
    assert json.loads(capsys.readouterr().out)["box"] == [20.0, 20.0, 28.0, 26.0]


def test_an_unknown_source_is_an_argparse_error(capsys) -> None:
    with pytest.raises(SystemExit) as e:
        main(["observe", ".", "--models", "acme-cam", "--query", "0"])
    assert e.value.code == 2
    assert "invalid choice: 'acme-cam'" in capsys.readouterr().err


def test_two_distributions_declaring_one_name_differently(tmp_path: Path,
                                                          monkeypatch: pytest.MonkeyPatch,
                                                          capsys) -> None:
    _fake_distribution(tmp_path, "rival", """
        [g2tr_belief.methods]
        g2tr = rival_plugin:ground
        """)
    monkeypatch.syspath_prepend(str(tmp_path))
    with pytest.raises(registry.RegistryError, match=r"'g2tr' is declared differently by "
                                                     r"several distributions: experiments\."
                                                     r"methods\.g2tr:ground .*rival_plugin:"
                                                     r"ground \(rival\)"):
        registry.get_method("g2tr")
    assert registry.get_method("dtvg") is g2tr.ground_dtvg  # the rest still works
    code = main(["ground", str(DATA / "visible_pick.jsonl"), "--instruction", "x",
                 "--method", "g2tr"])
    assert code == 2 and "declared differently" in capsys.readouterr().err


def test_an_entry_point_that_does_not_load_is_named(tmp_path: Path,
                                                    monkeypatch: pytest.MonkeyPatch) -> None:
    _fake_distribution(tmp_path, "broken", """
        [g2tr_belief.methods]
        broken = broken_missing_module:ground
        """)
    monkeypatch.syspath_prepend(str(tmp_path))
    with pytest.raises(registry.RegistryError, match=r"'broken' \(broken_missing_module:ground,"
                                                     r" from broken\) does not load"):
        registry.get_method("broken")
