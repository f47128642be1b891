"""The gtsam track smoother against filterpy's Kalman filter + RTS smoother, its robust kernels,
the holder tie, and the streaming (iSAM2, fixed-lag) smoother against the batch one."""

from __future__ import annotations

import numpy as np
import pytest
from filterpy.kalman import KalmanFilter

from g2tr_belief.smoothing import (
    HolderTie,
    SmootherParams,
    StreamSmoother,
    smooth_chain,
    smooth_track,
    wnoa_model,
)
from g2tr_belief.tracking.kalman import box_to_z, z_to_box

H4 = np.eye(4, 8)


@pytest.fixture
def rng() -> np.random.Generator:
    return np.random.default_rng(20261215)


def _simulate(rng: np.random.Generator, T: int, F: np.ndarray, Q: np.ndarray, R: np.ndarray,
              x0: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    xs, zs = [], []
    x = x0.copy()
    for _ in range(T):
        x = F @ x + rng.multivariate_normal(np.zeros(len(x)), Q)
        xs.append(x)
        zs.append(H4 @ x + rng.multivariate_normal(np.zeros(4), R))
    return np.array(xs), np.array(zs)


def _filterpy_rts(zs: np.ndarray, F: np.ndarray, Q: np.ndarray, R: np.ndarray, x0: np.ndarray,
                  P0: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    kf = KalmanFilter(dim_x=8, dim_z=4)
    kf.F, kf.Q, kf.H, kf.R = F, Q, H4, R
    kf.x, kf.P = x0.reshape(8, 1).copy(), P0.copy()
    mu, cov, _, _ = kf.batch_filter([None if np.isnan(z).any() else z.reshape(4, 1) for z in zs])
    xs, Ps, _, _ = kf.rts_smoother(mu, cov)
    return xs.reshape(len(zs), 8), Ps


def test_wnoa_model_is_full_rank_and_matches_hand_values() -> None:
    F, Q = wnoa_model(2.0, (1.0, 2.0, 0.5, 0.5))
    assert F[0, 4] == 2.0 and F[4, 4] == 1.0
    # q^2 dt^3 / 3, q^2 dt^2 / 2, q^2 dt for cy with q = 2, dt = 2
    assert Q[1, 1] == pytest.approx(4 * 8 / 3) and Q[1, 5] == pytest.approx(8.0)
    assert Q[5, 5] == pytest.approx(8.0)
    assert np.linalg.matrix_rank(Q) == 8


@pytest.mark.parametrize("gaps", [(), (5, 6, 17)])
def test_linear_chain_equals_filterpy_rts(rng: np.random.Generator, gaps: tuple[int, ...]) -> None:
    F, Q = wnoa_model(1.0, (0.5, 0.5, 0.25, 0.25))
    R = np.diag([9.0, 9.0, 16.0, 16.0])
    _, zs = _simulate(rng, 40, F, Q, R, np.array([100, 100, 50, 50, 2, 1, 0, 0.0]))
    zs[list(gaps)] = np.nan
    x0 = np.array([90, 95, 45, 55, 0, 0, 0, 0.0])
    P0 = np.diag([100.0] * 4 + [4.0] * 4)
    want_x, want_P = _filterpy_rts(zs, F, Q, R, x0, P0)
    # filterpy predicts before its first update: the prior of step 0 is one step on from x0
    got = smooth_chain(zs, F, Q, H4, R, F @ x0, F @ P0 @ F.T + Q)
    np.testing.assert_allclose(got.means, want_x, rtol=0, atol=1e-6)
    np.testing.assert_allclose(got.covs, want_P, rtol=0, atol=1e-6)


def _outlier_track(rng: np.random.Generator, T: int = 150, frac: float = 0.1
                   ) -> tuple[np.ndarray, np.ndarray]:
    """A box moving at 2 px/frame, detections with 3 px noise, ``frac`` of them replaced by
    boxes 60-120 px away (another object picked by mistake)."""
    t = np.arange(T, dtype=np.float64)
    truth = np.stack([100 + 2 * t, 200 + 0.5 * t, np.full(T, 60.0), np.full(T, 40.0)], axis=1)
    z = truth + rng.normal(0, 3.0, truth.shape)
    bad = rng.choice(T, int(round(frac * T)), replace=False)
    off = rng.uniform(60, 120, (len(bad), 2)) * rng.choice([-1, 1], (len(bad), 2))
    z[bad, :2] += off
    return truth, z_to_box(z)


@pytest.mark.parametrize("kernel", ["huber", "cauchy"])
def test_robust_smoother_beats_plain_with_outliers(rng: np.random.Generator, kernel: str) -> None:
    truth, boxes = _outlier_track(rng)
    frames = np.arange(len(boxes))
    base = dict(meas_std=(3.0, 3.0, 3.0, 3.0), accel_std=(0.2, 0.2, 0.1, 0.1))
    plain = smooth_track(frames, boxes, SmootherParams(robust=None, **base))  # type: ignore[arg-type]
    robust = smooth_track(frames, boxes, SmootherParams(  # type: ignore[arg-type]
        robust=kernel, robust_k=1.345 if kernel == "huber" else 2.385, **base))
    err_plain = np.sqrt(np.mean(np.sum((plain.means[:, :2] - truth[:, :2]) ** 2, axis=1)))
    err_robust = np.sqrt(np.mean(np.sum((robust.means[:, :2] - truth[:, :2]) ** 2, axis=1)))
    assert err_robust < 0.5 * err_plain
    assert err_robust < 3.0  # px: about the detection noise after smoothing


def test_no_outliers_robust_and_plain_agree(rng: np.random.Generator) -> None:
    truth, boxes = _outlier_track(rng, frac=0.0)
    frames = np.arange(len(boxes))
    plain = smooth_track(frames, boxes, SmootherParams(robust=None))
    robust = smooth_track(frames, boxes, SmootherParams(robust="huber", robust_k=3.0))
    assert np.max(np.abs(plain.means[:, :4] - robust.means[:, :4])) < 1.0


def test_held_object_rides_with_its_holder() -> None:
    # a ball seen at frames 0-10 at x=200, then covered by a cup that slides from x=200 (frame
    # 12) to x=400 (frame 42) and stays; the ball is never seen again
    ball_f = np.arange(0, 11)
    ball_b = np.tile([190.0, 290.0, 210.0, 310.0], (len(ball_f), 1))
    cup_f = np.arange(0, 61)
    cx = np.clip(200 + (cup_f - 12) * (200 / 30), 200, 400)
    cup_b = np.stack([cx - 35, np.full_like(cx, 265), cx + 35, np.full_like(cx, 335)], axis=1)
    p = SmootherParams(robust=None)
    tie = HolderTie(cup_f, cup_b, held_from=11, held_to=60)
    held = smooth_track(ball_f, ball_b, p, holder=tie)
    free = smooth_track(ball_f, ball_b, p, until=60)
    assert held.frames[-1] == 60
    assert held.box_at(50)[0] + 10 == pytest.approx(400.0, abs=5.0)  # centre x under the cup
    assert abs(free.box_at(50)[0] + 10 - 200.0) < 5.0  # alone it stays where last seen
    # the cup's motion is seen, so the held ball is known far better than the free guess
    assert held.cov_at(50)[0, 0] < 0.1 * free.cov_at(50)[0, 0]
    np.testing.assert_allclose(held.box_at(5), [190, 290, 210, 310], atol=2.0)


def test_stream_isam2_equals_batch_and_fixed_lag_end(rng: np.random.Generator) -> None:
    truth, boxes = _outlier_track(rng, T=60, frac=0.0)
    frames = np.arange(60)
    keep = np.ones(60, dtype=bool)
    keep[[20, 21, 33]] = False  # frames without a detection
    p = SmootherParams(robust=None)
    batch = smooth_track(frames[keep], boxes[keep], p, until=59)
    full, lagged = StreamSmoother(p), StreamSmoother(p, lag=10)
    for f in frames:
        full.add(int(f), boxes[f] if keep[f] else None)
        lagged.add(int(f), boxes[f] if keep[f] else None)
    for f in (5, 20, 40, 59):
        m, P = full.estimate(f)
        np.testing.assert_allclose(m, batch.means[f], atol=1e-6)
        np.testing.assert_allclose(P, batch.covs[f], atol=1e-6)
    # the newest state of a fixed-lag smoother is the full smoother's (marginalisation is exact
    # on a linear-Gaussian chain)
    m, P = lagged.estimate(59)
    np.testing.assert_allclose(m, batch.means[59], atol=1e-6)
    np.testing.assert_allclose(P, batch.covs[59], atol=1e-6)
    with pytest.raises(ValueError, match="window"):
        lagged.estimate(30)


def test_smoothed_track_frames_and_errors() -> None:
    f = np.array([3, 4, 6])
    b = np.array([[0, 0, 10, 10], [1, 0, 11, 10], [3, 0, 13, 10]], dtype=np.float64)
    s = smooth_track(f, b)
    assert s.frames.tolist() == [3, 4, 5, 6]
    assert box_to_z(s.box_at(5))[2] == pytest.approx(10.0, abs=0.5)
    with pytest.raises(ValueError, match="outside"):
        s.box_at(7)
    with pytest.raises(ValueError, match="increasing"):
        smooth_track(f[::-1], b)
    with pytest.raises(ValueError, match="robust"):
        SmootherParams(robust="tukey")
    with pytest.raises(ValueError, match="meas_std"):
        SmootherParams(meas_std=(1.0, 0.0, 1.0, 1.0))
    with pytest.raises(ValueError, match="first frame"):
        StreamSmoother().add(0, None)


def test_belief_answers_at_a_past_frame_smoothed() -> None:
    # one cup slides right 3 px a frame from frame 0 to 60 and stays; detections every 3rd
    # frame with 3 px noise and one wrong box (40 px off) at frame 30
    from g2tr_belief import Belief, VideoInfo
    from g2tr_belief.observations import Detections

    rng = np.random.default_rng(7)
    recs = []
    for f in range(0, 90, 3):
        cx = 100.0 + 3.0 * min(f, 60)
        b = np.array([cx - 30, 200.0, cx + 30, 260.0]) + rng.normal(0, 3.0, 4)
        if f == 30:
            b[[0, 2]] += 40.0
        recs.append(Detections(source="det", frame=f, boxes=b[None], scores=np.array([0.9]),
                               labels=("cup",)))
    bel = Belief(VideoInfo(source="test", fps=10.0, size=(640, 480), n_frames=90))
    bel.feed(recs)
    now = bel.posterior("give me the cup")
    assert now.frame == 89 and abs(0.5 * (now.box[0] + now.box[2]) - 280.0) < 8.0
    past = bel.posterior("give me the cup", frame=30)
    raw = bel.posterior("give me the cup", frame=30, smooth=False)
    assert past.frame == 30
    cx_s, cx_r = 0.5 * (past.box[0] + past.box[2]), 0.5 * (raw.box[0] + raw.box[2])
    assert abs(cx_s - 190.0) < 10.0  # the smoothed box is where the cup was
    assert abs(cx_s - 190.0) < abs(cx_r - 190.0)  # closer than the filtered one
    with pytest.raises(ValueError, match="frame"):
        bel.posterior("give me the cup", frame=500)
