"""`FinalEvaluation`: at the end of a completed fit, the test protocol (docs/environments.md) and the run's `scores.json`."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import lightning as L

from jedi.callbacks.collector import find_collector
from jedi.evaluation import SCORES_FILE, evaluate_policy, scores_record, write_gifs, write_json_atomic


class FinalEvaluation(L.Callback):
    """Runs `episodes` test episodes with the trained policy (epsilon 0) when training reached max_epochs."""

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
    """Evaluate `agent` on `game`, write scores.json (and `record` GIFs under `<run>/episodes`), print the mean."""
    results = evaluate_policy(agent.evaluation_policy(seed), game, episodes=episodes, num_envs=num_envs, seed=seed,
                              record=record, env_kwargs=env_kwargs)
    data = scores_record(agent.method, game, run_seed, env_steps, results)
    path = output or run_dir / SCORES_FILE
    write_json_atomic(path, data)
    gifs = write_gifs(run_dir / "episodes", results) if record else []
    extra = f", {len(gifs)} GIFs in {run_dir / 'episodes'}" if gifs else ""
    print(f"evaluation: {game}, {episodes} episodes, mean return {data['mean_return']:.3f} -> {path}{extra}", flush=True)
    return data
