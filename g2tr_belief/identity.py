"""The identity belief: log-likelihood over tracks of being the wanted object.

Sources, each a named contribution so that :meth:`Belief.explain` can say which moved the belief:
the query's class word and attributes against each track's class and colour evidence, ``class``
answers, ``choice`` answers over visual prompts, and phrase detections. Pure functions.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray
from scipy.special import logsumexp

from .geometry import box_centre, iou_matrix
from .history import TrackView
from .likelihoods import ChoiceCard, ClassCard, DetectorCard, choice_loglik, label_loglik
from .observations import Choice, ClassAnswer, Detections
from .query import Query

__all__ = ["IdentityEvidence", "IdentityParams", "identity_loglik", "SYNONYMS", "class_match"]

#: Words a model may use for the same class.
SYNONYMS: Mapping[str, frozenset[str]] = {
    "cup": frozenset({"cup", "mug", "glass"}),
    "cloth": frozenset({"cloth", "towel", "rag", "napkin"}),
    "notebook": frozenset({"notebook", "book"}),
    "marker": frozenset({"marker", "pen"}),
    "medicine": frozenset({"medicine", "pill", "pills", "bottle of pills", "pill bottle"}),
    "cube": frozenset({"cube", "block"}),
}


#: Likelihood of the query's class word for a track surely of another class.
CLASS_WORD_FLOOR = 1e-3


@dataclass(frozen=True, slots=True)
class IdentityParams:
    """Likelihood values of the query-word terms (likelihoods in (0, 1], frames, log units)."""

    class_word_unknown: float = 0.05  # class word vs a track with no class evidence
    generic_share: float = 0.3  # share of a generic label ("object") that counts for any class
    colour_floor: float = 0.03  # least colour likelihood of a track with colour evidence
    colour_unknown: float = 0.1  # colour likelihood of a track with no colour evidence
    side_plausible_log: float = 2.0  # tracks within this of the best (log) are ranked by side
    side_top: float = 0.9  # likelihood of the leftmost / rightmost plausible track
    side_scale: float = 0.5  # likelihood falls by e per this many object extents from the side
    side_floor: float = 0.01  # least likelihood of a track, on the ranking or off it
    seen_within: int = 30  # frames: a track seen this close to a choice / phrase was shown
    # class word outside the sources' vocabulary (its vocab_match's unlisted mass), any track:
    # a word the sources cannot tell apart says little, as for a track with no class evidence
    unlisted_word_fit: float = 0.05


def class_match(word: str) -> frozenset[str]:
    w = word.lower().strip()
    for k, syn in SYNONYMS.items():
        if w == k or w in syn:
            return syn | {k}
    return frozenset({w})


@dataclass(frozen=True, slots=True)
class IdentityEvidence:
    """The identity-relevant records of a log, with the cards that read them."""

    class_answers: tuple[tuple[ClassAnswer, ClassCard], ...] = ()
    choices: tuple[tuple[Choice, ChoiceCard], ...] = ()
    phrases: tuple[tuple[Detections, DetectorCard], ...] = ()


#: Labels that name no class: a detector that says "object" has said nothing against "cloth".
GENERIC_LABELS = frozenset({"object", "thing", "item", "unknown", ""})


def _class_p(tv: TrackView, word: str, generic_share: float = 0.3) -> float | None:
    if not tv.class_logp:
        return None
    generic = sum(tv.class_p(w) for w in GENERIC_LABELS)
    return min(1.0, sum(tv.class_p(w) for w in class_match(word)) + generic_share * generic)


def _word_p(tv: TrackView, query: Query, ip: IdentityParams) -> float | None:
    """How well the track fits the query's class word: the word itself, or its soft match to
    the sources' vocabulary (``Query.vocab_match``), whichever fits better; the match's
    unlisted mass ("none of these") fits any track a little."""
    word = query.object_class
    own = _class_p(tv, word, ip.generic_share) if word else None
    if not query.vocab_match or own is None:
        return own
    matched = sum(w * (_class_p(tv, c, ip.generic_share) or 0.0) for c, w in query.vocab_match)
    rest = max(0.0, 1.0 - sum(w for _, w in query.vocab_match))
    return max(own, matched + rest * ip.unlisted_word_fit)


def identity_loglik(tracks: Sequence[TrackView], query: Query, ev: IdentityEvidence,
                    min_iou: float = 0.5,
                    params: IdentityParams | None = None) -> dict[str, NDArray[np.float64]]:
    """Named log-likelihood contributions over ``tracks``, each of shape (N,)."""
    ip = params or IdentityParams()
    n = len(tracks)
    out: dict[str, NDArray[np.float64]] = {}
    if n == 0:
        return out
    if query.object_class:
        ps = [_word_p(tv, query, ip) for tv in tracks]
        if any(p is not None for p in ps):
            # The user's own word is the strongest class evidence there is: it is what they
            # want, wrong only when the parser is; a VLM's class answer (accuracy ~0.85 over
            # 15 words, a likelihood ratio of ~80) must not outvote it.
            out[f"class word '{query.object_class}'"] = np.log(
                np.array([ip.class_word_unknown if p is None else max(p, CLASS_WORD_FLOOR)
                          for p in ps]))
    colours = [a for a in query.attributes if a not in (
        "left", "right", "near", "far", "top", "bottom", "dirty", "big", "small", "large")]
    for c in colours:
        if any(tv.colors for tv in tracks):
            out[f"colour '{c}'"] = np.log(np.array(
                [max(tv.colors.get(c, 0.0), ip.colour_floor) if tv.colors else ip.colour_unknown
                 for tv in tracks]))
    # the first side word's ranking now (track index -> rank), for the choices below
    side_rank: tuple[str, list[int]] | None = None
    for side in ("left", "right", "near", "far"):
        if side in query.attributes:
            last = [tv.box_at(tv.last_seen) for tv in tracks]
            # left / right by the centre's x; near / far (to the camera) by its y, the nearest
            # lowest in the image
            axis = 0 if side in ("left", "right") else 1
            xs = np.array([np.nan if b is None else float(box_centre(b)[axis]) for b in last])
            # a soft ranking among the tracks that fit the other evidence so far
            base = np.zeros(n)
            for v in out.values():
                base = base + v
            order = np.argsort(xs if side in ("left", "far") else -xs)  # far: smallest y
            lik = np.full(n, ip.side_floor)
            plausible = [i for i in order if np.isfinite(xs[i])
                         and base[i] > base.max() - ip.side_plausible_log]
            if plausible:
                # how far each is from the asked side, in object extents along the axis: "on
                # the left" of three cups in a row leaves little doubt, of two touching ones
                # some
                ext = np.array([np.nan if b is None else float(b[axis + 2] - b[axis])
                                for b in last])
                best = plausible[0]
                for i in plausible:
                    gap = abs(xs[i] - xs[best]) / max(0.5 * (ext[i] + ext[best]), 1.0)
                    lik[i] = max(ip.side_top * math.exp(-gap / ip.side_scale), ip.side_floor)
            out[f"'{side}'"] = np.log(lik)
            if side_rank is None:
                side_rank = (side, [int(i) for i in plausible])
    for i, (ans, ccard) in enumerate(ev.class_answers):
        ll = np.array([label_loglik(ans.label, _syn_logp(tv, ans.label), ccard.accuracy,
                                    ccard.n_alternatives) if tv.class_logp else 0.0
                       for tv in tracks])
        out[f"class answer '{ans.label}' ({ans.source}) #{i}"] = ll - ll.max()
    for i, (ch, chcard) in enumerate(ev.choices):
        boxes = [tv.box_at(ch.frame) for tv in tracks]
        matched = np.full(n, -1, dtype=np.int64)
        have = [k for k, b in enumerate(boxes) if b is not None
                and tracks[k].seen_near(ch.frame, ip.seen_within)]
        if have:
            iou = iou_matrix(np.array([boxes[k] for k in have]), ch.options)
            for r, k in enumerate(have):
                opt = int(np.argmax(iou[r]))
                if iou[r, opt] >= min_iou:
                    matched[k] = opt
        if side_rank is not None and query.verb is None:
            matched = _by_rank_then(matched, tracks, side_rank, ch.frame, ip.seen_within)
        out[choice_name(i, ch)] = choice_loglik(matched, ch.chosen, len(ch.options), chcard)
    for i, (det, dcard) in enumerate(ev.phrases):
        # A phrase that is only a class word ("cup") says which objects are cups, which the
        # detector stream already tells; a referring expression ("the yellow cube in the middle")
        # points at one object, like a choice among the objects visible then.
        if det.phrase is None or len(det.boxes) == 0 or not _is_referring(det.phrase):
            continue
        boxes = [tv.box_at(det.frame) for tv in tracks]
        have = [k for k, b in enumerate(boxes) if b is not None and
                tracks[k].seen_near(det.frame, ip.seen_within)]
        if not have:
            continue
        # the grounder's top box points at the object; equal scores (or look-alike tracks on
        # one box) share the pointing, so the order of boxes and tracks cannot matter
        top = np.flatnonzero(det.scores >= det.scores.max() - 1e-12)
        n_opts = max(len(have), 2)
        card_c = ChoiceCard(dcard.referring_accuracy)
        per_box = []
        for bi in top:
            iou = iou_matrix(np.array([boxes[k] for k in have]), det.boxes[bi][None])[:, 0]
            matched = np.full(n, -1, dtype=np.int64)
            matched[have] = 1  # shown, not pointed at
            hits = [have[r] for r in np.flatnonzero((iou >= min_iou) &
                                                    (iou >= iou.max() - 1e-12))]
            if not hits:
                per_box.append(choice_loglik(matched, 0, n_opts, card_c))
                continue
            for k in hits:  # each of several equal tracks is the pointed one, in turn
                m = matched.copy()
                m[k] = 0
                per_box.append(choice_loglik(m, 0, n_opts, card_c))
        ll = logsumexp(np.array(per_box), axis=0) - np.log(len(per_box))
        out[f"referring phrase '{det.phrase}' at frame {det.frame} ({det.source}) #{i}"] = ll
    return out


def choice_name(i: int, ch: Choice) -> str:
    """The name of the ``i``-th choice's term in :func:`identity_loglik`'s output."""
    return f"choice of option {ch.chosen} at frame {ch.frame} ({ch.source}) #{i}"


def choice_windows(ev: IdentityEvidence, fps: float) -> dict[str, tuple[int, int, float]]:
    """Per choice term: the frames the chooser was shown (``extra["shown"]`` where the
    record has it, else a second either side of its frame) and ``log(1 / options)``, its
    likelihood when those frames showed another event than the one asked about."""
    out: dict[str, tuple[int, int, float]] = {}
    pad = max(1, int(round(fps)))
    for i, (ch, _card) in enumerate(ev.choices):
        shown = ch.extra.get("shown") if isinstance(ch.extra, Mapping) else None
        if isinstance(shown, (list, tuple)) and len(shown) == 2:
            lo, hi = int(shown[0]), int(shown[1])
        else:
            lo, hi = ch.frame - pad, ch.frame + pad
        out[choice_name(i, ch)] = (lo, hi, -math.log(max(len(ch.options), 1)))
    return out


def choice_ties(ev: IdentityEvidence) -> dict[str, float]:
    """Per choice term whose card has ``about_last_event > 0``: that probability (see
    :class:`~g2tr_belief.likelihoods.ChoiceCard`)."""
    return {choice_name(i, ch): float(card.about_last_event)
            for i, (ch, card) in enumerate(ev.choices) if card.about_last_event > 0}


def _by_rank_then(matched: NDArray[np.int64], tracks: Sequence[TrackView],
                  side_rank: tuple[str, list[int]], frame: int,
                  seen_within: int) -> NDArray[np.int64]:
    """The option the chooser meant for each target, when the words place the object ("the
    cup on the left") and the choice was made at an earlier ``frame``.

    The chooser reads "on the left" in the frame it is shown: it means the cup that was
    leftmost *then*, not the one that is leftmost now. So target ``j``, ranked ``r`` by the side
    word now (``side_rank``: the side and the ranked track indices), is shown as the option of
    the track ranked ``r`` at ``frame``, among the same ranked tracks seen then. Where nothing
    moved that is ``j``'s own option; where two cups swapped places it is the other's. A target
    off the ranking keeps its own option.
    """
    side, ranked = side_rank
    axis = 0 if side in ("left", "right") else 1
    then: list[tuple[float, int]] = []
    for k in ranked:
        b = tracks[k].box_at(frame)
        if b is not None and tracks[k].seen_near(frame, seen_within):
            then.append((float(box_centre(b)[axis]), k))
    then.sort(reverse=side in ("right", "near"))
    out = matched.copy()
    for r, j in enumerate(ranked):
        out[j] = matched[then[r][1]] if r < len(then) else -1
    return out


def _is_referring(phrase: str) -> bool:
    """More than a class word: an attribute, a place or a relation ("the red cup on the left")."""
    words = [w for w in phrase.lower().replace(".", " ").split() if w not in ("the", "a", "an")]
    return len(words) >= 2


def _syn_logp(tv: TrackView, label: str) -> dict[str, float]:
    """The track's class log-probabilities with synonyms of ``label`` folded into ``label``."""
    syn = class_match(label)
    p_syn = sum(tv.class_p(w) for w in syn)
    d = {w: lp for w, lp in tv.class_logp.items() if w not in syn}
    if p_syn > 0:
        d[label] = math.log(min(p_syn, 1.0))
    return d
