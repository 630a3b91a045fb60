"""The output folder of a run: one owner at a time, and what may be cleaned before it starts.

Every command that writes, deletes or rewrites outputs takes the folder's lock first
(:class:`FolderLock`: ``.lock``, an exclusive ``flock`` the system releases when the process
dies) and only then cleans or writes (:func:`prepare_folder`); a second command is refused
with nothing of the first changed.

What a folder may hold when a run starts:

- nothing (or it does not exist): used as it is;
- ``resume``: the run of that folder, continued from its last checkpoint;
- ``overwrite``: anything; only what a run writes (:data:`OWNED_DIRS`, :data:`OWNED`) is
  removed, the user's own files stay;
- the scene's default folder (no ``--out``): the outputs of an earlier run of the same scene
  that completed (or that the guard stopped) are replaced, with one line saying so; an
  unfinished run (interrupted, failed writing, killed: its checkpoints are a restart point),
  another scene's outputs or files a run does not write are refused;
- anything else is refused, naming ``--overwrite`` and ``--resume``.
"""

from __future__ import annotations

import errno
import fcntl
import json
import os
import shutil
from pathlib import Path
from typing import Any

#: folders a run writes in its output folder (removed by overwrite, nothing else is)
OWNED_DIRS = ("frames", "vtk", "checkpoints")
#: files a run writes there
OWNED = (
    "*.mp4",
    "state_final.npz",
    "state_last_good.npz",
    "timeseries.csv",
    "summary.json",
    "particles.pvd",
    "contacts.pvd",
    "potential.png",
    "waveform.png",
    "fates.csv",
    "development.csv",
    "development.png",
)
#: hidden files of a run (the lock, the space reserve, temporary files of atomic writes)
HIDDEN = (".lock", ".reserve", ".*.tmp", ".*.tmp.png", ".write_test.*")


class FolderError(ValueError):
    """The output folder cannot be used (one line naming the path and what to do)."""


class FolderLock:
    """An exclusive lock on a folder (created if missing) for as long as it is held.

    what: who holds such folders, for the refusal ('run', 'sweep'); key: how the folder was
    given, for the messages (--out, --resume, out).
    """

    def __init__(self, out: Path | str, what: str = "run", key: str = "--out") -> None:
        self.folder = Path(out)
        self.path = self.folder / ".lock"
        self.what, self.key = what, key
        self.fh: Any = None

    def _refuse(self, other: str) -> FolderError:
        return FolderError(
            f"{self.key} {str(self.folder)!r} is in use by another {self.what} (pid {other}); "
            "wait for it or use another folder"
        )

    def __enter__(self) -> FolderLock:
        if self.folder.exists() and not self.folder.is_dir():
            raise FolderError(
                f"{self.key} {str(self.folder)!r} is a file, not a folder; give a folder path"
            )
        try:
            self.folder.mkdir(parents=True, exist_ok=True)
        except OSError as exc:
            raise FolderError(
                f"{self.key} {str(self.folder)!r} cannot be made ({exc.strerror}); give a "
                "writable folder"
            ) from None
        for _ in range(10):
            try:
                fh = open(self.path, "a+")
            except OSError as exc:
                raise FolderError(
                    f"{self.key} {str(self.folder)!r} cannot be written ({exc.strerror}); give a "
                    "writable folder"
                ) from None
            try:
                fcntl.flock(fh, fcntl.LOCK_EX | fcntl.LOCK_NB)
            except OSError as exc:
                fh.seek(0)
                other = fh.read().strip() or "?"
                fh.close()
                if exc.errno not in (errno.EAGAIN, errno.EACCES):
                    raise
                raise self._refuse(other) from None
            # the holder before us may have removed the file between our open and our lock:
            # then we hold a lock on a file nobody else can see; take the current one
            try:
                same = os.fstat(fh.fileno()).st_ino == os.stat(self.path).st_ino
            except FileNotFoundError:
                same = False
            if same:
                break
            fh.close()
        else:  # pragma: no cover - ten holders in a row released the folder under us
            raise self._refuse("?")
        self.fh = fh
        fh.seek(0)
        fh.truncate()
        fh.write(str(os.getpid()))
        fh.flush()
        return self

    def __exit__(self, *exc: Any) -> None:
        if self.fh is None:
            return
        try:
            self.path.unlink()
        except OSError:
            pass
        self.fh.close()
        self.fh = None


def _owned(p: Path) -> bool:
    """Whether a top-level entry of an output folder is something a run writes."""
    if p.name in OWNED_DIRS:
        return p.is_dir() and not p.is_symlink()
    return p.is_file() and any(p.match(pat) for pat in (*OWNED, *HIDDEN))


def _listing(names: list[str]) -> str:
    names = sorted(names)
    return ", ".join(names[:4]) + (", ..." if len(names) > 4 else "")


def _remove_owned(out: Path) -> list[str]:
    """Remove what a run writes in out; the names removed."""
    gone = []
    for p in sorted(out.iterdir()):
        if p.name == ".lock" or not _owned(p):
            continue
        if p.is_dir():
            shutil.rmtree(p)
        else:
            p.unlink()
        gone.append(p.name)
    return gone


def previous_run(out: Path) -> dict[str, Any] | None:
    """The summary.json of the run in out (None: none, or unreadable)."""
    try:
        data = json.loads((out / "summary.json").read_text())
    except (OSError, ValueError):
        return None
    return data if isinstance(data, dict) else None


def prepare_folder(
    out: Path,
    overwrite: bool = False,
    resume: bool = False,
    default_for: str | None = None,
    key: str = "--out",
    dry: bool = False,
) -> str | None:
    """Check (and for overwrite or a default folder, clean) the output folder; call it with
    the folder's lock held. default_for: the scene name when out is that scene's default
    folder (no --out given). dry: only check (raise what a real call would), change nothing.
    Returns a line for the user when earlier outputs were (or would be) replaced.
    """
    if out.exists() and not out.is_dir():
        raise FolderError(f"{key} {str(out)!r} is a file, not a folder; give a folder path")
    note = None
    if out.is_dir() and not resume:
        present = [p for p in out.iterdir() if p.name != ".lock"]
        visible = [p.name for p in present if not p.name.startswith(".")]
        if overwrite:
            if not dry:
                _remove_owned(out)
        elif visible:
            if default_for is None:
                raise FolderError(
                    f"{key} {str(out)!r} is not empty ({_listing(visible)}); use another "
                    "folder, --overwrite (removes only what a run writes) or --resume "
                    "(continues its last checkpoint)"
                )
            note = _replace_default(out, present, default_for, key, dry)
        elif not dry:
            _remove_owned(out)  # stray temporary files of an earlier run
    if dry:
        return note
    try:
        out.mkdir(parents=True, exist_ok=True)
        probe = out / f".write_test.{os.getpid()}"
        probe.write_bytes(b"")
        probe.unlink()
    except OSError as exc:
        raise FolderError(
            f"{key} {str(out)!r} cannot be written ({exc.strerror}); give a writable folder"
        ) from None
    frames = out / "frames"
    if frames.exists() and not frames.is_dir():
        raise FolderError(
            f"{key} {str(out)!r} holds a file named 'frames' where the frames folder goes; "
            "move it or use another folder"
        )
    return note


def _replace_default(out: Path, present: list[Path], name: str, key: str, dry: bool) -> str:
    """Replace an earlier completed run of scene `name` in its default folder (see the
    module docstring); the line that says so."""
    where = str(out)
    other = [p.name for p in present if not _owned(p) and not p.name.startswith(".")]
    if other:
        raise FolderError(
            f"the default folder {where!r} holds files a run does not write "
            f"({_listing(other)}); move them, give --out for another folder, or --overwrite "
            "(removes only what a run writes)"
        )
    prev = previous_run(out)
    status = prev.get("status") if prev else None
    if prev is not None and prev.get("scene") not in (None, name):
        raise FolderError(
            f"the default folder {where!r} holds the outputs of scene {prev.get('scene')!r}, "
            f"not {name!r}; give --out for another folder or --overwrite to replace them"
        )
    # a completed run, or one the guard stopped (resuming it stops again), is replaced; one a
    # signal, a failed write or a kill interrupted is a restart point and is kept
    if status != "completed" and not str(status).startswith("stopped"):
        has_checkpoint = any((out / "checkpoints").glob("checkpoint_*.npz"))
        if has_checkpoint or prev is not None:
            what = f"its status is {status!r}" if status else "it has no summary"
            raise FolderError(
                f"the default folder {where!r} holds an unfinished run ({what}); "
                f"--resume {where} continues it, --overwrite replaces it, --out DIR runs "
                "elsewhere"
            )
    steps = f", {prev['steps']} steps" if prev and "steps" in prev else ""
    status = status or "no summary"
    if not dry:
        _remove_owned(out)
    return (
        f"{where}: replacing the outputs of the previous run of {name} ({status}{steps}); "
        "give --out DIR to keep a run's outputs"
    )


class SpaceReserve:
    """Space held on the output folder's file system (a file of zeros, ``.reserve``) while a
    run writes, released just before its last files (the final or last-good state and the
    summary) are written: when the disk fills, those still fit.

    bytes_: what to hold. Raises OSError (ENOSPC) when the space is not there at the start."""

    def __init__(self, out: Path, bytes_: int) -> None:
        self.path = out / ".reserve"
        self.bytes = int(bytes_)
        chunk = b"\0" * (1 << 20)
        try:
            with self.path.open("wb") as fh:
                left = self.bytes
                while left > 0:
                    fh.write(chunk[: min(left, len(chunk))])
                    left -= len(chunk)
                fh.flush()
                os.fsync(fh.fileno())
        except OSError:
            self.release()
            raise

    def release(self) -> None:
        try:
            self.path.unlink()
        except OSError:
            pass


def reserve_bytes(particles: int) -> int:
    """What the last files of a run of n particles need: state_last_good.npz (six float64
    and two int32 arrays, about 56 B per particle), fates.csv (about 100 B per toner) and
    summary.json, with 512 KiB to spare."""
    return particles * (56 + 100) + (512 << 10)
