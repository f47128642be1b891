"""The one ECE definition every study uses (experiments.reliability)."""

import numpy as np
import pytest

from experiments.clip_protocol import ece as clip_ece
from experiments.reliability import bin_index, ece, reliability_bins
from experiments.table1 import calibration


def test_bins_are_equal_width_with_the_last_one_closed() -> None:
    # 0.6 is in the bin [0.6, 0.7): linspace's edge 0.6000000000000001 would have put it lower
    assert bin_index(np.array([0.0, 0.09, 0.1, 0.6, 0.7, 0.99, 1.0])).tolist() == \
        [0, 0, 1, 6, 7, 9, 9]


def test_ece_by_hand_and_the_same_in_every_study() -> None:
    p = np.array([0.9, 0.9, 0.9, 0.9, 0.6, 0.6, 0.2])
    ok = np.array([1, 1, 1, 0, 1, 0, 0], dtype=float)
    # bin 9: mean p 0.9, accuracy 0.75 (4 items); bin 6: 0.6 vs 0.5 (2); bin 2: 0.2 vs 0 (1)
    want = (4 * 0.15 + 2 * 0.1 + 1 * 0.2) / 7
    assert ece(p, ok) == pytest.approx(want, abs=1e-12)
    assert clip_ece(p.tolist(), ok.astype(bool).tolist()) == pytest.approx(want, abs=1e-12)
    assert calibration(p, ok)["ece"] == round(want, 4)
    assert [b["n"] for b in reliability_bins(p, ok)] == [1, 2, 4]
    assert ece([], []) == 0.0
