"""DreamerV3's published Atari100k training returns in a window of agent steps: the anchor of docs/atari_cpu.md.

    python -m tools.analysis.dreamerv3_anchor atari100k-dreamerv3.json.gz                    # 10k-20k agent steps
    python -m tools.analysis.dreamerv3_anchor atari100k-dreamerv3.json.gz --steps 10000 14000 --games RoadRunner,Boxing

The file is `scores/atari100k-dreamerv3.json.gz` of danijar/dreamerv3: one record per task and seed, `xs` the env
frames at which training episodes ended (4 frames per agent step), `ys` their returns. Prints, per game, the mean of
the training returns of every seed's episodes that ended inside the window, their count and the seeds, as a table
and as JSON.
"""

from __future__ import annotations

import argparse
import gzip
import json
import re
import sys
from pathlib import Path

FRAMES_PER_STEP = 4  # Atari100k's frame skip: DreamerV3's xs count emulator frames
GAMES = ("RoadRunner", "KungFuMaster", "Boxing")


def task_name(game: str) -> str:
    """RoadRunner -> atari_road_runner (DreamerV3's task names)."""
    return "atari_" + re.sub(r"(?<!^)(?=[A-Z])", "_", game).lower()


def window_means(records: list[dict], games: list[str], low: int, high: int) -> dict[str, dict]:
    """{game: {mean, episodes, seeds}} of the training returns that ended between agent steps low and high."""
    out = {}
    for game in games:
        runs = [r for r in records if r["task"] == task_name(game)]
        if not runs:
            raise SystemExit(f"dreamerv3_anchor: no task {task_name(game)!r} in the file")
        returns = [y for r in runs for x, y in zip(r["xs"], r["ys"], strict=True)
                   if low * FRAMES_PER_STEP <= x <= high * FRAMES_PER_STEP]
        out[game] = {"mean": sum(returns) / len(returns) if returns else None, "episodes": len(returns),
                     "seeds": len(runs)}
    return out


def main(argv: list[str] | None = None) -> int:
    """Print the window's means as a table and as JSON."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("scores", type=Path, help="atari100k-dreamerv3.json.gz of danijar/dreamerv3")
    parser.add_argument("--steps", type=int, nargs=2, default=(10_000, 20_000), metavar=("LOW", "HIGH"),
                        help="the window, in agent steps (default: 10000 20000)")
    parser.add_argument("--games", default=",".join(GAMES), help="comma-separated game names (default: %(default)s)")
    args = parser.parse_args(argv)
    try:
        with gzip.open(args.scores, "rt") as f:
            records = json.load(f)
    except (OSError, ValueError) as err:
        print(f"dreamerv3_anchor: cannot read {args.scores}: {err}", file=sys.stderr)
        return 2
    means = window_means(records, args.games.split(","), *args.steps)
    print(f"DreamerV3 training returns, episodes ending at {args.steps[0]:,}-{args.steps[1]:,} agent steps")
    for game, row in means.items():
        mean = "-" if row["mean"] is None else f"{row['mean']:.1f}"
        print(f"  {game:<14} {mean:>9}  ({row['episodes']} episodes, {row['seeds']} seeds)")
    print(json.dumps({"steps": list(args.steps), "games": means}))
    return 0


if __name__ == "__main__":
    sys.exit(main())
