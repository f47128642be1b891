"""The simulated source: the calls the G2TR pipeline makes, answered the way its models fail.

It reads a scene's truth and replays the control flow of the authors' evaluation code
(Project-LPEA/embodied_temporal_reasoning, branch ``dev``, ``src/eval/tr_test.py``), drawing each
model's answer from its noise card (``models/cards``):

1. the Temporal Parser (GPT-4o) -> a ``parse`` record;
2. the event localizer (CogVLM2-Video) -> an ``event_time`` with a whole second ``k``;
3. the interval: frames ``int((k-1) fps) + 1`` to ``+ 2 fps`` (clipped at the video's end), every
   4th from the 4th on (15 frames at 30 fps, 5 at 10 fps);
4. the grounding loop: a ``class`` question (GPT-4o over the interval), Grounding DINO 1.5 Pro on
   the interval's last frame (``detections`` with every raw box; the pipeline keeps those whose
   label equals the class word and whose score is >= 0.2), and with several kept boxes a ``choice``
   among the numbered prompts, or "NO"; with no box, earlier frames of the interval, the class
   re-asked every 4th try (11 tries), and the whole step at most 3 times on "NO";
5. SAM 2 from the grounding frame on every 5th frame to the end (``track``);
6. when the run's last frame has no mask: the re-prompt "Where did X go?" over a window around the
   last masked frame (a ``class`` record, step ``occluder_class``), grounding and choice of that
   word, an ``occluder`` record with the box it resolved to, and the container's run; repeated.

Then, optionally, the DTVG baseline's call (a description grounded on the last frame) and a dense
detector stream of every visible object every few frames. Every record carries ``latency_s`` drawn
from its card and an extra ``step`` key naming the pipeline step. A "NO" reply of the chooser is
not a choice: it is kept on the ``detections`` record it answered, as ``reply`` and
``reply_latency_s``. All randomness comes from the passed ``numpy.random.Generator``, drawn in a
fixed order: one seed, one log.
"""

from __future__ import annotations

import math
import re
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, cast

import numpy as np

from g2tr_belief.geometry import box_centre, box_iou
from g2tr_belief.observations import (
    Choice,
    ClassAnswer,
    Detections,
    EventTime,
    Occluder,
    Parse,
    Track,
    VideoInfo,
)
from g2tr_belief.query import CLASSES, Query, parse_instruction

from .cards import ModelCards, load_cards
from .oracle import video_info
from .queried import (
    STEP,
    QueriedEvent,
    event_role_object,
    plural_events,
    queried_event,
    temporal_question,
)
from .truth import EventTruth, SceneTruth, load_truth

__all__ = ["G2TRPipeline", "SimulatedConfig", "simulated_records", "simulated_log",
           "interval_frames", "sampled_frames", "po_window", "model_time_s", "CONFUSABLE",
           "SYNONYMS"]

#: Classes a detector or a VLM mixes up (assumed; household and healthcare items of the paper).
CONFUSABLE: tuple[frozenset[str], ...] = (
    frozenset({"cup", "mug", "glass", "bowl", "can"}),
    frozenset({"cloth", "towel", "rag", "sponge"}),
    frozenset({"cube", "block", "box"}),
    frozenset({"bottle", "can"}),
    frozenset({"marker", "pen"}),
    frozenset({"apple", "orange", "ball", "lemon"}),
    frozenset({"notebook", "book"}),
    frozenset({"medicine", "pill", "bottle"}),
    frozenset({"plate", "bowl"}),
)
#: Words naming the same class.
SYNONYMS: dict[str, str] = {"mug": "cup", "glass": "cup", "towel": "cloth", "rag": "cloth",
                            "block": "cube", "pen": "marker", "book": "notebook",
                            "pill": "medicine"}


@dataclass(frozen=True, slots=True)
class G2TRPipeline:
    """The constants of the authors' pipeline (``src/eval/tr_test.py`` unless said).

    Attributes
    ----------
    score_threshold : ``options_generator.dino(..., bbox_threshold=0.2)``.
    keep_from, keep_every : ``interval_extracter_output[3::4]``.
    interval_s : ``end_frame = start_frame + 2 * fps`` (``utils/interval_extracter.py``).
    first_chance, last_chance, class_every : the inner loop ``class_grounding_chance`` from 4
        while ``<= 14``, the class asked when it is a multiple of 4: 11 grounding tries.
    max_rounds : the outer loop ``total_chances <= 3``, repeated on a "NO".
    track_stride : ``range(interval[dino_index], total_frames - 1, 5)``.
    po_before, po_after : the re-prompt window ``max(0, i - 2)`` .. ``min(i + 2, last key)``
        around the last masked key ``i``.
    po_window_units : ``"sample_index"`` reads the code literally (SAM 2's frame keys index the
        sampled folder, added to the grounding frame); ``"tracked_frames"`` maps them to the
        frames they stand for (the paper's "two tracked frames either side").
    max_po_rounds : re-prompt rounds before giving up; the code has no cap (assumed).
    """

    score_threshold: float = 0.2
    keep_from: int = 3
    keep_every: int = 4
    interval_s: float = 2.0
    first_chance: int = 4
    last_chance: int = 14
    class_every: int = 4
    max_rounds: int = 3
    track_stride: int = 5
    po_before: int = 2
    po_after: int = 2
    po_window_units: str = "sample_index"
    max_po_rounds: int = 4

    def __post_init__(self) -> None:
        if self.po_window_units not in ("sample_index", "tracked_frames"):
            raise ValueError(f"po_window_units: expected 'sample_index' or 'tracked_frames', "
                             f"got {self.po_window_units!r}")
        for name in ("keep_every", "track_stride", "max_rounds"):
            if getattr(self, name) < 1:
                raise ValueError(f"{name}: expected an integer >= 1, got {getattr(self, name)}")


@dataclass(frozen=True, slots=True)
class SimulatedConfig:
    """What the simulated source emits besides the G2TR calls."""

    dense: bool = True
    dtvg: bool = True
    pipeline: G2TRPipeline = field(default_factory=G2TRPipeline)
    #: RTVG's description / validation conversation and its grounding (drawn after the dense
    #: stream, so the other records of a seed do not change with it).
    rtvg: bool = False
    #: RTVG's cap on the conversation: ``count >= 7`` ends it (``core/validator.py``).
    rtvg_max_rounds: int = 7


def interval_frames(k: int, fps: float, n_frames: int,
                    pipeline: G2TRPipeline = G2TRPipeline()) -> list[int]:
    """The frames the pipeline keeps around event second ``k``.

    Frames ``int((k - 1) fps) + 1`` to ``start + 2 fps`` inclusive (frame 0 and frames past the
    video dropped), then every ``keep_every``-th from index ``keep_from``. Empty when ``k`` is past
    the video (the pipeline then stops).
    """
    start = int((k - 1) * fps) + 1
    end = min(start + pipeline.interval_s * fps, n_frames)
    frames = [f for f in range(start, int(math.floor(end)) + 1) if 0 < f < n_frames]
    return frames[pipeline.keep_from::pipeline.keep_every]


def sampled_frames(g: int, n_frames: int, pipeline: G2TRPipeline = G2TRPipeline()) -> list[int]:
    """The frames SAM 2 runs on from grounding frame ``g``: every ``track_stride``-th before the
    last frame, or every remaining frame when fewer than a stride remain."""
    if n_frames - g + 1 >= pipeline.track_stride:
        fr = list(range(g, n_frames - 1, pipeline.track_stride))
        if fr:
            return fr
    return list(range(g, n_frames))


def po_window(masked: list[bool], frames: list[int], g: int,
              pipeline: G2TRPipeline = G2TRPipeline()) -> list[int] | None:
    """The re-prompt window after a run whose last tracked frame had no mask.

    ``masked[j]``: whether sampled frame ``frames[j]`` had a mask. The last entry is dropped (the
    code pops it as the answer); ``None`` when nothing is left (the code fails there).
    """
    keys = list(range(len(masked) - 1))
    if not keys:
        return None
    found = [i for i in keys if masked[i]]
    if not found:
        return [0, 1]  # the code's defaults start = 0, end = 1, absolute frames
    i = found[-1]
    si, ei = max(0, i - pipeline.po_before), min(i + pipeline.po_after, keys[-1])
    if pipeline.po_window_units == "sample_index":
        start, end = si + g, ei + g
    else:
        start, end = frames[si], frames[ei]
    return list(range(start, end + 1))


def model_time_s(records: Any, steps: Any = None,
                 exclude: Any = ("dense", "dtvg", "rtvg", "rtvg_describe", "rtvg_validate")
                 ) -> float:
    """Model time of a log's records, s: ``latency_s`` plus the time of declined choices.

    ``steps``: count only records whose ``step`` is in it; ``exclude``: skip those steps (by
    default the detector stream and the DTVG and RTVG calls, which are not G2TR's calls).
    """
    t = 0.0
    for r in records:
        st = r.extra.get(STEP)
        if (steps is not None and st not in steps) or (exclude and st in exclude):
            continue
        if r.latency_s is not None:
            t += r.latency_s
        t += float(r.extra.get("reply_latency_s", 0.0) or 0.0)
    return t


def _norm(word: str) -> str:
    return re.sub(r"[^a-z ]", "", word.lower()).strip()


def _canon(word: str) -> str:
    w = _norm(word)
    return SYNONYMS.get(w, w)


def _confusable(a: str, b: str) -> bool:
    a, b = _canon(a), _canon(b)
    return a != b and any(a in g and b in g for g in CONFUSABLE)


@dataclass(eq=False)
class _Raw:
    box: np.ndarray
    score: float
    label: str
    obj: str | None  # which object it boxes (None: clutter); never written to the log


class _Sim:
    """One query's simulation: the models' answers and the records, in call order."""

    def __init__(self, truth: SceneTruth, qi: int, cards: ModelCards, cfg: SimulatedConfig,
                 rng: np.random.Generator, query: Query | None) -> None:
        self.t, self.cards, self.cfg, self.pipe, self.rng = truth, cards, cfg, cfg.pipeline, rng
        self.qt = truth.queries[qi]
        self.q = query if query is not None else parse_instruction(self.qt.instruction)
        self.qe: QueriedEvent = queried_event(truth, self.qt, self.q)
        self.tags = set(self.qt.tags)
        self.ids = sorted(truth.objects)
        self.recs: list[Any] = []
        self.classes = sorted({o.cls for o in truth.objects.values()})
        w = [o.size[0] for o in truth.objects.values()]
        h = [o.size[1] for o in truth.objects.values()]
        self.typical = (float(np.median(w)), float(np.median(h)))

    # ---------------------------------------------------------------- helpers
    def lat(self, mean: float, cv: float) -> float:
        """A latency, s: log-normal with this mean and coefficient of variation."""
        if mean <= 0:
            return 0.0
        s2 = math.log1p(cv * cv)
        return round(float(self.rng.lognormal(math.log(mean) - s2 / 2, math.sqrt(s2))), 3)

    def vis(self, obj: str, f: int) -> float:
        return float(self.t.objects[obj].visible[f])

    def jitter(self, box: np.ndarray, sigma: float) -> np.ndarray:
        b = box + self.rng.normal(0.0, sigma, 4)
        w, h = self.t.size
        b = np.clip(b, 0.0, [w - 1, h - 1, w, h])
        b[2] = max(b[2], b[0] + 1.0)
        b[3] = max(b[3], b[1] + 1.0)
        return np.round(b, 2)

    def lookalike(self, a: str, b: str) -> bool:
        oa, ob = self.t.objects[a], self.t.objects[b]
        return oa.cls == ob.cls and oa.color == ob.color

    # ---------------------------------------------------------------- event localizer
    def localize(self, qe: QueriedEvent | None = None) -> int:
        c = self.cards.event_localizer
        qe = qe or self.qe
        p_err = min(1.0, c.base_err + c.mh_err * ("MH" in self.tags) +
                    c.mi_err * ("MI" in self.tags) + c.sc_err * ("SC" in self.tags))
        s = qe.seconds
        if self.rng.random() >= p_err:
            s = s + self.rng.normal(0.0, c.jitter_s)
        else:
            others = [e for e in self.t.events if e is not qe.event]
            u = self.rng.random()
            if others and u < c.p_other_event:
                e = others[int(self.rng.integers(len(others)))]
                s = (e.start_frame + e.end_frame + 1) / 2 / self.t.fps + \
                    self.rng.normal(0.0, c.jitter_s)
            else:
                sign = 1.0 if self.rng.random() < 0.5 else -1.0
                s = s + sign * (c.min_off_s + abs(self.rng.normal(0.0, c.off_sigma_s)))
        top = int(math.floor((self.t.n_frames - 1) / self.t.fps))
        return int(min(max(int(math.floor(s + 0.5)), 0), top))

    # ---------------------------------------------------------------- what the VLM sees
    def shown_event(self, frames: list[int]) -> EventTruth | None:
        lo, hi = frames[0], frames[-1]
        best, best_ov = None, 0
        for e in self.t.events:
            ov = min(hi, e.end_frame) - max(lo, e.start_frame) + 1
            if ov > best_ov or (ov == best_ov and ov > 0 and e is self.qe.event):
                best, best_ov = e, ov
        return best

    def intended(self, frames: list[int]) -> str | None:
        """The object the VLM takes the query to mean, from the frames it is shown."""
        ans = self.qt.answer
        if self.qe.event is None:
            return ans if any(self.vis(ans, f) > 0.3 for f in frames) else None
        e = self.shown_event(frames)
        if e is None:
            return None
        return ans if e is self.qe.event else event_role_object(e, self.q.role)

    def placed_at(self, obj: str | None, f: int) -> str | None:
        """The object the VLM takes words that place ``obj`` ("the cup on the left") to mean in
        frame ``f``: the one of its class that holds, at ``f``, the rank ``obj`` holds now (the
        leftmost then for "on the left"). ``obj`` itself for words with a verb or no side word,
        or where nothing moved."""
        side = next((a for a in ("left", "right", "near", "far") if a in self.q.attributes), None)
        if obj is None or side is None or self.q.verb is not None:
            return obj
        axis = 0 if side in ("left", "right") else 1
        cls = self.t.objects[obj].cls
        now = self.t.current_frame

        def ranked(g: int) -> list[str]:
            group = [k for k, o in self.t.objects.items() if o.cls == cls and self.vis(k, g) > 0.3]
            c = {k: 0.5 * float(self.t.objects[k].boxes[g][axis] +
                                self.t.objects[k].boxes[g][axis + 2]) for k in group}
            return sorted(group, key=lambda k: c[k], reverse=side in ("right", "near"))

        at_now, then = ranked(now), ranked(f)
        if obj not in at_now:
            return obj
        r = at_now.index(obj)
        return then[r] if r < len(then) else obj

    def class_word(self, intended: str | None, exclude: str | None = None) -> str:
        c = self.cards.vlm
        r = self.rng
        if self.q.object_class and r.random() < c.class_word_prior:
            return self.q.object_class
        if intended is not None:
            true = self.t.objects[intended].cls
            if r.random() < c.class_accuracy:
                return true
            look = sorted({w for g in CONFUSABLE if true in g for w in g} - {true})
            if look and r.random() < c.class_confuse_p:
                return look[int(r.integers(len(look)))]
            others = [k for k in self.classes if k != true]
            if others:
                return others[int(r.integers(len(others)))]
            return true
        pool = [k for k in self.classes if k != exclude] or self.classes
        return pool[int(r.integers(len(pool)))]

    def surface(self, word: str) -> str:
        if self.rng.random() < self.cards.vlm.class_punct_p:
            return word.capitalize() + "."
        return word

    # ---------------------------------------------------------------- grounder
    def ground(self, word: str, f: int) -> list[_Raw]:
        c = self.cards.grounder
        r = self.rng
        w = _norm(word)
        wc = SYNONYMS.get(w, w)
        out: list[_Raw] = []
        for oid in self.ids:
            o = self.t.objects[oid]
            v = self.vis(oid, f)
            if v < c.min_visible:
                continue
            if wc == o.cls:
                p = c.p_detect * v ** c.visibility_gamma * (c.synonym_p if w != o.cls else 1.0)
                mean = c.score_mean * (0.6 + 0.4 * v)
            elif _confusable(wc, o.cls):
                p = c.p_confuse * v ** c.visibility_gamma
                mean = c.confuse_score_mean
            else:
                continue
            if r.random() < p:
                score = float(np.clip(r.normal(mean, c.score_sd), 0.01, 0.99))
                sig = c.box_sigma_frac * max(o.size)
                out.append(_Raw(self.jitter(o.boxes[f], sig), round(score, 4), w, oid))
        for _ in range(int(r.poisson(c.clutter_rate))):
            out.append(self.clutter(w, c.clutter_score_max))
        out.sort(key=lambda d: -d.score)
        return out

    def clutter(self, label: str, score_max: float) -> _Raw:
        r = self.rng
        W, H = self.t.size
        bw = self.typical[0] * r.uniform(0.6, 1.4)
        bh = self.typical[1] * r.uniform(0.6, 1.4)
        cx, cy = r.uniform(bw / 2, W - bw / 2), r.uniform(bh / 2, H - bh / 2)
        box = np.round(np.array([cx - bw / 2, cy - bh / 2, cx + bw / 2, cy + bh / 2]), 2)
        return _Raw(box, round(float(r.uniform(0.02, score_max)), 4), label, None)

    # ---------------------------------------------------------------- chooser
    def choose(self, objs: list[str | None], intended: str | None) -> int | None:
        """Index into the kept options, or ``None`` for a "NO"."""
        c = self.cards.vlm
        r = self.rng
        acc = c.choice_accuracy_sc if "SC" in self.tags else c.choice_accuracy_ss
        n = len(objs)
        if intended is not None and intended in objs:
            if r.random() < c.choice_no_present:
                return None
            right = objs.index(intended)
            if r.random() < acc:
                return right
            wrong = [j for j in range(n) if objs[j] != intended]
            if not wrong:
                return right
            look = [j for j in wrong
                    if objs[j] is not None and self.lookalike(cast(str, objs[j]), intended)]
            if look and r.random() < c.choice_lookalike_p:
                return look[int(r.integers(len(look)))]
            return wrong[int(r.integers(len(wrong)))]
        if r.random() < c.choice_no_absent:
            return None
        if intended is not None:
            same = [j for j in range(n) if objs[j] is not None and
                    self.t.objects[cast(str, objs[j])].cls == self.t.objects[intended].cls]
            if same:
                return same[int(r.integers(len(same)))]
        return int(r.integers(n))

    # ---------------------------------------------------------------- tracker
    def track(self, prompt: np.ndarray | None, g: int) -> tuple[list[int], list[np.ndarray | None],
                                                                  list[str | None]]:
        """SAM 2 from ``prompt`` at frame ``g``: sampled frames, their boxes (None: no mask) and
        the object each mask is on."""
        c = self.cards.tracker
        r = self.rng
        frames = sampled_frames(g, self.t.n_frames, self.pipe)
        boxes: list[np.ndarray | None] = []
        on: list[str | None] = []
        if prompt is None:
            return frames, [None] * len(frames), [None] * len(frames)
        ious = [(box_iou(prompt, self.t.objects[o].boxes[g]), o) for o in self.ids
                if self.vis(o, g) > 0.0]
        best = max(ious, default=(0.0, None))
        if best[1] is None or best[0] < c.min_prompt_iou:
            # a box on the table: the mask stays on that patch
            for _ in frames:
                boxes.append(self.jitter(prompt, c.box_sigma_px))
                on.append(None)
            return frames, boxes, on
        locked: str = best[1]
        lost, hidden_episode = False, False
        for f in frames:
            v = self.vis(locked, f)
            if v < c.lost_visibility:
                holder = self.t.carrier_at(locked, f)
                if not hidden_episode:
                    hidden_episode = True
                    if holder != locked and self.vis(holder, f) >= c.lost_visibility and \
                            r.random() < c.p_follow_holder:
                        locked, lost, hidden_episode = holder, False, False
                        boxes.append(self.jitter(self.t.objects[locked].boxes[f], c.box_sigma_px))
                        on.append(locked)
                        continue
                lost = True
                boxes.append(None)
                on.append(locked)
                continue
            hidden_episode = False
            if lost:
                if r.random() >= c.p_recover:
                    boxes.append(None)
                    on.append(locked)
                    continue
                lost = False
            if v < c.partial_visibility and r.random() < c.p_lost_partial:
                lost = True
                boxes.append(None)
                on.append(locked)
                continue
            o = self.t.objects[locked]
            near = [k for k in self.ids if k != locked and self.lookalike(k, locked) and
                    self.vis(k, f) >= c.lost_visibility and
                    np.hypot(*(box_centre(self.t.objects[k].boxes[f])
                               - box_centre(o.boxes[f])))
                    < c.lookalike_radius * o.size[0]]
            if near and r.random() < c.p_jump:
                locked = near[int(r.integers(len(near)))]
            boxes.append(self.jitter(self.t.objects[locked].boxes[f], c.box_sigma_px))
            on.append(locked)
        return frames, boxes, on

    # ---------------------------------------------------------------- records
    def emit(self, rec: Any) -> None:
        self.recs.append(rec)

    def ask(self, interval: list[int], partial: bool, word: str, holder: str | None) -> str:
        v = self.cards.vlm
        if partial:
            question = (f"Where did {word} go? Give the object that partially or completely hid "
                        f"the {word}. Return only the object that hid the {word}. Return that "
                        f"object in 1 word.")
            if holder is not None and self.rng.random() < v.occluder_accuracy:
                reply = self.t.objects[holder].cls
            else:
                conts = sorted({o.cls for o in self.t.objects.values() if o.container} -
                               ({self.t.objects[holder].cls} if holder else set()))
                pool = conts or self.classes
                reply = pool[int(self.rng.integers(len(pool)))]
            reply = self.surface(reply)
            self.emit(ClassAnswer(source=v.source, question=question, label=reply,
                                  latency_s=self.lat(v.occluder_latency_s, v.latency_cv),
                                  extra={STEP: "occluder_class"}))
            return reply
        question = (f"INTERACTION: {self.q.verb or 'human-interaction'} OBJECT: "
                    f"{self.q.object_class or 'object'} ({self.qt.instruction}). "
                    f"Return that object in 1 word.")
        reply = self.surface(self.class_word(self.intended(interval)))
        self.emit(ClassAnswer(source=v.source, question=question, label=reply,
                              latency_s=self.lat(v.class_latency_s, v.latency_cv),
                              extra={STEP: "class"}))
        return reply

    def grounding_stage(self, interval: list[int], partial: bool, word: str,
                        holder: str | None) -> tuple[str, np.ndarray | None, int, bool]:
        """The class / grounding / choice loop. Returns the class word, the tracker's prompt
        (``None`` for the code's ``[0, 0, 0, 0]``), the grounding frame and whether the pipeline
        failed on a "NO" it could not parse."""
        p, gc, vc = self.pipe, self.cards.grounder, self.cards.vlm
        reply = "NO"
        rounds = 1
        kept: list[_Raw] = []
        chosen: _Raw | None = None
        f = interval[-1]
        while reply == "NO" and rounds <= p.max_rounds:
            d_idx, kept, chance = -1, [], p.first_chance
            while not kept and chance <= p.last_chance:
                d_idx -= 1
                if chance % p.class_every == 0 or d_idx == -len(interval):
                    word = self.ask(interval, partial, word, holder)
                    d_idx = -1
                f = interval[d_idx]
                raw = self.ground(word, f)
                kept = [d for d in raw if d.label == word.lower() and
                        d.score >= p.score_threshold]
                reply = ""
                extra: dict[str, Any] = {STEP: "ground_occluder" if partial else "ground"}
                choice_rec = None
                if len(kept) > 1:
                    intended = holder if partial else self.placed_at(self.intended(interval), f)
                    j = self.choose([d.obj for d in kept], intended)
                    lat = self.lat(vc.choice_latency_s, vc.latency_cv)
                    numbers = [next(i for i, x in enumerate(raw) if x is d) + 1 for d in kept]
                    if j is None:
                        reply = "NO"
                        extra.update(reply="NO", reply_latency_s=lat)
                    else:
                        reply = f"Object {numbers[j]}"
                        chosen = kept[j]
                        choice_rec = Choice(
                            source=vc.source, frame=f,
                            question=f"Which object is it: {self.qt.instruction}? Return the "
                                     f"object label number, or NO.",
                            options=np.array([d.box for d in kept]), chosen=j, latency_s=lat,
                            extra={STEP: "choose_occluder" if partial else "choose",
                                   "numbers": numbers, "reply": reply,
                                   "shown": [int(interval[0]), int(interval[-1])]})
                self.emit(Detections(source=gc.source, frame=f,
                                     boxes=np.array([d.box for d in raw]).reshape(-1, 4),
                                     scores=np.array([d.score for d in raw]),
                                     labels=tuple(d.label for d in raw), phrase=word,
                                     latency_s=self.lat(gc.latency_s, gc.latency_cv),
                                     extra=extra))
                if choice_rec is not None:
                    self.emit(choice_rec)
                chance += 1
            rounds += 1
        if not kept:
            return word, None, f, False
        if len(kept) == 1:
            return word, kept[0].box, f, False
        if reply == "NO" or chosen is None:
            return word, None, f, True
        return word, chosen.box, f, False

    def run(self) -> list[Any]:
        vc, ec = self.cards.vlm, self.cards.event_localizer
        tq = temporal_question(self.q)
        self.emit(Parse(source=vc.source, instruction=self.qt.instruction, temporal_question=tq,
                        object_question=f"the {self.q.object_class or 'object'}",
                        action="pick", latency_s=self.lat(vc.parse_latency_s, vc.latency_cv),
                        extra={STEP: "parse"}))
        k = self.localize()
        self.emit(EventTime(source=ec.source, question=tq, seconds=float(k),
                            latency_s=self.lat(ec.latency_s, ec.latency_cv),
                            extra={STEP: "event", "reply": f"It happens at {k} seconds."}))
        if self.q.count is not None:
            # a plural request: the localizer lists every such event, each time with the noise
            # of its card (one answer per event of the other members; the reply's latency is
            # the first answer's)
            for _, qe in plural_events(self.t, self.qt, self.q)[1:]:
                km = self.localize(qe)
                self.emit(EventTime(source=ec.source, question=tq, seconds=float(km),
                                    latency_s=0.0,
                                    extra={STEP: "event", "reply": f"Also at {km} seconds."}))
        interval = interval_frames(k, self.t.fps, self.t.n_frames, self.pipe)
        if interval:
            self.g2tr_loop(interval)
        if self.cfg.dtvg:
            self.dtvg()
        if self.cfg.dense:
            self.dense()
        if self.cfg.rtvg:
            self.rtvg()
        return self.recs

    def g2tr_loop(self, interval: list[int]) -> None:
        tc = self.cards.tracker
        partial, word, holder = False, "", None
        for _round in range(self.pipe.max_po_rounds + 1):
            word, prompt, g, failed = self.grounding_stage(interval, partial, word, holder)
            if failed:
                return
            if partial and prompt is not None:
                self.emit(Occluder(source=self.cards.vlm.source, frame=g,
                                   question=f"Where did it go? (resolved by "
                                            f"{self.cards.grounder.source})",
                                   box=tuple(float(x) for x in prompt),  # type: ignore[arg-type]
                                   extra={STEP: "occluder", "label": word}))
            frames, boxes, on = self.track(prompt, g)
            seq = np.full((frames[-1] - g + 1, 4), np.nan)
            last: np.ndarray | None = None
            fi = 0
            for f in range(g, frames[-1] + 1):
                while fi < len(frames) and frames[fi] <= f:
                    last = boxes[fi]
                    fi += 1
                if last is not None:
                    seq[f - g] = last
            self.emit(Track(source=tc.source, start_frame=g, boxes=seq,
                            latency_s=self.lat(tc.latency_s, tc.latency_cv),
                            extra={STEP: "track", "stride": self.pipe.track_stride,
                                   "sampled_frames": frames,
                                   "prompt_box": [0.0, 0.0, 0.0, 0.0] if prompt is None
                                   else [float(x) for x in prompt]}))
            if boxes[-1] is not None:
                return
            # lost at the end: what hid the object the mask was on, when it went
            masked = [b is not None for b in boxes]
            lost_at = next((j for j in range(len(boxes) - 1, -1, -1) if masked[j]), -1) + 1
            lost_at = min(lost_at, len(frames) - 1)
            obj = on[lost_at]
            holder = None
            if obj is not None:
                fr = frames[lost_at]
                h = self.t.carrier_at(obj, fr)
                if h == obj:
                    h = self.t.carrier_at(obj, self.t.current_frame)
                holder = h if h != obj else None
            window = po_window(masked, frames, g, self.pipe)
            if window is None:
                return
            interval = [f for f in window if 0 <= f < self.t.n_frames]
            if not interval:
                return
            partial = True

    def describe(self) -> str:
        """The video-LLM's description: the object it names (the answer with the card's
        accuracy, less its penalties, else another object visible at the end)."""
        ec = self.cards.event_localizer
        r = self.rng
        end = self.t.current_frame
        ans = self.qt.answer
        p = ec.describe_accuracy - ec.describe_mh_penalty * ("MH" in self.tags) - \
            ec.describe_mi_penalty * ("MI" in self.tags) - \
            ec.describe_po_penalty * ("PO" in self.tags)
        visible = [o for o in self.ids if self.vis(o, end) >= 0.5]
        described = ans
        if r.random() >= max(0.0, p):
            others = [o for o in visible if o != ans] or [ans]
            described = others[int(r.integers(len(others)))]
        return described

    def where(self, obj: str) -> str:
        cx = box_centre(self.t.objects[obj].boxes[self.t.current_frame])[0] / self.t.size[0]
        return "on the left" if cx < 0.36 else "on the right" if cx > 0.64 else "in the middle"

    def phrase(self, obj: str) -> str:
        o = self.t.objects[obj]
        return f"the {o.color + ' ' if o.color else ''}{o.cls} {self.where(obj)} of the table"

    def unique(self, obj: str) -> bool:
        """Whether the description of ``obj`` picks out one object in the last frame: it is
        visible there and no look-alike visible there has the same location words."""
        end = self.t.current_frame
        if self.vis(obj, end) < 0.5:
            return False
        return not any(k != obj and self.lookalike(k, obj) and self.vis(k, end) >= 0.5 and
                       self.where(k) == self.where(obj) for k in self.ids)

    def ground_description(self, described: str, step: str, acc: float, describe: bool,
                           **extra: Any) -> None:
        """The description grounder on the last frame (``acc``: it boxes what was described,
        else a look-alike, else another visible object); ``describe``: the record's latency
        includes the description call's."""
        dc = self.cards.describe_grounder
        r = self.rng
        end = self.t.current_frame
        visible = [o for o in self.ids if self.vis(o, end) >= 0.5]
        grounded = self.t.carrier_at(described, end)
        if r.random() >= acc:
            look = [o for o in visible if o != grounded and
                    self.t.objects[o].cls == self.t.objects[grounded].cls]
            pool = look or [o for o in visible if o != grounded] or [grounded]
            grounded = pool[int(r.integers(len(pool)))]
        o = self.t.objects[described]
        g = self.t.objects[grounded]
        box = self.jitter(g.boxes[end], dc.box_sigma_frac * max(g.size))
        ec = self.cards.event_localizer
        dl = self.lat(ec.describe_latency_s, ec.latency_cv) if describe else 0.0
        gl = self.lat(dc.latency_s, dc.latency_cv)
        self.emit(Detections(source=dc.source, frame=end, boxes=box.reshape(1, 4),
                             scores=np.array([1.0]), labels=(o.cls,),
                             phrase=self.phrase(described),
                             latency_s=round(dl + gl, 3),
                             extra={STEP: step, "describer": self.cards.event_localizer.source,
                                    "describe_latency_s": dl, **extra}))

    def dtvg(self) -> None:
        dc = self.cards.describe_grounder
        described = self.describe()
        acc = dc.accuracy_sc if "SC" in self.tags else dc.accuracy_ss
        self.ground_description(described, "dtvg", acc, True)

    def rtvg(self) -> None:
        """RTVG (``core/validator.py, conversation``): the video-LLM describes, GPT-4o with the
        last frame judges whether the description picks out one object ("YES") or asks a
        follow-up question, which is added to the video-LLM's prompt; at most
        ``rtvg_max_rounds`` rounds, then the last description is grounded on the last frame.

        The first description is :meth:`describe`'s; after a follow-up question the video-LLM
        keeps the object it described and adds what tells it apart (or where it went) with
        ``event_localizer.followup_keep_p``, else describes afresh. The validator's verdict is
        right (unique -> YES, not unique -> a question) with ``vlm.validate_accuracy``. A
        description that picks out one object is grounded with the single-look-alike accuracy
        (for a hidden object, on its holder); otherwise as DTVG's."""
        ec, dc, vc = self.cards.event_localizer, self.cards.describe_grounder, self.cards.vlm
        r = self.rng
        described = self.qt.answer
        unique = False
        rounds = 0
        resolved = False
        for rounds in range(1, self.cfg.rtvg_max_rounds + 1):
            if rounds > 1 and r.random() < ec.followup_keep_p:
                resolved = True  # the answer to the follow-up tells the object apart
            else:
                described, resolved = self.describe(), False
            dl = self.lat(ec.describe_latency_s, ec.latency_cv)
            self.emit(ClassAnswer(source=ec.source, question="Give the object, object "
                                  "properties, and its exact relative spatial location (in "
                                  "words) from camera's point of view.",
                                  label=self.phrase(described), latency_s=dl,
                                  extra={STEP: "rtvg_describe", "round": rounds}))
            unique = resolved or self.unique(described)
            yes = unique if r.random() < vc.validate_accuracy else not unique
            self.emit(ClassAnswer(source=vc.source, question="Does the description pick out "
                                  "exactly one object in this image? YES, or a question.",
                                  label="YES" if yes else "Which one do you mean?",
                                  latency_s=self.lat(vc.validate_latency_s, vc.latency_cv),
                                  extra={STEP: "rtvg_validate", "round": rounds}))
            if yes:
                break
        acc = dc.accuracy_ss if (unique or "SC" not in self.tags) else dc.accuracy_sc
        self.ground_description(described, "rtvg", acc, False, rounds=rounds)

    def dense(self, frames: list[int] | None = None) -> None:
        """The detector stream at ``frames`` (default: every ``dense_every``-th and the last)."""
        c = self.cards.grounder
        r = self.rng
        vocab = sorted(set(CLASSES) | set(self.classes))
        if frames is None:
            frames = list(range(0, self.t.n_frames, c.dense_every))
            if frames[-1] != self.t.current_frame:
                frames.append(self.t.current_frame)
        for f in frames:
            found: list[_Raw] = []
            for oid in self.ids:
                o = self.t.objects[oid]
                v = self.vis(oid, f)
                if v < c.min_visible or r.random() >= c.p_detect * v ** c.visibility_gamma:
                    continue
                label = o.cls
                if r.random() >= c.dense_label_accuracy:
                    look = sorted({w for g in CONFUSABLE if o.cls in g for w in g} - {o.cls})
                    pool = look or [w for w in vocab if w != o.cls]
                    label = pool[int(r.integers(len(pool)))]
                score = float(np.clip(r.normal(c.score_mean * (0.6 + 0.4 * v), c.score_sd),
                                      0.01, 0.99))
                found.append(_Raw(self.jitter(o.boxes[f], c.box_sigma_frac * max(o.size)),
                                  round(score, 4), label, oid))
            for _ in range(int(r.poisson(c.dense_clutter_rate))):
                found.append(self.clutter(self.classes[int(r.integers(len(self.classes)))],
                                          c.clutter_score_max))
            found.sort(key=lambda d: -d.score)
            self.emit(Detections(source=c.source, frame=f,
                                 boxes=np.array([d.box for d in found]).reshape(-1, 4),
                                 scores=np.array([d.score for d in found]),
                                 labels=tuple(d.label for d in found),
                                 latency_s=self.lat(c.dense_latency_s, c.latency_cv),
                                 extra={STEP: "dense"}))


def simulated_records(truth: SceneTruth, query_index: int, rng: np.random.Generator, *,
                      cards: ModelCards | None = None,
                      config: SimulatedConfig = SimulatedConfig(),
                      query: Query | None = None) -> list[Any]:
    """The simulated observations for one query of a scene (no video line), in call order.

    Parameters
    ----------
    truth : the scene's ground truth.
    query_index : which of ``truth.queries``.
    rng : the only source of randomness.
    cards : the models' noise cards; ``models/cards`` when ``None``.
    config : what to emit besides the G2TR calls, and the pipeline's constants.
    query : the parsed instruction; the rule parser's when ``None``.
    """
    if not 0 <= query_index < len(truth.queries):
        raise ValueError(f"query index {query_index} out of range: the scene has "
                         f"{len(truth.queries)} queries")
    if not isinstance(rng, np.random.Generator):
        raise TypeError("rng: expected a numpy.random.Generator")
    return _Sim(truth, query_index, cards or load_cards(), config, rng, query).run()


def simulated_log(scene_dir: str | Path, query_index: int, rng: np.random.Generator, *,
                  cards: ModelCards | None = None,
                  config: SimulatedConfig = SimulatedConfig()) -> tuple[VideoInfo, list[Any]]:
    """``(video line, records)`` of the simulated source for a rendered scene folder."""
    d = Path(scene_dir)
    truth = load_truth(d)
    return video_info(truth, d), simulated_records(truth, query_index, rng, cards=cards,
                                                   config=config)
