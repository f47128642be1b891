"""Typed cards: frozen dataclasses of numeric parameters built from JSON, checked field by field.

Both kinds of card the project reads are built here: the engine's likelihood cards
(:mod:`g2tr_belief.likelihoods`: sections of defaults, per-source overrides) and the simulated
models' noise cards (``models.cards``: one file per model, every figure with its provenance). A
card is a frozen dataclass whose parameters are declared with :func:`number` (or
:func:`probability`, :func:`count`), which records the parameter's range; :func:`read_params`
turns a JSON object of parameters into checked values, and :func:`build` into a card (from a
base card, so a partial object overrides only what it names: the per-source overrides).

A parameter's JSON is a number, or ``{"value": number, "source": "where it comes from"}``; with
``require_source`` every parameter must have that form with a non-empty source. Errors are
:class:`CardError` (or the caller's class, through ``error=``) naming the file and the JSON path
of the field: ``c.json: choice.accuracy: expected a probability in [0, 1], got 1.5``.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Collection, Mapping
from dataclasses import MISSING, Field, dataclass, field, fields, replace
from typing import Any, TypeVar

__all__ = ["CardError", "CardErrorFactory", "Spec", "Params", "number", "probability", "count",
           "parameters", "spec", "check_value", "read_params", "build"]

T = TypeVar("T")


class CardError(ValueError):
    """A bad card: which file, which JSON path, and why."""

    def __init__(self, reason: str, *, file: str | None = None, path: str | None = None) -> None:
        self.reason, self.file, self.path = reason, file, path
        where = file or "<card>"
        super().__init__(f"{where}: {path + ': ' if path else ''}{reason}")


#: ``(reason, file, json_path) -> exception``: a caller's own error class.
CardErrorFactory = Callable[[str, "str | None", "str | None"], Exception]


def _card_error(reason: str, file: str | None, path: str | None) -> Exception:
    return CardError(reason, file=file, path=path)


@dataclass(frozen=True, slots=True)
class Spec:
    """A parameter's allowed values: ``lo <= v <= hi``, a whole number when ``whole``."""

    lo: float = 0.0
    hi: float = math.inf
    whole: bool = False

    def expected(self) -> str:
        if self.whole:
            return (f"a whole number >= {self.lo:g}" if self.hi == math.inf
                    else f"a whole number in [{self.lo:g}, {self.hi:g}]")
        if (self.lo, self.hi) == (0.0, 1.0):
            return "a probability in [0, 1]"
        if self.hi == math.inf:
            return "a non-negative number" if self.lo == 0 else f"a number >= {self.lo:g}"
        return f"a number in [{self.lo:g}, {self.hi:g}]"


_SPEC = "g2tr_card_spec"


def number(default: Any = MISSING, *, lo: float = 0.0, hi: float = math.inf,
           whole: bool = False) -> Any:
    """Declare a card parameter (a dataclass field) with its range."""
    meta = {_SPEC: Spec(float(lo), float(hi), whole)}
    if default is MISSING:
        return field(metadata=meta)
    return field(default=default, metadata=meta)


def probability(default: Any = MISSING) -> Any:
    """A parameter in ``[0, 1]``."""
    return number(default, lo=0.0, hi=1.0)


def count(default: Any = MISSING, *, lo: float = 1, hi: float = math.inf) -> Any:
    """A whole-number parameter (default ``>= 1``)."""
    return number(default, lo=lo, hi=hi, whole=True)


def _param_fields(cls: type) -> list[Field[Any]]:
    return [f for f in fields(cls) if _SPEC in f.metadata]


def parameters(cls: type) -> tuple[str, ...]:
    """The parameter names of a card class, in declaration order."""
    return tuple(f.name for f in _param_fields(cls))


def spec(cls: type, name: str) -> Spec:
    """The range of parameter ``name`` of ``cls``."""
    for f in _param_fields(cls):
        if f.name == name:
            return f.metadata[_SPEC]  # type: ignore[no-any-return]
    raise KeyError(name)


def check_value(s: Spec, v: Any, *, file: str | None, path: str,
                error: CardErrorFactory | None = None) -> float | int:
    """A JSON value checked against ``s``: an ``int`` for a whole parameter, else a ``float``."""
    err = error or _card_error
    if isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v):
        raise err(f"expected a finite number, got {v!r}", file, path)
    if (s.whole and float(v) != int(v)) or not s.lo <= v <= s.hi:
        raise err(f"expected {s.expected()}, got {v!r}", file, path)
    return int(v) if s.whole else float(v)


@dataclass(frozen=True, slots=True)
class Params:
    """Checked parameter values of one card object, and the provenance of those that gave one."""

    values: Mapping[str, float | int]
    provenance: Mapping[str, str]


def read_params(cls: type, d: Any, *, file: str | None = None, path: str = "",
                complete: bool = False, require_source: bool = False,
                overrides: Mapping[str, Any] | None = None, skip: Collection[str] = (),
                error: CardErrorFactory | None = None) -> Params:
    """Check a JSON object of parameters of card class ``cls``.

    Parameters
    ----------
    d : the object, ``{name: number | {"value": number, "source": text}}``.
    file, path : named in errors (``path`` is the object's JSON path; a field's is
        ``path.name``, its value's ``path.name.value`` in the ``{"value": ...}`` form).
    complete : every parameter must be present.
    require_source : every parameter must be ``{"value": ..., "source": "non-empty"}``.
    overrides : values replacing those of ``d`` (checked the same way; calibration).
    skip : keys that are not parameters (notes, provenance), passed over.
    error : the caller's error factory (default :class:`CardError`).
    """
    err = error or _card_error
    at = (lambda k: f"{path}.{k}") if path else (lambda k: k)
    if not isinstance(d, Mapping):
        raise err("expected an object", file, path or None)
    names = parameters(cls)
    for k in d:
        if k not in names and k not in skip:
            raise err(f"unknown parameter (known: {', '.join(names)})", file, at(k))
    values: dict[str, float | int] = {}
    prov: dict[str, str] = {}
    for name in names:
        p = at(name)
        if name not in d:
            if complete:
                raise err("missing parameter", file, p)
            continue
        entry = d[name]
        vpath = p
        if isinstance(entry, Mapping) and "value" in entry:
            src = entry.get("source")
            if require_source and (not isinstance(src, str) or not src.strip()):
                raise err("expected the figure it came from, 'calibrated: ...' or 'assumed'",
                          file, p + ".source")
            if isinstance(src, str):
                prov[name] = src
            entry, vpath = entry["value"], p + ".value"
        elif require_source:
            raise err('expected {"value": ..., "source": ...}', file, p)
        if overrides and name in overrides:
            entry = overrides[name]
        values[name] = check_value(spec(cls, name), entry, file=file, path=vpath, error=err)
    return Params(values, prov)


def build(cls: type[T], d: Any, base: T | None = None, *, file: str | None = None,
          path: str = "", skip: Collection[str] = ("source", "note", "notes"),
          error: CardErrorFactory | None = None) -> T:
    """The card ``base`` (default: ``cls()``) with the parameters ``d`` names replaced."""
    params = read_params(cls, d, file=file, path=path, skip=skip, error=error)
    return replace(base if base is not None else cls(), **params.values)  # type: ignore[type-var]
