"""Fit noise cards to labelled runs: maximum-likelihood estimates by torch autograd.

A user with real models has logs and, for a validation set, the truth; not the noise the models
were drawn with. This module estimates, from simulated logs of a corpus plus its truth (the
*labelled runs*), the parameters the engine's likelihood cards need, and writes them as an engine
card (``g2tr-cards/1``, :class:`g2tr_belief.likelihoods.Cards`). It never reads the noise cards
the logs were drawn with, except two structural constants of the tracker's model named below.

Each parameter is the maximiser of a log-likelihood over the labelled runs, found with L-BFGS on
unconstrained parameters (logit of a probability, log of a scale or rate) and torch autograd:

- **event localizer** (``event_time`` records against the queried event's middle ``s`` and the
  other events' middles): the reply ``k`` is a whole second; with ``1 - p_err`` it is
  ``round(s + N(0, jitter_s))`` (probability ``Phi((k + 1/2 - s) / jitter) - Phi((k - 1/2 - s) /
  jitter)``), else with ``p_other_event`` another event's middle plus the same jitter, else
  ``s +- (2 s + |N(0, off_sigma_s)|)``; ``p_err = base_err + mh_err [MH] + mi_err [MI] + sc_err
  [SC]`` (the noise card's model; the 2 s least offset is a structural constant).
- **chooser** (``choice`` records of the first grounding in runs whose interval covers the
  event): the chosen option boxes the answer object, Bernoulli ``choice_accuracy_ss`` / ``_sc``.
- **the chooser's tie to the last interaction** (``choice.about_last_event``; the first
  ``choose`` record of runs of an instruction with no verb whose answer took part in some
  event, where the frames the chooser was shown (``extra["shown"]``, else a second either side
  of its frame) do not show that event most and the options box the answer): tied, it means
  the object of the event they show most (``models.queried.event_role_object``; none shown: a
  pick at random), so it picks the answer with ``(1 - tie) accuracy + tie q``, ``q`` the
  accuracy, the error share ``(1 - accuracy) / (options - 1)`` or ``1 / options``; maximum
  likelihood over a grid of ``tie`` in [0, 1].
- **class answerer** (the first ``class`` record in the same runs): the word names the answer's
  class, Bernoulli.
- **detector** (the dense stream against every object's truth box): an object with visible
  fraction ``v >= min_visible`` (0.15, read off the data: the least ``v`` ever detected) is
  detected (a box with IoU >= 0.5) with ``p_detect v ** gamma``; a detected box has the object's
  label with ``label_accuracy``; boxes matching no object are clutter, Poisson
  ``clutter_per_frame``.
- **referring grounder** (the DTVG call): its box boxes the answer, Bernoulli.
- **occluder answerer** (``occluder`` records): the box it resolved to boxes the answer's
  holder at that frame, Bernoulli.
- **tracker** (SAM 2 runs): at each tracked frame after the first where the object the mask was
  on is visible (>= ``lost_visibility``) and a look-alike (same class and colour) is within
  ``lookalike_radius`` widths, the mask jumps to that look-alike with ``p_jump``; ``p_switch`` of
  the engine card is the jumps per tracked frame. ``lost_visibility`` and ``lookalike_radius``
  are the tracker card's structural constants (when a jump can happen), not fitted.

``python -m experiments.fit_cards --pairs 155 --seeds 3 --corpus-seed 1 --out FILE`` writes the engine
card and prints the estimates with their counts.
"""

from __future__ import annotations

import argparse
import json
import math
import sys
from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from g2tr_belief.geometry import box_iou
from g2tr_belief.likelihoods import Cards
from g2tr_belief.observations import Choice, ClassAnswer, Detections, EventTime, Occluder, Track
from g2tr_belief.query import parse_instruction
from models.cards import ModelCards
from models.queried import event_role_object, queried_event
from models.simulated import SYNONYMS, SimulatedConfig, simulated_records
from models.truth import SceneTruth

__all__ = ["Labelled", "collect", "fit", "fitted_cards", "main"]

#: The tracker model's structural constants (``models/cards/sam2.json``): when a jump can occur.
LOST_VISIBILITY = 0.3
#: The event localizer's smallest offset of a wrong answer, s (``cogvlm2_video.json``).
MIN_OFF = 2.0
LOOKALIKE_RADIUS = 1.5
MATCH_IOU = 0.5


@dataclass
class Labelled:
    """The labelled observations, one list per likelihood (see the module docstring)."""

    event_k: list[int] = field(default_factory=list)
    event_s: list[float] = field(default_factory=list)
    event_top: list[int] = field(default_factory=list)
    event_tags: list[tuple[bool, bool, bool]] = field(default_factory=list)  # MH, MI, SC
    event_others: list[list[float]] = field(default_factory=list)  # other events' middles, s
    choice_right: list[bool] = field(default_factory=list)
    choice_sc: list[bool] = field(default_factory=list)
    tie_right: list[bool] = field(default_factory=list)  # no verb, shown no event: picked it
    tie_options: list[int] = field(default_factory=list)
    tie_meant: list[int] = field(default_factory=list)  # tied: 1 meant it, 0 another, -1 random
    class_right: list[bool] = field(default_factory=list)
    det_v: list[float] = field(default_factory=list)
    det_hit: list[bool] = field(default_factory=list)
    det_label_right: list[bool] = field(default_factory=list)
    clutter: list[int] = field(default_factory=list)
    referring_right: list[bool] = field(default_factory=list)
    occluder_right: list[bool] = field(default_factory=list)
    jump: list[bool] = field(default_factory=list)
    tracked_frames: int = 0

    def extend(self, other: Labelled) -> None:
        for name in self.__dataclass_fields__:
            if name == "tracked_frames":
                self.tracked_frames += other.tracked_frames
            else:
                getattr(self, name).extend(getattr(other, name))


def _which(t: SceneTruth, box: Any, f: int) -> str | None:
    """The object ``box`` boxes at frame ``f`` (IoU >= 0.5, the best), else ``None``."""
    best, arg = MATCH_IOU, None
    for oid, o in t.objects.items():
        if o.visible[f] <= 0.0:
            continue
        iou = box_iou(np.asarray(box, dtype=float), o.boxes[f])
        if iou >= best:
            best, arg = iou, oid
    return arg


def _canon(word: str) -> str:
    w = "".join(ch for ch in word.lower() if ch.isalpha() or ch == " ").strip()
    return SYNONYMS.get(w, w)


def _lookalike_near(t: SceneTruth, obj: str, f: int) -> bool:
    o = t.objects[obj]
    c = np.array([(o.boxes[f][0] + o.boxes[f][2]) / 2, (o.boxes[f][1] + o.boxes[f][3]) / 2])
    for k, ok in t.objects.items():
        if k == obj or ok.cls != o.cls or ok.color != o.color or ok.visible[f] < LOST_VISIBILITY:
            continue
        ck = np.array([(ok.boxes[f][0] + ok.boxes[f][2]) / 2,
                       (ok.boxes[f][1] + ok.boxes[f][3]) / 2])
        if np.hypot(*(ck - c)) < LOOKALIKE_RADIUS * o.size[0]:
            return True
    return False


def label_run(t: SceneTruth, qi: int, recs: Sequence[Any]) -> Labelled:
    """The labelled observations of one simulated run of query ``qi`` of ``t``."""
    out = Labelled()
    qt = t.queries[qi]
    qe = queried_event(t, qt, parse_instruction(qt.instruction))
    tags = set(qt.tags)
    ev = next((r for r in recs if isinstance(r, EventTime)), None)
    covered = False
    if ev is not None:
        k = int(round(ev.seconds))
        out.event_k.append(k)
        out.event_s.append(qe.seconds)
        out.event_top.append(int(math.floor((t.n_frames - 1) / t.fps)))
        out.event_tags.append(("MH" in tags, "MI" in tags, "SC" in tags))
        out.event_others.append([(e.start_frame + e.end_frame + 1) / 2 / t.fps
                                 for e in t.events if e is not qe.event])
        covered = abs(k - qe.seconds) <= 1.0
    step = [r.extra.get("step") for r in recs]
    if qe.event is not None and qe.query.verb is None:
        ch = next((r for r, s in zip(recs, step, strict=True)
                   if isinstance(r, Choice) and s == "choose"), None)
        if ch is not None:
            shown = ch.extra.get("shown")
            pad = int(round(t.fps))
            lo, hi = (int(shown[0]), int(shown[1])) if isinstance(shown, (list, tuple)) \
                else (ch.frame - pad, ch.frame + pad)
            objs = [_which(t, b, ch.frame) for b in ch.options]
            ov = [(min(hi, e.end_frame) - max(lo, e.start_frame) + 1, e) for e in t.events]
            best = max(ov, key=lambda x: x[0], default=(0, None))
            shown_ev = best[1] if best[0] > 0 else None
            if qt.answer in objs and shown_ev is not qe.event:
                # tied, the chooser means the shown event's object (none: it picks at random)
                meant = None if shown_ev is None else event_role_object(shown_ev, qe.query.role)
                out.tie_right.append(objs[ch.chosen] == qt.answer)
                out.tie_options.append(len(ch.options))
                out.tie_meant.append(-1 if meant not in objs else int(meant == qt.answer))
    if covered:
        cls = next((r for r, s in zip(recs, step, strict=True)
                    if isinstance(r, ClassAnswer) and s == "class"), None)
        if cls is not None:
            out.class_right.append(_canon(cls.label) == t.objects[qt.answer].cls)
        ch = next((r for r, s in zip(recs, step, strict=True)
                   if isinstance(r, Choice) and s == "choose"), None)
        if ch is not None:
            objs = [_which(t, b, ch.frame) for b in ch.options]
            if qt.answer in objs:
                out.choice_right.append(objs[ch.chosen] == qt.answer)
                out.choice_sc.append("SC" in tags)
    for r, s in zip(recs, step, strict=True):
        if isinstance(r, Detections) and s == "dense":
            f = r.frame
            matched = [False] * len(r.boxes)
            for o in t.objects.values():
                v = float(o.visible[f])
                if v <= 0.0:
                    continue
                ious = [box_iou(np.asarray(b, dtype=float), o.boxes[f]) if not matched[j] else 0.0
                        for j, b in enumerate(r.boxes)]
                j = int(np.argmax(ious)) if ious else -1
                hit = j >= 0 and ious[j] >= MATCH_IOU
                out.det_v.append(v)
                out.det_hit.append(hit)
                if hit:
                    matched[j] = True
                    out.det_label_right.append(r.labels[j] == o.cls)
            out.clutter.append(int(len(matched) - sum(matched)))
        elif isinstance(r, Detections) and s == "dtvg" and len(r.boxes):
            out.referring_right.append(_which(t, r.boxes[0], r.frame) ==
                                       t.carrier_at(qt.answer, r.frame))
        elif isinstance(r, Occluder):
            # the holder the answer is in at the end (the re-prompt asks where it went)
            holder = t.carrier_at(qt.answer, t.current_frame)
            if holder != qt.answer:
                out.occluder_right.append(_which(t, r.box, r.frame) == holder)
        elif isinstance(r, Track):
            frames = r.extra.get("sampled_frames") or []
            prev: str | None = None
            for f in frames:
                b = r.boxes[f - r.start_frame]
                if not np.all(np.isfinite(b)):
                    continue
                now = _which(t, b, f)
                if now is None:
                    continue
                if prev is not None:
                    out.tracked_frames += 1
                    if t.objects[prev].visible[f] >= LOST_VISIBILITY and \
                            _lookalike_near(t, prev, f):
                        out.jump.append(now != prev)
                prev = now
    return out


def collect(truths: Sequence[SceneTruth], seeds: int, cards: ModelCards | None = None,
            rng_salt: int = 0, dense: bool = True) -> Labelled:
    """Simulate every query of ``truths`` ``seeds`` times (the DTVG call on, the dense stream
    when ``dense``) and label the runs. Seeds are ``[scene, query, seed]`` as Table 1's
    (``rng_salt`` added to the seed)."""
    out = Labelled()
    cfg = SimulatedConfig(dense=dense, dtvg=True)
    for ti, t in enumerate(truths):
        for qi in range(len(t.queries)):
            for s in range(seeds):
                rng = np.random.default_rng([ti, qi, s + rng_salt])
                recs = simulated_records(t, qi, rng, cards=cards, config=cfg)
                out.extend(label_run(t, qi, recs))
    return out


def _minimise(params: list[Any], nll: Any, iters: int = 200) -> None:
    """Minimise ``nll()`` over ``params`` (torch leaves) by L-BFGS with autograd gradients."""
    import torch

    opt = torch.optim.LBFGS(params, lr=1.0, max_iter=iters, tolerance_grad=1e-10,
                            tolerance_change=1e-12, line_search_fn="strong_wolfe")

    def closure() -> Any:
        opt.zero_grad()
        loss = nll()
        loss.backward()
        return loss

    opt.step(closure)


def _bernoulli(y: Sequence[bool]) -> tuple[float, int]:
    """The MLE of a Bernoulli probability by autograd (the sample mean, found numerically),
    kept half an answer inside (0, 1): ``n`` answers all right (a small corpus) would otherwise
    give a card of accuracy 1, which rules every other object out (``log 0`` in the engine)."""
    import torch

    if not y:
        return float("nan"), 0
    yt = torch.tensor(np.asarray(y, dtype=np.float64))
    a = torch.zeros((), dtype=torch.float64, requires_grad=True)
    _minimise([a], lambda: -(yt * torch.nn.functional.logsigmoid(a) +
                             (1 - yt) * torch.nn.functional.logsigmoid(-a)).mean())
    n = len(y)
    return min(max(float(torch.sigmoid(a.detach())), 0.5 / n), 1.0 - 0.5 / n), n


def _fit_event(lab: Labelled) -> dict[str, float]:
    import torch

    k = torch.tensor(lab.event_k, dtype=torch.float64)
    s = torch.tensor(lab.event_s, dtype=torch.float64)
    top = torch.tensor(lab.event_top, dtype=torch.float64)
    tg = torch.tensor(np.asarray(lab.event_tags, dtype=np.float64).reshape(-1, 3))
    width = max([len(o) for o in lab.event_others] + [1])
    oth = torch.tensor([o + [0.0] * (width - len(o)) for o in lab.event_others],
                       dtype=torch.float64).reshape(len(lab.event_k), width)
    mask = torch.tensor([[1.0] * len(o) + [0.0] * (width - len(o)) for o in lab.event_others],
                        dtype=torch.float64).reshape(len(lab.event_k), width)
    n_oth = mask.sum(dim=1)
    has_oth = (n_oth > 0).to(torch.float64)
    log_sigma = torch.tensor(math.log(0.5), dtype=torch.float64, requires_grad=True)
    log_off = torch.tensor(math.log(1.0), dtype=torch.float64, requires_grad=True)
    logits = torch.tensor([-1.0, -3.0, -3.0, -3.0], dtype=torch.float64, requires_grad=True)
    l_other = torch.tensor(0.0, dtype=torch.float64, requires_grad=True)
    normal = torch.distributions.Normal(torch.zeros((), dtype=torch.float64),
                                        torch.ones((), dtype=torch.float64))

    def p_err(lg: Any = logits) -> Any:
        w = torch.sigmoid(lg)
        return torch.clamp(w[0] + (tg * w[1:]).sum(dim=1), 1e-6, 1 - 1e-6)

    def rounded(kk: Any, mid: Any, sig: Any, tp: Any) -> Any:
        """P(clip(round(mid + N(0, sig))) = kk): the ends of the video take the tails."""
        hi = torch.where(kk >= tp, torch.ones_like(mid), normal.cdf((kk + 0.5 - mid) / sig))
        lo = torch.where(kk <= 0, torch.zeros_like(mid), normal.cdf((kk - 0.5 - mid) / sig))
        return torch.clamp(hi - lo, min=0.0)

    def folded(u: Any, off: Any) -> Any:
        return torch.where(u > 0, 2 * normal.cdf(torch.clamp(u, min=0.0) / off) - 1,
                           torch.zeros_like(u))

    def offset(off: Any) -> Any:
        """P(clip(round(s +- (MIN_OFF + |N(0, off)|))) = k), either sign with 1/2."""
        out = torch.zeros_like(s)
        for sign in (1.0, -1.0):
            # the offset |N| that lands on k: sign (k - s) - MIN_OFF, within +-1/2
            x = sign * (k - s) - MIN_OFF
            hi = torch.where((k >= top) if sign > 0 else (k <= 0),
                             torch.ones_like(x), folded(x + 0.5, off))
            lo = torch.where((k <= 0) if sign > 0 else (k >= top),
                             torch.zeros_like(x), folded(x - 0.5, off))
            out = out + 0.5 * torch.clamp(hi - lo, min=0.0)
        return out

    def nll_of(log_sigma: Any, log_off: Any, logits: Any, l_other: Any) -> Any:
        sig, off = torch.exp(log_sigma), torch.exp(log_off)
        po = torch.sigmoid(l_other) * has_oth
        p_o = (rounded(k[:, None], oth, sig, top[:, None]) * mask).sum(dim=1) / \
            torch.clamp(n_oth, min=1.0)
        pe = p_err(logits)
        lik = (1 - pe) * rounded(k, s, sig, top) + pe * (po * p_o + (1 - po) * offset(off))
        return -torch.log(torch.clamp(lik, min=1e-300)).mean()

    leaves = [log_sigma, log_off, logits, l_other]
    _minimise(leaves, lambda: nll_of(*leaves))
    w = torch.sigmoid(logits).detach().numpy()
    out: dict[str, Any] = {
        "jitter_s": float(torch.exp(log_sigma.detach())), "base_err": float(w[0]),
        "mh_err": float(w[1]), "mi_err": float(w[2]), "sc_err": float(w[3]),
        "p_other_event": float(torch.sigmoid(l_other.detach())),
        "off_sigma_s": float(torch.exp(log_off.detach())),
        "mean_p_err": float(p_err().detach().mean()), "n": len(lab.event_k)}
    # standard errors from the observed information (the inverse Hessian of the summed
    # negative log-likelihood in the unconstrained parameters), by the delta method
    theta = torch.cat([x.detach().reshape(-1) for x in leaves])

    def total(th: Any) -> Any:
        return nll_of(th[0], th[1], th[2:6], th[6]) * len(lab.event_k)

    cov = torch.linalg.pinv(torch.autograd.functional.hessian(total, theta))
    sd = torch.sqrt(torch.diagonal(cov).clamp(min=0.0)).numpy()
    th = theta.numpy()
    sg = 1.0 / (1.0 + np.exp(-th))
    dnat = np.concatenate([np.exp(th[:2]), sg[2:] * (1.0 - sg[2:])])  # d natural / d theta
    se = dnat * sd
    out["se"] = {"jitter_s": float(se[0]), "off_sigma_s": float(se[1]),
                 "base_err": float(se[2]), "mh_err": float(se[3]), "mi_err": float(se[4]),
                 "sc_err": float(se[5]), "p_other_event": float(se[6])}
    return out


def _fit_detector(lab: Labelled) -> dict[str, float]:
    import torch

    v = np.asarray(lab.det_v, dtype=np.float64)
    hit = np.asarray(lab.det_hit, dtype=np.float64)
    seen = v[hit > 0]
    vmin = float(seen.min()) if len(seen) else 0.0
    sel = v >= vmin
    vt, yt = torch.tensor(v[sel]), torch.tensor(hit[sel])
    a = torch.tensor(2.0, dtype=torch.float64, requires_grad=True)
    lg = torch.tensor(0.0, dtype=torch.float64, requires_grad=True)

    def nll_det() -> Any:
        p = torch.clamp(torch.sigmoid(a) * vt ** torch.exp(lg), 1e-9, 1 - 1e-9)
        return -(yt * torch.log(p) + (1 - yt) * torch.log(1 - p)).mean()

    _minimise([a, lg], nll_det)
    lam = torch.tensor(0.0, dtype=torch.float64, requires_grad=True)
    ct = torch.tensor(np.asarray(lab.clutter, dtype=np.float64))
    _minimise([lam], lambda: -(ct * lam - torch.exp(lam)).mean())  # Poisson, up to a constant
    label, n_lab = _bernoulli(lab.det_label_right)
    return {"p_detect": float(torch.sigmoid(a.detach())),
            "visibility_gamma": float(torch.exp(lg.detach())),
            "min_visible": vmin, "dense_clutter_rate": float(torch.exp(lam.detach())),
            "dense_label_accuracy": label, "n_objects": int(sel.sum()),
            "n_frames": len(lab.clutter), "n_labels": n_lab}


def _fit_tie(lab: Labelled, acc: float) -> tuple[float, int]:
    """``about_last_event`` by maximum likelihood on a grid (NaN with no data or no accuracy)."""
    n = len(lab.tie_right)
    if n == 0 or not math.isfinite(acc):
        return float("nan"), 0
    right = np.asarray(lab.tie_right, dtype=bool)
    k = np.asarray(lab.tie_options, dtype=float)
    meant = np.asarray(lab.tie_meant, dtype=int)
    tied = np.where(meant == 1, acc, np.where(meant == 0, (1 - acc) / np.maximum(k - 1, 1),
                                              1.0 / k))
    grid = np.linspace(0.0, 1.0, 1001)[:, None]
    p = np.clip((1 - grid) * acc + grid * tied[None, :], 1e-12, 1 - 1e-12)
    ll = np.where(right[None, :], np.log(p), np.log1p(-p)).sum(axis=1)
    return float(grid[int(np.argmax(ll)), 0]), n


def fit(lab: Labelled) -> dict[str, Any]:
    """Every estimate of the module docstring, with the count it rests on."""
    sc = np.asarray(lab.choice_sc, dtype=bool)
    right = np.asarray(lab.choice_right, dtype=bool)
    ss_acc, n_ss = _bernoulli(list(right[~sc]))
    sc_acc, n_sc = _bernoulli(list(right[sc]))
    all_acc, n_all = _bernoulli(list(right))
    cls, n_cls = _bernoulli(lab.class_right)
    ref, n_ref = _bernoulli(lab.referring_right)
    occ, n_occ = _bernoulli(lab.occluder_right)
    jump, n_jump = _bernoulli(lab.jump)
    n_switch = int(sum(lab.jump))
    tie, n_tie = _fit_tie(lab, all_acc)
    return {
        "event_localizer": _fit_event(lab),
        "chooser": {"choice_accuracy_ss": ss_acc, "n_ss": n_ss,
                    "choice_accuracy_sc": sc_acc, "n_sc": n_sc,
                    "accuracy": all_acc, "n": n_all,
                    "about_last_event": tie, "n_tied": n_tie},
        "class": {"accuracy": cls, "n": n_cls},
        "detector": _fit_detector(lab),
        "referring": {"accuracy": ref, "n": n_ref},
        "occluder": {"accuracy": occ, "n": n_occ},
        "tracker": {"p_jump": jump, "n_exposed": n_jump,
                    "p_switch": n_switch / lab.tracked_frames if lab.tracked_frames else 0.0,
                    "n_tracked_frames": lab.tracked_frames},
    }


def fitted_cards(est: dict[str, Any]) -> dict[str, Any]:
    """The engine card (``g2tr-cards/1``) of the estimates, with the mapping of
    ``models.engine_cards`` (whole-second replies: sigma adds the rounding's 1/sqrt(12) s; the
    outlier mass at the multi-hop / multi-interaction average)."""
    ev = est["event_localizer"]
    sigma = math.sqrt(ev["jitter_s"] ** 2 + 1.0 / 12.0)
    outlier = min(0.95, ev["base_err"] + 0.5 * (ev["mh_err"] + ev["mi_err"]))
    ch = est["chooser"]
    choice = 0.5 * (ch["choice_accuracy_ss"] + ch["choice_accuracy_sc"]) \
        if ch["n_ss"] and ch["n_sc"] else ch["accuracy"]
    d = est["detector"]

    def r(x: float) -> float:
        return round(float(x), 4)

    card = {"format": "g2tr-cards/1", "name": "fitted",
            "notes": "maximum-likelihood estimates from labelled runs (python -m "
                     "experiments.fit_cards); sections not fitted keep the engine's defaults",
            "event_time": {"sigma_s": r(sigma), "outlier_p": r(outlier)},
            "choice": {"accuracy": r(choice), "about_last_event": r(ch.get("about_last_event", math.nan))},
            "class": {"accuracy": r(est["class"]["accuracy"])},
            "detector": {"p_detect": r(d["p_detect"]),
                         "label_accuracy": r(d["dense_label_accuracy"]),
                         "clutter_per_frame": r(d["dense_clutter_rate"]),
                         "referring_accuracy": r(est["referring"]["accuracy"])},
            "occluder": {"accuracy": r(est["occluder"]["accuracy"])},
            "tracker": {"p_switch": r(est["tracker"]["p_switch"])}}
    # a parameter with no data to fit keeps the engine's default
    for sec in ("event_time", "choice", "class", "detector", "occluder", "tracker"):
        card[sec] = {k: v for k, v in card[sec].items() if math.isfinite(v)}
    return card


def fit_corpus(pairs: int, seeds: int, corpus_seed: int) -> tuple[Cards, dict[str, Any]]:
    """Fit on the like-paper corpus of ``corpus_seed``: the engine cards and the estimates."""
    from experiments.calibrate import like_paper_truths

    est = fit(collect(like_paper_truths(pairs, corpus_seed), seeds))
    card = fitted_cards(est)
    return Cards.from_dict(card), {"estimates": est, "card": card, "pairs": pairs,
                                   "seeds": seeds, "corpus_seed": corpus_seed}


def main(argv: Sequence[str] | None = None) -> int:
    ap = argparse.ArgumentParser(prog="python -m experiments.fit_cards", description=__doc__,
                                 formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--pairs", type=int, default=155)
    ap.add_argument("--seeds", type=int, default=3)
    ap.add_argument("--corpus-seed", type=int, default=1)
    ap.add_argument("--out", help="write the engine card here (JSON)")
    a = ap.parse_args(argv)
    _, rep = fit_corpus(a.pairs, a.seeds, a.corpus_seed)
    if a.out:
        Path(a.out).write_text(json.dumps(rep["card"], indent=2) + "\n")
    print(json.dumps(rep, indent=2))
    return 0


if __name__ == "__main__":
    sys.exit(main())
