"""A process's share of the machine: torch's CPU threads from `OMP_NUM_THREADS`, and its GPU memory fraction."""

from __future__ import annotations

import os

GPU_MEMORY_ENV = "JEDI_GPU_MEMORY_FRACTION"  # set by `jedi ablate` when several cells share one GPU


def omp_threads() -> int | None:
    """`OMP_NUM_THREADS` when it is a positive integer, else None."""
    given = os.environ.get("OMP_NUM_THREADS", "").strip()
    return int(given) if given.isdigit() and int(given) > 0 else None


def cpu_threads() -> int:
    """Torch's CPU threads: `OMP_NUM_THREADS` when it is a positive integer, else every core this process may run on."""
    return omp_threads() or max(1, len(os.sched_getaffinity(0)))


def gpu_memory_fraction() -> float | None:
    """The fraction of its GPU's memory this process may allocate (`JEDI_GPU_MEMORY_FRACTION`), None for all of it."""
    given = os.environ.get(GPU_MEMORY_ENV, "").strip()
    if not given:
        return None
    try:
        fraction = float(given)
    except ValueError:
        fraction = -1.0
    if not 0 < fraction <= 1:
        raise ValueError(f"{GPU_MEMORY_ENV}={given!r}: expected a number in (0, 1]")
    return fraction


def limit_gpu_memory() -> None:
    """Cap this process's CUDA memory at `gpu_memory_fraction()` of its GPU (nothing without CUDA or the variable)."""
    import torch

    fraction = gpu_memory_fraction()
    if fraction is not None and torch.cuda.is_available():
        torch.cuda.set_per_process_memory_fraction(fraction)
