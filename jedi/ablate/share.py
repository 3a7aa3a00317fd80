"""Each cell's share of a GPU: `--cells-per-gpu K` or `--gpus-per-cell 1/K` puts K cells on one GPU, each capped at
its part of the GPU's memory (a fit runs on one device, so a cell never takes more than one GPU)."""

from __future__ import annotations

import math
from dataclasses import dataclass

from jedi.ablate.grid import GridError
from jedi.run.resources import GPU_MEMORY_ENV

CONTEXT_HEADROOM = 0.95  # of each cell's 1/K: every process's CUDA context lives outside torch's allocator


@dataclass(frozen=True)
class GpuShare:
    """`cells_per_gpu` cells on each GPU; `gpus` False: the cells run without a GPU, None: where the machine has one."""

    cells_per_gpu: int = 1
    gpus: bool | None = None

    @property
    def gpus_per_cell(self) -> float:
        """What a cell asks a scheduler for on a machine with GPUs: 1/K (0 without GPUs)."""
        return 0.0 if self.gpus is False else 1.0 / self.cells_per_gpu

    def env(self, cells_on_gpu: int | None = None) -> dict[str, str]:
        """The fits' environment for `cells_on_gpu` cells (default K) on one GPU: their memory cap, or no GPU at all."""
        if self.gpus is False:
            return {"CUDA_VISIBLE_DEVICES": ""}
        k = cells_on_gpu or self.cells_per_gpu
        return {GPU_MEMORY_ENV: f"{CONTEXT_HEADROOM / k:.4f}"} if k > 1 else {}


def gpu_share(gpus_per_cell: float | None, cells_per_gpu: int | None) -> GpuShare:
    """The share from `--gpus-per-cell` (0, 1 or 1/K) and `--cells-per-gpu` (K >= 1); both given must agree."""
    if cells_per_gpu is not None and cells_per_gpu < 1:
        raise GridError(f"--cells-per-gpu {cells_per_gpu}: must be >= 1")
    if gpus_per_cell is None:
        return GpuShare(cells_per_gpu or 1)
    if gpus_per_cell == 0:
        if cells_per_gpu not in (None, 1):
            raise GridError("--gpus-per-cell 0 runs the cells without a GPU; leave out --cells-per-gpu")
        return GpuShare(1, gpus=False)
    k = round(1 / gpus_per_cell) if 0 < gpus_per_cell <= 1 else 0
    if k < 1 or not math.isclose(k * gpus_per_cell, 1, rel_tol=1e-2):
        raise GridError(f"--gpus-per-cell {gpus_per_cell}: expected 0, 1 or 1/K (0.5, 0.25, ...): a fit runs on one GPU")
    if cells_per_gpu is not None and cells_per_gpu != k:
        raise GridError(f"--gpus-per-cell {gpus_per_cell} and --cells-per-gpu {cells_per_gpu} disagree; give one of them")
    return GpuShare(k, gpus=True)
