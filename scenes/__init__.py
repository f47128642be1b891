"""Table-top scenes: scripts (CONTRACT.md §1), their simulated world, the renderer that writes a
scene folder (§2: ``video.mp4``, ``truth.json``, ``scene.json``) and a corpus generator.

``scenes`` imports nothing else of this project.
"""

from importlib import resources
from pathlib import Path

from .render import cli_render, render, render_frames, truth_dict
from .script import Action, ObjectSpec, QuerySpec, Script, ScriptError, load_script
from .world import Event, World, simulate

__all__ = [
    "load_script", "ScriptError", "Script", "ObjectSpec", "Action", "QuerySpec",
    "simulate", "World", "Event", "render", "render_frames", "truth_dict", "cli_render",
    "library_path", "library_scenes",
]


def library_path(name: str = "demo") -> Path:
    """Path of a library scene, e.g. ``library_path("demo")`` or ``"shell-game"``."""
    p = Path(str(resources.files("scenes").joinpath("library", f"{name}.scene.json")))
    if not p.is_file():
        raise FileNotFoundError(f"no library scene {name!r} at {p}")
    return p


def library_scenes() -> list[Path]:
    """All ``scenes/library/*.scene.json`` paths, sorted by name."""
    d = Path(str(resources.files("scenes").joinpath("library")))
    return sorted(d.glob("*.scene.json"))
