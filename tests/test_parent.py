"""A fit started by `jedi ablate` ends when the launcher dies, even by SIGKILL (`jedi.run.parent`, Linux only)."""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

from jedi.run.parent import IGNORE_ENV, PARENT_ENV

ROOT = Path(__file__).resolve().parents[1]
CHILD = "from jedi.run.parent import die_with_parent; import time; die_with_parent(); print('ready', flush=True); time.sleep(60)"
# The launcher: starts the child with child_env, prints its pid, then waits to be killed.
LAUNCHER = ("import os, subprocess, sys, time; from jedi.run.parent import child_env; "
            f"p = subprocess.Popen([sys.executable, '-c', {CHILD!r}], env=child_env(dict(os.environ))); "
            "print(p.pid, flush=True); time.sleep(60)")
pytestmark = pytest.mark.skipif(not sys.platform.startswith("linux"), reason="PR_SET_PDEATHSIG is Linux's")


def alive(pid: int) -> bool:
    """Whether process `pid` exists and is not a zombie."""
    try:
        return Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()[0] != "Z"
    except FileNotFoundError:
        return False


def test_the_child_gets_sigterm_when_its_launcher_is_killed():
    launcher = subprocess.Popen([sys.executable, "-c", LAUNCHER], cwd=ROOT, stdout=subprocess.PIPE, text=True)
    child = int(launcher.stdout.readline())
    time.sleep(2.0)  # the child has imported jedi.run.parent and asked for the signal
    assert alive(child)
    launcher.kill()
    launcher.wait()
    deadline = time.monotonic() + 10
    while alive(child) and time.monotonic() < deadline:
        time.sleep(0.1)
    assert not alive(child)


def test_a_child_whose_launcher_is_already_gone_ends_at_once():
    env = {**os.environ, PARENT_ENV: "1"}  # pid 1 is not this child's parent: the launcher died before the request
    done = subprocess.run([sys.executable, "-c", CHILD], cwd=ROOT, env=env, capture_output=True, text=True, timeout=30)
    assert done.returncode == -signal.SIGTERM and "ready" not in done.stdout


def test_without_the_variable_nothing_changes():
    env = {k: v for k, v in os.environ.items() if k != PARENT_ENV}
    code = CHILD.replace("time.sleep(60)", "pass")
    done = subprocess.run([sys.executable, "-c", code], cwd=ROOT, env=env, capture_output=True, text=True, timeout=30)
    assert done.returncode == 0 and done.stdout == "ready\n"


@pytest.mark.parametrize("ignored", ["SIGUSR2", ""])
def test_a_child_ignores_the_signals_its_launcher_names_and_only_those(ignored):
    """A fit in a Slurm job ignores SIGUSR2 (the job's own process requeues it); without the variable, USR2 kills."""
    code = ("import os, signal; from jedi.run.parent import ignore_signals; ignore_signals(); "
            "os.kill(os.getpid(), signal.SIGUSR2); print('survived', flush=True)")
    env = {**os.environ, IGNORE_ENV: ignored}
    done = subprocess.run([sys.executable, "-c", code], cwd=ROOT, env=env, capture_output=True, text=True, timeout=30)
    if ignored:
        assert done.returncode == 0 and done.stdout == "survived\n"
    else:
        assert done.returncode == -signal.SIGUSR2 and "survived" not in done.stdout
