"""Methods and observation sources by name, built on Python entry points.

A *method* answers a query from an observation log (``ground(log, query, video_path=None,
[cards=None]) -> dict``, the ``g2tr ground --json`` object); a *source* turns a rendered scene
folder and a query index into a log (``fn(scene_dir, query_index, rng) -> (video line,
records)``). Both are found in the installed distributions' entry points, groups
:data:`METHODS_GROUP` and :data:`SOURCES_GROUP`, so another package adds one in its own
``pyproject.toml`` without touching this code::

    [project.entry-points."g2tr_belief.methods"]
    mine = "my_package.grounding:ground"

    [project.entry-points."g2tr_belief.sources"]
    my-vlm = "my_package.observe:records"

and ``g2tr ground --method mine`` / ``g2tr observe DIR --models my-vlm`` use it. The built-ins
(``belief``, ``belief-adaptive``, ``g2tr``, ``dtvg``; ``oracle``, ``simulated``, ``opencv``) are
declared through the same groups in this project's ``pyproject.toml``; :data:`BUILTIN_METHODS` and
:data:`BUILTIN_SOURCES` hold the same declarations, the fallback for a source checkout that was
never (re)installed. Two distributions declaring one name differently is an error when that name
is looked up (naming both), never a silent choice.
"""

from __future__ import annotations

import importlib
import importlib.metadata
import re
from collections.abc import Callable, Mapping
from dataclasses import dataclass
from typing import Any

__all__ = ["METHODS_GROUP", "SOURCES_GROUP", "BUILTIN_METHODS", "BUILTIN_SOURCES",
           "RegistryError", "Entry", "entries", "method_names", "get_method", "source_names",
           "get_source", "register_method"]

METHODS_GROUP = "g2tr_belief.methods"
SOURCES_GROUP = "g2tr_belief.sources"

#: The project's own methods, as declared in pyproject.toml (name -> ``module:attribute``).
BUILTIN_METHODS: Mapping[str, str] = {
    "belief": "experiments.methods.belief:ground",
    "belief-adaptive": "experiments.methods.adaptive:ground",
    "g2tr": "experiments.methods.g2tr:ground",
    "dtvg": "experiments.methods.g2tr:ground_dtvg",
    "rtvg": "experiments.methods.g2tr:ground_rtvg",
    "bytetrack": "experiments.methods.propagate:ground_bytetrack",
    "norfair": "experiments.methods.propagate:ground_norfair",
}
#: The project's own observation sources, as declared in pyproject.toml.
BUILTIN_SOURCES: Mapping[str, str] = {
    "oracle": "models.sources:oracle",
    "simulated": "models.sources:simulated",
    "opencv": "models.sources:opencv",
}
#: The distribution that declares the built-ins.
PROJECT = "g2tr-belief"

_BUILTINS = {METHODS_GROUP: BUILTIN_METHODS, SOURCES_GROUP: BUILTIN_SOURCES}
_KIND = {METHODS_GROUP: "method", SOURCES_GROUP: "source"}
_VALUE_RE = re.compile(r"[A-Za-z_][A-Za-z0-9_]*(\.[A-Za-z_][A-Za-z0-9_]*)*"
                       r":[A-Za-z_][A-Za-z0-9_]*(\.[A-Za-z_][A-Za-z0-9_]*)*")

#: Methods added in this process by :func:`register_method` (tests, notebooks).
_RUNTIME_METHODS: dict[str, Callable[..., dict[str, Any]]] = {}


class RegistryError(ValueError):
    """An unknown name, a name two distributions declare differently, or an entry point that does
    not load."""


@dataclass(frozen=True, slots=True)
class Entry:
    """One declared method or source: ``value`` is ``module:attribute``; ``dists`` names the
    distributions declaring it (``"(built-in)"`` for the fallback), ``clash`` other values
    declared for the same name."""

    name: str
    value: str
    dists: tuple[str, ...]
    clash: tuple[tuple[str, str], ...] = ()

    def load(self) -> Callable[..., Any]:
        """Import the object; a :class:`RegistryError` naming the entry when that fails."""
        if self.clash:
            who = "; ".join([f"{self.value} ({', '.join(self.dists)})",
                             *(f"{v} ({d})" for v, d in self.clash)])
            raise RegistryError(f"{self.name!r} is declared differently by several "
                                f"distributions: {who}")
        if not _VALUE_RE.fullmatch(self.value):
            raise RegistryError(f"{self.name!r}: bad entry point {self.value!r} "
                                f"(expected module:attribute)")
        mod, _, attr = self.value.partition(":")
        try:
            obj: Any = importlib.import_module(mod)
            for part in attr.split("."):
                obj = getattr(obj, part)
        except (ImportError, AttributeError) as e:
            raise RegistryError(f"{self.name!r} ({self.value}, from {', '.join(self.dists)}) "
                                f"does not load: {e}") from None
        if not callable(obj):
            raise RegistryError(f"{self.name!r} ({self.value}) is not callable")
        return obj  # type: ignore[no-any-return]


def _dist_name(ep: importlib.metadata.EntryPoint) -> str:
    name = getattr(getattr(ep, "dist", None), "name", None)
    return str(name) if name else "(unknown distribution)"


def entries(group: str) -> dict[str, Entry]:
    """Every name declared in ``group``: the built-ins, then the installed entry points.

    An installed entry point with a built-in's name and value (this project's own, installed)
    is the same entry; one with another value is a clash, reported when the name is loaded.
    """
    found: dict[str, Entry] = {n: Entry(n, v, ("(built-in)",))
                               for n, v in _BUILTINS.get(group, {}).items()}
    for ep in importlib.metadata.entry_points(group=group):
        dist = _dist_name(ep)
        old = found.get(ep.name)
        if old is None:
            found[ep.name] = Entry(ep.name, ep.value, (dist,))
        elif old.value == ep.value:
            if dist not in old.dists:
                found[ep.name] = Entry(old.name, old.value, (*old.dists, dist), old.clash)
        elif (ep.value, dist) not in old.clash:
            found[ep.name] = Entry(old.name, old.value, old.dists, (*old.clash, (ep.value, dist)))
    return found


def _load(group: str, name: str, known: list[str]) -> Callable[..., Any]:
    found = entries(group)
    if name not in found:
        raise RegistryError(f"unknown {_KIND[group]} {name!r} (known: {', '.join(known)})")
    return found[name].load()


def method_names() -> list[str]:
    """The methods' names, sorted (``belief``, ``dtvg``, ``g2tr`` and any installed ones)."""
    return sorted({*entries(METHODS_GROUP), *_RUNTIME_METHODS})


def get_method(name: str) -> Callable[..., dict[str, Any]]:
    """The method called ``name``; a :class:`RegistryError` naming the known ones otherwise."""
    if name in _RUNTIME_METHODS:
        return _RUNTIME_METHODS[name]
    return _load(METHODS_GROUP, name, method_names())


def register_method(name: str, method: Callable[..., dict[str, Any]]) -> None:
    """Add a method in this process only (a package adds one for good with an entry point).

    Raises
    ------
    RegistryError
        when ``name`` is taken (declared, or registered with another function).
    """
    if name in entries(METHODS_GROUP) or _RUNTIME_METHODS.get(name, method) is not method:
        raise RegistryError(f"method {name!r} is already registered")
    _RUNTIME_METHODS[name] = method


def source_names() -> list[str]:
    """The observation sources' names: the built-ins in their order, then installed ones, sorted."""
    found = entries(SOURCES_GROUP)
    return [*BUILTIN_SOURCES, *sorted(n for n in found if n not in BUILTIN_SOURCES)]


def get_source(name: str) -> Callable[..., Any]:
    """The source called ``name``; a :class:`RegistryError` naming the known ones otherwise."""
    return _load(SOURCES_GROUP, name, source_names())
