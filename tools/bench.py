"""Training-step benchmark of each model variant at batch 32: D(+E) update, R update, imagination, actor-critic update.

    python tools/bench.py --variants jedi,pixel_diffusion   # side by side, the ratios, DIAMOND's figures (§5)
    python tools/bench.py --json          # {"<variant>": {"wm_update_s", "reward_update_s", "imagine_s",
                                          #   "actor_critic_update_s", "peak_mem_mb", "params": {...}}, "ratios": {...}}
    python tools/bench.py --variants jedi --repeats 5
    python tools/bench.py --variants pixel_diffusion --steps wm_update_s,imagine_s   # only these measurements
    python tools/bench.py --variants jedi,jedi+channels_last   # NCHW against NHWC convs (`model.channels_last`)

A variant is `jedi` (configs/jedi.yaml) or the name of a file in configs/ablations/ (merged over configs/jedi.yaml),
optionally with `+channels_last`: the same models with `model.channels_last: true`.
The imagined rollout is H = 15 steps of policy, 3 Euler steps of D and R, from a batch of 32 4-frame segments.

Each variant runs in two processes of its own, so its memory is its own. The first times the steps (median of
`--repeats` calls after one warm-up call) and records `peak_rss_mb`, the process's peak RSS, and
`peak_model_rss_mb`, that minus the RSS after the imports (torch, Lightning, jedi). The second measures
`peak_mem_mb`, the peak of live tensor memory from before the models are built through one call of each step,
with every parameter's gradient and every optimizer's state already allocated as in any update after the first:
CUDA's `max_memory_allocated` on a GPU, the same quantity from the profiler's allocation events on CPU
(tools/tensor_memory.py). `peak_mem_fraction` (JEDI / pixel_diffusion) compares it, as the paper's GPU figure
does; the RSS fractions also count what the allocator keeps after a free, which grows with `--repeats`. Models
are built from the variant's YAML `model` sections with 18 actions, the count DIAMOND's parameter figures use;
the data is random frames (replay sampling: tools/bench_replay.py).
"""

from __future__ import annotations

import argparse
import json
import resource
import statistics
import subprocess
import sys
import time
from collections.abc import Callable, Collection
from pathlib import Path
from typing import Any

ROOT = Path(__file__).resolve().parents[1]
BASE = ROOT / "configs" / "jedi.yaml"
VARIANTS = {"jedi": [BASE]} | {p.stem: [BASE, p] for p in sorted((ROOT / "configs" / "ablations").glob("*.yaml"))}
CHANNELS_LAST = "+channels_last"
CHOICES = [*VARIANTS, *(v + CHANNELS_LAST for v in VARIANTS)]
NUM_ACTIONS = 18
BATCH = 32
# DIAMOND's own code on one 2-core CPU here, torch 2.13, batch 32 (DESIGN.md §5); no actor-critic update figure.
# Another day's machine: docs/benchmarks.md has DIAMOND's code and ours timed on one machine (ratio 0.98-1.02).
DIAMOND_CPU = {"wm_update_s": 14.8, "reward_update_s": 16.5, "imagine_s": 75.0, "peak_rss_mb": 8.5 * 1024,
               "params": {"denoiser": 4.41e6, "reward_end": 5.90e6, "actor_critic": 3.24e6}}
# The targets on this CPU, JEDI against pixel_diffusion in one run: ratio name -> (bound, "min" or "max").
TARGETS = {"imagine_speedup": (10.0, "min"), "wm_update_speedup": (4.0, "min"), "peak_mem_fraction": (0.40, "max")}
STEPS = ("wm_update_s", "reward_update_s", "imagine_s", "actor_critic_update_s")


def build_agent(configs: list[Path], channels_last: bool = False) -> Any:
    """The Agent of the config files' merged `model` sections (jsonargparse, as `jedi fit` builds it), 18 actions."""
    import yaml
    from jsonargparse import ArgumentParser

    from jedi.agent import Agent

    parser = ArgumentParser(exit_on_error=False, parser_mode="omegaconf")
    parser.add_class_arguments(Agent, "model")
    cfg = None
    for config in configs:
        model = yaml.safe_load(config.read_text()).get("model", {})
        cfg = parser.parse_object({"model": model}, cfg_base=cfg)
    cfg.model.num_actions = NUM_ACTIONS
    cfg.model.dynamics.init_args.num_actions = NUM_ACTIONS
    cfg.model.channels_last = cfg.model.channels_last or channels_last
    return parser.instantiate_classes(cfg).model


def random_batch(phase: str, length: int, frame: tuple[int, int, int], device: Any) -> dict[str, Any]:
    """A batch of `length`-step segments of random frames, as the replay DataModule yields it."""
    import torch

    b = BATCH
    return {"phase": phase,
            "obs": torch.randint(0, 256, (b, length, frame[2], frame[0], frame[1]), dtype=torch.uint8, device=device),
            "action": torch.randint(0, NUM_ACTIONS, (b, length), device=device),
            "reward": torch.randint(-1, 2, (b, length), device=device).float(),
            "terminated": torch.rand(b, length, device=device) < 0.05,
            "truncated": torch.zeros(b, length, dtype=torch.bool, device=device),
            "mask_obs": torch.ones(b, length, dtype=torch.bool, device=device),
            "mask_step": torch.ones(b, length, dtype=torch.bool, device=device)}


def measure(variant: str, repeats: int, only: Collection[str] = STEPS) -> dict[str, Any]:
    """Time the steps `only` of one variant in this process (one warm-up call each), with the peak RSS."""
    import torch

    cuda, device = select_device()
    import_rss_mb = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024  # torch, Lightning, jedi: no model yet
    agent, optims = build_with_optimizers(variant, device)
    out: dict[str, Any] = {}
    for name, fn in make_steps(agent, optims, device).items():
        if name not in only:
            continue
        times = []
        for i in range(repeats + 1):
            if cuda:
                torch.cuda.synchronize()
            start = time.perf_counter()
            fn()
            if cuda:
                torch.cuda.synchronize()
            if i:  # the first call warms up
                times.append(time.perf_counter() - start)
        out[name] = statistics.median(times)
    rss_mb = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024
    out["peak_rss_mb"] = rss_mb
    out["peak_model_rss_mb"] = rss_mb - import_rss_mb  # what the models, optimizer states and steps added to the RSS
    out["params"] = params(agent)
    out["device"] = torch.cuda.get_device_name() if cuda else f"cpu ({torch.get_num_threads()} threads)"
    return out


def measure_tensor_memory(variant: str, only: Collection[str] = STEPS) -> dict[str, float]:
    """Peak live tensor memory of one variant: building it and one call of each step `only`, in training's steady state."""
    from tensor_memory import TensorPeak

    cuda, device = select_device()
    with TensorPeak(cuda) as tensors:  # from before the models exist
        agent, optims = build_with_optimizers(variant, device)
        prime(agent, optims)
        for name, fn in make_steps(agent, optims, device).items():
            if name in only:
                fn()
    return {"peak_mem_mb": tensors.mb}


def select_device() -> tuple[bool, Any]:
    """(CUDA present, the device to measure on), with CPU threads set as `jedi fit` sets them."""
    import torch

    from jedi.fit_command import set_cpu_threads

    set_cpu_threads()
    cuda = torch.cuda.is_available()
    return cuda, torch.device("cuda" if cuda else "cpu")


def build_with_optimizers(variant: str, device: Any) -> tuple[Any, dict[str, Any]]:
    """The variant's agent on `device` and its optimizers (with schedulers) per phase."""
    agent = build_agent(VARIANTS[variant.removesuffix(CHANNELS_LAST)], variant.endswith(CHANNELS_LAST)).to(device)
    return agent, agent.world_model.make_optimizers() | {"actor_critic": agent.actor_critic.make_optimizer()}


def prime(agent: Any, optims: dict[str, Any]) -> None:
    """Give every parameter a (zero) gradient and every optimizer its state, as they are live in any later update."""
    import torch

    for p in agent.parameters():
        p.grad = torch.zeros_like(p)
    for optimizer, _ in optims.values():
        optimizer.step()


def make_steps(agent: Any, optims: dict[str, Any], device: Any) -> dict[str, Callable[[], None]]:
    """One call of each measured step at batch 32 on random 64x64 frames: the three updates and the imagined rollout."""
    import torch
    import yaml

    from jedi.imagination import imagine

    wm, ac = agent.world_model, agent.actor_critic
    phases = yaml.safe_load(BASE.read_text())["data"]["phases"]
    batches = {p: random_batch(p, phases[p]["segment_length"], (64, 64, 3), device) for p in phases}  # Atari frames

    def update(phase: str, loss_fn: Callable[[], Any]) -> Callable[[], None]:
        def step() -> None:
            optimizer, scheduler = optims[phase]
            loss, _ = loss_fn()
            optimizer.zero_grad(set_to_none=True)  # after the forward pass, as the Agent's training step does
            loss.backward()
            optimizer.step()
            scheduler.step()
        return step

    def rollout() -> None:
        with torch.no_grad():
            imagine(wm, ac.net, batches["actor_critic"], ac.config.horizon)

    return {"wm_update_s": update("world_model", lambda: wm.dynamics_loss(batches["world_model"])),
            "reward_update_s": update("reward_end", lambda: wm.reward_end_loss(batches["reward_end"])),
            "imagine_s": rollout,
            "actor_critic_update_s": update("actor_critic", lambda: ac.loss(batches["actor_critic"], wm))}


def params(agent: Any) -> dict[str, int]:
    """Parameter counts: `encoder` (JEDI's E), `denoiser`, `reward_end`, `actor_critic`, and `decoder` where present."""
    dynamics = agent.world_model.dynamics
    count = {"encoder": sum(p.numel() for p in dynamics.encoder_parameters()),
             "denoiser": sum(p.numel() for p in dynamics.denoiser.parameters()),
             "reward_end": sum(p.numel() for p in agent.world_model.reward_end.parameters()),
             "actor_critic": sum(p.numel() for p in agent.actor_critic.net.parameters())}
    if hasattr(dynamics, "decoder"):
        count["decoder"] = sum(p.numel() for p in dynamics.decoder.parameters())
    return count


def speedups(slow: dict[str, Any], fast: dict[str, Any], prefix: str = "") -> dict[str, float]:
    """`<prefix><step>_speedup`: slow's time over fast's, for each step both measured."""
    return {f"{prefix}{k.removesuffix('_s')}_speedup": slow[k] / fast[k] for k in STEPS if k in slow and k in fast}


def ratios(results: dict[str, dict[str, Any]]) -> dict[str, float]:
    """JEDI against pixel_diffusion (same run): speed-ups, the peak-memory fraction; NHWC over NCHW per variant."""
    out = {}
    for name in results:
        if name.endswith(CHANNELS_LAST) and name.removesuffix(CHANNELS_LAST) in results:
            out |= speedups(results[name.removesuffix(CHANNELS_LAST)], results[name], f"{name}:")
    if not {"jedi", "pixel_diffusion"} <= results.keys():
        return out
    jedi, pixel = results["jedi"], results["pixel_diffusion"]
    out |= speedups(pixel, jedi)
    out |= {f"{key.removesuffix('_mb')}_fraction": jedi[key] / pixel[key]
            for key in ("peak_mem_mb", "peak_model_rss_mb", "peak_rss_mb")}
    return out | {f"pixel_vs_diamond_{k}": DIAMOND_CPU[k] / pixel[k] for k in STEPS if k in pixel and k in DIAMOND_CPU}


def table(results: dict[str, dict[str, Any]]) -> str:
    """The measurements side by side, with DIAMOND's CPU figures and each variant's speed-up over them."""
    rows = [("wm_update_s", "D(+E) update, s"), ("reward_update_s", "R(+E) update, s"), ("imagine_s", "imagined rollout, s"),
            ("actor_critic_update_s", "actor-critic update, s"), ("peak_mem_mb", "peak tensor memory, MB"),
            ("peak_rss_mb", "peak RSS, MB"), ("peak_model_rss_mb", "  of it models + steps, MB")]
    names = [*results, "DIAMOND (§5, CPU)"]
    columns = {**results, "DIAMOND (§5, CPU)": DIAMOND_CPU}
    width = max(20, *(len(n) + 2 for n in names))
    lines = [f"{'':<26}" + "".join(f"{n:>{width}}" for n in names)]
    for key, label in rows:
        cells = []
        for n in names:
            value = columns[n].get(key)
            cells.append(f"{value:>{width}.3f}" if isinstance(value, float) else f"{'-':>{width}}")
        lines.append(f"{label:<26}" + "".join(cells))
    components = ["encoder", "denoiser", "reward_end", "actor_critic"]
    components += ["decoder"] if any("decoder" in r["params"] for r in results.values()) else []
    for component in components:
        cells = [f"{columns[n]['params'].get(component, 0) / 1e6:>{width - 1}.2f}M" for n in names]
        lines.append(f"{'params ' + component:<26}" + "".join(cells))
    lines.append(f"device: {next(iter(results.values()))['device']}")
    for name, value in ratios(results).items():
        bound = TARGETS.get(name)
        verdict = "" if bound is None else (f"  (target {'>=' if bound[1] == 'min' else '<='} {bound[0]:g}: "
                                             f"{'met' if (value >= bound[0]) == (bound[1] == 'min') else 'NOT met'})")
        lines.append(f"{name:<50}{value:>8.2f}{verdict}")
    return "\n".join(lines)


def checked_list(choices: Any, what: str) -> Any:
    """An argparse type: `a,b` -> the names, each one of `choices` (a one-line error naming the unknown ones)."""
    def parse(text: str) -> list[str]:
        names = [n.strip() for n in text.split(",") if n.strip()]
        unknown = [n for n in names if n not in choices]
        if unknown or not names:
            raise argparse.ArgumentTypeError(f"unknown {what}(s) {', '.join(unknown) or text!r}; "
                                             f"choose from {', '.join(choices)}")
        return names
    return parse


def main() -> int:
    """Run every requested variant in its own process and print JSON or a table."""
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--variants", type=checked_list(CHOICES, "variant"), default=["jedi", "pixel_diffusion"],
                   help=f"comma-separated, of: {', '.join(VARIANTS)}, each optionally with {CHANNELS_LAST} "
                        "(default: jedi,pixel_diffusion)")
    p.add_argument("--repeats", type=int, default=3, help="timed calls per step (after one warm-up call)")
    p.add_argument("--steps", type=checked_list(STEPS, "step"), default=STEPS,
                   help=f"comma-separated, of: {', '.join(STEPS)} (default: all)")
    p.add_argument("--json", action="store_true", help="print one JSON object")
    p.add_argument("--worker", help=argparse.SUPPRESS)  # internal: measure one variant in this process
    p.add_argument("--tensor-memory", action="store_true", help=argparse.SUPPRESS)  # internal: the worker's memory pass
    a = p.parse_args()
    if a.worker:
        out = measure_tensor_memory(a.worker, a.steps) if a.tensor_memory else measure(a.worker, a.repeats, a.steps)
        print(json.dumps(out))
        return 0
    results = {}
    for variant in a.variants:
        results[variant] = {}
        for extra in ([], ["--tensor-memory"]):  # timings and RSS, then the tensor peak under the profiler
            done = subprocess.run([sys.executable, __file__, "--worker", variant, "--repeats", str(a.repeats),
                                   "--steps", ",".join(a.steps), *extra], capture_output=True, text=True, cwd=ROOT)
            if done.returncode:
                print(f"bench: variant {variant} failed:\n{done.stderr[-2000:]}", file=sys.stderr)
                return 1
            results[variant] |= json.loads(done.stdout.strip().splitlines()[-1])
    print(json.dumps(results | {"ratios": ratios(results)}, indent=2) if a.json else table(results))
    return 0


if __name__ == "__main__":
    sys.exit(main())
