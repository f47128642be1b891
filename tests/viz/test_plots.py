"""Plots write decodable PNGs; the reliability table is checked against hand-computed values."""

from __future__ import annotations

import cv2
import numpy as np
import pytest

from g2tr_belief.viz.plots import (
    PlotError,
    plot_containment,
    plot_event_time,
    plot_identity,
    plot_reliability,
    reliability,
)


def _png_size(data: bytes) -> tuple[int, int]:
    assert data[:8] == b"\x89PNG\r\n\x1a\n"
    img = cv2.imdecode(np.frombuffer(data, np.uint8), cv2.IMREAD_COLOR)
    assert img is not None
    return img.shape[1], img.shape[0]


def test_reliability_closed_form() -> None:
    r = reliability([0.05, 0.15, 0.15, 0.95, 1.0], [0, 1, 0, 1, 1], n_bins=10)
    assert r.n == 5
    assert r.counts.tolist() == [1, 2, 0, 0, 0, 0, 0, 0, 0, 2]
    assert r.confidence[0] == pytest.approx(0.05)
    assert r.confidence[1] == pytest.approx(0.15)
    assert r.confidence[9] == pytest.approx(0.975)
    assert np.isnan(r.confidence[2]) and np.isnan(r.accuracy[2])
    assert r.accuracy[[0, 1, 9]].tolist() == [0.0, 0.5, 1.0]
    # 1/5 |0 - .05| + 2/5 |.5 - .15| + 2/5 |1 - .975|
    assert r.ece == pytest.approx(0.01 + 0.14 + 0.01, abs=1e-12)


def test_reliability_perfect_and_bad_input() -> None:
    r = reliability([0.0, 0.0, 1.0], [False, False, True], n_bins=2)
    assert r.ece == 0.0 and r.counts.tolist() == [2, 1]
    with pytest.raises(PlotError, match="correct"):
        reliability([0.5, 0.5], [1])
    with pytest.raises(PlotError, match="p"):
        reliability([1.5], [1])
    with pytest.raises(PlotError, match="p"):
        reliability([float("nan")], [1])
    with pytest.raises(PlotError, match="correct"):
        reliability([0.5], [2])
    with pytest.raises(PlotError, match="n_bins"):
        reliability([0.5], [1], n_bins=0)


def test_plots_are_pngs_of_the_stated_size(tiny_timeline, tmp_path) -> None:  # type: ignore[no-untyped-def]
    tl = tiny_timeline
    assert _png_size(plot_event_time(tl, tmp_path / "e.png")) == (700, 260)
    assert (tmp_path / "e.png").read_bytes()[:4] == b"\x89PNG"
    assert _png_size(plot_identity(tl)) == (700, 420)
    assert _png_size(plot_containment(tl, 25)) == (550, 360)
    assert _png_size(plot_containment(tl, 5)) == (550, 360)  # no edge: a note instead
    r = reliability([0.2, 0.8], [0, 1])
    assert _png_size(plot_reliability([("a", r), ("b", r)])) == (480, 500)
    with pytest.raises(PlotError):
        plot_reliability([])
