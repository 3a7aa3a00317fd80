"""The final test protocol of a run: N test episodes through the batched evaluation path, `scores.json`, GIFs."""

from __future__ import annotations

import json
import os
from pathlib import Path
from typing import Any

import numpy as np

from jedi.envs.evaluate import EpisodeResult, run_episodes
from jedi.policy import Policy

SCORES_FILE = "scores.json"


def evaluate_policy(
    policy: Policy, game: str, *, episodes: int = 100, num_envs: int = 8, seed: int = 0, record: int = 0,
    env_kwargs: dict[str, Any] | None = None,
) -> list[EpisodeResult]:
    """`episodes` test episodes of `game` (no life-loss ending, raw rewards), the first `record` with frames."""
    return run_episodes(policy, game, episodes=episodes, num_envs=num_envs, seed=seed, record=record, **(env_kwargs or {}))


def scores_record(method: str, game: str, seed: int, env_steps: int, results: list[EpisodeResult]) -> dict[str, Any]:
    """The per-run score file's content, as `jedi report --runs` reads it."""
    returns = [r.ret for r in results]
    return {"method": method, "game": game, "seed": seed, "env_steps": env_steps, "episode_returns": returns,
            "episode_lengths": [r.length for r in results], "mean_return": float(np.mean(returns))}


def write_json_atomic(path: Path, data: dict[str, Any]) -> None:
    """Write JSON to `path` through a temporary file and a rename (never a half-written file)."""
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_name(f".{path.name}.tmp-{os.getpid()}")
    tmp.write_text(json.dumps(data, indent=1) + "\n")
    os.replace(tmp, path)


def write_gifs(directory: Path, results: list[EpisodeResult], fps: int = 15) -> list[Path]:
    """Each recorded episode as `episode_KKK.gif` (the agent's 64x64 frames, upscaled 4x); returns the paths."""
    from PIL import Image

    directory.mkdir(parents=True, exist_ok=True)
    paths = []
    for k, result in enumerate(results):
        if result.frames is None:
            continue
        frames = result.frames.repeat(4, axis=1).repeat(4, axis=2)  # (T, 4H, 4W, 3)
        images = [Image.fromarray(f) for f in frames]
        path = directory / f"episode_{k:03d}.gif"
        images[0].save(path, save_all=True, append_images=images[1:], duration=int(1000 / fps), loop=0)
        paths.append(path)
    return paths
