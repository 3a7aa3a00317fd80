"""The `Agent` LightningModule the Trainer fits: each epoch, D(+E) updates, then R(+E), then the actor-critic.

The epoch's order and its phases are described in `jedi.datamodules.phases`.
"""

from __future__ import annotations

import random
from collections import defaultdict
from dataclasses import asdict, is_dataclass
from typing import Any

import lightning as L
import torch

from jedi.agent.actor_critic import ActorCritic, ActorCriticConfig
from jedi.agent.compilation import Component, compile_networks
from jedi.agent.policy import AgentPolicy
from jedi.agent.world_model import RewardEndConfig, WorldModel, WorldModelOptim
from jedi.datamodules.phases import PHASES
from jedi.models.dynamics import Dynamics, LatentDiffusion

INSTANTIATOR = "lightning.pytorch.cli.instantiate_module"  # how load_from_checkpoint rebuilds nested configs


def config_value(value: Any) -> Any:
    """A constructor argument as plain data: dataclasses as dicts, a dynamics plugin as its class path and init args."""
    if isinstance(value, Dynamics):
        return value.config()
    if is_dataclass(value) and not isinstance(value, type):
        return asdict(value)
    return value


class Agent(L.LightningModule):
    """A `WorldModel` (dynamics plugin + R) and an `ActorCritic`, trained by phase with manual optimization.

    `method` names the run in scores.json (default: the dynamics plugin's, e.g. "JEDI"); ablation configs set it.
    `channels_last` stores every conv weight, and so every conv activation, as NHWC (docs/benchmarks.md has its
    speed); off by default, the NCHW layout of DIAMOND's code. `compile` applies `torch.compile` in place to
    D's network, E and R (`true`) or to the listed networks (`jedi.agent.compilation`); the state dict is the same.
    Batches come from `OnlineReplayDataModule` tagged with their phase; each phase has its own optimizer,
    warm-up schedule and grad-norm clip. The world model is frozen (no gradient) during actor-critic updates.

    Args:
        num_actions: size of the game's action set (`jedi fit` sets it from `data.game`).
        dynamics: the dynamics plugin, e.g. `class_path: jedi.models.dynamics.LatentDiffusion` (JEDI, the default)
            or `jedi.models.dynamics.PixelDiffusion` (DIAMOND), and its `init_args`.
        reward_end: R's architecture (res-block channels and depths, conditioning and LSTM sizes, input pair,
            downsampling, attention).
        world_model_optim: the optimizers of D(+E) and of R(+E): learning rate, warm-up steps, grad-norm clip.
        actor_critic: the actor-critic's size, imagination horizon, λ-return and loss weights, and optimizer.
        method: the name of the run in scores.json (default: the dynamics plugin's, e.g. "JEDI").
        channels_last: store conv weights and activations as NHWC (faster on CPU with oneDNN); false: NCHW.
        compile: `torch.compile` the networks: false (eager), true (D's network, E and R: `denoiser`, `encoder`,
            `reward_end`, those the plugin has) or a list of them and `actor_critic`.
    """

    def __init__(
        self,
        num_actions: int = 4,
        dynamics: Dynamics | None = None,
        reward_end: RewardEndConfig | None = None,
        world_model_optim: WorldModelOptim | None = None,
        actor_critic: ActorCriticConfig | None = None,
        method: str | None = None,
        channels_last: bool = False,
        compile: bool | list[Component] = False,
    ) -> None:
        super().__init__()
        dynamics = dynamics if dynamics is not None else LatentDiffusion(num_actions)
        arguments = {"num_actions": num_actions, "dynamics": dynamics, "reward_end": reward_end,
                     "world_model_optim": world_model_optim, "actor_critic": actor_critic, "method": method,
                     "channels_last": channels_last, "compile": compile}
        self.save_hyperparameters({key: config_value(v) for key, v in arguments.items()} | {"_instantiator": INSTANTIATOR})
        self.automatic_optimization = False
        self.world_model = WorldModel(dynamics, num_actions, reward_end, world_model_optim)
        self.actor_critic = ActorCritic(num_actions, dynamics.state_shape, actor_critic)
        self.num_actions = num_actions
        self.method = method or dynamics.method
        self.max_grad_norm = {"dynamics": self.world_model.optim.dynamics.max_grad_norm,
                              "reward_end": self.world_model.optim.reward_end.max_grad_norm,
                              "actor_critic": self.actor_critic.config.optim.max_grad_norm}
        self._logs: dict[str, list[float]] = defaultdict(list)
        if channels_last:
            self.to(memory_format=torch.channels_last)
        networks = {"denoiser": getattr(dynamics, "denoiser", None), "encoder": getattr(dynamics, "encoder", None),
                    "reward_end": self.world_model.reward_end, "actor_critic": self.actor_critic.net}
        self.compiled = compile_networks(networks, compile)

    def configure_optimizers(self) -> tuple[list[torch.optim.Optimizer], list[Any]]:
        """One optimizer and warm-up scheduler per phase, in PHASES order."""
        optims = self.world_model.make_optimizers() | {"actor_critic": self.actor_critic.make_optimizer()}
        return [optims[p][0] for p in PHASES], [optims[p][1] for p in PHASES]

    def phase_loss(self, batch: dict[str, Any]) -> tuple[torch.Tensor, dict[str, float]]:
        """(loss, logs) of the batch's phase."""
        phase = batch["phase"]
        if phase == "dynamics":
            return self.world_model.dynamics_loss(batch)
        if phase == "reward_end":
            return self.world_model.reward_end_loss(batch)
        if phase == "actor_critic":
            return self.actor_critic.loss(self.world_model, self.imagination_starts, batch["batch_size"])
        raise ValueError(f"unknown phase {phase!r}; expected one of {PHASES}")

    def imagination_starts(self, n: int) -> dict[str, Any]:
        """n real segments from the replay, on this module's device: where imagined episodes start (and restart)."""
        batch = self.trainer.datamodule.sample("actor_critic", n)
        return {key: batch[key].to(self.device) for key in ("obs", "action", "mask_obs")}

    def training_step(self, batch: dict[str, Any], batch_idx: int) -> dict[str, torch.Tensor]:
        """One update of the batch's component: backward, clip, step, warm-up schedule; logs kept for the epoch.

        Returns the update's loss, detached (the progress display shows it).
        """
        phase = batch["phase"]
        index = PHASES.index(phase)
        optimizer, scheduler = self.optimizers()[index], self.lr_schedulers()[index]
        loss, logs = self.phase_loss(batch)
        optimizer.zero_grad(set_to_none=True)
        self.manual_backward(loss)
        self.clip_gradients(optimizer, gradient_clip_val=self.max_grad_norm[phase], gradient_clip_algorithm="norm")
        optimizer.step()
        scheduler.step()
        for key, value in logs.items():
            self._logs[f"{phase}/{key}"].append(value)
        return {"loss": loss.detach()}

    def on_train_batch_end(self, outputs: Any, batch: dict[str, Any], batch_idx: int) -> None:
        """After the epoch's last update, log the epoch (before the callbacks' epoch-end hooks read the metrics)."""
        if batch_idx + 1 >= self.trainer.num_training_batches:
            self.log_epoch()

    def log_epoch(self) -> None:
        """Log the epoch's mean of every component's logs and each optimizer's learning rate."""
        logs = {key: sum(values) / len(values) for key, values in self._logs.items()}
        logs |= {f"reward_end/{key}": value for key, value in self.world_model.reward_end_metrics().items()}
        for phase, optimizer in zip(PHASES, self.optimizers(), strict=True):
            logs[f"lr/{phase}"] = optimizer.param_groups[0]["lr"]
        self._logs.clear()
        self.log_dict(logs, on_step=False, on_epoch=True, batch_size=1)  # already the epoch's means

    def collection_policy(self, seed: int) -> AgentPolicy:
        """The policy the collector runs in the real env (it adds its own epsilon), seeded by the collector."""
        return AgentPolicy(self.world_model, self.actor_critic.net, seed=seed)

    def evaluation_policy(self, seed: int) -> AgentPolicy:
        """The test-time policy: actions sampled from pi, seeded."""
        return AgentPolicy(self.world_model, self.actor_critic.net, seed=seed)

    def on_save_checkpoint(self, checkpoint: dict[str, Any]) -> None:
        """Store the global RNG states (python, torch) and the imagination stream, so a resumed run goes on as before."""
        checkpoint["rng"] = {"python": random.getstate(), "torch": torch.get_rng_state()}
        if torch.cuda.is_available():
            checkpoint["rng"]["cuda"] = torch.cuda.get_rng_state_all()
        stream = self.actor_critic.stream
        if stream is not None:
            checkpoint["imagination"] = {"batch_size": stream.batch_size, **stream.state_dict()}

    def on_load_checkpoint(self, checkpoint: dict[str, Any]) -> None:
        """Restore the RNG states and the imagination stream saved by on_save_checkpoint."""
        if "imagination" in checkpoint:
            saved = checkpoint["imagination"]
            self.actor_critic.imagination(saved["batch_size"]).load_state_dict(saved)
        rng = checkpoint.get("rng")
        if rng is None:
            return
        random.setstate(_as_python_state(rng["python"]))
        torch.set_rng_state(rng["torch"])
        if "cuda" in rng and torch.cuda.is_available():
            torch.cuda.set_rng_state_all(rng["cuda"])


def _as_python_state(state: Any) -> tuple:
    """random.getstate() survives torch.save as nested lists/tuples; setstate wants tuples."""
    version, internal, gauss = state
    return int(version), tuple(int(x) for x in internal), gauss
