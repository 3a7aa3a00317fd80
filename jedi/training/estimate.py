"""What a run will take on a CPU, from the floating-point work of its updates and this CPU's measured speed:
`CpuEstimate`, the callback that says it before a CPU run's first epoch.

Each network is run once at batch 1 under `torch.utils.flop_counter` (no gradient, its own noise generator: nothing
the run trains or draws changes); an update's FLOPs follow from the phase's batch and segment sizes (backward counted
as twice the forward), and the CPU's speed from a few timed imagined steps of this run's world model at batch 8.
"""

from __future__ import annotations

import time
from collections.abc import Callable, Mapping
from typing import Any

import lightning as L
import torch
from lightning.pytorch.callbacks import Callback
from torch.utils.flop_counter import FlopCounterMode

from jedi.training.durations import format_duration
from jedi.training.progress import Progress

TRAIN_FACTOR = 3  # forward + backward (about twice the forward)


def counted(fn: Callable[[], Any]) -> float:
    """The FLOPs of one call of `fn`, without gradient."""
    with torch.no_grad(), FlopCounterMode(display=False) as flops:
        fn()
    return float(flops.get_total_flops())


def network_flops(agent: Any, frame_shape: tuple[int, int, int]) -> dict[str, float]:
    """Forward FLOPs per sample of E (`encode`, one frame), one imagined step (`step`, every call of D) and one call of
    D (`denoise`), R (`reward_end`) and the actor-critic (`actor_critic`), at batch 1; the count of D's calls per step."""
    wm, net = agent.world_model, agent.actor_critic.net
    dynamics = wm.dynamics
    device = agent.device
    k = dynamics.num_conditioning
    h, w, c = frame_shape
    frame = torch.zeros(1, 1, c, h, w, dtype=torch.uint8, device=device)  # (1, 1, 3, H, W)
    states = torch.zeros(1, k, *dynamics.state_shape, device=device)  # (1, k, *S)
    actions = torch.zeros(1, k, dtype=torch.long, device=device)
    generator = torch.Generator(device).manual_seed(0)
    calls = [0]
    denoiser = getattr(dynamics, "denoiser", None)
    hook = denoiser.register_forward_hook(lambda *_: calls.__setitem__(0, calls[0] + 1)) if denoiser is not None else None
    try:
        step = counted(lambda: dynamics.imagine_step(states, actions, generator))
    finally:
        if hook is not None:
            hook.remove()
    return {"encode": counted(lambda: wm.encode(frame)), "step": step, "calls": max(calls[0], 1),
            "denoise": step / max(calls[0], 1),
            "reward_end": counted(lambda: wm.reward_end(states[:, -1:], actions[:, -1:], states[:, -1:])),
            "actor_critic": counted(lambda: net(states[:, -1], net.initial_state(1, device)))}


def update_flops(agent: Any, phases: Mapping[str, Any], frame_shape: tuple[int, int, int]) -> dict[str, float]:
    """FLOPs of one update of each phase: D(+E) on its segments, R(+E) on its segments (and D's imagination of its
    `imagined_fraction` rows), the actor-critic's imagined steps (D's calls, R, the policy; its rows restarting once
    per horizon from `num_conditioning` encoded frames)."""
    f = network_flops(agent, frame_shape)
    k = agent.world_model.dynamics.num_conditioning
    config = agent.actor_critic.config
    steps = config.backup_every or config.horizon
    dyn, rew, ac = phases["dynamics"], phases["reward_end"], phases["actor_critic"]
    terms = max(dyn.segment_length - k, 1)
    restarts = steps / config.horizon * (k * f["encode"] + (k - 1) * (f["reward_end"] + f["actor_critic"]))
    imagined = round(agent.world_model.imagined_fraction * rew.batch_size) * max(rew.segment_length - k, 0) * f["step"]
    return {"dynamics": TRAIN_FACTOR * dyn.batch_size * (dyn.segment_length * f["encode"] + terms * f["denoise"]),
            "reward_end": TRAIN_FACTOR * rew.batch_size * rew.segment_length * (f["encode"] + f["reward_end"]) + imagined,
            "actor_critic": ac.batch_size * (steps * (f["step"] + f["reward_end"] + TRAIN_FACTOR * f["actor_critic"])
                                             + restarts)}


def flops_per_second(agent: Any, batch: int = 8, calls: int = 3) -> float:
    """This device's speed on the run's own world model: imagined steps at `batch`, timed after one warm-up."""
    dynamics = agent.world_model.dynamics
    states = torch.zeros(batch, dynamics.num_conditioning, *dynamics.state_shape, device=agent.device)
    actions = torch.zeros(batch, dynamics.num_conditioning, dtype=torch.long, device=agent.device)
    generator = torch.Generator(agent.device).manual_seed(0)
    flops = counted(lambda: dynamics.imagine_step(states, actions, generator))
    with torch.no_grad():
        start = time.perf_counter()
        for _ in range(calls):
            dynamics.imagine_step(states, actions, generator)
        seconds = (time.perf_counter() - start) / calls
    return flops / max(seconds, 1e-9)


def training_seconds(agent: Any, phases: Mapping[str, Any], frame_shape: tuple[int, int, int], first_epoch: int,
                     last_epoch: int) -> dict[str, float]:
    """Estimated seconds of the updates of epochs `first_epoch`..`last_epoch` (1-based): in total (`total_s`) and in
    the last epoch (`epoch_s`, a later epoch's), and the measured `flops_per_s`."""
    per_update = update_flops(agent, phases, frame_shape)
    speed = flops_per_second(agent)

    def epoch_s(epoch: int) -> float:
        return sum(per_update[name] * p.steps_in_epoch(epoch) for name, p in phases.items()) / speed

    return {"total_s": sum(epoch_s(e) for e in range(first_epoch, last_epoch + 1)), "epoch_s": epoch_s(last_epoch),
            "flops_per_s": speed}


LONG_S = 24 * 3600  # a CPU run longer than this is pointed at the CPU setting
CPU_CONFIG = "configs/atari_cpu.yaml"


def cpu_start_line(agent: Any, phases: Mapping[str, Any], frame_shape: tuple[int, int, int], first_epoch: int,
                   last_epoch: int) -> str:
    """The line `jedi fit` starts a CPU run with: what its updates will take here, and the CPU setting where that is
    more than a day."""
    est = training_seconds(agent, phases, frame_shape, first_epoch, last_epoch)
    threads = torch.get_num_threads()
    line = (f"jedi fit: no GPU: the updates of epochs {first_epoch}-{last_epoch} take about {format_duration(est['total_s'])} "
            f"on this CPU ({threads} thread{'s' if threads > 1 else ''}; {format_duration(est['epoch_s'])} per later epoch, "
            f"from their FLOPs at the measured {est['flops_per_s'] / 1e9:.0f} GFLOP/s)")
    if est["total_s"] > LONG_S:
        line += f"; {CPU_CONFIG} is the setting meant for a CPU (docs/atari_cpu.md)"
    return line


class CpuEstimate(Callback):
    """On a CPU, as training starts: the `cpu_start_line` of the epochs left, above the progress bar when it is drawn."""

    def on_train_start(self, trainer: L.Trainer, pl_module: L.LightningModule) -> None:
        """Print the line for an agent fitted on the online replay on a CPU, when epochs are left."""
        phases = getattr(trainer.datamodule, "phases", None)
        first, last = trainer.current_epoch + 1, trainer.max_epochs
        if pl_module.device.type == "cpu" and phases and hasattr(pl_module, "world_model") and last and first <= last:
            line = cpu_start_line(pl_module, phases, trainer.datamodule.frame_shape, first, last)
            bar = trainer.progress_bar_callback
            (bar.print if isinstance(bar, Progress) else print)(line, flush=True)
