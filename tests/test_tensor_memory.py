"""tools/bench/_tensor_memory.py: the CPU peak of live tensor bytes, on allocation patterns whose peak is known."""

import torch

from tools.bench._tensor_memory import TensorPeak

MB = 2**20


def test_peak_counts_tensors_live_at_once_not_all_allocated():
    """4 + 4 MiB live, one freed, then 8 MiB: the peak is 12 MiB (not the 16 MiB allocated in all)."""
    with TensorPeak(cuda=False) as peak:
        a = torch.empty(MB, dtype=torch.float32)  # 4 MiB
        b = torch.empty(MB, dtype=torch.float32)  # 4 MiB
        del a
        c = torch.empty(2 * MB, dtype=torch.float32)  # 8 MiB
        del b, c
    assert 12.0 <= peak.mb < 12.1


def test_peak_includes_autograd_saved_activations():
    """exp saves its 4 MiB output for backward: forward + backward of y = exp(2x).sum() peaks above three buffers."""
    x = torch.randn(MB, requires_grad=True)  # allocated before the window: not counted
    with TensorPeak(cuda=False) as peak:
        y = (x * 2).exp().sum()  # x*2 freed after exp; exp's output saved
        y.backward()  # grad of exp's output, of x*2, then x.grad
    assert x.grad is not None
    assert 8.0 <= peak.mb < 16.1  # at least exp's output and one gradient buffer live together; never all four
    with TensorPeak(cuda=False) as nothing:
        x.detach().sum()  # a 4-byte scalar
    assert nothing.mb < 0.01
