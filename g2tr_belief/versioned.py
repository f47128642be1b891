"""One reader of versioned JSON documents: ``{"format": "FAMILY/N", ...}``.

Every file the project reads that carries a ``"format"`` key (observation logs' ``video`` line,
likelihood cards, noise cards, scene truth, real-clip items, belief checkpoints, ...) is checked
here, so the rules and messages are the same everywhere:

- ``"format"`` is a string ``FAMILY/N`` with ``N`` a whole number;
- ``FAMILY`` is the reader's; another family is refused (``expected 'fam/1', got 'x/1'``);
- ``N`` above the reader's version is refused with ``version N is newer than this reader
  (fam/1)``, so an old installation meeting a new file says so rather than misreading it;
- ``N`` at most the reader's version is accepted, and returned so the reader can branch.

Errors name the file and the JSON path of the field (``FILE: format: reason``). A reader with its
own error class passes ``error=``, a function ``(reason, file, path) -> Exception``, so its
messages keep their shape.

    >>> check_format("g2tr-log/1", "g2tr-log", 1)
    1
    >>> check_format("g2tr-log/2", "g2tr-log", 1)
    Traceback (most recent call last):
    ...
    g2tr_belief.versioned.FormatError: <input>: format: version 2 is newer than this reader (g2tr-log/1)
"""

from __future__ import annotations

import json
import os
import re
from collections.abc import Callable, Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any

__all__ = ["FormatError", "ErrorFactory", "Versioned", "parse_format", "check_format",
           "read_json", "load_versioned"]


class FormatError(ValueError):
    """A versioned JSON document we cannot read: ``FILE: JSON_PATH: reason``."""

    def __init__(self, reason: str, *, file: str | None = None, path: str | None = None) -> None:
        self.reason, self.file, self.path = reason, file, path
        super().__init__(f"{file or '<input>'}: {path + ': ' if path else ''}{reason}")


#: ``(reason, file, json_path) -> exception``: how a reader turns a failure into its own error.
ErrorFactory = Callable[[str, "str | None", "str | None"], Exception]


def _default_error(reason: str, file: str | None, path: str | None) -> Exception:
    return FormatError(reason, file=file, path=path)


_FORMAT_RE = re.compile(r"([A-Za-z0-9][A-Za-z0-9_.-]*)/([0-9]+)")


def parse_format(value: Any) -> tuple[str, int] | None:
    """``"fam/3"`` -> ``("fam", 3)``; ``None`` for anything else."""
    if not isinstance(value, str):
        return None
    m = _FORMAT_RE.fullmatch(value)
    return None if m is None else (m.group(1), int(m.group(2)))


def check_format(value: Any, family: str, supported: int = 1, *, file: str | None = None,
                 path: str = "format", required: bool = True,
                 error: ErrorFactory | None = None, oldest: int = 1) -> int | None:
    """Check a ``"format"`` value against ``family``, versions ``oldest..supported``.

    Parameters
    ----------
    value : the document's ``"format"`` value (``None`` when the key is absent).
    family : the reader's family (``"g2tr-log"``).
    supported : the newest version this reader knows.
    file, path : named in the error (``path`` is the field's JSON path, ``"format"`` or
        ``"$.format"`` as the reader spells it).
    required : whether a missing ``"format"`` is an error; when not, ``None`` is returned.
    error : the reader's error factory (default :class:`FormatError`).
    oldest : the oldest version still read.

    Returns
    -------
    the document's version (``None`` when absent and not required).
    """
    err = error or _default_error
    want = f"{family}/{supported}"
    if value is None:
        if required:
            raise err(f"missing: expected {want!r}", file, path)
        return None
    if not isinstance(value, str):
        raise err(f"expected a string like {want!r}, got {type(value).__name__}", file, path)
    parsed = parse_format(value)
    if parsed is None or parsed[0] != family:
        raise err(f"expected {want!r}, got {value!r}", file, path)
    version = parsed[1]
    if version > supported:
        raise err(f"version {version} is newer than this reader ({want})", file, path)
    if version < oldest:
        raise err(f"version {version} is older than this reader reads ({family}/{oldest}.."
                  f"{supported})", file, path)
    return version


def read_json(path: str | os.PathLike[str], *, error: ErrorFactory | None = None,
              what: str = "a JSON object") -> Any:
    """Decode a JSON file; every failure names the file (unreadable, not UTF-8, empty, bad JSON).

    ``what`` names the expected content in the empty-file message.
    """
    err = error or _default_error
    p = str(path)
    try:
        raw = Path(path).read_bytes()
    except OSError as e:
        raise err(f"cannot read: {e.strerror or e}", p, None) from None
    try:
        text = raw.decode("utf-8")
    except UnicodeDecodeError as e:
        raise err(f"not UTF-8 text (byte {e.start})", p, None) from None
    if not text.strip():
        raise err(f"empty file: expected {what}", p, None)
    try:
        return json.loads(text)
    except json.JSONDecodeError as e:
        raise err(f"not valid JSON ({e.msg} at line {e.lineno})", p, None) from None
    except RecursionError:
        raise err("not valid JSON (nested too deeply)", p, None) from None
    except ValueError as e:
        raise err(f"not valid JSON ({type(e).__name__}: {e})", p, None) from None


@dataclass(frozen=True, slots=True)
class Versioned:
    """A decoded versioned document: its ``data``, its ``version`` and the ``file`` it came from
    (``None`` for a dict given directly)."""

    data: Mapping[str, Any]
    version: int | None
    file: str | None


def load_versioned(source: str | os.PathLike[str] | Mapping[str, Any], family: str,
                   supported: int = 1, *, file: str | None = None, path: str = "format",
                   required: bool = True, error: ErrorFactory | None = None,
                   root: str | None = None, what: str | None = None,
                   oldest: int = 1) -> Versioned:
    """Read a file (or take a decoded dict) and check its ``"format"``.

    Parameters
    ----------
    source : a path, or an already decoded document (then ``file`` names it in errors).
    family, supported, path, required, error, oldest : as :func:`check_format`.
    root : the JSON path named when the document is not an object (``None``: no path).
    what : the content named in the empty-file message (default ``a FAMILY document``).
    """
    err = error or _default_error
    if isinstance(source, Mapping):
        d: Any = source
    else:
        file = str(source) if file is None else file
        d = read_json(source, error=err, what=what or f"a {family} document (a JSON object)")
    if not isinstance(d, Mapping):
        raise err("expected a JSON object", file, root)
    version = check_format(d.get("format"), family, supported, file=file, path=path,
                           required=required, error=err, oldest=oldest)
    return Versioned(d, version, file)
