"""`--trainer.precision bf16-mixed`: every phase trains under autocast (bfloat16 convolutions, float32 losses, heads
and states: `jedi.models.precision`), its losses finite, and a run resumes from last.ckpt in bf16-mixed."""

from __future__ import annotations

import csv
import json
import math
from pathlib import Path

import pytest
import torch
from lightning.pytorch.plugins.precision import MixedPrecision

from jedi.agent.actor_critic import ActorCriticConfig
from jedi.agent.agent import Agent
from jedi.agent.imagination import cycling_starts
from jedi.agent.world_model import RewardEndConfig
from jedi.datamodules.phases import PHASES
from jedi.models.dynamics import LatentMSE, PixelDiffusion
from tests.helpers import ONE_THREAD, jedi
from tests.models.tiny import FRAME, random_batch, randomize_output_layer, tiny_dynamics

ROOT = Path(__file__).resolve().parents[1]
TINY = ROOT / "tests" / "training" / "tiny_catch.yaml"
BF16 = ("--trainer.precision", "bf16-mixed", "--trainer.callbacks+=tests.precision_probe.DtypeProbe")


def metrics(run: Path) -> list[dict[str, str]]:
    """The rows of the run's csv/metrics.csv."""
    with (run / "csv" / "metrics.csv").open() as f:
        return list(csv.DictReader(f))


def epoch_losses(run: Path) -> dict[int, dict[str, float]]:
    """{epoch: {column: value}} of every `<phase>/loss*` column logged in each epoch."""
    out: dict[int, dict[str, float]] = {}
    for row in metrics(run):
        losses = {k: float(v) for k, v in row.items() if v and k.split("/")[0] in PHASES and "/loss" in k}
        if losses:
            out.setdefault(int(row["epoch"]), {}).update(losses)
    return out


@pytest.fixture(scope="module")
def bf16_run(tmp_path_factory) -> Path:
    """A tiny Catch fit of 2 epochs in bf16-mixed, then resumed from last.ckpt for a third, in bf16-mixed."""
    run = tmp_path_factory.mktemp("bf16") / "run"
    jedi("fit", "--config", str(TINY), *BF16, "--trainer.default_root_dir", str(run), env=ONE_THREAD)
    (run / "dtypes_first.json").write_bytes((run / "dtypes.json").read_bytes())
    (run / "epochs_first.json").write_text(json.dumps(sorted(epoch_losses(run))))
    jedi("fit", "--config", str(TINY), *BF16, "--trainer.default_root_dir", str(run), "--trainer.max_epochs", "3",
         "--ckpt_path", "last", env=ONE_THREAD)
    return run


@pytest.mark.integration
def test_every_phase_logs_finite_losses_and_the_resumed_epoch_too(bf16_run):
    assert json.loads((bf16_run / "epochs_first.json").read_text()) == [0, 1]
    losses = epoch_losses(bf16_run)
    assert sorted(losses) == [0, 1, 2]  # the resumed run trained epoch 3 (0-based 2) after the first run's two
    for epoch, logged in losses.items():
        assert {f"{phase}/loss" for phase in PHASES} <= logged.keys(), epoch
        assert all(math.isfinite(v) for v in logged.values()), (epoch, logged)
    checkpoint = torch.load(bf16_run / "checkpoints" / "last.ckpt", weights_only=True)
    assert checkpoint["epoch"] == 2
    assert all(v.dtype == torch.float32 for v in checkpoint["state_dict"].values() if v.is_floating_point())


@pytest.mark.integration
@pytest.mark.parametrize("name", ["dtypes_first.json", "dtypes.json"])
def test_the_fit_computes_convolutions_in_bfloat16_and_losses_heads_in_float32(bf16_run, name):
    seen = json.loads((bf16_run / name).read_text())  # tests/precision_probe.py, in the fit and in the resumed fit
    for phase in PHASES:
        assert seen[phase]["conv"] == ["torch.bfloat16"], phase  # autocast was on in every phase's training step
        assert seen[phase]["loss"] == ["torch.float32"], phase
    assert seen["reward_end"]["reward_head"] == ["torch.float32"]
    assert seen["actor_critic"]["policy"] == seen["actor_critic"]["value"] == ["torch.float32"]
    assert seen["outside"]["conv"] == ["torch.float32"]  # collection and diagnostics run outside the training step


def pixel_dynamics() -> PixelDiffusion:
    """DIAMOND's pixel diffusion at 16x16 frames, two levels of 8 channels."""
    return PixelDiffusion(3, channels=(8, 8), depths=(1, 1), attention=(False, False), cond_dim=16, frame_size=FRAME)


def mse_dynamics() -> LatentMSE:
    """The MSE ablation at the sizes of `tiny_dynamics`."""
    return LatentMSE(3, encoder_channels=(8, 4), encoder_downsample=(True, False), channels=(16,), cond_dim=16,
                     frame_size=FRAME)


@pytest.mark.parametrize("make", [tiny_dynamics, pixel_dynamics, mse_dynamics], ids=["latent", "pixel", "mse"])
def test_under_the_precision_plugin_each_phase_keeps_its_states_and_losses_float32(make):
    torch.manual_seed(0)
    dynamics = make()
    randomize_output_layer(dynamics)
    pixel = isinstance(dynamics, PixelDiffusion)  # DIAMOND's R on frame pairs, its actor-critic with its own CNN
    reward_end = RewardEndConfig(channels=8, depths=(1,), cond_dim=8, lstm_dim=8, pair=pixel, downsample=pixel)
    actor_critic = ActorCriticConfig(lstm_dim=8, horizon=3, encoder_channels=(4, 4) if pixel else None)
    agent = Agent(num_actions=3, dynamics=dynamics, reward_end=reward_end, actor_critic=actor_critic)
    starts = cycling_starts(random_batch("actor_critic", 4, 4))
    with MixedPrecision("bf16-mixed", "cpu").train_step_context():  # what bf16-mixed wraps a training step in
        z = agent.world_model.encode(random_batch("dynamics", 2, 6)["obs"])
        losses = [agent.phase_loss(random_batch(phase, 4, 6)) for phase in PHASES[:2]]
        losses += [agent.actor_critic.loss(agent.world_model, starts, 4) for _ in range(2)]  # rows end and restart
    assert z.dtype == torch.float32
    for loss, _ in losses:
        assert loss.dtype == torch.float32 and torch.isfinite(loss)
        loss.backward()
    state = agent.actor_critic.stream.state
    assert all(t.dtype == torch.float32 for t in (state["z"], *state["ac"], *state["r"]))
    grads = [p.grad for p in agent.parameters() if p.grad is not None]
    assert grads and all(g.dtype == torch.float32 and torch.isfinite(g).all() for g in grads)


def test_the_noise_features_stay_float32_under_autocast():
    dynamics = tiny_dynamics()
    c_noise = torch.linspace(-0.5, 0.8, 50)  # (50,) ln(sigma) / 4 over the training and sampling noise levels
    exact = dynamics.denoiser.condition.noise_emb(c_noise)  # (50, 16)
    with MixedPrecision("bf16-mixed", "cpu").train_step_context():
        features = dynamics.denoiser.condition.noise_emb(c_noise)
        conv = dynamics.denoiser.conv_in(torch.randn(1, dynamics.denoiser.conv_in.in_channels, 8, 8))
    assert conv.dtype == torch.bfloat16  # autocast is on here ...
    assert features.dtype == torch.float32 and torch.equal(features, exact)  # ... and off in the Fourier features
