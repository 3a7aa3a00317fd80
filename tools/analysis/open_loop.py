"""Open-loop accuracy of a run's world model on its own replay, for one or more imagination schedules.

    python -m tools.analysis.open_loop runs/Catch-seed1                          # the config's schedule, 200 segments
    python -m tools.analysis.open_loop runs/Catch-seed1 --schedules 3:0.002,2:0.283,1:0.002 --json
    python -m tools.analysis.open_loop runs/Catch-seed1 --ckpt epoch0010      # a periodic checkpoint, with its replay

From each of `--segments` random real segments, D is conditioned on the first `num_conditioning` encoded frames
and the real actions and imagines the next `--steps` latents open loop (each from its own earlier predictions);
a schedule `N:SIGMA_MIN` is N sampler calls on the Karras levels from sigma_max down to SIGMA_MIN, then 0. Printed
per schedule: the imagined latents' mean squared error against the encoded real frames, as a fraction of the
real latents' variance, at each imagined step; and R's accuracy on the segment's non-zero real rewards, from the
imagined latents and (for reference) from the encoded real ones; `--json` adds the same split by the reward's
sign, R's termination accuracy and its predicted return against the true one. It is
`jedi.agent.open_loop.open_loop_report`, which `jedi fit` logs every epoch
as `diagnostics/*` (docs/diagnostics.md). Loads `checkpoints/<--ckpt>.ckpt` (weights_only; default `last`) and
the replay as it stood at that checkpoint.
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

from jedi.agent.agent import Agent
from jedi.agent.open_loop import open_loop_report, open_loop_segments
from jedi.agent.world_model import WorldModel
from jedi.cli.fit import set_cpu_threads
from jedi.datamodules.replay import replay_at_checkpoint
from jedi.run.checkpoints import checkpoint_path


def with_schedule(world_model: WorldModel, seg: dict[str, torch.Tensor], num_steps: int, sigma_min: float) -> dict[str, Any]:
    """`open_loop_report` of the world model with its sampler set to num_steps calls down to sigma_min."""
    dynamics = world_model.dynamics
    saved = dynamics.sampler
    dynamics.sampler = dataclasses.replace(saved, num_steps=num_steps, sigma_min=sigma_min)
    try:
        return open_loop_report(world_model, seg, torch.Generator().manual_seed(0))
    finally:
        dynamics.sampler = saved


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
    p.add_argument("run", type=Path, help="a run directory (checkpoints/, replay/)")
    p.add_argument("--schedules", type=lambda s: [schedule(x) for x in s.split(",")], default=None,
                   help="comma-separated N:SIGMA_MIN (default: the run's own sampler)")
    p.add_argument("--segments", type=int, default=200, help="random real segments")
    p.add_argument("--steps", type=int, default=6, help="imagined steps per segment")
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--ckpt", default="last", help="a checkpoint in RUN/checkpoints by name, or a path (default last)")
    p.add_argument("--json", action="store_true", help="print one JSON object")
    a = p.parse_args()
    set_cpu_threads()
    ckpt_path = checkpoint_path(a.run, a.ckpt)
    if not ckpt_path.is_file():
        raise SystemExit(f"open_loop: no checkpoint at {ckpt_path}")
    checkpoint = torch.load(ckpt_path, map_location="cpu", weights_only=True)
    agent = Agent.load_from_checkpoint(ckpt_path, map_location="cpu", weights_only=True).eval()
    world_model = agent.world_model
    sampler = world_model.dynamics.sampler
    schedules = a.schedules or [(sampler.num_steps, sampler.sigma_min)]
    length = world_model.dynamics.num_conditioning + a.steps
    seg = open_loop_segments(replay_at_checkpoint(a.run, checkpoint), np.random.default_rng(a.seed), a.segments, length)
    if seg is None:
        raise SystemExit(f"open_loop: no episode in {a.run / 'replay'} has {length - 1} steps")
    results = {f"{steps}:{sigma_min:g}": with_schedule(world_model, seg, steps, sigma_min) for steps, sigma_min in schedules}
    if a.json:
        print(json.dumps(results, indent=2))
        return 0
    print(f"{'schedule':<12}{'latent error / variance, imagined steps 1..' + str(a.steps):<58}{'R acc (imag / real)':>20}")
    for name, r in results.items():
        errors = " ".join(f"{e:.3f}" for e in r["latent_error"])
        print(f"{name:<12}{errors:<58}{r['imagined']['reward_accuracy']:>9.2f} / {r['real']['reward_accuracy']:.2f}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
