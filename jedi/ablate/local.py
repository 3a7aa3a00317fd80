"""The local launcher: cells as `jedi fit` subprocesses, at most N at once, each pinned to one GPU when there are GPUs."""

from __future__ import annotations

import os
import shlex
import signal
import subprocess
import time
from collections import Counter
from datetime import datetime

from jedi.ablate.grid import Cell, cell_command, is_finished, resumes
from jedi.ablate.share import GpuShare
from jedi.ablate.table import DONE, FAILED, PENDING, RUNNING, GridDisplay, Status
from jedi.run.lock import wait_until_unlocked
from jedi.run.parent import child_env
from jedi.run.resources import omp_threads

POLL_S = 1.0
STOP_GRACE_S = 30.0  # a fit stopped by SIGTERM gets this long before SIGKILL
LOCK_WAIT_S = 120.0  # a cell's start waits this long for an earlier fit of it (a lost worker's, stopping) to exit
RETRIES = 3  # restarts of a cell whose fit was killed by a signal, as Ray's default max_retries (RayOptions)


def cell_threads(cpus: float, cells: int = 1) -> int:
    """Torch threads of each of `cells` fits sharing `cpus` cores: the launcher's `OMP_NUM_THREADS` where the user
    set it, else an equal share, at least one: oversubscribed cores slow every fit down (docs/ablate.md)."""
    return omp_threads() or max(1, int(cpus) // max(1, cells))


def cell_env(threads: int, extra: dict[str, str] | None = None) -> dict[str, str]:
    """This process's environment for a cell's fit: `OMP_NUM_THREADS` (which `jedi fit` honours) set to `threads`,
    then `extra` (a GPU, its memory share)."""
    return {**os.environ, "OMP_NUM_THREADS": str(threads), **(extra or {})}


def start_cell(cell: Cell, extra: list[str], env: dict[str, str]) -> subprocess.Popen:
    """Start the cell's `jedi fit` (resuming if it has a last.ckpt), its stdout and stderr appended to its fit.log.

    It first waits for the run directory's lock: the fit of a lost Ray worker gets SIGTERM (`jedi.run.parent`)
    and may still be stopping when the retry starts. A fit still holding it after that fails with a one-line error.
    """
    wait_until_unlocked(cell.run_dir, LOCK_WAIT_S)
    command = cell_command(cell, extra)
    with cell.log.open("a") as log:
        what = "resume" if resumes(cell) else "fresh start"
        log.write(f"== jedi ablate {datetime.now().isoformat(timespec='seconds')} on {os.uname().nodename}, {what}, "
                  f"OMP_NUM_THREADS={env['OMP_NUM_THREADS']}: {shlex.join(command)}\n")
        log.flush()
        return subprocess.Popen(command, stdin=subprocess.DEVNULL, stdout=log, stderr=subprocess.STDOUT,
                                env=child_env({**env, "PYTHONUNBUFFERED": "1"}),
                                start_new_session=True)


def signal_group(process: subprocess.Popen, sig: int) -> None:
    """Send `sig` to the fit's process group (the fit and its evaluation workers), if it is still there."""
    try:
        os.killpg(process.pid, sig)
    except ProcessLookupError:
        pass


def stop(processes: list[subprocess.Popen]) -> None:
    """SIGTERM the fits, SIGKILL those still there after the grace period (a fit's last.ckpt is at most an epoch old)."""
    for process in processes:
        signal_group(process, signal.SIGTERM)
    deadline = time.monotonic() + STOP_GRACE_S
    for process in processes:
        try:
            process.wait(max(0.0, deadline - time.monotonic()))
        except subprocess.TimeoutExpired:
            signal_group(process, signal.SIGKILL)
            process.wait()


def run_cells(cells: list[Cell], extra: list[str], env: dict[str, str]) -> dict[str, int]:
    """Run the cells' fits side by side in `env` to their ends: each cell's exit status by name (0 at once for a
    finished cell); stop the fits if interrupted."""
    processes = {cell.name: start_cell(cell, extra, env) for cell in cells if not is_finished(cell)}
    try:
        return {cell.name: processes[cell.name].wait() if cell.name in processes else 0 for cell in cells}
    finally:
        stop([process for process in processes.values() if process.poll() is None])


def run_cell(cell: Cell, extra: list[str], threads: int, share: dict[str, str] | None = None) -> int:
    """Run the cell's fit on `threads` torch threads (and its GPU `share`, `GpuShare.env`) to the end and return its
    exit status (0 at once if it already finished); stop it if interrupted."""
    return run_cells([cell], extra, cell_env(threads, share))[cell.name]


def finished_status(cell: Cell, returncode: int) -> Status:
    """Done when the fit exited 0 and wrote scores.json; failed with the reason otherwise."""
    if returncode == 0 and is_finished(cell):
        return Status(DONE)
    return Status(FAILED, f"exit {returncode}" if returncode else "exit 0 without scores.json")


def died(returncode: int) -> bool:
    """Whether the fit was killed by a signal (the OOM killer's SIGKILL, say) rather than exiting: a retry may finish it."""
    return returncode < 0


def plural(n: int, word: str) -> str:
    """`1 retry`, `2 retries`."""
    return f"{n} {word}" if n == 1 else f"{n} {word[:-1]}ies"


def after_retries(status: Status, retried: int) -> Status:
    """The cell's final status, saying how often it was retried: `done (after 1 retry)`, `failed (exit -9 after 3 retries)`."""
    if not retried:
        return status
    return Status(status.state, f"{status.detail + ' ' if status.detail else ''}after {plural(retried, 'retry')}")


def visible_gpus() -> list[str]:
    """The GPUs this process may use, as CUDA_VISIBLE_DEVICES entries for the cells."""
    visible = os.environ.get("CUDA_VISIBLE_DEVICES")
    if visible is not None:
        return [d.strip() for d in visible.split(",") if d.strip()]
    import torch

    return [str(i) for i in range(torch.cuda.device_count())]


def run_local(statuses: dict[Cell, Status], extra: list[str], display: GridDisplay, max_parallel: int | None,
              share: GpuShare | None = None, retries: int = RETRIES) -> None:
    """Run every pending cell, `max_parallel` at once (default: `share.cells_per_gpu` per GPU, or one), each on the
    least busy GPU with its part of the GPU's memory, each with an equal share of this process's cores as its torch
    threads. More cells at once than GPUs x cells-per-GPU put more cells on each GPU, each with a smaller share.
    A cell whose fit is killed by a signal is started again, up to `retries` times, resuming from its last.ckpt."""
    share = share or GpuShare()
    gpus = visible_gpus() if share.gpus is not False else []
    max_parallel = max_parallel or max(1, len(gpus) * share.cells_per_gpu)
    per_gpu = max(share.cells_per_gpu, -(-max_parallel // len(gpus))) if gpus else 1
    threads = cell_threads(len(os.sched_getaffinity(0)), max_parallel)
    queue = [cell for cell, status in statuses.items() if status.state == PENDING]
    running: dict[Cell, tuple[subprocess.Popen, str | None]] = {}
    retried: Counter[Cell] = Counter()
    try:
        while queue or running:
            while queue and len(running) < max_parallel:
                cell = queue.pop(0)
                busy = Counter(gpu for _, gpu in running.values())
                gpu = min(gpus, key=lambda g: busy[g]) if gpus else None
                pinned = {"CUDA_VISIBLE_DEVICES": gpu, **share.env(per_gpu)} if gpu is not None else share.env(1)
                env = cell_env(threads, pinned)
                running[cell] = (start_cell(cell, extra, env), gpu)
                where = [f"GPU {gpu}"] if gpu is not None else []
                again = [f"retry {retried[cell]}/{retries}"] if retried[cell] else []
                statuses[cell] = Status(RUNNING, ", ".join(where + again))
            for cell, (process, _) in list(running.items()):
                if process.poll() is None:
                    continue
                del running[cell]
                if died(process.returncode) and retried[cell] < retries and not is_finished(cell):
                    signal_group(process, signal.SIGKILL)  # its evaluation workers, which may hold the run's lock
                    retried[cell] += 1
                    queue.insert(0, cell)  # next into the freed slot; start_cell resumes it from last.ckpt if there is one
                    statuses[cell] = Status(PENDING, f"exit {process.returncode}, retry {retried[cell]}/{retries} next")
                else:
                    statuses[cell] = after_retries(finished_status(cell, process.returncode), retried[cell])
            display.refresh()
            if running:
                time.sleep(POLL_S)
    finally:
        stop([process for process, _ in running.values()])
        for cell in running:
            statuses[cell] = Status(FAILED, "interrupted")
