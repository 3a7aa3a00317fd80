"""The world model open loop on real replay segments: per-step latent error, R's accuracy and return, real vs imagined.

From each real segment of `num_conditioning + steps` frames, the dynamics model is conditioned on the first
`num_conditioning` encoded frames and the real actions and imagines the remaining `steps` states open loop (each
from its own earlier predictions). R then reads the real and the imagined state sequences. Used every epoch by
`jedi.training.diagnostics.WorldModelDiagnostics` and by `tools/analysis/open_loop.py` on a finished run.
"""

from __future__ import annotations

from typing import Any

import numpy as np
import torch

from jedi.datamodules.replay import EpisodeReplay
from jedi.models.reward_end import reward_class

Segments = dict[str, torch.Tensor]  # obs (B, L, 3, H, W) uint8; action, reward, terminated (B, L - 1)


def open_loop_segments(replay: EpisodeReplay, rng: np.random.Generator, count: int, length: int) -> Segments | None:
    """`count` random segments of `length` frames and the steps between them; None if no episode is long enough."""
    long_enough = np.flatnonzero(replay.lengths >= length - 1)
    if not len(long_enough):
        return None
    obs, fields = [], {"action": [], "reward": [], "terminated": []}
    for k in rng.choice(long_enough, count):
        episode = replay.episode(int(k))
        start = int(rng.integers(0, len(episode["action"]) - (length - 1) + 1))
        obs.append(episode["obs"][start:start + length])
        for name, values in fields.items():
            values.append(episode[name][start:start + length - 1])
    out = {"obs": torch.as_tensor(np.stack(obs)).permute(0, 1, 4, 2, 3)}  # (B, L, C, H, W) uint8
    return out | {name: torch.as_tensor(np.stack(values)) for name, values in fields.items()}  # each (B, L - 1)


def reward_end_predictions(world_model: Any, z: torch.Tensor, action: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
    """R's reward-class probabilities (B, L - 1, 3) and termination probabilities (B, L - 1) along states z (B, L, *S)."""
    nxt = z[:, 1:] if world_model.reward_end.pair else None
    reward_logits, end_logits, _ = world_model.reward_end(z[:, :-1], action[:, :z.shape[1] - 1], nxt)  # (B, L-1, 3), (B, L-1, 2)
    return reward_logits.softmax(-1), end_logits.softmax(-1)[..., 1]


def _accuracy(hit: torch.Tensor, where: torch.Tensor) -> float:
    """Mean of `hit` over the true entries of `where`; NaN where there are none."""
    return float(hit[where].float().mean()) if where.any() else float("nan")


def reward_end_scores(world_model: Any, z: torch.Tensor, seg: Segments, first: int) -> dict[str, float]:
    """R on states z (B, L, *S) at steps first..L-2: accuracy on non-zero rewards and on terminations, and the return.

    `reward_accuracy`: argmax class right on the steps with a non-zero real reward (`_positive` / `_negative`: on
    those with a positive / negative one, so a bias towards one sign shows); `end_accuracy`: termination
    predicted (p > 0.5) on the real terminal steps; `no_end_accuracy`: not predicted on the other steps; `predicted_return`:
    the mean over segments of the summed expected reward class, p(+1) - p(-1).
    """
    reward_p, end_p = reward_end_predictions(world_model, z, seg["action"])
    reward_p, end_p = reward_p[:, first:], end_p[:, first:]  # (B, T, 3), (B, T)
    target = reward_class(seg["reward"][:, first:])  # (B, T) in {0, 1, 2}
    terminated = seg["terminated"][:, first:].bool()  # (B, T)
    hit = reward_p.argmax(-1) == target  # (B, T)
    return {"reward_accuracy": _accuracy(hit, target != 1),
            "reward_accuracy_positive": _accuracy(hit, target == 2),
            "reward_accuracy_negative": _accuracy(hit, target == 0),
            "end_accuracy": _accuracy(end_p > 0.5, terminated),
            "no_end_accuracy": _accuracy(end_p <= 0.5, ~terminated),
            "predicted_return": float((reward_p[..., 2] - reward_p[..., 0]).sum(-1).mean())}


@torch.no_grad()
def open_loop_report(world_model: Any, seg: Segments, generator: torch.Generator | None = None) -> dict[str, Any]:
    """The open loop on segments `seg` (obs (B, L, 3, H, W) uint8; action, reward, terminated (B, L - 1)).

    `latent_error[k]`: the mean squared error of imagined step k + 1 against the encoded real frame, as a fraction
    of the real states' variance; `state_std`: the real states' standard deviation (the scale D's `sigma_data` and
    noise levels are set against); `real`/`imagined`: `reward_end_scores` on the encoded real and on the imagined
    states; `true_return`: the mean summed sign of the real rewards over the same steps.
    """
    dynamics = world_model.dynamics
    n = dynamics.num_conditioning
    z = world_model.encode(seg["obs"])  # (B, L, *S)
    z_hat = dynamics.imagine_open_loop(z, seg["action"], generator)  # (B, L, *S)
    variance = z[:, n:].var().clamp_min(1e-12)
    error = ((z_hat[:, n:] - z[:, n:]) ** 2).flatten(2).mean(-1).mean(0) / variance  # (L - n,)
    return {"latent_error": [float(e) for e in error], "state_std": float(variance.sqrt()),
            "real": reward_end_scores(world_model, z, seg, n),
            "imagined": reward_end_scores(world_model, z_hat, seg, n),
            "true_return": float(seg["reward"][:, n:].sign().sum(-1).mean())}


def flat_logs(report: dict[str, Any], prefix: str = "diagnostics/") -> dict[str, float]:
    """`open_loop_report` as flat scalar logs (NaN entries, steps without examples, left out)."""
    logs = {f"{prefix}latent_error_step{k + 1}": e for k, e in enumerate(report["latent_error"])}
    for source in ("real", "imagined"):
        logs |= {f"{prefix}{key}_{source}": value for key, value in report[source].items()}
    logs[f"{prefix}true_return"] = report["true_return"]
    logs[f"{prefix}state_std"] = report["state_std"]
    return {key: value for key, value in logs.items() if value == value}
