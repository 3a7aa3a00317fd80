"""One `jedi fit` per run directory: an exclusive lock on `<run>/.lock`, released when the process ends, even by SIGKILL."""

from __future__ import annotations

import fcntl
import os
import time
from pathlib import Path
from typing import IO

LOCK_FILE = ".lock"
POLL_S = 0.5


class RunLockedError(RuntimeError):
    """Another process holds the run directory's lock."""


def holder(run_dir: Path) -> str:
    """The pid written into the lock by the process holding it ('' when unknown)."""
    try:
        return (run_dir / LOCK_FILE).read_text().strip()
    except OSError:
        return ""


def try_lock(run_dir: Path) -> IO[str] | None:
    """The open, exclusively locked lock file of `run_dir` (created if needed), or None if another process holds it."""
    run_dir.mkdir(parents=True, exist_ok=True)
    handle = (run_dir / LOCK_FILE).open("a+")
    try:
        fcntl.flock(handle, fcntl.LOCK_EX | fcntl.LOCK_NB)
    except BlockingIOError:
        handle.close()
        return None
    return handle


def lock_run(run_dir: Path) -> IO[str]:
    """Lock `run_dir` for this process (keep the returned file open) or raise a one-line RunLockedError."""
    handle = try_lock(run_dir)
    if handle is None:
        pid = holder(run_dir)
        raise RunLockedError(f"another jedi fit{f' (pid {pid})' if pid else ''} is running in {run_dir}; stop it, or "
                             "give this run its own --trainer.default_root_dir")
    handle.truncate(0)
    handle.write(f"{os.getpid()}\n")
    handle.flush()
    return handle


def wait_until_unlocked(run_dir: Path, timeout_s: float) -> bool:
    """Wait up to `timeout_s` for no process to hold `run_dir`'s lock (e.g. a lost worker's fit still stopping)."""
    deadline = time.monotonic() + timeout_s
    while True:
        handle = try_lock(run_dir)
        if handle is not None:
            handle.close()  # closing releases the lock
            return True
        if time.monotonic() >= deadline:
            return False
        time.sleep(POLL_S)
