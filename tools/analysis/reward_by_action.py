"""Per action, the reward the world model's imagination gives it, apart into what R's action input and what D's
drawing of the outcome contribute, beside the replay's own rates (`jedi.dream.reward_by_action`).

    python -m tools.analysis.reward_by_action runs/Boxing-seed1
    python -m tools.analysis.reward_by_action runs/Boxing-seed1 --ckpt epoch0050 --contexts 1000 --json

Reads the run's replay as it stood at the checkpoint (`checkpoints/<--ckpt>.ckpt`, weights_only) and R's mean
probability of a positive reward (and of a negative one) for the step from the last of `--contexts` real contexts:
imagined (D's outcome of the action, R given it), outcome only (R given the real action), action only (D's outcome
of the real action), and on the encoded real next frame.
"""

from __future__ import annotations

import argparse
import sys
from collections.abc import Sequence
from typing import Any

from jedi.agent.agent import Agent
from jedi.datamodules.replay import EpisodeReplay
from jedi.dream.reward_by_action import reward_by_action
from tools.analysis._run_checkpoint import add_run_arguments, measure_and_print


def rate(value: float | None) -> str:
    """A probability or rate to 3 decimals; '-' for none."""
    return "-" if value is None else f"{value:.3f}"


def table(result: dict, meanings: Sequence[str]) -> str:
    """One row per action: the replay's steps and rates, then R's positive (negative) probability per reading."""
    lines = ["| action | replay steps | replay + (−) | imagined + (−) | outcome only + | action only + "
             "| real outcome + (−) |", "|---|---|---|---|---|---|---|"]
    data, im, real = result["data"], result["imagined"], result["real_outcome"]
    for a in range(result["actions"]):
        name = meanings[a] if a < len(meanings) else str(a)
        lines.append(f"| {a} {name} | {data['steps'][a]} | {rate(data['positive'][a])} ({rate(data['negative'][a])}) "
                     f"| {rate(im['positive'][a])} ({rate(im['negative'][a])}) "
                     f"| {rate(result['outcome_only']['positive'][a])} | {rate(result['action_only']['positive'][a])} "
                     f"| {rate(real['positive'][a])} ({rate(real['negative'][a])}) |")
    rho = ", ".join(f"{k.replace('_', ' ')} {rate(v)}" for k, v in result["agreement"].items())
    return "\n".join(lines + ["", f"{result['contexts']} contexts; rank correlation with the replay's positive rate "
                                   f"across the actions it took: {rho}"])


def main(argv: Sequence[str] | None = None) -> int:
    """Read a run's world model per action; print the table (or JSON)."""
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    add_run_arguments(p)
    p.add_argument("--contexts", type=int, default=400, help="real contexts sampled from the replay")
    p.add_argument("--seed", type=int, default=0, help="the contexts' and D's noise seed")
    a = p.parse_args(argv)

    def measure(agent: Agent, replay: EpisodeReplay) -> dict[str, Any]:
        return reward_by_action(agent.world_model, replay, a.contexts, a.seed)

    return measure_and_print("reward_by_action", a, measure, table)


if __name__ == "__main__":
    sys.exit(main())
