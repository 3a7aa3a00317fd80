"""The Ray launcher: each cell a Ray task holding its GPU/CPU share, retried from its last checkpoint if its worker is lost."""

from __future__ import annotations

import os
import sys
from dataclasses import dataclass
from types import ModuleType

from jedi.ablate.grid import Cell, GridError
from jedi.ablate.local import cell_threads, finished_status, run_cell
from jedi.ablate.share import GpuShare
from jedi.ablate.table import FAILED, PENDING, RUNNING, GridDisplay, Status

POLL_S = 1.0
CANCEL_GRACE_S = 40.0  # a cancelled task stops its fit (SIGTERM, then SIGKILL after local.STOP_GRACE_S)
LOCAL_START_TRIES = 3  # Ray's raylet gives its agents 15 s to start, which a busy machine can miss (ray-project/ray#65983)


class RayStartError(RuntimeError):
    """A local Ray instance did not start."""


@dataclass(frozen=True)
class RayOptions:
    """Where the cells run and what each asks for: `address` None starts a local Ray instance."""

    address: str | None = None
    share: GpuShare = GpuShare()  # 1/K of a GPU per cell where the cluster has GPUs
    cpus_per_cell: float = 1.0
    max_retries: int = 3


def import_ray() -> ModuleType:
    """The ray module, or a one-line GridError saying how to install it."""
    try:
        import ray
    except ImportError:
        raise GridError('--launcher ray needs Ray: pip install "jedi-mbrl[ray]" (or pip install "ray>=2.9")') from None
    return ray


def connect(ray: ModuleType, address: str | None) -> None:
    """Join the cluster at `address`, or start a local Ray instance (no dashboard, no usage reporting)."""
    if address:
        ray.init(address=address, log_to_driver=False)
        return
    os.environ.setdefault("RAY_USAGE_STATS_ENABLED", "0")
    for attempt in range(1, LOCAL_START_TRIES + 1):
        try:
            ray.init(address="local", include_dashboard=False, log_to_driver=False)
            return
        except Exception as e:  # Ray raises a bare Exception when the node times out during startup
            ray.shutdown()
            if attempt == LOCAL_START_TRIES:
                raise RayStartError(f"no local Ray instance after {attempt} tries: {e}") from e
            print(f"jedi ablate: starting a local Ray instance failed ({e}); trying again", file=sys.stderr)


def log_size(cell: Cell) -> int:
    """The size of the cell's fit.log; its task has started once it grows."""
    try:
        return cell.log.stat().st_size
    except FileNotFoundError:
        return 0


def run_ray(statuses: dict[Cell, Status], extra: list[str], display: GridDisplay, options: RayOptions) -> None:
    """Run every pending cell as a Ray task; the task resumes from last.ckpt when it (or its retry) starts."""
    ray = import_ray()
    connect(ray, options.address)
    try:
        share = options.share
        has_gpus = share.gpus is not False and ray.cluster_resources().get("GPU", 0) > 0
        gpus = share.gpus_per_cell if has_gpus else 0
        env = share.env() if has_gpus else share.env(1)  # Ray sets each task's CUDA_VISIBLE_DEVICES
        task = ray.remote(num_gpus=gpus, num_cpus=options.cpus_per_cell, max_retries=options.max_retries)(run_cell)
        pending = [cell for cell, status in statuses.items() if status.state == PENDING]
        sizes = {cell: log_size(cell) for cell in pending}
        threads = cell_threads(options.cpus_per_cell)  # the task's CPUs (at least one thread)
        refs = {task.remote(cell, extra, threads, env): cell for cell in pending}
        try:
            wait(ray, refs, statuses, sizes, display)
        finally:
            cancel(ray, refs, statuses)
    finally:
        ray.shutdown()


def wait(ray: ModuleType, refs: dict, statuses: dict[Cell, Status], sizes: dict[Cell, int], display: GridDisplay) -> None:
    """Until every task has returned: mark started cells running (their fit.log grew) and finished ones done or failed."""
    while refs:
        ready, _ = ray.wait(list(refs), num_returns=len(refs), timeout=POLL_S)
        for ref in ready:
            cell = refs.pop(ref)
            try:
                statuses[cell] = finished_status(cell, ray.get(ref))
            except ray.exceptions.RayError as e:
                statuses[cell] = Status(FAILED, type(e).__name__)  # e.g. the worker was lost more than --max-retries times
        for cell in refs.values():
            if statuses[cell].state == PENDING and log_size(cell) > sizes[cell]:
                statuses[cell] = Status(RUNNING)
        display.refresh()


def cancel(ray: ModuleType, refs: dict, statuses: dict[Cell, Status]) -> None:
    """Cancel the unfinished tasks (each stops its fit), force-kill their workers if they have not stopped in time."""
    if not refs:
        return
    for ref in refs:
        ray.cancel(ref)
    _, stuck = ray.wait(list(refs), num_returns=len(refs), timeout=CANCEL_GRACE_S)
    for ref in stuck:
        ray.cancel(ref, force=True)
    for cell in refs.values():
        statuses[cell] = Status(FAILED, "interrupted")
