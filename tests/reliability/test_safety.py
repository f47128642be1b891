"""Safety of inputs (issue 6, item 7): nothing a user passes is unpickled, evaluated or loaded
with ``torch.load`` without ``weights_only=True``; output paths stay inside the folder asked for."""

from __future__ import annotations

import ast
import json
from pathlib import Path

import pytest

from experiments.batch import BatchError, job_dir

ROOT = Path(__file__).resolve().parents[2]
PACKAGES = ("g2tr_belief", "models", "scenes", "experiments")


def _sources() -> list[Path]:
    return sorted(p for pkg in PACKAGES for p in (ROOT / pkg).rglob("*.py"))


def _calls(tree: ast.AST) -> list[tuple[str, ast.Call]]:
    out = []
    for node in ast.walk(tree):
        if isinstance(node, ast.Call):
            f = node.func
            name = f.attr if isinstance(f, ast.Attribute) else f.id if isinstance(f, ast.Name) \
                else ""
            owner = f.value.id if isinstance(f, ast.Attribute) and isinstance(f.value, ast.Name) \
                else ""
            out.append((f"{owner}.{name}" if owner else name, node))
    return out


def test_the_sources_are_found() -> None:
    names = {p.name for p in _sources()}
    assert {"observations.py", "script.py", "batch.py", "cli.py"} <= names


@pytest.mark.parametrize("path", _sources(), ids=lambda p: str(p.relative_to(ROOT)))
def test_no_unsafe_deserialisation_or_evaluation(path: Path) -> None:
    tree = ast.parse(path.read_text(encoding="utf-8"), filename=str(path))
    for node in ast.walk(tree):
        if isinstance(node, ast.Import | ast.ImportFrom):
            mods = [a.name for a in node.names] if isinstance(node, ast.Import) else [node.module]
            for m in mods:
                assert (m or "").split(".")[0] not in ("pickle", "cPickle", "dill", "marshal",
                                                       "shelve", "joblib"), \
                    f"{path}:{node.lineno}: imports {m}"
    for name, call in _calls(tree):
        where = f"{path}:{call.lineno}"
        assert name not in ("eval", "exec", "compile", "__import__"), f"{where}: {name}()"
        assert name != "yaml.load", f"{where}: yaml.load (use yaml.safe_load)"
        if name in ("np.load", "numpy.load"):
            assert not any(k.arg == "allow_pickle" and not (isinstance(k.value, ast.Constant)
                                                            and k.value.value is False)
                           for k in call.keywords), f"{where}: np.load with allow_pickle"
        if name == "torch.load" or name.endswith(".load") and name.startswith("torch"):
            assert any(k.arg == "weights_only" and isinstance(k.value, ast.Constant) and
                       k.value.value is True for k in call.keywords), \
                f"{where}: torch.load without weights_only=True"
        if name in ("subprocess.run", "subprocess.Popen", "subprocess.call", "os.system"):
            assert name != "os.system", f"{where}: os.system"
            assert not any(k.arg == "shell" and isinstance(k.value, ast.Constant) and
                           k.value.value is True for k in call.keywords), f"{where}: shell=True"


def test_checkpoints_and_results_are_json_not_pickle(tmp_path: Path) -> None:
    from g2tr_belief import Belief, read_log

    b = Belief.from_log(read_log(ROOT / "tests" / "data" / "released.jsonl"))
    b.save(tmp_path / "b.json")
    json.loads((tmp_path / "b.json").read_text())  # plain JSON, nothing executable


@pytest.mark.parametrize("bad", ["../../etc", "/abs", "a/../../b", ".."])
def test_batch_job_folders_stay_inside_the_root(tmp_path: Path, bad: str) -> None:
    with pytest.raises(BatchError):
        job_dir(tmp_path / "runs", bad)


def test_run_writes_into_the_folder_asked_for(tmp_path: Path) -> None:
    """``g2tr run SCENE --out DIR``: everything lands under DIR, whatever the scene's name."""
    import scenes
    from experiments.cli import main

    d = json.loads(scenes.library_path("move").read_text())
    d["name"] = "../../escaped"
    scene = tmp_path / "in" / "s.scene.json"
    scene.parent.mkdir()
    scene.write_text(json.dumps(d))
    out = tmp_path / "out"
    before = {p for p in tmp_path.rglob("*")}
    assert main(["run", str(scene), "--query", "0", "--out", str(out), "--json"]) == 0
    new = {p for p in tmp_path.rglob("*")} - before
    assert new and all(p == out or out in p.parents for p in new), sorted(map(str, new))
    assert not (tmp_path.parent / "escaped").exists()
