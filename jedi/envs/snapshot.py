"""Snapshots of an environment made by `make_env`, so a resumed run continues its open episode exactly.

A snapshot holds only what `torch.load(weights_only=True)` accepts: tensors, numbers, strings, dicts, lists.
"""

from __future__ import annotations

from typing import Any

import ale_py
import gymnasium
import numpy as np
import torch

from jedi.envs.catch import CatchEnv
from jedi.envs.wrappers import LifeLoss, SeedFirstReset


def _layers(env: gymnasium.Env) -> list[gymnasium.Env]:
    """The wrapper chain from the outermost wrapper to the base env."""
    layers = [env]
    while isinstance(layers[-1], gymnasium.Wrapper):
        layers.append(layers[-1].env)
    return layers


def env_state(env: gymnasium.Env) -> dict[str, Any]:
    """Everything needed to continue `env` from here: emulator (or Catch board), RNG and wrapper state."""
    base = env.unwrapped
    state: dict[str, Any] = {"np_random": base.np_random.bit_generator.state}
    if isinstance(base, CatchEnv):
        state["catch"] = {"ball": list(base.ball), "paddle": base.paddle, "steps": base.steps}
    else:
        raw = base.ale.cloneState(include_rng=True).__getstate__()
        state["ale"] = torch.frombuffer(bytearray(raw), dtype=torch.uint8)  # (n_bytes,)
    for layer in _layers(env):
        if isinstance(layer, LifeLoss):
            resume = None if layer.resume is None else {"obs": torch.from_numpy(layer.resume[0].copy()), "info": layer.resume[1]}
            state["life_loss"] = {"lives": layer.lives, "resume": resume}
        if isinstance(layer, SeedFirstReset):
            state["pending_seed"] = layer.pending_seed
    return state


def restore_env_state(env: gymnasium.Env, state: dict[str, Any]) -> None:
    """Put an env of the same game (fresh or not) into the snapshot's state."""
    env.reset()  # gymnasium's order checks want a reset before any step; the snapshot then overrides it
    base = env.unwrapped
    base.np_random.bit_generator.state = state["np_random"]
    if isinstance(base, CatchEnv):
        board = state["catch"]
        base.ball, base.paddle, base.steps = tuple(board["ball"]), int(board["paddle"]), int(board["steps"])
    else:
        base.ale.restoreState(ale_py.ALEState(state["ale"].numpy().tobytes()))
    for layer in _layers(env):
        if isinstance(layer, LifeLoss):
            layer.lives = int(state["life_loss"]["lives"])
            resume = state["life_loss"]["resume"]
            layer.resume = None if resume is None else (np.asarray(resume["obs"].numpy()), dict(resume["info"]))
        if isinstance(layer, SeedFirstReset):
            layer.pending_seed = state["pending_seed"]
