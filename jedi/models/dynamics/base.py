"""The dynamics plugin interface: what the world model, imagination and the actor-critic ask of a dynamics model."""

from __future__ import annotations

import inspect
from abc import ABC, abstractmethod
from dataclasses import asdict, is_dataclass
from typing import Any

import torch
from torch import nn


class Dynamics(nn.Module, ABC):
    """A dynamics model over states: JEDI's latents, or pixels for DIAMOND; selected in YAML with `class_path`.

    States are what the reward/end model and the actor-critic read: `encode` maps frames to states (with
    gradient where the encoder learns from the other losses), `loss` trains the model on a world-model batch,
    `imagine_step` samples the next state from the last `num_conditioning` states and actions (`imagine_open_loop`
    chains it along a segment's real actions). A plugin records
    the arguments it was made with (`config`), so a checkpoint of an agent rebuilds it however it was built.
    """

    method: str = "model"  # name written to scores.json
    num_conditioning: int = 4
    state_shape: tuple[int, ...]  # (C, H, W) of one state

    def __new__(cls, *args: Any, **kwargs: Any) -> Dynamics:
        """A new plugin that remembers its constructor's arguments, by name, defaults included."""
        self = super().__new__(cls)
        try:
            arguments = named_arguments(cls, args, kwargs)
        except TypeError:  # copy and pickle call __new__ without the arguments, then restore __dict__ themselves
            arguments = {}
        object.__setattr__(self, "_init_arguments", arguments)
        return self

    def config(self) -> dict[str, Any]:
        """This plugin as a config names it: `{"class_path": ..., "init_args": {...}}` (plain data)."""
        init_args = {name: asdict(v) if is_dataclass(v) else v for name, v in self._init_arguments.items()}
        return {"class_path": f"{type(self).__module__}.{type(self).__qualname__}", "init_args": init_args}

    @abstractmethod
    def encode(self, obs: torch.Tensor, mask: torch.Tensor | None = None) -> torch.Tensor:
        """uint8 frames (B, L, 3, H, W) -> states (B, L, *state_shape); padding (mask (B, L) false) is mid-gray."""

    @abstractmethod
    def loss(self, batch: dict[str, Any]) -> tuple[torch.Tensor, dict[str, float]]:
        """(loss, logs) on a world-model batch of segments (obs (B, L, 3, H, W), action (B, L), masks)."""

    @abstractmethod
    def imagine_step(self, states: torch.Tensor, actions: torch.Tensor, generator: torch.Generator | None = None) -> torch.Tensor:
        """The next state (B, *state_shape) after states (B, n, *state_shape) and their actions (B, n)."""

    def imagine_open_loop(self, states: torch.Tensor, actions: torch.Tensor,
                          generator: torch.Generator | None = None) -> torch.Tensor:
        """states (B, L, *S) with those after the first num_conditioning replaced by `imagine_step`'s samples under the
        real actions (B, >= L - 1), each step conditioned on the samples before it (open loop)."""
        n = self.num_conditioning
        imagined = list(states[:, :n].unbind(1))  # n x (B, *S)
        for t in range(n, states.shape[1]):
            history = torch.stack(imagined[-n:], dim=1)  # (B, n, *S)
            imagined.append(self.imagine_step(history, actions[:, t - n:t], generator))  # (B, *S)
        return torch.stack(imagined, dim=1)  # (B, L, *S)

    def encoder_parameters(self) -> list[nn.Parameter]:
        """Parameters of the frame encoder, trained at `encoder_lr_scale` by every loss that reaches it (none by default)."""
        return []

    def model_parameters(self) -> list[nn.Parameter]:
        """Every parameter that is not the encoder's."""
        encoder = {id(p) for p in self.encoder_parameters()}
        return [p for p in self.parameters() if id(p) not in encoder]

    @property
    def encoder_lr_scale(self) -> float:
        """Learning-rate factor of the encoder relative to the optimizer it is part of."""
        return 1.0


def named_arguments(cls: type, args: tuple, kwargs: dict[str, Any]) -> dict[str, Any]:
    """`cls(*args, **kwargs)`'s arguments by name with the defaults, through `*args, **kwargs` passed to the parent."""
    signature = inspect.signature(cls.__init__)
    bound = signature.bind(None, *args, **kwargs)
    bound.apply_defaults()
    named, rest_args, rest_kwargs, passes_on = {}, (), {}, False
    for name, value in list(bound.arguments.items())[1:]:
        kind = signature.parameters[name].kind
        if kind is inspect.Parameter.VAR_POSITIONAL:
            rest_args, passes_on = value, True
        elif kind is inspect.Parameter.VAR_KEYWORD:
            rest_kwargs, passes_on = value, True
        else:
            named[name] = value
    if not passes_on:
        return named
    parent = next(klass for klass in cls.__mro__[1:] if "__init__" in vars(klass))
    return named_arguments(parent, rest_args, rest_kwargs) | named
