"""The world model's reward gate on held-out episodes: R's positive-reward recall and precision on encoded real frames
and on each of D's imagined steps 1..5 from real contexts (`jedi.agent.reward_recall`).

    python -m tools.analysis.reward_gate runs/wm-Boxing --heldout datasets/Boxing/heldout
    python -m tools.analysis.reward_gate runs/wm-Boxing --heldout datasets/Boxing/heldout --stride 2 --json
    python -m tools.analysis.reward_gate runs/wm-Boxing --heldout datasets/Boxing/heldout --sampling-steps 3 --sigma-min 0.002

Beside them, the area under each precision-recall curve of R's positive-reward probability (its average precision;
`tools/analysis/reward_predictability.py` gives what the context alone allows). The gate: at least 200 positive
rewards at each step; recall on real frames >= 0.5; on every imagined step >= 0.7x that, at a precision no more
than 0.1 below the real frames'. Beside it, per step, the latent mean squared error of D's state and of the last
real context state held still (what a model without dynamics scores), and how far D's one-step prediction moves
when the last action is another window's. Loads `checkpoints/<--ckpt>.ckpt` (weights_only).
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import sys
from collections.abc import Sequence
from pathlib import Path

from jedi.agent.agent import Agent
from jedi.agent.reward_recall import gate, reward_recall_by_step
from jedi.cli.fit import set_cpu_threads
from jedi.datamodules.replay import ReplayError, open_recorded
from jedi.run.checkpoints import checkpoint_path


def table(result: dict, verdict: dict) -> str:
    """Per imagined step: positives, recall and precision on real and on imagined states; then the gate."""
    lines = ["| imagined step | positive rewards | recall real / imagined | precision real / imagined "
             "| average precision real / imagined | latent MSE: D / last context state held |", "|---|---|---|---|---|---|"]
    real, imagined, error = result["real"], result["imagined"], result["latent_error"]
    for j in range(result["steps"]):
        lines.append(f"| {j + 1} | {real['positives'][j]:.0f} | {real['recall'][j]:.2f} / {imagined['recall'][j]:.2f} "
                     f"| {real['precision'][j]:.2f} / {imagined['precision'][j]:.2f} "
                     f"| {real['average_precision'][j]:.3f} / {imagined['average_precision'][j]:.3f} "
                     f"| {error['imagined'][j]:.4f} / {error['copy_last'][j]:.4f} |")
    lines += ["", f"D's one-step prediction under another window's last action moves by a latent MSE of "
                  f"{result['action_effect']:.5f} (the last context state held: {error['copy_last'][0]:.5f})"]
    checks = ", ".join(f"{name} {'ok' if ok else 'FAILED'}" for name, ok in verdict["checks"].items())
    lines += ["", f"real recall {verdict['real_recall']:.2f}, real precision {verdict['real_precision']:.2f}: {checks}; "
                  f"gate {'passed' if verdict['passed'] else 'failed'}"]
    return "\n".join(lines)


def main(argv: Sequence[str] | None = None) -> int:
    """Score a run's world model on a held-out replay; print the table (or JSON)."""
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("run", type=Path, help="a run directory (checkpoints/)")
    p.add_argument("--heldout", type=Path, required=True, help="a recorded replay (tools/analysis/record_dataset.py)")
    p.add_argument("--steps", type=int, default=5, help="imagined steps scored")
    p.add_argument("--stride", type=int, default=1, help="steps between the starts of two windows")
    p.add_argument("--ckpt", default="last", help="a checkpoint in RUN/checkpoints by name, or a path (default last)")
    p.add_argument("--sampling-steps", type=int, help="D's sampling steps instead of the checkpoint's (no retraining)")
    p.add_argument("--sigma-min", type=float, help="the sampler's last non-zero sigma instead of the checkpoint's")
    p.add_argument("--json", action="store_true", help="print one JSON object")
    a = p.parse_args(argv)
    set_cpu_threads()
    ckpt = checkpoint_path(a.run, a.ckpt)
    if not ckpt.is_file():
        print(f"reward_gate: error: no checkpoint at {ckpt}", file=sys.stderr)
        return 2
    try:
        replay = open_recorded(a.heldout)
    except ReplayError as err:
        print(f"reward_gate: error: {err}", file=sys.stderr)
        return 2
    agent = Agent.load_from_checkpoint(ckpt, map_location="cpu", weights_only=True).eval()
    dynamics = agent.world_model.dynamics
    changes = {k: v for k, v in (("num_steps", a.sampling_steps), ("sigma_min", a.sigma_min)) if v is not None}
    try:
        dynamics.sampler = dataclasses.replace(dynamics.sampler, **changes)
    except ValueError as err:
        print(f"reward_gate: error: {err}", file=sys.stderr)
        return 2
    result = reward_recall_by_step(agent.world_model, replay, a.steps, a.stride)
    verdict = gate(result)
    print(json.dumps(result | verdict, indent=1) if a.json else table(result, verdict))
    return 0


if __name__ == "__main__":
    sys.exit(main())
