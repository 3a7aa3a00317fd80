"""`JediTrainer`: Lightning's Trainer plus the `evaluate` subcommand (the final test protocol on a checkpoint)."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import lightning as L

from jedi.models.diamond_state import agent_state_dict, is_diamond_agent
from jedi.models.dynamics import PixelDiffusion
from jedi.run.checkpoint_info import RunInfo
from jedi.run.checkpoints import CheckpointError, checkpoint_path, load_checkpoint_file
from jedi.run.compatibility import check_compatible
from jedi.training.collector import find_collector
from jedi.training.evaluation import run_evaluation


def model_weights(model: L.LightningModule, checkpoint: dict[str, Any], path: Path, game: str) -> dict[str, Any]:
    """The checkpoint's state dict for `model`: a Lightning checkpoint's (of `game` and the model's dynamics plugin),
    or a DIAMOND agent's mapped onto the pixel plugin."""
    if is_diamond_agent(checkpoint):
        if not isinstance(model.world_model.dynamics, PixelDiffusion):
            raise CheckpointError(f"{path}: a DIAMOND agent; evaluate it with the pixel_diffusion plugin "
                                  "(--config configs/ablations/pixel_diffusion.yaml)")
        try:
            return agent_state_dict(checkpoint)
        except KeyError as e:
            raise CheckpointError(f"{path}: not a DIAMOND agent's state dict ({e.args[0]})") from None
    if "state_dict" not in checkpoint:
        raise CheckpointError(f"{path}: not a Lightning checkpoint (no state_dict) nor a DIAMOND agent")
    check_compatible(path, RunInfo.of(checkpoint), game, model.world_model.dynamics.config()["class_path"])
    return checkpoint["state_dict"]


class JediTrainer(L.Trainer):
    """A Trainer whose `evaluate` method is the `jedi evaluate` subcommand (`--overwrite` is the CLI parser's key)."""

    def fit(
        self,
        model: L.LightningModule,
        train_dataloaders: Any = None,
        val_dataloaders: Any = None,
        datamodule: L.LightningDataModule | None = None,
        ckpt_path: str | Path | None = None,
        weights_only: bool | None = None,
    ) -> None:
        """Lightning's fit; a fresh fit (no `ckpt_path`) in a run directory that holds a run is refused before it starts.

        Args:
            ckpt_path: the checkpoint to resume from: `last` (the run's newest), a name in the run's `checkpoints/`
                (`epoch0010`) or a path; none: a fresh run.
            weights_only: Lightning's; the run's checkpoint IO loads every checkpoint with `weights_only=True` anyway.
        """
        super().fit(model, train_dataloaders, val_dataloaders, datamodule, ckpt_path, weights_only)

    def evaluate(
        self,
        model: L.LightningModule,
        datamodule: L.LightningDataModule,
        ckpt_path: str = "last",
        episodes: int = 100,
        num_envs: int = 8,
        record: int = 0,
        seed: int = 0,
        output: str | None = None,
    ) -> dict[str, Any]:
        """Run `episodes` test episodes (the Atari100k protocol) with the checkpoint's policy; write scores.json and GIFs.

        Args:
            ckpt_path: checkpoint to evaluate: a name in the run's `checkpoints/` (`last`, `epoch0010`) or a path;
                a DIAMOND agent's state dict (`agent_versions/agent_epoch_*.pt` of DIAMOND's code) is evaluated with
                the pixel_diffusion plugin.
            episodes: number of test episodes (the paper: 100).
            num_envs: environments run in parallel, the policy batched over them.
            record: save the first `record` test episodes as animated GIFs in `<run>/episodes/`.
            seed: episode k is reset with seed `seed + k`; the policy's sampling is seeded with it too.
            output: where to write the score JSON (default `<run>/scores_<checkpoint>.json`, e.g. `scores_last.json`:
                `<run>/scores.json` stays the run's final score, written by `jedi fit`, unless named here).
        """
        run_dir = Path(self.default_root_dir)
        path = checkpoint_path(run_dir, ckpt_path)
        checkpoint = load_checkpoint_file(path)
        weights = model_weights(model, checkpoint, path, datamodule.game)
        try:
            model.load_state_dict(weights)
        except RuntimeError as e:  # parameter names or shapes that are not the config's models
            first = " ".join(line.strip() for line in str(e).splitlines()[1:2])[:200]
            raise CheckpointError(f"{path}: its weights do not fit the config's models: {first}") from None
        model.to(self.strategy.root_device).eval()
        collector = find_collector(self)
        steps = RunInfo.of(checkpoint).env_steps or (collector.env_steps if collector else 0)
        return run_evaluation(model, game=datamodule.game, env_kwargs=datamodule.env, run_seed=datamodule.seed,
                              env_steps=steps, run_dir=run_dir, episodes=episodes, num_envs=num_envs, record=record,
                              seed=seed, output=Path(output) if output else run_dir / f"scores_{path.stem}.json")
