"""Optimizers as the paper sets them: AdamW without weight decay on biases, norms and embeddings; linear warm-up."""

from __future__ import annotations

import functools
from collections.abc import Iterable, Sequence
from dataclasses import dataclass

import torch
from torch import nn

Optim = tuple[torch.optim.AdamW, torch.optim.lr_scheduler.LambdaLR]


@dataclass
class OptimConfig:
    """One component's optimizer: AdamW lr, eps, weight decay, linear warm-up steps and grad-norm clip."""

    lr: float = 1e-4
    eps: float = 1e-8
    weight_decay: float = 1e-2
    warmup_steps: int = 100
    max_grad_norm: float = 100.0


def no_decay_ids(module: nn.Module) -> set[int]:
    """ids of the parameters that take no weight decay: every name containing "bias" (LSTM `bias_ih`/`bias_hh`
    too), normalisation and embedding weights; DIAMOND's `configure_opt` groups."""
    skip = set()
    for m in module.modules():
        for name, p in m.named_parameters(recurse=False):
            if "bias" in name or isinstance(m, (nn.GroupNorm, nn.LayerNorm, nn.Embedding)):
                skip.add(id(p))
    return skip


def param_groups(skip: set[int], params: Iterable[nn.Parameter], lr: float, weight_decay: float) -> list[dict]:
    """Up to two AdamW groups of `params` at `lr`: with `weight_decay`, and without for the ids in `skip`."""
    params = list(params)
    decay = [p for p in params if id(p) not in skip]
    plain = [p for p in params if id(p) in skip]
    groups = [{"params": decay, "lr": lr, "weight_decay": weight_decay}, {"params": plain, "lr": lr, "weight_decay": 0.0}]
    return [g for g in groups if g["params"]]


def warmup_factor(step: int, warmup_steps: int) -> float:
    """DIAMOND's `get_lr_sched`: step / warmup_steps for the first warmup_steps updates (0 at the first), then 1."""
    return 1.0 if step >= warmup_steps else step / max(1, warmup_steps)


def linear_warmup(optimizer: torch.optim.Optimizer, warmup_steps: int) -> torch.optim.lr_scheduler.LambdaLR:
    """lr x `warmup_factor(step)`: DIAMOND's linear warm-up, then constant."""
    return torch.optim.lr_scheduler.LambdaLR(optimizer, functools.partial(warmup_factor, warmup_steps=warmup_steps))


def component_optimizer(
    owner: nn.Module,
    params: Iterable[nn.Parameter],
    config: OptimConfig,
    encoder_params: Sequence[nn.Parameter] = (),
    encoder_lr_scale: float = 1.0,
) -> Optim:
    """AdamW over `params` and `encoder_params` (at `encoder_lr_scale` x lr) with its warm-up schedule."""
    skip = no_decay_ids(owner)
    groups = param_groups(skip, params, config.lr, config.weight_decay)
    groups += param_groups(skip, encoder_params, config.lr * encoder_lr_scale, config.weight_decay)
    optimizer = torch.optim.AdamW(groups, eps=config.eps)
    return optimizer, linear_warmup(optimizer, config.warmup_steps)
