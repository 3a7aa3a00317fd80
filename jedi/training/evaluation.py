"""The final test protocol of a run (docs/environments.md): N test episodes, the run's `scores.json`, GIFs.

`FinalEvaluation` runs it at the end of a completed fit; `jedi evaluate` runs it on a checkpoint.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import lightning as L

from jedi.envs.episodes import EpisodeResult, run_episodes
from jedi.run.scores import SCORES_FILE, scores_record, write_json_atomic
from jedi.training.collector import find_collector


class FinalEvaluation(L.Callback):
    """Runs `episodes` test episodes with the trained policy (epsilon 0) when training reached max_epochs.

    Args:
        episodes: test episodes at the end of the fit (the paper: 100; 0: none).
        num_envs: environments run in parallel, the policy batched over them.
        record: save the first `record` test episodes as animated GIFs in `<run>/episodes/`.
        seed: test episode k is reset with seed `seed + k`; the policy's sampling is seeded with it too.
    """

    def __init__(self, episodes: int = 100, num_envs: int = 8, record: int = 0, seed: int = 0) -> None:
        self.episodes = episodes
        self.num_envs = num_envs
        self.record = record
        self.seed = seed

    def on_fit_end(self, trainer: L.Trainer, pl_module: L.LightningModule) -> None:
        """Evaluate and write `<run>/scores.json` (skipped for an interrupted fit or episodes=0)."""
        if self.episodes < 1 or trainer.interrupted or trainer.current_epoch < (trainer.max_epochs or 0):
            return
        collector = find_collector(trainer)
        dm = trainer.datamodule
        data = run_evaluation(pl_module, game=dm.game, env_kwargs=dm.env, run_seed=dm.seed,
                              env_steps=collector.env_steps if collector else 0, run_dir=Path(trainer.default_root_dir),
                              episodes=self.episodes, num_envs=self.num_envs, record=self.record, seed=self.seed)
        for logger in trainer.loggers:
            logger.log_metrics({"eval/mean_return": data["mean_return"]}, step=trainer.global_step)
            logger.save()


def run_evaluation(agent: Any, *, game: str, env_kwargs: dict[str, Any], run_seed: int, env_steps: int, run_dir: Path,
                   episodes: int, num_envs: int, record: int, seed: int, output: Path | None = None) -> dict[str, Any]:
    """Evaluate `agent` on `game` (test episodes: no life-loss ending, raw rewards), write scores.json (and `record`
    GIFs under `<run>/episodes`), print the mean."""
    results = run_episodes(agent.evaluation_policy(seed), game, episodes=episodes, num_envs=num_envs, seed=seed,
                           record=record, **env_kwargs)
    data = scores_record(agent.method, game, run_seed, env_steps, [r.ret for r in results], [r.length for r in results])
    path = output or run_dir / SCORES_FILE
    write_json_atomic(path, data)
    gifs = write_gifs(run_dir / "episodes", results) if record else []
    extra = f", {len(gifs)} GIFs in {run_dir / 'episodes'}" if gifs else ""
    print(f"evaluation: {game}, {episodes} episodes, mean return {data['mean_return']:.3f} -> {path}{extra}", flush=True)
    return data


def write_gifs(directory: Path, results: list[EpisodeResult], fps: int = 15) -> list[Path]:
    """Each recorded episode as `episode_KKK.gif` (the agent's 64x64 frames, upscaled 4x); returns the paths."""
    from PIL import Image

    directory.mkdir(parents=True, exist_ok=True)
    paths = []
    for k, result in enumerate(results):
        if result.frames is None:
            continue
        frames = result.frames.repeat(4, axis=1).repeat(4, axis=2)  # (T, 4H, 4W, 3)
        images = [Image.fromarray(f) for f in frames]
        path = directory / f"episode_{k:03d}.gif"
        images[0].save(path, save_all=True, append_images=images[1:], duration=int(1000 / fps), loop=0)
        paths.append(path)
    return paths
