"""The Slurm launcher: the cells as one job array through submitit, K cells a job where K share a GPU; a job that is
preempted or reaches its time limit is requeued and its cells resume from their last.ckpt."""

from __future__ import annotations

import getpass
import math
import re
import shutil
import subprocess
import time
from dataclasses import dataclass, field
from pathlib import Path
from types import ModuleType
from typing import Any

from jedi.ablate.grid import Cell, GridError
from jedi.ablate.local import cell_env, finished_status, run_cells
from jedi.ablate.share import GpuShare
from jedi.ablate.table import FAILED, PENDING, RUNNING, GridDisplay, Status
from jedi.run.parent import IGNORE_ENV

POLL_S = 2.0
GONE_GRACE_S = 60.0  # a job that left the queue gets this long for its result file to appear (shared filesystems lag)
EXECUTORS = ("slurm", "local")  # local: submitit's LocalExecutor, the same job files run as processes on this machine
JOB_NAME = "jedi-ablate"
PREEMPTION_SIGNAL = "SIGUSR2"  # what Slurm sends before a timeout or preemption (`#SBATCH --signal`, set by submitit)
TIME = re.compile(r"(?:(\d+)-)?(\d+)(?::(\d+))?(?::(\d+))?")
MEM = re.compile(r"(\d+(?:\.\d+)?)\s*([KMGT]?)B?", re.IGNORECASE)
MEM_MB = {"K": 1 / 1024, "": 1, "M": 1, "G": 1024, "T": 1024 ** 2}  # Slurm's default unit is MB


@dataclass(frozen=True)
class SlurmOptions:
    """What each job asks Slurm for; a job runs `share.cells_per_gpu` cells, each with `cpus_per_cell` and `mem_mb`."""

    partition: str | None = None
    time_min: int = 24 * 60
    share: GpuShare = GpuShare()  # gpus None: 1 GPU a job where the partition's nodes have GPUs
    cpus_per_cell: int = 2
    mem_mb: int | None = None  # per cell; None: the partition's default
    sbatch: tuple[tuple[str, Any], ...] = ()  # extra #SBATCH options, parsed (`parse_sbatch`): (("account", "lab"),)
    max_requeues: int = 3  # time-outs a job may be requeued after (preemptions requeue without limit)
    executor: str = "slurm"
    folder: Path = field(default=Path("runs/ablate/.submitit"))


def import_submitit() -> ModuleType:
    """The submitit module, or a one-line GridError saying how to install it."""
    try:
        import submitit
    except ImportError:
        raise GridError('--launcher slurm needs submitit: pip install "jedi-mbrl[slurm]" (or pip install submitit)') from None
    return submitit


def parse_time(text: str) -> int:
    """Minutes from a Slurm time: `90`, `MM:SS`, `HH:MM:SS`, `D-HH`, `D-HH:MM`, `D-HH:MM:SS` (seconds rounded up)."""
    match = TIME.fullmatch(text.strip())
    if not match:
        raise GridError(f"--time {text!r}: expected minutes or a Slurm time like 12:00:00 or 2-00:00:00")
    days, a, b, c = match.groups()
    if days is not None:  # D-HH[:MM[:SS]]
        minutes = int(days) * 1440 + int(a) * 60 + int(b or 0) + math.ceil(int(c or 0) / 60)
    elif c is not None:  # HH:MM:SS
        minutes = int(a) * 60 + int(b) + math.ceil(int(c) / 60)
    else:  # MM or MM:SS
        minutes = int(a) + math.ceil(int(b or 0) / 60)
    if minutes < 1:
        raise GridError(f"--time {text!r}: must be at least a minute")
    return minutes


def parse_mem(text: str) -> int:
    """Megabytes from a Slurm memory size: `16G`, `16000M`, `16GB`, `16000` (MB)."""
    match = MEM.fullmatch(text.strip())
    if not match or float(match[1]) <= 0:
        raise GridError(f"--mem {text!r}: expected a size like 16G or 16000M")
    return math.ceil(float(match[1]) * MEM_MB[match[2].upper()])


def parse_sbatch(lines: tuple[str, ...]) -> dict[str, Any]:
    """Extra `#SBATCH` options (`--account=lab`, `--qos high`, `--exclusive`, a leading `#SBATCH` allowed) as
    submitit's `additional_parameters`."""
    parameters: dict[str, Any] = {}
    for line in lines:
        option = line.strip().removeprefix("#SBATCH").strip()
        name, sep, value = option.partition("=") if "=" in option else option.partition(" ")
        if not name.startswith("--") or len(name) < 3 or (sep and not value.strip()):
            raise GridError(f"--sbatch {line!r}: expected a long sbatch option like --account=lab or --exclusive")
        parameters[name[2:]] = value.strip() if sep else True
    return parameters


def partition_has_gpus(partition: str | None) -> bool:
    """Whether the partition's nodes (the default partition's, for None) have GPUs in their generic resources."""
    command = ["sinfo", "--noheader", "--format=%G"] + ([f"--partition={partition}"] if partition else [])
    out = subprocess.run(command, capture_output=True, text=True, timeout=60)
    return out.returncode == 0 and "gpu" in out.stdout


def fit_env(threads: int, share: dict[str, str]) -> dict[str, str]:
    """A fit's environment inside a job: without Slurm's and submitit's variables (a fit is one process on one device,
    not a Slurm task for Lightning to manage), ignoring the preemption signal that the job's own process acts on."""
    env = {k: v for k, v in cell_env(threads, share).items() if not k.startswith(("SLURM_", "SUBMITIT_"))}
    return env | {IGNORE_ENV: PREEMPTION_SIGNAL}


@dataclass(frozen=True)
class CellJob:
    """One Slurm job: its cells' fits side by side; submitit requeues it on a time-out or preemption (`checkpoint`)."""

    cells: tuple[Cell, ...]
    extra: tuple[str, ...]
    threads: int
    share: tuple[tuple[str, str], ...]  # GpuShare.env items

    def __call__(self) -> dict[str, int]:
        """Run (or resume) the cells' fits to their ends: each cell's exit status by name."""
        return run_cells(list(self.cells), list(self.extra), fit_env(self.threads, dict(self.share)))

    def checkpoint(self) -> Any:
        """The same job again: every fit resumes from its last.ckpt (written at each epoch's end)."""
        from submitit.helpers import DelayedSubmission

        return DelayedSubmission(self)


def make_executor(submitit: ModuleType, options: SlurmOptions, cells_per_job: int, gpus: bool) -> Any:
    """submitit's executor for the jobs: the job array's sbatch options, or the local executor."""
    cpus = options.cpus_per_cell * cells_per_job
    if options.executor == "local":
        executor = submitit.LocalExecutor(folder=options.folder)
        executor.update_parameters(timeout_min=options.time_min, cpus_per_task=cpus, gpus_per_node=int(gpus))
        return executor
    if not shutil.which("sbatch"):
        raise GridError("--launcher slurm: no sbatch on this machine's PATH (submit from a Slurm login node, "
                        "or try the job files here with --slurm-executor local)")
    executor = submitit.SlurmExecutor(folder=options.folder, max_num_timeout=options.max_requeues)
    parameters: dict[str, Any] = {"job_name": JOB_NAME, "time": options.time_min, "cpus_per_task": cpus,
                                  "ntasks_per_node": 1, "stderr_to_stdout": True}
    if options.partition:
        parameters["partition"] = options.partition
    if gpus:
        parameters["gpus_per_node"] = 1
    if options.mem_mb is not None:
        parameters["mem"] = f"{options.mem_mb * cells_per_job}M"
    if options.sbatch:
        parameters["additional_parameters"] = dict(options.sbatch)
    executor.update_parameters(**parameters)
    return executor


def queue_states(job_ids: list[str]) -> dict[str, tuple[str, int]] | None:
    """Each listed job's Slurm state (`PENDING`, `RUNNING`, ...) and restart count from squeue, None if squeue did not
    answer; jobs that left the queue are absent (squeue works without Slurm's accounting database, which sacct needs)."""
    out = subprocess.run(["squeue", "--noheader", "--array", f"--user={getpass.getuser()}",
                          "--Format=JobArrayID:64,State:24,RestartCnt:8"], capture_output=True, text=True, timeout=60)
    if out.returncode != 0:
        return None
    rows = [line.split() for line in out.stdout.splitlines()]
    states = {row[0]: (row[1], int(row[2]) if row[2].isdigit() else 0) for row in rows if len(row) == 3}
    return {job_id: states[job_id] for job_id in job_ids if job_id in states}


@dataclass
class Tracked:
    """A submitted job, its cells, and what the driver saw of it."""

    job: Any
    cells: tuple[Cell, ...]
    requeues: int = 0  # Slurm's restart count of the job
    gone_since: float | None = None  # when it was first missing from the queue without a result


def finish(tracked: Tracked, statuses: dict[Cell, Status]) -> None:
    """The statuses of a finished job's cells: from their exit statuses, or the job's error."""
    try:
        codes = tracked.job.result()
    except Exception as e:  # submitit raises the job's failure (a crash, `timed-out too many times`, a cancel)
        reason = str(e).strip().splitlines()
        detail = f"job {tracked.job.job_id}: {type(e).__name__}" + (f": {reason[-1][:80]}" if reason else "")
        for cell in tracked.cells:
            statuses[cell] = Status(FAILED, detail)
        return
    for cell in tracked.cells:
        statuses[cell] = finished_status(cell, codes.get(cell.name, 1))


def observe(tracked: Tracked, state: str, restarts: int, statuses: dict[Cell, Status]) -> None:
    """The cells' live states from their job's queue state and restart count."""
    tracked.requeues = max(tracked.requeues, restarts)
    running = state in ("RUNNING", "COMPLETING", "CONFIGURING")
    detail = f"job {tracked.job.job_id}" + ("" if running else f" {state.lower()}")
    if tracked.requeues:
        detail += f", requeued {tracked.requeues}x"
    for cell in tracked.cells:
        statuses[cell] = Status(RUNNING if running else PENDING, detail)


def local_states(jobs: list[Tracked]) -> dict[str, tuple[str, int]]:
    """The local executor's running jobs (a job process that ended without a result counts as gone from the queue)."""
    return {t.job.job_id: ("RUNNING", 0) for t in jobs if t.job.state == "RUNNING"}


def wait(jobs: list[Tracked], statuses: dict[Cell, Status], display: GridDisplay, slurm: bool) -> None:
    """Until every job has a result: the cells' live states, then their final ones; a job that left the queue
    without a result (killed outright, its node lost) fails its cells after `GONE_GRACE_S`."""
    while jobs:
        states = queue_states([t.job.job_id for t in jobs]) if slurm else local_states(jobs)
        for tracked in list(jobs):
            if tracked.job.paths.result_pickle.exists():  # not job.done(): without accounting, its sacct fails loudly
                finish(tracked, statuses)
                jobs.remove(tracked)
                continue
            if states is None:
                continue
            queued = states.get(tracked.job.job_id)
            if queued is None:
                tracked.gone_since = tracked.gone_since or time.monotonic()
                if time.monotonic() - tracked.gone_since > GONE_GRACE_S:
                    for cell in tracked.cells:
                        statuses[cell] = Status(FAILED, f"job {tracked.job.job_id} left the queue without a result, "
                                                        f"see {tracked.job.paths.stdout}")
                    jobs.remove(tracked)
                continue
            tracked.gone_since = None
            observe(tracked, *queued, statuses)
        display.refresh()
        if jobs:
            time.sleep(POLL_S)


def run_slurm(statuses: dict[Cell, Status], extra: list[str], display: GridDisplay, options: SlurmOptions) -> None:
    """Submit the pending cells as one job array (K cells a job) and follow it to the end; an interrupt cancels the
    unfinished jobs, whose fits stop (Slurm signals every process of a job)."""
    submitit = import_submitit()
    pending = [cell for cell, status in statuses.items() if status.state == PENDING]
    share = options.share
    k = share.cells_per_gpu
    slurm = options.executor == "slurm"
    gpus = share.gpus if share.gpus is not None else (partition_has_gpus(options.partition) if slurm else has_cuda())
    executor = make_executor(submitit, options, k, gpus)
    groups = [tuple(pending[i:i + k]) for i in range(0, len(pending), k)]
    env = tuple((share.env() if gpus else GpuShare(gpus=False).env()).items())
    with executor.batch():
        submitted = [(executor.submit(CellJob(group, tuple(extra), options.cpus_per_cell, env)), group) for group in groups]
    jobs = [Tracked(job, group) for job, group in submitted]
    for tracked in jobs:
        for cell in tracked.cells:
            statuses[cell] = Status(PENDING, f"job {tracked.job.job_id} submitted")
    display.refresh()
    try:
        wait(jobs, statuses, display, slurm)
    finally:
        for tracked in jobs:
            tracked.job.cancel(check=False)
            for cell in tracked.cells:
                statuses[cell] = Status(FAILED, "interrupted")


def has_cuda() -> bool:
    """Whether torch sees a CUDA device on this machine (the local executor's jobs run here)."""
    import torch

    return torch.cuda.is_available()
