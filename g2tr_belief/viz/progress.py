"""Progress bars (tqdm) for commands that run longer than a second or two.

A bar is drawn on stderr, so a command's JSON on stdout stays clean; it is off with ``quiet`` and
whenever stdout is not a terminal (pipes, CI, tests).
"""

from __future__ import annotations

import sys
from collections.abc import Callable, Iterator
from contextlib import contextmanager

from tqdm import tqdm

__all__ = ["progress", "bars_enabled"]


def bars_enabled(quiet: bool = False) -> bool:
    """Whether bars are drawn: not ``quiet`` and stdout is a terminal."""
    return not quiet and sys.stdout.isatty()


@contextmanager
def progress(desc: str, quiet: bool = False) -> Iterator[Callable[[int, int], None]]:
    """A ``callback(done, total)`` that moves a bar labelled ``desc`` (a no-op when bars are
    off); the bar is closed on leaving the block."""
    if not bars_enabled(quiet):
        yield lambda done, total: None
        return
    bar = tqdm(desc=desc, total=None, unit="frame", file=sys.stderr, leave=False,
               dynamic_ncols=True)

    def update(done: int, total: int) -> None:
        if bar.total != total:
            bar.total = total
        bar.n = done
        bar.refresh()

    try:
        yield update
    finally:
        bar.close()
