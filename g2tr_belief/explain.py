"""A short readable account of a :class:`~g2tr_belief.posterior.Posterior`:
:func:`format_explanation`."""

from __future__ import annotations

import math

from .interaction import Segment
from .posterior import Posterior, event_fusion

__all__ = ["format_explanation"]


def _seg(s: Segment, fps: float) -> str:
    return f"{s.kind} of t{s.track} at {s.start / fps:.1f}-{s.end / fps:.1f} s"


def _event_lines(post: Posterior) -> list[str]:
    """The answer's event: its time, credible interval and segments; and, when the time answers
    favoured another segment, which evidence outweighed them and by how much (log-odds)."""
    ev, iv = post.event, post.event_interval
    if ev is None or post.event_seconds is None or iv is None:
        return []
    head = (f"Event: most likely at {post.event_seconds:.1f} s "
            f"({100 * ev.level:.0f}% interval {iv[0]:.1f}-{iv[1]:.1f} s); ")
    if not ev.event:
        return [head + f"no segment of the tracks fits it (p={ev.event_p:.2f}): the time is "
                       "the time answers'"]
    lines = [head + ", ".join(_seg(s, ev.fps) for s in ev.event[:3])
             + f" (p={ev.event_p:.2f})"]
    acc = event_fusion(post)
    if acc is None:
        return lines
    terms = sorted(acc.terms, key=lambda kv: -abs(kv[1]))
    if acc.agree:
        return lines + ["Event evidence: the time answers point at this event too"]
    assert acc.rival is not None
    time = dict(acc.terms).get("time answers", 0.0)
    won = ", ".join(f"{n} {'+inf' if math.isinf(d) else f'{d:+.2f}'}" for n, d in terms
                    if d > 0 and n != "time answers")
    who = "the tracks win" if acc.margin > 0 else "the time answers win"
    margin = "+inf" if math.isinf(acc.margin) else f"{acc.margin:+.2f}"
    lines.append(f"Event evidence: the time answers favour {_seg(acc.rival, ev.fps)} "
                 f"({time:+.2f}); against them {won or 'nothing'}; {who} by {margin} "
                 "(log-odds)")
    return lines


def format_explanation(post: Posterior, top: int = 4) -> str:
    """What was asked, the answer, the event, the ``top`` pieces of evidence that moved the
    belief most between the answer and the runner-up (log-odds), and containment of every
    object with more than 5 % of the target mass."""
    q = post.query
    lines = [f"Asked: {q.instruction!r} -> verb={q.verb}, role={q.role}, "
             f"class={q.object_class}, attributes={list(q.attributes)}, ordinal={q.ordinal}"]
    if len(post.readings) > 1:
        # the parser's doubt: each reading, its probability and what it alone would answer
        lines.append("Readings: " + "; ".join(
            f"{r.query.verb}/{r.query.role} class={r.query.object_class} p={w:.2f} -> "
            + (f"{r.candidates[0].id} ({r.candidates[0].p:.2f})" if r.candidates else "none")
            for w, r in post.readings))
    if post.candidates:
        c = post.candidates[0]
        lines.append(f"Answer: {c.id} carried by {c.carrier}, box "
                     f"{None if c.box is None else [round(x, 1) for x in c.box]}, "
                     f"p = {c.p:.2f} (frame {post.frame})")
    else:
        lines.append("Answer: no object was ever tracked; no box.")
    lines += _event_lines(post)
    if post.candidates and len(post.track_ids) > 1:
        ids = list(post.track_ids)
        tp = post.target_p
        ranked = sorted(ids, key=lambda k: -tp.get(k, 0.0))
        a, b = ids.index(ranked[0]), ids.index(ranked[1])
        moves = sorted(((name, float(v[a] - v[b])) for name, v in post.contributions.items()),
                       key=lambda kv: -abs(kv[1]))[:top]
        if moves:
            lines.append(f"Evidence t{ranked[0]} vs runner-up t{ranked[1]} (log-odds): " +
                         ", ".join(f"{n} {d:+.2f}" for n, d in moves))
    for k, hb in post.holders.items():
        if post.target_p.get(k, 0.0) > 0.05:
            hs = ", ".join((f"{'inside/under' if h.kind == 'in' else 'came back as'} "
                            f"t{h.holder}" if isinstance(h.holder, int) else str(h.holder))
                           + f" {h.p:.2f}" for h in hb.hypotheses[:3])
            how = [n for n in hb.log_evidence if n.startswith("particle set")]
            src = (f"{how[0]}, {int(hb.log_evidence[how[0]])} particles" if how
                   else "factored belief")
            lines.append(f"Containment: t{k} unseen since frame {hb.since}: {hs} [{src}]")
    return "\n".join(lines)
