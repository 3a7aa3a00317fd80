"""Evaluating the policy: a few test episodes every few epochs during training, and the final test protocol
(docs/environments.md: N test episodes, the run's `scores.json`, GIFs).

`Evaluation` does both during `jedi fit`; `jedi evaluate` runs the final protocol on a checkpoint.
"""

from __future__ import annotations

import time
from pathlib import Path
from typing import Any

import lightning as L
import numpy as np
from lightning.pytorch.callbacks import Timer

from jedi.envs.episodes import EpisodeResult, run_episodes
from jedi.envs.gif import save_gif
from jedi.run.scores import EVALUATIONS_FILE, SCORES_FILE, scores_record, write_evaluations, write_json_atomic
from jedi.training.collector import find_collector


class Evaluation(L.Callback):
    """Test episodes with the policy (epsilon 0): `episodes_during_training` every `every_n_epochs` epochs, logged
    as `eval/return_mean` and `eval/return_std` against env steps and kept in `<run>/evaluations.csv`; and
    `episodes` when training reached max_epochs, written to `<run>/scores.json`.

    Args:
        episodes: test episodes at the end of the fit (the paper: 100; 0: none).
        num_envs: environments run in parallel, the policy batched over them.
        record: save the first `record` final test episodes as animated GIFs in `<run>/episodes/`.
        seed: test episode k is reset with seed `seed + k`; the policy's sampling is seeded with it too.
        every_n_epochs: evaluate during training after every this-many epochs (DIAMOND: 10; 0: never).
        episodes_during_training: test episodes of each evaluation during training (DIAMOND: 4).
    """

    def __init__(self, episodes: int = 100, num_envs: int = 8, record: int = 0, seed: int = 0,
                 every_n_epochs: int = 10, episodes_during_training: int = 4) -> None:
        self.episodes = episodes
        self.num_envs = num_envs
        self.record = record
        self.seed = seed
        self.every_n_epochs = every_n_epochs
        self.episodes_during_training = episodes_during_training
        self.rows: list[dict[str, Any]] = []  # evaluations.csv, restored with the checkpoint
        self.train_s = 0.0  # the run's wall-clock seconds up to the current epoch's end, resumed runs included
        self._clock = 0.0

    def state_dict(self) -> dict[str, Any]:
        """The evaluations so far and the run's wall-clock time."""
        return {"rows": [dict(row) for row in self.rows], "train_s": self.train_s}

    def load_state_dict(self, state: dict[str, Any]) -> None:
        """Continue from a checkpoint's evaluations (later ones, of a run resumed from an earlier epoch, are dropped)."""
        self.rows = [dict(row) for row in state["rows"]]
        self.train_s = float(state["train_s"])

    def on_train_start(self, trainer: L.Trainer, pl_module: L.LightningModule) -> None:
        """Start the wall clock; rewrite evaluations.csv as of the checkpoint the fit starts from."""
        self._clock = time.perf_counter()
        if trainer.is_global_zero and (self.rows or self._file(trainer).exists()):
            write_evaluations(self._file(trainer), self.rows)

    def on_train_epoch_end(self, trainer: L.Trainer, pl_module: L.LightningModule) -> None:
        """Every `every_n_epochs` epochs, run `episodes_during_training` test episodes and log their returns."""
        now = time.perf_counter()
        self.train_s += now - self._clock
        self._clock = now
        epoch = trainer.current_epoch + 1
        if self.every_n_epochs < 1 or self.episodes_during_training < 1 or epoch % self.every_n_epochs:
            return
        dm = trainer.datamodule
        collector = find_collector(trainer)
        env_steps = collector.env_steps if collector else trainer.global_step
        was_training = pl_module.training
        pl_module.eval()
        try:
            results = run_episodes(pl_module.evaluation_policy(self.seed), dm.game, episodes=self.episodes_during_training,
                                   num_envs=min(self.num_envs, self.episodes_during_training), seed=self.seed, **dm.env)
        finally:
            pl_module.train(was_training)
        returns = np.array([r.ret for r in results], dtype=np.float64)  # (episodes,)
        row = {"method": pl_module.method, "game": dm.game, "seed": dm.seed, "epoch": epoch, "env_steps": env_steps,
               "train_s": round(self.train_s, 3), "episodes": len(returns), "return_mean": float(returns.mean()),
               "return_std": float(returns.std())}
        self.rows.append(row)
        if trainer.is_global_zero:
            write_evaluations(self._file(trainer), self.rows)
        for logger in trainer.loggers:  # step = env steps: the learning curve's x axis
            logger.log_metrics({"eval/return_mean": row["return_mean"], "eval/return_std": row["return_std"],
                                "eval/train_s": row["train_s"]}, step=env_steps)

    def on_fit_end(self, trainer: L.Trainer, pl_module: L.LightningModule) -> None:
        """Evaluate and write `<run>/scores.json` once the fit reached max_epochs or its `trainer.max_time` (skipped
        for an interrupted fit or episodes=0)."""
        finished = trainer.current_epoch >= (trainer.max_epochs or 0) or out_of_time(trainer)
        if self.episodes < 1 or trainer.interrupted or not finished:
            return
        collector = find_collector(trainer)
        dm = trainer.datamodule
        env_steps = collector.env_steps if collector else 0
        data = run_evaluation(pl_module, game=dm.game, env_kwargs=dm.env, run_seed=dm.seed, env_steps=env_steps,
                              run_dir=Path(trainer.default_root_dir), episodes=self.episodes, num_envs=self.num_envs,
                              record=self.record, seed=self.seed, train_s=self.train_s)
        for logger in trainer.loggers:
            logger.log_metrics({"eval/final_return_mean": data["mean_return"]}, step=env_steps)
            logger.save()

    @staticmethod
    def _file(trainer: L.Trainer) -> Path:
        """`<run>/evaluations.csv`."""
        return Path(trainer.default_root_dir) / EVALUATIONS_FILE


def out_of_time(trainer: L.Trainer) -> bool:
    """Whether the fit stopped at its time budget (`trainer.max_time`, Lightning's Timer callback)."""
    remaining = [c.time_remaining() for c in trainer.callbacks if isinstance(c, Timer)]
    return any(r is not None and r <= 0 for r in remaining)


def run_evaluation(agent: Any, *, game: str, env_kwargs: dict[str, Any], run_seed: int, env_steps: int, run_dir: Path,
                   episodes: int, num_envs: int, record: int, seed: int, output: Path | None = None,
                   train_s: float | None = None) -> dict[str, Any]:
    """Evaluate `agent` on `game` (test episodes: no life-loss ending, raw rewards), write scores.json (and `record`
    GIFs under `<run>/episodes`), print the mean. `train_s`: the fit's training wall time, kept in the file beside
    the evaluation's own (`evaluation_s`)."""
    start = time.perf_counter()
    results = run_episodes(agent.evaluation_policy(seed), game, episodes=episodes, num_envs=num_envs, seed=seed,
                           record=record, **env_kwargs)
    times = ({} if train_s is None else {"train_s": train_s}) | {"evaluation_s": time.perf_counter() - start}
    data = scores_record(agent.method, game, run_seed, env_steps, [r.ret for r in results], [r.length for r in results],
                         times)
    path = output or run_dir / SCORES_FILE
    write_json_atomic(path, data)
    gifs = write_gifs(run_dir / "episodes", results) if record else []
    extra = f", {len(gifs)} GIFs in {run_dir / 'episodes'}" if gifs else ""
    print(f"evaluation: {game}, {episodes} episodes, mean return {data['mean_return']:.3f} -> {path}{extra}", flush=True)
    return data


def write_gifs(directory: Path, results: list[EpisodeResult], fps: int = 15) -> list[Path]:
    """Each recorded episode as `episode_KKK.gif` (the agent's 64x64 frames, upscaled 4x); returns the paths."""
    directory.mkdir(parents=True, exist_ok=True)
    paths = []
    for k, result in enumerate(results):
        if result.frames is None:
            continue
        frames = result.frames.repeat(4, axis=1).repeat(4, axis=2)  # (T, 4H, 4W, 3)
        path = directory / f"episode_{k:03d}.gif"
        save_gif(path, frames, fps)
        paths.append(path)
    return paths
