"""Association functions on small hand-checked matrices."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.optimize import linear_sum_assignment

from g2tr_belief.tracking.association import associate, iou_matrix, mahalanobis_sq, nll_cost

from .conftest import random_spd


def test_iou_matrix_by_hand() -> None:
    a = np.array([[0.0, 0.0, 10.0, 10.0], [5.0, 5.0, 15.0, 15.0]])
    b = np.array([[0.0, 0.0, 10.0, 10.0], [5.0, 0.0, 15.0, 10.0], [20.0, 20.0, 30.0, 30.0]])
    iou = iou_matrix(a, b)
    # a0-b1: overlap 5x10=50, union 150 -> 1/3; a1-b0: 25 / 175 = 1/7; a1-b1: 50/150.
    expected = np.array([[1.0, 1 / 3, 0.0], [1 / 7, 1 / 3, 0.0]])
    np.testing.assert_allclose(iou, expected, rtol=0, atol=1e-15)
    assert iou_matrix(np.zeros((0, 4)), b).shape == (0, 3)
    np.testing.assert_array_equal(iou_matrix(np.zeros((1, 4)), np.zeros((1, 4))), [[0.0]])


def test_nll_cost_by_hand() -> None:
    # One track at cx=10 with S = diag(4, 9, 1, 1) (P's measured block plus R), one detection
    # off by (2, 3, 0, 0): d2 = 1 + 1 = 2; log|S| = log 36; NLL = 0.5 (2 + log 36 + 4 log 2pi).
    x = np.array([[10.0, 20.0, 5.0, 5.0, 0, 0, 0, 0]])
    P = np.zeros((1, 8, 8))
    P[0, :4, :4] = np.diag([3.0, 8.0, 0.5, 0.5])
    P[0, 4:, 4:] = np.eye(4)
    H = np.eye(4, 8)
    R = np.diag([1.0, 1.0, 0.5, 0.5])
    z = np.array([[12.0, 23.0, 5.0, 5.0], [10.0, 20.0, 5.0, 5.0]])
    d2, logdet = mahalanobis_sq(x, P, H, R, z)
    np.testing.assert_allclose(d2, [[2.0, 0.0]], rtol=0, atol=1e-14)
    np.testing.assert_allclose(logdet, [np.log(36.0)], rtol=1e-14)
    nll = nll_cost(x, P, H, R, z)
    np.testing.assert_allclose(nll[0, 0], 0.5 * (2.0 + np.log(36.0) + 4 * np.log(2 * np.pi)), rtol=1e-14)


def test_nll_cost_batched_equals_direct(rng: np.random.Generator) -> None:
    x = rng.normal(size=(5, 8)) * 20
    P = random_spd(rng, 8, (5,))
    R = random_spd(rng, 4, (5,))
    H = np.eye(4, 8)
    z = rng.normal(size=(7, 4)) * 20
    nll = nll_cost(x, P, H, R, z)
    for i in range(5):
        S = H @ P[i] @ H.T + R[i]
        for j in range(7):
            y = z[j] - H @ x[i]
            ref = 0.5 * (y @ np.linalg.solve(S, y) + np.linalg.slogdet(S)[1] + 4 * np.log(2 * np.pi))
            assert nll[i, j] == pytest.approx(ref, rel=1e-12)


def test_associate_global_optimum_not_greedy() -> None:
    # Greedy takes (0, 0) at cost 1 and then must pay 10 (gated) for row 1; the optimum is the
    # cross assignment, 2 + 2 = 4 < 1 + max_cost 5.
    cost = np.array([[1.0, 2.0], [2.0, 10.0]])
    m, ur, uc = associate(cost, max_cost=5.0)
    np.testing.assert_array_equal(m, [[0, 1], [1, 0]])
    assert ur.size == 0 and uc.size == 0


def test_associate_gate_never_matches() -> None:
    cost = np.array([[1.0, np.inf, 7.0], [np.inf, np.inf, np.inf], [6.0, 0.5, 9.0]])
    m, ur, uc = associate(cost, max_cost=5.0)
    np.testing.assert_array_equal(m, [[0, 0], [2, 1]])
    np.testing.assert_array_equal(ur, [1])
    np.testing.assert_array_equal(uc, [2])
    # When matching both would need an over-gate pair, one stays unmatched.
    m, ur, uc = associate(np.array([[1.0, 3.0], [2.0, 6.0]]), max_cost=5.0)
    np.testing.assert_array_equal(m, [[0, 1], [1, 0]])
    m, ur, uc = associate(np.array([[1.0], [2.0]]), max_cost=5.0)
    np.testing.assert_array_equal(m, [[0, 0]])
    np.testing.assert_array_equal(ur, [1])
    m, ur, uc = associate(np.zeros((0, 3)), max_cost=1.0)
    assert m.shape == (0, 2) and ur.size == 0
    np.testing.assert_array_equal(uc, [0, 1, 2])


@pytest.mark.parametrize("shape", [(3, 3), (4, 7), (7, 4), (10, 12), (1, 5)])
def test_associate_equals_linear_sum_assignment(rng: np.random.Generator, shape: tuple[int, int]) -> None:
    gate = 3.0
    for trial in range(300):
        c = rng.exponential(2.0, size=shape)
        if trial % 3 == 0:  # near-diagonal structure: exercises the skip-the-solver path
            k = min(shape)
            c[np.arange(k), np.arange(k)] = rng.uniform(0, 0.5, size=k)
        m, ur, uc = associate(c, max_cost=gate)
        r, col = linear_sum_assignment(np.minimum(c, gate))
        keep = np.minimum(c, gate)[r, col] < gate
        ref = np.stack([r[keep], col[keep]], axis=1)
        np.testing.assert_array_equal(m, ref)
        assert len(m) + len(ur) == shape[0] and len(m) + len(uc) == shape[1]


def test_associate_rejects_nan() -> None:
    with pytest.raises(ValueError, match="NaN"):
        associate(np.array([[np.nan]]), 1.0)


def test_box_iou_plain_and_pixel_inclusive_by_hand():
    from g2tr_belief.geometry import box_iou, box_iou_inclusive

    # two 10x10 boxes overlapping by half: 50 / 150
    assert box_iou([0, 0, 10, 10], [5, 0, 15, 10]) == pytest.approx(50 / 150)
    # inclusive: [0, 9] and [5, 14] span 10 px each, overlap 5 px wide -> 50 / 150 as well
    assert box_iou_inclusive([0, 0, 9, 9], [5, 0, 14, 9]) == pytest.approx(50 / 150)
    # touching boxes: 0 plain; inclusive, [0, 10] spans 11 px and they share one 11 px column
    assert box_iou([0, 0, 10, 10], [10, 0, 20, 10]) == 0.0
    assert box_iou_inclusive([0, 0, 10, 10], [10, 0, 20, 10]) == pytest.approx(11 / (121 + 121 - 11))
    assert box_iou(None, [0, 0, 1, 1]) == 0.0 and box_iou_inclusive([0, 0, 1, 1], None) == 0.0
    # agrees with the batched matrix
    assert box_iou(np.array([1.0, 2, 8, 9]), [3, 3, 12, 7]) == pytest.approx(
        iou_matrix([[1.0, 2, 8, 9]], [[3, 3, 12, 7]])[0, 0])
