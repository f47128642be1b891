"""Render a scene to a folder (CONTRACT.md §2): ``video.mp4``, ``truth.json`` and ``scene.json``.

The camera looks straight down at the table and is orthographic: a free object's silhouette
spans its box (to half a pixel), with no perspective and no shadows outside the box. Each frame
is the static table (drawn once), the objects not hidden, in drawing order, pour streams, and the
arms and hands on top. Then, all from the script's ``seed``: a mild lighting drift (global gain
within +-4 % and a faint colour tint, both slowly varying), Gaussian sensor noise (sigma 2.5 grey
levels, windows of one pre-drawn noise field shifted per frame), and the lossy ``mp4v`` codec
(MPEG-4 part 2, OpenCV's default bit rate) as compression. A per-frame JPEG round trip at a
seeded quality (80-92) exists in :class:`_Painter` (``jpeg=True``) but is off: it halves the
rendering speed and adds little beyond the codec's own blocking.

A harsher camera can be asked for with :class:`Camera` (``render(..., camera=Camera(...))``): extra
sensor noise, defocus blur and a stronger, faster lighting change, all seeded by the scene's seed
and the frame index. It is off by default, so renders without it are unchanged.
"""

from __future__ import annotations

import json
import math
import shutil
from dataclasses import dataclass
from pathlib import Path
from typing import Any, cast

import cv2
import numpy as np
from numpy.typing import NDArray

from .appearance import draw_hands, silhouette, sprite, sprite_kind, table_texture
from .script import Script, load_script
from .world import World, simulate

__all__ = ["render", "cli_render", "render_frames", "truth_dict", "TRUTH_FORMAT", "Camera"]

TRUTH_FORMAT = "g2tr-truth/1"
NOISE_SIGMA = 2.5  # grey levels


@dataclass(frozen=True, slots=True)
class Camera:
    """A harsher camera than the default one, applied after the default lighting and noise.

    Attributes
    ----------
    noise_sigma : float
        Extra Gaussian sensor noise, grey levels (drawn afresh every frame).
    blur_sigma : float
        Gaussian defocus blur, px (0: none).
    gain : float
        Amplitude of an extra global brightness change, a fraction (0.2: +-20 %), varying as a
        sine of period ``gain_period_s``.
    gain_period_s : float
        Period of that change, s.
    """

    noise_sigma: float = 0.0
    blur_sigma: float = 0.0
    gain: float = 0.0
    gain_period_s: float = 4.0

    def __post_init__(self) -> None:
        for name in ("noise_sigma", "blur_sigma", "gain"):
            if getattr(self, name) < 0:
                raise ValueError(f"Camera.{name}: must be >= 0")
        if self.gain >= 1.0:
            raise ValueError("Camera.gain: must be < 1")
        if self.gain_period_s <= 0:
            raise ValueError("Camera.gain_period_s: must be > 0")

    def apply(self, frame: NDArray[np.uint8], f: int, fps: float, seed: int
              ) -> NDArray[np.uint8]:
        """Frame ``f`` (BGR uint8) through this camera; deterministic in (``seed``, ``f``)."""
        out = frame
        if self.blur_sigma > 0:
            out = cast("NDArray[np.uint8]", cv2.GaussianBlur(out, (0, 0), self.blur_sigma))
        if self.gain > 0:
            g = 1.0 + self.gain * math.sin(2 * math.pi * (f / fps) / self.gain_period_s)
            out = cast("NDArray[np.uint8]", cv2.multiply(out, (g, g, g, 0.0)))
        if self.noise_sigma > 0:
            rng = np.random.default_rng([int(seed) & 0x7FFFFFFF, int(f), 7])
            n = rng.normal(0.0, self.noise_sigma, out.shape)
            out = np.clip(out.astype(np.float64) + n, 0, 255).astype(np.uint8)
        return out


class _Painter:
    """Draws frames of one world; holds the static table and the per-scene randomness."""

    def __init__(self, world: World, *, noise: bool = True, jpeg: bool = False,
                 camera: Camera | None = None) -> None:
        sc = world.script
        self.world = world
        self.camera = camera
        self.W, self.H = sc.size
        rng = np.random.default_rng(sc.seed)
        self.table = table_texture(self.W, self.H, rng)
        self.noise = noise
        pad = 24
        field = rng.normal(0.0, NOISE_SIGMA, (self.H + pad, self.W + pad, 3))
        self.noise_pos = np.clip(field, 0, 255).astype(np.uint8)
        self.noise_neg = np.clip(-field, 0, 255).astype(np.uint8)
        self.pad = pad
        self.frame_rng = np.random.default_rng(rng.integers(2**63))
        self.gain_phase = rng.uniform(0, 2 * math.pi, 4)
        self.gain_period = rng.uniform(6.0, 14.0, 4)
        # JPEG round trip per frame: off by default (it halves the speed); mp4v compresses
        self.jpeg_quality = int(rng.integers(80, 93)) if jpeg else 100
        self.obj_seed = [int(v) for v in rng.integers(0, 2**31, len(sc.objects))]
        self.kinds = [sprite_kind(o.cls, o.shape) for o in sc.objects]

    def draw(self, f: int, *, clean: bool = False, skip: frozenset[str] = frozenset()
             ) -> NDArray[np.uint8]:
        """Frame ``f`` as BGR ``(H, W, 3)`` uint8. ``clean`` leaves out the lighting, noise and
        compression; ``skip`` leaves out objects (for tests that difference two renders)."""
        w = self.world
        sc = w.script
        frame = self.table.copy()
        order = np.argsort(w.order[f])
        for i in order:
            i = int(i)
            if w.order[f, i] < 0 or sc.objects[i].id in skip:
                continue
            o = sc.objects[i]
            b = w.boxes[f, i]
            x1, y1 = int(round(b[0])), int(round(b[1]))
            x2, y2 = max(int(round(b[2])), x1 + 1), max(int(round(b[3])), y1 + 1)
            bw, bh = x2 - x1, y2 - y1
            base_w, base_h = int(round(o.size[0])), int(round(o.size[1]))
            inv, fill = bool(w.inverted[f, i]), bool(w.filled[f, i])
            if (bw, bh) == (base_w, base_h):
                img, mask = sprite(o.cls, o.shape, o.color, bw, bh, inverted=inv, filled=fill,
                                   seed=self.obj_seed[i])
            else:
                src, _ = sprite(o.cls, o.shape, o.color, base_w, base_h, inverted=inv,
                                filled=fill, seed=self.obj_seed[i])
                img = cast("NDArray[np.uint8]",
                           cv2.resize(src, (bw, bh), interpolation=cv2.INTER_LINEAR))
                mask = silhouette(self.kinds[i], bw, bh)
            cx1, cy1 = max(x1, 0), max(y1, 0)
            cx2, cy2 = min(x2, self.W), min(y2, self.H)
            if cx2 <= cx1 or cy2 <= cy1:
                continue
            m = mask[cy1 - y1:cy2 - y1, cx1 - x1:cx2 - x1]
            region = frame[cy1:cy2, cx1:cx2]
            region[m] = img[cy1 - y1:cy2 - y1, cx1 - x1:cx2 - x1][m]
        for (ax, ay, bx, by) in w.streams[f]:
            cv2.line(frame, (int(ax), int(ay)), (int(bx), int(by)), (235, 205, 160), 4,
                     cv2.LINE_AA)
        draw_hands(frame, w.hands[f])
        if clean or not self.noise:
            return frame
        t = f / sc.fps
        g = [1.0 + 0.04 * math.sin(2 * math.pi * t / self.gain_period[0] + self.gain_phase[0])]
        tint = [0.012 * math.sin(2 * math.pi * t / self.gain_period[k] + self.gain_phase[k])
                for k in (1, 2, 3)]
        frame = cast("NDArray[np.uint8]",
                     cv2.multiply(frame, (g[0] + tint[0], g[0] + tint[1], g[0] + tint[2], 0.0)))
        dy, dx, ey, ex = (int(v) for v in self.frame_rng.integers(0, self.pad, 4))
        frame = cast("NDArray[np.uint8]",
                     cv2.add(frame, self.noise_pos[dy:dy + self.H, dx:dx + self.W]))
        frame = cast("NDArray[np.uint8]",
                     cv2.subtract(frame, self.noise_neg[ey:ey + self.H, ex:ex + self.W]))
        if self.camera is not None:
            frame = self.camera.apply(frame, f, sc.fps, sc.seed)
        if self.jpeg_quality < 100:
            ok, buf = cv2.imencode(".jpg", frame, [cv2.IMWRITE_JPEG_QUALITY, self.jpeg_quality])
            if ok:
                frame = cast("NDArray[np.uint8]", cv2.imdecode(buf, cv2.IMREAD_COLOR))
        return frame


def render_frames(script: Script | World | str | Path | dict[str, Any], frames: list[int] | None
                  = None, *, clean: bool = False, skip: frozenset[str] = frozenset(),
                  camera: Camera | None = None) -> list[NDArray[np.uint8]]:
    """Frames of a scene as BGR arrays, without writing a video (for tests and contact sheets).

    Parameters
    ----------
    script : a script, a simulated world, or what :func:`scenes.load_script` accepts.
    frames : frame indices (default: all).
    clean : leave out lighting drift, noise and compression.
    skip : object ids not to draw.
    camera : a harsher camera (:class:`Camera`); default none.
    """
    world = script if isinstance(script, World) else simulate(
        script if isinstance(script, Script) else load_script(script))
    painter = _Painter(world, camera=camera)
    idx = range(world.n_frames) if frames is None else frames
    return [painter.draw(int(f), clean=clean, skip=skip) for f in idx]


def _r(v: float, nd: int = 3) -> float:
    return round(float(v), nd)


def truth_dict(world: World) -> dict[str, Any]:
    """``truth.json`` as a dict (CONTRACT.md §2, plus optional keys: per object ``class``,
    ``color``, ``container``, ``hidden`` and ``visible_objects``; per frame ``hands``; per event
    ``start``/``end`` seconds and the hand's frames; per query ``answer_carrier``)."""
    sc = world.script
    F = world.n_frames
    objects: dict[str, Any] = {}
    for i, o in enumerate(sc.objects):
        objects[o.id] = {
            "class": o.cls, "color": o.color, "container": o.container,
            "boxes": [[_r(v) for v in world.boxes[f, i]] for f in range(F)],
            "visible": [_r(world.visible[f, i], 4) for f in range(F)],
            "carrier": [world.ids[int(world.carrier[f, i])] for f in range(F)],
            "hidden": [bool(world.hidden[f, i]) for f in range(F)],
            "visible_objects": [_r(world.visible_objects[f, i], 4) for f in range(F)],
        }
    events = []
    for e in world.events:
        d: dict[str, Any] = {"verb": e.verb, "object": e.object}
        if e.target is not None:
            d["target"] = e.target
        d.update(start_frame=e.start_frame, end_frame=e.end_frame, start=e.start, end=e.end,
                 hand_start_frame=e.hand_start_frame, hand_end_frame=e.hand_end_frame)
        events.append(d)
    queries = []
    for q in sc.queries:
        qd: dict[str, Any] = {"instruction": q.instruction, "answer": q.answer,
                              "answer_box": None, "tags": list(q.tags)}
        if q.answer is not None:
            qd["answer_box"] = [_r(v) for v in world.answer_box(q.answer, F - 1)]
            qd["answer_carrier"] = world.carrier_id(q.answer, F - 1)
        if q.answers:  # a plural request: every object it asks for, with its answer box
            qd["answers"] = list(q.answers)
            qd["answer_boxes"] = [[_r(v) for v in world.answer_box(a, F - 1)] for a in q.answers]
        queries.append(qd)
    hands = []
    W, H = sc.size
    for f in range(F):
        hs = []
        for h in world.hands[f]:
            x, y = h.center
            sx, sy = h.shoulder
            box = [max(0.0, min(x, sx) - 45), max(0.0, min(y, sy) - 45),
                   min(float(W), max(x, sx) + 45), min(float(H), max(y, sy) + 45)]
            hs.append({"side": h.side, "center": [_r(x), _r(y)], "box": [_r(v) for v in box]})
        hands.append(hs)
    return {"format": TRUTH_FORMAT, "scene": sc.name, "fps": sc.fps, "size": list(sc.size),
            "n_frames": F, "duration": sc.duration, "objects": objects, "events": events,
            "queries": queries, "hands": hands}


def render(script: Script | str | Path | dict[str, Any], out_dir: str | Path, *,
           camera: Camera | None = None) -> Path:
    """Render a scene folder.

    Parameters
    ----------
    script : a :class:`~scenes.script.Script`, a path to a ``*.scene.json``, or a script dict.
    out_dir : folder to write (created if missing).
    camera : a harsher camera (:class:`Camera`: noise, blur, lighting); default none.

    Returns
    -------
    pathlib.Path : ``out_dir``, holding ``video.mp4`` (``mp4v``, ``round(duration * fps)``
    frames), ``truth.json`` and ``scene.json``.

    Raises
    ------
    ScriptError : on a bad script.
    OSError : when the video cannot be written.
    """
    sc = script if isinstance(script, Script) else load_script(script)
    world = simulate(sc)
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    W, H = sc.size
    path = out / "video.mp4"
    writer = cv2.VideoWriter(str(path), cv2.VideoWriter.fourcc(*"mp4v"), float(sc.fps), (W, H))
    if not writer.isOpened():
        raise OSError(f"{path}: cannot open an mp4v video writer")
    painter = _Painter(world, camera=camera)
    try:
        for f in range(world.n_frames):
            writer.write(painter.draw(f))
    finally:
        writer.release()
    (out / "truth.json").write_text(json.dumps(truth_dict(world), separators=(",", ":")),
                                    encoding="utf-8")
    src = Path(sc.source)
    if src.is_file():
        shutil.copyfile(src, out / "scene.json")
    else:
        (out / "scene.json").write_text(json.dumps(sc.to_dict(), indent=2), encoding="utf-8")
    return out


def cli_render(scene_json: str, out_dir: str) -> None:
    """What ``g2tr render SCENE_JSON OUT_DIR`` calls. Raises :class:`ScriptError` on bad input."""
    render(scene_json, out_dir)
