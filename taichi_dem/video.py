"""Image files of rendered frames: PNG (Pillow) and H.264 MP4 (the ffmpeg of imageio-ffmpeg).

Both write what :class:`taichi_dem.render.FrameRenderer` draws (``(H, W, 3)`` uint8 arrays).
The video's ffmpeg runs in its own session (Ctrl-C reaches only our process, which finishes
the video) with its output captured: nothing of it reaches the terminal; a failure is one
:class:`VideoError` whose message carries ffmpeg's last line. :func:`is_complete` tells a
playable MP4 from one whose writing stopped (no index): a video that cannot be finalised is
removed by the run, with a warning.
"""

from __future__ import annotations

import os
import subprocess
import tempfile
from pathlib import Path
from types import TracebackType
from typing import Any, Self

import numpy as np
from PIL import Image


class VideoError(OSError):
    """Encoding the video failed (ffmpeg stopped, or its file is incomplete)."""


def is_complete(path: str | os.PathLike[str]) -> bool:
    """Whether an MP4 file is whole: its top-level boxes (ISO/IEC 14496-12: 32-bit size,
    4-byte type; size 1: a 64-bit size follows) tile the file exactly and include the
    index 'moov' and the media data 'mdat'. A file whose writing stopped (full disk, killed
    encoder) lacks the index or ends inside a box."""
    p = Path(path)
    try:
        size = p.stat().st_size
        seen = set()
        with p.open("rb") as fh:
            pos = 0
            while pos < size:
                fh.seek(pos)
                head = fh.read(16)
                if len(head) < 8:
                    return False
                n = int.from_bytes(head[:4], "big")
                kind = head[4:8]
                if n == 1:
                    if len(head) < 16:
                        return False
                    n = int.from_bytes(head[8:16], "big")
                elif n == 0:  # the box runs to the end of the file
                    n = size - pos
                if n < 8:
                    return False
                seen.add(kind)
                pos += n
        return pos == size and {b"moov", b"mdat"} <= seen
    except OSError:
        return False


def save_png(img: np.ndarray, path: str | os.PathLike[str], compress_level: int = 3) -> None:
    """Write an ``(H, W, 3)`` (or ``(H, W)``/``(H, W, 4)``) uint8 array to a PNG file.

    Parent directories are created if missing.

    Args:
        img: Image array, uint8.
        path: Output file path.
        compress_level: zlib level 0-9; 3 is about 1.5x faster than Pillow's 6, ~5% larger.
    """
    p = Path(path)
    p.parent.mkdir(parents=True, exist_ok=True)
    Image.fromarray(np.ascontiguousarray(img, dtype=np.uint8)).save(
        p, format="PNG", compress_level=compress_level
    )


class VideoWriter:
    """Append RGB frames to an H.264 MP4 (libx264, yuv420p) encoded by an ffmpeg process.

    The frame size is fixed by the first frame, rounded up to even numbers (yuv420p needs even
    sizes) by repeating the last row/column; later frames of another size are cropped or padded
    to it. Use as a context manager; if an exception escapes the ``with`` block the frames written
    so far are kept (the file is finalised, not deleted) and the exception propagates.
    :meth:`close` may be called more than once. Failures raise :class:`VideoError`.
    """

    def __init__(self, path: str | os.PathLike[str], fps: int = 30, quality: float = 8.0) -> None:
        """Prepare a writer; the ffmpeg process starts with the first frame.

        Args:
            path: Output ``.mp4`` path; parent directories are created if missing.
            fps: Frames per second.
            quality: 0 (worst) to 10 (best), imageio's scale: constant rate factor
                ``int((1 - quality / 10) * 51)`` of libx264.
        """
        self.path = Path(path)
        self.fps = int(fps)
        self.quality = float(quality)
        self.frames_written = 0
        self._proc: Any = None
        self._log: Any = None
        self._size: tuple[int, int] | None = None  # (H, W), even
        self._closed = False

    def __enter__(self) -> Self:
        """Return the writer itself."""
        return self

    def __exit__(
        self,
        exc_type: type[BaseException] | None,
        exc: BaseException | None,
        tb: TracebackType | None,
    ) -> None:
        """Finalise the file (also when an exception is propagating)."""
        try:
            self.close()
        except VideoError:
            if exc is None:
                raise

    def _fit(self, img: np.ndarray) -> np.ndarray:
        """Return ``img`` as contiguous uint8 RGB of the video size (crop or edge-pad)."""
        a = np.asarray(img)
        if a.ndim == 2:
            a = np.repeat(a[:, :, None], 3, axis=2)
        elif a.shape[2] == 4:
            a = a[:, :, :3]
        if a.dtype != np.uint8:
            a = np.clip(a, 0, 255).astype(np.uint8)
        if self._size is None:
            self._size = (a.shape[0] + a.shape[0] % 2, a.shape[1] + a.shape[1] % 2)
        th, tw = self._size
        a = a[:th, :tw]
        ph, pw = th - a.shape[0], tw - a.shape[1]
        if ph or pw:
            a = np.pad(a, ((0, ph), (0, pw), (0, 0)), mode="edge")
        return np.ascontiguousarray(a)

    def _start(self) -> None:
        import imageio_ffmpeg

        assert self._size is not None
        h, w = self._size
        self.path.parent.mkdir(parents=True, exist_ok=True)
        crf = int((1.0 - self.quality / 10.0) * 51)
        cmd = [
            imageio_ffmpeg.get_ffmpeg_exe(), "-y", "-loglevel", "error",
            "-f", "rawvideo", "-vcodec", "rawvideo", "-s", f"{w}x{h}", "-pix_fmt", "rgb24",
            "-r", str(self.fps), "-i", "-", "-an",
            "-vcodec", "libx264", "-pix_fmt", "yuv420p", "-crf", str(crf), str(self.path),
        ]  # fmt: skip
        self._log = tempfile.TemporaryFile()
        self._proc = subprocess.Popen(
            cmd,
            stdin=subprocess.PIPE,
            stdout=subprocess.DEVNULL,
            stderr=self._log,
            start_new_session=True,  # Ctrl-C and the terminal's hang-up reach only us
        )

    def _said(self) -> str:
        """ffmpeg's last line of output (its error), or ''."""
        if self._log is None:
            return ""
        try:
            self._log.seek(0)
            lines = [ln.strip() for ln in self._log.read().decode(errors="replace").splitlines()]
        except OSError:
            return ""
        lines = [ln for ln in lines if ln]
        return lines[-1] if lines else ""

    def _failed(self, what: str) -> VideoError:
        said = self._said()
        return VideoError(f"{what}{': ' + said if said else ''} ({self.path.name})")

    def append(self, img: np.ndarray) -> None:
        """Append one ``(H, W, 3)`` uint8 frame.

        Raises:
            RuntimeError: If the writer was closed.
            VideoError: If ffmpeg stopped.
        """
        if self._closed:
            raise RuntimeError(f"VideoWriter for {self.path} is closed")
        frame = self._fit(img)
        if self._proc is None:
            self._start()
        try:
            self._proc.stdin.write(frame.tobytes())
        except OSError:
            self._proc.wait()
            raise self._failed(f"ffmpeg stopped (exit code {self._proc.returncode})") from None
        self.frames_written += 1

    def close(self) -> None:
        """Finalise the MP4. Safe to call more than once; a writer with no frames writes no file.

        Raises VideoError when ffmpeg fails or leaves an incomplete file."""
        if self._closed:
            return
        self._closed = True
        proc, self._proc = self._proc, None
        if proc is None:
            return
        try:
            try:
                proc.stdin.close()
            except OSError:
                pass
            code = proc.wait()
            if code != 0:
                raise self._failed(f"ffmpeg failed (exit code {code})")
            if not is_complete(self.path):
                raise self._failed("ffmpeg left an incomplete file")
        finally:
            if self._log is not None:
                self._log.close()
