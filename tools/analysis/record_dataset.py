"""Record a fixed dataset of one game once: uniformly random play in the training env, split into a training and a
held-out replay, for fitting the world model alone on the same data (docs/atari_cpu.md, "The world model on fixed data").

    python -m tools.analysis.record_dataset KungFuMaster datasets/KungFuMaster                # 20,000 + 5,000 steps
    python -m tools.analysis.record_dataset Boxing datasets/Boxing --steps 20000 --heldout-steps 10000 --seed 3

`DIR/train` and `DIR/heldout` are replays in the format of a run's `replay/` (the training env of `jedi fit`: frame
skip 4, life loss ends an episode), `DIR/dataset.json` says what they hold. The training part is recorded first,
then the held-out part on an env of another seed; each part ends with the episode that reaches its step count, so
no episode is cut. A world-model fit reads the training part with `--data.fixed_replay DIR/train --collector.budget 0`.
"""

from __future__ import annotations

import argparse
import json
import sys
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np

from jedi.datamodules.replay import EpisodeReplay, write_contents
from jedi.envs import make_env
from jedi.games import canonical_game
from jedi.run.scores import write_json_atomic

HELDOUT_SEED_OFFSET = 1_000  # the held-out part's env and actions are seeded `seed + 1000`


def record(game: str, directory: Path, steps: int, seed: int) -> dict[str, Any]:
    """Random play into a replay at `directory` until an episode ends at or after `steps` steps; what it holds."""
    env = make_env(game, train=True, seed=seed)
    rng = np.random.default_rng(seed)
    replay = EpisodeReplay(directory, env.observation_space.shape)
    total = episodes = positive = negative = 0
    while total < steps:
        obs, _ = env.reset()
        replay.start_episode(obs)
        done = False
        while not done:
            action = int(rng.integers(env.action_space.n))
            obs, reward, terminated, truncated, _ = env.step(action)
            replay.add_step(action, float(reward), bool(terminated), bool(truncated), obs)
            positive, negative, total = positive + (reward > 0), negative + (reward < 0), total + 1
            done = terminated or truncated
        episodes += 1
    env.close()
    write_contents(replay)
    return {"steps": total, "episodes": episodes, "positive_rewards": int(positive), "negative_rewards": int(negative),
            "seed": seed}


def main(argv: Sequence[str] | None = None) -> int:
    """Record the training and held-out parts of one game's dataset."""
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("game", help="an Atari100k game")
    p.add_argument("out", type=Path, help="the dataset's directory (must not exist)")
    p.add_argument("--steps", type=int, default=20_000, help="env steps of the training part (at least)")
    p.add_argument("--heldout-steps", type=int, default=5_000, help="env steps of the held-out part (at least)")
    p.add_argument("--seed", type=int, default=0, help="the training part's env and action seed")
    a = p.parse_args(argv)
    try:
        game = canonical_game(a.game)
    except (KeyError, ValueError) as err:
        print(f"record_dataset: error: {err}", file=sys.stderr)
        return 2
    if a.out.exists():
        print(f"record_dataset: error: {a.out} exists (a dataset is recorded once)", file=sys.stderr)
        return 2
    if a.steps < 1 or a.heldout_steps < 1:
        print("record_dataset: error: --steps and --heldout-steps must be >= 1", file=sys.stderr)
        return 2
    parts = {"train": record(game, a.out / "train", a.steps, a.seed),
             "heldout": record(game, a.out / "heldout", a.heldout_steps, a.seed + HELDOUT_SEED_OFFSET)}
    write_json_atomic(a.out / "dataset.json", {"game": game, "policy": "uniformly random", **parts})
    print(json.dumps({"game": game, **parts}, indent=1))
    return 0


if __name__ == "__main__":
    sys.exit(main())
