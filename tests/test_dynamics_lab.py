"""tools/analysis/dynamics_lab.py: segments inside one episode, the probes' hold and moves, refusals."""

from __future__ import annotations

import random

import pytest
import torch

from jedi.models.dynamics.latent_mse import LatentMSE
from tests.models.tiny import FRAME, tiny_dynamics
from tools.analysis import dynamics_lab


def numbered_episodes(lengths: list[int]) -> list[tuple[torch.Tensor, torch.Tensor]]:
    """Episodes whose latents are all 100 * episode + t at step t, and whose action at step t is t % 3."""
    return [(torch.full((n, 4, 8, 8), 0.0) + (100.0 * k + torch.arange(n, dtype=torch.float)).view(n, 1, 1, 1),
             torch.arange(n - 1) % 3) for k, n in enumerate(lengths)]


def test_segments_are_consecutive_steps_of_one_episode_with_their_actions():
    z, actions = dynamics_lab.segments(numbered_episodes([3, 9, 12]), 6, 64, random.Random(0))
    assert z.shape == (64, 6, 4, 8, 8) and actions.shape == (64, 5)
    values = z[:, :, 0, 0, 0]  # (B, 6)
    assert (values.diff(dim=1) == 1).all()  # consecutive steps, never across an episode's end
    assert ((values // 100) != 0).all()  # the 3-step episode is too short for 6 frames
    torch.testing.assert_close(actions, (values[:, :5] % 100).long() % 3)
    with pytest.raises(ValueError, match="no episode holds 6 frames"):
        dynamics_lab.segments(numbered_episodes([3, 5]), 6, 1, random.Random(0))


def perturbed(dynamics):
    """`dynamics` with every weight moved by noise, so that the action reaches F (its zero-initialised layers too)."""
    torch.manual_seed(0)
    with torch.no_grad():
        for p in dynamics.parameters():
            p.add_(0.2 * torch.randn_like(p))
    return dynamics


def windows(seed: int = 0) -> tuple[torch.Tensor, torch.Tensor]:
    g = torch.Generator().manual_seed(seed)
    return torch.randn(16, 5, 4, 8, 8, generator=g), torch.randint(0, 3, (16, 4), generator=g)


def test_hold_is_the_last_context_latent_against_the_next():
    z, actions = windows()
    out = dynamics_lab.probe(tiny_dynamics(), z, actions)
    assert out["hold"] == pytest.approx((z[:, 3] - z[:, 4]).pow(2).mean().item(), rel=1e-6)


def test_a_deterministic_d_has_one_prediction_and_the_moves_see_the_action():
    z, actions = windows()
    mse_d = LatentMSE(3, encoder_channels=(8, 4), encoder_downsample=(True, False), channels=(16,), cond_dim=16,
                      frame_size=FRAME)
    torch.nn.init.zeros_(mse_d.denoiser.conv_out.bias)  # with its zero-initialised weight, F = 0: the prediction C(0) = 0
    out = dynamics_lab.probe(mse_d, z, actions)
    assert out["mean"] == out["sample"] == pytest.approx(z[:, 4].pow(2).mean().item(), rel=1e-6)
    assert out["mean_move"] == out["sample_move"] == 0.0
    moved = dynamics_lab.probe(perturbed(mse_d), z, actions)
    assert moved["mean"] == moved["sample"] and moved["mean_move"] > 0


def test_a_diffusion_d_has_a_conditional_mean_apart_from_its_sample():
    z, actions = windows()
    out = dynamics_lab.probe(perturbed(tiny_dynamics()), z, actions)
    assert out["mean"] != out["sample"]
    assert out["mean_move"] > 0 and out["sample_move"] > 0


def test_a_directory_without_a_run_is_refused_in_one_line(tmp_path, capsys):
    assert dynamics_lab.main([str(tmp_path), "--train", str(tmp_path), "--heldout", str(tmp_path)]) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and "is not a run" in err


def test_latent_scales_are_the_latents_and_their_changes_spread():
    scales = dynamics_lab.latent_scales(numbered_episodes([4, 6]))
    values = torch.cat([torch.arange(4.0), 100 + torch.arange(6.0)])
    assert scales["std"] == pytest.approx(values.std(correction=0).item(), rel=1e-3)  # 2,560 values, 10 distinct
    assert scales["change_std"] == 0.0  # every step adds exactly 1, never across episodes
