"""Benchmark of the environment paths: one env stepping (collection) vs batched evaluation with N envs.

    python -m tools.bench.env_rates [--json] [--game Breakout] [--steps 3000] [--episodes 48] [--envs 1 4 8 16] [--repeat 1]
                               [--policies random cnn agent]

Rates are env steps per second (agent steps, frame skip 4); each ratio is to the single-env collection rate with the
same policy. `evaluate/*` rows run `jedi.envs.run_episodes` (exactly `--episodes` complete test episodes, each reset
with its own seed, which reloads the ROM) and count the steps of those episodes, start-up included. `rollout/sync`
rows step a SyncVectorEnv with gymnasium's own unseeded autoreset for `--steps` steps: batching without the
per-episode reload. `native` rows step ale-py's AtariVectorEnv, which does NOT reproduce the protocol
(docs/environments.md): a speed reference only. Policies (`--policies`): uniformly random; a small CNN (3×3 convs
[32, 32, 64, 64] with ReLU and 2× max-pools, a linear head, actions sampled from its softmax); and `agent`, the
paper-sized JEDI agent's own policy (E, LSTMCell 512, sampled actions; untrained) — one batched forward per
step, torch on 2 threads. Unit costs (resets, one env step, the CNN per observation) explain the rates.
"""

from __future__ import annotations

import argparse
import json
import re
import time
from collections.abc import Callable
from functools import partial
from typing import Any

import numpy as np
import torch
from gymnasium.vector import SyncVectorEnv
from torch import nn

from jedi.envs import make_env, run_episodes
from jedi.envs.policy import Policy, RandomPolicy
from jedi.games import CATCH, resolve_game


class ConvPolicy(nn.Module):
    """A DIAMOND-sized actor encoder: 3×3 convs [32, 32, 64, 64], each with ReLU and a 2× max-pool, then a linear head."""

    def __init__(self, num_actions: int, seed: int = 0) -> None:
        super().__init__()
        torch.manual_seed(seed)
        layers: list[nn.Module] = []
        for c_in, c_out in zip([3, 32, 32, 64], [32, 32, 64, 64], strict=True):
            # pooling before the ReLU gives the same result as after it (ReLU is monotonic), on 4× fewer values
            layers += [nn.Conv2d(c_in, c_out, 3, padding=1), nn.MaxPool2d(2), nn.ReLU(inplace=True)]
        self.encoder = nn.Sequential(*layers, nn.Flatten())
        self.head = nn.Linear(64 * 4 * 4, num_actions)
        self.generator = torch.Generator().manual_seed(seed)

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        """Logits (n, num_actions) for frames (n, 3, 64, 64) in [-1, 1]."""
        return self.head(self.encoder(x))

    def act(self, obs: np.ndarray, first: np.ndarray) -> np.ndarray:
        """Actions (n_envs,) sampled from the softmax of the logits, one batched forward."""
        with torch.inference_mode():
            x = torch.from_numpy(obs).permute(0, 3, 1, 2).float().div(127.5).sub(1)  # (n, 3, 64, 64)
            probs = self(x).softmax(-1)  # (n, num_actions)
            return torch.multinomial(probs, 1, generator=self.generator)[:, 0].numpy()  # (n,)


POLICIES = ("random", "cnn", "agent")


def make_policy(kind: str, num_actions: int) -> Policy:
    """A fresh seeded policy: `random`, `cnn`, or `agent` (the paper-sized JEDI agent, untrained: E + LSTM 512)."""
    if kind == "random":
        return RandomPolicy(num_actions, seed=0)
    if kind == "cnn":
        return ConvPolicy(num_actions)
    from jedi.agent.agent import Agent

    torch.manual_seed(0)
    return Agent(num_actions).evaluation_policy(seed=0)


def collection_rate(game: str, policy: Policy, steps: int) -> float:
    """Steps/s of one training env (life loss ends episodes) stepped by `policy`, resetting at episode ends."""
    env = make_env(game, train=True, seed=0)
    obs, _ = env.reset()
    first = np.ones(1, dtype=bool)
    start = time.perf_counter()
    for _ in range(steps):
        action = policy.act(obs[None], first)[0]
        obs, _, terminated, truncated, _ = env.step(action)
        first[0] = terminated or truncated
        if first[0]:
            obs, _ = env.reset()
    rate = steps / (time.perf_counter() - start)
    env.close()
    return rate


def evaluation_rate(game: str, policy: Policy, episodes: int, num_envs: int, vectorization: str) -> float:
    """Steps/s of `run_episodes` (steps of the episodes returned, over the whole wall time, env start-up included)."""
    start = time.perf_counter()
    results = run_episodes(policy, game, episodes=episodes, num_envs=num_envs, seed=0, vectorization=vectorization)
    return sum(r.length for r in results) / (time.perf_counter() - start)


def rollout_rate(game: str, policy: Policy, steps: int, num_envs: int) -> float:
    """Steps/s of a SyncVectorEnv of test envs with gymnasium's autoreset (unseeded resets): batching without reseeding."""
    vec = SyncVectorEnv([partial(make_env, game, train=False, seed=k) for k in range(num_envs)])
    obs, _ = vec.reset()  # (n, 64, 64, 3)
    first = np.ones(num_envs, dtype=bool)
    rounds = max(1, steps // num_envs)
    start = time.perf_counter()
    for _ in range(rounds):
        obs, _, terminated, truncated, _ = vec.step(policy.act(obs, first))
        first = terminated | truncated  # NEXT_STEP autoreset: the next step resets these (one step not counted apart)
    rate = rounds * num_envs / (time.perf_counter() - start)
    vec.close()
    return rate


def native_rate(game: str, policy: Policy, steps: int, num_envs: int) -> float:
    """Steps/s of ale-py's AtariVectorEnv configured as close to the protocol as it allows (reference only)."""
    from ale_py.vector_env import AtariVectorEnv

    rom = re.sub(r"(?<!^)(?=[A-Z])", "_", game).lower()  # the ROM id: "MsPacman" -> "ms_pacman"
    vec = AtariVectorEnv(rom, num_envs, img_height=64, img_width=64, grayscale=False, stack_num=1, frameskip=4,
                         noop_max=30, episodic_life=False, reward_clipping=False, use_fire_reset=False, num_threads=2)
    obs, _ = vec.reset(seed=0)  # (n, 1, 64, 64, 3)
    first = np.ones(num_envs, dtype=bool)
    rounds = max(1, steps // num_envs)
    start = time.perf_counter()
    for _ in range(rounds):
        actions = policy.act(obs[:, 0], first)
        obs, _, terminated, truncated, _ = vec.step(actions)
        first = terminated | truncated
    rate = rounds * num_envs / (time.perf_counter() - start)
    vec.close()
    return rate


def unit_costs(game: str, num_actions: int) -> dict[str, float]:
    """Milliseconds of the pieces that the rates are made of: resets, one env step, one CNN forward."""
    env = make_env(game, train=False)
    env.reset(seed=0)

    def step() -> None:
        if any(env.step(0)[2:4]):
            env.reset()

    costs = {
        "seeded_reset_ms": median_ms(lambda: env.reset(seed=1), 5),
        "unseeded_reset_ms": median_ms(lambda: env.reset(), 5),
        "env_step_ms": median_ms(step, 200),
    }
    cnn = ConvPolicy(num_actions)
    for n in [1, 8]:
        obs, first = np.zeros((n, 64, 64, 3), dtype=np.uint8), np.zeros(n, dtype=bool)  # (n, 64, 64, 3), (n,)
        costs[f"cnn_batch{n}_per_obs_ms"] = median_ms(lambda obs=obs, first=first: cnn.act(obs, first), 50) / n
    return costs


def median_ms(fn: Callable[[], object], repeat: int) -> float:
    """Median wall time of `repeat` calls, in milliseconds."""
    times = []
    for _ in range(repeat):
        start = time.perf_counter()
        fn()
        times.append(time.perf_counter() - start)
    return 1000 * float(np.median(times))


def measure_once(game: str, steps: int, episodes: int, envs: list[int], native: bool,
                 policies: list[str]) -> dict[tuple[str, str, int], float]:
    """One pass over every configuration: steps/s by (path, policy, envs)."""
    num_actions = int(make_env(game).action_space.n)
    rates = {}
    for kind in policies:
        rates["collect", kind, 1] = collection_rate(game, make_policy(kind, num_actions), steps)
        for vectorization in ["sync", "async"]:
            for n in envs:
                policy = make_policy(kind, num_actions)
                rates[f"evaluate/{vectorization}", kind, n] = evaluation_rate(game, policy, episodes, n, vectorization)
        for n in envs:
            rates["rollout/sync", kind, n] = rollout_rate(game, make_policy(kind, num_actions), steps, n)
        if native and game != CATCH:
            for n in envs:
                rates["native (not protocol)", kind, n] = native_rate(game, make_policy(kind, num_actions), steps, n)
    return rates


def run(game: str, steps: int, episodes: int, envs: list[int], native: bool, repeat: int,
        policies: list[str]) -> dict[str, Any]:
    """Every measurement, the best of `repeat` interleaved passes (the machine is shared and noisy), as a dict."""
    num_actions = int(make_env(game).action_space.n)
    passes = [(unit_costs(game, num_actions), measure_once(game, steps, episodes, envs, native, policies)) for _ in range(repeat)]
    costs = {k: min(c[k] for c, _ in passes) for k in passes[0][0]}
    rows = []
    for key in passes[0][1]:
        path, kind, n = key
        rate = max(r[key] for _, r in passes)
        single = max(r["collect", kind, 1] for _, r in passes)
        rows.append({"path": path, "policy": kind, "envs": n, "steps_per_s": rate, "ratio": rate / single})
    return {"game": game, "steps": steps, "episodes": episodes, "repeat": repeat, "torch_threads": torch.get_num_threads(),
            "costs": costs, "rows": rows}


def main() -> None:
    """Parse the arguments, measure, print."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--json", action="store_true", help="print one JSON object")
    parser.add_argument("--game", default="Breakout")
    parser.add_argument("--steps", type=int, default=3000, help="steps of the single-env (and native) measurements")
    parser.add_argument("--episodes", type=int, default=48, help="episodes of each evaluation measurement")
    parser.add_argument("--envs", type=int, nargs="+", default=[1, 4, 8, 16])
    parser.add_argument("--no-native", action="store_true", help="skip the AtariVectorEnv reference rows")
    parser.add_argument("--repeat", type=int, default=1, help="passes; each number is the best of them")
    parser.add_argument("--policies", nargs="+", default=list(POLICIES), choices=POLICIES)
    args = parser.parse_args()
    torch.set_num_threads(2)
    result = run(resolve_game(args.game), args.steps, args.episodes, args.envs, not args.no_native, args.repeat,
                 args.policies)
    if args.json:
        print(json.dumps(result, indent=2))
        return
    print(f"{result['game']}: env steps/s ({result['episodes']} test episodes per evaluation row, best of "
          f"{result['repeat']} passes), torch threads {result['torch_threads']}")
    print(f"{'path':<22} {'policy':<7} {'envs':>4} {'steps/s':>9} {'× 1 env':>8}")
    for r in result["rows"]:
        print(f"{r['path']:<22} {r['policy']:<7} {r['envs']:>4} {r['steps_per_s']:>9.0f} {r['ratio']:>8.2f}")
    costs = ", ".join(f"{k.removesuffix('_ms')} {v:.2f}" for k, v in result["costs"].items())
    print(f"unit costs (ms, median of calls, best pass): {costs}")


if __name__ == "__main__":
    main()
