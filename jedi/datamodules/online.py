"""The online replay DataModule: each epoch, batches of segments for each training phase in turn."""

from __future__ import annotations

from collections.abc import Iterator
from pathlib import Path
from typing import Any

import lightning as L
import numpy as np
import torch
from torch.utils.data import DataLoader, IterableDataset

from jedi.datamodules.phases import IMAGINATION, Phase, check_phases, diamond_phases
from jedi.datamodules.replay import EpisodeReplay, ReplayError, open_recorded
from jedi.datamodules.sampling import DIAMOND_RECENCY, Segments, sample_segments
from jedi.games import resolve_game


def segments_to_batch(phase: str, segments: Segments) -> dict[str, Any]:
    """Torch tensors of a segment batch, observations channel-first: obs (B, L, C, H, W) uint8."""
    batch: dict[str, Any] = {"phase": phase}
    for name, value in vars(segments).items():
        tensor = torch.from_numpy(value)
        batch[name] = tensor.permute(0, 1, 4, 2, 3) if name == "obs" else tensor
    return batch


class PhaseBatches(IterableDataset):
    """One epoch of batches: every batch of the first phase, then of the second, ... sampled when drawn.

    The imagination phase's batches are only its tag and batch size: its loss restarts imagined episodes from
    segments it samples itself (`OnlineReplayDataModule.sample`), as many as episodes end.
    """

    def __init__(self, datamodule: OnlineReplayDataModule) -> None:
        self.datamodule = datamodule

    def __len__(self) -> int:
        """Batches in the epoch, exact (num_workers=0), so that Lightning knows the epoch's length."""
        return sum(self.datamodule.schedule().values())

    def __iter__(self) -> Iterator[dict[str, Any]]:
        dm = self.datamodule
        for phase, count in dm.schedule().items():
            for _ in range(count):
                yield {"phase": phase, "batch_size": dm.phases[phase].batch_size} if phase == IMAGINATION else dm.sample(phase)


class OnlineReplayDataModule(L.LightningDataModule):
    """Owns the run's replay; its train loader yields `{"phase": name, obs, action, ...}` batches per phase.

    The replay lives in `replay_dir` (default `<trainer.default_root_dir>/replay`), beside the checkpoints,
    never inside them: `state_dict()` holds only lengths, a fingerprint and the sampler's RNG state.
    `game` and `env` (keyword arguments of `jedi.envs.make_env`) name the environment the run collects from
    and is evaluated on; `jedi fit` passes them to the collector.

    Args:
        game: any of the 26 Atari100k games (case-insensitive), or Catch.
        env: keyword arguments of `jedi.envs.make_env`, e.g. `{frame_skip: [2, 6]}` (the stochastic variant).
        replay_dir: where the replay's files live (default `<trainer.default_root_dir>/replay`).
        fixed_replay: a recorded dataset (tools/analysis/record_dataset.py's `DIR/train`) the phases sample instead
            of the run's own replay, read whole and never appended to (`collector.budget` must be 0).
        frame_shape: (height, width, channels) of a stored frame.
        phases: per training phase (`dynamics`, `reward_end`, `actor_critic`, trained in this order): batch size, segment length,
            updates per epoch and in the first epoch, the epochs before the phase starts (default: DIAMOND's).
        recency: sampling weights of the episodes split into this many chronological groups, oldest first
            (DIAMOND's: 0.1, 0.1, 0.1, 0.7); null: every step equally likely.
        seed: seed of the segment sampler (`jedi fit` sets it from `seed_everything`).
    """

    def __init__(
        self,
        game: str = "Breakout",
        env: dict[str, Any] | None = None,
        replay_dir: str | None = None,
        fixed_replay: str | None = None,
        frame_shape: tuple[int, int, int] = (64, 64, 3),
        phases: dict[str, Phase] | None = None,
        recency: tuple[float, ...] | None = DIAMOND_RECENCY,
        seed: int = 0,
    ) -> None:
        super().__init__()
        self.game = resolve_game(game)
        self.env = dict(env or {})
        self.seed = seed
        self.replay_dir = replay_dir
        self.fixed_replay = fixed_replay
        self.frame_shape = tuple(frame_shape)
        self.phases = check_phases(diamond_phases() if phases is None else phases)
        self.recency = recency
        self.rng = np.random.default_rng(seed)
        self.replay: EpisodeReplay | None = None

    def setup(self, stage: str) -> None:
        """Open (or create) the replay files."""
        if self.replay is None and self.fixed_replay:
            self.replay = open_recorded(self.fixed_replay)
            if self.replay.frame_shape != self.frame_shape:
                raise ReplayError(f"data.fixed_replay {self.fixed_replay} holds frames of shape {self.replay.frame_shape}, "
                                  f"data.frame_shape is {self.frame_shape}")
        if self.replay is None:
            directory = Path(self.replay_dir) if self.replay_dir else Path(self.trainer.default_root_dir) / "replay"
            self.replay = EpisodeReplay(directory, self.frame_shape)

    def schedule(self) -> dict[str, int]:
        """Batches of each phase in the current epoch (the first epoch has DIAMOND's longer counts)."""
        epoch = 1 if self.trainer is None else self.trainer.current_epoch + 1  # 1-based, as DIAMOND counts
        return {name: p.steps_in_epoch(epoch) for name, p in self.phases.items()}

    def sample(self, phase: str, batch_size: int | None = None) -> dict[str, Any]:
        """A batch of the phase's segments (`batch_size`, default the phase's), drawn now from everything collected."""
        p = self.phases[phase]
        segments = sample_segments(self.replay, self.rng, batch_size or p.batch_size, p.segment_length,
                                   beyond_end=p.beyond_end, recency=self.recency, reward_fraction=p.reward_fraction)
        return segments_to_batch(phase, segments)

    def train_dataloader(self) -> DataLoader:
        """Batches sampled in the main process (num_workers=0) so each epoch sees the data collected at its start."""
        return DataLoader(PhaseBatches(self), batch_size=None, num_workers=0)

    def state_dict(self) -> dict[str, Any]:
        """Replay lengths and fingerprint (after a flush), the sampler's RNG state and the game (checked at resume)."""
        return {"replay": self.replay.state_dict(), "rng": self.rng.bit_generator.state, "game": self.game}

    def load_state_dict(self, state: dict[str, Any]) -> None:
        """Return the replay and the sampler to a checkpoint's state."""
        self.replay.load_state_dict(state["replay"])
        self.rng.bit_generator.state = state["rng"]
