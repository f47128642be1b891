"""The tracker's state as a struct of arrays: one row per track, named fields, and the history log.

:class:`TrackTable` holds every live track as row ``i`` of a few arrays (rows ``0 .. n-1`` are
live, the rest spare capacity, grown by doubling). Rows are kept in increasing id order: births
append, deletions compact in order. :class:`HistoryLog` is the append-only, frame-major record of
every box a track had.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

from .kalman import MEAS_DIM, STATE_DIM

__all__ = ["TrackTable", "HistoryLog"]

FloatArray = NDArray[np.float64]
IntArray = NDArray[np.int64]
BoolArray = NDArray[np.bool_]


class TrackTable:
    """Per-track arrays; row ``i`` of each is one track (capacity ``cap`` rows, ``n`` live).

    Attributes
    ----------
    n : int
        Live rows.
    x : ndarray (cap, 8)
        State mean ``[cx, cy, w, h, vcx, vcy, vw, vh]`` px, px/frame.
    P : ndarray (cap, 8, 8)
        State covariance.
    ids : ndarray of int64 (cap,)
        Track id (increasing over the live rows).
    status : ndarray of int64 (cap,)
        :class:`~g2tr_belief.tracking.tracker.TrackStatus` code.
    hits : ndarray of int64 (cap,)
        Frames a detection went to the track, the birth included.
    first_seen, last_seen : ndarray of int64 (cap,)
        Frame of the birth and of the last detection.
    frozen : ndarray of bool (cap,)
        Held at a box set by the caller (``MultiObjectTracker.set_box``).
    run : ndarray of int64 (cap,)
        The single-object run the track is joined to, -1 for none.
    has_app : ndarray of bool (cap,)
        Whether ``app`` holds an appearance vector.
    exist : ndarray (cap,)
        Existence log-odds.
    last_z : ndarray (cap, 4)
        Last ``[cx, cy, w, h]`` px estimated from a detection (where a dormant track waits).
    counts : ndarray (cap, L)
        Labelled detections per (track, label); ``L`` grows with the vocabulary.
    app : ndarray (cap, K)
        Unit-norm running-mean appearance vector (``K = 0`` until the first one).
    """

    FIELDS = ("x", "P", "ids", "status", "hits", "first_seen", "last_seen", "frozen", "run",
              "has_app", "exist", "last_z", "counts", "app")

    def __init__(self, capacity: int = 32) -> None:
        cap = max(int(capacity), 1)
        self.n = 0
        self.x = np.zeros((cap, STATE_DIM))
        self.P = np.zeros((cap, STATE_DIM, STATE_DIM))
        self.ids = np.zeros(cap, dtype=np.int64)
        self.status = np.zeros(cap, dtype=np.int64)
        self.hits = np.zeros(cap, dtype=np.int64)
        self.first_seen = np.zeros(cap, dtype=np.int64)
        self.last_seen = np.zeros(cap, dtype=np.int64)
        self.frozen = np.zeros(cap, dtype=bool)
        self.run = np.zeros(cap, dtype=np.int64)
        self.has_app = np.zeros(cap, dtype=bool)
        self.exist = np.zeros(cap)
        self.last_z = np.zeros((cap, MEAS_DIM))
        self.counts = np.zeros((cap, 4))
        self.app = np.zeros((cap, 0))

    @property
    def capacity(self) -> int:
        return int(self.x.shape[0])

    def grow(self, need: int) -> None:
        """Make room for ``need`` rows (doubling), keeping every row."""
        cap = self.capacity
        if need <= cap:
            return
        new = max(need, 2 * cap)
        for name in self.FIELDS:
            old = getattr(self, name)
            arr = np.zeros((new,) + old.shape[1:], dtype=old.dtype)
            arr[:cap] = old
            setattr(self, name, arr)

    def grow_labels(self, need: int) -> None:
        """Make room for ``need`` label columns in ``counts`` (doubling)."""
        L = self.counts.shape[1]
        if need <= L:
            return
        arr = np.zeros((self.capacity, max(need, 2 * L)))
        arr[:, :L] = self.counts
        self.counts = arr

    def set_appearance_dim(self, k: int) -> None:
        """Allocate ``app`` with ``k`` columns (all zero)."""
        self.app = np.zeros((self.capacity, int(k)))

    def append(self, k: int) -> slice:
        """Grow by ``k`` live rows at the end (contents to be written by the caller)."""
        n0 = self.n
        self.grow(n0 + k)
        self.n = n0 + k
        return slice(n0, n0 + k)

    def compact(self, keep: BoolArray) -> None:
        """Remove the live rows where ``keep`` (n,) is False, preserving order (ids stay sorted)."""
        n = self.n
        m = int(keep.sum())
        if keep[:m].all():  # only tail rows go (the usual case: last frame's clutter births)
            self.n = m
            return
        for name in self.FIELDS:
            arr = getattr(self, name)
            if arr.ndim == 1 or arr.shape[1]:
                arr[:m] = arr[:n][keep]
        self.n = m

    def row_of(self, track_id: int) -> int:
        """Row of a live track id, -1 if none."""
        ids = self.ids[: self.n]
        r = int(np.searchsorted(ids, int(track_id)))
        return r if r < self.n and ids[r] == int(track_id) else -1


class HistoryLog:
    """Append-only log of boxes, frame-major: ``frame`` (H,), ``track`` (H,), ``z`` (H, 4)
    ``[cx, cy, w, h]`` px, ``seen`` (H,); ``n`` rows used."""

    def __init__(self, capacity: int = 1024) -> None:
        cap = max(int(capacity), 1)
        self.n = 0
        self.frame = np.zeros(cap, dtype=np.int64)
        self.track = np.zeros(cap, dtype=np.int64)
        self.z = np.zeros((cap, MEAS_DIM))
        self.seen = np.zeros(cap, dtype=bool)
        # rows grouped by track (stable, so frame order within a track), for the first
        # ``_index_n`` rows: built on demand, rebuilt when rows were appended since
        self._index_n = -1
        self._by_track: NDArray[np.intp] = np.zeros(0, dtype=np.intp)
        self._track_sorted: IntArray = np.zeros(0, dtype=np.int64)

    def append(self, frame: int, ids: IntArray, z: FloatArray, seen: BoolArray | bool) -> None:
        """Log boxes ``z`` (k, >=4) of tracks ``ids`` (k,) at ``frame``."""
        k = ids.shape[0]
        if k == 0:
            return
        h = self.n
        if h + k > self.frame.shape[0]:
            # grown by half (not doubled): an hour's 1.3 million rows held 2^21 (98 MB), and
            # the old and new arrays stand side by side while the rows are copied
            new = max(h + k, self.frame.shape[0] + self.frame.shape[0] // 2)
            for name in ("frame", "track", "z", "seen"):
                old = getattr(self, name)
                arr = np.zeros((new,) + old.shape[1:], dtype=old.dtype)
                arr[:h] = old[:h]
                setattr(self, name, arr)
        e = h + k
        self.frame[h:e] = frame
        self.track[h:e] = ids
        self.z[h:e] = z[:, :MEAS_DIM]
        self.seen[h:e] = seen
        self.n = e

    def _extend_index(self) -> None:
        """Bring the rows-by-track index up to the appended rows: the new rows sorted (stable)
        and merged in after the old rows of the same track, which is where a stable sort of the
        whole log puts them (they come later in the log), at a cost linear in the log."""
        old_n = max(self._index_n, 0)
        if old_n == 0 or self._index_n > self.n:
            self._by_track = _stable_argsort(self.track[: self.n])
            self._track_sorted = self.track[: self.n][self._by_track]
            self._index_n = self.n
            return
        new = _stable_argsort(self.track[old_n: self.n]) + old_n
        new_t = self.track[new]
        at = np.searchsorted(self._track_sorted, new_t, side="right")
        self._by_track = np.insert(self._by_track, at, new)
        self._track_sorted = np.insert(self._track_sorted, at, new_t)
        self._index_n = self.n

    def rows_of(self, track_id: int, up_to_frame: int | None = None) -> NDArray[np.intp]:
        """Log rows of one track in frame order, optionally only those at frames <= ``up_to_frame``."""
        hi = self.n if up_to_frame is None else int(
            np.searchsorted(self.frame[: self.n], int(up_to_frame), side="right"))
        if up_to_frame is not None:
            return (self.track[:hi] == int(track_id)).nonzero()[0]
        # every row of one track: one stable sort of the log serves every track's lookup until
        # the next append (a query reads every track; scanning the log for each was O(H x N))
        if self._index_n != self.n:
            self._extend_index()
        a, b = np.searchsorted(self._track_sorted, [int(track_id), int(track_id) + 1])
        return self._by_track[a:b]


def _stable_argsort(ids: IntArray) -> NDArray[np.intp]:
    """``np.argsort(ids, kind="stable")``: the same permutation (a stable sort of the same
    keys), by numpy's radix sort when the ids fit 16 bits (a log of a million rows is sorted
    in linear time; the ids of an hour's tracks are a few hundred)."""
    if len(ids) and 0 <= int(ids.min()) and int(ids.max()) < 1 << 16:
        return np.argsort(ids.astype(np.uint16), kind="stable")
    return np.argsort(ids, kind="stable")
