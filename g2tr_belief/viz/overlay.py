"""The overlay video of a run: what the belief held at every frame, drawn over the video.

Each output frame is the video frame (or a grey canvas when there is no video) with

* every track's box and id (solid while seen), in a colour of its own;
* every hidden object as a *badge* (a disc in the object's colour, its id and the mass) on each
  object that may carry it, so the badge travels with the cup that covers the ball; a dashed box at
  the object's last place while "still there, unseen" keeps mass;
* a side panel with the instruction, the target posterior as one bar per candidate answer (the
  belief of the log's prefix at the latest checkpoint) and the containment edges
  (``t2 ball -> in t4 cup 0.82``);
* a strip under the frame with the event-time posterior over the whole video, each model's answer
  as a tick, and a cursor at the current frame;
* at the end, the answer's (MAP) box highlighted, held for ``hold_s`` seconds.

Videos are written as H.264 MP4 through PyAV (:class:`~g2tr_belief.viz.video.Mp4Writer`): one
file that browsers and players both open; OpenCV's ``mp4v`` when PyAV is not installed.
"""

from __future__ import annotations

import os
from collections.abc import Callable, Iterator, Sequence
from dataclasses import dataclass
from pathlib import Path

import cv2
import numpy as np
from numpy.typing import NDArray

from ..containment import GONE, IN_PLACE
from ..history import TrackView
from ..likelihoods import Cards
from .timeline import FrameState, Timeline, event_prob
from .video import Codec, Mp4Writer, OverlayError

__all__ = ["OverlayStyle", "OverlayRenderer", "write_overlay", "track_color", "object_color",
           "track_name", "OverlayError"]

U8 = NDArray[np.uint8]
FONT = cv2.FONT_HERSHEY_SIMPLEX

#: distinct BGR colours for track ids (cycled)
PALETTE: tuple[tuple[int, int, int], ...] = (
    (230, 160, 30), (60, 200, 60), (200, 80, 220), (40, 170, 250), (250, 90, 90),
    (0, 215, 255), (180, 120, 60), (120, 220, 200), (90, 90, 240), (200, 200, 60),
)
#: BGR of colour words (objects' own colours, for badges)
COLOR_WORDS: dict[str, tuple[int, int, int]] = {
    "red": (40, 40, 220), "green": (60, 170, 60), "blue": (210, 110, 30), "yellow": (0, 220, 250),
    "orange": (0, 140, 255), "purple": (160, 60, 140), "pink": (180, 130, 250),
    "white": (245, 245, 245), "black": (30, 30, 30), "gray": (150, 150, 150),
    "grey": (150, 150, 150), "brown": (40, 80, 140), "cyan": (220, 220, 0),
}
ANSWER_BGR = (40, 255, 40)


@dataclass(frozen=True, slots=True)
class OverlayStyle:
    """Layout (px) and timing (s) of the overlay."""

    panel_w: int = 300
    strip_h: int = 72
    hold_s: float = 1.5  # the last frame, answer highlighted, is held this long
    title_s: float = 0.8  # a title card before each query when several are chained
    font_scale: float = 0.42
    badge_r: int = 9
    min_mass: float = 0.05  # hypotheses under this are not drawn
    max_bars: int = 5


def track_color(track_id: int) -> tuple[int, int, int]:
    """The BGR colour of a track id."""
    return PALETTE[int(track_id) % len(PALETTE)]


def object_color(tv: TrackView | None, fallback: tuple[int, int, int]) -> tuple[int, int, int]:
    """The BGR colour of the object's most named colour word, else ``fallback``."""
    if tv is None or not tv.colors:
        return fallback
    word = max(tv.colors.items(), key=lambda kv: kv[1])[0]
    return COLOR_WORDS.get(word, fallback)


def track_name(tv: TrackView | None, track_id: int) -> str:
    """``"t2 ball"`` (id and most probable class word), ``"t2"`` when the class is unknown."""
    cls = None if tv is None else tv.top_class
    return f"t{track_id}" if not cls or cls == "object" else f"t{track_id} {cls}"


def _text(img: U8, s: str, org: tuple[int, int], scale: float, color: tuple[int, int, int],
          bg: tuple[int, int, int] | None = None, thick: int = 1) -> int:
    """Draw ``s`` with its baseline-left at ``org``; returns the text width (px)."""
    (w, h), base = cv2.getTextSize(s, FONT, scale, thick)
    x, y = int(org[0]), int(org[1])
    if bg is not None:
        cv2.rectangle(img, (x - 2, y - h - 3), (x + w + 2, y + base), bg, -1)
    cv2.putText(img, s, (x, y), FONT, scale, color, thick, cv2.LINE_AA)
    return w


def _dashed_rect(img: U8, b: NDArray[np.float64], color: tuple[int, int, int], dash: int = 6,
                 thick: int = 1) -> None:
    x1, y1, x2, y2 = (int(round(v)) for v in b)
    for (ax, ay), (bx, by) in (((x1, y1), (x2, y1)), ((x2, y1), (x2, y2)),
                               ((x2, y2), (x1, y2)), ((x1, y2), (x1, y1))):
        n = max(int(np.hypot(bx - ax, by - ay) // dash), 1)
        for i in range(0, n, 2):
            p = (int(ax + (bx - ax) * i / n), int(ay + (by - ay) * i / n))
            q = (int(ax + (bx - ax) * min(i + 1, n) / n), int(ay + (by - ay) * min(i + 1, n) / n))
            cv2.line(img, p, q, color, thick, cv2.LINE_AA)


def _wrap(s: str, width_px: int, scale: float) -> list[str]:
    words, lines, cur = s.split(), [], ""
    for w in words:
        t = (cur + " " + w).strip()
        if cv2.getTextSize(t, FONT, scale, 1)[0][0] > width_px and cur:
            lines.append(cur)
            cur = w
        else:
            cur = t
    if cur:
        lines.append(cur)
    return lines


class OverlayRenderer:
    """Draws the overlay frames of one :class:`Timeline`.

    Parameters
    ----------
    timeline : what the belief held over time (:func:`~g2tr_belief.viz.timeline.replay`).
    style : layout and timing.
    cards : noise cards, for the event-time answers' likelihood when the query names no event.
    label : a prefix for the panel's title (``"Q1"``).
    """

    def __init__(self, timeline: Timeline, style: OverlayStyle | None = None,
                 cards: Cards | None = None, label: str = "") -> None:
        self.tl = timeline
        self.style = style or OverlayStyle()
        self.label = label
        self.vw, self.vh = timeline.size
        self.event_p, self.event_what = event_prob(timeline, cards)
        self._strip = self._draw_strip_base()

    @property
    def size(self) -> tuple[int, int]:
        """(width, height) px of an output frame."""
        return self.vw + self.style.panel_w, self.vh + self.style.strip_h

    def name(self, track_id: int) -> str:
        return track_name(self.tl.tracks.get(track_id), track_id)

    # ----------------------------------------------------------------- frame
    def frame(self, f: int, image: U8 | None = None, *, final: bool = False) -> U8:
        """The overlay of frame ``f`` (``(H, W, 3)`` BGR uint8); ``final`` highlights the answer.

        ``image`` is the video frame (``(vh, vw, 3)`` BGR); a grey canvas when ``None``.
        """
        W, H = self.size
        out = np.full((H, W, 3), 24, dtype=np.uint8)
        if image is not None:
            if image.shape[:2] != (self.vh, self.vw):
                image = np.asarray(cv2.resize(image, (self.vw, self.vh)), dtype=np.uint8)
            out[:self.vh, :self.vw] = image
        else:
            out[:self.vh, :self.vw] = 110
        view = out[:self.vh, :self.vw]
        state = self.tl.state_at(f)
        if state is not None:
            self._draw_tracks(view, state)
        if final:
            self._draw_answer(view)
        if state is not None:
            self._draw_badges(view, state)
        self._draw_panel(out[:, self.vw:], f, state, final)
        self._draw_strip(out[self.vh:, :], f)
        return out

    def _draw_tracks(self, img: U8, st: FrameState) -> None:
        s = self.style
        hidden = set(st.holders)
        for k, box in st.tracks.items():
            if k in hidden or k not in st.current:
                continue
            col = track_color(k)
            x1, y1, x2, y2 = (int(round(v)) for v in box)
            if st.seen.get(k, False):
                cv2.rectangle(img, (x1, y1), (x2, y2), col, 2, cv2.LINE_AA)
            else:  # coasting between detections
                _dashed_rect(img, box, col, thick=2)
            _text(img, self.name(k), (x1 + 1, max(y1 - 4, 12)), s.font_scale, (255, 255, 255),
                  bg=col)

    def _draw_badges(self, img: U8, st: FrameState) -> None:
        """Hidden objects on whatever may carry them, stacked per carrier."""
        s = self.style
        hidden = set(st.holders)
        stack: dict[int, int] = {}
        for j in sorted(hidden):
            tv = self.tl.tracks.get(j)
            fill = object_color(tv, track_color(j))
            hb = st.holders[j]
            carriers = st.carriers(j)
            for c, q in sorted(carriers.items(), key=lambda kv: -kv[1]):
                if q < s.min_mass or c == GONE:
                    continue
                if c == j:  # still in its place, unseen
                    box = st.tracks.get(j)
                    if box is None:
                        continue
                    _dashed_rect(img, box, fill, thick=2)
                    bx, by = int(box[0]), int(box[3]) + 14
                    _text(img, f"{self.name(j)}? in place {q:.0%}", (bx, min(by, self.vh - 4)),
                          s.font_scale, (255, 255, 255), bg=(60, 60, 60))
                    continue
                hbox = st.tracks.get(int(c))
                if hbox is None or int(c) not in st.current:
                    continue
                n = stack.get(int(c), 0)
                stack[int(c)] = n + 1
                cx = int(hbox[2]) - s.badge_r - 3
                cy = int(hbox[1]) + s.badge_r + 3 + n * (2 * s.badge_r + 4)
                # edge to the carrier's centre: the containment edge on the image
                mx, my = int((hbox[0] + hbox[2]) / 2), int((hbox[1] + hbox[3]) / 2)
                cv2.line(img, (cx, cy), (mx, my), fill, 2, cv2.LINE_AA)
                cv2.circle(img, (mx, my), 3, fill, -1, cv2.LINE_AA)
                cv2.circle(img, (cx, cy), s.badge_r + 2, (20, 20, 20), -1, cv2.LINE_AA)
                cv2.circle(img, (cx, cy), s.badge_r, fill, -1, cv2.LINE_AA)
                direct = hb.p(int(c)) >= q - 1e-9
                lab = f"{self.name(j)} {q:.0%}" if direct else \
                    f"{self.name(j)} (nested) {q:.0%}"
                tw = cv2.getTextSize(lab, FONT, s.font_scale, 1)[0][0]
                tx = cx + s.badge_r + 5
                if tx + tw > self.vw - 2:
                    tx = cx - s.badge_r - 5 - tw
                _text(img, lab, (tx, cy + 5), s.font_scale, (255, 255, 255), bg=(20, 20, 20))

    def _draw_answer(self, img: U8) -> None:
        post = self.tl.final
        if not post.candidates:
            return
        c = post.candidates[0]
        txt = f"ANSWER {self._cand_name(c.id, c.carrier)}  p={c.p:.2f}"
        if c.box is None:
            _text(img, txt + " (left the view)", (10, 24), 0.6, (0, 0, 0), bg=ANSWER_BGR, thick=2)
            return
        x1, y1, x2, y2 = (int(round(v)) for v in c.box)
        cv2.rectangle(img, (x1 - 3, y1 - 3), (x2 + 3, y2 + 3), (255, 255, 255), 6, cv2.LINE_AA)
        cv2.rectangle(img, (x1 - 3, y1 - 3), (x2 + 3, y2 + 3), ANSWER_BGR, 3, cv2.LINE_AA)
        tw = cv2.getTextSize(txt, FONT, 0.55, 2)[0][0]
        tx = min(max(x1 - 3, 4), self.vw - tw - 6)
        ty = y2 + 24 if y2 + 24 < self.vh - 4 else max(y1 - 10, 18)
        _text(img, txt, (tx, ty), 0.55, (0, 0, 0), bg=ANSWER_BGR, thick=2)

    def _cand_name(self, cid: str, carrier: str | None) -> str:
        k = int(cid[1:]) if cid[1:].isdigit() else None
        base = self.name(k) if k is not None else cid
        if carrier is None:
            return base + " (gone)"
        if carrier != cid:
            kc = int(carrier[1:]) if carrier[1:].isdigit() else None
            return f"{base} in {self.name(kc) if kc is not None else carrier}"
        return base

    # ----------------------------------------------------------------- panel
    def _draw_panel(self, pan: U8, f: int, st: FrameState | None, final: bool) -> None:
        s = self.style
        pw = pan.shape[1]
        pan[:] = (36, 36, 36)
        y = 20
        title = (self.label + ": " if self.label else "") + repr(self.tl.query.instruction)
        for line in _wrap(title, pw - 16, 0.48)[:3]:
            _text(pan, line, (8, y), 0.48, (255, 255, 255))
            y += 18
        _text(pan, f"frame {f} / {self.tl.n_frames - 1}   {f / self.tl.fps:5.1f} s", (8, y),
              s.font_scale, (190, 190, 190))
        y += 24
        post = self.tl.final if final else self.tl.posterior_at(f)
        head = "Answer (whole video)" if final else "Target posterior (log up to " + (
            f"frame {self.tl.checkpoints[0]})" if post is None else
            f"frame {self._cp_frame(f)})")
        _text(pan, head, (8, y), s.font_scale, (255, 255, 255))
        y += 8
        bar_w = pw - 16
        cands = [] if post is None else [c for c in post.candidates if c.p >= 0.005][:s.max_bars]
        if not cands:
            y += 16
            _text(pan, "no candidate yet", (8, y), s.font_scale, (160, 160, 160))
            y += 8
        for c in cands:
            y += 6
            k = int(c.id[1:]) if c.id[1:].isdigit() else 0
            cv2.rectangle(pan, (8, y), (8 + bar_w, y + 16), (70, 70, 70), -1)
            cv2.rectangle(pan, (8, y), (8 + int(round(bar_w * c.p)), y + 16), track_color(k), -1)
            _text(pan, f"{self._cand_name(c.id, c.carrier)}  {c.p:.2f}", (12, y + 12),
                  s.font_scale, (255, 255, 255))
            y += 18
        y += 22
        _text(pan, "Containment (unseen objects)", (8, y), s.font_scale, (255, 255, 255))
        y += 18
        rows = 0
        if st is not None:
            for j in sorted(st.holders):
                hyps = [h for h in st.holders[j].hypotheses if h.p >= s.min_mass]
                for h in hyps:
                    if y > pan.shape[0] - s.strip_h - 8:
                        break
                    if isinstance(h.holder, int):
                        what = ("in " if h.kind == "in" else "came back as ") + self.name(h.holder)
                        col = track_color(h.holder)
                    else:
                        what = {IN_PLACE: "in its place", GONE: "out of view"}.get(h.holder,
                                                                                  str(h.holder))
                        col = (120, 120, 120)
                    tv = self.tl.tracks.get(j)
                    cv2.circle(pan, (14, y - 4), 5, object_color(tv, track_color(j)), -1,
                               cv2.LINE_AA)
                    cv2.line(pan, (22, y - 4), (34, y - 4), col, 2, cv2.LINE_AA)
                    cv2.circle(pan, (36, y - 4), 3, col, -1, cv2.LINE_AA)
                    _text(pan, f"{self.name(j)} -> {what}  {h.p:.2f}", (44, y), s.font_scale,
                          (225, 225, 225))
                    y += 16
                    rows += 1
        if rows == 0:
            _text(pan, "every object in view", (8, y), s.font_scale, (160, 160, 160))

    def _cp_frame(self, f: int) -> int:
        cps = np.asarray(self.tl.checkpoints)
        i = int(np.searchsorted(cps, f, side="right")) - 1
        return int(cps[max(i, 0)])

    # ----------------------------------------------------------------- strip
    def _x_of(self, frame: float) -> int:
        W = self.size[0]
        return int(round(10 + (W - 20) * frame / max(self.tl.n_frames - 1, 1)))

    def _draw_strip_base(self) -> U8:
        s = self.style
        W = self.vw + s.panel_w
        h = s.strip_h
        img = np.full((h, W, 3), 16, dtype=np.uint8)
        top, bot = 16, h - 16
        p = self.event_p
        peak = float(p.max()) if len(p) and p.max() > 0 else 1.0
        pts = np.array([[self._x_of(i), int(round(bot - (bot - top) * v / peak))]
                        for i, v in enumerate(p)], dtype=np.int32)
        if len(pts):
            poly = np.vstack([[[pts[0, 0], bot]], pts, [[pts[-1, 0], bot]]]).astype(np.int32)
            cv2.fillPoly(img, [poly], (90, 60, 30))
            cv2.polylines(img, [pts], False, (250, 180, 80), 1, cv2.LINE_AA)
        cv2.line(img, (10, bot), (W - 10, bot), (120, 120, 120), 1)
        sec = int(self.tl.n_frames / self.tl.fps)
        step = 1 if sec <= 20 else 5
        for t in range(0, sec + 1, step):
            x = self._x_of(t * self.tl.fps)
            cv2.line(img, (x, bot), (x, bot + 3), (150, 150, 150), 1)
            _text(img, f"{t}", (x - 4, h - 3), 0.35, (150, 150, 150))
        for r in self.tl.answers:
            x = self._x_of(r.seconds * self.tl.fps)
            cv2.line(img, (x, top - 4), (x, bot), (60, 60, 240), 2)
            _text(img, f"{r.source} {r.seconds:g}s", (x + 3, top + 6), 0.35, (140, 140, 255))
        if self.tl.final.event_seconds is not None:
            x = self._x_of(self.tl.final.event_seconds * self.tl.fps)
            cv2.drawMarker(img, (x, top - 2), (80, 220, 250), cv2.MARKER_TRIANGLE_DOWN, 10, 2)
        _text(img, self.event_what, (W - 10 - cv2.getTextSize(self.event_what, FONT, 0.38, 1)[0][0],
                                     12), 0.38, (200, 200, 200))
        return img

    def _draw_strip(self, area: U8, f: int) -> None:
        area[:] = self._strip
        x = self._x_of(f)
        cv2.line(area, (x, 2), (x, area.shape[0] - 14), (255, 255, 255), 2)

    # ----------------------------------------------------------------- sequence
    def title_card(self, text: str) -> U8:
        W, H = self.size
        img = np.full((H, W, 3), 30, dtype=np.uint8)
        y = H // 2 - 20
        for line in _wrap(text, W - 80, 0.8):
            w = cv2.getTextSize(line, FONT, 0.8, 2)[0][0]
            _text(img, line, ((W - w) // 2, y), 0.8, (255, 255, 255), thick=2)
            y += 34
        return img

    def frames(self, video_path: str | os.PathLike[str] | None) -> Iterator[U8]:
        """Every overlay frame in order, then the held final frame (answer highlighted)."""
        cap = None
        if video_path is not None:
            cap = cv2.VideoCapture(str(video_path))
            if not cap.isOpened():
                raise OverlayError(f"{video_path}: cannot open the video")
        last_img: U8 | None = None
        try:
            for f in range(self.tl.n_frames):
                img = None
                if cap is not None:
                    ok, got = cap.read()
                    img = np.asarray(got, dtype=np.uint8) if ok else last_img
                last_img = img
                yield self.frame(f, img, final=False)
        finally:
            if cap is not None:
                cap.release()
        fin = self.frame(self.tl.n_frames - 1, last_img, final=True)
        for _ in range(max(1, int(round(self.style.hold_s * self.tl.fps)))):
            yield fin


@dataclass(frozen=True, slots=True)
class OverlayResult:
    """What :func:`write_overlay` wrote: the file, the frame count, (width, height) px and the
    codec (``"h264"``, or ``"mp4v"`` without PyAV)."""

    paths: tuple[Path, ...]
    n_frames: int
    size: tuple[int, int]
    codec: str = "h264"

    @property
    def path(self) -> Path:
        return self.paths[0]


def write_overlay(path: str | os.PathLike[str], timelines: Sequence[Timeline],
                  video_path: str | os.PathLike[str] | None = None, *,
                  style: OverlayStyle | None = None, cards: Cards | None = None,
                  progress: Callable[[int, int], None] | None = None,
                  codec: Codec = "auto") -> OverlayResult:
    """Write the overlay of one or several queries on the same video, one after the other.

    Parameters
    ----------
    path : the ``.mp4`` to write.
    timelines : one per query; with several, each starts with a title card.
    video_path : the video the logs are about (a grey canvas when ``None``).
    progress : called as ``progress(done, total)`` per frame written.
    codec : ``"auto"`` (H.264 through PyAV when installed, else OpenCV's ``mp4v``), ``"h264"``
        or ``"mp4v"``; see :class:`~g2tr_belief.viz.video.Mp4Writer`.

    Raises
    ------
    OverlayError : when a video cannot be opened or written.
    ValueError : when ``timelines`` is empty or their videos differ in size or rate.
    """
    if not timelines:
        raise ValueError("timelines: expected at least one")
    st = style or OverlayStyle()
    first = timelines[0]
    for t in timelines[1:]:
        if t.size != first.size or t.fps != first.fps:
            raise ValueError(f"timelines: videos differ ({t.size} at {t.fps} fps vs "
                             f"{first.size} at {first.fps} fps)")
    renderers = [OverlayRenderer(t, st, cards, label=f"Q{i + 1}" if len(timelines) > 1 else "")
                 for i, t in enumerate(timelines)]
    W, H = renderers[0].size
    hold = max(1, int(round(st.hold_s * first.fps)))
    card = int(round(st.title_s * first.fps)) if len(timelines) > 1 else 0
    total = sum(t.n_frames + hold + card for t in timelines)
    done = 0
    with Mp4Writer(path, float(first.fps), (W, H), codec=codec) as w:
        for i, r in enumerate(renderers):
            frames: Iterator[U8] = r.frames(video_path)
            if card:
                img = r.title_card(f"Query {i + 1} of {len(renderers)}: "
                                   f"{r.tl.query.instruction!r}")
                frames = _chain([img] * card, frames)
            for img in frames:
                w.write(img)
                done += 1
                if progress is not None:
                    progress(done, total)
    return OverlayResult(paths=(Path(path),), n_frames=done, size=(W, H), codec=w.codec)


def _chain(first: Sequence[U8], rest: Iterator[U8]) -> Iterator[U8]:
    yield from first
    yield from rest
