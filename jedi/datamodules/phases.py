"""The epoch, in order, and how each of its training phases samples the replay.

One epoch of `jedi fit` is, in this order:

1. collect: `jedi.training.collector.EnvCollector` steps the real environment (`on_train_epoch_start`) and appends
   to the replay;
2. `dynamics`: updates of the dynamics plugin (D, and E where the plugin has one) on replay segments;
3. `reward_end`: updates of R (and E) on replay segments;
4. `actor_critic`: updates of the actor-critic in imagination, starting from replay segments.

`OnlineReplayDataModule` yields each phase's batches in `PHASES` order and `Agent.training_step` routes each batch
to its component; a config's `data.phases` must name exactly these three phases (`check_phases`).
"""

from __future__ import annotations

import difflib
from collections.abc import Mapping
from dataclasses import dataclass

PHASES = ("dynamics", "reward_end", "actor_critic")
IMAGINATION = "actor_critic"  # its loss draws the segments imagined episodes start from itself, n at a time


class PhaseError(ValueError):
    """A `data.phases` config that does not name exactly the epoch's phases."""


@dataclass
class Phase:
    """How one training phase samples: batch shape, updates per epoch (the first epoch has its own count).

    Args:
        batch_size: segments per batch (for `actor_critic`: imagined episodes side by side).
        segment_length: frames per segment, conditioning frames included.
        steps_per_epoch: updates in every epoch after the first.
        first_epoch_steps: updates in the first epoch.
        beyond_end: whether segments may run past an episode's end (padded and masked; DIAMOND does it for R).
        start_after_epochs: the phase makes no updates in epochs 1..start_after_epochs (DIAMOND's
            `start_after_epochs`, 0 in its configs); `first_epoch_steps` applies to epoch 1 only, so a phase that
            starts later makes `steps_per_epoch` from its first epoch on, as in DIAMOND.
        reward_fraction: the share of each batch drawn among the steps with a non-zero reward, each segment
            ending at its step's outcome frame (0: DIAMOND's uniform draw only; `jedi.datamodules.sampling`).
    """

    batch_size: int = 32
    segment_length: int = 6
    steps_per_epoch: int = 400
    first_epoch_steps: int = 10_000
    beyond_end: bool = False
    start_after_epochs: int = 0
    reward_fraction: float = 0.0

    def __post_init__(self) -> None:
        if not 0.0 <= self.reward_fraction <= 1.0:
            raise PhaseError(f"data.phases: reward_fraction is a share of the batch in [0, 1], got {self.reward_fraction}")

    def steps_in_epoch(self, epoch: int) -> int:
        """Updates in the 1-based `epoch`: none until `start_after_epochs` have passed, then DIAMOND's counts."""
        if epoch <= self.start_after_epochs:
            return 0
        return self.first_epoch_steps if epoch == 1 else self.steps_per_epoch


def diamond_phases() -> dict[str, Phase]:
    """DIAMOND's three phases: D on 4+1+1 frames, R on burn-in 4 + horizon 15, imagination starting from 4 frames."""
    return {
        "dynamics": Phase(segment_length=6, first_epoch_steps=10_000, beyond_end=False),
        "reward_end": Phase(segment_length=19, first_epoch_steps=10_000, beyond_end=True),
        "actor_critic": Phase(segment_length=4, first_epoch_steps=5_000, beyond_end=False),
    }


def check_phases(phases: Mapping[str, Phase]) -> dict[str, Phase]:
    """The phases in epoch order; a missing or unknown phase name is a one-line `PhaseError`."""
    unknown = [name for name in phases if name not in PHASES]
    if unknown:
        close = difflib.get_close_matches(unknown[0], PHASES, n=1)
        hint = f" (did you mean {close[0]!r}?)" if close else ""
        raise PhaseError(f"data.phases: unknown phase {unknown[0]!r}{hint}; the phases are {', '.join(PHASES)}")
    missing = [name for name in PHASES if name not in phases]
    if missing:
        raise PhaseError(f"data.phases: missing {', '.join(map(repr, missing))}; every epoch trains "
                         f"{', '.join(PHASES)} (a phase with 0 updates is skipped)")
    return {name: phases[name] for name in PHASES}
