"""Benchmark of the replay: segment sampling batches/s per phase shape, and the cost of a checkpoint's replay state.

    python -m tools.bench.replay_sampling [--json] [--steps 100000]

Fills a replay in a temporary directory with `--steps` steps of random 64x64x3 frames (the whole Atari100k
budget by default, ~1.2 GB of sparse files), then times `sample_segments` for DIAMOND's three phase shapes and
`state_dict()` (flush + fingerprint) as a checkpoint calls it, after 100 new steps (one epoch's collection).
"""

from __future__ import annotations

import argparse
import tempfile
import time

import numpy as np

from jedi.datamodules.online import diamond_phases
from jedi.datamodules.replay import EpisodeReplay
from jedi.datamodules.sampling import sample_segments
from tools.bench._output import print_measurements


def fill(replay: EpisodeReplay, steps: int, rng: np.random.Generator) -> float:
    """Append `steps` steps in episodes of 50..500 steps; returns microseconds per step."""
    frames = rng.integers(0, 256, size=(64, 64, 64, 3), dtype=np.uint8)  # a pool of distinct frames
    start = time.perf_counter()
    done = 0
    while done < steps:
        length = min(int(rng.integers(50, 500)), steps - done)
        replay.start_episode(frames[done % 64])
        for t in range(length):
            replay.add_step(t % 4, float(t % 7 == 0), t == length - 1, False, frames[(done + t) % 64])
        done += length
    return (time.perf_counter() - start) / steps * 1e6


def batches_per_s(replay: EpisodeReplay, batch_size: int, length: int, beyond_end: bool, seconds: float = 2.0) -> float:
    """Sampled batches per second over about `seconds`."""
    rng = np.random.default_rng(0)
    n, start = 0, time.perf_counter()
    while time.perf_counter() - start < seconds:
        sample_segments(replay, rng, batch_size, length, beyond_end=beyond_end)
        n += 1
    return n / (time.perf_counter() - start)


def main() -> None:
    """Run the measurements and print them."""
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--json", action="store_true", help="print one JSON object")
    p.add_argument("--steps", type=int, default=100_000)
    args = p.parse_args()
    rng = np.random.default_rng(0)
    results: dict[str, float] = {}
    with tempfile.TemporaryDirectory() as directory:
        replay = EpisodeReplay(directory)
        results["append_us_per_step"] = fill(replay, args.steps, rng)
        replay.state_dict()
        for name, phase in diamond_phases().items():
            key = f"sample_{name}_{phase.batch_size}x{phase.segment_length}_batches_per_s"
            results[key] = batches_per_s(replay, phase.batch_size, phase.segment_length, phase.beyond_end)
        fill(replay, 100, rng)
        start = time.perf_counter()
        replay.state_dict()
        results["checkpoint_state_ms_after_100_steps"] = (time.perf_counter() - start) * 1e3
    results["replay_steps"] = args.steps
    print_measurements(results, args.json)


if __name__ == "__main__":
    main()
