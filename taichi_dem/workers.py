"""Output workers: a function run beside the stepping loop, in a spawned process where this
process may start one, else (a daemonic process, such as a dask worker) in a thread.

Light on purpose (no numpy, no Taichi): a spawned worker imports this module first.
"""

from __future__ import annotations

import multiprocessing as mp
import os
import queue
import signal
import threading
from dataclasses import dataclass
from typing import Any


@dataclass
class Worker:
    """A started worker: its process or thread, its job queue (None without one), the queue
    its errors come back on (one line each), and whether it is a process."""

    handle: Any
    jobs: Any
    errors: Any
    own_process: bool

    def alive(self) -> bool:
        return bool(self.handle.is_alive())

    def error(self) -> str | None:
        """The next error line it reported (None: none)."""
        try:
            return str(self.errors.get_nowait())
        except queue.Empty:
            return None

    def stop(self, timeout_s: float) -> int:
        """Wait up to timeout_s for it to end (a process still running is terminated);
        returns its exit code (0 for a thread)."""
        self.handle.join(timeout=timeout_s)
        if self.own_process and self.handle.is_alive():
            self.handle.terminate()
            self.handle.join()
        return int(self.handle.exitcode or 0) if self.own_process else 0


def start(target: Any, args: tuple, jobs: int = 0) -> Worker:
    """Start ``target(jobs, errors, own_process, *args)``; ``jobs``: the size of a bounded job
    queue (0: none). The target calls :func:`detach` first when it runs in its own process."""
    own = not mp.current_process().daemon
    q_jobs: Any
    q_errors: Any
    if own:
        ctx = mp.get_context("spawn")
        q_jobs, q_errors = (ctx.Queue(maxsize=jobs) if jobs else None), ctx.Queue()
        make: Any = ctx.Process
    else:
        q_jobs, q_errors = (queue.Queue(maxsize=jobs) if jobs else None), queue.Queue()
        make = threading.Thread
    handle = make(target=target, args=(q_jobs, q_errors, own, *args), daemon=True)
    handle.start()
    return Worker(handle, q_jobs, q_errors, own)


def detach() -> None:
    """In a worker process: leave the terminal's process group and ignore SIGINT / SIGTERM,
    so that Ctrl-C and a batch scheduler's signal reach the main process, which finishes the
    outputs and then stops the worker."""
    try:
        os.setpgrp()
    except OSError:
        pass
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    signal.signal(signal.SIGTERM, signal.SIG_IGN)
