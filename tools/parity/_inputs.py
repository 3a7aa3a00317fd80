"""What both sides of tools/parity/diamond_parity.py share: model sizes, seeded inputs, gradients as a dict."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import torch
from torch import nn

from jedi.models.encoder import to_pixels

ROOT = Path(__file__).resolve().parents[2]

SEED = 0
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
SEGMENT_LENGTHS = (3, 5, 9)  # episodes of the sampling comparison (fewer than 4: weighted by length, as ours)
SEGMENT_CASES = {"no_beyond_end": (6, False), "beyond_end": (8, True)}
AGENT = ROOT / "tests" / "data" / "diamond_agent.yaml"  # the pixel_diffusion sizes of the recorded DIAMOND agent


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


def grads(module: nn.Module) -> dict[str, torch.Tensor]:
    """Every parameter's gradient (zeros where none) by name; the gradients are cleared after."""
    out = {n: (p.grad.clone() if p.grad is not None else torch.zeros_like(p)) for n, p in module.named_parameters()}
    module.zero_grad(set_to_none=True)
    return out


def agent_frames() -> torch.Tensor:
    """Seeded 64x64 frames (T, 3, 64, 64) uint8 the recorded agent's actor-critic is run on."""
    return torch.randint(0, 256, (5, 3, 64, 64), dtype=torch.uint8, generator=torch.Generator().manual_seed(SEED))
