"""Plots of a run and of an experiment (matplotlib, PNG).

Every function draws on its own :class:`matplotlib.figure.Figure` with the Agg canvas (no pyplot,
no global state) and writes a PNG. :func:`reliability` computes a reliability table and the
expected calibration error from ``(p, correct)`` pairs; :func:`plot_reliability` draws it.
"""

from __future__ import annotations

import io
import os
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path

import networkx as nx
import numpy as np
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure
from numpy.typing import ArrayLike, NDArray

from ..containment import GONE, IN_PLACE, containment_graph
from ..likelihoods import Cards
from .overlay import PALETTE, track_name
from .timeline import Timeline, event_prob

__all__ = ["plot_event_time", "plot_identity", "plot_containment", "Reliability", "reliability",
           "plot_reliability", "figure_png", "PlotError"]


class PlotError(ValueError):
    """Bad input to a plot: names the argument and the reason."""


def _rgb(track_id: int) -> tuple[float, float, float]:
    b, g, r = PALETTE[int(track_id) % len(PALETTE)]
    return r / 255, g / 255, b / 255


def figure_png(fig: Figure, path: str | os.PathLike[str] | None = None, dpi: int = 100) -> bytes:
    """The PNG bytes of ``fig``; also written to ``path`` when given."""
    FigureCanvasAgg(fig)
    buf = io.BytesIO()
    fig.savefig(buf, format="png", dpi=dpi)
    data = buf.getvalue()
    if path is not None:
        p = Path(path)
        p.parent.mkdir(parents=True, exist_ok=True)
        p.write_bytes(data)
    return data


def plot_event_time(tl: Timeline, path: str | os.PathLike[str] | None = None,
                    cards: Cards | None = None) -> bytes:
    """The event-time posterior over seconds, each model's ``event_time`` answer a dashed line,
    the most probable second a marker. When the query names no event, the answers' own
    likelihood is drawn instead (the title says so). Returns the PNG bytes."""
    p, what = event_prob(tl, cards)
    t = np.arange(tl.n_frames) / tl.fps
    fig = Figure(figsize=(7.0, 2.6), layout="constrained")
    ax = fig.add_subplot()
    ax.fill_between(t, p, color="tab:blue", alpha=0.3, lw=0)
    ax.plot(t, p, color="tab:blue", lw=1.5, label=what)
    for i, r in enumerate(tl.answers):
        ax.axvline(r.seconds, color="tab:red", ls="--", lw=1.2,
                   label=f"answer: {r.source} {r.seconds:g} s")
        ax.annotate(r.source, (r.seconds, p.max() * (0.95 - 0.12 * i)), color="tab:red",
                    fontsize=8, xytext=(3, 0), textcoords="offset points")
    if tl.final.event_seconds is not None:
        ev = tl.final.event_seconds
        ax.plot([ev], [p[int(round(ev * tl.fps))]], "v", color="tab:orange", ms=9,
                label=f"most probable {ev:.1f} s")
    ax.set_xlim(0, (tl.n_frames - 1) / tl.fps)
    ax.set_ylim(0, max(float(p.max()) * 1.1, 1e-6))
    ax.set_xlabel("time (s)")
    ax.set_ylabel("p(event at frame)")
    ax.set_title(f"{what}: {tl.query.instruction!r}", fontsize=9)
    ax.legend(fontsize=7, loc="upper right")
    return figure_png(fig, path)


def plot_identity(tl: Timeline, path: str | os.PathLike[str] | None = None,
                  min_p: float = 0.02) -> bytes:
    """Two panels over the checkpoint frames: ``p(target = track)`` for every track that reached
    ``min_p``, and the answer's mass by carrier (which object's box answers; "gone" when it left
    the view). Returns the PNG bytes."""
    frames, ident = tl.identity_over_time()
    _, carr = tl.carrier_over_time()
    t = frames / tl.fps
    fig = Figure(figsize=(7.0, 4.2), layout="constrained")
    a1, a2 = fig.subplots(2, 1, sharex=True)
    for k, v in ident.items():
        if v.max() >= min_p:
            a1.step(t, v, where="post", color=_rgb(k), lw=2, marker="o", ms=3,
                    label=track_name(tl.tracks.get(k), k))
    a1.set_ylabel("p(target = track)")
    a1.set_ylim(-0.02, 1.02)
    a1.set_title(f"identity posterior over time (log prefixes): {tl.query.instruction!r}",
                 fontsize=9)
    a1.legend(fontsize=7, loc="center left", bbox_to_anchor=(1.0, 0.5))
    for c, v in carr.items():
        if v.max() < min_p:
            continue
        if c == "gone":
            a2.step(t, v, where="post", color="0.5", ls="--", lw=1.5, label="gone")
        else:
            k = int(c[1:]) if c[1:].isdigit() else 0
            a2.step(t, v, where="post", color=_rgb(k), lw=2, marker="s", ms=3,
                    label="box of " + track_name(tl.tracks.get(k), k))
    a2.set_ylabel("answer mass")
    a2.set_xlabel("log up to time (s)")
    a2.set_ylim(-0.02, 1.02)
    a2.set_xlim(0, (tl.n_frames - 1) / tl.fps)
    a2.legend(fontsize=7, loc="center left", bbox_to_anchor=(1.0, 0.5))
    return figure_png(fig, path)


def plot_containment(tl: Timeline, frame: int | None = None,
                     path: str | os.PathLike[str] | None = None, min_p: float = 0.05) -> bytes:
    """The containment graph at ``frame`` (default: the last stepped frame): hidden objects on
    top, their possible holders below, edges labelled ``p`` (``in``: inside/under, ``as``: came
    back as that newer track). Returns the PNG bytes."""
    st = tl.state_at(tl.n_frames - 1 if frame is None else int(frame))
    fig = Figure(figsize=(5.5, 3.6), layout="constrained")
    ax = fig.add_subplot()
    ax.set_axis_off()
    f = st.frame if st is not None else 0
    ax.set_title(f"containment at frame {f} ({f / tl.fps:.1f} s)", fontsize=9)
    g = containment_graph({} if st is None else st.holders, min_p=min_p)
    if g.number_of_edges() == 0:
        ax.text(0.5, 0.5, "every object in view: no containment edge", ha="center",
                va="center", fontsize=9, transform=ax.transAxes)
        return figure_png(fig, path)
    hidden = sorted(k for k in g.nodes if st is not None and k in st.holders)
    rest = sorted((k for k in g.nodes if k not in hidden), key=str)
    pos: dict[object, tuple[float, float]] = {}
    for i, k in enumerate(hidden):
        pos[k] = ((i + 1) / (len(hidden) + 1), 1.0)
    for i, k in enumerate(rest):
        pos[k] = ((i + 1) / (len(rest) + 1), 0.0)
    labels = {k: (track_name(tl.tracks.get(k), k) if isinstance(k, int) else
                  {GONE: "out of view", IN_PLACE: "in its place"}.get(k, str(k))) for k in g.nodes}
    colors = [_rgb(k) if isinstance(k, int) else (0.8, 0.8, 0.8) for k in g.nodes]
    nx.draw_networkx_nodes(g, pos, ax=ax, node_color=colors, node_size=900,
                           edgecolors="black")
    nx.draw_networkx_labels(g, pos, labels=labels, ax=ax, font_size=7)
    widths = [1 + 4 * d["p"] for _, _, d in g.edges(data=True)]
    nx.draw_networkx_edges(g, pos, ax=ax, width=widths, arrows=True, arrowsize=14,
                           node_size=900, edge_color="0.25")
    nx.draw_networkx_edge_labels(
        g, pos, ax=ax, font_size=7,
        edge_labels={(u, v): f"{d['kind']} {d['p']:.2f}" for u, v, d in g.edges(data=True)})
    ax.set_xlim(-0.05, 1.05)
    ax.set_ylim(-0.3, 1.3)
    return figure_png(fig, path)


@dataclass(frozen=True, slots=True, eq=False)
class Reliability:
    """A reliability table.

    Attributes
    ----------
    edges : (B + 1,) bin edges in [0, 1]; bin ``b`` is ``[edges[b], edges[b+1])``, the last closed.
    counts : (B,) answers per bin.
    confidence : (B,) mean ``p`` per bin (NaN where empty).
    accuracy : (B,) share correct per bin (NaN where empty).
    ece : expected calibration error ``sum_b counts_b / n * |accuracy_b - confidence_b|``.
    n : number of answers.
    """

    edges: NDArray[np.float64]
    counts: NDArray[np.int64]
    confidence: NDArray[np.float64]
    accuracy: NDArray[np.float64]
    ece: float
    n: int


def reliability(p: ArrayLike, correct: ArrayLike, n_bins: int = 10) -> Reliability:
    """The reliability table of answers given with confidence ``p`` (N,) that were ``correct``
    (N,) (bool or 0/1), in ``n_bins`` equal bins.

    Raises
    ------
    PlotError : on mismatched lengths, ``p`` outside [0, 1] or NaN, or ``n_bins < 1``.
    """
    pa = np.asarray(p, dtype=np.float64).ravel()
    ca = np.asarray(correct).ravel()
    if n_bins < 1:
        raise PlotError(f"n_bins: expected >= 1, got {n_bins}")
    if pa.shape != ca.shape:
        raise PlotError(f"correct: expected {pa.size} values like p, got {ca.size}")
    if np.isnan(pa).any() or (pa < 0).any() or (pa > 1).any():
        raise PlotError("p: every value must be a probability in [0, 1]")
    if ca.dtype != np.bool_ and not np.isin(ca, (0, 1)).all():
        raise PlotError("correct: expected booleans or 0/1")
    ok = ca.astype(bool)
    edges = np.linspace(0.0, 1.0, n_bins + 1)
    idx = np.clip(np.searchsorted(edges, pa, side="right") - 1, 0, n_bins - 1)
    counts = np.bincount(idx, minlength=n_bins).astype(np.int64)
    with np.errstate(invalid="ignore", divide="ignore"):
        conf = np.bincount(idx, weights=pa, minlength=n_bins) / counts
        acc = np.bincount(idx, weights=ok.astype(np.float64), minlength=n_bins) / counts
    n = int(pa.size)
    filled = counts > 0
    ece = float(np.sum(counts[filled] / n * np.abs(acc[filled] - conf[filled]))) if n else 0.0
    return Reliability(edges=edges, counts=counts, confidence=conf, accuracy=acc, ece=ece, n=n)


def plot_reliability(tables: Reliability | Sequence[tuple[str, Reliability]],
                     path: str | os.PathLike[str] | None = None,
                     title: str = "reliability") -> bytes:
    """Accuracy against confidence per bin for one table or several named ones (methods), the
    diagonal for perfect calibration, bin counts below, ECE in the legend. Returns PNG bytes."""
    named = [("", tables)] if isinstance(tables, Reliability) else list(tables)
    if not named:
        raise PlotError("tables: expected at least one reliability table")
    fig = Figure(figsize=(4.8, 5.0), layout="constrained")
    a1, a2 = fig.subplots(2, 1, sharex=True, height_ratios=(3, 1))
    a1.plot([0, 1], [0, 1], color="0.6", ls=":", lw=1, label="calibrated")
    width = 1.0 / len(named[0][1].counts) / (len(named) + 0.5)
    for i, (name, r) in enumerate(named):
        m = r.counts > 0
        centres = (r.edges[:-1] + r.edges[1:]) / 2
        lab = (name + ": " if name else "") + f"ECE {r.ece:.3f} (n={r.n})"
        a1.plot(r.confidence[m], r.accuracy[m], marker="o", lw=1.5, label=lab)
        a2.bar(centres + (i - (len(named) - 1) / 2) * width, r.counts, width=width,
               label=name or None)
    a1.set_ylabel("accuracy")
    a1.set_xlim(0, 1)
    a1.set_ylim(0, 1)
    a1.set_title(title, fontsize=9)
    a1.legend(fontsize=7, loc="upper left")
    a2.set_xlabel("confidence p")
    a2.set_ylabel("answers")
    if len(named) > 1:
        a2.legend(fontsize=7)
    return figure_png(fig, path)
