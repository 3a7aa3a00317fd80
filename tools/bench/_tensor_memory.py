"""`TensorPeak`: the peak of live tensor memory over a window, on CPU as CUDA's allocator statistics give it on a GPU.

    with TensorPeak(cuda=False) as peak:
        ...                      # build models, run steps
    peak.mb                      # the most tensor memory live at once inside the window, MiB

Both count from the window's opening: the most tensor bytes allocated inside it and live at once. On CUDA that is
`torch.cuda.max_memory_allocated` less the bytes allocated when the window opened. On CPU there is no such counter,
so the window runs under `torch.profiler` with `profile_memory=True`: each allocation event carries the CPU
allocator's running total of the bytes it allocated while profiling and not yet freed, and the peak is its largest
value less its value at the first event. It counts the tensors torch allocates (parameters, gradients, optimizer
states, activations, batches), not what the allocator keeps after a free (RSS) nor oneDNN's private buffers.
Blocks allocated before the window and freed inside it do not lower the CPU total: open the window before the
models are built.
"""

from __future__ import annotations

from types import TracebackType
from typing import Any


class TensorPeak:
    """Context manager measuring the peak bytes of live tensors allocated inside it; `.mb` after exit."""

    def __init__(self, cuda: bool) -> None:
        self.cuda = cuda
        self.mb = 0.0
        self._profiler: Any = None
        self._start = 0

    def __enter__(self) -> TensorPeak:
        """Reset CUDA's peak statistics, or start the CPU profiler's allocation events."""
        import torch

        if self.cuda:
            torch.cuda.synchronize()
            torch.cuda.reset_peak_memory_stats()
            self._start = torch.cuda.memory_allocated()
        else:
            self._profiler = torch.profiler.profile(activities=[torch.profiler.ProfilerActivity.CPU], profile_memory=True)
            self._profiler.__enter__()
        return self

    def __exit__(self, kind: type[BaseException] | None, error: BaseException | None, tb: TracebackType | None) -> None:
        """Stop measuring and set `.mb`."""
        import torch

        if self.cuda:
            torch.cuda.synchronize()
            self.mb = (torch.cuda.max_memory_allocated() - self._start) / 2**20
            return
        self._profiler.__exit__(kind, error, tb)
        if kind is None:
            self.mb = cpu_allocation_peak(self._profiler) / 2**20


def cpu_allocation_peak(profiler: Any) -> int:
    """The most CPU bytes allocated inside a finished `profile_memory` window and live at once."""
    from torch._C._profiler import _EventType

    events, stack = [], list(profiler.profiler.kineto_results.experimental_event_tree())
    while stack:
        event = stack.pop()
        if event.typed[0] == _EventType.Allocation and event.typed[1].device.type == "cpu":
            events.append((event.start_time_ns, event.typed[1].alloc_size, event.typed[1].total_allocated))
        stack.extend(event.children)
    if not events:
        return 0
    events.sort()
    # the allocator's total also counts blocks from earlier profiled windows still alive: subtract it at the start
    baseline = events[0][2] - events[0][1]
    return max(0, max(total for _, _, total in events) - baseline)
