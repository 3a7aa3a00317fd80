"""DIAMOND's parameter names to ours: load an agent saved by DIAMOND's code into the `pixel_diffusion` plugin.

DIAMOND (eloialonso/diamond) saves its agent as one state dict with the prefixes `denoiser.inner_model.`,
`rew_end_model.` and `actor_critic.` (`agent_versions/agent_epoch_*.pt`, and the published pretrained models).
Its modules and ours compute the same functions with the same parameters under other names; each function here
maps one model's keys, and `load_state_dict(..., strict=True)` on our side checks that nothing is left over.
"""

from __future__ import annotations

import re
from collections.abc import Callable, Mapping

import torch

StateDict = Mapping[str, torch.Tensor]

_RESBLOCK = (("proj.", "skip."), ("attn.norm.norm.", "attention.norm."), ("attn.qkv_proj.", "attention.qkv."),
             ("attn.out_proj.", "attention.out."))
_SMALL_RESBLOCK = (("f.0.norm.", "f.0."), ("skip_projection.", "skip."))
_DENOISER = (("noise_emb.", "condition.noise_emb."), ("act_emb.0.", "condition.act_emb."), ("cond_proj.", "condition.proj."),
             ("norm_out.norm.", "norm_out."))
_ACTOR_CRITIC = (("critic_linear.", "value."), ("actor_linear.", "policy."))
DIAMOND_PREFIXES = {"denoiser.inner_model.": "world_model.dynamics.denoiser.", "rew_end_model.": "world_model.reward_end.",
                    "actor_critic.": "actor_critic.net."}


def _renamed(key: str, renames: tuple[tuple[str, str], ...]) -> str:
    """`key` with the first matching prefix of `renames` replaced."""
    for old, new in renames:
        if key.startswith(old):
            return new + key[len(old):]
    return key


def denoiser_key(key: str) -> str:
    """A key of DIAMOND's `InnerModel` -> ours (`jedi.models.denoiser.DenoiserNet`)."""
    m = re.fullmatch(r"unet\.(d|u)_blocks\.(\d+)\.resblocks\.(\d+)\.(.+)", key)
    if m:
        side = "down" if m[1] == "d" else "up"
        return f"unet.{side}_blocks.{m[2]}.{m[3]}.{_renamed(m[4], _RESBLOCK)}"
    m = re.fullmatch(r"unet\.mid_blocks\.resblocks\.(\d+)\.(.+)", key)
    if m:
        return f"unet.mid_blocks.{m[1]}.{_renamed(m[2], _RESBLOCK)}"
    return _renamed(key, _DENOISER)


def reward_end_keys(keys: list[str]) -> dict[str, str]:
    """DIAMOND's `RewEndModel` keys -> ours (`jedi.models.reward_end.RewardEndModel`); its last block group is the
    two attention blocks."""
    groups = [int(m[1]) for k in keys if (m := re.match(r"encoder\.blocks\.(\d+)\.", k))]
    attention = max(groups, default=-1)
    out = {}
    for key in keys:
        m = re.fullmatch(r"encoder\.blocks\.(\d+)\.resblocks\.(\d+)\.(.+)", key)
        if m:
            group = "attention" if int(m[1]) == attention else f"levels.{m[1]}"
            out[key] = f"{group}.{m[2]}.{_renamed(m[3], _RESBLOCK)}"
        else:
            out[key] = _renamed(key, (("encoder.conv_in.", "conv_in."), ("encoder.downsamples.", "downsamples.")))
    return out


def small_encoder_key(key: str) -> str:
    """A key of DIAMOND's `ActorCriticEncoder.encoder` Sequential -> ours (`jedi.models.encoder.Encoder.net`)."""
    index, rest = key.split(".", 1)
    return f"net.{index}.{_renamed(rest, _SMALL_RESBLOCK)}"


def actor_critic_key(key: str) -> str:
    """A key of DIAMOND's `ActorCritic` -> ours (`jedi.models.actor_critic_net.ActorCriticNet`, its CNN as `encoder.0`)."""
    if key.startswith("encoder.encoder."):
        return "encoder.0." + small_encoder_key(key[len("encoder.encoder."):])
    return _renamed(key, _ACTOR_CRITIC)


def mapped(state: StateDict, rename: Callable[[str], str]) -> dict[str, torch.Tensor]:
    """`state` with every key renamed."""
    return {rename(k): v for k, v in state.items()}


def agent_state_dict(diamond: StateDict) -> dict[str, torch.Tensor]:
    """A DIAMOND agent's state dict -> the state dict of a `pixel_diffusion` Agent (strict: every key is DIAMOND's)."""
    parts: dict[str, dict[str, torch.Tensor]] = {prefix: {} for prefix in DIAMOND_PREFIXES}
    for key, value in diamond.items():
        prefix = next((p for p in DIAMOND_PREFIXES if key.startswith(p)), None)
        if prefix is None:
            raise KeyError(f"{key!r} is not a parameter of DIAMOND's denoiser, reward/end model or actor-critic")
        parts[prefix][key[len(prefix):]] = value
    renames = reward_end_keys(list(parts["rew_end_model."]))
    models = {"denoiser.inner_model.": mapped(parts["denoiser.inner_model."], denoiser_key),
              "rew_end_model.": mapped(parts["rew_end_model."], renames.__getitem__),
              "actor_critic.": mapped(parts["actor_critic."], actor_critic_key)}
    return {DIAMOND_PREFIXES[prefix] + key: value for prefix, state in models.items() for key, value in state.items()}


def is_diamond_agent(state: Mapping) -> bool:
    """Whether a loaded checkpoint is a DIAMOND agent's state dict (rather than a Lightning checkpoint)."""
    return "state_dict" not in state and any(str(k).startswith("denoiser.inner_model.") for k in state)
