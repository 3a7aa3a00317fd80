"""`model.compile`: `torch.compile` applied in place to the agent's networks, so their state-dict keys do not change.

`nn.Module.compile` compiles a module's call and keeps the module itself (no `_orig_mod` wrapper): a checkpoint
written with compilation loads without it and the other way round. Compilation happens at a network's first
call (its cost per network: docs/benchmarks.md) and again for a new grad mode, input shape or strides.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from typing import Literal

from torch import nn

Component = Literal["denoiser", "encoder", "reward_end", "actor_critic"]
COMPONENTS: tuple[Component, ...] = ("denoiser", "encoder", "reward_end", "actor_critic")
# What `compile: true` compiles: the networks torch.compile speeds up on CPU; not the actor-critic's, which it does
# not, and which is called with more grad modes and batch sizes than torch recompiles for (docs/benchmarks.md)
DEFAULT: tuple[Component, ...] = ("denoiser", "encoder", "reward_end")


class CompileError(ValueError):
    """`model.compile` names a network that is not a component, or one the dynamics plugin does not have."""


def compile_networks(networks: Mapping[str, nn.Module | None], compile: bool | Sequence[str]) -> tuple[str, ...]:
    """Compile in place the networks `compile` names and return their names: none (false), those of `DEFAULT`
    that exist (true), or the listed components, each of which must exist (`networks[name]` not None)."""
    names = (DEFAULT if compile else ()) if isinstance(compile, bool) else tuple(dict.fromkeys(compile))
    unknown = [name for name in names if name not in COMPONENTS]
    if unknown:
        raise CompileError(f"model.compile: unknown component {unknown[0]!r}; choose from {', '.join(COMPONENTS)}")
    missing = [name for name in names if networks.get(name) is None]
    if missing and not isinstance(compile, bool):
        raise CompileError(f"model.compile: the dynamics plugin has no {missing[0]} network to compile")
    compiled = tuple(name for name in names if name not in missing)
    for name in compiled:
        networks[name].compile()
    return compiled
