"""`model.reward_end.imagined_fraction`: R trained on D's open-loop imagination for part of each batch."""

from __future__ import annotations

import pytest
import torch

from jedi.agent.world_model import RewardEndConfig, WorldModel
from tests.models.tiny import FRAME, randomize_output_layer, tiny_dynamics

R = {"channels": 8, "depths": (1,), "cond_dim": 8, "lstm_dim": 8}


def world_model(fraction: float) -> WorldModel:
    torch.manual_seed(0)
    dynamics = tiny_dynamics()
    randomize_output_layer(dynamics)  # D's zero-initialised output would imagine the same state whatever its input
    return WorldModel(dynamics, 3, RewardEndConfig(**R, imagined_fraction=fraction))


def batch(b: int = 4, length: int = 8) -> dict[str, torch.Tensor]:
    g = torch.Generator().manual_seed(1)
    return {"obs": torch.randint(0, 256, (b, length, 3, FRAME, FRAME), dtype=torch.uint8, generator=g),
            "action": torch.randint(0, 3, (b, length), generator=g),
            "reward": torch.randint(-1, 2, (b, length), generator=g).float(),
            "terminated": torch.zeros(b, length, dtype=torch.bool), "mask_obs": torch.ones(b, length, dtype=torch.bool),
            "mask_step": torch.ones(b, length, dtype=torch.bool)}


def test_the_last_rows_after_their_context_are_ds_open_loop_imagination_and_the_others_es_latents():
    wm, data = world_model(0.5), batch()
    k = wm.dynamics.num_conditioning
    z = wm.encode(data["obs"], data["mask_obs"])  # (4, 8, *S)
    torch.manual_seed(7)
    mixed = wm.imagined_rows(z, data["action"])
    torch.manual_seed(7)
    expected = wm.dynamics.imagine_open_loop(z[2:].detach(), data["action"][2:])  # the same noise
    assert torch.equal(mixed[:2], z[:2])  # rows 0-1: E's latents
    assert torch.equal(mixed[2:, :k], z[2:, :k])  # rows 2-3: the real context ...
    assert torch.equal(mixed[2:, k:], expected[:, k:])  # ... then D's imagination under the segment's actions
    assert not torch.allclose(mixed[2:, k:], z[2:, k:])


def test_no_gradient_reaches_d_through_the_imagined_rows_and_e_still_learns_from_every_real_state():
    wm, data = world_model(1.0), batch()
    loss, _ = wm.reward_end_loss(data)
    loss.backward()
    assert all(p.grad is None for p in wm.dynamics.denoiser.parameters())  # D: no gradient from R's loss
    assert any(p.grad is not None and p.grad.abs().sum() > 0 for p in wm.dynamics.encoder.parameters())  # E: the context


def test_fraction_zero_is_the_papers_r_and_the_fraction_is_checked():
    wm, data = world_model(0.0), batch()
    z = wm.encode(data["obs"], data["mask_obs"])
    assert wm.imagined_rows(z, data["action"]) is z
    with pytest.raises(ValueError, match="imagined_fraction"):
        world_model(1.5)
