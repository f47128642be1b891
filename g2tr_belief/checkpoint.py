"""Checkpoints: a frozen dataclass to and from plain JSON, by its type hints, written atomically.

:func:`encode` and :func:`decode` walk a dataclass's fields by their type hints: numbers,
strings, booleans, ``None``, tuples, lists, mappings (JSON keys are strings; ``int`` keys are
restored), nested dataclasses (``field(metadata={"inline": True})`` puts a nested dataclass's
fields into its parent's object), types with ``to_dict`` and a ``from_dict`` class method,
numpy arrays and ``Any`` (arrays tagged with their dtype and shape so they come back exactly,
non-finite floats included). ``Annotated[T, Codec(...)]`` gives one field its own encoding.

:func:`document` puts a ``"format": "name/N"`` tag beside the fields, :func:`write` writes the
file atomically, and :func:`read` checks the tag (with :mod:`g2tr_belief.versioned`, as every
versioned file of the project) and names the file, and the field, of anything that cannot be
read. Nothing in
a checkpoint is executed (no pickle).
"""

from __future__ import annotations

import json
import math
import os
import types
from collections.abc import Callable, Mapping
from dataclasses import MISSING, dataclass, fields, is_dataclass
from pathlib import Path
from typing import Annotated, Any, TypeVar, Union, get_args, get_origin, get_type_hints

import numpy as np

from .atomic import atomic_write_text
from .observations import LogError, record_from_dict
from .versioned import load_versioned, parse_format

__all__ = ["BOXES", "RECORD", "CheckpointError", "Codec", "decode", "document", "encode", "read",
           "record_codec", "write"]

T = TypeVar("T")


class CheckpointError(ValueError):
    """A checkpoint that cannot be read: which file and why."""


@dataclass(frozen=True, slots=True)
class Codec:
    """A field's own JSON encoding (used as ``Annotated[T, Codec(encode, decode)]``)."""

    encode: Callable[[Any], Any]
    decode: Callable[[Any], Any]


def record_codec(*kinds: type) -> Codec:
    """Observation records as their log lines (``to_dict`` / ``record_from_dict``), checked to be
    one of ``kinds`` (any record when none are given)."""
    names = " or ".join(repr(getattr(k, "kind", k.__name__)) for k in kinds)

    def dec(d: Any) -> Any:
        rec = record_from_dict(d)
        if kinds and not isinstance(rec, kinds):
            raise CheckpointError(f"expected a {names} record")
        return rec

    return Codec(lambda r: r.to_dict(), dec)


#: (N, 4) px boxes as plain nested lists; an empty list comes back as (0, 4).
BOXES = Codec(lambda a: np.asarray(a).tolist(),
              lambda v: np.array(v, dtype=np.float64).reshape(-1, 4))


#: Any observation record, as its log line.
RECORD = record_codec()

# ---------------------------------------------------------------------------------- encode
def encode(value: Any, hint: Any = Any) -> Any:
    """``value`` (of type ``hint``) as JSON-ready data."""
    origin, args = get_origin(hint), get_args(hint)
    if origin is Annotated:
        codec = next((a for a in args[1:] if isinstance(a, Codec)), None)
        return codec.encode(value) if codec is not None else encode(value, args[0])
    if value is None:
        return None
    if is_dataclass(value) and not isinstance(value, type) and not hasattr(value, "to_dict"):
        hints = get_type_hints(type(value), include_extras=True)
        out: dict[str, Any] = {}
        for f in fields(value):
            v = encode(getattr(value, f.name), hints[f.name])
            if f.metadata.get("inline"):
                out.update(v)
            else:
                out[f.name] = v
        return out
    if hasattr(value, "to_dict"):
        return value.to_dict()
    if isinstance(value, np.ndarray):
        return _tag_array(value)
    if isinstance(value, Mapping):
        vh = args[1] if origin is not None and len(args) == 2 else Any
        return {str(k): encode(v, vh) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        item = args[0] if args and (origin is list or (len(args) == 2 and args[1] is ...)) \
            else Any
        return [encode(v, item) for v in value]
    if isinstance(value, np.generic):
        return value.item()
    return value


def _tag_array(x: np.ndarray) -> dict[str, Any]:
    if x.dtype.kind == "f":
        flat = x.ravel().tolist()
        return {"__array__": [None if not math.isfinite(v) else v for v in flat],
                "dtype": str(x.dtype), "shape": list(x.shape),
                "nonfinite": [[i, repr(v)] for i, v in enumerate(flat) if not math.isfinite(v)]}
    return {"__array__": x.ravel().tolist(), "dtype": str(x.dtype), "shape": list(x.shape)}


# ---------------------------------------------------------------------------------- decode
def decode(data: Any, hint: Any, where: str = "") -> Any:
    """The value of type ``hint`` that :func:`encode` wrote as ``data``.

    Raises
    ------
    CheckpointError
        ``data`` is not of that type; the message names the field (``where``).
    """
    origin, args = get_origin(hint), get_args(hint)
    if hint is Any:
        return _untag(data)
    if origin is Annotated:
        codec = next((a for a in args[1:] if isinstance(a, Codec)), None)
        if codec is None:
            return decode(data, args[0], where)
        try:
            return codec.decode(data)
        except (CheckpointError, LogError, TypeError, ValueError) as e:
            raise CheckpointError(f"field {where!r}: {e}") from None
    if origin in (Union, types.UnionType):
        if data is None and type(None) in args:
            return None
        rest = [a for a in args if a is not type(None)]
        if len(rest) != 1:
            raise TypeError(f"decode: only optional types are supported, not {hint}")
        return decode(data, rest[0], where)
    if isinstance(hint, type) and is_dataclass(hint) and not hasattr(hint, "from_dict"):
        return _decode_dataclass(data, hint, where)
    if isinstance(hint, type) and hasattr(hint, "from_dict"):
        return hint.from_dict(data)
    if origin in (tuple, list):
        if not isinstance(data, list):
            raise CheckpointError(f"field {where!r}: expected a list, got {type(data).__name__}")
        item = args[0] if args else Any
        items = [decode(v, item, f"{where}[{i}]") for i, v in enumerate(data)]
        return tuple(items) if origin is tuple else items
    if origin in (Mapping, dict) or hint in (Mapping, dict):
        if not isinstance(data, dict):
            raise CheckpointError(f"field {where!r}: expected an object, got {type(data).__name__}")
        kh, vh = args if args else (Any, Any)
        return {_key(k, kh, where): decode(v, vh, f"{where}[{k}]") for k, v in data.items()}
    if origin is np.ndarray or hint is np.ndarray:
        return np.asarray(_untag(data))
    return _scalar(data, hint, where)


def _decode_dataclass(data: Any, cls: type[T], where: str) -> T:
    if not isinstance(data, dict):
        raise CheckpointError(f"field {where!r}: expected an object, got {type(data).__name__}")
    hints = get_type_hints(cls, include_extras=True)
    kw: dict[str, Any] = {}
    for f in fields(cls):  # type: ignore[arg-type]
        name = f"{where}.{f.name}" if where else f.name
        if f.metadata.get("inline"):
            kw[f.name] = _decode_dataclass(data, hints[f.name], where)
        elif f.name in data:
            kw[f.name] = decode(data[f.name], hints[f.name], name)
        elif f.default is MISSING and f.default_factory is MISSING:
            raise CheckpointError(f"field {name!r}: missing")
    return cls(**kw)


def _key(k: str, hint: Any, where: str) -> Any:
    if hint is int:
        try:
            return int(k)
        except ValueError:
            raise CheckpointError(f"field {where!r}: key {k!r} is not a whole number") from None
    return k


def _scalar(v: Any, hint: Any, where: str) -> Any:
    ok = {bool: isinstance(v, bool),
          int: isinstance(v, int) and not isinstance(v, bool),
          float: isinstance(v, (int, float)) and not isinstance(v, bool),
          str: isinstance(v, str)}.get(hint)
    if ok is None:
        raise TypeError(f"decode: unsupported type {hint!r} at {where!r}")
    if not ok:
        raise CheckpointError(f"field {where!r}: expected {hint.__name__}, got "
                              f"{type(v).__name__}")
    return float(v) if hint is float else v


def _untag(x: Any) -> Any:
    if isinstance(x, dict) and "__array__" in x:
        data = x["__array__"]
        if x["dtype"].startswith("float"):
            arr = np.array([np.nan if v is None else v for v in data], dtype=x["dtype"])
            for i, v in x.get("nonfinite", []):
                arr[i] = float(v)
        else:
            arr = np.array(data, dtype=x["dtype"])
        return arr.reshape(x["shape"])
    if isinstance(x, dict):
        return {k: _untag(v) for k, v in x.items()}
    if isinstance(x, list):
        return [_untag(v) for v in x]
    return x


# ---------------------------------------------------------------------------------- files
def document(value: Any, fmt: str) -> dict[str, Any]:
    """The dataclass ``value`` as a JSON object tagged ``"format": fmt``."""
    return {"format": fmt, **encode(value)}


def write(path: str | os.PathLike[str], doc: Mapping[str, Any]) -> None:
    """Write ``doc`` as JSON, atomically: a reader, or a run killed at any moment, sees the
    previous file or the new one, never a partial file."""
    atomic_write_text(path, json.dumps(doc, allow_nan=True))


def read(path: str | os.PathLike[str], fmt: str, build: Callable[[dict[str, Any]], T]) -> T:
    """``build`` applied to the checkpoint object :func:`write` put in ``path``, once its
    ``"format"`` is checked to be ``fmt`` (``"name/N"``) or an older version of it
    (:func:`~g2tr_belief.versioned.load_versioned`).

    Raises
    ------
    CheckpointError
        The file is missing, not JSON, of another or newer format, or misses or damages a
        field; the message starts with the file's name.
    """
    parsed = parse_format(fmt)
    if parsed is None:
        raise ValueError(f"read: format {fmt!r} is not 'name/N'")
    p = Path(path)
    doc = load_versioned(p, parsed[0], parsed[1], error=_error, what="a checkpoint")
    try:
        return build(dict(doc.data))
    except CheckpointError as e:
        raise CheckpointError(f"{p}: {e}") from None
    except KeyError as e:
        raise CheckpointError(f"{p}: field {e}: missing") from None
    except (TypeError, ValueError, AttributeError, IndexError) as e:
        msg = str(e).replace(chr(10), " ")
        raise CheckpointError(f"{p}: damaged checkpoint: {type(e).__name__}: {msg}") from None


def _error(reason: str, file: str | None, where: str | None) -> CheckpointError:
    if where is None:  # the file itself
        return CheckpointError(f"{file}: cannot read checkpoint: {reason}")
    return CheckpointError(f"{file}: field {where!r}: {reason}")
