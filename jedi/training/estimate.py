"""What a run will take on a CPU, from the floating-point work of its updates and this CPU's measured speed:
`CpuEstimate`, the callback that says it before a CPU run's first epoch.

The time is measured, not modelled: one update of each phase (loss, backward, clip, optimizer step) is timed at the
phase's batch and segment sizes on copies of the run's networks and random segments, so nothing the run trains or
draws changes. The FLOPs are counted: each network is run once at batch 1 under `torch.utils.flop_counter`, and an
update's FLOPs follow from the phase's sizes (backward counted as twice the forward); their ratio is the rate each
phase achieves on this CPU.
"""

from __future__ import annotations

import copy
import json
import math
import random
import statistics
import time
from collections.abc import Callable, Mapping
from pathlib import Path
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
    `imagined_fraction` rows), the actor-critic's imagined steps (D's calls, R, the policy and the anchor beside it
    if any; its rows restarting once per horizon from `num_conditioning` encoded frames)."""
    f = network_flops(agent, frame_shape)
    k = agent.world_model.dynamics.num_conditioning
    config = agent.actor_critic.config
    steps = config.backup_every or config.horizon
    beside = int(agent.actor_critic.anchor is not None)  # the anchor's forward at every step and burn-in
    dyn, rew, ac = phases["dynamics"], phases["reward_end"], phases["actor_critic"]
    terms = max(dyn.segment_length - k, 1)
    restarts = steps / config.horizon * (k * f["encode"] + (k - 1) * (f["reward_end"] + (1 + beside) * f["actor_critic"]))
    imagined = round(agent.world_model.imagined_fraction * rew.batch_size) * max(rew.segment_length - k, 0) * f["step"]
    policy = (TRAIN_FACTOR + beside) * f["actor_critic"]
    return {"dynamics": TRAIN_FACTOR * dyn.batch_size * (dyn.segment_length * f["encode"] + terms * f["denoise"]),
            "reward_end": TRAIN_FACTOR * rew.batch_size * rew.segment_length * (f["encode"] + f["reward_end"]) + imagined,
            "actor_critic": ac.batch_size * (steps * (f["step"] + f["reward_end"] + policy) + restarts)}


def random_segments(phase: str, batch_size: int, length: int, frame_shape: tuple[int, int, int], num_actions: int,
                    generator: torch.Generator, device: Any) -> dict[str, Any]:
    """A batch of `length`-step segments of random frames, shaped as the replay DataModule yields the phase's batches."""
    h, w, c = frame_shape
    b = batch_size
    ones = torch.ones(b, length, dtype=torch.bool, device=device)
    return {"phase": phase, "batch_size": b,
            "obs": torch.randint(0, 256, (b, length, c, h, w), dtype=torch.uint8, generator=generator).to(device),
            "action": torch.randint(0, num_actions, (b, length), generator=generator).to(device),
            "reward": torch.randint(-1, 2, (b, length), generator=generator).float().to(device),
            "terminated": (torch.rand(b, length, generator=generator) < 0.05).to(device),
            "truncated": torch.zeros_like(ones), "mask_obs": ones, "mask_step": ones.clone()}


def ended_at_rate(world_model: Any, rate: float) -> None:
    """Make the imagined rows end at `rate` per step, as a trained R ends them (an untrained R ends many of the
    rows every step, and each restart encodes real frames): R's termination logits in `world_model.step` become
    log(1 - rate), log(rate); its rewards and everything else are unchanged."""
    step = world_model.step
    p = min(max(rate, 1e-12), 1 - 1e-12)  # 0 and 1 as logits of -27.6
    logits = torch.tensor([math.log1p(-p), math.log(p)])  # (2,) no end, end

    def fixed_end_step(*args: Any, **kwargs: Any) -> Any:
        z_next, reward_logits, end_logits, r_state = step(*args, **kwargs)
        return z_next, reward_logits, logits.to(end_logits).expand_as(end_logits), r_state

    world_model.step = fixed_end_step


def update(loss_fn: Callable[[], tuple[torch.Tensor, Any]], optimizer: torch.optim.Optimizer, max_norm: float) -> None:
    """One update as `Agent.training_step` makes it: loss, backward, grad-norm clip, optimizer step."""
    loss, _ = loss_fn()
    optimizer.zero_grad(set_to_none=True)
    loss.backward()
    torch.nn.utils.clip_grad_norm_([p for group in optimizer.param_groups for p in group["params"]], max_norm)
    optimizer.step()


def median_seconds(fn: Callable[[], None], repeats: int) -> float:
    """The median seconds of `repeats` calls of `fn` after one warm-up call."""
    fn()
    times = []
    for _ in range(repeats):
        start = time.perf_counter()
        fn()
        times.append(time.perf_counter() - start)
    return statistics.median(times)


Sampler = Callable[[str, int], dict[str, Any]]  # (phase, batch size) -> a batch of the phase's segments


def random_sampler(phases: Mapping[str, Any], frame_shape: tuple[int, int, int], num_actions: int, device: Any) -> Sampler:
    """Batches of random frames in the phases' segment shapes, seeded (a run with nothing collected yet)."""
    generator = torch.Generator().manual_seed(0)
    return lambda phase, n: random_segments(phase, n, phases[phase].segment_length, frame_shape, num_actions, generator,
                                            device)


def replay_end_rate(replay: Any) -> float:
    """Terminations per step of the replay (0 with nothing collected); only its termination flags are read."""
    n = int(replay.n_steps)
    return float(replay.steps["terminated"].read(slice(0, n)).sum()) / n if n else 0.0


def timed_updates(agent: Any, phases: Mapping[str, Any], frame_shape: tuple[int, int, int], repeats: int = 2,
                  sample: Sampler | None = None, end_rate: float = 0.0) -> dict[str, float]:
    """Seconds of one update of each phase (loss, backward, clip, step: `update`), the median of `repeats` after one
    warm-up, on copies of the networks and optimizers; batches and imagination starts from `sample` (default:
    random frames), imagined rows ending at `end_rate` per step. The run's own networks and its random streams
    (python, torch) are left as they were; `sample` must leave its own alone too."""
    state = random.getstate()
    sample = sample or random_sampler(phases, frame_shape, agent.num_actions, agent.device)
    with torch.random.fork_rng(devices=[]):
        world_model, actor_critic = copy.deepcopy(agent.world_model), copy.deepcopy(agent.actor_critic)
        ended_at_rate(world_model, end_rate)  # R's ends as in the real episodes, not an untrained R's
        optims = world_model.make_optimizers() | {"actor_critic": actor_critic.make_optimizer()}
        n_rows = phases["actor_critic"].batch_size

        def starts(n: int) -> dict[str, Any]:
            return {key: value for key, value in sample("actor_critic", n).items() if key in ("obs", "action", "mask_obs")}

        losses = {"dynamics": lambda: world_model.dynamics_loss(sample("dynamics", phases["dynamics"].batch_size)),
                  "reward_end": lambda: world_model.reward_end_loss(sample("reward_end", phases["reward_end"].batch_size)),
                  "actor_critic": lambda: actor_critic.loss(world_model, starts, n_rows)}
        clip = {"dynamics": world_model.optim.dynamics.max_grad_norm, "reward_end": world_model.optim.reward_end.max_grad_norm,
                "actor_critic": actor_critic.config.optim.max_grad_norm}
        seconds = {name: median_seconds(lambda f=loss_fn, n=name: update(f, optims[n][0], clip[n]), repeats)
                   for name, loss_fn in losses.items()}
    random.setstate(state)
    return seconds


def training_seconds(agent: Any, phases: Mapping[str, Any], frame_shape: tuple[int, int, int], first_epoch: int,
                     last_epoch: int, sample: Sampler | None = None, end_rate: float = 0.0) -> dict[str, Any]:
    """Estimated seconds of the updates of epochs `first_epoch`..`last_epoch` (1-based), from one timed update of each
    phase: in total (`total_s`), per phase (`phase_s`), per update (`per_update_s`), in the last epoch (`epoch_s`, a
    later epoch's), and each phase's achieved FLOP rate (`flops_per_s`: its FLOPs over its seconds per update)."""
    per_update = update_flops(agent, phases, frame_shape)
    seconds = timed_updates(agent, phases, frame_shape, sample=sample, end_rate=end_rate)
    epochs = range(first_epoch, last_epoch + 1)
    phase_s = {name: seconds[name] * sum(p.steps_in_epoch(e) for e in epochs) for name, p in phases.items()}
    return {"total_s": sum(phase_s.values()), "phase_s": phase_s, "per_update_s": seconds,
            "epoch_s": sum(seconds[name] * p.steps_in_epoch(last_epoch) for name, p in phases.items()),
            "flops_per_s": {name: per_update[name] / max(seconds[name], 1e-9) for name in phases}}


PHASE_LABELS = {"dynamics": "D(+E)", "reward_end": "R(+E)", "actor_critic": "actor-critic"}
LONG_S = 24 * 3600  # a CPU run longer than this is pointed at the CPU setting
CPU_CONFIG = "configs/atari_cpu.yaml"


ESTIMATE_FILE = "cpu_estimate.jsonl"  # in the run directory: one line per start of the run


def cpu_start_line(est: Mapping[str, Any], first_epoch: int, last_epoch: int) -> str:
    """The line `jedi fit` starts a CPU run with (`est` from `training_seconds`): what its updates will take here, and
    the CPU setting where that is more than a day."""
    threads = torch.get_num_threads()
    parts = ", ".join(f"{PHASE_LABELS[name]} {format_duration(s)}" for name, s in est["phase_s"].items())
    rates = " / ".join(f"{rate / 1e9:.0f}" for rate in est["flops_per_s"].values())
    line = (f"jedi fit: no GPU: the updates of epochs {first_epoch}-{last_epoch} take about {format_duration(est['total_s'])} "
            f"on this CPU ({threads} thread{'s' if threads > 1 else ''}; {parts}; {format_duration(est['epoch_s'])} per "
            f"later epoch, from one timed update of each phase, {rates} GFLOP/s)")
    if est["total_s"] > LONG_S:
        line += f"; {CPU_CONFIG} is the setting meant for a CPU (docs/atari_cpu.md)"
    return line


def replay_sampler(datamodule: Any, device: Any) -> Sampler:
    """The datamodule's own batches on `device`, its sampler's random state restored after each draw."""

    def sample(phase: str, n: int) -> dict[str, Any]:
        state = datamodule.rng.bit_generator.state
        batch = datamodule.sample(phase, n)
        datamodule.rng.bit_generator.state = state
        return {key: value.to(device) if isinstance(value, torch.Tensor) else value for key, value in batch.items()}

    return sample


class CpuEstimate(Callback):
    """On a CPU, at the first epoch a fit makes, after its collection: the `cpu_start_line` of the epochs left (above the
    progress bar when it is drawn), timed on the run's own replay, and the estimate as one JSON line appended to the
    run directory's `cpu_estimate.jsonl`."""

    def __init__(self) -> None:
        self._done = False

    def on_train_start(self, trainer: L.Trainer, pl_module: L.LightningModule) -> None:
        """A new fit (or a resumed one) is estimated at its first epoch."""
        self._done = False

    def on_train_epoch_start(self, trainer: L.Trainer, pl_module: L.LightningModule) -> None:
        """Print the line for an agent fitted on the online replay on a CPU, once per fit, when epochs are left."""
        dm = trainer.datamodule
        phases = getattr(dm, "phases", None)
        first, last = trainer.current_epoch + 1, trainer.max_epochs
        if self._done or pl_module.device.type != "cpu" or not phases or not hasattr(pl_module, "world_model"):
            return
        self._done = True
        if not last or first > last:
            return
        collected = getattr(dm, "replay", None) is not None and int(dm.replay.lengths.sum()) > 0
        sample = replay_sampler(dm, pl_module.device) if collected else None
        end_rate = replay_end_rate(dm.replay) if collected else 0.0
        est = training_seconds(pl_module, phases, dm.frame_shape, first, last, sample, end_rate)
        bar = trainer.progress_bar_callback
        (bar.print if isinstance(bar, Progress) else print)(cpu_start_line(est, first, last), flush=True)
        if trainer.is_global_zero and trainer.default_root_dir:
            updates = {name: [p.steps_in_epoch(e) for e in range(first, last + 1)] for name, p in phases.items()}
            record = {"first_epoch": first, "last_epoch": last, "threads": torch.get_num_threads(), **est,
                      "end_rate": end_rate, "updates": updates}
            with open(Path(trainer.default_root_dir) / ESTIMATE_FILE, "a") as f:
                f.write(json.dumps(record) + "\n")
