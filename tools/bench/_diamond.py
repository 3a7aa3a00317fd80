"""DIAMOND's own code as a `tools/bench/train_steps.py` variant: its Atari agent, optimizers and training steps, timed like ours.

DIAMOND's source comes from `--diamond-src` (imported by `tools.parity._theirs.import_diamond`). The agent has
DIAMOND's Atari sizes (config/agent/default.yaml) and 18 actions; each step is what its `Trainer.train_component`
does for one batch (forward, backward, grad-norm clip, AdamW from its `configure_opt`, its warm-up schedule), and
the imagined rollout is one `env_loop.send(15)` of its `WorldModelEnv`, without gradient. Eager mode, as ours
(DIAMOND's `compile_wm` is off here: it would compile only DIAMOND's side).
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import torch

from tools.parity._theirs import Loader, import_diamond

BATCH, NUM_ACTIONS = 32, 18


def build(src: Path, device: torch.device, batches: dict[str, dict[str, Any]], end_rate: float | None = None
          ) -> tuple[torch.nn.Module, dict[str, Any], dict]:
    """DIAMOND's agent on `device`, its optimizers per phase and its step functions on our benchmark's `batches`;
    `end_rate`: imagined rows end with this probability per step instead of where its untrained R says."""
    d = import_diamond(src)
    from agent import Agent, AgentConfig
    from utils import get_lr_sched

    ac_cfg = d.ac_module
    cfg = AgentConfig(
        denoiser=d.DenoiserConfig(inner_model=d.InnerModelConfig(img_channels=3, num_steps_conditioning=4, cond_channels=256,
                                                                  depths=[2, 2, 2, 2], channels=[64, 64, 64, 64],
                                                                  attn_depths=[0, 0, 0, 0]),
                                  sigma_data=0.5, sigma_offset_noise=0.3),
        rew_end_model=d.RewEndModelConfig(lstm_dim=512, img_channels=3, img_size=64, cond_channels=128, depths=[2, 2, 2, 2],
                                          channels=[32, 32, 32, 32], attn_depths=[0, 0, 0, 0]),
        actor_critic=ac_cfg.ActorCriticConfig(lstm_dim=512, img_channels=3, img_size=64, channels=[32, 32, 64, 64],
                                              down=[1, 1, 1, 1]),
        num_actions=NUM_ACTIONS)
    agent = Agent(cfg).to(device)
    starts = batches["actor_critic"]
    pixels = {name: to_diamond(d, batch) for name, batch in batches.items()}
    loader = Loader(pixels["actor_critic"].obs.repeat(64, 1, 1, 1, 1), starts["action"].repeat(64, 1), BATCH)
    env_cfg = d.WorldModelEnvConfig(horizon=15, num_batches_to_preload=64,
                                    diffusion_sampler=d.DiffusionSamplerConfig(num_steps_denoising=3))
    env = d.WorldModelEnv(agent.denoiser, agent.rew_end_model, loader, env_cfg)
    if end_rate is not None:
        ended_at_rate(env, end_rate)
    agent.setup_training(d.SigmaDistributionConfig(loc=-0.4, scale=1.2, sigma_min=2e-3, sigma_max=20),
                         ac_cfg.ActorCriticLossConfig(backup_every=15, gamma=0.985, lambda_=0.95, weight_value_loss=1.0,
                                                      weight_entropy_loss=0.001), env)
    optims = {}
    components = (("dynamics", agent.denoiser, 1e-2, 1.0), ("reward_end", agent.rew_end_model, 1e-2, 100.0),
                  ("actor_critic", agent.actor_critic, 0.0, 100.0))
    for phase, model, decay, clip in components:
        optimizer = d.configure_opt(model, 1e-4, decay, 1e-8)
        optims[phase] = (optimizer, get_lr_sched(optimizer, 100), model, clip)

    def update(phase: str, batch: Any) -> Any:
        optimizer, scheduler, model, clip = optims[phase]

        def step() -> None:
            model.train()
            optimizer.zero_grad()
            loss, _ = model(batch) if batch is not None else model()
            loss.backward()
            torch.nn.utils.clip_grad_norm_(model.parameters(), clip)
            optimizer.step()
            scheduler.step()
        return step

    def rollout() -> None:
        with torch.no_grad():
            agent.actor_critic.env_loop.send(15)

    steps = {"wm_update_s": update("dynamics", pixels["dynamics"]),
             "reward_update_s": update("reward_end", pixels["reward_end"]),
             "imagine_s": rollout,
             "actor_critic_update_s": update("actor_critic", None)}
    return agent, {k: v[:2] for k, v in optims.items()}, steps


def ended_at_rate(env: Any, rate: float) -> None:
    """`WorldModelEnv.predict_rew_end` with its terminations drawn at `rate` per row and step (rewards unchanged)."""
    predict = env.predict_rew_end
    generator = torch.Generator().manual_seed(0)

    def fixed_end(next_obs: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        rew, end = predict(next_obs)
        return rew, (torch.rand(end.shape, generator=generator) < rate).to(end)

    env.predict_rew_end = fixed_end


def to_diamond(d: Any, batch: dict[str, Any]) -> Any:
    """One of our benchmark batches as DIAMOND's `Batch`: frames as floats in [-1, 1], final frames in `info`."""
    obs = batch["obs"].float().div(255).mul(2).sub(1)  # (B, L, 3, H, W)
    info = [{"final_observation": obs[i, -1]} for i in range(obs.shape[0])]
    return d.Batch(obs=obs, act=batch["action"], rew=batch["reward"], end=batch["terminated"].long(),
                   trunc=batch["truncated"].long(), mask_padding=batch["mask_step"], info=info, segment_ids=None)


def params(agent: torch.nn.Module) -> dict[str, int]:
    """Parameter counts of DIAMOND's denoiser, reward/end model and actor-critic."""
    return {"encoder": 0, "denoiser": sum(p.numel() for p in agent.denoiser.parameters()),
            "reward_end": sum(p.numel() for p in agent.rew_end_model.parameters()),
            "actor_critic": sum(p.numel() for p in agent.actor_critic.parameters())}
