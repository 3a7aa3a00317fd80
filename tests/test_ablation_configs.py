"""configs/ablations/*.yaml: each changes only what its variant changes, builds the right models, and trains an epoch."""

from __future__ import annotations

import json
from pathlib import Path

import pytest
import torch

from jedi.cli.fit import main, make_cli
from tests.helpers import DEBUG, ROOT, TINY_ATARI

BASE = ROOT / "configs" / "jedi.yaml"
ABLATIONS = ROOT / "configs" / "ablations"
PIXEL = {"model.method", "model.dynamics", "model.reward_end.pair", "model.reward_end.downsample", "model.reward_end.attention",
         "model.actor_critic.encoder_channels", "model.actor_critic.encoder_downsample",
         "model.world_model_optim.dynamics.warmup_steps"}
# variant -> (method in scores.json, the only config keys it may change)
VARIANTS = {
    "pixel_diffusion": ("PixelDiffusion", PIXEL),
    "decoder": ("JEDI-decoder", {"model.method", "model.dynamics.class_path", "model.dynamics.init_args.reconstruction_weight"}),
    "mse": ("JEDI-MSE", {"model.method", "model.dynamics.class_path"}),
    "no_dynamics_grad": ("JEDI-no-dynamics-grad", {"model.method", "model.dynamics.init_args.dynamics_grad"}),
    "no_random_switch": ("JEDI-no-switch", {"model.method", "model.dynamics.init_args.diffusion.random_switch"}),
    "no_clamp_no_switch": ("JEDI-no-clamp-no-switch", {"model.method", "model.dynamics.init_args.diffusion.random_switch",
                                                       "model.dynamics.init_args.clamp"}),
    "stochastic": ("JEDI-stochastic", {"model.method", "model.dynamics.init_args.diffusion.s_churn", "data.env",
                                       "collector.env_kwargs"}),
    "pixel_diffusion_stochastic": ("PixelDiffusion-stochastic", PIXEL | {"data.env", "collector.env_kwargs"}),
}


def build(tmp_path: Path, *configs: Path, overrides: tuple[str, ...] = ()):
    """The CLI (config parsed, classes built, nothing run) for `--config` files in order."""
    args = [a for c in configs for a in ("--config", str(c))]
    return make_cli([*args, "--trainer.default_root_dir", str(tmp_path), *overrides], run=False)


def flat(cfg, prefix: str = "") -> dict[str, object]:
    """A parsed config as {dotted key: value}, init_args of a class flattened like any other key."""
    out: dict[str, object] = {}
    for key, value in cfg.items():
        if hasattr(value, "items") and not isinstance(value, dict):
            out |= flat(value, f"{prefix}{key}.")
        else:
            out[f"{prefix}{key}"] = value
    return out


def test_every_ablation_config_is_covered_here():
    assert {p.stem for p in ABLATIONS.glob("*.yaml")} == set(VARIANTS)


@pytest.fixture(scope="module")
def parser(tmp_path_factory):
    """The `jedi fit` config parser (built once)."""
    return build(tmp_path_factory.mktemp("parser"), DEBUG).parser


@pytest.mark.parametrize("variant", sorted(VARIANTS))
def test_an_ablation_config_changes_only_what_its_variant_changes(variant, parser):
    base = flat(parser.parse_args(["--config", str(BASE)]))
    changed = flat(parser.parse_args(["--config", str(BASE), "--config", str(ABLATIONS / f"{variant}.yaml")]))
    diff = {k for k in base.keys() | changed.keys() if base.get(k) != changed.get(k)} - {"config"}  # the file list
    allowed = VARIANTS[variant][1]
    assert diff and all(any(k == a or k.startswith(f"{a}.") for a in allowed) for k in diff), sorted(diff)


def test_pixel_diffusion_has_diamonds_parameter_counts_within_5_percent(tmp_path):
    agent = build(tmp_path, BASE, ABLATIONS / "pixel_diffusion.yaml", overrides=("--data.game", "Alien")).model  # 18 actions
    count = {name: sum(p.numel() for p in module.parameters()) for name, module in (
        ("denoiser", agent.world_model.dynamics), ("reward_end", agent.world_model.reward_end),
        ("actor_critic", agent.actor_critic))}
    for name, diamond in (("denoiser", 4.41e6), ("reward_end", 5.90e6), ("actor_critic", 3.24e6)):
        assert abs(count[name] - diamond) <= 0.05 * diamond, (name, count[name])
    assert agent.world_model.dynamics.precond.sigma_data == 0.5 and agent.world_model.reward_end.pair


def test_the_stochastic_variant_skips_2_to_6_frames_and_churns_the_sampler(tmp_path):
    cli = build(tmp_path, BASE, ABLATIONS / "stochastic.yaml")
    assert cli.model.world_model.dynamics.sampler.s_churn == 1.0
    collector = next(c for c in cli.trainer.callbacks if type(c).__name__ == "EnvCollector")
    assert collector.env_kwargs == {"frame_skip": [2, 6]} == cli.datamodule.env


# The variants train at tiny sizes (tests/training/tiny_atari.yaml on real Breakout, the pixel UNet and R shrunk too):
# what they change is checked at full size above, and configs/debug.yaml's full epoch of JEDI runs in tests/test_fit_command.py.
SMALL_PIXEL = ("--model.dynamics.init_args.channels", "[16, 16]", "--model.dynamics.init_args.depths", "[1, 1]",
               "--model.dynamics.init_args.attention", "[false, false]", "--model.dynamics.init_args.cond_dim", "32",
               "--model.reward_end.channels", "16", "--model.reward_end.depths", "[1, 1, 1, 1]")


@pytest.mark.integration
@pytest.mark.parametrize("variant", sorted(VARIANTS))
def test_each_variant_trains_a_tiny_epoch_on_real_breakout(variant, tmp_path):
    small = SMALL_PIXEL if variant.startswith("pixel") else ()
    run = tmp_path / "run"
    status = main(["fit", "--config", str(TINY_ATARI), "--config", str(ABLATIONS / f"{variant}.yaml"),
                   "--trainer.max_epochs", "1", "--trainer.default_root_dir", str(run), *small])
    assert status == 0
    scores = json.loads((run / "scores.json").read_text())
    assert scores["method"] == VARIANTS[variant][0] and len(scores["episode_returns"]) == 1
    ckpt = torch.load(run / "checkpoints" / "last.ckpt", weights_only=True)
    assert ckpt["hyper_parameters"]["method"] == VARIANTS[variant][0]
