"""The box Kalman filter against hand-worked steps, the matrix formulas and filterpy."""

from __future__ import annotations

import numpy as np
import pytest
from filterpy.kalman import KalmanFilter

from g2tr_belief.tracking.kalman import (
    box_to_z,
    cv_model,
    damp_velocity_inplace,
    predict,
    update,
    update_inplace,
    z_to_box,
)

from .conftest import random_spd


def test_decoupled_step_by_hand() -> None:
    # Every coordinate is its own (position, velocity) pair: P0 = diag(4 pos, 1 vel), q = 2 so
    # Q = [[1, 2], [2, 4]]; prior P- = [[4 + 1 + 1, 1 + 2], [1 + 2, 1 + 4]] = [[6, 3], [3, 5]].
    # r = 3: S = 9, K = [2/3, 1/3]; x = (10, 1) -> prior (11, 1), z = 20, innovation 9:
    # x+ = (17, 4); P+ = P- - K S K^T = [[2, 1], [1, 4]]; log N(20; 11, 9) = -0.5 (9 + log 18 pi).
    _, Q, _ = cv_model(1.0, 2.0)
    x0 = np.array([10.0] * 4 + [1.0] * 4)
    P0 = np.diag([4.0] * 4 + [1.0] * 4)
    xp, Pp = predict(x0, P0, Q)
    blk = np.ix_([0, 4], [0, 4])
    np.testing.assert_array_equal(xp, [11.0] * 4 + [1.0] * 4)
    np.testing.assert_array_equal(Pp[blk], [[6.0, 3.0], [3.0, 5.0]])
    x, P, ll = update(xp, Pp, np.full(4, 20.0), np.full(4, 3.0))
    np.testing.assert_allclose(x, [17.0] * 4 + [4.0] * 4, rtol=0, atol=1e-13)
    for i in range(4):
        np.testing.assert_allclose(P[np.ix_([i, i + 4], [i, i + 4])], [[2.0, 1.0], [1.0, 4.0]], rtol=0, atol=1e-13)
    np.testing.assert_allclose(P[0, 1], 0.0, atol=0)
    np.testing.assert_allclose(ll, 4 * -0.5 * (9.0 + np.log(18 * np.pi)), rtol=1e-14)


def test_cv_step_equals_matrix_formula_by_hand(rng: np.random.Generator) -> None:
    F, Q, H = cv_model(dt=1.0, accel_std=(2.0, 2.0, 1.0, 1.0))
    r = np.array([3.0, 3.0, 2.0, 2.0]) ** 2
    R = np.diag(r)
    x0 = np.array([100.0, 50.0, 40.0, 30.0, 2.0, -1.0, 0.1, 0.0])
    P0 = random_spd(rng, 8)
    z = np.array([103.0, 48.0, 41.0, 29.0])
    xp, Pp = predict(x0, P0, Q)
    x, P, ll = update(xp, Pp, z, r)
    # By hand: prior, innovation, gain, Joseph covariance.
    xp_ref = F @ x0
    Pp_ref = F @ P0 @ F.T + Q
    S = H @ Pp_ref @ H.T + R
    K = Pp_ref @ H.T @ np.linalg.inv(S)
    y = z - H @ xp_ref
    A = np.eye(8) - K @ H
    P_ref = A @ Pp_ref @ A.T + K @ R @ K.T
    ll_ref = -0.5 * (y @ np.linalg.inv(S) @ y + np.log(np.linalg.det(S)) + 4 * np.log(2 * np.pi))
    np.testing.assert_allclose(xp, xp_ref, rtol=1e-13, atol=1e-12)
    np.testing.assert_allclose(Pp, Pp_ref, rtol=1e-13, atol=1e-12)
    np.testing.assert_allclose(x, xp_ref + K @ y, rtol=1e-12, atol=1e-10)
    np.testing.assert_allclose(P, P_ref, rtol=1e-12, atol=1e-10)
    np.testing.assert_allclose(ll, ll_ref, rtol=1e-12)
    # Closed form of the DWNA process noise for dt = 1, q = 2: [[1, 2], [2, 4]].
    np.testing.assert_allclose(Q[np.ix_([0, 4], [0, 4])], [[1.0, 2.0], [2.0, 4.0]], rtol=0, atol=0)
    assert F[0, 4] == 1.0 and F[4, 4] == 1.0 and F[0, 0] == 1.0 and F[4, 0] == 0.0


@pytest.mark.parametrize("dt", [2, 5])
def test_multi_frame_predict_equals_matrix_formula(rng: np.random.Generator, dt: int) -> None:
    F, Q, _ = cv_model(dt=float(dt), accel_std=(0.5, 0.5, 0.2, 0.2))
    x0 = rng.normal(size=8) * 10
    P0 = random_spd(rng, 8)
    xp, Pp = predict(x0, P0, Q, dt=dt)
    np.testing.assert_allclose(xp, F @ x0, rtol=1e-14, atol=1e-12)
    np.testing.assert_allclose(Pp, F @ P0 @ F.T + Q, rtol=1e-13, atol=1e-11)
    np.testing.assert_array_equal(Pp, Pp.T)


@pytest.mark.parametrize("batch", [(1,), (5,), (3, 4)])
def test_batched_equals_sequential(rng: np.random.Generator, batch: tuple[int, ...]) -> None:
    n_items = int(np.prod(batch))
    x = rng.normal(size=batch + (8,)) * 10 + 50
    P = random_spd(rng, 8, batch)
    z = rng.normal(size=batch + (4,)) * 10 + 50
    scale = rng.uniform(10, 100, size=batch)
    _, Q, _ = cv_model(accel_std=(0.05, 0.05, 0.02, 0.02), scale=scale)
    r = (scale[..., None] * 0.05) ** 2 * np.ones(4)
    xp, Pp = predict(x, P, Q)
    xu, Pu, ll = update(xp, Pp, z, r)
    fx, fP, fz = x.reshape(n_items, 8), P.reshape(n_items, 8, 8), z.reshape(n_items, 4)
    fQ, fr = Q.reshape(n_items, 8, 8), r.reshape(n_items, 4)
    for i in range(n_items):
        a, b = predict(fx[i], fP[i], fQ[i])
        c, d, e = update(a, b, fz[i], fr[i])
        idx = np.unravel_index(i, batch)
        np.testing.assert_allclose(xu[idx], c, rtol=1e-13, atol=1e-11)
        np.testing.assert_allclose(Pu[idx], d, rtol=1e-13, atol=1e-11)
        np.testing.assert_allclose(ll[idx], e, rtol=1e-13)


def test_update_equals_filterpy(rng: np.random.Generator) -> None:
    F, Q, H = cv_model(accel_std=(1.5, 1.5, 0.5, 0.5))
    r = np.array([2.0, 2.0, 1.0, 1.0]) ** 2
    kf = KalmanFilter(dim_x=8, dim_z=4)
    kf.F, kf.Q, kf.H, kf.R = F.copy(), Q.copy(), H.copy(), np.diag(r)
    x = np.array([200.0, 100.0, 50.0, 40.0, 0, 0, 0, 0])
    P = np.diag([4.0, 4.0, 4.0, 4.0, 100.0, 100.0, 10.0, 10.0])
    kf.x = x[:, None].copy()
    kf.P = P.copy()
    for k in range(50):
        z = np.array([200.0 + 3 * k, 100.0 - k, 50.0, 40.0]) + rng.normal(size=4) * 2
        x, P = predict(x, P, Q)
        x, P, ll = update(x, P, z, r)
        kf.predict()
        kf.update(z)
        np.testing.assert_allclose(x, kf.x[:, 0], rtol=0, atol=1e-10)
        np.testing.assert_allclose(P, kf.P, rtol=0, atol=1e-10)
        np.testing.assert_allclose(ll, kf.log_likelihood, rtol=0, atol=1e-10)


def test_inactive_rows_are_left_alone(rng: np.random.Generator) -> None:
    # The tracker updates every row in one call with the gain of unmatched rows zeroed.
    x = rng.normal(size=(3, 8)) * 10
    P = random_spd(rng, 8, (3,))
    z = rng.normal(size=(3, 4)) * 10
    r = np.full((3, 4), 2.0, dtype=np.float64)
    S_inv = np.linalg.inv(P[:, :4, :4] + np.eye(4) * 2.0).astype(np.float64)
    x1, P1 = x.copy(), P.copy()
    update_inplace(x1, P1, z, S_inv, r, active=np.array([1.0, 0.0, 1.0]))
    np.testing.assert_array_equal(x1[1], x[1])
    np.testing.assert_allclose(P1[1], P[1], rtol=1e-15, atol=0)
    xr, Pr, _ = update(x[[0, 2]], P[[0, 2]], z[[0, 2]], r[[0, 2]])
    np.testing.assert_allclose(x1[[0, 2]], xr, rtol=1e-13, atol=1e-11)
    np.testing.assert_allclose(P1[[0, 2]], Pr, rtol=1e-13, atol=1e-11)


def test_velocity_damping_is_D_P_D(rng: np.random.Generator) -> None:
    x = rng.normal(size=(2, 8))
    P = random_spd(rng, 8, (2,))
    D = np.diag([1.0] * 4 + [0.5] * 4)
    x1, P1 = x.copy(), P.copy()
    damp_velocity_inplace(x1, P1, np.array([1]), 0.5)
    np.testing.assert_array_equal(x1[0], x[0])
    np.testing.assert_array_equal(P1[0], P[0])
    np.testing.assert_allclose(x1[1], D @ x[1], rtol=0, atol=0)
    np.testing.assert_allclose(P1[1], D @ P[1] @ D, rtol=1e-15, atol=0)


def test_box_z_round_trip() -> None:
    b = np.array([[10.0, 20.0, 50.0, 80.0], [0.0, 0.0, 1.0, 2.0]])
    z = box_to_z(b)
    np.testing.assert_array_equal(z, [[30.0, 50.0, 40.0, 60.0], [0.5, 1.0, 1.0, 2.0]])
    np.testing.assert_array_equal(z_to_box(z), b)
    state = np.concatenate([z, np.ones((2, 4))], axis=1)
    np.testing.assert_array_equal(z_to_box(state), b)


def test_invalid_inputs_raise_value_error() -> None:
    with pytest.raises(ValueError, match="dt"):
        cv_model(dt=0.0)
    with pytest.raises(ValueError, match="accel_std"):
        cv_model(accel_std=-1.0)
    with pytest.raises(ValueError, match="boxes"):
        box_to_z(np.zeros((3, 5)))
    with pytest.raises(ValueError, match="trailing shape"):
        predict(np.zeros(7), np.eye(8), np.eye(8))
