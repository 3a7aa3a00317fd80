"""How well a positive reward is predicted from what D conditions on, against what the pair R reads: probes on a
world-model run's frozen E, trained on the recorded training episodes, scored on the held-out ones.

    python -m tools.analysis.reward_predictability runs/wm-Boxing --train datasets/Boxing/train --heldout datasets/Boxing/heldout

Two feature sets per step t of every episode: the outcome (z_t, z_t+1, a_t), what R reads with
`model.reward_end.pair`; and the context (z_t-n+1..z_t, a_t-n+1..a_t, n = D's num_conditioning), all that D's
next state, and so R on D's imagination, can know of the reward at t. For each, a linear and a one-hidden-layer
probe (binary cross-entropy, the positives weighted up by the square root of their rarity) is trained on the first
four fifths of the training steps, the last fifth picks the epoch, and the held-out episodes score it: average
precision (the area under the precision-recall curve; a predictor that knows nothing scores the base rate) and the
best F1 with its precision and recall. A context score far below the outcome's bounds what any D can give R at
imagined step 1.
"""

from __future__ import annotations

import argparse
import json
import sys
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np
import torch
import torch.nn.functional as F

from jedi.agent.agent import Agent
from jedi.agent.reward_recall import POSITIVE, average_precision
from jedi.datamodules.replay import ReplayError, open_recorded
from jedi.models.reward_end import reward_class
from jedi.run.checkpoints import checkpoint_path
from tools.analysis.dynamics_lab import latent_episodes

Episode = tuple[torch.Tensor, torch.Tensor, torch.Tensor]  # latents (T + 1, *S), actions (T,), rewards (T,)
KINDS = ("outcome", "context")


def rewarded_episodes(dynamics: Any, replay: Any, pixels: int = 0) -> list[Episode]:
    """Every episode of a recorded replay as E's latents (or, with `pixels`, its frames average-pooled to
    pixels x pixels), its actions and its rewards."""
    if pixels:
        episodes = [replay.episode(k) for k in range(len(replay.lengths))]
        return [(pooled(torch.as_tensor(e["obs"]), pixels), torch.as_tensor(e["action"]).long(),
                 torch.as_tensor(e["reward"])) for e in episodes]
    with torch.no_grad():
        latents = latent_episodes(dynamics, replay)
    return [(z, a, torch.as_tensor(replay.episode(k)["reward"])) for k, (z, a) in enumerate(latents)]


def pooled(obs: torch.Tensor, size: int) -> torch.Tensor:
    """uint8 frames (T, H, W, 3) -> (T, 3, size, size) in [0, 1], each cell the mean of its pixels."""
    return F.adaptive_avg_pool2d(obs.permute(0, 3, 1, 2).float() / 255, size)


def features(episodes: list[Episode], kind: str, n: int, num_actions: int) -> tuple[torch.Tensor, torch.Tensor]:
    """Per step t >= n - 1 of every episode, the `kind` features (N, F) and whether r_t is positive (N,)."""
    xs, ys = [], []
    for z, actions, rewards in episodes:
        flat, onehot = z.flatten(1), F.one_hot(actions, num_actions).float()  # (T + 1, S), (T, A)
        for t in range(n - 1, len(actions)):
            if kind == "outcome":
                xs.append(torch.cat([flat[t], flat[t + 1], onehot[t]]))
            else:
                xs.append(torch.cat([flat[t - n + 1:t + 1].flatten(), onehot[t - n + 1:t + 1].flatten()]))
        ys.append(reward_class(rewards[n - 1:]) == POSITIVE)
    return torch.stack(xs), torch.cat(ys).float()


def best_f1(y: np.ndarray, score: np.ndarray) -> dict[str, float]:
    """The highest F1 over the thresholds, with its precision and recall."""
    ranked = y[np.argsort(-score, kind="stable")]
    hits = np.cumsum(ranked)
    precision, recall = hits / np.arange(1, len(y) + 1), hits / max(hits[-1], 1)
    f1 = 2 * precision * recall / np.maximum(precision + recall, 1e-12)
    k = int(f1.argmax())
    return {"f1": float(f1[k]), "precision": float(precision[k]), "recall": float(recall[k])}


def probe(train: tuple[torch.Tensor, torch.Tensor], valid: tuple[torch.Tensor, torch.Tensor],
          heldout: tuple[torch.Tensor, torch.Tensor], hidden: int, epochs: int, seed: int) -> dict[str, Any]:
    """Train a linear (hidden 0) or one-hidden-layer probe; the held-out scores at the epoch of best validation AP."""
    torch.manual_seed(seed)
    (x, y), (xv, yv), (xh, yh) = train, valid, heldout
    mean, std = x.mean(0), x.std(0) + 1e-4  # (F,) the training part's scale
    x, xv, xh = (x - mean) / std, (xv - mean) / std, (xh - mean) / std
    net = torch.nn.Linear(x.shape[1], 1) if hidden == 0 else torch.nn.Sequential(
        torch.nn.Linear(x.shape[1], hidden), torch.nn.ReLU(), torch.nn.Dropout(0.3), torch.nn.Linear(hidden, 1))
    optimizer = torch.optim.AdamW(net.parameters(), lr=1e-3, weight_decay=1e-2)
    pos_weight = ((1 - y.mean()) / y.mean().clamp_min(1e-6)).sqrt()
    best: dict[str, Any] = {"valid_ap": -1.0}
    for epoch in range(1, epochs + 1):
        net.train()
        for rows in torch.randperm(len(x)).split(256):
            loss = F.binary_cross_entropy_with_logits(net(x[rows])[:, 0], y[rows], pos_weight=pos_weight)
            optimizer.zero_grad()
            loss.backward()
            optimizer.step()
        net.eval()
        with torch.no_grad():
            valid_ap = average_precision(yv.numpy(), net(xv)[:, 0].numpy())
            if valid_ap > best["valid_ap"]:
                score = net(xh)[:, 0].numpy()
                best = {"valid_ap": valid_ap, "epoch": epoch, "ap": average_precision(yh.numpy(), score),
                        **best_f1(yh.numpy(), score)}
    return best


def predictability(train: list[Episode], heldout: list[Episode], n: int, num_actions: int, hiddens: Sequence[int],
                   epochs: int, seed: int) -> list[dict[str, Any]]:
    """Every feature set and probe's held-out scores, with the held-out base rate; the last fifth of the training
    steps picks the epoch."""
    results = []
    for kind in KINDS:
        (x, y), held = features(train, kind, n, num_actions), features(heldout, kind, n, num_actions)
        cut = len(y) * 4 // 5
        parts = {"the first four fifths of the training steps": (x[:cut], y[:cut]),
                 "the last fifth of the training steps": (x[cut:], y[cut:]), "the held-out episodes": held}
        for name, (_, labels) in parts.items():
            if not labels.any():
                raise ValueError(f"no positive reward in {name}")
        for hidden in hiddens:
            results.append({"features": kind, "hidden": hidden, "base_rate": float(held[1].mean()),
                            **probe(*parts.values(), hidden, epochs, seed)})
    return results


def table(results: list[dict[str, Any]]) -> str:
    """One row per feature set and probe."""
    lines = ["| features | probe | held-out average precision (base rate) | best F1: precision / recall |",
             "|---|---|---|---|"]
    for r in results:
        kind = {"outcome": "outcome (z_t, z_t+1, a_t)", "context": "context (z_t-n+1..z_t, a_t-n+1..a_t)"}[r["features"]]
        probe_name = "linear" if r["hidden"] == 0 else f"{r['hidden']} hidden"
        lines.append(f"| {kind} | {probe_name} | {r['ap']:.3f} ({r['base_rate']:.4f}) | {r['f1']:.2f}: "
                     f"{r['precision']:.2f} / {r['recall']:.2f} |")
    return "\n".join(lines)


def main(argv: Sequence[str] | None = None) -> int:
    """Probe a run's frozen E on the recorded datasets; print the table (or JSON)."""
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("run", type=Path, help="a world-model run (checkpoints/)")
    p.add_argument("--train", type=Path, required=True, help="the recorded training dataset")
    p.add_argument("--heldout", type=Path, required=True, help="the recorded held-out dataset")
    p.add_argument("--ckpt", default="last", help="a checkpoint in RUN/checkpoints by name, or a path (default last)")
    p.add_argument("--hidden", type=int, action="append", help="probe hidden units, 0 = linear (default: 0 and 256)")
    p.add_argument("--pixels", type=int, default=0, metavar="N",
                   help="probe the frames average-pooled to N x N instead of E's latents (what E may have lost)")
    p.add_argument("--epochs", type=int, default=30, help="probe training epochs")
    p.add_argument("--seed", type=int, default=0, help="probe weights and batches")
    p.add_argument("--threads", type=int, default=1, help="torch threads (default 1: one core)")
    p.add_argument("--json", action="store_true", help="print one JSON object instead of the table")
    a = p.parse_args(argv)
    torch.set_num_threads(a.threads)
    ckpt = checkpoint_path(a.run, a.ckpt)
    if not ckpt.is_file():
        print(f"reward_predictability: error: no checkpoint at {ckpt}", file=sys.stderr)
        return 2
    try:
        train, heldout = open_recorded(a.train), open_recorded(a.heldout)
    except ReplayError as err:
        print(f"reward_predictability: error: {err}", file=sys.stderr)
        return 2
    agent = Agent.load_from_checkpoint(ckpt, map_location="cpu", weights_only=True).eval()
    dynamics = agent.world_model.dynamics
    episodes = [rewarded_episodes(dynamics, replay, a.pixels) for replay in (train, heldout)]
    try:
        results = predictability(*episodes, dynamics.num_conditioning, agent.num_actions, a.hidden or [0, 256],
                                 a.epochs, a.seed)
    except ValueError as err:
        print(f"reward_predictability: error: {err}", file=sys.stderr)
        return 2
    print(json.dumps({"run": str(a.run), "pixels": a.pixels, "probes": results}, indent=1) if a.json else table(results))
    return 0


if __name__ == "__main__":
    sys.exit(main())
