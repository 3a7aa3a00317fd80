"""What `torch.compile` does for each of the agent's networks alone, at the paper's sizes (configs/jedi.yaml, batch 32).

    python -m tools.bench.compile_speedup                         # a table; --json for one JSON object
    python -m tools.bench.compile_speedup --networks encoder,reward_end --repeats 7

For each network, a copy of the agent with that network compiled (`model.compile: [<network>]`) and the eager
agent, with the same weights, call the network the way training does: with gradient (forward and backward) and,
where imagination calls it, without. The first compiled call compiles (`compile_s`); then eager and compiled
calls alternate `--repeats` times, so both see the same machine load; medians, and eager over compiled
(`speedup`). Inputs are E's latents of random 64x64 frames (benchmark_batches of tools/bench/train_steps.py).
"""

from __future__ import annotations

import argparse
import copy
import statistics
import time
from collections.abc import Callable
from typing import Any

import torch

from jedi.agent.compilation import COMPONENTS, compile_networks
from tools.bench import train_steps
from tools.bench._output import print_measurements

Calls = dict[str, Callable[[], None]]


def latents(agent: Any, batches: dict[str, dict[str, Any]]) -> tuple[torch.Tensor, torch.Tensor]:
    """E's latents of the dynamics and reward_end batches: (32, 6, 16, 8, 8), (32, 19, 16, 8, 8)."""
    with torch.no_grad():
        return agent.world_model.encode(batches["dynamics"]["obs"]), agent.world_model.encode(batches["reward_end"]["obs"])


def calls(agent: Any, network: str, batches: dict[str, dict[str, Any]], z6: torch.Tensor, z19: torch.Tensor) -> Calls:
    """The calls of `network` that training makes, on the benchmark's batches and their latents z6, z19:
    {"grad": ..., "no_grad": ...}."""
    wm, net = agent.world_model, agent.actor_critic.net
    sigma = torch.linspace(0.3, 5.0, 32)  # (32,)
    actions = batches["reward_end"]["action"]  # (32, 19)

    def denoiser() -> torch.Tensor:
        return wm.dynamics.network(z6[:, 4], sigma, z6[:, :4], actions[:, :4])  # (32, 16, 8, 8)

    def actor_critic() -> torch.Tensor:
        hx, total = net.initial_state(32, "cpu"), 0.0
        for t in range(15):  # one update's imagined steps
            logits, value, hx = net(z19[:, t], hx)  # (32, A), (32,)
            total = total + logits.square().mean() + value.square().mean()
        return total

    grad = {"denoiser": denoiser, "encoder": lambda: wm.encode(batches["reward_end"]["obs"]),  # 608 frames, R(+E)'s
            "reward_end": lambda: wm.reward_end(z19, actions)[0], "actor_critic": actor_critic}
    no_grad = {"denoiser": denoiser, "encoder": lambda: wm.encode(batches["actor_critic"]["obs"][:8]),  # 8 restarts
               "reward_end": lambda: wm.reward_end(z19[:, :1], actions[:, :1])[0]}  # one imagined step

    def backward() -> None:
        grad[network]().square().mean().backward()

    def forward() -> None:
        with torch.no_grad():
            no_grad[network]()

    return {"grad": backward} | ({"no_grad": forward} if network in no_grad else {})


def seconds(fn: Callable[[], None]) -> float:
    """One call's seconds."""
    start = time.perf_counter()
    fn()
    return time.perf_counter() - start


def measure(network: str, repeats: int) -> dict[str, float]:
    """compile_s, eager_s, compiled_s and speedup of each of `network`'s calls."""
    torch.manual_seed(0)
    eager = train_steps.build_agent([train_steps.BASE])
    compiled = copy.deepcopy(eager)
    batches = train_steps.benchmark_batches("cpu")
    networks = {"denoiser": compiled.world_model.dynamics.denoiser, "encoder": compiled.world_model.dynamics.encoder,
                "reward_end": compiled.world_model.reward_end, "actor_critic": compiled.actor_critic.net}
    compile_networks(networks, [network])
    out = {}
    z6, z19 = latents(eager, batches)  # eager's E: the compiled one compiles at the timed calls only
    plain, fast = calls(eager, network, batches, z6, z19), calls(compiled, network, batches, z6, z19)
    for mode in plain:
        out[f"{network}/{mode}/compile_s"] = seconds(fast[mode])
        seconds(plain[mode])  # eager's warm-up
        times = [(seconds(plain[mode]), seconds(fast[mode])) for _ in range(repeats)]
        eager_s, compiled_s = (statistics.median(t) for t in zip(*times, strict=True))
        out |= {f"{network}/{mode}/eager_s": eager_s, f"{network}/{mode}/compiled_s": compiled_s,
                f"{network}/{mode}/speedup": eager_s / compiled_s}
    return out


def main() -> int:
    """Measure each requested network and print the results."""
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--networks", type=train_steps.checked_list(COMPONENTS.__contains__, "network", ", ".join(COMPONENTS)),
                   default=list(COMPONENTS), help=f"comma-separated, of: {', '.join(COMPONENTS)} (default: all)")
    p.add_argument("--repeats", type=int, default=5, help="alternating eager and compiled calls (default 5)")
    p.add_argument("--json", action="store_true", help="print one JSON object")
    a = p.parse_args()
    train_steps.select_device()  # torch's CPU threads as `jedi fit` sets them
    results: dict[str, float] = {}
    for network in a.networks:
        results |= measure(network, a.repeats)
    print_measurements(results | {"device": train_steps.device_name(False)}, a.json)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
