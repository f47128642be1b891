"""Writing videos that play everywhere: H.264 in an MP4 through PyAV, one file for browsers and
players alike.

OpenCV's own writers here make ``mp4v`` (MPEG-4 part 2), which players open and browsers do not;
H.264 writing through OpenCV fails on these machines. PyAV (``av``, optional: the ``video`` extra)
carries libx264, so :class:`Mp4Writer` encodes H.264 (``yuv420p``, ``+faststart`` so that a
browser can start playing before the whole file is read). Without PyAV it falls back to OpenCV's
``mp4v`` and says so in :attr:`Mp4Writer.codec`, printing nothing.
"""

from __future__ import annotations

import os
from fractions import Fraction
from pathlib import Path
from types import TracebackType
from typing import Any, Literal

import cv2
import numpy as np
from numpy.typing import NDArray

__all__ = ["OverlayError", "Mp4Writer", "h264_available", "video_codec", "Codec"]

Codec = Literal["auto", "h264", "mp4v"]


class OverlayError(OSError):
    """A video that cannot be read or written: which file and why."""


def h264_available() -> bool:
    """Whether PyAV with an H.264 encoder (libx264) is installed."""
    try:
        import av
    except ImportError:
        return False
    return "libx264" in av.codecs_available


def video_codec(path: str | os.PathLike[str]) -> str | None:
    """The codec of a video file as a short lowercase name (``"h264"``, ``"mp4v"``), or None
    when it cannot be opened."""
    cap = cv2.VideoCapture(str(path))
    try:
        if not cap.isOpened():
            return None
        cc = int(cap.get(cv2.CAP_PROP_FOURCC))
    finally:
        cap.release()
    name = "".join(chr((cc >> (8 * i)) & 0xFF) for i in range(4)).strip("\x00").lower()
    if name in ("avc1", "h264", "x264"):
        return "h264"
    if name in ("mp4v", "fmp4", "xvid", "divx"):  # MPEG-4 part 2 under ffmpeg's names
        return "mp4v"
    return name or None


class Mp4Writer:
    """Frames in (BGR ``uint8`` ``(H, W, 3)``), an MP4 file out.

    Parameters
    ----------
    path : the ``.mp4`` to write (its folder is created).
    fps : frames per second.
    size : ``(width, height)`` px of every frame. H.264 in ``yuv420p`` needs even sides: an odd
        side is padded with one black row or column.
    codec : ``"h264"`` (PyAV; an :class:`OverlayError` without it), ``"mp4v"`` (OpenCV), or
        ``"auto"``: H.264 when PyAV is installed, else ``mp4v``.
    crf : H.264 quality, 0 (lossless) .. 51; 20 keeps the overlay's text sharp.

    Raises
    ------
    OverlayError : the file cannot be opened for writing, or H.264 was asked for without PyAV.
    """

    def __init__(self, path: str | os.PathLike[str], fps: float, size: tuple[int, int], *,
                 codec: Codec = "auto", crf: int = 20) -> None:
        self.path = Path(path)
        self.size = (int(size[0]), int(size[1]))
        if fps <= 0 or self.size[0] <= 0 or self.size[1] <= 0:
            raise ValueError(f"Mp4Writer: fields 'fps'/'size': need positive values, got {fps}, "
                             f"{size}")
        if codec not in ("auto", "h264", "mp4v"):
            raise ValueError(f"Mp4Writer: field 'codec': expected 'auto', 'h264' or 'mp4v', got "
                             f"{codec!r}")
        use_h264 = codec == "h264" or (codec == "auto" and h264_available())
        if codec == "h264" and not h264_available():
            raise OverlayError(f"{self.path}: H.264 needs PyAV with libx264: pip install "
                               "'g2tr-belief[video]' (or pip install av)")
        self.path.parent.mkdir(parents=True, exist_ok=True)
        self.codec = "h264" if use_h264 else "mp4v"
        self.n_frames = 0
        self._even = (self.size[0] + self.size[0] % 2, self.size[1] + self.size[1] % 2)
        self._cv: cv2.VideoWriter | None = None
        self._container: Any = None
        self._stream: Any = None
        if use_h264:
            import av

            try:
                self._container = av.open(str(self.path), mode="w", format="mp4",
                                          options={"movflags": "+faststart"})
            except OSError as e:
                raise OverlayError(f"{self.path}: cannot open for writing ({e})") from None
            st = self._container.add_stream("libx264",
                                             rate=Fraction(fps).limit_denominator(1001))
            st.width, st.height = self._even
            st.pix_fmt = "yuv420p"
            # a key frame every 2 s: a browser seeks (scrubs) without decoding from the start
            st.options = {"crf": str(int(crf)), "preset": "fast",
                          "g": str(max(1, int(round(2 * fps))))}
            self._stream = st
        else:
            w = cv2.VideoWriter(str(self.path), cv2.VideoWriter.fourcc(*"mp4v"), float(fps),
                                self.size)
            if not w.isOpened():
                raise OverlayError(f"{self.path}: cannot open an mp4v video writer")
            self._cv = w

    def write(self, img: NDArray[np.uint8]) -> None:
        """Append one BGR frame of the writer's size."""
        if img.shape[:2] != (self.size[1], self.size[0]):
            raise ValueError(f"Mp4Writer.write: frame {img.shape[1]}x{img.shape[0]} px, the "
                             f"video is {self.size[0]}x{self.size[1]}")
        if self._cv is not None:
            self._cv.write(img)
        else:
            import av

            if self._even != self.size:
                pad = np.zeros((self._even[1], self._even[0], 3), dtype=np.uint8)
                pad[:self.size[1], :self.size[0]] = img
                img = pad
            frame = av.VideoFrame.from_ndarray(np.ascontiguousarray(img), format="bgr24")
            for pkt in self._stream.encode(frame):
                self._container.mux(pkt)
        self.n_frames += 1

    def close(self) -> None:
        """Flush and close the file (idempotent)."""
        if self._cv is not None:
            self._cv.release()
            self._cv = None
        if self._container is not None:
            try:
                for pkt in self._stream.encode():
                    self._container.mux(pkt)
            finally:
                self._container.close()
                self._container = None

    def __enter__(self) -> Mp4Writer:
        return self

    def __exit__(self, et: type[BaseException] | None, ev: BaseException | None,
                 tb: TracebackType | None) -> None:
        self.close()
