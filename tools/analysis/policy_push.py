"""Per action, what pushes the policy's logit in the run's imagination: the imagined rewards, the critic's values,
the entropy bonus, the trust region's anchor (`jedi.dream.policy_push`).

    python -m tools.analysis.policy_push runs/Boxing-seed1
    python -m tools.analysis.policy_push runs/Boxing-seed1 --ckpt epoch0040 --updates 50 --json

Loads the checkpoint (`checkpoints/<--ckpt>.ckpt`, weights_only) and the replay as it stood then, runs `--updates`
rollouts of a fresh imagination stream from the replay's segments as the actor-critic's updates would (nothing is
stepped), and prints per action the share of imagined steps that took it and the mean push on its logit from each
part of the loss (×1e4; positive: the update makes the action likelier); then the push from the rewards split by the
imagined step (1..horizon) of its episode at which each reward came.
"""

from __future__ import annotations

import argparse
import sys
from collections.abc import Sequence
from typing import Any

from jedi.agent.agent import Agent
from jedi.datamodules.replay import EpisodeReplay
from jedi.dream.policy_push import PARTS, policy_push
from tools.analysis._run_checkpoint import add_run_arguments, measure_and_print


def table(result: dict, meanings: Sequence[str]) -> str:
    """One row per action: its share of the imagined steps and each part's push on its logit (x1e4)."""
    lines = ["| action | share of imagined steps | push from rewards | from values | from entropy bonus | from anchor | total |",
             "|---|---|---|---|---|---|---|"]
    for a in range(result["actions"]):
        name = meanings[a] if a < len(meanings) else str(a)
        parts = [result[p][a] * 1e4 for p in PARTS]
        lines.append(f"| {a} {name} | {result['taken'][a]:.3f} | " + " | ".join(f"{x:+.2f}" for x in parts)
                     + f" | {sum(parts):+.2f} |")
    by_step = result["reward_by_step"]
    lines += ["", "| action | " + " | ".join(f"rewards of imagined step {k + 1}" for k in range(len(by_step))) + " |",
              "|---|" + "---|" * len(by_step)]
    for a in range(result["actions"]):
        name = meanings[a] if a < len(meanings) else str(a)
        lines.append(f"| {a} {name} | " + " | ".join(f"{step[a] * 1e4:+.2f}" for step in by_step) + " |")
    return "\n".join(lines + ["", f"{result['steps']} imagined steps; the policy's mean entropy {result['entropy']:.3f}"])


def main(argv: Sequence[str] | None = None) -> int:
    """Measure a run's policy push per action; print the table (or JSON)."""
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    add_run_arguments(p)
    p.add_argument("--updates", type=int, default=20, help="imagination rollouts averaged over")
    p.add_argument("--batch-size", type=int, default=32, help="imagined rows per rollout (the CPU setting's)")
    p.add_argument("--seed", type=int, default=0, help="the starts', the policy's and R's seed")
    a = p.parse_args(argv)

    def measure(agent: Agent, replay: EpisodeReplay) -> dict[str, Any]:
        return policy_push(agent.world_model, agent.actor_critic, replay, a.updates, a.batch_size, seed=a.seed)

    return measure_and_print("policy_push", a, measure, table)


if __name__ == "__main__":
    sys.exit(main())
