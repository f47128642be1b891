"""The tracker's second matching stage takes the rows and columns the first left from a mask
(the values of np.setdiff1d, which it replaced): the same tracks on the bench's streams."""

from __future__ import annotations

import numpy as np
import pytest

from g2tr_belief.tracking import tracker as tracker_mod
from g2tr_belief.tracking.association import associate
from g2tr_belief.tracking.tracker import MultiObjectTracker


SECOND = [0]


def _priced_setdiff(self, cost):  # noqa: ANN001, ANN202
    """MultiObjectTracker._priced as it was (np.setdiff1d for the rows and columns left)."""
    mc = self.params.max_cost
    rows, cols = associate(cost, min(mc, self.params.miss_cost))
    if self.params.miss_cost >= mc or len(rows) == min(cost.shape):
        return rows, cols
    SECOND[0] += 1
    lr = np.setdiff1d(np.arange(cost.shape[0]), rows)
    lc = np.setdiff1d(np.arange(cost.shape[1]), cols)
    b_r, b_c = associate(cost[np.ix_(lr, lc)], mc)
    if not b_r.size:
        return rows, cols
    rows = np.concatenate([rows, lr[b_r]])
    cols = np.concatenate([cols, lc[b_c]])
    order = np.argsort(rows, kind="stable")
    return rows[order], cols[order]


def _histories(stream) -> dict[int, tuple[np.ndarray, ...]]:  # noqa: ANN001
    t = MultiObjectTracker()
    for f, (b, s) in enumerate(zip(stream.boxes, stream.scores, strict=True)):
        t.step(f, b, s, labels=["cup"] * len(b))
    out = {}
    for k in range(t.to_state()["next_id"]):  # every track ever made, removed ones too
        h = t.history(k)
        out[k] = (h.frames, h.boxes, h.seen)
    return out


@pytest.mark.parametrize("motion,objects,frames", [("table", 10, 1500), ("table", 100, 200),
                                                   ("drift", 30, 600)])
def test_left_rows_from_a_mask_give_the_same_tracks(monkeypatch: pytest.MonkeyPatch,
                                                     motion: str, objects: int,
                                                     frames: int) -> None:
    from experiments.bench import make_stream

    stream = make_stream(objects, frames, np.random.default_rng(1), motion=motion)
    got = _histories(stream)
    monkeypatch.setattr(tracker_mod.MultiObjectTracker, "_priced", _priced_setdiff)
    SECOND[0] = 0
    want = _histories(stream)
    assert SECOND[0] > 0  # the second stage ran
    assert got.keys() == want.keys()
    for k in want:
        for g, w in zip(got[k], want[k], strict=True):
            np.testing.assert_array_equal(g, w)
