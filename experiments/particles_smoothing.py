"""Figures of the particle set and the track smoother (issue 11), each measured by this script.

- the gtsam smoother against filterpy's Kalman filter + RTS smoother on a linear-Gaussian chain
  (largest difference of means and covariances);
- a track with 10% outlier detections: position RMSE of the plain, Huber and Cauchy smoothers;
- the particle posterior against exact enumeration on shell games of 2 and 3 cups with 1 and 2
  swaps (total-variation distance, default particle count);
- speed: particle-filter frames per second at 256 and 4,096 particles (10 objects), and the
  batch smoother on a 3,000-frame track.

Usage::

    python -m experiments.particles_smoothing --out experiments/results/particles_smoothing.md

The exact enumeration and the shell games are the test suite's (``tests/tracking/
test_particles.py``), read from ``tests/`` beside this package.
"""

from __future__ import annotations

import argparse
import importlib.util
import sys
import time
from collections.abc import Sequence
from pathlib import Path

import numpy as np
import torch

from g2tr_belief.smoothing import SmootherParams, smooth_chain, smooth_track, wnoa_model
from g2tr_belief.tracking.kalman import z_to_box
from g2tr_belief.tracking.particles import ParticleParams, ParticleSet

ROOT = Path(__file__).resolve().parents[1]
H4 = np.eye(4, 8)


def _chain_vs_filterpy(rng: np.random.Generator) -> tuple[float, float]:
    from filterpy.kalman import KalmanFilter

    F, Q = wnoa_model(1.0, (0.5, 0.5, 0.25, 0.25))
    R = np.diag([9.0, 9.0, 16.0, 16.0])
    x = np.array([100, 100, 50, 50, 2, 1, 0, 0.0])
    zs = []
    for _ in range(200):
        x = F @ x + rng.multivariate_normal(np.zeros(8), Q)
        zs.append(H4 @ x + rng.multivariate_normal(np.zeros(4), R))
    z = np.array(zs)
    z[[10, 11, 50]] = np.nan
    x0, P0 = np.array([90, 95, 45, 55, 0, 0, 0, 0.0]), np.diag([100.0] * 4 + [4.0] * 4)
    kf = KalmanFilter(dim_x=8, dim_z=4)
    kf.F, kf.Q, kf.H, kf.R = F, Q, H4, R
    kf.x, kf.P = x0.reshape(8, 1).copy(), P0.copy()
    mu, cov, _, _ = kf.batch_filter([None if np.isnan(r).any() else r.reshape(4, 1) for r in z])
    xs, Ps, _, _ = kf.rts_smoother(mu, cov)
    got = smooth_chain(z, F, Q, H4, R, F @ x0, F @ P0 @ F.T + Q)
    return (float(np.abs(got.means - xs.reshape(len(z), 8)).max()),
            float(np.abs(got.covs - Ps).max()))


def _outliers(rng: np.random.Generator, T: int = 300) -> dict[str, float]:
    t = np.arange(T, dtype=np.float64)
    truth = np.stack([100 + 2 * t, 200 + 0.5 * t, np.full(T, 60.0), np.full(T, 40.0)], axis=1)
    z = truth + rng.normal(0, 3.0, truth.shape)
    bad = rng.choice(T, T // 10, replace=False)
    z[bad, :2] += rng.uniform(60, 120, (len(bad), 2)) * rng.choice([-1, 1], (len(bad), 2))
    base = {"meas_std": (3.0, 3.0, 3.0, 3.0), "accel_std": (0.2, 0.2, 0.1, 0.1)}
    out = {}
    for name, kw in (("plain", {"robust": None}), ("huber", {"robust": "huber"}),
                     ("cauchy", {"robust": "cauchy", "robust_k": 2.385})):
        s = smooth_track(np.arange(T), z_to_box(z), SmootherParams(**base, **kw))  # type: ignore[arg-type]
        out[name] = float(np.sqrt(np.mean(np.sum((s.means[:, :2] - truth[:, :2]) ** 2, 1))))
    return out


def _tests_module():  # type: ignore[no-untyped-def]
    path = ROOT / "tests" / "tracking" / "test_particles.py"
    spec = importlib.util.spec_from_file_location("_test_particles", path)
    assert spec is not None and spec.loader is not None
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


def _exact_tv(seeds: int) -> dict[str, tuple[float, float, list[float]]]:
    T = _tests_module()
    out = {}
    for name, (n_cups, swaps) in T.GAMES.items():
        start, dets, end = T.shell_game(n_cups, swaps, np.random.default_rng(3))
        p = T._params()
        groups = np.array([0] * n_cups + [1])
        cont = np.array([True] * n_cups + [False])
        hyps, _ = T.enumerate_posterior(start, dets, p, groups, cont)
        exact: dict[tuple[int, ...], float] = {}
        for x, h, w in hyps:
            a = T._answer(x, h, end)
            exact[a] = exact.get(a, 0.0) + w
        tvs = []
        for s in range(seeds):
            ps = ParticleSet(start, torch.Generator().manual_seed(s), p, groups=groups,
                             containers=cont)
            for Z in dets:
                ps.step(Z, T.DT)
            tvs.append(T._tv(T._particle_answers(ps, end), exact))
        out[name] = (max(exact.values()), float(np.mean(tvs)), tvs)
    return out


def _pf_fps(n: int, device: str, steps: int = 30) -> float:
    rng = np.random.default_rng(0)
    K = 10
    xs = 60 + 55 * np.arange(K)
    start = np.stack([xs - 20, np.full(K, 200.0), xs + 20, np.full(K, 240.0)], 1)
    ps = ParticleSet(start, torch.Generator(device=device).manual_seed(0),
                     ParticleParams(n_particles=n), groups=[0] * K,
                     containers=[True] * 5 + [False] * 5)
    frames = [start + np.array([t, 0, t, 0.0]) + rng.normal(0, 2, (K, 4)) for t in range(steps)]
    keep = [rng.random(K) > 0.1 for _ in range(steps)]
    ps.step(frames[0][keep[0]], 3.0)  # warm-up
    if device == "cuda":
        torch.cuda.synchronize()
    t0 = time.perf_counter()
    for Z, k in zip(frames[1:], keep[1:], strict=True):
        ps.step(Z[k], 3.0)
    if device == "cuda":
        torch.cuda.synchronize()
    return (steps - 1) / (time.perf_counter() - t0)


def _smoother_s(T: int = 3000) -> float:
    rng = np.random.default_rng(0)
    t = np.arange(T, dtype=np.float64)
    b = np.stack([100 + 0.1 * t, 200 + 0.05 * t, np.full(T, 60.0), np.full(T, 40.0)], 1)
    z = b + rng.normal(0, 3.0, b.shape)
    t0 = time.perf_counter()
    smooth_track(np.arange(T), z_to_box(z))
    return time.perf_counter() - t0


def main(argv: Sequence[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--out", default=None, help="write the figures as markdown here")
    ap.add_argument("--seeds", type=int, default=5, help="particle-set seeds per shell game")
    ap.add_argument("--skip-exact", action="store_true", help="no enumeration (speed only)")
    a = ap.parse_args(argv)
    rng = np.random.default_rng(20261215)
    lines = ["# Particle set and track smoother (issue 11)", "",
             "Made by `python -m experiments.particles_smoothing" +
             (f" --out {a.out}" if a.out else "") + f" --seeds {a.seeds}`; "
             f"torch {torch.__version__}, {torch.get_num_threads()} threads, "
             f"CPU{' and ' + torch.cuda.get_device_name() if torch.cuda.is_available() else ''}.",
             ""]
    dm, dc = _chain_vs_filterpy(rng)
    lines += [f"- gtsam smoother vs filterpy KF + RTS, 200-step linear-Gaussian chain with 3 gaps: "
              f"largest difference of means {dm:.1e}, of covariances {dc:.1e}"]
    o = _outliers(rng)
    lines += [f"- 300 frames, 10% outlier detections (60-120 px off), position RMSE: plain "
              f"{o['plain']:.2f} px, Huber {o['huber']:.2f} px, Cauchy {o['cauchy']:.2f} px"]
    if not a.skip_exact:
        for name, (pmax, tv, tvs) in _exact_tv(a.seeds).items():
            lines += [f"- {name}: exact posterior's top answer {pmax:.3f}; particle set "
                      f"({ParticleParams().n_particles} particles) TV distance mean {tv:.4f}, "
                      f"max {max(tvs):.4f} over seeds 0-{a.seeds - 1}"]
    for dev in ["cpu"] + (["cuda"] if torch.cuda.is_available() else []):
        f256, f4k = _pf_fps(256, dev), _pf_fps(4096, dev)
        lines += [f"- particle filter, 10 objects, {dev}: {f256:.1f} frames/s at 256 particles, "
                  f"{f4k:.1f} frames/s at 4,096"]
    lines += [f"- batch smoother (Levenberg-Marquardt, Huber, marginals), 3,000-frame track: "
              f"{_smoother_s():.2f} s"]
    text = "\n".join(lines) + "\n"
    print(text)
    if a.out:
        Path(a.out).write_text(text, encoding="utf-8")
    return 0


if __name__ == "__main__":
    sys.exit(main())
