"""The run-directory lock: one `jedi fit` per run, released when its process dies, even by SIGKILL."""

from __future__ import annotations

import signal
import threading
import time

import pytest

from jedi.run.lock import RunLockedError, holder, lock_run, wait_until_unlocked
from tests.helpers import hold_in_subprocess


def test_a_second_lock_on_a_locked_run_is_refused_naming_the_holder(tmp_path):
    handle = lock_run(tmp_path / "run")
    with pytest.raises(RunLockedError, match=r"another jedi fit \(pid \d+\) is running in .*/run; stop it"):
        lock_run(tmp_path / "run")
    handle.close()
    lock_run(tmp_path / "run").close()  # released: it locks again


def test_the_lock_of_a_killed_process_is_released_and_waiters_see_it(tmp_path):
    run = tmp_path / "run"
    process = hold_in_subprocess(run)
    assert holder(run) == str(process.pid)
    start = time.monotonic()
    assert not wait_until_unlocked(run, 1.0)
    assert time.monotonic() - start >= 1.0
    process.send_signal(signal.SIGKILL)
    process.wait()
    assert wait_until_unlocked(run, 10.0)
    lock_run(run).close()


def test_wait_until_unlocked_returns_as_soon_as_the_holder_exits(tmp_path):
    run = tmp_path / "run"
    process = hold_in_subprocess(run)
    timer = threading.Timer(1.0, process.terminate)  # the holder ends 1 s from now
    start = time.monotonic()
    timer.start()
    try:
        assert wait_until_unlocked(run, 60.0)
        assert 0.9 <= time.monotonic() - start < 30.0
    finally:
        timer.cancel()
        process.kill()
        process.wait()
