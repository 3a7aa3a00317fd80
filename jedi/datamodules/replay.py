"""Episode replay for the whole 100k-step budget: uint8 frames and step data in append-only files.

Layout: episode k's observations obs_0 .. obs_T (T steps, obs_T the final or latest observation) are the
frames [start_k + k, start_k + k + T] and its steps are [start_k, start_k + T), where start_k is the step at
which the episode began. Nothing below the logical length is ever rewritten, so every checkpoint's
`state_dict()` (the lengths plus a fingerprint) keeps describing the same data: saving is a flush, not a
copy, and a crash while saving leaves every earlier checkpoint's replay intact.
"""

from __future__ import annotations

import json
import zlib
from pathlib import Path
from typing import Any

import numpy as np

from jedi.datamodules.storage import AppendOnlyArray

FORMAT_VERSION = 1
STEP_FIELDS = {"action": np.int64, "reward": np.float32, "terminated": np.bool_, "truncated": np.bool_}
FINGERPRINT_TAIL = 256  # items of each array hashed to recognise the data a checkpoint saw
CRC_ITEMS = 4096  # items of an array read at a time by the whole-file checksum


class ReplayError(RuntimeError):
    """The replay on disk does not match what a checkpoint or the caller expects."""


class EpisodeReplay:
    """Episodes of one run in `directory`: appended step by step by the collector, read by the sampler."""

    def __init__(self, directory: Path | str, frame_shape: tuple[int, int, int] = (64, 64, 3)) -> None:
        self.directory = Path(directory)
        self.frame_shape = tuple(frame_shape)
        self.directory.mkdir(parents=True, exist_ok=True)
        self._check_meta()
        self.frames = AppendOnlyArray(self.directory / "frames.u8", np.uint8, self.frame_shape)
        self.steps = {name: AppendOnlyArray(self.directory / f"{name}.bin", dtype) for name, dtype in STEP_FIELDS.items()}
        self.starts = AppendOnlyArray(self.directory / "episode_starts.bin", np.int64)
        self.n_steps = 0
        self.n_episodes = 0
        self._starts = np.zeros(0, dtype=np.int64)  # (n_episodes,) in-memory copy of episode_starts
        self._open = False  # whether the last episode can still take steps
        self._crc = {name: (0, 0) for name in self._arrays()}  # per array: (items checksummed, CRC-32 of them)

    def _check_meta(self) -> None:
        """Write the format description, or check an existing one matches this replay's frame shape."""
        path = self.directory / "meta.json"
        meta = {"format_version": FORMAT_VERSION, "frame_shape": list(self.frame_shape)}
        if path.exists():
            found = json.loads(path.read_text())
            if found != meta:
                raise ReplayError(f"{path}: replay format {found} does not match the expected {meta}")
        else:
            path.write_text(json.dumps(meta) + "\n")

    def _arrays(self) -> dict[str, AppendOnlyArray]:
        """Every array by name (its file's stem)."""
        return {"frames": self.frames, "episode_starts": self.starts, **self.steps}

    def _lengths(self, n_steps: int, n_episodes: int) -> dict[str, int]:
        """Items of each array at the given replay lengths."""
        return {"frames": n_steps + n_episodes, "episode_starts": n_episodes} | {name: n_steps for name in self.steps}

    def _checksums(self, n_steps: int, n_episodes: int) -> dict[str, int]:
        """CRC-32 of every array up to the given lengths, extending the ones kept from the last save or load."""
        crcs = {}
        for name, n in self._lengths(n_steps, n_episodes).items():
            array = self._arrays()[name]
            done, crc = self._crc[name] if self._crc[name][0] <= n else (0, 0)
            for start in range(done, n, CRC_ITEMS):
                crc = zlib.crc32(array.read(slice(start, min(n, start + CRC_ITEMS))).tobytes(), crc)
            self._crc[name] = (n, crc)
            crcs[name] = crc
        return crcs

    @property
    def n_frames(self) -> int:
        """Frames stored: one per step plus each episode's first observation."""
        return self.n_steps + self.n_episodes

    @property
    def lengths(self) -> np.ndarray:
        """Steps of each episode, (n_episodes,)."""
        return np.diff(np.append(self._starts, self.n_steps))

    @property
    def step_starts(self) -> np.ndarray:
        """Step index of each episode's first step, (n_episodes,)."""
        return self._starts

    @property
    def frame_starts(self) -> np.ndarray:
        """Frame index of each episode's first observation, (n_episodes,)."""
        return self._starts + np.arange(self.n_episodes)

    def start_episode(self, obs: np.ndarray) -> None:
        """Begin an episode with its first observation (an open episode before it is cut where it stands)."""
        self.starts.write(self.n_episodes, np.array([self.n_steps]))
        self.frames.write(self.n_frames, obs[None])
        self._starts = np.append(self._starts, self.n_steps)
        self.n_episodes += 1
        self._open = True

    def add_step(self, action: int, reward: float, terminated: bool, truncated: bool, next_obs: np.ndarray) -> None:
        """Record one environment step of the open episode and the observation it led to."""
        if not self._open:
            raise ReplayError("add_step without an open episode: call start_episode first")
        for name, value in zip(STEP_FIELDS, (action, reward, terminated, truncated), strict=True):
            self.steps[name].write(self.n_steps, np.array([value], dtype=STEP_FIELDS[name]))
        self.frames.write(self.n_frames, next_obs[None])
        self.n_steps += 1
        self._open = not (terminated or truncated)

    def episode(self, k: int) -> dict[str, np.ndarray]:
        """All of episode k: obs (T+1, H, W, C) and each step field (T,)."""
        start, length = int(self._starts[k]), int(self.lengths[k])
        frame = int(self.frame_starts[k])
        out = {name: self.steps[name].read(slice(start, start + length)) for name in STEP_FIELDS}
        return {"obs": self.frames.read(slice(frame, frame + length + 1)), **out}

    def _fingerprint(self, n_steps: int, n_episodes: int) -> int:
        """CRC of the tails of every array up to the given lengths: what a checkpoint expects to find."""
        crc = zlib.crc32(np.array([n_steps, n_episodes], dtype=np.int64).tobytes())
        n_frames = n_steps + n_episodes
        parts = [(self.frames, n_frames, 2), (self.starts, n_episodes, FINGERPRINT_TAIL)]
        parts += [(array, n_steps, FINGERPRINT_TAIL) for array in self.steps.values()]
        for array, n, tail in parts:
            if n > array.capacity:
                raise ReplayError(f"{array.path} holds {array.capacity} items, the checkpoint needs {n}")
            if n:
                crc = zlib.crc32(array.read(slice(max(0, n - tail), n)).tobytes(), crc)
        return crc

    def flush(self) -> None:
        """Write every dirty page to disk."""
        for array in (self.frames, self.starts, *self.steps.values()):
            array.flush()

    def state_dict(self) -> dict[str, Any]:
        """Flush, then what a checkpoint stores (a few hundred bytes, no frames): the lengths, a fingerprint of the
        tails and each array's CRC-32 up to its length (extended from the last save's: only new items are read)."""
        self.flush()
        return {"n_steps": self.n_steps, "n_episodes": self.n_episodes, "open": self._open,
                "fingerprint": self._fingerprint(self.n_steps, self.n_episodes),
                "crc": self._checksums(self.n_steps, self.n_episodes)}

    def load_state_dict(self, state: dict[str, Any]) -> None:
        """Return to a checkpoint's lengths; whatever was appended after it is ignored and overwritten later.

        The whole replay up to those lengths is read once and checked against the checkpoint's CRCs (about a second
        for 100k steps of frames): a corrupted file is an error naming it, not silent training on wrong data.
        """
        n_steps, n_episodes = int(state["n_steps"]), int(state["n_episodes"])
        if self._fingerprint(n_steps, n_episodes) != state["fingerprint"]:
            raise ReplayError(
                f"{self.directory}: the replay no longer holds the data this checkpoint saw "
                "(was it overwritten by a run resumed from an earlier checkpoint?)"
            )
        self._crc = {name: (0, 0) for name in self._arrays()}
        if "crc" in state:  # (checkpoints written before the CRCs were kept have only the fingerprint)
            found = self._checksums(n_steps, n_episodes)
            bad = [name for name, crc in state["crc"].items() if found[name] != crc]
            if bad:
                path = self._arrays()[bad[0]].path
                raise ReplayError(f"{path}: corrupted: its first {self._lengths(n_steps, n_episodes)[bad[0]]} items do "
                                  "not match the checkpoint's checksum")
        self.n_steps, self.n_episodes = n_steps, n_episodes
        self._starts = self.starts.read(slice(0, n_episodes)) if n_episodes else np.zeros(0, dtype=np.int64)
        self._open = bool(state["open"])


CONTENTS_FILE = "contents.json"  # a recorded dataset's lengths and checksums: its replay's state_dict


def write_contents(replay: EpisodeReplay) -> None:
    """Close a recorded replay: its lengths and checksums in `contents.json`, so `open_recorded` reads it whole."""
    state = replay.state_dict()
    (replay.directory / CONTENTS_FILE).write_text(json.dumps(state) + "\n")


def open_recorded(directory: Path | str) -> EpisodeReplay:
    """A recorded replay (tools/analysis/record_dataset.py) with everything `write_contents` saw, checked against its
    checksums; a directory without `contents.json` is a ReplayError."""
    directory = Path(directory)
    for name in ("meta.json", CONTENTS_FILE):
        if not (directory / name).is_file():
            raise ReplayError(f"{directory}: not a recorded dataset ({name} not found; tools/analysis/record_dataset.py "
                              "writes one)")
    meta = json.loads((directory / "meta.json").read_text())
    replay = EpisodeReplay(directory, tuple(meta["frame_shape"]))
    replay.load_state_dict(json.loads((directory / CONTENTS_FILE).read_text()))
    return replay


def replay_at_checkpoint(run: Path, checkpoint: dict[str, Any]) -> EpisodeReplay:
    """The replay of the run in `run` as it stood when `checkpoint` was written."""
    meta = json.loads((Path(run) / "replay" / "meta.json").read_text())
    replay = EpisodeReplay(Path(run) / "replay", tuple(meta["frame_shape"]))
    replay.load_state_dict(checkpoint["OnlineReplayDataModule"]["replay"])
    return replay
