"""Training-step benchmark of model variants at batch 32: D(+E) update, R(+E) update, imagination, actor-critic update.

    python -m tools.bench.train_steps --variants jedi,pixel_diffusion   # side by side, the ratios and their floors
    python -m tools.bench.train_steps --variants jedi,pixel_diffusion,diamond --diamond-src ~/src/diamond   # and DIAMOND's code
    python -m tools.bench.train_steps --json   # {"<variant>": {"wm_update_s", ..., "flops": {...}, "params": {...}},
                                               #  "ratios": {...}}
    python -m tools.bench.train_steps --variants jedi --repeats 5 --steps wm_update_s,imagine_s
    python -m tools.bench.train_steps --variants jedi,jedi+channels_last   # NCHW against NHWC convs (`model.channels_last`)
    python -m tools.bench.train_steps --variants jedi,jedi+compile         # eager against torch.compile (`model.compile`)
    python -m tools.bench.train_steps --precision bf16-mixed   # the steps under bf16 autocast, as `jedi fit` runs them

A variant is `jedi` (configs/jedi.yaml), the name of a file in configs/ablations/ (merged over configs/jedi.yaml),
optionally with `+channels_last` (the same models with `model.channels_last: true`) and/or `+compile` (with
`model.compile: true`, or with `--compile` the networks it lists), or `diamond`: DIAMOND's own code
(tools/bench/_diamond.py), which needs `--diamond-src`. The imagined rollout is 15 steps of the imagination
stream (policy, 3 Euler steps of D, R) over 32 rows.
The ratios of JEDI against the pixel baseline compare the same conv layout on both sides, each where both ran:
`nchw:<ratio>` is jedi against pixel_diffusion, `nhwc:<ratio>` jedi+channels_last against pixel_diffusion+channels_last
(`+compile` in the label where both are compiled); `<variant>:<ratio>` is a flagged variant against its plain one.
`--precision bf16-mixed` runs every call of every step inside the autocast context of Lightning's precision
plugin, the one `jedi fit --trainer.precision bf16-mixed` runs each training step in (backward and optimizer
step included, as in the Agent's manual optimization).

Each variant runs in two processes of its own, so its memory is its own. The first times the steps (median of
`--repeats` calls after one warm-up call, which also counts the step's floating-point operations with
`torch.utils.flop_counter`; with `+compile` the warm-up call compiles, is timed as `compile_s` and counts no
FLOPs) and records `peak_rss_mb`, the process's peak RSS, and `peak_model_rss_mb`, that minus
the RSS after the imports. The second measures `peak_mem_mb`, the peak of live tensor memory from before the
models are built through one call of each step, with every parameter's gradient and every optimizer's state
already allocated as in any update after the first: CUDA's `max_memory_allocated` on a GPU, the same quantity
from the profiler's allocation events on CPU (tools/bench/_tensor_memory.py). Models are built with 18 actions, the count
DIAMOND's parameter figures use; the data is random 64x64 frames (replay sampling: tools/bench/replay_sampling.py).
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

from jedi.agent.compilation import COMPONENTS
from jedi.training.estimate import ended_at_rate, replay_end_rate

ROOT = Path(__file__).resolve().parents[2]
BASE = ROOT / "configs" / "jedi.yaml"
VARIANTS = {"jedi": [BASE]} | {p.stem: [BASE, p] for p in sorted((ROOT / "configs" / "ablations").glob("*.yaml"))}
FLAGS = ("channels_last", "compile")  # `<variant>+<flag>`: the same models with `model.<flag>: true`
DIAMOND = "diamond"
PRECISIONS = ("32-true", "bf16-mixed")
NUM_ACTIONS = 18
BATCH = 32
# The bounds of the efficiency claims (docs/benchmarks.md): ratio name -> (bound, "min" or "max").
TARGETS = {"world_model_speedup": (4.0, "min"), "peak_mem_fraction": (0.45, "max")}
ROLLOUT_FLOOR = 0.9  # the rollout's speed-up is held to this fraction of its FLOP ratio (FLOP-bound on both sides)
END_RATE_GAME = "Breakout"  # whose real episodes give the default end rate of imagined rows
PIXEL_VS_DIAMOND = 1.1  # our pixel baseline's time over DIAMOND's code's, at most
LAYOUTS = ("nchw", "nhwc")  # the convs' memory layout: plain, `+channels_last`
STEPS = ("wm_update_s", "reward_update_s", "imagine_s", "actor_critic_update_s")


def parse_variant(name: str) -> tuple[str, set[str]]:
    """`jedi+channels_last+compile` -> ("jedi", {"channels_last", "compile"})."""
    base, *flags = name.split("+")
    return base, set(flags)


def is_variant(name: str) -> bool:
    """Whether `name` is a base variant with distinct known flags, or `diamond` alone."""
    base, flags = parse_variant(name)
    distinct = len(flags) == name.count("+")
    return name == DIAMOND or (base in VARIANTS and distinct and flags <= set(FLAGS))


def build_agent(configs: list[Path], channels_last: bool = False, compile: bool | list[str] = False) -> Any:
    """The Agent of the config files' merged `model` sections (jsonargparse, as `jedi fit` builds it), 18 actions;
    `channels_last` sets that model key to true, `compile` (true or a list of networks) `model.compile`."""
    import yaml
    from jsonargparse import ArgumentParser

    from jedi.agent.agent import Agent

    parser = ArgumentParser(exit_on_error=False, parser_mode="omegaconf")
    parser.add_class_arguments(Agent, "model")
    cfg = None
    for config in configs:
        model = yaml.safe_load(config.read_text()).get("model", {})
        cfg = parser.parse_object({"model": model}, cfg_base=cfg)
    cfg.model.num_actions = NUM_ACTIONS
    cfg.model.dynamics.init_args.num_actions = NUM_ACTIONS
    cfg.model.channels_last = cfg.model.channels_last or channels_last
    cfg.model.compile = cfg.model.compile or compile
    return parser.instantiate_classes(cfg).model


def random_batch(phase: str, length: int, device: Any) -> dict[str, Any]:
    """A batch of `length`-step segments of random 64x64 frames, as the replay DataModule yields it."""
    import torch

    b = BATCH
    return {"phase": phase,
            "obs": torch.randint(0, 256, (b, length, 3, 64, 64), dtype=torch.uint8, device=device),
            "action": torch.randint(0, NUM_ACTIONS, (b, length), device=device),
            "reward": torch.randint(-1, 2, (b, length), device=device).float(),
            "terminated": torch.rand(b, length, device=device) < 0.05,
            "truncated": torch.zeros(b, length, dtype=torch.bool, device=device),
            "mask_obs": torch.ones(b, length, dtype=torch.bool, device=device),
            "mask_step": torch.ones(b, length, dtype=torch.bool, device=device)}


def benchmark_batches(device: Any) -> dict[str, dict[str, Any]]:
    """One batch per phase at the segment lengths of configs/jedi.yaml, seeded."""
    import torch
    import yaml

    torch.manual_seed(0)
    phases = yaml.safe_load(BASE.read_text())["data"]["phases"]
    return {p: random_batch(p, phases[p]["segment_length"], device) for p in phases}


def build_variant(variant: str, device: Any, diamond_src: Path | None, networks: list[str] | None = None,
                  end_rate: float | None = None) -> tuple[Any, dict[str, Any], dict[str, Callable], dict]:
    """(models, optimizers with schedulers per phase, one call of each step, parameter counts) of a variant;
    `networks`: what `+compile` compiles (None: `model.compile: true`'s); `end_rate`: the probability that an
    imagined row ends at each step (`ended_at_rate`; None: the untrained R's own terminations)."""
    batches = benchmark_batches(device)
    if variant == DIAMOND:
        from tools.bench import _diamond

        agent, optims, steps = _diamond.build(diamond_src, device, batches, end_rate)
        return agent, optims, steps, _diamond.params(agent)
    base, flags = parse_variant(variant)
    compile = (networks or True) if "compile" in flags else False
    agent = build_agent(VARIANTS[base], "channels_last" in flags, compile).to(device)
    if end_rate is not None:
        ended_at_rate(agent.world_model, end_rate)
    optims = agent.world_model.make_optimizers() | {"actor_critic": agent.actor_critic.make_optimizer()}
    return agent, optims, make_steps(agent, optims, batches), params(agent)


def real_end_rate(source: str, steps: int = 5000) -> float:
    """The end rate of real episodes: terminations per step in a run directory's replay (`source` a path), or in
    `steps` uniformly random steps of the real training env of the game `source` (life loss ends an episode)."""
    import numpy as np

    if Path(source).is_dir():
        from jedi.datamodules.replay import replay_at_checkpoint
        from jedi.run.checkpoints import checkpoint_path, load_checkpoint_file

        replay = replay_at_checkpoint(Path(source), load_checkpoint_file(checkpoint_path(Path(source), "last")))
        return replay_end_rate(replay)
    from jedi.envs import make_env

    env = make_env(source, train=True, seed=0)
    rng = np.random.default_rng(0)
    env.reset()
    ends = 0
    for _ in range(steps):
        _, _, terminated, truncated, _ = env.step(int(rng.integers(env.action_space.n)))
        ends += terminated
        if terminated or truncated:
            env.reset()
    env.close()
    return ends / steps


def timed(fn: Callable[[], None], cuda: bool) -> float:
    """Seconds of one call of `fn` (CUDA synchronised before and after)."""
    import torch

    if cuda:
        torch.cuda.synchronize()
    start = time.perf_counter()
    fn()
    if cuda:
        torch.cuda.synchronize()
    return time.perf_counter() - start


def in_precision(fn: Callable[[], None], precision: str, device: Any) -> Callable[[], None]:
    """`fn` called inside the context Lightning's precision plugin runs a training step in (autocast for bf16-mixed)."""
    from lightning.pytorch.plugins.precision import MixedPrecision

    if precision == "32-true":
        return fn
    plugin = MixedPrecision(precision, device.type)

    def step() -> None:
        with plugin.train_step_context():
            fn()
    return step


def measure(variant: str, repeats: int, only: Collection[str], diamond_src: Path | None, precision: str,
            networks: list[str] | None = None, end_rate: float | None = None) -> dict[str, Any]:
    """Time the steps `only` of one variant in this process (one warm-up call each: its FLOPs counted, or with
    `+compile` timed as its compilation), peak RSS."""
    from torch.utils.flop_counter import FlopCounterMode

    cuda, device = select_device()
    import_rss_mb = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024  # torch, Lightning, jedi: no model yet
    agent, _, steps, counts = build_variant(variant, device, diamond_src, networks, end_rate)
    compiled = "compile" in parse_variant(variant)[1]
    out: dict[str, Any] = {"flops": {}, "compile_s": {}} if compiled else {"flops": {}}
    for name, step in steps.items():
        if name not in only:
            continue
        fn = in_precision(step, precision, device)
        if compiled:
            out["compile_s"][name] = timed(fn, cuda)  # the warm-up call compiles what the step calls
        else:
            with FlopCounterMode(display=False) as flops:  # the warm-up call
                fn()
            out["flops"][name] = flops.get_total_flops()
        out[name] = statistics.median(timed(fn, cuda) for _ in range(repeats))
    rss_mb = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024
    out["peak_rss_mb"] = rss_mb
    out["peak_model_rss_mb"] = rss_mb - import_rss_mb  # what the models, optimizer states and steps added to the RSS
    out["params"] = counts
    out["device"] = device_name(cuda)
    out["precision"] = precision
    if compiled:
        out["compiled"] = list(agent.compiled)
    return out


def device_name(cuda: bool) -> str:
    """The GPU's name, or `cpu (N threads)`."""
    import torch

    return torch.cuda.get_device_name() if cuda else f"cpu ({torch.get_num_threads()} threads)"


def measure_tensor_memory(variant: str, only: Collection[str], diamond_src: Path | None, precision: str,
                          networks: list[str] | None = None, end_rate: float | None = None) -> dict[str, float]:
    """Peak live tensor memory of one variant: building it and one call of each step `only`, in training's steady state."""
    from tools.bench._tensor_memory import TensorPeak

    cuda, device = select_device()
    with TensorPeak(cuda) as tensors:  # from before the models exist
        models, optims, steps, _ = build_variant(variant, device, diamond_src, networks, end_rate)
        prime(models, optims)
        for name, fn in steps.items():
            if name in only:
                in_precision(fn, precision, device)()
    return {"peak_mem_mb": tensors.mb}


def select_device() -> tuple[bool, Any]:
    """(CUDA present, the device to measure on), with CPU threads set as `jedi fit` sets them."""
    import torch

    from jedi.cli.fit import set_cpu_threads

    set_cpu_threads()
    cuda = torch.cuda.is_available()
    return cuda, torch.device("cuda" if cuda else "cpu")


def prime(models: Any, optims: dict[str, Any]) -> None:
    """Give every parameter a (zero) gradient and every optimizer its state, as they are live in any later update."""
    import torch

    for p in models.parameters():
        p.grad = torch.zeros_like(p)
    for optimizer, _ in optims.values():
        optimizer.step()


def make_steps(agent: Any, optims: dict[str, Any], batches: dict[str, dict[str, Any]]) -> dict[str, Callable[[], None]]:
    """One call of each measured step: the three updates and 15 imagined steps, on the benchmark's batches."""
    import torch

    from jedi.agent.imagination import ImaginationStream, cycling_starts

    wm, ac = agent.world_model, agent.actor_critic
    starts = cycling_starts(batches["actor_critic"])
    stream = ImaginationStream(BATCH, ac.config.horizon)

    def update(phase: str, loss_fn: Callable[[], Any]) -> Callable[[], None]:
        def step() -> None:
            optimizer, scheduler = optims[phase]
            loss, _ = loss_fn()
            optimizer.zero_grad(set_to_none=True)  # after the forward pass, as the Agent's training step does
            loss.backward()
            torch.nn.utils.clip_grad_norm_([p for g in optimizer.param_groups for p in g["params"]],
                                           agent.max_grad_norm[phase])
            optimizer.step()
            scheduler.step()
        return step

    def rollout() -> None:
        with torch.no_grad():
            stream.rollout(wm, ac.net, starts, 15)

    return {"wm_update_s": update("dynamics", lambda: wm.dynamics_loss(batches["dynamics"])),
            "reward_update_s": update("reward_end", lambda: wm.reward_end_loss(batches["reward_end"])),
            "imagine_s": rollout,
            "actor_critic_update_s": update("actor_critic", lambda: ac.loss(wm, starts, BATCH))}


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


def layout(flags: set[str]) -> str:
    """The label of a variant's flags in the JEDI-against-pixel ratios: `nchw` or `nhwc`, `+compile` if compiled."""
    return LAYOUTS[int("channels_last" in flags)] + ("+compile" if "compile" in flags else "")


def ratios(results: dict[str, dict[str, Any]]) -> dict[str, float]:
    """JEDI against pixel_diffusion in each layout both ran in (`<layout>:` speed-ups, FLOP ratios, memory
    fractions), pixel against DIAMOND, each flagged variant (NHWC, compiled) against its plain one."""
    out = {}
    for name in results:
        base, flags = parse_variant(name)
        if flags and base in results:  # a flagged variant against its plain one
            out |= speedups(results[base], results[name], f"{name}:")
        pixel_name = "+".join(["pixel_diffusion", *sorted(flags)])
        if base == "jedi" and pixel_name in results:  # a ratio compares the same layout on both sides
            out |= jedi_against_pixel(results[name], results[pixel_name], f"{layout(flags)}:")
    if {"pixel_diffusion", DIAMOND} <= results.keys():
        pixel, diamond = results["pixel_diffusion"], results[DIAMOND]
        out |= {f"pixel_vs_diamond_{k.removesuffix('_s')}": pixel[k] / diamond[k] for k in STEPS if k in pixel and k in diamond}
    return out


def jedi_against_pixel(jedi: dict[str, Any], pixel: dict[str, Any], prefix: str) -> dict[str, float]:
    """`<prefix>`: pixel's times over JEDI's per step and for the world model, FLOP ratios, JEDI's memory fractions."""
    out = speedups(pixel, jedi, prefix)
    world_model = ("wm_update_s", "reward_update_s")
    if all(k in jedi and k in pixel for k in world_model):
        out[f"{prefix}world_model_speedup"] = sum(pixel[k] for k in world_model) / sum(jedi[k] for k in world_model)
    out |= {f"{prefix}{k.removesuffix('_s')}_flop_ratio": pixel["flops"][k] / jedi["flops"][k]
            for k in STEPS if k in jedi["flops"] and k in pixel["flops"] and jedi["flops"][k]}
    return out | {f"{prefix}{key.removesuffix('_mb')}_fraction": jedi[key] / pixel[key]
                  for key in ("peak_mem_mb", "peak_model_rss_mb", "peak_rss_mb") if key in jedi and key in pixel}


def target_of(name: str, ratios: dict[str, float] | None = None) -> tuple[float, str] | None:
    """The floor or ceiling a ratio is held to, if any: JEDI against pixel in any layout by TARGETS, and the
    rollout's speed-up at ROLLOUT_FLOOR x the FLOP ratio of the same layout."""
    if name.startswith("pixel_vs_diamond_"):
        return PIXEL_VS_DIAMOND, "max"
    prefix, _, ratio = name.rpartition(":")
    if prefix.split("+")[0] not in LAYOUTS:  # a flagged variant against its plain one
        return None
    flop_ratio = f"{prefix}:imagine_flop_ratio"
    if ratio == "imagine_speedup" and ratios and flop_ratio in ratios:
        return ROLLOUT_FLOOR * ratios[flop_ratio], "min"
    return TARGETS.get(ratio)


def table(results: dict[str, dict[str, Any]]) -> str:
    """The measurements side by side, FLOPs and parameter counts, then the ratios with their targets."""
    rows = [("wm_update_s", "D(+E) update, s"), ("reward_update_s", "R(+E) update, s"), ("imagine_s", "imagined rollout, s"),
            ("actor_critic_update_s", "actor-critic update, s"), ("peak_mem_mb", "peak tensor memory, MB"),
            ("peak_rss_mb", "peak RSS, MB"), ("peak_model_rss_mb", "  of it models + steps, MB")]
    names = list(results)
    width = max(20, *(len(n) + 2 for n in names))
    lines = [f"{'':<28}" + "".join(f"{n:>{width}}" for n in names)]
    for key, label in rows:
        cells = [f"{results[n][key]:>{width}.3f}" if isinstance(results[n].get(key), float) else f"{'-':>{width}}" for n in names]
        lines.append(f"{label:<28}" + "".join(cells))
    for key, label in rows[:4]:
        cells = [f"{results[n]['flops'][key] / 1e9:>{width - 7}.1f} GFLOP" if key in results[n].get("flops", {}) else
                 f"{'-':>{width}}" for n in names]
        lines.append(f"{'  ' + label.split(',')[0] + ' FLOPs':<28}" + "".join(cells))
    for key, label in rows[:4]:
        if any(key in r.get("compile_s", {}) for r in results.values()):
            cells = [f"{results[n]['compile_s'][key]:>{width}.1f}" if key in results[n].get("compile_s", {}) else
                     f"{'-':>{width}}" for n in names]
            lines.append(f"{'  ' + label.split(',')[0] + ' compile, s':<28}" + "".join(cells))
    for component in ("encoder", "denoiser", "reward_end", "actor_critic", "decoder"):
        if any(component in r["params"] for r in results.values()):
            cells = [f"{results[n]['params'].get(component, 0) / 1e6:>{width - 1}.2f}M" for n in names]
            lines.append(f"{'params ' + component:<28}" + "".join(cells))
    first = next(iter(results.values()))
    lines.append(f"device: {first['device']}, precision {first.get('precision', '32-true')}")
    first_ratios = ratios(results)
    if "end_rate" in first:
        lines.append(f"imagined rows end at {first['end_rate']:.4f} per step" if first["end_rate"] is not None else
                     "imagined rows end where the untrained R samples a termination")
    for name, value in first_ratios.items():
        bound = target_of(name, first_ratios)
        verdict = "" if bound is None else (f"  (target {'>=' if bound[1] == 'min' else '<='} {bound[0]:g}: "
                                             f"{'met' if (value >= bound[0]) == (bound[1] == 'min') else 'NOT met'})")
        lines.append(f"{name:<50}{value:>8.2f}{verdict}")
    return "\n".join(lines)


def end_rate_value(text: str) -> str:
    """`--end-rate` as the workers take it: `model`, or a probability in [0, 1] as text (from a run or a game)."""
    if text == "model":
        return text
    try:
        rate = float(text)
    except ValueError:
        if not Path(text).is_dir():
            from jedi.games import canonical_game

            text = canonical_game(text)
        rate = real_end_rate(text)
    if not 0.0 <= rate <= 1.0:
        raise ValueError(f"a per-step probability must be in [0, 1], got {rate}")
    return repr(rate)


def checked_list(valid: Callable[[str], bool], what: str, choices: str) -> Any:
    """An argparse type: `a,b` -> the names, each `valid` (a one-line error naming the unknown ones and `choices`)."""
    def parse(text: str) -> list[str]:
        names = [n.strip() for n in text.split(",") if n.strip()]
        unknown = [n for n in names if not valid(n)]
        if unknown or not names:
            raise argparse.ArgumentTypeError(f"unknown {what}(s) {', '.join(unknown) or text!r}; choose from {choices}")
        return names
    return parse


def main() -> int:
    """Run every requested variant in its own processes and print JSON or a table."""
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    listing = f"{', '.join(VARIANTS)}, each optionally with {' and/or '.join('+' + f for f in FLAGS)}, and {DIAMOND}"
    p.add_argument("--variants", type=checked_list(is_variant, "variant", listing), default=["jedi", "pixel_diffusion"],
                   help=f"comma-separated, of: {listing} (DIAMOND's code, with --diamond-src) (default: jedi,pixel_diffusion)")
    p.add_argument("--repeats", type=int, default=3, help="timed calls per step (after one warm-up call)")
    p.add_argument("--steps", type=checked_list(STEPS.__contains__, "step", ", ".join(STEPS)), default=STEPS,
                   help=f"comma-separated, of: {', '.join(STEPS)} (default: all)")
    p.add_argument("--precision", choices=PRECISIONS, default="32-true",
                   help="32-true (default) or bf16-mixed: every step under bf16 autocast, as `jedi fit` runs it")
    p.add_argument("--compile", type=checked_list(COMPONENTS.__contains__, "network", ", ".join(COMPONENTS)),
                   help="comma-separated networks a +compile variant compiles (default: those of model.compile: true)")
    p.add_argument("--diamond-src", type=Path, help="DIAMOND's source tree (eloialonso/diamond), for the diamond variant")
    p.add_argument("--end-rate", default=END_RATE_GAME,
                   help="per-step probability that an imagined row ends, as a trained R's terminations: a number, a run "
                        "directory (its replay's terminations per step), a game (its real training episodes under random "
                        f"play, 5,000 steps), or `model` (the untrained R's own) "
                        f"(default: {END_RATE_GAME})")
    p.add_argument("--no-memory", action="store_true", help="skip the tensor-memory pass (one more call of each step)")
    p.add_argument("--json", action="store_true", help="print one JSON object")
    p.add_argument("--output", type=Path, help="also write that JSON object to this file")
    p.add_argument("--worker", help=argparse.SUPPRESS)  # internal: measure one variant in this process
    p.add_argument("--tensor-memory", action="store_true", help=argparse.SUPPRESS)  # internal: the worker's memory pass
    a = p.parse_args()
    if DIAMOND in a.variants and a.diamond_src is None:
        p.error(f"the {DIAMOND} variant needs --diamond-src")
    if a.worker:
        rate = None if a.end_rate == "model" else float(a.end_rate)
        out = (measure_tensor_memory(a.worker, a.steps, a.diamond_src, a.precision, a.compile, rate) if a.tensor_memory
               else measure(a.worker, a.repeats, a.steps, a.diamond_src, a.precision, a.compile, rate) | {"end_rate": rate})
        print(json.dumps(out))
        return 0
    try:
        end_rate = end_rate_value(a.end_rate)
    except (ValueError, KeyError) as e:
        p.error(f"--end-rate {a.end_rate}: {e}")
    results = {}
    extra_args = (["--diamond-src", str(a.diamond_src)] if a.diamond_src else []) + (
        ["--compile", ",".join(a.compile)] if a.compile else [])
    for variant in a.variants:
        results[variant] = {}
        for extra in ([], *([] if a.no_memory else [["--tensor-memory"]])):  # timings, then the tensor peak
            print(f"bench: {variant} {'memory' if extra else 'timing'} ...", file=sys.stderr, flush=True)
            command = [sys.executable, "-m", __spec__.name, "--worker", variant, "--repeats", str(a.repeats),
                       "--steps", ",".join(a.steps), "--precision", a.precision, "--end-rate", end_rate, *extra_args, *extra]
            done = subprocess.run(command, capture_output=True, text=True, cwd=ROOT)
            if done.returncode:
                print(f"bench: variant {variant} failed:\n{done.stderr[-2000:]}", file=sys.stderr)
                return 1
            results[variant] |= json.loads(done.stdout.strip().splitlines()[-1])
    report = json.dumps(results | {"ratios": ratios(results)}, indent=2)
    if a.output:
        a.output.write_text(report + "\n")
    print(report if a.json else table(results))
    return 0


if __name__ == "__main__":
    sys.exit(main())
