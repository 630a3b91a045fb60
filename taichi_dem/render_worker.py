"""The frame renderer run beside the stepping loop: numpy and Pillow only (no Taichi)."""

from __future__ import annotations

import os
import queue
from pathlib import Path
from typing import Any

from .workers import detach

#: prefix of a line on the error queue that is a warning (the run goes on)
WARNING = "warning: "


def render_worker(jobs: Any, errors: Any, own_process: bool, setup: dict[str, Any]) -> None:
    """Render worker (:func:`taichi_dem.workers.start`): draw, save and encode frames until
    told to stop (None)."""
    if own_process:
        detach()
    from .render import FrameRenderer, VideoWriter, save_png

    renderer = FrameRenderer(setup["view"])
    video = VideoWriter(setup["video"], fps=setup["fps"]) if setup["video"] else None
    failed = False
    if video is not None and setup.get("video_prefix"):
        _copy_prefix(video, setup["video_prefix"], errors)
    parent = setup["parent_pid"] if own_process else os.getppid()
    while True:
        try:
            job = jobs.get(timeout=1.0)
        except queue.Empty:
            if os.getppid() != parent:  # the run was killed: finalise the video and leave
                break
            continue
        if job is None:
            break
        if failed:
            continue
        index, x, y, lines, bar = job
        path = Path(setup["png_dir"]) / f"frame_{index:05d}.png" if setup["png_dir"] else None
        try:
            img = renderer.render(
                x, y, setup["radius"], setup["colour"], lines, bar, setup["legend"]
            )
            if path is not None:
                # to a temporary name, then renamed: a failed write (disk full) leaves no
                # partial frame and frees its space for the summary
                tmp = path.with_name(f".{path.name}.tmp")
                try:
                    save_png(img, tmp, 1)
                    os.replace(tmp, path)
                finally:
                    if tmp.exists():
                        tmp.unlink()
            if video is not None:
                video.append(img)
        except Exception as exc:  # reported to the main process, which stops the run
            errors.put(f"frame {index} ({path or setup['video']}): {_describe(exc)}")
            failed = True
    if video is not None:
        _finalise(video, errors, failed, bool(setup["png_dir"]))
    errors.put("done")


def _finalise(video: Any, errors: Any, failed: bool, png: bool) -> None:
    """Finalise the video; one that cannot be is removed, never left unplayable (a warning
    says so; the error stops the run unless an earlier one did)."""
    from .video import is_complete

    try:
        video.close()
        return
    except Exception as exc:
        if not failed:
            errors.put(f"finalising {video.path}: {_describe(exc)}")
        why = _describe(exc)
    if video.path.exists() and not is_complete(video.path):
        video.path.unlink()
        rest = "the PNG frames in frames/ are kept" if png else "this run has no video"
        errors.put(f"{WARNING}{video.path.name} removed: it could not be finalised ({why}); {rest}")


def _copy_prefix(video: Any, prefix: dict[str, Any], errors: Any) -> None:
    """Start a resumed run's video with the frames of the earlier video it keeps (decoded in
    order; the earlier file is removed after). A video that cannot be read is a warning: the
    new one then starts at the checkpoint."""
    import imageio.v2 as iio

    path = Path(prefix["path"])
    wanted = set(prefix["frames"])
    copied = 0
    try:
        reader = iio.get_reader(path, format="FFMPEG")  # type: ignore[arg-type]
        try:
            for k, frame in enumerate(reader):
                if k in wanted:
                    video.append(frame)
                    copied += 1
                if k >= max(wanted, default=-1):
                    break
        finally:
            reader.close()
    except Exception as exc:
        errors.put(
            f"{WARNING}{video.path.name}: the earlier video could not be read "
            f"({_describe(exc)}); this one starts at frame {prefix['until']}"
        )
    else:
        if copied < len(wanted):
            errors.put(
                f"{WARNING}{video.path.name}: the earlier video held {copied} of the "
                f"{len(wanted)} frames before the checkpoint"
            )
    path.unlink(missing_ok=True)


def _describe(exc: BaseException) -> str:
    if isinstance(exc, OSError) and exc.strerror:
        return f"{exc.strerror} (errno {exc.errno})"
    if isinstance(exc, OSError):
        return str(exc)
    return f"{type(exc).__name__}: {exc}"
