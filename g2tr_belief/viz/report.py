"""Self-contained HTML pages: one per run, and an index of an experiment's runs.

A run page holds the overlay video (a relative link, or a data URI when it is small), and per
query the answer and its ``p``, the ``explain()`` text and the plots, embedded as base64 PNG data
URIs; the page needs no other file but the video and no network. The index page is a results
table that sorts on a click on any column header (numbers as numbers; ``index.html#sort=p:desc``
opens it sorted), failures marked and listed first with links to their run pages.
"""

from __future__ import annotations

import base64
import html
import json
import os
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path

__all__ = ["RunSection", "run_page", "index_page", "write_page", "png_data_uri"]

_CSS = """
body{font-family:system-ui,-apple-system,Segoe UI,Roboto,sans-serif;margin:24px;color:#222;
max-width:1100px}
h1{font-size:1.4em}h2{font-size:1.15em;margin-top:1.6em;border-bottom:1px solid #ddd}
.answer{font-size:1.1em;padding:8px 12px;background:#eef8ee;border-left:4px solid #3a3}
.answer.fail{background:#fbeeee;border-left-color:#c33}
pre{background:#f6f6f6;padding:10px;white-space:pre-wrap;font-size:.85em}
figure{margin:12px 0}figcaption{font-size:.85em;color:#555}
img.plot{max-width:100%;border:1px solid #eee}
video{max-width:100%;background:#000}
table{border-collapse:collapse;font-size:.9em}
th,td{padding:4px 8px;border-bottom:1px solid #ddd;text-align:left}
th{cursor:pointer;background:#f0f0f0;user-select:none}th:hover{background:#e4e4e4}
tr.fail td{background:#fdf0f0}
.meta td{border:none;padding:1px 8px 1px 0}
"""

_VIDEO_JS = """
document.querySelectorAll('video').forEach(function(v){
  v.addEventListener('loadeddata',function(){v.dataset.state='loaded';
    v.dataset.width=v.videoWidth;});
  v.addEventListener('error',function(){v.dataset.state='error';},true);
  var s=v.querySelector('source');
  if(s){s.addEventListener('error',function(){v.dataset.state='error';});}
});
"""

_SORT_JS = """
document.querySelectorAll('table.sortable').forEach(function(t){
  t.querySelectorAll('th').forEach(function(th,i){
    th.addEventListener('click',function(){
      var body=t.tBodies[0],rows=Array.prototype.slice.call(body.rows);
      var asc=th.dataset.dir!=='asc';
      t.querySelectorAll('th').forEach(function(h){delete h.dataset.dir;});
      th.dataset.dir=asc?'asc':'desc';
      rows.sort(function(a,b){
        var x=a.cells[i].dataset.v!==undefined?a.cells[i].dataset.v:a.cells[i].textContent;
        var y=b.cells[i].dataset.v!==undefined?b.cells[i].dataset.v:b.cells[i].textContent;
        var nx=parseFloat(x),ny=parseFloat(y);
        var c=(!isNaN(nx)&&!isNaN(ny))?nx-ny:String(x).localeCompare(String(y));
        return asc?c:-c;});
      rows.forEach(function(r){body.appendChild(r);});
    });
  });
  // a link like index.html#sort=p:desc opens the table sorted
  var m=/sort=([^:&]+)(?::(asc|desc))?/.exec(decodeURIComponent(location.hash));
  if(m){t.querySelectorAll('th').forEach(function(th){
    if(th.textContent===m[1]){th.click();if(m[2]==='desc'){th.click();}}});}
});
"""


def png_data_uri(png: bytes) -> str:
    """``data:image/png;base64,...`` of PNG bytes."""
    return "data:image/png;base64," + base64.b64encode(png).decode("ascii")


def _e(x: object) -> str:
    return html.escape(str(x), quote=True)


@dataclass(frozen=True, slots=True)
class RunSection:
    """One query of a run page.

    Attributes
    ----------
    instruction : what was asked.
    answer : the ``g2tr ground --json`` object (``frame``, ``box``, ``p``, ``candidates``,
        ``event_seconds``).
    explain : the belief's explanation text.
    plots : caption -> PNG bytes, in display order.
    verdict : evaluator's line (``"right: IoU 0.91 with cup_b"``), or ``None`` when not scored.
    correct : the evaluator's verdict, or ``None``.
    meta : extra key/value rows shown under the answer (models, method, seed).
    """

    instruction: str
    answer: Mapping[str, object]
    explain: str
    plots: Mapping[str, bytes] = field(default_factory=dict)
    verdict: str | None = None
    correct: bool | None = None
    meta: Mapping[str, object] = field(default_factory=dict)


def _answer_line(a: Mapping[str, object]) -> str:
    cands = a.get("candidates") or []
    top = cands[0] if isinstance(cands, list) and cands else None
    box = a.get("box")
    box_s = "no box (the object left the view)" if not isinstance(box, (list, tuple)) else \
        "[" + ", ".join(f"{float(v):.0f}" for v in box) + "]"
    who = ""
    if isinstance(top, Mapping):
        who = f"{top.get('id')}"
        if top.get("carrier") not in (None, top.get("id")):
            who += f", hidden in {top.get('carrier')}"
    ev = a.get("event_seconds")
    ev_s = "" if ev is None else f"; event at {float(ev):.1f} s"  # type: ignore[arg-type]
    return (f"Answer: <b>{_e(who)}</b> box {_e(box_s)} at frame {_e(a.get('frame'))}, "
            f"p = <b>{float(a.get('p', 0.0)):.2f}</b>{_e(ev_s)}")  # type: ignore[arg-type]


def run_page(title: str, sections: Sequence[RunSection], *, video: str | None = None,
             video_data: bytes | None = None, playable: bool = True,
             meta: Mapping[str, object] | None = None, index_link: str | None = None) -> str:
    """The HTML of one run.

    Parameters
    ----------
    title : page title.
    sections : one per query.
    video : relative URL of the overlay (``overlay.mp4``), played in the page and linked.
    video_data : the mp4 bytes, embedded as a data URI instead of ``video`` when given.
    playable : the video is H.264 (a browser plays it); otherwise (OpenCV's ``mp4v``, written
        without PyAV) the page only links it, for players outside the browser.
    meta : key/value rows about the whole run (scene, models, command).
    index_link : relative URL of the experiment's index page, for a back link.
    """
    out = ["<!DOCTYPE html><html lang='en'><head><meta charset='utf-8'>",
           f"<title>{_e(title)}</title><style>{_CSS}</style></head><body>"]
    if index_link:
        out.append(f"<p><a href='{_e(index_link)}'>&larr; all runs</a></p>")
    out.append(f"<h1>{_e(title)}</h1>")
    if meta:
        out.append("<table class='meta'>" + "".join(
            f"<tr><td><b>{_e(k)}</b></td><td>{_e(v)}</td></tr>" for k, v in meta.items())
            + "</table>")
    src = None
    if video_data is not None:
        src = "data:video/mp4;base64," + base64.b64encode(video_data).decode("ascii")
    elif video is not None:
        src = video
    if src is not None:
        out.append("<h2>Overlay</h2>")
        if playable:
            out.append(f"<video id='overlay' controls muted preload='auto'>"
                       f"<source src='{_e(src)}' type='video/mp4'></video>")
        if video is not None and video_data is None:
            note = "H.264" if playable else \
                "mp4v: install PyAV (pip install av) for a file browsers play"
            out.append(f"<p><a href='{_e(video)}'>{_e(Path(video).name)}</a> ({note})</p>")
    for i, s in enumerate(sections):
        out.append(f"<section class='query' id='q{i}'><h2>Query {i + 1}: "
                   f"{_e(repr(s.instruction))}</h2>")
        cls = "answer" + (" fail" if s.correct is False else "")
        out.append(f"<p class='{cls}'>{_answer_line(s.answer)}")
        if s.verdict:
            out.append(f"<br>Scored: {_e(s.verdict)}")
        out.append("</p>")
        if s.meta:
            out.append("<table class='meta'>" + "".join(
                f"<tr><td>{_e(k)}</td><td>{_e(v)}</td></tr>" for k, v in s.meta.items())
                + "</table>")
        out.append(f"<h3>Why</h3><pre class='explain'>{_e(s.explain)}</pre>")
        cands = s.answer.get("candidates") or []
        if isinstance(cands, list) and cands:
            out.append("<table class='candidates'><thead><tr><th>candidate</th><th>p</th>"
                       "<th>carrier</th><th>box</th></tr></thead><tbody>")
            for c in cands[:8]:
                box = c.get("box")
                bs = "-" if box is None else ", ".join(f"{float(v):.0f}" for v in box)
                out.append(f"<tr><td>{_e(c.get('id'))}</td><td>{float(c.get('p', 0)):.3f}</td>"
                           f"<td>{_e(c.get('carrier'))}</td><td>{_e(bs)}</td></tr>")
            out.append("</tbody></table>")
        for cap, png in s.plots.items():
            out.append(f"<figure><img class='plot' alt='{_e(cap)}' src='{png_data_uri(png)}'>"
                       f"<figcaption>{_e(cap)}</figcaption></figure>")
        out.append("</section>")
    out.append(f"<script>{_VIDEO_JS}</script></body></html>")
    return "\n".join(out)


def index_page(title: str, columns: Sequence[str], rows: Sequence[Mapping[str, object]], *,
               link_key: str = "report", correct_key: str = "correct",
               summary: Mapping[str, object] | None = None) -> str:
    """The HTML of an experiment's index: a sortable results table.

    Parameters
    ----------
    columns : row keys to show, in order; the first is linked to ``row[link_key]`` when set.
    rows : one mapping per run.
    correct_key : a row whose value there is ``False`` is a failure: marked, and listed first.
    summary : key/value lines above the table (accuracy per method, ...).
    """
    fails = [r for r in rows if r.get(correct_key) is False]
    out = ["<!DOCTYPE html><html lang='en'><head><meta charset='utf-8'>",
           f"<title>{_e(title)}</title><style>{_CSS}</style></head><body>",
           f"<h1>{_e(title)}</h1>"]
    scored = [r for r in rows if isinstance(r.get(correct_key), bool)]
    out.append(f"<p id='counts'>{len(rows)} runs, {len(scored)} scored, "
               f"{len(fails)} failures.</p>")
    if summary:
        out.append("<table class='meta'>" + "".join(
            f"<tr><td><b>{_e(k)}</b></td><td>{_e(v)}</td></tr>" for k, v in summary.items())
            + "</table>")
    if fails:
        out.append("<h2>Failures</h2><ul id='failures'>")
        for r in fails:
            name = r.get(columns[0]) if columns else "run"
            link = r.get(link_key)
            out.append(f"<li><a href='{_e(link)}'>{_e(name)}</a></li>" if link else
                       f"<li>{_e(name)}</li>")
        out.append("</ul>")
    out.append("<h2>Runs</h2><table class='sortable' id='results'><thead><tr>" +
               "".join(f"<th>{_e(c)}</th>" for c in columns) + "</tr></thead><tbody>")
    for r in sorted(rows, key=lambda r: r.get(correct_key) is not False):
        cls = " class='fail'" if r.get(correct_key) is False else ""
        cells = []
        for i, c in enumerate(columns):
            v = r.get(c)
            if isinstance(v, float):
                txt, dv = f"{v:.3f}", repr(v)
            elif isinstance(v, bool):
                txt, dv = ("yes" if v else "no"), str(int(v))
            elif v is None:
                txt, dv = "", ""
            elif isinstance(v, (list, tuple)):
                txt, dv = " ".join(str(x) for x in v), " ".join(str(x) for x in v)
            else:
                txt, dv = str(v), str(v)
            body = _e(txt)
            if i == 0 and r.get(link_key):
                body = f"<a href='{_e(r.get(link_key))}'>{body}</a>"
            cells.append(f"<td data-v='{_e(dv)}'>{body}</td>")
        out.append(f"<tr{cls}>" + "".join(cells) + "</tr>")
    out.append("</tbody></table>")
    out.append("<script type='application/json' id='rows'>" +
               json.dumps([{c: r.get(c) for c in columns} for r in rows], default=str)
               .replace("</", "<\\/") + "</script>")
    out.append(f"<script>{_SORT_JS}</script></body></html>")
    return "\n".join(out)


def write_page(path: str | os.PathLike[str], text: str) -> Path:
    """Write an HTML page atomically (temporary file, then rename)."""
    p = Path(path)
    p.parent.mkdir(parents=True, exist_ok=True)
    tmp = p.with_name(p.name + ".tmp")
    tmp.write_text(text, encoding="utf-8")
    os.replace(tmp, p)
    return p
