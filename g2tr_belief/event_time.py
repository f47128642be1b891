"""The event-time belief: a log-probability over frames for one temporal question.

Each ``event_time`` answer ``k`` (seconds) has likelihood ``(1 - eps) N(t; k, sigma) + eps / T``
(:func:`g2tr_belief.likelihoods.event_time_loglik`); answers multiply, so their log-likelihoods
add. Interaction evidence from the tracks enters through the segments' spans
(:func:`interval_logmass`, used by ``posterior``). Everything here is a pure function of its
inputs.
"""

from __future__ import annotations

from collections.abc import Iterable

import numpy as np
from numpy.typing import NDArray
from scipy.special import logsumexp

from .likelihoods import EventTimeCard, event_time_loglik

__all__ = ["time_loglik", "normalise", "interval_logmass"]


def time_loglik(answers: Iterable[tuple[float, EventTimeCard]], fps: float,
                n_frames: int) -> NDArray[np.float64]:
    """Sum of the answers' log-likelihoods over frames ``0 .. n_frames - 1``: shape (n_frames,).

    ``answers`` are ``(seconds, card)`` pairs. With no answers the result is all zeros (flat).
    """
    frames = np.arange(n_frames, dtype=np.float64)
    total = np.zeros(n_frames)
    for seconds, card in answers:
        total += event_time_loglik(frames, seconds, fps, card, n_frames)
    return total


def normalise(logp: NDArray[np.float64]) -> NDArray[np.float64]:
    """Log-probabilities that sum to one (``logp - logsumexp(logp)``); all ``-inf`` stays so."""
    z = logsumexp(logp)
    if not np.isfinite(z):
        return np.full_like(logp, -np.inf)
    return logp - z


def interval_logmass(loglik: NDArray[np.float64], start: int, end: int) -> float:
    """``log mean_{t in [start, end]} exp(loglik[t])``: the likelihood of the answers given that
    the event happened at an unknown frame of the interval (uniform within it)."""
    a, b = max(int(start), 0), min(int(end), len(loglik) - 1)
    if b < a:
        return float(-np.inf)
    return float(logsumexp(loglik[a:b + 1]) - np.log(b - a + 1))
