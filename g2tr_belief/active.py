"""Model calls on demand: the belief asks the question worth asking next.

The G2TR pipeline makes the same chain of calls for every query. Here the belief asks a model
(an :class:`Asker`) typed questions, one at a time, each chosen by its expected information gain
about the answer per second of the model's expected latency, and stops when the MAP answer's
``p`` reaches a threshold, when the time budget is spent, or when no question is worth asking.

Questions (frozen records): :class:`Detect` (the detector stream at some frames),
:class:`EventWhen` (the event localizer: "when did ... happen?"), :class:`ClassOf` (the VLM's
class word over some frames), :class:`Choose` (the VLM's choice among numbered boxes at a frame,
shown a window of frames), :class:`Ground` (the phrase grounder at a frame), :class:`TrackFrom`
(the tracker from a prompt box) and :class:`OccluderOf` (what hid the object at a box). An
answer is an :class:`Answer`: the observation records it produced (each carrying its
``latency_s``) and the model seconds it took, also for a reply that is no record (a chooser's
"NO"). :class:`RecordedAsker` answers from a recorded log, only what it holds.

Expected gain (:func:`expected_gain`) is the mutual information, in bits, between the answer
and the wanted track under the current posterior, through the answer's likelihood card:

* a choice among options: the wanted track's option with the card's accuracy, scaled by the
  posterior mass of the event inside the window the chooser is shown, else uniform;
* a class word: the track's most probable class with the card's accuracy, else one of
  ``n_alternatives`` other words;
* the event time: the second of the track's candidate events (weighted by their posterior),
  Gaussian with the card's ``sigma_s``, an outlier uniform over the video with ``outlier_p``;
* an occluder question about a hidden track: its holder with the occluder card's accuracy,
  weighted by the track's mass.

The engine never sees truth: an asker is the only way answers come in.
"""

from __future__ import annotations

from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field
from typing import Protocol

import numpy as np
from numpy.typing import NDArray

from .belief import Belief
from .geometry import iou_matrix
from .history import TrackView
from .likelihoods import Cards
from .observations import (
    Choice,
    ClassAnswer,
    Detections,
    EventTime,
    Observation,
    ObservationLog,
    Occluder,
    Track,
    VideoInfo,
)
from .params import BeliefParams
from .posterior import UNSEEN, Posterior
from .query import Query, parse_instruction

__all__ = ["Detect", "EventWhen", "ClassOf", "Choose", "Ground", "TrackFrom", "OccluderOf",
           "Question", "Answer", "Asker", "RecordedAsker", "Call", "AdaptiveResult",
           "AdaptiveParams", "expected_gain", "mutual_information", "candidate_questions",
           "ask_until", "describe", "format_calls"]

Box = tuple[float, float, float, float]


@dataclass(frozen=True, slots=True)
class Detect:
    """The detector stream (every object it finds, no phrase) at ``frames``."""

    frames: tuple[int, ...]


@dataclass(frozen=True, slots=True)
class EventWhen:
    """The event localizer: "when did ``question`` happen?" (an answer in seconds)."""

    question: str


@dataclass(frozen=True, slots=True)
class ClassOf:
    """The VLM's one-word class of the object the instruction means, shown ``frames``."""

    instruction: str
    frames: tuple[int, ...]


@dataclass(frozen=True, slots=True)
class Choose:
    """The VLM's choice among numbered ``options`` (boxes at ``frame``), shown ``frames``."""

    instruction: str
    frame: int
    options: tuple[Box, ...]
    frames: tuple[int, ...]


@dataclass(frozen=True, slots=True)
class Ground:
    """The phrase grounder's boxes for ``phrase`` at ``frame``."""

    phrase: str
    frame: int


@dataclass(frozen=True, slots=True)
class TrackFrom:
    """The tracker's run from ``box`` at ``frame`` to the end of the video."""

    frame: int
    box: Box


@dataclass(frozen=True, slots=True)
class OccluderOf:
    """What hid the object at ``box`` (seen last at ``frame``)? Answered with the holder's box."""

    frame: int
    box: Box


Question = Detect | EventWhen | ClassOf | Choose | Ground | TrackFrom | OccluderOf


@dataclass(frozen=True, slots=True)
class Answer:
    """What a question brought: records (each with its ``latency_s``), the model seconds spent
    (records' latencies plus replies that are no record), and the model's reply in words."""

    records: tuple[Observation, ...]
    latency_s: float
    reply: str = ""


class Asker(Protocol):
    """Something that answers questions with model outputs (a simulated model, a log, a GPU)."""

    def expected_latency_s(self, question: Question) -> float | None:
        """The mean model seconds the question costs, or ``None`` when it cannot be answered."""

    def ask(self, question: Question) -> Answer:
        """The answer (records may be empty: nothing found, or a "NO")."""


def _frames_of(rec: Observation) -> int | None:
    return getattr(rec, "frame", None)


class RecordedAsker:
    """Answers from a recorded log, and only what it holds: the detector stream at the frames it
    has, event times to the question asked (else any), class answers, a choice at the asked frame,
    phrase detections at the frame, a tracker run starting at the frame, an occluder answer at
    the frame. Each recorded answer is given once."""

    def __init__(self, log: ObservationLog) -> None:
        self.log = log
        self._used: set[int] = set()

    def _find(self, question: Question) -> list[int]:
        out = []
        for i, r in enumerate(self.log.records):
            if i in self._used:
                continue
            if isinstance(question, Detect):
                if isinstance(r, Detections) and r.phrase is None and r.frame in question.frames:
                    out.append(i)
            elif isinstance(question, EventWhen):
                if isinstance(r, EventTime) and r.question == question.question:
                    out.append(i)
            elif isinstance(question, ClassOf):
                if isinstance(r, ClassAnswer) and r.extra.get("step", "class") == "class":
                    out.append(i)
            elif isinstance(question, Choose):
                if isinstance(r, Choice) and r.frame == question.frame:
                    out.append(i)
            elif isinstance(question, Ground):
                if isinstance(r, Detections) and r.phrase is not None and \
                        r.frame == question.frame and \
                        r.phrase.strip().lower() == question.phrase.strip().lower():
                    out.append(i)
            elif isinstance(question, TrackFrom):
                if isinstance(r, Track) and r.start_frame == question.frame:
                    out.append(i)
            elif isinstance(question, OccluderOf):
                if isinstance(r, Occluder) and r.frame == question.frame:
                    out.append(i)
            if out and not isinstance(question, Detect):
                break
        if not out and isinstance(question, EventWhen):  # any event answer, when none matches
            out = [i for i, r in enumerate(self.log.records)
                   if i not in self._used and isinstance(r, EventTime)][:1]
        return out

    def expected_latency_s(self, question: Question) -> float | None:
        idx = self._find(question)
        if not idx:
            return None
        return sum(float(self.log.records[i].latency_s or 0.0) for i in idx)

    def ask(self, question: Question) -> Answer:
        idx = self._find(question)
        self._used.update(idx)
        recs = tuple(self.log.records[i] for i in idx)
        return Answer(recs, sum(float(r.latency_s or 0.0) for r in recs),
                      "recorded" if recs else "not in the log")


# ---------------------------------------------------------------------- expected gain
def mutual_information(prior: NDArray[np.float64], channel: NDArray[np.float64]) -> float:
    """I(C; A) in bits for ``prior`` (C,) and ``channel`` (C, A) rows ``p(a | c)``."""
    pr = np.asarray(prior, dtype=float)
    pr = pr / pr.sum()
    ch = np.asarray(channel, dtype=float)
    ch = ch / ch.sum(axis=1, keepdims=True)
    pa = pr @ ch
    with np.errstate(divide="ignore", invalid="ignore"):
        ha = -np.nansum(np.where(pa > 0, pa * np.log2(pa), 0.0))
        hac = -np.nansum(pr[:, None] * np.where(ch > 0, ch * np.log2(ch), 0.0))
    return max(0.0, float(ha - hac))


def _target(post: Posterior, tracks: Mapping[int, TrackView],
            min_p: float) -> tuple[list[int], NDArray[np.float64]]:
    """The wanted track's distribution: tracks with mass >= ``min_p``, the rest lumped as
    :data:`UNSEEN`."""
    ids = [j for j, p in sorted(post.target_p.items(), key=lambda kv: -kv[1])
           if p >= min_p and j in tracks]
    ps = [post.target_p[j] for j in ids]
    rest = max(0.0, 1.0 - sum(ps))
    if rest > 1e-9:
        ids.append(UNSEEN)
        ps.append(rest)
    return ids, np.array(ps, dtype=float)


def _event_in(post: Posterior, frames: Sequence[int]) -> float:
    """Posterior mass of the event frame inside ``[min(frames) - pad, max(frames) + pad]``."""
    lp = post.event_logp
    if post.query.verb is None or not np.isfinite(lp).any() or not frames:
        return 1.0
    p = np.exp(lp - np.max(lp))
    p = p / p.sum()
    pad = int(round(post.fps))
    lo, hi = max(0, min(frames) - pad), min(len(p), max(frames) + pad + 1)
    return float(p[lo:hi].sum())


def expected_gain(question: Question, post: Posterior, tracks: Mapping[int, TrackView],
                  cards: Cards, source: str = "", min_p: float = 0.01) -> float:
    """Expected information gain, bits, of ``question`` about the wanted track (see the module
    docstring for each kind's answer model). 0 for kinds it does not model."""
    ids, prior = _target(post, tracks, min_p)
    if len(ids) < 2:
        return 0.0
    if isinstance(question, Choose):
        card = cards.for_source("choice", source)
        n = len(question.options)
        if n < 2:
            return 0.0
        opts = np.array(question.options)

        def row(j: int, acc: float) -> NDArray[np.float64]:
            tv = tracks.get(j)
            b = None if tv is None else tv.box_at(question.frame)
            out = np.full(n, 1.0 / n)
            if b is None:
                return out
            iou = iou_matrix(np.asarray(b, dtype=float)[None], opts)[0]
            k = int(np.argmax(iou))
            if iou[k] >= 0.5:
                out[:] = (1 - acc) / (n - 1)
                out[k] = acc
            return out

        tied = card.about_last_event if post.query.verb is None else 0.0
        if tied <= 0:
            acc = card.accuracy * _event_in(post, question.frames)
            return mutual_information(prior, np.array([row(j, acc) for j in ids]))
        # an instruction with no verb, a chooser that answers about the wanted object's last
        # interaction: a candidate whose last interaction is not in the frames shown is
        # answered for with the object of one that is (the same row whatever the candidate),
        # or at random where none is
        lo, hi = min(question.frames), max(question.frames)
        last = post.last_interaction
        shown = [j for j in ids if j in last and last[j][0] <= hi and last[j][1] >= lo]
        other = np.mean([row(j, card.accuracy) for j in shown], axis=0) if shown \
            else np.full(n, 1.0 / n)
        rows = [row(j, card.accuracy) if j not in last or j in shown
                else tied * other + (1 - tied) * row(j, card.accuracy) for j in ids]
        return mutual_information(prior, np.array(rows))
    if isinstance(question, ClassOf):
        cc = cards.for_source("class", source)
        words = sorted({tracks[j].top_class or "?" for j in ids if j in tracks} | {"?"})
        ch = np.full((len(ids), len(words) + 1), (1 - cc.accuracy) / max(cc.n_alternatives, 1))
        for r, j in enumerate(ids):
            word = tracks[j].top_class if j in tracks else None
            if word in words:
                ch[r, words.index(word)] = cc.accuracy
            else:
                ch[r] = 1.0
        return mutual_information(prior, ch)
    if isinstance(question, EventWhen):
        if post.query.verb is None:
            return 0.0
        ec = cards.for_source("event_time", source)
        secs = np.arange(0.0, post.event_logp.shape[0] / post.fps + 1.0)
        ch = np.zeros((len(ids), len(secs)))
        unif = np.full(len(secs), 1.0 / len(secs))
        for r, j in enumerate(ids):
            w = np.zeros(len(secs))
            for seg, ps in post.segment_p:
                if seg.track == j or j in seg.partners:
                    mid = 0.5 * (seg.start + seg.end) / post.fps
                    w += ps * np.exp(-0.5 * ((secs - mid) / max(ec.sigma_s, 1e-3)) ** 2)
            if w.sum() <= 0:
                ch[r] = unif
            else:
                ch[r] = (1 - ec.outlier_p) * w / w.sum() + ec.outlier_p * unif
        return mutual_information(prior, ch)
    if isinstance(question, OccluderOf):
        hid = [j for j in ids if j in post.holders and tracks[j].last_seen == question.frame]
        if not hid:
            return 0.0
        hb = post.holders[hid[0]]
        hp = np.array([h.p for h in hb.hypotheses], dtype=float)
        if len(hp) < 2:
            return 0.0
        acc = cards.for_source("occluder", source).accuracy
        n = len(hp)
        ch = np.full((n, n), (1 - acc) / (n - 1))
        np.fill_diagonal(ch, acc)
        return float(post.target_p.get(hid[0], 0.0)) * mutual_information(hp, ch)
    return 0.0


# ---------------------------------------------------------------------- the loop
@dataclass(frozen=True, slots=True)
class AdaptiveParams:
    """The query loop's stopping rule and question menu.

    Attributes
    ----------
    threshold : stop when the MAP answer's ``p`` reaches it.
    budget_s : stop before a question whose expected latency would pass this many model seconds.
    detect_every : the detector stream's cadence, frames (asked first: the tracks come from it).
    max_options : boxes offered to the chooser.
    min_gain_bits : a question expected to tell less than this is not asked.
    window_s : half-width, s, of the frames the VLM is shown around the MAP event time.
    """

    threshold: float = 0.9
    budget_s: float = 17.0
    detect_every: int = 3
    max_options: int = 4
    min_gain_bits: float = 0.05
    window_s: float = 1.0


@dataclass(frozen=True, slots=True)
class Call:
    """One question asked: the answer, why it was asked, and the MAP ``p`` before and after."""

    question: Question
    answer: Answer
    gain_bits: float
    expected_s: float
    reason: str
    p_before: float
    p_after: float


@dataclass(frozen=True, slots=True, eq=False)
class AdaptiveResult:
    """The final posterior, the calls made in order, the records they brought and why it
    stopped."""

    posterior: Posterior
    calls: tuple[Call, ...]
    records: tuple[Observation, ...]
    stopped: str
    model_s: float = field(default=0.0)

    def to_dict(self) -> dict[str, object]:
        """The ``g2tr ground --json`` object plus ``"calls"`` (what was asked, why, seconds)."""
        out = self.posterior.to_dict()
        out["calls"] = [{"question": describe(c.question), "reason": c.reason,
                         "gain_bits": round(c.gain_bits, 4), "latency_s": c.answer.latency_s,
                         "reply": c.answer.reply, "p_before": round(c.p_before, 4),
                         "p_after": round(c.p_after, 4)} for c in self.calls]
        out["model_s"] = round(self.model_s, 3)
        out["stopped"] = self.stopped
        return out

    def explain(self) -> str:
        """The calls made and why, one line each, and why the loop stopped."""
        return format_calls(self.to_dict())


def format_calls(d: Mapping[str, object]) -> str:
    """The ``calls`` of an adaptive answer (:meth:`AdaptiveResult.to_dict`) in words: each
    question, why it was asked, the reply, its seconds and the MAP ``p`` before and after."""
    calls = list(d.get("calls") or [])  # type: ignore[call-overload]
    lines = [f"model calls ({len(calls)}, {float(d.get('model_s') or 0.0):.1f} model s):"]  # type: ignore[arg-type]
    for i, c in enumerate(calls, 1):
        lines.append(f"  {i}. {c['question']} -- {c['reason']}; reply {c['reply']!r}, "
                     f"{c['latency_s']:.2f} s; p {c['p_before']:.2f} -> {c['p_after']:.2f}")
    lines.append(f"stopped: {d.get('stopped')}")
    return "\n".join(lines)


def describe(q: Question) -> str:
    """A question in words."""
    if isinstance(q, Detect):
        return f"detector stream at {len(q.frames)} frames ({q.frames[0]}..{q.frames[-1]})" \
            if q.frames else "detector stream at no frame"
    if isinstance(q, EventWhen):
        return f"event localizer: when {q.question}?"
    if isinstance(q, ClassOf):
        return f"VLM class of '{q.instruction}' over frames {q.frames[0]}..{q.frames[-1]}"
    if isinstance(q, Choose):
        return (f"VLM choice among {len(q.options)} boxes at frame {q.frame} "
                f"(shown frames {q.frames[0]}..{q.frames[-1]})")
    if isinstance(q, Ground):
        return f"grounder: '{q.phrase}' at frame {q.frame}"
    if isinstance(q, TrackFrom):
        return f"tracker from box {list(q.box)} at frame {q.frame}"
    return f"occluder: what hid the object at {list(q.box)} (frame {q.frame})?"


def _window(post: Posterior, half_s: float, n_frames: int, end: int) -> tuple[int, ...]:
    """Frames the VLM is shown: around the MAP event frame, else the last ``2 half_s`` s."""
    half = max(1, int(round(half_s * post.fps)))
    if post.query.verb is not None and np.isfinite(post.event_logp).any():
        c = int(np.argmax(post.event_logp))
    else:
        c = end - half
    lo, hi = max(0, c - half), min(n_frames - 1, c + half)
    return tuple(range(lo, hi + 1, max(1, half // 4)))


def candidate_questions(post: Posterior, tracks: Mapping[int, TrackView], query: Query,
                        video: VideoInfo, params: AdaptiveParams,
                        asked: Sequence[Question]) -> list[tuple[Question, str]]:
    """The menu at this point, each with a reason in words: the event localizer (once a
    question, and again while the event is unsettled), the class word (when the instruction
    names no class: the user's own word outweighs a VLM's) and choices at the MAP
    event frame and at the last frame among the most probable tracks' boxes, and the occluder
    question about a probable track that is hidden at the end."""
    out: list[tuple[Question, str]] = []
    end = video.current_frame
    if query.verb is not None and query.temporal_question and \
            sum(isinstance(a, EventWhen) for a in asked) < 2:
        out.append((EventWhen(query.temporal_question), "when the event was settles which "
                    "candidate acted"))
    win = _window(post, params.window_s, video.n_frames, end)
    if not query.object_class and not any(isinstance(a, ClassOf) for a in asked):
        out.append((ClassOf(query.instruction, win), "the candidates differ in class"))
    ranked = [j for j, _ in sorted(post.target_p.items(), key=lambda kv: -kv[1]) if j in tracks]
    frames = {end}
    if query.verb is not None and np.isfinite(post.event_logp).any():
        frames.add(min(win[-1], end))
    for f in sorted(frames):
        opts: list[Box] = []
        who: list[int] = []
        for j in ranked:
            tv = tracks[j]
            b = tv.box_at(f)
            if b is None or not tv.seen_near(f, max(1, int(video.fps))):
                continue
            opts.append(tuple(float(x) for x in b))  # type: ignore[arg-type]
            who.append(j)
            if len(opts) >= params.max_options:
                break
        q = Choose(query.instruction, f, tuple(opts), win)
        if len(opts) >= 2 and q not in asked:
            out.append((q, f"tracks {', '.join(f't{j}' for j in who)} are visible at frame {f}"))
    for j in ranked[:2]:
        hb = post.holders.get(j)
        tv = tracks[j]
        if hb is not None and len(hb.hypotheses) > 1:
            b = tv.box_at(tv.last_seen)
            if b is not None:
                q2 = OccluderOf(tv.last_seen, tuple(float(x) for x in b))  # type: ignore[arg-type]
                if q2 not in asked:
                    out.append((q2, f"t{j} is hidden at the end and its holder is unsettled"))
    return out


def ask_until(asker: Asker, video: VideoInfo, query: Query | str, *,
              cards: Cards | None = None, params: AdaptiveParams | None = None,
              belief_params: BeliefParams | None = None,
              source_of: Callable[[Question], str] | None = None,
              initial: Sequence[Observation] = ()) -> AdaptiveResult:
    """Ask ``asker`` question by question about ``video`` until ``query`` is answered.

    First the detector stream at every ``detect_every``-th frame (and the last one): the tracks
    are built from it. Then, while the MAP ``p`` is below ``threshold``, the question of largest
    expected gain per expected second that fits the budget is asked, its records are added and the
    belief is rebuilt over everything so far. ``source_of`` names the source whose likelihood
    card reads a question's answer (default: the card's defaults).
    """
    ap = params or AdaptiveParams()
    cards = cards or Cards()
    q = parse_instruction(query) if isinstance(query, str) else query
    records: list[Observation] = list(initial)
    calls: list[Call] = []
    asked: list[Question] = []
    spent = 0.0

    def build() -> tuple[Posterior, dict[int, TrackView]]:
        b = Belief.from_log(ObservationLog(video=video, records=tuple(records)), cards=cards,
                            params=belief_params)
        post = b.posterior(q)
        return post, {tv.id: tv for tv in b.track_views()}

    frames = list(range(0, video.n_frames, max(1, ap.detect_every)))
    if frames[-1] != video.current_frame:
        frames.append(video.current_frame)
    det = Detect(tuple(frames))
    post, tracks = build()
    p0 = post.p
    if asker.expected_latency_s(det) is not None:
        a = asker.ask(det)
        records.extend(a.records)
        spent += a.latency_s
        asked.append(det)
        post, tracks = build()
        calls.append(Call(det, a, 0.0, a.latency_s, "the tracks come from the detector stream",
                          p0, post.p))
    stopped = "no question worth asking"
    while True:
        if post.p >= ap.threshold:
            stopped = f"MAP p {post.p:.3f} >= threshold {ap.threshold}"
            break
        best: tuple[float, Question, str, float, float] | None = None
        over_budget = False
        for cand, why in candidate_questions(post, tracks, q, video, ap, asked):
            cost = asker.expected_latency_s(cand)
            if cost is None:
                continue
            if spent + cost > ap.budget_s:
                over_budget = True
                continue
            src = source_of(cand) if source_of is not None else ""
            g = expected_gain(cand, post, tracks, cards, src)
            if g < ap.min_gain_bits:
                continue
            v = g / max(cost, 1e-3)
            if best is None or v > best[0]:
                best = (v, cand, why, g, cost)
        if best is None:
            if over_budget:
                stopped = f"budget {ap.budget_s} s: no worthwhile question fits " \
                          f"({spent:.1f} s spent)"
            break
        _, cand, why, g, cost = best
        a = asker.ask(cand)
        asked.append(cand)
        records.extend(a.records)
        spent += a.latency_s
        p_before = post.p
        post, tracks = build()
        calls.append(Call(cand, a, g, cost, f"{why}: expected {g:.2f} bit in {cost:.1f} s "
                          f"({g / max(cost, 1e-3):.3f} bit/s)", p_before, post.p))
    return AdaptiveResult(post, tuple(calls), tuple(records), stopped, spent)
