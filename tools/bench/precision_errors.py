"""How far bfloat16 autocast moves each part of JEDI's models from float32, at the paper's sizes (configs/jedi.yaml).

    python -m tools.bench.precision_errors            # a table; --json for one JSON object

The parts that `jedi.models.precision` keeps in float32 are computed here as autocast would compute them without
that (`*_if_bf16`), and the parts that run in bfloat16 under `--trainer.precision bf16-mixed` as they do
(`*_bf16`), each against the same computation in float32 on the same inputs and weights. Frames are random, the
weights those of a fresh agent (18 actions) with its zero-initialised heads and output convolutions drawn at
random, so that every output depends on every layer. Seeded; CPU autocast (`torch.autocast("cpu")`), except for
the actor-critic's LSTMCell, run in bfloat16 as CUDA's autocast runs it (CPU autocast leaves it float32).
`*_rel_*`: the largest error over the largest magnitude of the float32 result.
"""

from __future__ import annotations

import argparse
import copy
import math
import random
from typing import Any

import torch

from jedi.models.diffusion import TrainingNoise
from tools.bench import train_steps
from tools.bench._output import print_measurements


def bf16(enabled: bool = True) -> torch.autocast:
    """CPU autocast to bfloat16 as Lightning's `bf16-mixed` precision plugin enters it around a training step (or off)."""
    return torch.autocast("cpu", dtype=torch.bfloat16, enabled=enabled, cache_enabled=False)


def randomize_zero_layers(agent: Any) -> None:
    """Draw every all-zero weight (output convs, attention projections, policy and value heads) at random."""
    with torch.no_grad():
        for p in agent.parameters():
            if p.dim() > 1 and not p.any():
                p.normal_(0, 0.05)


def relative(a: torch.Tensor, b: torch.Tensor) -> float:
    """max |a - b| / max |b|."""
    return float((a.float() - b.float()).abs().max() / b.float().abs().max())


def fourier_phase_error(agent: Any) -> dict[str, float]:
    """D's noise-level features: the largest phase and feature errors of a bfloat16 product 2 pi w c_noise."""
    weight = agent.world_model.dynamics.denoiser.condition.noise_emb.weight  # (1, 128)
    sigma = TrainingNoise().total_sigma(torch.logspace(math.log10(2e-3), math.log10(20.0), 1000))  # (1000,)
    c_noise = sigma.log()[:, None] / 4  # (1000, 1)
    exact = 2 * math.pi * c_noise @ weight  # (1000, 128)
    with bf16():
        rounded = 2 * math.pi * c_noise @ weight  # (1000, 128) bfloat16
    phase = rounded.float() - exact  # (1000, 128)
    features = torch.cat([rounded.float().cos() - exact.cos(), rounded.float().sin() - exact.sin()], -1)  # (1000, 256)
    return {"fourier_phase_rad_if_bf16": float(phase.abs().max()), "fourier_feature_abs_if_bf16": float(features.abs().max())}


def recurrent_errors(agent: Any) -> dict[str, float]:
    """R's LSTM + head over 19 steps and the actor-critic's LSTMCell + heads over 15 steps, at batch 32."""
    torch.manual_seed(1)
    r, ac = agent.world_model.reward_end, agent.actor_critic.net
    x = torch.randn(32, 19, r.lstm.input_size)  # (B, T, 2048) R's trunk output
    out = {}
    for name, cast in (("exact", False), ("bf16", True)):
        with torch.no_grad(), bf16(cast):
            out[f"r_{name}"] = r.head(r.lstm(x)[0])  # (B, T, 5)
            dtype = torch.bfloat16 if cast else torch.float32  # CUDA's autocast runs an LSTMCell in bfloat16
            cell = copy.deepcopy(ac.lstm).to(dtype)
            hx = tuple(h.to(dtype) for h in ac.initial_state(32, "cpu"))
            z = torch.tanh(torch.randn(15, 32, ac.lstm.input_size, generator=torch.Generator().manual_seed(2))) * 3
            logits, values = [], []
            for t in range(15):
                hx = cell(z[t].to(dtype), hx)  # (B, 512) each
                logits.append(ac.policy(hx[0]))  # (B, A)
                values.append(ac.value(hx[0]))  # (B, 1)
            out[f"logits_{name}"], out[f"values_{name}"] = torch.stack(logits), torch.stack(values)
    # the bfloat16 grid a value of 1 to 66 (1 / (1 - gamma), the largest imagined return) is rounded to
    values = torch.linspace(1.0, 1 / (1 - 0.985), 10_000)
    return {"reward_end_logits_rel_if_bf16": relative(out["r_bf16"], out["r_exact"]),
            "policy_logits_rel_if_bf16": relative(out["logits_bf16"], out["logits_exact"]),
            "values_rel_if_bf16": relative(out["values_bf16"], out["values_exact"]),
            "value_rounding_abs_max_if_bf16": float((values.to(torch.bfloat16).float() - values).abs().max())}


def trunk_errors(agent: Any, batches: dict[str, dict[str, Any]]) -> dict[str, float]:
    """What runs in bfloat16: E's latents, D's output F, and the D(+E) and R(+E) losses, against float32."""
    wm = agent.world_model
    out = {}
    for name, cast in (("exact", False), ("bf16", True)):
        with torch.no_grad(), bf16(cast):
            z = wm.encode(batches["dynamics"]["obs"])  # (B, 6, 16, 8, 8)
            sigma = torch.full((32,), 1.0)  # (B,)
            out[f"z_{name}"] = z
            out[f"f_{name}"] = wm.dynamics.network(z[:, 4], sigma, z[:, :4], batches["dynamics"]["action"][:, :4])
            torch.manual_seed(3)
            random.seed(3)
            out[f"d_{name}"] = wm.dynamics_loss(batches["dynamics"])[0]
            out[f"r_{name}"] = wm.reward_end_loss(batches["reward_end"])[0]
    return {"latents_rel_bf16": relative(out["z_bf16"], out["z_exact"]),
            "denoiser_output_rel_bf16": relative(out["f_bf16"], out["f_exact"]),
            "dynamics_loss_rel_bf16": relative(out["d_bf16"], out["d_exact"]),
            "reward_end_loss_rel_bf16": relative(out["r_bf16"], out["r_exact"])}


def main() -> int:
    """Print the errors."""
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--json", action="store_true", help="print one JSON object")
    a = p.parse_args()
    torch.manual_seed(0)
    agent = train_steps.build_agent([train_steps.BASE])
    randomize_zero_layers(agent)
    batches = train_steps.benchmark_batches("cpu")
    results = fourier_phase_error(agent) | recurrent_errors(agent) | trunk_errors(agent, batches)
    print_measurements(results, a.json)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
