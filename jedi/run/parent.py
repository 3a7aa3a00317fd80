"""A `jedi` process started by `jedi ablate` ends when the launcher that started it dies, even by SIGKILL (Linux)."""

from __future__ import annotations

import ctypes
import os
import signal
import sys

PARENT_ENV = "JEDI_DIE_WITH_PARENT"  # the launcher's pid, set in the environment of the fits it starts
IGNORE_ENV = "JEDI_IGNORE_SIGNALS"  # signal names a launcher handles itself, e.g. SIGUSR2 in a Slurm job
PR_SET_PDEATHSIG = 1


def child_env(env: dict[str, str]) -> dict[str, str]:
    """`env` for a child `jedi` process that is to die with this one (`die_with_parent` reads it)."""
    return {**env, PARENT_ENV: str(os.getpid())}


def ignore_signals() -> None:
    """Ignore the signals a launcher named in `JEDI_IGNORE_SIGNALS` (comma-separated): Slurm signals every process of a
    job, and only the job's own process is to act on its preemption signal."""
    for name in filter(None, os.environ.pop(IGNORE_ENV, "").split(",")):
        signal.signal(getattr(signal, name.strip()), signal.SIG_IGN)


def die_with_parent() -> None:
    """If a launcher started this process (`child_env`), have Linux send it SIGTERM when that launcher dies.

    Run first thing in the child itself, not between fork and exec: `subprocess`'s `preexec_fn` is unsafe in a
    process with threads (the launcher's Ray client, its display). A launcher that died before the request is
    seen here as a changed parent pid, and this process ends the same way.
    """
    pid = os.environ.pop(PARENT_ENV, "")
    if not pid.isdigit() or not sys.platform.startswith("linux"):
        return
    ctypes.CDLL(None, use_errno=True).prctl(PR_SET_PDEATHSIG, signal.SIGTERM)
    if os.getppid() != int(pid):
        os.kill(os.getpid(), signal.SIGTERM)
