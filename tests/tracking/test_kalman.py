"""Kalman functions against hand-computed formulas and against filterpy."""

from __future__ import annotations

import numpy as np
import pytest
from filterpy.kalman import KalmanFilter

from g2tr_belief.tracking.kalman import (
    box_to_z,
    cv_model,
    measurement_cov,
    predict,
    rts_smooth,
    update,
    z_to_box,
)

from .conftest import random_spd


def test_scalar_step_equals_textbook_formula() -> None:
    # 1-D random walk: x=2, P=3, F=1, Q=0.5 -> prior (2, 3.5); z=4, R=1.5:
    # S = 5, K = 0.7, x+ = 2 + 0.7 * 2 = 3.4, P+ = (1-K)^2 3.5 + K^2 1.5 = 1.05,
    # log N(4; 2, 5) = -0.5 (4/5 + log(2 pi 5)).
    xp, Pp = predict(np.array([2.0]), np.array([[3.0]]), np.array([[1.0]]), np.array([[0.5]]))
    np.testing.assert_allclose(xp, [2.0], rtol=0, atol=1e-15)
    np.testing.assert_allclose(Pp, [[3.5]], rtol=0, atol=1e-15)
    x, P, ll = update(xp, Pp, np.array([4.0]), np.array([[1.0]]), np.array([[1.5]]))
    np.testing.assert_allclose(x, [3.4], rtol=0, atol=1e-14)
    np.testing.assert_allclose(P, [[1.05]], rtol=0, atol=1e-14)
    np.testing.assert_allclose(ll, -0.5 * (4.0 / 5.0 + np.log(2 * np.pi * 5.0)), rtol=0, atol=1e-14)


def test_cv_step_equals_matrix_formula_by_hand(rng: np.random.Generator) -> None:
    F, Q, H = cv_model(dt=1.0, accel_std=(2.0, 2.0, 1.0, 1.0))
    R = measurement_cov((3.0, 3.0, 2.0, 2.0))
    x0 = np.array([100.0, 50.0, 40.0, 30.0, 2.0, -1.0, 0.1, 0.0])
    P0 = random_spd(rng, 8)
    z = np.array([103.0, 48.0, 41.0, 29.0])
    xp, Pp = predict(x0, P0, F, Q)
    x, P, ll = update(xp, Pp, z, H, R)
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
    np.testing.assert_allclose(x, xp_ref + K @ y, rtol=1e-12, atol=1e-10)
    np.testing.assert_allclose(P, P_ref, rtol=1e-12, atol=1e-10)
    np.testing.assert_allclose(ll, ll_ref, rtol=1e-12)
    # Closed form of the DWNA process noise for dt = 1, q = 2: [[1, 2], [2, 4]].
    np.testing.assert_allclose(Q[np.ix_([0, 4], [0, 4])], [[1.0, 2.0], [2.0, 4.0]], rtol=0, atol=0)
    assert F[0, 4] == 1.0 and F[4, 4] == 1.0 and F[0, 0] == 1.0 and F[4, 0] == 0.0


@pytest.mark.parametrize("batch", [(1,), (5,), (3, 4)])
def test_batched_equals_sequential(rng: np.random.Generator, batch: tuple[int, ...]) -> None:
    F, Q1, H = cv_model(accel_std=(0.05, 0.05, 0.02, 0.02), scale=1.0)
    n_items = int(np.prod(batch))
    x = rng.normal(size=batch + (8,)) * 10 + 50
    P = random_spd(rng, 8, batch)
    z = rng.normal(size=batch + (4,)) * 10 + 50
    scale = rng.uniform(10, 100, size=batch)
    F, Q, H = cv_model(accel_std=(0.05, 0.05, 0.02, 0.02), scale=scale)
    R = measurement_cov(0.05, scale=scale)
    xp, Pp = predict(x, P, F, Q)
    xu, Pu, ll = update(xp, Pp, z, H, R)
    fx, fP, fz = x.reshape(n_items, 8), P.reshape(n_items, 8, 8), z.reshape(n_items, 4)
    fQ, fR = Q.reshape(n_items, 8, 8), R.reshape(n_items, 4, 4)
    for i in range(n_items):
        a, b = predict(fx[i], fP[i], F, fQ[i])
        c, d, e = update(a, b, fz[i], H, fR[i])
        idx = np.unravel_index(i, batch)
        np.testing.assert_allclose(xu[idx], c, rtol=1e-13, atol=1e-11)
        np.testing.assert_allclose(Pu[idx], d, rtol=1e-13, atol=1e-11)
        np.testing.assert_allclose(ll[idx], e, rtol=1e-13)
    assert Q1.shape == (8, 8)


def test_update_equals_filterpy(rng: np.random.Generator) -> None:
    F, Q, H = cv_model(accel_std=(1.5, 1.5, 0.5, 0.5))
    R = measurement_cov((2.0, 2.0, 1.0, 1.0))
    kf = KalmanFilter(dim_x=8, dim_z=4)
    kf.F, kf.Q, kf.H, kf.R = F.copy(), Q.copy(), H.copy(), R.copy()
    x = np.array([200.0, 100.0, 50.0, 40.0, 0, 0, 0, 0])
    P = np.diag([4.0, 4.0, 4.0, 4.0, 100.0, 100.0, 10.0, 10.0])
    kf.x = x[:, None].copy()
    kf.P = P.copy()
    for k in range(50):
        z = np.array([200.0 + 3 * k, 100.0 - k, 50.0, 40.0]) + rng.normal(size=4) * 2
        x, P = predict(x, P, F, Q)
        x, P, ll = update(x, P, z, H, R)
        kf.predict()
        kf.update(z)
        np.testing.assert_allclose(x, kf.x[:, 0], rtol=0, atol=1e-10)
        np.testing.assert_allclose(P, kf.P, rtol=0, atol=1e-10)
        np.testing.assert_allclose(ll, kf.log_likelihood, rtol=0, atol=1e-10)


def test_rts_matches_filterpy(rng: np.random.Generator) -> None:
    F, Q, H = cv_model(accel_std=(1.0, 1.0, 0.3, 0.3))
    R = measurement_cov((3.0, 3.0, 1.0, 1.0))
    T = 40
    x = np.array([10.0, 20.0, 30.0, 30.0, 1.0, 0.5, 0.0, 0.0])
    P = np.eye(8) * 25.0
    xs, Ps = np.empty((T, 8)), np.empty((T, 8, 8))
    for k in range(T):
        x, P = predict(x, P, F, Q)
        z = np.array([10 + k, 20 + 0.5 * k, 30.0, 30.0]) + rng.normal(size=4) * 3
        x, P, _ = update(x, P, z, H, R)
        xs[k], Ps[k] = x, P
    kf = KalmanFilter(dim_x=8, dim_z=4)
    kf.F, kf.Q = F, Q
    xr, Pr, _, _ = kf.rts_smoother(xs.copy(), Ps.copy())
    xsm, Psm = rts_smooth(xs, Ps, F, Q)
    np.testing.assert_allclose(xsm, xr, rtol=0, atol=1e-9)
    np.testing.assert_allclose(Psm, Pr, rtol=0, atol=1e-9)
    # The last step is the filtered estimate; smoothing shrinks every earlier variance.
    np.testing.assert_array_equal(xsm[-1], xs[-1])
    assert np.all(np.diagonal(Psm[:-1], axis1=1, axis2=2) <= np.diagonal(Ps[:-1], axis1=1, axis2=2) + 1e-12)
    # Batched over two independent chains equals each chain alone.
    xs2 = np.stack([xs, xs + 5.0], axis=1)
    Ps2 = np.stack([Ps, Ps], axis=1)
    xb, Pb = rts_smooth(xs2, Ps2, F, Q)
    np.testing.assert_allclose(xb[:, 0], xsm, rtol=0, atol=1e-12)
    np.testing.assert_allclose(Pb[:, 1], Psm, rtol=0, atol=1e-12)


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
