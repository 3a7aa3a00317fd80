"""Open-loop accuracy of a run's world model on its own replay, for one or more imagination schedules.

    python tools/open_loop.py runs/Catch-seed1                          # the config's schedule, 200 segments
    python tools/open_loop.py runs/Catch-seed1 --schedules 3:0.002,2:0.283,1:0.002 --json

From each of `--segments` random real segments, D is conditioned on the first `num_conditioning` encoded frames
and the real actions and imagines the next `--steps` latents open loop (each from its own earlier predictions);
a schedule `N:SIGMA_MIN` is N sampler calls on the Karras levels from sigma_max down to SIGMA_MIN, then 0. Printed
per schedule: the imagined latents' mean squared error against the encoded real frames, as a fraction of the
real latents' variance, at each imagined step; and R's accuracy on the segment's non-zero real rewards, from the
imagined latents and (for reference) from the encoded real ones. Loads `checkpoints/last.ckpt` (weights_only).
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import sys
from pathlib import Path
from typing import Any

import numpy as np
import torch

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from jedi.agent import Agent  # noqa: E402
from jedi.datamodules.replay import EpisodeReplay  # noqa: E402
from jedi.fit_command import set_cpu_threads  # noqa: E402
from jedi.world_model import WorldModel  # noqa: E402


def real_segments(run: Path, checkpoint: dict[str, Any], count: int, length: int, seed: int) -> dict[str, torch.Tensor]:
    """`count` random segments of `length` frames (and the length - 1 steps between them) from the run's replay."""
    meta = json.loads((run / "replay" / "meta.json").read_text())
    replay = EpisodeReplay(run / "replay", tuple(meta["frame_shape"]))
    replay.load_state_dict(checkpoint["OnlineReplayDataModule"]["replay"])
    long_enough = np.flatnonzero(replay.lengths >= length - 1)
    if not len(long_enough):
        raise SystemExit(f"open_loop: no episode in {run / 'replay'} has {length - 1} steps")
    rng = np.random.default_rng(seed)
    obs, action, reward = [], [], []
    for k in rng.choice(long_enough, count):
        episode = replay.episode(int(k))
        start = int(rng.integers(0, len(episode["action"]) - (length - 1) + 1))
        obs.append(episode["obs"][start:start + length])
        action.append(episode["action"][start:start + length - 1])
        reward.append(episode["reward"][start:start + length - 1])
    return {"obs": torch.as_tensor(np.stack(obs)).permute(0, 1, 4, 2, 3),  # (B, L, C, H, W)
            "action": torch.as_tensor(np.stack(action)).long(),  # (B, L - 1)
            "reward": torch.as_tensor(np.stack(reward)).float()}  # (B, L - 1)


def reward_accuracy(world_model: WorldModel, z: torch.Tensor, action: torch.Tensor, reward: torch.Tensor,
                    first: int) -> float:
    """R's argmax accuracy on the non-zero real rewards of steps `first`.. (z (B, L, *S), action/reward (B, L - 1))."""
    nxt = z[:, 1:] if world_model.reward_end.pair else None
    logits, _, _ = world_model.reward_end(z[:, :-1], action, nxt)  # (B, L - 1, 3)
    predicted = logits.argmax(-1) - 1  # (B, L - 1) in {-1, 0, 1}
    target = reward.sign()[:, first:]  # (B, L - 1 - first)
    hit = predicted[:, first:] == target
    nonzero = target != 0
    return float(hit[nonzero].float().mean()) if nonzero.any() else float("nan")


def imagine_open_loop(dynamics: Any, z: torch.Tensor, action: torch.Tensor) -> torch.Tensor:
    """z (B, L, *S) with steps num_conditioning.. replaced by D's samples, conditioned on the real actions (B, L)."""
    n = dynamics.num_conditioning
    imagined = [z[:, t] for t in range(n)]
    for t in range(n, z.shape[1]):
        history = torch.stack(imagined[-n:], dim=1)  # (B, n, *S)
        imagined.append(dynamics.imagine_step(history, action[:, t - n:t]))  # (B, *S)
    return torch.stack(imagined, dim=1)  # (B, L, *S)


def open_loop(world_model: WorldModel, seg: dict[str, torch.Tensor], z: torch.Tensor, num_steps: int,
              sigma_min: float) -> dict[str, Any]:
    """Per-step latent error (fraction of variance) and reward accuracy of one schedule; z: the encoded segments."""
    dynamics = world_model.dynamics
    n = dynamics.num_conditioning
    variance = z[:, n:].var().item()
    saved = dynamics.sampler
    dynamics.sampler = dataclasses.replace(saved, num_steps=num_steps, sigma_min=sigma_min)
    try:
        torch.manual_seed(0)
        z_hat = imagine_open_loop(dynamics, z, seg["action"])  # (B, L, *S)
    finally:
        dynamics.sampler = saved
    error = ((z_hat[:, n:] - z[:, n:]) ** 2).flatten(2).mean(-1).mean(0) / variance  # (L - n,)
    return {"latent_error": [round(float(e), 4) for e in error],
            "reward_accuracy_imagined": reward_accuracy(world_model, z_hat, seg["action"], seg["reward"], n)}


def schedule(text: str) -> tuple[int, float]:
    """`N:SIGMA_MIN` -> (N, sigma_min)."""
    try:
        steps, sigma_min = text.split(":")
        return int(steps), float(sigma_min)
    except ValueError:
        raise argparse.ArgumentTypeError(f"a schedule is N:SIGMA_MIN, e.g. 3:0.002; got {text!r}") from None


def main() -> int:
    """Measure each schedule on the same segments; print a table or JSON."""
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("run", type=Path, help="a run directory (checkpoints/last.ckpt, replay/)")
    p.add_argument("--schedules", type=lambda s: [schedule(x) for x in s.split(",")], default=None,
                   help="comma-separated N:SIGMA_MIN (default: the run's own sampler)")
    p.add_argument("--segments", type=int, default=200, help="random real segments")
    p.add_argument("--steps", type=int, default=6, help="imagined steps per segment")
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--json", action="store_true", help="print one JSON object")
    a = p.parse_args()
    set_cpu_threads()
    ckpt_path = a.run / "checkpoints" / "last.ckpt"
    if not ckpt_path.is_file():
        raise SystemExit(f"open_loop: no checkpoint at {ckpt_path}")
    checkpoint = torch.load(ckpt_path, map_location="cpu", weights_only=True)
    agent = Agent.load_from_checkpoint(ckpt_path, map_location="cpu", weights_only=True).eval()
    world_model = agent.world_model
    sampler = world_model.dynamics.sampler
    schedules = a.schedules or [(sampler.num_steps, sampler.sigma_min)]
    seg = real_segments(a.run, checkpoint, a.segments, world_model.dynamics.num_conditioning + a.steps, a.seed)
    n = world_model.dynamics.num_conditioning
    with torch.no_grad():
        z = world_model.encode(seg["obs"])  # (B, L, *S), once for every schedule
        real = reward_accuracy(world_model, z, seg["action"], seg["reward"], n)
        results = {f"{steps}:{sigma_min:g}": open_loop(world_model, seg, z, steps, sigma_min) | {"reward_accuracy_real": real}
                   for steps, sigma_min in schedules}
    if a.json:
        print(json.dumps(results, indent=2))
        return 0
    print(f"{'schedule':<12}{'latent error / variance, imagined steps 1..' + str(a.steps):<58}{'R acc (imag / real)':>20}")
    for name, r in results.items():
        errors = " ".join(f"{e:.3f}" for e in r["latent_error"])
        print(f"{name:<12}{errors:<58}{r['reward_accuracy_imagined']:>9.2f} / {r['reward_accuracy_real']:.2f}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
