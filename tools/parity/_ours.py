"""Our side of tools/parity/diamond_parity.py: our models with DIAMOND's weights mapped onto them, every compared quantity
computed by our code, and what our configs build."""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

import torch

from jedi.agent.actor_critic import ActorCriticConfig, state_encoder
from jedi.agent.imagination import ImaginationStream
from jedi.agent.world_model import RewardEndConfig, WorldModel
from jedi.models.actor_critic_loss import actor_critic_loss
from jedi.models.actor_critic_net import ActorCriticNet
from jedi.models.diamond_state import actor_critic_key, denoiser_key, mapped, reward_end_keys, small_encoder_key
from jedi.models.dynamics import DiffusionConfig, LatentDiffusion, PixelDiffusion
from jedi.models.returns import lambda_returns
from tools.parity._inputs import ROOT, SEED, SEGMENT_CASES, SEGMENT_LENGTHS, grads, make_inputs

BASE, PIXEL = ROOT / "configs" / "jedi.yaml", ROOT / "configs" / "ablations" / "pixel_diffusion.yaml"


def our_models(size: dict[str, Any], weights: dict[str, dict[str, torch.Tensor]]) -> dict[str, Any]:
    """Our pixel and JEDI models with DIAMOND's weights mapped onto them (strict loads)."""
    a, f, p, j = size["actions"], size["frame"], size["pixel"], size["jedi"]
    pixel = PixelDiffusion(a, channels=p["channels"], depths=p["depths"], attention=[False] * len(p["depths"]),
                           cond_dim=p["cond"], frame_size=f)
    pixel.denoiser.load_state_dict(mapped(weights["pixel/denoiser"], denoiser_key))
    pixel_wm = WorldModel(pixel, a, RewardEndConfig(p["r_channels"][0], p["r_depths"], p["r_cond"], p["lstm"], pair=True,
                                                    downsample=True, attention=True))
    pixel_r = weights["pixel/reward_end"]
    pixel_wm.reward_end.load_state_dict(mapped(pixel_r, reward_end_keys(list(pixel_r)).__getitem__))
    encoder, features = state_encoder((3, f, f), ActorCriticConfig(encoder_channels=p["ac_channels"]))
    pixel_ac = ActorCriticNet(a, features, p["lstm"], encoder)
    pixel_ac.load_state_dict(mapped(weights["pixel/actor_critic"], actor_critic_key))

    down = 2 ** sum(j["e_down"])
    jedi = LatentDiffusion(a, encoder_channels=j["e_channels"], encoder_downsample=[bool(d) for d in j["e_down"]],
                           channels=j["channels"], depths=j["depths"], attention=[False], cond_dim=j["cond"], frame_size=f,
                           diffusion=DiffusionConfig(random_switch=1.0))
    jedi.encoder.load_state_dict(mapped(weights["jedi/encoder"], small_encoder_key))
    jedi.denoiser.load_state_dict(mapped(weights["jedi/denoiser"], denoiser_key))
    jedi_wm = WorldModel(jedi, a, RewardEndConfig(j["r_channels"], j["r_depths"], j["r_cond"], j["lstm"]))
    jedi_r = weights["jedi/reward_end"]
    jedi_wm.reward_end.load_state_dict(mapped(jedi_r, reward_end_keys(list(jedi_r)).__getitem__))
    jedi_ac = ActorCriticNet(a, j["e_channels"][-1] * (f // down) ** 2, j["lstm"])
    jedi_ac.load_state_dict(mapped(weights["jedi/actor_critic"], actor_critic_key))
    return {"pixel": pixel_wm, "pixel_ac": pixel_ac, "jedi": jedi_wm, "jedi_ac": jedi_ac}


def starts_from(segments: dict[str, torch.Tensor]) -> Callable[[int], dict[str, torch.Tensor]]:
    """Imagination starts handed out in order, as DIAMOND's preloaded initial conditions are."""
    position = 0

    def starts(n: int) -> dict[str, torch.Tensor]:
        nonlocal position
        out = {k: v[position:position + n] for k, v in segments.items()}
        position += n
        return out

    return starts


def our_outputs(size: dict[str, Any], weights: dict[str, dict[str, torch.Tensor]], seed: int = SEED) -> dict[str, Any]:
    """Every compared quantity computed by our code."""
    inputs, m = make_inputs(size, seed), our_models(size, weights)
    out: dict[str, Any] = {}
    for name in ("pixel", "jedi"):
        wm, ac = m[name], m[f"{name}_ac"]
        dyn = wm.dynamics
        wm_batch = inputs["wm"]
        with torch.no_grad():
            states = dyn.encode(wm_batch["obs"], wm_batch["mask_obs"])  # (B, 6, *S)
        if name == "jedi":
            out["jedi/encoder"] = states
        cond, act = states[:, :4], wm_batch["action"][:, :4]
        noisy = inputs[f"noisy/{name}"]
        sigma = inputs["sigma"]
        with torch.no_grad():
            out[f"{name}/denoiser_F"] = dyn.network(noisy, dyn.noise.total_sigma(sigma), cond, act)
            out[f"{name}/denoised"] = dyn.denoise(noisy, sigma, cond, act)
            for churn in (0.0, 1.0):
                dyn.sampler = type(dyn.sampler)(3, s_churn=churn)
                torch.manual_seed(seed + 1)
                out[f"{name}/sample" + ("_churn" if churn else "")] = dyn.imagine_step(cond, act)
            dyn.sampler = type(dyn.sampler)(3)
        torch.manual_seed(seed + 2)
        loss, _ = wm.dynamics_loss(wm_batch)
        loss.backward()
        out[f"{name}/loss"] = loss.detach()
        out[f"{name}/loss_grads"] = grads(wm.dynamics)
        r = inputs["r"]
        loss, _ = wm.reward_end_loss(r)
        loss.backward()
        z = dyn.encode(r["obs"], r["mask_obs"]).detach()
        with torch.no_grad():
            nxt = z[:, 1:] if wm.reward_end.pair else None
            rew, end, _ = wm.reward_end(z[:, :-1] if wm.reward_end.pair else z, r["action"][:, :-1] if wm.reward_end.pair
                                        else r["action"], nxt)
        out[f"{name}/reward_logits"], out[f"{name}/end_logits"] = rew, end
        out[f"{name}/reward_end_loss"] = loss.detach()
        out[f"{name}/reward_end_grads"] = {f"reward_end.{k}": v for k, v in grads(wm.reward_end).items()}
        if name == "jedi":
            out[f"{name}/reward_end_grads"] |= {f"dynamics.encoder.{k}": v for k, v in grads(dyn.encoder).items()}
        wm.zero_grad(set_to_none=True)
        with torch.no_grad():
            hx = ac.initial_state(states.shape[0], "cpu")
            logits, values = [], []
            for t in range(states.shape[1]):
                lg, v, hx = ac(states[:, t], hx)
                logits.append(lg)
                values.append(v)
        out[f"{name}/ac_logits"], out[f"{name}/ac_values"] = torch.stack(logits, 1), torch.stack(values, 1)
        stream = ImaginationStream(size["batch"], size["horizon"])
        starts = starts_from(inputs["starts"])
        for call in range(2):
            torch.manual_seed(seed + 3 + call)
            traj = stream.rollout(wm, ac, starts, size["horizon"])
            returns = lambda_returns(traj.reward, traj.terminated, traj.truncated, traj.next_values)
            loss, _ = actor_critic_loss(traj.logits, traj.actions, traj.values, returns)
            loss.backward()
            key = f"{name}/imagination{call + 1}"
            out |= {f"{key}/actions": traj.actions.float(), f"{key}/reward": traj.reward, f"{key}/end": traj.terminated,
                    f"{key}/trunc": traj.truncated, f"{key}/values": traj.values.detach(), f"{key}/lambda_returns": returns,
                    f"{key}/loss": loss.detach(), f"{key}/grads": grads(ac)}
    ret = inputs["returns"]
    out["lambda_returns"] = lambda_returns(ret["reward"], ret["end"], ret["trunc"], ret["value"])
    return out


def our_segments(draws: int = 200_000) -> dict[str, dict[str, float]]:
    """The same frequencies from our `draw_segments`."""
    import numpy as np

    from jedi.datamodules.sampling import draw_segments

    out = {}
    for case, (length, beyond) in SEGMENT_CASES.items():
        episodes, start = draw_segments(np.array(SEGMENT_LENGTHS), np.random.default_rng(SEED), draws, length,
                                        beyond_end=beyond, recency=None)
        keys, counts = np.unique(np.stack([episodes, start], 1), axis=0, return_counts=True)
        out[case] = {f"{e},{s}": c / draws for (e, s), c in zip(keys.tolist(), counts.tolist(), strict=True)}
    return out


def our_configs() -> dict[str, dict[str, Any]]:
    """configs/jedi.yaml and the pixel baseline over it, parsed as `jedi fit` parses them, as {dotted key: value}."""
    import tempfile

    from jedi.cli.fit import make_cli

    out = {}
    with tempfile.TemporaryDirectory() as tmp:
        for name, files in (("jedi", [BASE]), ("pixel", [BASE, PIXEL])):
            args = [a for f in files for a in ("--config", str(f))]
            out[name] = flatten(make_cli([*args, "--trainer.default_root_dir", tmp], run=False).config)
    return out


def flatten(cfg: Any, prefix: str = "") -> dict[str, Any]:
    """A parsed config as {dotted key: value}."""
    out: dict[str, Any] = {}
    for key, value in cfg.items():
        if hasattr(value, "items") and not isinstance(value, dict):
            out |= flatten(value, f"{prefix}{key}.")
        elif isinstance(value, dict):
            out |= flatten(value, f"{prefix}{key}.") if value else {f"{prefix}{key}": value}
        else:
            out[f"{prefix}{key}"] = value
    return out


def our_structure() -> dict[str, Any]:
    """Parameter shapes and weight-decayed names of our modules built from the configs (18 actions, as DIAMOND's figures)."""
    from jedi.agent.optim import no_decay_ids
    from tools.bench.train_steps import VARIANTS, build_agent

    jedi, pixel = build_agent(VARIANTS["jedi"]), build_agent(VARIANTS["pixel_diffusion"])
    modules = {"pixel/denoiser": pixel.world_model.dynamics.denoiser, "pixel/reward_end": pixel.world_model.reward_end,
               "pixel/actor_critic": pixel.actor_critic.net, "jedi/encoder": jedi.world_model.dynamics.encoder,
               "jedi/denoiser": jedi.world_model.dynamics.denoiser, "jedi/reward_end": jedi.world_model.reward_end,
               "jedi/actor_critic": jedi.actor_critic.net}
    shapes = {name: {k: list(v.shape) for k, v in m.state_dict().items()} for name, m in modules.items()}
    decayed = {name: sorted(n for n, p in m.named_parameters() if id(p) not in no_decay_ids(m)) for name, m in modules.items()}
    return {"shapes": shapes, "decayed": decayed}
