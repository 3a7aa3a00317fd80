"""Probe a trained Catch run per ball column: the policy's test return, and what R predicts for a catch and a miss.

    python -m tools.analysis.catch_probe RUN [--ckpt last] [--episodes 100] [--json]
    python -m tools.analysis.catch_probe RUN --ckpt epoch0010      # the periodic checkpoint after the 10th epoch

For each of Catch's 5 columns: the mean test return of the run's policy (`jedi evaluate`'s episodes, seeds
0..episodes-1, grouped by the column the ball falls in), and R's probability of reward +1 on the final step of
two hand-made trajectories with the ball in that column: the paddle moves straight under the ball and stays
(a catch, reward +1), or straight to the column two to the right, wrapping (a miss, reward -1). R reads the
encoded real frames (`R real`) and latents imagined by D from the first 4 real frames with the trajectory's
actions (`R imagined`, mean of 8 samples). A good world model gives high values on catches and low ones on
misses in every column; docs/catch.md shows a run whose R judged catches by the action history instead.
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path
from typing import Any

import numpy as np
import torch
import yaml

from jedi.agent.agent import Agent
from jedi.agent.open_loop import reward_end_predictions
from jedi.envs import make_env
from jedi.envs.catch import COLUMNS, ROWS, SIZE
from jedi.envs.episodes import run_episodes
from jedi.run.checkpoints import checkpoint_path

STEPS = ROWS - 1  # steps of a Catch episode
IMAGINED_SAMPLES = 8


def ball_column(env: Any, seed: int) -> int:
    """The column the ball falls in when the Catch `env` is reset with `seed`."""
    env.reset(seed=seed)
    return int(env.unwrapped.ball[1])


def trajectory(column: int, target: int, size: int) -> tuple[np.ndarray, np.ndarray, float]:
    """Frames (STEPS + 1, H, W, 3), actions (STEPS,) and final reward of the paddle heading for `target`."""
    env = make_env("Catch", train=False, size=size)
    seed = next(s for s in range(1000) if ball_column(env, s) == column)
    obs, _ = env.reset(seed=seed)
    frames, actions, reward = [obs], [], 0.0
    for _ in range(STEPS):
        action = 1 + int(np.sign(target - env.unwrapped.paddle))  # 0 left, 1 stay, 2 right
        obs, reward, *_ = env.step(action)
        frames.append(obs)
        actions.append(action)
    return np.stack(frames), np.array(actions), float(reward)


@torch.no_grad()
def final_reward_probability(agent: Agent, frames: np.ndarray, actions: np.ndarray) -> tuple[float, float]:
    """R's p(reward = +1) at the last step on the real latents, and on D's imagined latents (mean of samples)."""
    wm = agent.world_model
    dynamics = wm.dynamics
    z = wm.encode(torch.from_numpy(frames).permute(0, 3, 1, 2)[None])  # (1, STEPS + 1, *S)
    a = torch.from_numpy(actions)[None]  # (1, STEPS)

    def p_catch(latents: torch.Tensor) -> float:
        reward_probs, _ = reward_end_predictions(wm, latents, a)  # (1, STEPS, 3)
        return float(reward_probs[0, -1, 2])

    imagined = [p_catch(dynamics.imagine_open_loop(z, a)) for _ in range(IMAGINED_SAMPLES)]
    return p_catch(z), float(np.mean(imagined))


def probe(run: Path, episodes: int, ckpt: str = "last") -> dict[str, Any]:
    """Per-column test return and R's catch probabilities of the run's checkpoint `ckpt` (a name or a path)."""
    torch.set_num_threads(2)
    torch.manual_seed(0)  # D's imagined samples
    agent = Agent.load_from_checkpoint(checkpoint_path(run, ckpt), map_location="cpu", weights_only=True).eval()
    size = int((yaml.safe_load((run / "config.yaml").read_text())["data"].get("env") or {}).get("size", SIZE))
    results = run_episodes(agent.evaluation_policy(0), "Catch", episodes=episodes, num_envs=10, seed=0, size=size)
    env = make_env("Catch", train=False, size=size)
    columns = [ball_column(env, k) for k in range(episodes)]
    out: dict[str, Any] = {"run": str(run), "ckpt": ckpt, "mean_return": float(np.mean([r.ret for r in results])), "columns": {}}
    for c in range(COLUMNS):
        returns = [r.ret for r, col in zip(results, columns, strict=True) if col == c]
        row: dict[str, Any] = {"episodes": len(returns), "return": float(np.mean(returns)) if returns else None}
        for name, target in (("catch", c), ("miss", (c + 2) % COLUMNS)):
            frames, actions, reward = trajectory(c, target, size)
            assert reward == (1.0 if name == "catch" else -1.0)
            row[f"{name}_R_real"], row[f"{name}_R_imagined"] = final_reward_probability(agent, frames, actions)
        out["columns"][c] = row
    return out


def main() -> int:
    """Probe one run and print a table or JSON."""
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("run", type=Path, help="a Catch run directory (with checkpoints/last.ckpt)")
    p.add_argument("--ckpt", default="last", help="a checkpoint in RUN/checkpoints by name, or a path (default last)")
    p.add_argument("--episodes", type=int, default=100, help="test episodes (default 100, as jedi evaluate)")
    p.add_argument("--json", action="store_true", help="print one JSON object")
    a = p.parse_args()
    ckpt = checkpoint_path(a.run, a.ckpt)
    if not ckpt.is_file() or not (a.run / "config.yaml").is_file():
        print(f"catch_probe: {a.run} is not a run directory with config.yaml and {ckpt.relative_to(a.run)}", file=sys.stderr)
        return 2
    out = probe(a.run, a.episodes, str(ckpt))
    if a.json:
        print(json.dumps(out, indent=2))
        return 0
    print(f"{out['run']} ({out['ckpt']}): mean test return {out['mean_return']:.2f} over {a.episodes} episodes")
    print("column  episodes  return   p(+1) catch: R real  R imagined   p(+1) miss: R real  R imagined")
    for c, row in out["columns"].items():
        ret = f"{row['return']:+.2f}" if row["return"] is not None else "   - "
        print(f"{c:>6}  {row['episodes']:>8}  {ret:>6}   {row['catch_R_real']:>19.2f}  {row['catch_R_imagined']:>10.2f}"
              f"   {row['miss_R_real']:>18.2f}  {row['miss_R_imagined']:>10.2f}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
