"""Training-step benchmark of each model variant at batch 32: D(+E) update, R update, imagination, actor-critic update.

    python tools/bench.py                 # readable table, beside DIAMOND's figures (DESIGN.md §5)
    python tools/bench.py --json          # {"<variant>": {"wm_update_s", "reward_update_s", "imagine_s",
                                          #   "actor_critic_update_s", "peak_mem_mb", "params": {...}}}
    python tools/bench.py --variants jedi --repeats 5

Each variant runs in its own process so its peak memory is its own (peak RSS on CPU, peak CUDA allocation on a
GPU). Models are built from the variant's YAML `model` section with 18 actions, the count DIAMOND's parameter
figures use. Times are the median of `--repeats` steps after one warm-up step; the data is random frames (replay
sampling is measured by tools/bench_replay.py).
"""

from __future__ import annotations

import argparse
import json
import resource
import statistics
import subprocess
import sys
import time
from pathlib import Path
from typing import Any

ROOT = Path(__file__).resolve().parents[1]
VARIANTS = {"jedi": ROOT / "configs" / "jedi.yaml"}  # the ablation configs join here
NUM_ACTIONS = 18
BATCH = 32
# DIAMOND's own code on one 2-core CPU here, torch 2.13, batch 32 (DESIGN.md §5); no actor-critic update figure.
DIAMOND_CPU = {"wm_update_s": 14.8, "reward_update_s": 16.5, "imagine_s": 75.0, "peak_mem_mb": 8.5 * 1024,
               "params": {"dynamics": 4.41e6, "reward_end": 5.90e6, "actor_critic": 3.24e6}}


def build_agent(config: Path) -> Any:
    """The Agent of a config file's `model` section (jsonargparse, as `jedi fit` builds it), with 18 actions."""
    import yaml
    from jsonargparse import ArgumentParser

    from jedi.agent import Agent

    model = yaml.safe_load(config.read_text())["model"]
    model["num_actions"] = NUM_ACTIONS
    model["dynamics"].setdefault("init_args", {})["num_actions"] = NUM_ACTIONS
    parser = ArgumentParser(exit_on_error=False)
    parser.add_class_arguments(Agent, "model")
    return parser.instantiate_classes(parser.parse_object({"model": model})).model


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


def measure(variant: str, repeats: int) -> dict[str, Any]:
    """Time each step of one variant in this process; returns its measurements."""
    import torch
    import yaml

    from jedi.fit_command import set_cpu_threads
    from jedi.imagination import imagine

    cuda = torch.cuda.is_available()
    device = torch.device("cuda" if cuda else "cpu")
    set_cpu_threads()
    config = VARIANTS[variant]
    phases = yaml.safe_load(config.read_text())["data"]["phases"]
    agent = build_agent(config).to(device)
    wm, ac = agent.world_model, agent.actor_critic
    optims = wm.make_optimizers() | {"actor_critic": ac.make_optimizer()}
    frame = (64, 64, 3)  # Atari frames

    def update(phase: str, loss_fn: Any) -> Any:
        def step() -> None:
            optimizer, scheduler = optims[phase]
            loss, _ = loss_fn()
            optimizer.zero_grad(set_to_none=True)
            loss.backward()
            optimizer.step()
            scheduler.step()
        return step

    batches = {p: random_batch(p, phases[p]["segment_length"], frame, device) for p in phases}

    def rollout() -> None:
        with torch.no_grad():
            imagine(wm, ac.net, batches["actor_critic"], ac.config.horizon)

    steps = {
        "wm_update_s": update("world_model", lambda: wm.dynamics_loss(batches["world_model"])),
        "reward_update_s": update("reward_end", lambda: wm.reward_end_loss(batches["reward_end"])),
        "imagine_s": rollout,
        "actor_critic_update_s": update("actor_critic", lambda: ac.loss(batches["actor_critic"], wm)),
    }
    out: dict[str, Any] = {}
    for name, fn in steps.items():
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
    out["peak_mem_mb"] = torch.cuda.max_memory_allocated() / 2**20 if cuda else rss_mb
    out["params"] = {"encoder": sum(p.numel() for p in wm.dynamics.encoder_parameters()),
                     "dynamics": sum(p.numel() for p in wm.dynamics.model_parameters()),
                     "reward_end": sum(p.numel() for p in wm.reward_end.parameters()),
                     "actor_critic": sum(p.numel() for p in ac.net.parameters())}
    out["device"] = torch.cuda.get_device_name() if cuda else f"cpu ({torch.get_num_threads()} threads)"
    return out


def table(results: dict[str, dict[str, Any]]) -> str:
    """The measurements side by side, with DIAMOND's CPU figures and each variant's speed-up over them."""
    rows = [("wm_update_s", "D(+E) update, s"), ("reward_update_s", "R(+E) update, s"), ("imagine_s", "imagined rollout, s"),
            ("actor_critic_update_s", "actor-critic update, s"), ("peak_mem_mb", "peak memory, MB")]
    names = [*results, "DIAMOND (§5, CPU)"]
    columns = {**results, "DIAMOND (§5, CPU)": DIAMOND_CPU}
    lines = [f"{'':<26}" + "".join(f"{n:>20}" for n in names)]
    for key, label in rows:
        cells = []
        for n in names:
            value = columns[n].get(key)
            cells.append(f"{value:>20.3f}" if isinstance(value, float) else f"{'-':>20}")
        lines.append(f"{label:<26}" + "".join(cells))
    for component in ("encoder", "dynamics", "reward_end", "actor_critic"):
        cells = [f"{columns[n]['params'].get(component, 0) / 1e6:>19.2f}M" for n in names]
        lines.append(f"{'params ' + component:<26}" + "".join(cells))
    for n in results:
        ratio = DIAMOND_CPU["imagine_s"] / results[n]["imagine_s"]
        lines.append(f"{n}: imagination {ratio:.0f}x faster than DIAMOND's on CPU ({results[n]['device']})")
    return "\n".join(lines)


def main() -> int:
    """Run every requested variant in its own process and print JSON or a table."""
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--variants", nargs="+", default=list(VARIANTS), choices=list(VARIANTS))
    p.add_argument("--repeats", type=int, default=3, help="timed steps per measurement (after one warm-up)")
    p.add_argument("--json", action="store_true", help="print one JSON object")
    p.add_argument("--worker", help=argparse.SUPPRESS)  # internal: measure one variant in this process
    a = p.parse_args()
    if a.worker:
        print(json.dumps(measure(a.worker, a.repeats)))
        return 0
    results = {}
    for variant in a.variants:
        done = subprocess.run([sys.executable, __file__, "--worker", variant, "--repeats", str(a.repeats)],
                              capture_output=True, text=True, cwd=ROOT)
        if done.returncode:
            print(f"bench: variant {variant} failed:\n{done.stderr[-2000:]}", file=sys.stderr)
            return 1
        results[variant] = json.loads(done.stdout.strip().splitlines()[-1])
    print(json.dumps(results, indent=2) if a.json else table(results))
    return 0


if __name__ == "__main__":
    sys.exit(main())
