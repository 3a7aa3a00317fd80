"""The dynamics plugin contract (docs/plugins.md): a plugin defined outside `jedi/`, chosen by `class_path` in a YAML
config, trains a debug run end to end and rebuilds from the run's checkpoint."""

from __future__ import annotations

import csv
import json
import subprocess
import sys
from pathlib import Path
from typing import Any

import torch
import yaml
from torch import nn
from torch.nn import functional as F

from jedi.models.dynamics import Dynamics

ROOT = Path(__file__).resolve().parents[1]


class PooledFrames(Dynamics):
    """States are the frames average-pooled to 8x8; a two-layer conv net predicts the next state (no noise)."""

    method = "PooledFrames"

    def __init__(self, num_actions: int = 18, num_conditioning: int = 4, frame_size: int = 64, hidden: int = 8) -> None:
        super().__init__()
        self.num_actions, self.num_conditioning, self.pool = num_actions, num_conditioning, frame_size // 8
        self.state_shape = (3, 8, 8)
        self.net = nn.Sequential(nn.Conv2d(num_conditioning * (3 + num_actions), hidden, 3, padding=1), nn.SiLU(),
                                 nn.Conv2d(hidden, 3, 3, padding=1))

    def encode(self, obs: torch.Tensor, mask: torch.Tensor | None = None) -> torch.Tensor:
        """uint8 frames (B, L, 3, H, W) -> pooled frames (B, L, 3, 8, 8) in [-1, 1]; padding is gray (0)."""
        x = obs.float() / 127.5 - 1  # (B, L, 3, H, W)
        if mask is not None:
            x = x * mask[..., None, None, None]
        return F.avg_pool2d(x.flatten(0, 1), self.pool).unflatten(0, x.shape[:2])  # (B, L, 3, 8, 8)

    def imagine_step(self, states: torch.Tensor, actions: torch.Tensor, generator: torch.Generator | None = None) -> torch.Tensor:
        """The predicted next state (B, 3, 8, 8) after states (B, n, 3, 8, 8) and actions (B, n)."""
        one_hot = F.one_hot(actions, self.num_actions).float()[..., None, None].expand(-1, -1, -1, 8, 8)  # (B, n, A, 8, 8)
        return torch.tanh(self.net(torch.cat([states, one_hot], dim=2).flatten(1, 2)))  # (B, 3, 8, 8)

    def loss(self, batch: dict[str, Any]) -> tuple[torch.Tensor, dict[str, float]]:
        """Mean squared error of each state after the first n, predicted from the n real states before it."""
        z = self.encode(batch["obs"], batch["mask_obs"])  # (B, L, 3, 8, 8)
        n = self.num_conditioning
        terms = [((self.imagine_step(z[:, t - n:t], batch["action"][:, t - n:t]) - z[:, t]) ** 2).flatten(1).mean(1)
                 * batch["mask_obs"][:, t] for t in range(n, z.shape[1])]  # each (B,)
        loss = torch.stack(terms).sum() / batch["mask_obs"][:, n:].sum().clamp(min=1)
        return loss, {"loss": loss.item(), "loss_next_state": loss.item()}


def test_a_plugin_defined_outside_the_package_trains_a_debug_run_and_rebuilds_from_its_checkpoint(tmp_path):
    config = yaml.safe_load((ROOT / "configs" / "debug.yaml").read_text())
    config["model"]["dynamics"] = {"class_path": f"{__name__}.PooledFrames", "init_args": {"hidden": 6}}
    (tmp_path / "plugin.yaml").write_text(yaml.safe_dump(config))
    run = tmp_path / "run"
    done = subprocess.run([sys.executable, "-m", "jedi", "fit", "--config", str(tmp_path / "plugin.yaml"),
                           "--trainer.default_root_dir", str(run)], cwd=ROOT, capture_output=True, text=True, timeout=600)
    assert done.returncode == 0, done.stderr[-3000:]

    scores = json.loads((run / "scores.json").read_text())
    assert scores["method"] == "PooledFrames" and len(scores["episode_returns"]) == 2
    rows = list(csv.DictReader((run / "csv" / "metrics.csv").open()))
    losses = {r["epoch"]: float(r["dynamics/loss_next_state"]) for r in rows if r.get("dynamics/loss_next_state")}
    imagined = {r["epoch"] for r in rows if r.get("actor_critic/imagined_reward")}
    assert set(losses) == imagined == {"0", "1"}  # its loss and imagination, in both epochs
    assert all(0 < loss < 1 for loss in losses.values())  # a squared error of states in [-1, 1]

    from jedi.agent.agent import Agent

    agent = Agent.load_from_checkpoint(run / "checkpoints" / "last.ckpt", weights_only=True)
    dynamics = agent.world_model.dynamics
    assert type(dynamics).__name__ == "PooledFrames" and dynamics.config()["init_args"]["hidden"] == 6
    assert dynamics.config()["init_args"]["num_actions"] == 4  # Breakout's, linked from data.game by the CLI
