"""R's positive-reward recall and precision on real and imagined states, per imagined step, over whole episodes.

Every window of `num_conditioning + steps + 1` frames of every episode (`stride` apart) is encoded; D imagines its
last `steps + 1` states open loop from the real first `num_conditioning` ones under the real actions, and R reads
the real and the imagined sequence. The prediction at imagined step j (1-based) is R's reward class for the first
step whose input holds the state D drew j-th, scored against that step's real reward: R(z_t, a_t) at t = n + j - 1
(the paper's R reads the state the step starts from), R(z_t, a_t, z_t+1) at t = n + j - 2 (the pair R reads the
step's outcome: at j = 1 the real last context state and D's one-step prediction). Recall = hits / real positive
rewards, precision = hits / predicted positive rewards. The real-frame figures are R on the encoded real states at
the same steps; `average_precision`, per step, is the area under the precision-recall curve of R's positive-reward
probability (a ranking that knows nothing scores the rate of positive rewards). `latent_error` holds, per imagined
step, the mean squared error of D's state against the real encoded one and, as the baseline a model of no dynamics
reaches, of the last real context state held still; `action_effect` the latent MSE between D's one-step
predictions under the real and another window's last action.
"""

from __future__ import annotations

from collections.abc import Iterator
from typing import Any

import numpy as np
import torch

from jedi.agent.open_loop import reward_end_predictions
from jedi.models.reward_end import reward_class

POSITIVE = 2  # reward_class of a positive reward


def windows(replay: Any, length: int, stride: int) -> Iterator[dict[str, np.ndarray]]:
    """Every window of `length` frames (and the `length - 1` steps between them), `stride` apart, episode by episode."""
    for k in range(len(replay.lengths)):
        episode = replay.episode(k)
        for start in range(0, len(episode["action"]) - (length - 1) + 1, stride):
            yield {"obs": episode["obs"][start:start + length], "action": episode["action"][start:start + length - 1],
                   "reward": episode["reward"][start:start + length - 1]}


def batches(replay: Any, length: int, stride: int, batch_size: int) -> Iterator[dict[str, torch.Tensor]]:
    """The windows stacked `batch_size` at a time: obs (B, L, 3, H, W) uint8, action and reward (B, L - 1)."""
    chunk: list[dict[str, np.ndarray]] = []
    for window in windows(replay, length, stride):
        chunk.append(window)
        if len(chunk) == batch_size:
            yield stacked(chunk)
            chunk = []
    if chunk:
        yield stacked(chunk)


def stacked(chunk: list[dict[str, np.ndarray]]) -> dict[str, torch.Tensor]:
    """Windows as one batch of tensors."""
    obs = torch.as_tensor(np.stack([w["obs"] for w in chunk])).permute(0, 1, 4, 2, 3)  # (B, L, 3, H, W)
    return {"obs": obs, "action": torch.as_tensor(np.stack([w["action"] for w in chunk])).long(),
            "reward": torch.as_tensor(np.stack([w["reward"] for w in chunk]))}


def scores(hits: np.ndarray, positives: np.ndarray, predicted: np.ndarray) -> dict[str, Any]:
    """Recall and precision from per-step counts (NaN where a count is 0)."""
    with np.errstate(invalid="ignore", divide="ignore"):
        return {"recall": (hits / positives).tolist(), "precision": (hits / predicted).tolist(),
                "hits": hits.tolist(), "positives": positives.tolist(), "predicted": predicted.tolist()}


def average_precision(y: np.ndarray, score: np.ndarray) -> float:
    """The mean of the precision at the rank of every positive of y (N,), ranked by score (N,) (ties in the given
    order); NaN without a positive."""
    ranked = y[np.argsort(-score, kind="stable")]
    hits = np.cumsum(ranked)
    return float((hits / np.arange(1, len(y) + 1))[ranked == 1].mean()) if len(y) and hits[-1] else float("nan")


@torch.no_grad()
def reward_recall_by_step(world_model: Any, replay: Any, steps: int = 5, stride: int = 1, batch_size: int = 128,
                          seed: int = 0) -> dict[str, Any]:
    """Per imagined step 1..steps, R's positive-reward recall and precision on imagined and on real states."""
    n = world_model.dynamics.num_conditioning
    length = n + steps + 1
    generator = torch.Generator().manual_seed(seed)
    first = n - 1 if world_model.reward_end.pair else n  # the step whose R input first holds D's first state
    counts = {source: np.zeros((3, steps)) for source in ("real", "imagined")}  # hits, positives, predicted
    squared = {name: np.zeros(steps) for name in ("imagined", "copy_last")}  # summed per-window latent MSE
    ranked: dict[str, list[torch.Tensor]] = {"target": [], "real": [], "imagined": []}  # (B, steps) each
    windows_seen, action_effect = 0, 0.0
    for batch in batches(replay, length, stride, batch_size):
        z = world_model.encode(batch["obs"])  # (B, L, *S)
        z_hat = world_model.dynamics.imagine_open_loop(z, batch["action"], generator)  # (B, L, *S)
        real_states = z[:, n:n + steps].flatten(2)  # (B, steps, S) the real states D drew 1st..steps-th
        squared["imagined"] += (z_hat[:, n:n + steps].flatten(2) - real_states).pow(2).mean(2).sum(0).numpy()
        squared["copy_last"] += (z[:, n - 1:n].flatten(2) - real_states).pow(2).mean(2).sum(0).numpy()
        windows_seen += z.shape[0]
        action_effect += float(one_step_action_effect(world_model.dynamics, z[:, :n], batch["action"][:, :n], seed).sum())
        target = reward_class(batch["reward"][:, first:first + steps]) == POSITIVE  # (B, steps)
        ranked["target"].append(target)
        for source, states in (("real", z), ("imagined", z_hat)):
            reward_p, _ = reward_end_predictions(world_model, states, batch["action"])  # (B, L - 1, 3)
            predicted = reward_p[:, first:first + steps].argmax(-1) == POSITIVE  # (B, steps)
            counts[source] += torch.stack([(predicted & target).sum(0), target.sum(0), predicted.sum(0)]).numpy()
            ranked[source].append(reward_p[:, first:first + steps, POSITIVE])
    latent_error = {name: (v / max(windows_seen, 1)).tolist() for name, v in squared.items()}
    target = torch.cat(ranked["target"]).numpy()  # (N, steps)
    precision_areas = {source: [average_precision(target[:, j], torch.cat(ranked[source])[:, j].numpy())
                                for j in range(steps)] for source in ("real", "imagined")}
    return {source: scores(*c) | {"average_precision": precision_areas[source]} for source, c in counts.items()} | {
        "latent_error": latent_error, "action_effect": action_effect / max(windows_seen, 1), "steps": steps,
        "stride": stride}


def one_step_action_effect(dynamics: Any, z_cond: torch.Tensor, actions: torch.Tensor, seed: int) -> torch.Tensor:
    """Per window (B,), the latent MSE between D's one-step predictions from real states (B, n, *S) under the real
    actions (B, n) and under the last action taken from another window of the batch (the same noise): how much
    the state D draws depends on the action."""
    permuted = actions.clone()
    permuted[:, -1] = actions[torch.roll(torch.arange(len(actions)), 1), -1]  # (B,) another window's last action
    real = dynamics.imagine_step(z_cond, actions, torch.Generator().manual_seed(seed))  # (B, *S)
    other = dynamics.imagine_step(z_cond, permuted, torch.Generator().manual_seed(seed))  # (B, *S)
    return (real - other).flatten(1).pow(2).mean(1)


def gate(result: dict[str, Any], min_recall: float = 0.5, ratio: float = 0.7, precision_drop: float = 0.1,
         min_positives: int = 200) -> dict[str, Any]:
    """The world model's reward gate: real recall >= min_recall; every imagined step's recall >= ratio x the real
    recall, at a precision at most precision_drop below the real one; at least min_positives positive rewards."""
    real, imagined = result["real"], result["imagined"]
    real_recall = float(np.sum(real["hits"]) / max(np.sum(real["positives"]), 1))  # over every step
    real_precision = float(np.sum(real["hits"]) / max(np.sum(real["predicted"]), 1))
    checks = {"positives": int(np.min(real["positives"])) >= min_positives, "real_recall": real_recall >= min_recall,
              "imagined_recall": all(r >= ratio * real_recall for r in np.nan_to_num(imagined["recall"])),
              "imagined_precision": all(p >= real_precision - precision_drop for p in np.nan_to_num(imagined["precision"]))}
    return {"real_recall": real_recall, "real_precision": real_precision, "checks": checks, "passed": all(checks.values())}
