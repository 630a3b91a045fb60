"""Image files of rendered frames: PNG (Pillow) and H.264 MP4 (imageio's ffmpeg plugin).

Both write what :class:`taichi_dem.render.FrameRenderer` draws (``(H, W, 3)`` uint8 arrays).
"""

from __future__ import annotations

import os
from pathlib import Path
from types import TracebackType
from typing import Any, Self

import numpy as np
from PIL import Image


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
    """Append RGB frames to an H.264 MP4 (libx264, yuv420p) using imageio's ffmpeg plugin.

    The frame size is fixed by the first frame, rounded up to even numbers (yuv420p needs even
    sizes) by repeating the last row/column; later frames of another size are cropped or padded
    to it. Use as a context manager; if an exception escapes the ``with`` block the frames written
    so far are kept (the file is finalised, not deleted) and the exception propagates.
    :meth:`close` may be called more than once.
    """

    def __init__(self, path: str | os.PathLike[str], fps: int = 30, quality: float = 8.0) -> None:
        """Prepare a writer; the ffmpeg process starts with the first frame.

        Args:
            path: Output ``.mp4`` path; parent directories are created if missing.
            fps: Frames per second.
            quality: imageio quality, 0 (worst) to 10 (best).
        """
        self.path = Path(path)
        self.fps = int(fps)
        self.quality = float(quality)
        self.frames_written = 0
        self._writer: Any = None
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
        self.close()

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

    def append(self, img: np.ndarray) -> None:
        """Append one ``(H, W, 3)`` uint8 frame.

        Raises:
            RuntimeError: If the writer was closed.
        """
        if self._closed:
            raise RuntimeError(f"VideoWriter for {self.path} is closed")
        frame = self._fit(img)
        if self._writer is None:
            import imageio.v2 as iio

            self.path.parent.mkdir(parents=True, exist_ok=True)
            self._writer = iio.get_writer(
                str(self.path),
                format="FFMPEG",  # type: ignore[arg-type]
                mode="I",
                fps=self.fps,
                codec="libx264",
                pixelformat="yuv420p",
                quality=self.quality,
                macro_block_size=1,
                ffmpeg_log_level="error",
            )
        self._writer.append_data(frame)
        self.frames_written += 1

    def close(self) -> None:
        """Finalise the MP4. Safe to call more than once; a writer with no frames writes no file."""
        if self._closed:
            return
        self._closed = True
        writer, self._writer = self._writer, None
        if writer is not None:
            writer.close()
