"""D alone on a frozen E: how fast each variant of the dynamics learns the next latent and the action's effect.

    python -m tools.analysis.dynamics_lab runs/wm-Boxing --train datasets/Boxing/train \\
        --heldout datasets/Boxing/heldout --updates 1500 \\
        --variant "paper=" --variant "MSE=--config configs/ablations/mse.yaml"

RUN is a world-model run (`configs/atari_cpu_world_model.yaml`): its E (last checkpoint, or a freshly initialised
one with `--random-encoder`) encodes every episode of the two recorded datasets once and stays frozen. Each
`--variant LABEL=ARGS` builds the run's config with `jedi fit` arguments ARGS on top (`jedi fit`'s own parser),
and trains only its D on segments of the training latents (the config's D batch, segment length and optimizer),
so variants of D are compared on the same latents, in minutes, without E moving under them. Every
`--eval-every` updates, on the same held-out windows of 4 real latents and the next one:

- `hold`: the latent MSE of the last context latent held still against the next one (a model of no dynamics);
- `mean`: D's conditional mean, its denoised estimate at the sampler's sigma_max from noise of that scale (the
  prediction itself for a deterministic D): below `hold` when D has learnt some of the dynamics;
- `sample`: D's one-step imagined latent (the configured sampler);
- `mean_move`, `sample_move`: how far those move when the last action is another window's.
"""

from __future__ import annotations

import argparse
import json
import random
import shlex
import sys
import tempfile
import time
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np
import torch
import yaml

from jedi.datamodules.replay import ReplayError, open_recorded
from jedi.models.dynamics.latent_mse import LatentMSE
from tools.bench.config_cost import build

Episode = tuple[torch.Tensor, torch.Tensor]  # latents (L, *S), actions (L - 1,)


@torch.no_grad()
def latent_episodes(dynamics: Any, replay: Any) -> list[Episode]:
    """Every episode of a recorded replay encoded by `dynamics`' E, with its actions."""
    episodes = []
    for k in range(len(replay.lengths)):
        episode = replay.episode(k)
        obs = torch.as_tensor(episode["obs"]).permute(0, 3, 1, 2)[None]  # (1, L, 3, H, W)
        episodes.append((dynamics.encode(obs)[0], torch.as_tensor(episode["action"]).long()))
    return episodes


def segments(episodes: list[Episode], length: int, batch_size: int, rng: random.Random) -> tuple[torch.Tensor, torch.Tensor]:
    """`batch_size` segments of `length` latents inside one episode each: (B, length, *S), actions (B, length - 1)."""
    usable = [e for e in episodes if len(e[0]) >= length]
    if not usable:
        raise ValueError(f"no episode holds {length} frames")
    zs, actions = [], []
    for _ in range(batch_size):
        z, a = usable[rng.randrange(len(usable))]
        start = rng.randrange(len(z) - length + 1)
        zs.append(z[start:start + length])
        actions.append(a[start:start + length - 1])
    return torch.stack(zs), torch.stack(actions)


def mse(a: torch.Tensor, b: torch.Tensor) -> float:
    """The mean over the batch of each row's mean squared error."""
    return (a - b).pow(2).flatten(1).mean(1).mean().item()


@torch.no_grad()
def probe(dynamics: Any, z: torch.Tensor, actions: torch.Tensor, seed: int = 0) -> dict[str, float]:
    """hold, mean, sample and their moves under another window's last action, on windows z (B, n + 1, *S)."""
    n = dynamics.num_conditioning
    cond, target, act = z[:, :n], z[:, n], actions[:, :n]  # (B, n, *S), (B, *S), (B, n)
    other = act.clone()
    other[:, -1] = act[torch.randperm(len(act), generator=torch.Generator().manual_seed(seed)), -1]

    def sample(a: torch.Tensor) -> torch.Tensor:
        return dynamics.imagine_step(cond, a, torch.Generator().manual_seed(seed + 1))  # (B, *S)

    if isinstance(dynamics, LatentMSE):
        mean = sample
    else:
        sigma_max = dynamics.sampler.sigma_max
        noise = sigma_max * torch.randn(target.shape, generator=torch.Generator().manual_seed(seed + 2))  # (B, *S)
        sigma = torch.full((len(target),), sigma_max)

        def mean(a: torch.Tensor) -> torch.Tensor:
            return dynamics.from_diffusion(dynamics.denoise(noise, sigma, cond, a), cond)  # (B, *S)

    m_real, m_other, s_real, s_other = mean(act), mean(other), sample(act), sample(other)
    return {"hold": mse(cond[:, -1], target), "mean": mse(m_real, target), "mean_move": mse(m_real, m_other),
            "sample": mse(s_real, target), "sample_move": mse(s_real, s_other)}


FIT_ONLY_KEYS = ("ckpt_path", "weights_only", "overwrite")  # keys of a saved fit config that only `jedi fit` takes


def run_config(run: Path, directory: Path) -> Path:
    """The run's saved config.yaml without the keys of the fit command itself, written into `directory`."""
    config = yaml.safe_load((run / "config.yaml").read_text())
    path = directory / "config.yaml"
    path.write_text(yaml.safe_dump({k: v for k, v in config.items() if k not in FIT_ONLY_KEYS}))
    return path


def train_variant(label: str, args: list[str], run: Path, data: dict[str, Any], a: argparse.Namespace) -> dict[str, Any]:
    """Train one variant's D on the frozen latents; its probes every `eval_every` updates."""
    torch.manual_seed(a.seed)
    with tempfile.TemporaryDirectory(prefix="dynamics_lab_") as tmp:
        agent, datamodule, _, _ = build(["--config", str(run_config(run, Path(tmp))), *args,
                                         "--trainer.default_root_dir", tmp])
    dynamics = agent.world_model.dynamics
    if not a.random_encoder:
        encoder = {k.removeprefix("world_model.dynamics.encoder."): v for k, v in data["state_dict"].items()
                   if k.startswith("world_model.dynamics.encoder.")}
        dynamics.encoder.load_state_dict(encoder)
    dynamics.encoder.requires_grad_(False)
    train, heldout = latent_episodes(dynamics, data["train"]), latent_episodes(dynamics, data["heldout"])
    phase = datamodule.phases["dynamics"]
    optimizer, scheduler = agent.world_model.make_optimizers()["dynamics"]
    max_norm = agent.world_model.optim.dynamics.max_grad_norm
    params = [p for p in dynamics.parameters() if p.requires_grad]
    rng = random.Random(a.seed)
    windows = segments(heldout, dynamics.num_conditioning + 1, a.windows, random.Random(a.seed + 1))
    history, losses, start = [], [], time.perf_counter()
    for update in range(1, a.updates + 1):
        z, actions = segments(train, phase.segment_length, phase.batch_size, rng)
        mask = torch.ones(z.shape[:2], dtype=torch.bool)
        loss, _ = dynamics.sequence_loss(z, {"action": actions, "mask_obs": mask})
        optimizer.zero_grad(set_to_none=True)
        loss.backward()
        torch.nn.utils.clip_grad_norm_(params, max_norm)
        optimizer.step()
        scheduler.step()
        losses.append(loss.item())
        if update % a.eval_every == 0 or update == a.updates:
            history.append({"update": update, "loss": float(np.mean(losses[-a.eval_every:])),
                            "seconds": time.perf_counter() - start, **probe(dynamics, *windows, seed=a.seed)})
            print(f"{label}: update {update}/{a.updates} mean {history[-1]['mean']:.5f} "
                  f"hold {history[-1]['hold']:.5f}", file=sys.stderr, flush=True)
    return {"label": label, "args": args, "latents": latent_scales(train), "history": history}


def latent_scales(episodes: list[Episode]) -> dict[str, float]:
    """The latents' standard deviation and that of their frame-to-frame change (for `state_scale`, `cond_scale`)."""
    z = torch.cat([e[0] for e in episodes])  # (N, *S)
    change = torch.cat([e[0][1:] - e[0][:-1] for e in episodes])  # (N - episodes, *S)
    return {"std": z.std().item(), "change_std": change.std().item()}


def table(results: list[dict[str, Any]]) -> str:
    """Each variant's probes at every evaluation as a Markdown table."""
    scales = results[0]["latents"] if results else {"std": float("nan"), "change_std": float("nan")}
    lines = [f"E's latents: standard deviation {scales['std']:.3f}, frame-to-frame change {scales['change_std']:.3f}", "",
             "| variant | update | loss | hold | mean | mean_move | sample | sample_move |", "|---|---|---|---|---|---|---|---|"]
    for r in results:
        for h in r["history"]:
            lines.append(f"| {r['label']} | {h['update']} | {h['loss']:.4f} | {h['hold']:.5f} | {h['mean']:.5f} "
                         f"| {h['mean_move']:.5f} | {h['sample']:.5f} | {h['sample_move']:.5f} |")
    return "\n".join(lines)


def main(argv: Sequence[str] | None = None) -> int:
    """Train every variant's D on the run's frozen latents and print the table (or JSON)."""
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("run", type=Path, help="a world-model run (config.yaml, checkpoints/last.ckpt)")
    p.add_argument("--train", type=Path, required=True, help="the recorded training dataset")
    p.add_argument("--heldout", type=Path, required=True, help="the recorded held-out dataset")
    p.add_argument("--variant", action="append", default=[], metavar="LABEL=ARGS",
                   help="the run's config with these `jedi fit` arguments on top (repeatable; default: the run's own)")
    p.add_argument("--updates", type=int, default=1500, help="D updates per variant")
    p.add_argument("--eval-every", type=int, default=500, help="updates between two probes")
    p.add_argument("--windows", type=int, default=512, help="held-out windows probed")
    p.add_argument("--random-encoder", action="store_true", help="a freshly initialised frozen E, not the run's")
    p.add_argument("--seed", type=int, default=0, help="weights, segments and probe noise")
    p.add_argument("--threads", type=int, default=1, help="torch threads (default 1: one core)")
    p.add_argument("--json", action="store_true", help="print one JSON object instead of the table")
    a = p.parse_args(argv)
    torch.set_num_threads(a.threads)
    checkpoint = a.run / "checkpoints" / "last.ckpt"
    if not (a.run / "config.yaml").is_file() or not checkpoint.is_file():
        print(f"dynamics_lab: {a.run} is not a run (config.yaml and checkpoints/last.ckpt needed)", file=sys.stderr)
        return 2
    try:
        data = {"train": open_recorded(a.train), "heldout": open_recorded(a.heldout),
                "state_dict": torch.load(checkpoint, map_location="cpu", weights_only=True)["state_dict"]}
        specs = [spec.partition("=") for spec in a.variant] or [("run", "=", "")]
        if any(not sep or not label for label, sep, _ in specs):
            raise ValueError(f"--variant wants LABEL=ARGS, got {a.variant}")
        results = [train_variant(label, shlex.split(args), a.run, data, a) for label, _, args in specs]
    except (ReplayError, ValueError, RuntimeError) as err:
        print(f"dynamics_lab: {err}", file=sys.stderr)
        return 2
    print(json.dumps({"run": str(a.run), "updates": a.updates, "variants": results}, indent=1) if a.json else table(results))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
