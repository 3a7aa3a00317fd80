"""Numerical parity with DIAMOND's code: the same weights, inputs and noise through DIAMOND's modules and ours.

    python tools/diamond_parity.py --diamond-src ~/src/diamond              # the paper's model sizes, a table
    python tools/diamond_parity.py --diamond-src ~/src/diamond --json       # {quantity: max_abs_diff}
    python tools/diamond_parity.py --diamond-src ~/src/diamond --small --record tests/data/diamond_parity.pt

DIAMOND's source (eloialonso/diamond, its `src/` on the path) is imported from `--diamond-src`; it needs
`pip install torcheval wandb hydra-core tqdm` beside this project. Its modules are built with a seeded init, their
state dicts are mapped onto ours (`jedi.models.diamond_state`) and the inputs come from seeded generators, so
both sides see the same numbers; every sampled quantity (noise, sigma, actions, rewards, ends) is drawn from the
global torch RNG, seeded before each side, in the order both codes draw it.

Compared for the pixel baseline (DIAMOND's own models): F's output, one denoised estimate, a 3-step sample with and
without S_churn 1, the two-term denoising loss on segments with padding and its gradients, R's logits, loss and
gradients on segments with an episode end and padding past it, the actor-critic's outputs over a sequence,
λ-returns, and two actor-critic updates of imagination (DIAMOND's `WorldModelEnv` and `env_loop`, episodes ending
and restarting inside and across them): actions, rewards, ends, λ-returns, loss and gradients. For JEDI, the
same on 16-channel latents with DIAMOND's classes changed only as the paper changes them: D is DIAMOND's
`InnerModel` at depths [1], channels [160] with the clamp s tanh(x / s) in place of pixel quantization, E is
DIAMOND's actor-critic encoder, R reads z_t without downsampling, the actor-critic reads the flattened latent, and
the loss's targets are detached (the random switch is on, as in DIAMOND's loop, so both sides condition the
second term on D's prediction).

`--record FILE` stores DIAMOND's weights (its own parameter names), the seeds and DIAMOND's outputs, so the default
test suite (tests/test_diamond_parity.py) checks our side against them without DIAMOND present. The exit status is
1 when any quantity is over its tolerance.
"""

from __future__ import annotations

import argparse
import json
import math
import sys
from collections.abc import Callable, Iterator
from pathlib import Path
from types import SimpleNamespace
from typing import Any

import torch
from torch import nn

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from jedi.actor_critic import ActorCriticConfig, state_encoder  # noqa: E402
from jedi.imagination import ImaginationStream  # noqa: E402
from jedi.models.actor_critic import ActorCriticNet  # noqa: E402
from jedi.models.actor_critic_loss import actor_critic_loss  # noqa: E402
from jedi.models.diamond_state import (  # noqa: E402
    actor_critic_key,
    denoiser_key,
    mapped,
    reward_end_keys,
    small_encoder_key,
)
from jedi.models.dynamics import LatentDiffusion, PixelDiffusion  # noqa: E402
from jedi.models.encoder import to_pixels  # noqa: E402
from jedi.models.returns import lambda_returns  # noqa: E402
from jedi.models.reward_end import RewardEndModel, reward_end_loss  # noqa: E402
from jedi.world_model import RewardEndConfig, WorldModel  # noqa: E402

TOLERANCE = 1e-5  # float32
# Quantities on the uint8 grid of DIAMOND's quantized frames: where the two codes' float rounding differs in the
# last bit next to a level boundary, one pixel lands one level (2/255) away; the propagated difference stays below
# QUANTIZED_TOLERANCE on the tiny share of pixels that flip. Every other quantity must be within TOLERANCE.
QUANTIZED = ("pixel/sample", "pixel/sample_churn")
QUANTIZED_TOLERANCE = 0.05
QUANTIZED_SHARE = 1e-3  # at most this share of the elements may differ by more than TOLERANCE

# Model sizes: the paper's (DIAMOND's Atari defaults and the paper's JEDI) and a small set for the recorded test.
SIZES = {
    "paper": {"actions": 18, "frame": 64, "batch": 4, "horizon": 15,
              "pixel": {"channels": [64, 64, 64, 64], "depths": [2, 2, 2, 2], "cond": 256,
                        "r_channels": [32] * 4, "r_depths": [2] * 4, "r_cond": 128, "lstm": 512, "ac_channels": [32, 32, 64, 64]},
              "jedi": {"e_channels": [32, 32, 32, 16], "e_down": [1, 1, 1, 0], "channels": [160], "depths": [1], "cond": 256,
                       "r_channels": 32, "r_depths": [2] * 4, "r_cond": 128, "lstm": 512}},
    "small": {"actions": 3, "frame": 16, "batch": 4, "horizon": 5,
              "pixel": {"channels": [4, 4], "depths": [1, 1], "cond": 8, "r_channels": [4, 4, 4], "r_depths": [1, 1, 1],
                        "r_cond": 4, "lstm": 8, "ac_channels": [4, 4]},
              "jedi": {"e_channels": [4, 4], "e_down": [1, 1], "channels": [4], "depths": [1], "cond": 8,
                       "r_channels": 4, "r_depths": [1], "r_cond": 4, "lstm": 8}},
}
SEED = 0


# ----------------------------------------------------------------------------------------------------- inputs


def make_inputs(size: dict[str, Any], seed: int = SEED) -> dict[str, Any]:
    """Seeded uint8 segments with padding and episode ends, as our replay yields them, for every comparison."""
    g = torch.Generator().manual_seed(seed)
    b, f, a = size["batch"], size["frame"], size["actions"]

    def frames(*shape: int) -> torch.Tensor:
        return torch.randint(0, 256, (*shape, 3, f, f), dtype=torch.uint8, generator=g)

    wm_mask = torch.ones(b, 6, dtype=torch.bool)
    wm_mask[0, :2] = False  # segment 0 starts 2 frames before its episode: gray padding in the conditioning
    wm_mask[1, :5] = False  # segment 1's first target is padding (masked out of the loss)
    r_len = 8
    r_step = torch.ones(b, r_len, dtype=torch.bool)
    r_obs_mask = torch.ones(b, r_len, dtype=torch.bool)
    terminated = torch.zeros(b, r_len, dtype=torch.bool)
    terminated[0, 4] = True  # episode 0 ends at step 4: its final observation is frame 5, then padding
    r_step[0, 5:] = False
    r_obs_mask[0, 6:] = False
    r_step[1, :2] = r_obs_mask[1, :2] = False  # segment 1 starts before its episode
    starts_mask = torch.ones(40 * b, 4, dtype=torch.bool)
    starts_mask[1, :2] = False  # one imagination start is padded
    return {
        "wm": {"obs": frames(b, 6) * wm_mask[..., None, None, None], "action": torch.randint(0, a, (b, 6), generator=g),
               "mask_obs": wm_mask},
        "r": {"obs": frames(b, r_len) * r_obs_mask[..., None, None, None], "action": torch.randint(0, a, (b, r_len), generator=g),
              "reward": torch.randint(-2, 3, (b, r_len), generator=g).float() * r_step, "terminated": terminated,
              "mask_obs": r_obs_mask, "mask_step": r_step},
        "noisy/pixel": torch.randn(b, 3, f, f, generator=g), "noisy/jedi": torch.randn(b, *latent_shape(size), generator=g),
        "sigma": torch.tensor([0.002, 0.3, 1.5, 5.0])[:b].clone(),
        "starts": {"obs": frames(40 * b, 4) * starts_mask[..., None, None, None],
                   "action": torch.randint(0, a, (40 * b, 4), generator=g), "mask_obs": starts_mask},
        "returns": {"reward": torch.randint(-1, 2, (b, 15), generator=g).float(),
                    "end": (torch.rand(b, 15, generator=g) < 0.15).long(), "trunc": (torch.rand(b, 15, generator=g) < 0.1).long(),
                    "value": torch.randn(b, 15, generator=g)},
    }


def latent_shape(size: dict[str, Any]) -> tuple[int, int, int]:
    """JEDI's latent (C, H, W) at `size`."""
    j = size["jedi"]
    side = size["frame"] // 2 ** sum(j["e_down"])
    return j["e_channels"][-1], side, side


def pixels(obs: torch.Tensor, mask: torch.Tensor) -> torch.Tensor:
    """uint8 frames as DIAMOND holds them: floats in [-1, 1], padding 0."""
    return to_pixels(obs, mask)


# ----------------------------------------------------------------------------------------------------- ours


def our_models(size: dict[str, Any], weights: dict[str, dict[str, torch.Tensor]]) -> dict[str, Any]:
    """Our pixel and JEDI models with DIAMOND's weights mapped onto them (strict loads)."""
    a, f, p, j = size["actions"], size["frame"], size["pixel"], size["jedi"]
    pixel = PixelDiffusion(a, channels=p["channels"], depths=p["depths"], attention=[False] * len(p["depths"]),
                           cond_dim=p["cond"], frame_size=f, random_switch=1.0)
    pixel.denoiser.load_state_dict(mapped(weights["pixel/denoiser"], denoiser_key))
    pixel_wm = WorldModel(pixel, a, RewardEndConfig(p["r_channels"][0], p["r_depths"], p["r_cond"], p["lstm"], pair=True,
                                                    downsample=True, attention=True))
    pixel_wm.reward_end.load_state_dict(mapped(weights["pixel/reward_end"], reward_end_keys(list(weights["pixel/reward_end"])).__getitem__))
    encoder, features = state_encoder((3, f, f), ActorCriticConfig(encoder_channels=p["ac_channels"]))
    pixel_ac = ActorCriticNet(a, features, p["lstm"], encoder)
    pixel_ac.load_state_dict(mapped(weights["pixel/actor_critic"], actor_critic_key))

    down = 2 ** sum(j["e_down"])
    jedi = LatentDiffusion(a, encoder_channels=j["e_channels"], encoder_downsample=[bool(d) for d in j["e_down"]],
                           channels=j["channels"], depths=j["depths"], attention=[False], cond_dim=j["cond"], frame_size=f,
                           random_switch=1.0)
    jedi.encoder.load_state_dict(mapped(weights["jedi/encoder"], small_encoder_key))
    jedi.denoiser.load_state_dict(mapped(weights["jedi/denoiser"], denoiser_key))
    jedi_wm = WorldModel(jedi, a, RewardEndConfig(j["r_channels"], j["r_depths"], j["r_cond"], j["lstm"]))
    jedi_wm.reward_end.load_state_dict(mapped(weights["jedi/reward_end"], reward_end_keys(list(weights["jedi/reward_end"])).__getitem__))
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


def grads(module: nn.Module, rename: Callable[[str], str] = str) -> dict[str, torch.Tensor]:
    """Every parameter's gradient (zeros where none) under DIAMOND-mapped names, then cleared."""
    out = {rename(n): (p.grad.clone() if p.grad is not None else torch.zeros_like(p)) for n, p in module.named_parameters()}
    module.zero_grad(set_to_none=True)
    return out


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


# ----------------------------------------------------------------------------------------------------- DIAMOND


def import_diamond(src: Path) -> SimpleNamespace:
    """DIAMOND's modules from its source tree (the `src/` folder of eloialonso/diamond)."""
    path = src / "src" if (src / "src").is_dir() else src
    if not (path / "models" / "diffusion" / "denoiser.py").is_file():
        raise SystemExit(f"diamond_parity: {src} is not DIAMOND's source tree (no src/models/diffusion/denoiser.py)")
    sys.path.insert(0, str(path))
    from data import Batch
    from envs.world_model_env import WorldModelEnv, WorldModelEnvConfig
    from models import actor_critic as ac_module
    from models.diffusion.denoiser import Denoiser, DenoiserConfig, SigmaDistributionConfig
    from models.diffusion.diffusion_sampler import DiffusionSampler, DiffusionSamplerConfig
    from models.diffusion.inner_model import InnerModelConfig
    from models.rew_end_model import RewEndModel, RewEndModelConfig
    from utils import configure_opt

    data_module = sys.modules["data"]
    return SimpleNamespace(**locals())


def diamond_models(d: SimpleNamespace, size: dict[str, Any]) -> dict[str, nn.Module]:
    """DIAMOND's modules at `size`, seeded; the JEDI ones changed only as the paper changes them."""
    a, f, p, j = size["actions"], size["frame"], size["pixel"], size["jedi"]
    torch.manual_seed(SEED)

    def denoiser(channels: int, c: dict[str, Any], sigma_data: float) -> nn.Module:
        cfg = d.InnerModelConfig(img_channels=channels, num_steps_conditioning=4, cond_channels=c["cond"], depths=c["depths"],
                                 channels=c["channels"], attn_depths=[0] * len(c["depths"]), num_actions=a)
        model = d.Denoiser(d.DenoiserConfig(inner_model=cfg, sigma_data=sigma_data, sigma_offset_noise=0.3))
        model.setup_training(d.SigmaDistributionConfig(loc=-0.4, scale=1.2, sigma_min=2e-3, sigma_max=20))
        return model

    class JediDenoiser(d.Denoiser):
        """The paper's change to DIAMOND's denoiser: the clamp s tanh(x / s) on D's output, no pixel quantization."""

        @torch.no_grad()
        def wrap_model_output(self, noisy_next_obs, model_output, cs):
            x = cs.c_skip * noisy_next_obs + cs.c_out * model_output
            return 3.0 * torch.tanh(x / 3.0)

    class LatentRewEnd(d.RewEndModel):
        """The paper's R: reads z_t and a_t (no pair), without downsampling; DIAMOND's modules otherwise."""

        def predict_rew_end(self, obs, act, next_obs=None, hx_cx=None):
            b, t = act.shape
            x = self.encoder(obs.flatten(0, 1), self.act_emb(act.flatten()))
            x, hx_cx = self.lstm(x.reshape(b, t, -1), hx_cx)
            logits = self.head(x)
            return logits[:, :, :-2], logits[:, :, -2:], hx_cx

    pixel = denoiser(3, p, 0.5)
    pixel_r = d.RewEndModel(d.RewEndModelConfig(lstm_dim=p["lstm"], img_channels=3, img_size=f, cond_channels=p["r_cond"],
                                                depths=p["r_depths"], channels=p["r_channels"], attn_depths=[0] * len(p["r_depths"]),
                                                num_actions=a))
    pixel_ac = d.ac_module.ActorCritic(d.ac_module.ActorCriticConfig(lstm_dim=p["lstm"], img_channels=3, img_size=f,
                                                                     channels=p["ac_channels"], down=[1] * len(p["ac_channels"]),
                                                                     num_actions=a))
    encoder = d.ac_module.ActorCriticEncoder(SimpleNamespace(img_channels=3, channels=j["e_channels"], down=j["e_down"]))
    latent = j["e_channels"][-1]
    side = f // 2 ** sum(j["e_down"])
    jedi = denoiser(latent, j, 1.0)
    jedi.__class__ = JediDenoiser
    levels = len(j["r_depths"])
    jedi_r = d.RewEndModel(d.RewEndModelConfig(lstm_dim=j["lstm"], img_channels=latent // 2, img_size=side * 2 ** (levels - 1),
                                               cond_channels=j["r_cond"], depths=j["r_depths"], channels=[j["r_channels"]] * levels,
                                               attn_depths=[0] * levels, num_actions=a))
    jedi_r.__class__ = LatentRewEnd
    jedi_r.encoder.downsamples = nn.ModuleList([nn.Identity()] * (levels + 1))  # the paper removes R's downsampling
    jedi_ac = d.ac_module.ActorCritic(d.ac_module.ActorCriticConfig(lstm_dim=j["lstm"], img_channels=latent, img_size=side,
                                                                    channels=[latent], down=[0], num_actions=a))
    jedi_ac.encoder = nn.Flatten()  # the paper's actor-critic reads the flattened latent
    models = {"pixel/denoiser": pixel, "pixel/reward_end": pixel_r, "pixel/actor_critic": pixel_ac, "jedi/encoder": encoder,
              "jedi/denoiser": jedi, "jedi/reward_end": jedi_r, "jedi/actor_critic": jedi_ac}
    with torch.no_grad():  # DIAMOND zero-initialises output convs, attention projections and heads: random ones test more
        for model in models.values():
            for p in model.parameters():
                if not p.any():
                    p.normal_(0, 0.1)
    return models


def weights_of(models: dict[str, nn.Module]) -> dict[str, dict[str, torch.Tensor]]:
    """The state dicts under DIAMOND's own names (the denoisers' inner models only, the encoder's Sequential)."""
    out = {}
    for name, model in models.items():
        if name.endswith("/denoiser"):
            model = model.inner_model
        elif name == "jedi/encoder":
            model = model.encoder
        out[name] = {k: v.detach().clone() for k, v in model.state_dict().items()}
    return out


class Loader:
    """What DIAMOND's WorldModelEnv reads of a DataLoader: its batch size, and batches of obs and act."""

    def __init__(self, obs: torch.Tensor, act: torch.Tensor, batch_size: int) -> None:
        self.batch_sampler = SimpleNamespace(batch_size=batch_size)
        self.obs, self.act = obs, act

    def __iter__(self) -> Iterator[SimpleNamespace]:
        b = self.batch_sampler.batch_size
        for i in range(0, len(self.obs) - b + 1, b):
            yield SimpleNamespace(obs=self.obs[i:i + b], act=self.act[i:i + b])


def diamond_outputs(d: SimpleNamespace, size: dict[str, Any], seed: int = SEED) -> tuple[dict[str, Any], dict[str, Any]]:
    """DIAMOND's weights and every compared quantity computed by DIAMOND's code."""
    inputs, models = make_inputs(size, seed), diamond_models(d, size)
    weights = weights_of(models)
    out: dict[str, Any] = {}
    b = size["batch"]
    for name in ("pixel", "jedi"):
        denoiser, r_model, ac = models[f"{name}/denoiser"], models[f"{name}/reward_end"], models[f"{name}/actor_critic"]
        encoder = models["jedi/encoder"]

        def encode(obs: torch.Tensor, mask: torch.Tensor, grad: bool = False) -> torch.Tensor:
            x = pixels(obs, mask)  # (B, L, 3, H, W)
            if name == "pixel":
                return x
            with torch.set_grad_enabled(grad):
                z = encoder(x.flatten(0, 1))
                z = 3.0 * torch.tanh(z / 3.0)  # the paper's clamp on E's output
            return z.view(*x.shape[:2], *z.shape[1:])

        wm = inputs["wm"]
        states = encode(wm["obs"], wm["mask_obs"])
        if name == "jedi":
            out["jedi/encoder"] = states
        cond, act = states[:, :4], wm["action"][:, :4]
        noisy = inputs[f"noisy/{name}"]
        with torch.no_grad():
            cs = denoiser.compute_conditioners(inputs["sigma"])
            out[f"{name}/denoiser_F"] = denoiser.compute_model_output(noisy, cond.flatten(1, 2), act, cs)
            out[f"{name}/denoised"] = denoiser.denoise(noisy, inputs["sigma"], cond.flatten(1, 2), act)
            for churn in (0.0, 1.0):
                sampler = d.DiffusionSampler(denoiser, d.DiffusionSamplerConfig(num_steps_denoising=3, s_churn=churn))
                torch.manual_seed(seed + 1)
                out[f"{name}/sample" + ("_churn" if churn else "")], _ = sampler.sample(cond, act)
        z = encode(wm["obs"], wm["mask_obs"], grad=True)
        obs = torch.cat([z[:, :4], z[:, 4:].detach()], dim=1)  # JEDI's stop-gradient targets (pixels: no gradient anyway)
        batch = d.Batch(obs=obs, act=wm["action"], rew=None, end=None, trunc=None, mask_padding=wm["mask_obs"], info=None,
                        segment_ids=None)
        torch.manual_seed(seed + 2)
        loss, _ = denoiser(batch)
        loss.backward()
        out[f"{name}/loss"] = loss.detach()
        loss_grads = {f"denoiser.{k}": v for k, v in grads(denoiser.inner_model).items()}
        if name == "jedi":
            loss_grads |= {f"encoder.{k}": v for k, v in grads(encoder.encoder).items()}
        out[f"{name}/loss_grads"] = loss_grads
        r = inputs["r"]
        if name == "pixel":
            x = pixels(r["obs"], r["mask_step"])  # DIAMOND's episodes hold no final frame: it comes from info
            final = pixels(r["obs"], r["mask_obs"])
            info = [{"final_observation": final[i, int(r["terminated"][i].float().argmax()) + 1]} for i in range(b)]
            batch = d.Batch(obs=x, act=r["action"], rew=r["reward"], end=r["terminated"].long(), trunc=None,
                            mask_padding=r["mask_step"], info=info, segment_ids=None)
            loss, _ = r_model(batch)
            loss.backward()
            x[0, int(r["terminated"][0].float().argmax()) + 1] = info[0]["final_observation"]
            with torch.no_grad():
                rew, end, _ = r_model.predict_rew_end(x[:, :-1], r["action"][:, :-1], x[:, 1:])
            out[f"{name}/reward_end_grads"] = {f"reward_end.{k}": v for k, v in grads(r_model).items()}
        else:
            zr = encode(r["obs"], r["mask_obs"], grad=True)
            rew_g, end_g, _ = r_model.predict_rew_end(zr, r["action"])
            mask = r["mask_step"]
            loss = (nn.functional.cross_entropy(rew_g[mask], r["reward"][mask].sign().long().add(1))
                    + nn.functional.cross_entropy(end_g[mask], r["terminated"][mask].long()))  # DIAMOND's R loss lines
            loss.backward()
            rew, end = rew_g.detach(), end_g.detach()
            out[f"{name}/reward_end_grads"] = ({f"reward_end.{k}": v for k, v in grads(r_model).items()}
                                                | {f"dynamics.encoder.{k}": v for k, v in grads(encoder.encoder).items()})
        out[f"{name}/reward_logits"], out[f"{name}/end_logits"] = rew, end
        out[f"{name}/reward_end_loss"] = loss.detach()
        with torch.no_grad():
            hx = (torch.zeros(b, ac.lstm_dim), torch.zeros(b, ac.lstm_dim))
            logits, values = [], []
            for t in range(states.shape[1]):
                lg, v, hx = ac.predict_act_value(states[:, t], hx)
                logits.append(lg)
                values.append(v)
        out[f"{name}/ac_logits"], out[f"{name}/ac_values"] = torch.stack(logits, 1), torch.stack(values, 1)
        st = inputs["starts"]
        with torch.no_grad():
            start_states = encode(st["obs"], st["mask_obs"])
        env_cfg = d.WorldModelEnvConfig(horizon=size["horizon"], num_batches_to_preload=len(st["obs"]) // b,
                                        diffusion_sampler=d.DiffusionSamplerConfig(num_steps_denoising=3))
        env = d.WorldModelEnv(denoiser, r_model, Loader(start_states, st["action"], b), env_cfg)
        ac.setup_training(env, d.ac_module.ActorCriticLossConfig(backup_every=size["horizon"], gamma=0.985, lambda_=0.95,
                                                                 weight_value_loss=1.0, weight_entropy_loss=0.001))
        for call in range(2):
            captured = {}
            loop_send = ac.env_loop.send

            def send(n, loop_send=loop_send, captured=captured):
                result = loop_send(n)
                captured["result"] = result
                return result

            ac.env_loop = SimpleNamespace(send=send)
            torch.manual_seed(seed + 3 + call)
            loss, _ = ac()
            loss.backward()
            _, actions, rew_i, end_i, trunc_i, _, val, val_boot, _ = captured["result"]
            returns = d.ac_module.compute_lambda_returns(rew_i, end_i, trunc_i, val_boot, 0.985, 0.95)
            ac.env_loop = SimpleNamespace(send=loop_send)
            key = f"{name}/imagination{call + 1}"
            out |= {f"{key}/actions": actions.float(), f"{key}/reward": rew_i.float(), f"{key}/end": end_i.float(),
                    f"{key}/trunc": trunc_i.float(), f"{key}/values": val.detach(), f"{key}/lambda_returns": returns,
                    f"{key}/loss": loss.detach(), f"{key}/grads": grads(ac)}
    ret = inputs["returns"]
    out["lambda_returns"] = d.ac_module.compute_lambda_returns(ret["reward"], ret["end"], ret["trunc"], ret["value"], 0.985, 0.95)
    return weights, out


def diamond_structure(d: SimpleNamespace) -> dict[str, Any]:
    """What DIAMOND's code says beyond numbers: parameter shapes and weight-decayed names of its modules at the
    paper's sizes, where its `BatchSampler` puts segments, and its training config (`config/*.yaml`)."""
    import yaml

    models = diamond_models(d, SIZES["paper"])
    shapes = {name: {k: list(v.shape) for k, v in w.items()} for name, w in weights_of(models).items()}
    decayed = {}
    for name, model in models.items():
        inner = model.inner_model if name.endswith("/denoiser") else model.encoder if name == "jedi/encoder" else model
        optimizer = d.configure_opt(inner, 1e-4, 1e-2, 1e-8)
        ids = {id(p) for p in optimizer.param_groups[0]["params"]}
        decayed[name] = sorted(n for n, p in inner.named_parameters() if id(p) in ids)
    src = Path(d.path).parent
    configs = {name: yaml.safe_load((src / "config" / f"{name}.yaml").read_text()) for name in ("trainer", "agent/default", "env/atari")}
    return {"shapes": shapes, "decayed": decayed, "segments": diamond_segments(d), "configs": configs}


SEGMENT_LENGTHS = (3, 5, 9)  # episodes of the sampling comparison (fewer than 4: weighted by length, as ours)
SEGMENT_CASES = {"no_beyond_end": (6, False), "beyond_end": (8, True)}


def diamond_segments(d: SimpleNamespace, draws: int = 200_000) -> dict[str, dict[str, float]]:
    """The frequency of each (episode, first observation index) DIAMOND's `BatchSampler` draws, per case."""
    import tempfile

    import numpy as np

    with tempfile.TemporaryDirectory() as tmp:
        dataset = d.data_module.Dataset(Path(tmp), save_on_disk=False)
        for length in SEGMENT_LENGTHS:
            zeros = torch.zeros(length)
            dataset.add_episode(d.data_module.Episode(torch.zeros(length, 3, 1, 1), zeros.long(), zeros, zeros.long(),
                                                      zeros.long(), {}))
        out = {}
        for case, (length, beyond) in SEGMENT_CASES.items():
            np.random.seed(SEED)
            # DIAMOND's __init__ passes the dataset to torch's Sampler.__init__, which newer torch no longer takes
            # (DIAMOND pins torch 2.4): set the attributes it would set; `sample()` is its own code
            sampler = object.__new__(d.data_module.BatchSampler)
            vars(sampler).update(dataset=dataset, rank=0, world_size=1, sample_weights=None, batch_size=1000,
                                 seq_length=length, can_sample_beyond_end=beyond)
            counts: dict[str, int] = {}
            for _ in range(draws // 1000):
                for s in sampler.sample():
                    assert s.stop - s.start == length
                    key = f"{s.episode_id},{s.start}"
                    counts[key] = counts.get(key, 0) + 1
            out[case] = {k: v / draws for k, v in sorted(counts.items())}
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


def total_variation(p: dict[str, float], q: dict[str, float]) -> float:
    """Half the L1 distance between two distributions over the same keys."""
    return 0.5 * sum(abs(p.get(k, 0.0) - q.get(k, 0.0)) for k in set(p) | set(q))


# ----------------------------------------------------------------------------------------------------- configs

BASE, PIXEL = ROOT / "configs" / "jedi.yaml", ROOT / "configs" / "ablations" / "pixel_diffusion.yaml"
# (our config key, DIAMOND's config file and key, whether the paper changes it for JEDI)
CONFIG_PAIRS = [
    ("data.recency", "trainer", "denoiser.training.sample_weights", False),
    ("data.phases.world_model.batch_size", "trainer", "denoiser.training.batch_size", False),
    ("data.phases.world_model.steps_per_epoch", "trainer", "denoiser.training.steps_per_epoch", False),
    ("data.phases.world_model.first_epoch_steps", "trainer", "denoiser.training.steps_first_epoch", False),
    ("model.world_model_optim.dynamics.warmup_steps", "trainer", "denoiser.training.lr_warmup_steps", True),
    ("model.world_model_optim.dynamics.max_grad_norm", "trainer", "denoiser.training.max_grad_norm", False),
    ("model.world_model_optim.dynamics.lr", "trainer", "denoiser.optimizer.lr", False),
    ("model.world_model_optim.dynamics.weight_decay", "trainer", "denoiser.optimizer.weight_decay", False),
    ("model.world_model_optim.dynamics.eps", "trainer", "denoiser.optimizer.eps", False),
    ("model.dynamics.init_args.p_mean", "trainer", "denoiser.sigma_distribution.loc", False),
    ("model.dynamics.init_args.p_std", "trainer", "denoiser.sigma_distribution.scale", False),
    ("model.dynamics.init_args.sigma_min_train", "trainer", "denoiser.sigma_distribution.sigma_min", False),
    ("model.dynamics.init_args.sigma_max_train", "trainer", "denoiser.sigma_distribution.sigma_max", False),
    ("data.phases.reward_end.batch_size", "trainer", "rew_end_model.training.batch_size", False),
    ("data.phases.reward_end.steps_per_epoch", "trainer", "rew_end_model.training.steps_per_epoch", False),
    ("data.phases.reward_end.first_epoch_steps", "trainer", "rew_end_model.training.steps_first_epoch", False),
    ("model.world_model_optim.reward_end.warmup_steps", "trainer", "rew_end_model.training.lr_warmup_steps", False),
    ("model.world_model_optim.reward_end.max_grad_norm", "trainer", "rew_end_model.training.max_grad_norm", False),
    ("model.world_model_optim.reward_end.lr", "trainer", "rew_end_model.optimizer.lr", False),
    ("model.world_model_optim.reward_end.weight_decay", "trainer", "rew_end_model.optimizer.weight_decay", False),
    ("model.world_model_optim.reward_end.eps", "trainer", "rew_end_model.optimizer.eps", False),
    ("data.phases.actor_critic.batch_size", "trainer", "actor_critic.training.batch_size", False),
    ("data.phases.actor_critic.steps_per_epoch", "trainer", "actor_critic.training.steps_per_epoch", False),
    ("data.phases.actor_critic.first_epoch_steps", "trainer", "actor_critic.training.steps_first_epoch", False),
    ("model.actor_critic.optim.warmup_steps", "trainer", "actor_critic.training.lr_warmup_steps", False),
    ("model.actor_critic.optim.max_grad_norm", "trainer", "actor_critic.training.max_grad_norm", False),
    ("model.actor_critic.optim.lr", "trainer", "actor_critic.optimizer.lr", False),
    ("model.actor_critic.optim.weight_decay", "trainer", "actor_critic.optimizer.weight_decay", False),
    ("model.actor_critic.optim.eps", "trainer", "actor_critic.optimizer.eps", False),
    ("model.actor_critic.backup_every", "trainer", "actor_critic.actor_critic_loss.backup_every", False),
    ("model.actor_critic.gamma", "trainer", "actor_critic.actor_critic_loss.gamma", False),
    ("model.actor_critic.lam", "trainer", "actor_critic.actor_critic_loss.lambda_", False),
    ("model.actor_critic.value_weight", "trainer", "actor_critic.actor_critic_loss.weight_value_loss", False),
    ("model.actor_critic.entropy_weight", "trainer", "actor_critic.actor_critic_loss.weight_entropy_loss", False),
    ("model.actor_critic.horizon", "trainer", "world_model_env.horizon", False),
    ("model.dynamics.init_args.sampling_steps", "trainer", "world_model_env.diffusion_sampler.num_steps_denoising", False),
    ("model.dynamics.init_args.sigma_min", "trainer", "world_model_env.diffusion_sampler.sigma_min", False),
    ("model.dynamics.init_args.sigma_max", "trainer", "world_model_env.diffusion_sampler.sigma_max", False),
    ("model.dynamics.init_args.rho", "trainer", "world_model_env.diffusion_sampler.rho", False),
    ("model.dynamics.init_args.sampling_order", "trainer", "world_model_env.diffusion_sampler.order", False),
    ("model.dynamics.init_args.s_churn", "trainer", "world_model_env.diffusion_sampler.s_churn", False),
    ("collector.epsilon", "trainer", "collection.train.epsilon", False),
    ("collector.budget", "trainer", "collection.train.num_steps_total", False),
    ("collector.steps_per_epoch", "trainer", "collection.train.steps_per_epoch", False),
    ("collector.first_epoch_min_steps", "trainer", "collection.train.first_epoch.min", False),
    ("collector.first_epoch_max_steps", "trainer", "collection.train.first_epoch.max", False),
    ("collector.first_epoch_min_rewards", "trainer", "collection.train.first_epoch.threshold_rew", False),
    ("evaluation.episodes", "trainer", "collection.test.num_final_episodes", False),
    ("model.dynamics.init_args.sigma_data", "agent/default", "denoiser.sigma_data", True),
    ("model.dynamics.init_args.offset_noise", "agent/default", "denoiser.sigma_offset_noise", False),
    ("model.dynamics.init_args.num_conditioning", "agent/default", "denoiser.inner_model.num_steps_conditioning", False),
    ("model.dynamics.init_args.cond_dim", "agent/default", "denoiser.inner_model.cond_channels", False),
    ("model.dynamics.init_args.depths", "agent/default", "denoiser.inner_model.depths", True),
    ("model.dynamics.init_args.channels", "agent/default", "denoiser.inner_model.channels", True),
    ("model.dynamics.init_args.attention", "agent/default", "denoiser.inner_model.attn_depths", True),
    ("model.reward_end.lstm_dim", "agent/default", "rew_end_model.lstm_dim", False),
    ("model.reward_end.cond_dim", "agent/default", "rew_end_model.cond_channels", False),
    ("model.reward_end.depths", "agent/default", "rew_end_model.depths", False),
    ("model.reward_end.channels", "agent/default", "rew_end_model.channels", False),
    ("model.actor_critic.lstm_dim", "agent/default", "actor_critic.lstm_dim", False),
    ("model.actor_critic.encoder_channels", "agent/default", "actor_critic.channels", True),
    ("model.actor_critic.encoder_downsample", "agent/default", "actor_critic.down", True),
]
DERIVED = {  # DIAMOND's interpolated values, as its config resolves them
    ("trainer", "rew_end_model.training.seq_length"): ("data.phases.reward_end.segment_length", lambda c: 15 + 4),
}
IMPLIED = {"model.dynamics.init_args.sampler_form": "diamond"}  # what DIAMOND's code does, with no config key of its own


def our_configs() -> dict[str, dict[str, Any]]:
    """configs/jedi.yaml and the pixel baseline over it, parsed as `jedi fit` parses them, as {dotted key: value}."""
    import tempfile

    from jedi.fit_command import make_cli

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


def lookup(tree: dict[str, Any], dotted: str) -> Any:
    """The value at a dotted path of a nested dict."""
    for part in dotted.split("."):
        tree = tree[part]
    return tree


def same_value(ours: Any, theirs: Any) -> bool:
    """Config values equal as DIAMOND means them: numbers by value, lists elementwise (0/1 flags as booleans)."""
    if isinstance(theirs, (list, tuple)):
        ours = list(ours) if ours is not None else None
        return ours is not None and len(ours) == len(theirs) and all(same_value(a, b) for a, b in zip(ours, theirs, strict=True))
    if isinstance(ours, bool) or isinstance(theirs, bool):
        return bool(ours) == bool(theirs)
    if isinstance(theirs, str):  # a number yaml left as a string, e.g. 2e-3
        theirs = float(theirs)
    return ours is not None and float(ours) == float(theirs)


def config_differences(diamond_configs: dict[str, Any], ours: dict[str, dict[str, Any]]) -> dict[str, list[str]]:
    """{variant: [config keys that differ from DIAMOND's where they should not]} for the pixel baseline and JEDI."""
    out: dict[str, list[str]] = {"pixel": [], "jedi": []}
    pairs = [(key, lookup(diamond_configs[file], path), changed) for key, file, path, changed in CONFIG_PAIRS]
    pairs += [(key, fn(diamond_configs), False) for (file, path), (key, fn) in DERIVED.items()]
    for key, value in IMPLIED.items():
        for variant in ("pixel", "jedi"):
            if ours[variant][key] != value:
                out[variant].append(f"{key}={ours[variant][key]!r} (DIAMOND's code: {value!r})")
    for key, theirs, changed in pairs:
        for variant in ("pixel", "jedi"):
            value = ours[variant][key]
            if key.endswith("reward_end.channels"):
                value = [value] * len(theirs)  # ours: one width for every level
            if not same_value(value, theirs) and not (variant == "jedi" and changed):
                out[variant].append(f"{key}={value!r} (DIAMOND {theirs!r})")
    return out


def our_structure() -> dict[str, Any]:
    """Parameter shapes and weight-decayed names of our modules built from the configs (18 actions, as DIAMOND's figures)."""
    sys.path.insert(0, str(ROOT / "tools"))
    from bench import VARIANTS, build_agent

    from jedi.optim import no_decay_ids

    jedi, pixel = build_agent(VARIANTS["jedi"]), build_agent(VARIANTS["pixel_diffusion"])
    modules = {"pixel/denoiser": pixel.world_model.dynamics.denoiser, "pixel/reward_end": pixel.world_model.reward_end,
               "pixel/actor_critic": pixel.actor_critic.net, "jedi/encoder": jedi.world_model.dynamics.encoder,
               "jedi/denoiser": jedi.world_model.dynamics.denoiser, "jedi/reward_end": jedi.world_model.reward_end,
               "jedi/actor_critic": jedi.actor_critic.net}
    shapes = {name: {k: list(v.shape) for k, v in m.state_dict().items()} for name, m in modules.items()}
    decayed = {name: sorted(n for n, p in m.named_parameters() if id(p) not in no_decay_ids(m)) for name, m in modules.items()}
    return {"shapes": shapes, "decayed": decayed}


def renamer(name: str, keys: list[str]) -> Callable[[str], str]:
    """DIAMOND's names -> ours for one module of `diamond_models`."""
    if name.endswith("/denoiser"):
        return denoiser_key
    if name.endswith("/reward_end"):
        return reward_end_keys(keys).__getitem__
    if name == "jedi/encoder":
        return small_encoder_key
    return actor_critic_key


def structure_differences(theirs: dict[str, Any], ours: dict[str, Any]) -> dict[str, float]:
    """{quantity: number of mismatches}: parameter names and shapes, weight-decay groups, per module."""
    out = {}
    for name, shapes in theirs["shapes"].items():
        rename = renamer(name, list(shapes))
        mine = ours["shapes"][name]
        mapped_shapes = {rename(k): v for k, v in shapes.items()}
        out[f"{name}/parameter_shapes"] = float(len(set(mapped_shapes) ^ set(mine))
                                                + sum(mapped_shapes[k] != mine[k] for k in set(mapped_shapes) & set(mine)))
        decayed = {rename(k) for k in theirs["decayed"][name]}
        out[f"{name}/weight_decay_group"] = float(len(decayed ^ set(ours["decayed"][name])))
    return out


# ----------------------------------------------------------------------------------------------------- comparison


def differences(theirs: dict[str, Any], ours: dict[str, Any], weights: dict[str, dict[str, torch.Tensor]]
                ) -> dict[str, float]:
    """{quantity: max |ours - DIAMOND's|}; gradients are compared parameter by parameter under mapped names."""
    out = {}
    for key, value in theirs.items():
        mine = ours[key]
        if isinstance(value, dict):
            renamed = rename_grads(key, value, weights)
            missing = set(renamed) ^ set(mine)
            if missing:
                raise SystemExit(f"diamond_parity: {key}: parameters on one side only: {sorted(missing)[:5]}")
            out[key] = max(float((mine[k] - v).abs().max()) for k, v in renamed.items())
        else:
            out[key] = float((mine.float() - value.float()).abs().max())
    return out


def rename_grads(key: str, value: dict[str, torch.Tensor], weights: dict[str, dict[str, torch.Tensor]]
                 ) -> dict[str, torch.Tensor]:
    """DIAMOND-side gradients of one quantity under our parameter names."""
    name = key.split("/")[0]
    if key.endswith("/loss_grads"):
        out = {}
        for k, v in value.items():
            part, rest = k.split(".", 1)
            out[("denoiser." + denoiser_key(rest)) if part == "denoiser" else ("encoder." + small_encoder_key(rest))] = v
        return out
    if key.endswith("/reward_end_grads"):
        renames = reward_end_keys(list(weights[f"{name}/reward_end"]))
        out = {}
        for k, v in value.items():
            if k.startswith("reward_end."):
                out["reward_end." + renames[k[len("reward_end."):]]] = v
            else:
                out["dynamics.encoder." + small_encoder_key(k[len("dynamics.encoder."):])] = v
        return out
    return {actor_critic_key(k): v for k, v in value.items()}


def verdicts(diffs: dict[str, float], ours: dict[str, Any], theirs: dict[str, Any]) -> dict[str, bool]:
    """Whether each quantity is within its tolerance."""
    ok = {}
    for key, diff in diffs.items():
        if key in QUANTIZED:
            share = float(((ours[key] - theirs[key]).abs() > TOLERANCE).float().mean())
            ok[key] = diff <= QUANTIZED_TOLERANCE and share <= QUANTIZED_SHARE
        else:
            ok[key] = diff <= TOLERANCE
    return ok


def tolerance_of(key: str) -> str:
    """What a quantity's value is held to, in words."""
    if key in QUANTIZED:
        return f"<= {QUANTIZED_TOLERANCE:g} on <= {QUANTIZED_SHARE:g} of the pixels, else <= {TOLERANCE:g}"
    if key.endswith("total_variation"):
        return f"<= {SEGMENT_TOLERANCE:g}"
    if key.startswith(("configs/", "segments/")) or key.endswith(("parameter_shapes", "weight_decay_group")):
        return "0 mismatches"
    return f"<= {TOLERANCE:g}"


def table(diffs: dict[str, float], ok: dict[str, bool]) -> str:
    """The comparison as a readable table: max abs differences, mismatch counts and distances."""
    width = max(len(k) for k in diffs) + 2
    lines = [f"{'quantity':<{width}} {'value':>11}  verdict"]
    for key, diff in diffs.items():
        lines.append(f"{key:<{width}} {diff:>11.3e}  {'ok' if ok[key] else 'OVER'} ({tolerance_of(key)})")
    return "\n".join(lines)


AGENT = ROOT / "tests" / "data" / "diamond_agent.yaml"  # the pixel_diffusion sizes of the recorded DIAMOND agent
SEGMENT_TOLERANCE = 0.02  # total variation between 200,000 draws of each sampler (sampling noise ~0.006)


def diamond_agent(d: SimpleNamespace, num_actions: int = 4) -> tuple[dict[str, torch.Tensor], dict[str, torch.Tensor]]:
    """A DIAMOND agent (its own `Agent` class, seeded random weights) at the sizes of tests/data/diamond_agent.yaml,
    for 64x64 frames; its state dict and its actor-critic's logits and values on seeded frames."""
    import yaml

    from agent import Agent, AgentConfig

    sizes = yaml.safe_load(AGENT.read_text())["model"]
    dyn, r, ac = sizes["dynamics"]["init_args"], sizes["reward_end"], sizes["actor_critic"]
    torch.manual_seed(SEED)
    cfg = AgentConfig(
        denoiser=d.DenoiserConfig(inner_model=d.InnerModelConfig(img_channels=3, num_steps_conditioning=4, cond_channels=dyn["cond_dim"],
                                                                  depths=dyn["depths"], channels=dyn["channels"],
                                                                  attn_depths=[0] * len(dyn["depths"])),
                                  sigma_data=0.5, sigma_offset_noise=0.3),
        rew_end_model=d.RewEndModelConfig(lstm_dim=r["lstm_dim"], img_channels=3, img_size=64, cond_channels=r["cond_dim"],
                                          depths=r["depths"], channels=[r["channels"]] * len(r["depths"]),
                                          attn_depths=[0] * len(r["depths"])),
        actor_critic=d.ac_module.ActorCriticConfig(lstm_dim=ac["lstm_dim"], img_channels=3, img_size=64, channels=ac["encoder_channels"],
                                                   down=[int(x) for x in ac["encoder_downsample"]]),
        num_actions=num_actions)
    agent = Agent(cfg)
    with torch.no_grad():
        for p in agent.parameters():
            if not p.any():
                p.normal_(0, 0.1)
    frames = agent_frames()
    with torch.no_grad():
        hx = (torch.zeros(1, ac["lstm_dim"]), torch.zeros(1, ac["lstm_dim"]))
        logits, values = [], []
        for frame in frames:
            lg, v, hx = agent.actor_critic.predict_act_value(to_pixels(frame[None]), hx)
            logits.append(lg[0])
            values.append(v[0])
    return agent.state_dict(), {"logits": torch.stack(logits), "values": torch.stack(values)}


def agent_frames() -> torch.Tensor:
    """Seeded 64x64 frames (T, 3, 64, 64) uint8 the recorded agent's actor-critic is run on."""
    return torch.randint(0, 256, (5, 3, 64, 64), dtype=torch.uint8, generator=torch.Generator().manual_seed(SEED))


def compare_all(theirs: dict[str, Any], theirs_weights: dict[str, Any], size: dict[str, Any],
                structure: dict[str, Any]) -> tuple[dict[str, float], dict[str, bool]]:
    """Every comparison: {quantity: max abs difference or number of mismatches} and whether each is within tolerance."""
    ours = our_outputs(size, theirs_weights)
    diffs = differences(theirs, ours, theirs_weights)
    ok = verdicts(diffs, ours, theirs)
    for key, count in structure_differences(structure, our_structure()).items():
        diffs[key], ok[key] = count, count == 0
    mine = our_segments()
    for case, freq in structure["segments"].items():
        diffs[f"segments/{case}/support"] = float(len(set(freq) ^ set(mine[case])))
        diffs[f"segments/{case}/total_variation"] = total_variation(freq, mine[case])
        ok[f"segments/{case}/support"] = diffs[f"segments/{case}/support"] == 0
        ok[f"segments/{case}/total_variation"] = diffs[f"segments/{case}/total_variation"] <= SEGMENT_TOLERANCE
    for variant, wrong in config_differences(structure["configs"], our_configs()).items():
        diffs[f"configs/{variant}"], ok[f"configs/{variant}"] = float(len(wrong)), not wrong
        for line in wrong:
            print(f"diamond_parity: {variant} config differs from DIAMOND's: {line}", file=sys.stderr)
    return diffs, ok


def pack(tree: Any) -> Any:
    """Every dict of tensors in `tree` as one flat tensor with its names and shapes (a small file: no per-tensor records)."""
    if isinstance(tree, dict) and tree and all(isinstance(v, torch.Tensor) for v in tree.values()):
        return {"packed_names": list(tree), "packed_shapes": [list(v.shape) for v in tree.values()],
                "packed": torch.cat([v.detach().float().flatten() for v in tree.values()])}
    if isinstance(tree, dict):
        return {k: pack(v) for k, v in tree.items()}
    return tree


def unpack(tree: Any) -> Any:
    """The inverse of `pack`."""
    if isinstance(tree, dict) and "packed" in tree:
        sizes = [math.prod(s) for s in tree["packed_shapes"]]
        parts = tree["packed"].split(sizes)
        return {n: part.view(s) for n, s, part in zip(tree["packed_names"], tree["packed_shapes"], parts, strict=True)}
    if isinstance(tree, dict):
        return {k: unpack(v) for k, v in tree.items()}
    return tree


def main() -> int:
    """Run both sides, print the table or JSON, record the test data if asked; 1 when a quantity is over tolerance."""
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--diamond-src", type=Path, required=True, help="DIAMOND's source tree (eloialonso/diamond)")
    p.add_argument("--small", action="store_true", help="the small sizes of the recorded test instead of the paper's")
    p.add_argument("--json", action="store_true", help="print one JSON object {quantity: max_abs_diff}")
    p.add_argument("--record", type=Path, help="write DIAMOND's weights, seeds, outputs and structure here (with --small)")
    p.add_argument("--record-agent", type=Path, help="write a DIAMOND agent's state dict here (tests/data/diamond_agent.yaml sizes)")
    a = p.parse_args()
    if a.record and not a.small:
        p.error("--record stores the small sizes: add --small")
    d = import_diamond(a.diamond_src.expanduser())
    size = SIZES["small" if a.small else "paper"]
    theirs_weights, theirs = diamond_outputs(d, size)
    structure = diamond_structure(d)
    diffs, ok = compare_all(theirs, theirs_weights, size, structure)
    if a.record:
        _, agent_outputs = diamond_agent(d)
        a.record.parent.mkdir(parents=True, exist_ok=True)
        torch.save(pack({"seed": SEED, "weights": theirs_weights, "outputs": theirs, "structure": structure,
                         "agent_outputs": agent_outputs}), a.record)
    if a.record_agent:
        state, _ = diamond_agent(d)
        a.record_agent.parent.mkdir(parents=True, exist_ok=True)
        torch.save(state, a.record_agent)
    print(json.dumps(diffs, indent=1) if a.json else table(diffs, ok))
    return 0 if all(ok.values()) else 1


if __name__ == "__main__":
    sys.exit(main())
