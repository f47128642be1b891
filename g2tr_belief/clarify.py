"""Clarifying questions: ask the person a word when the posterior is split.

When the MAP answer's ``p`` is below ``ask_below`` and the mass is spread over candidates that a
person could tell apart with a word, :func:`propose` offers the question whose answer is
expected to tell most about the wanted track. Kinds (each groups the probable tracks by what a
person would say of them):

* position at the last frame: "on the left" / "in the middle" / "on the right" (by the order of
  the candidates' box centres, left to right);
* class: the tracks' most probable class words;
* colour: the tracks' most probable colour words (when the tracks have colour evidence);
* order of handling: "the one you moved first" / "... moved later" / "one you did not move" (by
  the start of each track's first segment).

With a truthful person the answer names the wanted track's group, so the expected gain is the
entropy, in bits, of the group masses (groups of one kind cover the same candidates, so the
numbers compare). An answer is one more observation (:class:`ClarifyAnswer`): a likelihood
``1 - error`` for the tracks of the chosen group and ``error`` for every other track, added to the
identity terms (``Belief.posterior(query, clarified=...)``).
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from .geometry import box_centre
from .history import TrackView
from .posterior import UNSEEN, Posterior

__all__ = ["ClarifyOption", "Clarification", "ClarifyAnswer", "ClarifyParams", "propose",
           "clarify_loglik", "track_id"]


@dataclass(frozen=True, slots=True)
class ClarifyParams:
    """When a question is worth asking, and how far an answer is trusted.

    Attributes
    ----------
    ask_below : ask only while the MAP answer's ``p`` is below this.
    min_gain_bits : ask only when the best question is expected to tell at least this much.
    min_p : tracks with less mass are not offered.
    error : chance an answer names the wrong group (a slip, or a word misread on the track).
    """

    ask_below: float = 0.7
    min_gain_bits: float = 0.5
    min_p: float = 0.05
    error: float = 0.05


@dataclass(frozen=True, slots=True)
class ClarifyOption:
    """One answer a person may give: the words, the tracks it names and their mass."""

    answer: str
    ids: tuple[str, ...]
    p: float

    def to_dict(self) -> dict[str, object]:
        return {"answer": self.answer, "ids": list(self.ids), "p": self.p}


@dataclass(frozen=True, slots=True)
class Clarification:
    """A question for the person, its options and its expected gain (bits)."""

    kind: str
    question: str
    options: tuple[ClarifyOption, ...]
    gain_bits: float

    def to_dict(self) -> dict[str, object]:
        """The ``"clarify"`` object of ``g2tr ground --json``."""
        return {"question": self.question, "options": [o.to_dict() for o in self.options]}


@dataclass(frozen=True, slots=True)
class ClarifyAnswer:
    """The person's answer as an observation: the tracks it names, the words, the error rate."""

    answer: str
    ids: tuple[str, ...]
    error: float = 0.05


def track_id(name: str) -> int:
    """``"t3"`` -> 3."""
    return int(name[1:]) if name.startswith("t") and name[1:].isdigit() else UNSEEN


def clarify_loglik(tracks: Sequence[TrackView],
                   answers: Sequence[ClarifyAnswer]) -> dict[str, NDArray[np.float64]]:
    """Named identity contributions over ``tracks`` (shape (N,)) of the person's answers."""
    out: dict[str, NDArray[np.float64]] = {}
    for i, a in enumerate(answers):
        named = {track_id(x) for x in a.ids}
        ll = np.array([np.log(1 - a.error) if tv.id in named else np.log(a.error)
                       for tv in tracks])
        out[f"person said '{a.answer}' #{i}"] = ll - ll.max() if len(ll) else ll
    return out


def _entropy(ps: Sequence[float]) -> float:
    p = np.array([x for x in ps if x > 0], dtype=float)
    p = p / p.sum()
    return float(-(p * np.log2(p)).sum())


def _groups(kind: str, cands: Sequence[tuple[int, float]], tracks: Mapping[int, TrackView],
            frame: int, first_move: Mapping[int, int]) -> list[tuple[str, list[int]]] | None:
    """The candidates grouped by what a person would say of them, or ``None`` when this kind
    cannot tell them apart (or some candidate has no word of this kind)."""
    ids = [j for j, _ in cands]
    words: dict[int, str] = {}
    if kind == "position":
        xs = {}
        for j in ids:
            b = tracks[j].box_at(frame)
            if b is None:
                return None
            xs[j] = float(box_centre(b)[0])
        order = sorted(ids, key=lambda j: xs[j])
        names = {2: ["on the left", "on the right"],
                 3: ["on the left", "in the middle", "on the right"]}.get(len(order))
        if names is None:
            names = [f"number {k + 1} from the left" for k in range(len(order))]
        words = {j: names[k] for k, j in enumerate(order)}
    elif kind == "class":
        for j in ids:
            w = tracks[j].top_class
            if w is None:
                return None
            words[j] = f"the {w}"
    elif kind == "colour":
        for j in ids:
            c = tracks[j].colors
            if not c:
                return None
            words[j] = f"the {max(c.items(), key=lambda kv: kv[1])[0]} one"
    elif kind == "order":
        moved = sorted((first_move[j], j) for j in ids if j in first_move)
        if not moved:
            return None
        for j in ids:
            if j not in first_move:
                words[j] = "one you did not move"
            elif j == moved[0][1] and (len(moved) == 1 or moved[1][0] > moved[0][0]):
                words[j] = "the one you moved first"
            else:
                words[j] = "one you moved later"
    groups: dict[str, list[int]] = {}
    for j in ids:
        groups.setdefault(words[j], []).append(j)
    if len(groups) < 2:
        return None
    return list(groups.items())


_QUESTIONS = {"position": "Which one: {opts}?", "class": "Which do you mean: {opts}?",
              "colour": "Which one: {opts}?", "order": "Do you mean {opts}?"}


def propose(post: Posterior, tracks: Sequence[TrackView] | Mapping[int, TrackView],
            params: ClarifyParams | None = None) -> Clarification | None:
    """The clarifying question worth asking about ``post``, or ``None``.

    ``tracks``: the track views the posterior was computed over. Asked only while the MAP
    ``p`` is below ``ask_below``; the kind with the largest expected gain is chosen (ties: the
    order position, class, colour, order), if that gain is at least ``min_gain_bits``.
    """
    cp = params or ClarifyParams()
    if not post.candidates or post.p >= cp.ask_below:
        return None
    tv = tracks if isinstance(tracks, Mapping) else {t.id: t for t in tracks}
    cands = [(j, p) for j, p in sorted(post.target_p.items(), key=lambda kv: -kv[1])
             if p >= cp.min_p and j in tv]
    if len(cands) < 2:
        return None
    first_move: dict[int, int] = {}
    for seg, _ in post.segment_p:
        if seg.kind == "move":
            first_move[seg.track] = min(first_move.get(seg.track, seg.start), seg.start)
    mass = dict(cands)
    best: Clarification | None = None
    for kind in ("position", "class", "colour", "order"):
        groups = _groups(kind, cands, tv, post.frame, first_move)
        if groups is None:
            continue
        opts = tuple(ClarifyOption(w, tuple(f"t{j}" for j in js),
                                   float(sum(mass[j] for j in js))) for w, js in groups)
        gain = _entropy([o.p for o in opts])
        if best is None or gain > best.gain_bits + 1e-12:
            text = _QUESTIONS[kind].format(opts=" or ".join(o.answer for o in opts))
            best = Clarification(kind, text, opts, gain)
    if best is None or best.gain_bits < cp.min_gain_bits:
        return None
    return best
