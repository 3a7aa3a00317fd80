"""Numerical parity with DIAMOND's code: the same weights, inputs and noise through DIAMOND's modules and ours.

    python -m tools.parity.diamond_parity --diamond-src ~/src/diamond              # the paper's model sizes, a table
    python -m tools.parity.diamond_parity --diamond-src ~/src/diamond --json       # {quantity: max_abs_diff}
    python -m tools.parity.diamond_parity --diamond-src ~/src/diamond --small --record tests/data/diamond_parity.pt

DIAMOND's source (eloialonso/diamond) is imported from `--diamond-src` (its `src/` modules by their own names); it needs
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
from collections.abc import Callable
from pathlib import Path
from typing import Any

import torch

from jedi.models.diamond_state import actor_critic_key, denoiser_key, reward_end_keys, small_encoder_key
from tools.parity._inputs import SEED, SIZES
from tools.parity._ours import our_configs, our_outputs, our_segments, our_structure
from tools.parity._theirs import diamond_agent, diamond_outputs, diamond_structure, import_diamond

TOLERANCE = 1e-5  # float32
# Quantities on the uint8 grid of DIAMOND's quantized frames: where the two codes' float rounding differs in the
# last bit next to a level boundary, one pixel lands one level (2/255) away; the propagated difference stays below
# QUANTIZED_TOLERANCE on the tiny share of pixels that flip. Every other quantity must be within TOLERANCE.
QUANTIZED = ("pixel/sample", "pixel/sample_churn")
QUANTIZED_TOLERANCE = 0.05
QUANTIZED_SHARE = 1e-3  # at most this share of the elements may differ by more than TOLERANCE
# The pixel baseline's imagination feeds those quantized frames back, so a flipped pixel moves its continuous
# quantities (values, lambda-returns, loss, gradients, after an Adam step too) by a small part of their scale, more on
# some CPUs than others: they are held to DOWNSTREAM_TOLERANCE times their scale; its actions, rewards and ends must
# match exactly.
DOWNSTREAM = "pixel/imagination"
DOWNSTREAM_DISCRETE = ("/actions", "/reward", "/end", "/trunc")
DOWNSTREAM_TOLERANCE = 1e-2


def total_variation(p: dict[str, float], q: dict[str, float]) -> float:
    """Half the L1 distance between two distributions over the same keys."""
    return 0.5 * sum(abs(p.get(k, 0.0) - q.get(k, 0.0)) for k in set(p) | set(q))


# (our config key, DIAMOND's config file and key, whether the paper changes it for JEDI)
CONFIG_PAIRS = [
    ("data.recency", "trainer", "denoiser.training.sample_weights", False),
    ("data.phases.dynamics.batch_size", "trainer", "denoiser.training.batch_size", False),
    ("data.phases.dynamics.steps_per_epoch", "trainer", "denoiser.training.steps_per_epoch", False),
    ("data.phases.dynamics.first_epoch_steps", "trainer", "denoiser.training.steps_first_epoch", False),
    ("model.world_model_optim.dynamics.warmup_steps", "trainer", "denoiser.training.lr_warmup_steps", True),
    ("model.world_model_optim.dynamics.max_grad_norm", "trainer", "denoiser.training.max_grad_norm", False),
    ("model.world_model_optim.dynamics.lr", "trainer", "denoiser.optimizer.lr", False),
    ("model.world_model_optim.dynamics.weight_decay", "trainer", "denoiser.optimizer.weight_decay", False),
    ("model.world_model_optim.dynamics.eps", "trainer", "denoiser.optimizer.eps", False),
    ("model.dynamics.init_args.diffusion.p_mean", "trainer", "denoiser.sigma_distribution.loc", False),
    ("model.dynamics.init_args.diffusion.p_std", "trainer", "denoiser.sigma_distribution.scale", False),
    ("model.dynamics.init_args.diffusion.sigma_min_train", "trainer", "denoiser.sigma_distribution.sigma_min", False),
    ("model.dynamics.init_args.diffusion.sigma_max_train", "trainer", "denoiser.sigma_distribution.sigma_max", False),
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
    ("model.dynamics.init_args.diffusion.sampling_steps", "trainer", "world_model_env.diffusion_sampler.num_steps_denoising",
     False),
    ("model.dynamics.init_args.diffusion.sigma_min", "trainer", "world_model_env.diffusion_sampler.sigma_min", False),
    ("model.dynamics.init_args.diffusion.sigma_max", "trainer", "world_model_env.diffusion_sampler.sigma_max", False),
    ("model.dynamics.init_args.diffusion.rho", "trainer", "world_model_env.diffusion_sampler.rho", False),
    ("model.dynamics.init_args.diffusion.sampling_order", "trainer", "world_model_env.diffusion_sampler.order", False),
    ("model.dynamics.init_args.diffusion.s_churn", "trainer", "world_model_env.diffusion_sampler.s_churn", False),
    ("collector.epsilon", "trainer", "collection.train.epsilon", False),
    ("collector.budget", "trainer", "collection.train.num_steps_total", False),
    ("collector.steps_per_epoch", "trainer", "collection.train.steps_per_epoch", False),
    ("collector.first_epoch_min_steps", "trainer", "collection.train.first_epoch.min", False),
    ("collector.first_epoch_max_steps", "trainer", "collection.train.first_epoch.max", False),
    ("collector.first_epoch_min_rewards", "trainer", "collection.train.first_epoch.threshold_rew", False),
    ("evaluation.episodes", "trainer", "collection.test.num_final_episodes", False),
    ("model.dynamics.init_args.diffusion.sigma_data", "agent/default", "denoiser.sigma_data", True),
    ("model.dynamics.init_args.diffusion.offset_noise", "agent/default", "denoiser.sigma_offset_noise", False),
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
# what DIAMOND's code does, with no config key of its own
IMPLIED = {"model.dynamics.init_args.diffusion.sampler_form": "diamond"}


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
        elif downstream(key):
            ok[key] = diff <= DOWNSTREAM_TOLERANCE * scale(theirs[key])
        else:
            ok[key] = diff <= TOLERANCE
    return ok


def downstream(key: str) -> bool:
    """Whether a quantity is a continuous one of the pixel baseline's imagination (held to its scale)."""
    return key.startswith(DOWNSTREAM) and not key.endswith(DOWNSTREAM_DISCRETE)


def scale(value: Any) -> float:
    """A quantity's scale: its largest magnitude (over every gradient of a dict), at least 1."""
    tensors = value.values() if isinstance(value, dict) else [value]
    return max([1.0] + [float(t.float().abs().max()) for t in tensors])


def tolerance_of(key: str) -> str:
    """What a quantity's value is held to, in words."""
    if key in QUANTIZED:
        return f"<= {QUANTIZED_TOLERANCE:g} on <= {QUANTIZED_SHARE:g} of the pixels, else <= {TOLERANCE:g}"
    if downstream(key):
        return f"<= {DOWNSTREAM_TOLERANCE:g} x max(1, its largest magnitude)"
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


SEGMENT_TOLERANCE = 0.02  # total variation between 200,000 draws of each sampler (sampling noise ~0.006)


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
    p.add_argument("--record-agent", type=Path,
                   help="write a DIAMOND agent's state dict here (at the sizes of tests/data/diamond_agent.yaml)")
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
