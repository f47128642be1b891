"""A short readable account of a :class:`~g2tr_belief.posterior.Posterior`:
:func:`format_explanation`."""

from __future__ import annotations

from .posterior import Posterior

__all__ = ["format_explanation"]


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
    if post.event_seconds is not None:
        best = sorted(post.segment_p, key=lambda sp: -sp[1])[:2]
        ev = "; ".join(f"{s.kind} of t{s.track} at {s.start / post.fps:.1f}-"
                       f"{s.end / post.fps:.1f} s (p={m:.2f})" for s, m in best)
        lines.append(f"Event: most likely at {post.event_seconds:.1f} s; {ev}")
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
