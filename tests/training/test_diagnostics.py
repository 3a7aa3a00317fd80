"""World-model diagnostics: the open-loop measures on known dynamics and R, and the callback in a real `jedi fit`."""

from __future__ import annotations

import csv
import json
import math
import subprocess
import sys
from pathlib import Path
from types import SimpleNamespace

import numpy as np
import pytest
import torch
import yaml

from jedi.agent.agent import Agent
from jedi.agent.open_loop import flat_logs, open_loop_report, open_loop_segments, reward_end_scores
from jedi.datamodules.replay import EpisodeReplay, replay_at_checkpoint
from jedi.models.dynamics import Dynamics
from tests.helpers import ROOT, final_state

N = 4  # conditioning states


class Oracle:
    """Dynamics that imagines the true next state of known sequences z (B, L, *S) (or repeats the last one)."""

    num_conditioning = N
    imagine_open_loop = Dynamics.imagine_open_loop

    def __init__(self, z: torch.Tensor, copy_last: bool = False) -> None:
        self.z, self.copy_last, self.t = z, copy_last, N

    def imagine_step(self, states: torch.Tensor, actions: torch.Tensor, generator=None) -> torch.Tensor:
        out = states[:, -1] if self.copy_last else self.z[:, self.t]
        self.t += 1
        return out


class ScriptedR(torch.nn.Module):
    """R whose reward logits are given, termination always predicted off; reads (z_t, a_t)."""

    pair = False

    def __init__(self, reward_logits: torch.Tensor) -> None:
        super().__init__()
        self.reward_logits = reward_logits

    def forward(self, z, action, nxt=None):
        b, t = action.shape
        end = torch.tensor([5.0, -5.0]).expand(b, t, 2)
        return self.reward_logits[:, :t], end, None


def segments(b: int = 3, length: int = 10) -> dict[str, torch.Tensor]:
    g = torch.Generator().manual_seed(0)
    reward = torch.zeros(b, length - 1)
    reward[:, -1] = torch.tensor([1.0, -1.0, 1.0])[:b]
    terminated = torch.zeros(b, length - 1, dtype=torch.bool)
    terminated[:, -1] = True
    return {"obs": torch.zeros(b, length, 3, 8, 8, dtype=torch.uint8), "reward": reward, "terminated": terminated,
            "action": torch.randint(0, 3, (b, length - 1), generator=g)}


def test_oracle_dynamics_has_zero_latent_error_and_copying_the_last_state_has_the_hand_computed_error():
    z = torch.randn(3, 10, 2, 4, 4, generator=torch.Generator().manual_seed(1))  # (B, L, *S)
    seg = segments()
    logits = torch.zeros(3, 9, 3)
    world_model = SimpleNamespace(dynamics=Oracle(z), reward_end=ScriptedR(logits), encode=lambda obs: z)
    report = open_loop_report(world_model, seg)
    assert report["latent_error"] == [0.0] * 6
    assert report["imagined"] == report["real"]
    world_model.dynamics = Oracle(z, copy_last=True)
    report = open_loop_report(world_model, seg)
    variance = z[:, N:].var()
    expected = [float(((z[:, N - 1] - z[:, N + k]) ** 2).mean() / variance) for k in range(6)]
    assert report["latent_error"] == pytest.approx(expected, rel=1e-6)
    assert report["latent_error"][0] > 0
    assert report["state_std"] == pytest.approx(float(z[:, N:].std()), rel=1e-6)  # of the real states, not the imagined


def test_imagine_open_loop_conditions_each_step_on_the_previous_n_states_and_their_actions():
    seen = []

    class Spy(Oracle):
        def imagine_step(self, states, actions, generator=None):
            seen.append((states.clone(), actions.clone()))
            return super().imagine_step(states, actions, generator)

    z = torch.arange(2 * 7, dtype=torch.float32).reshape(2, 7, 1)  # (B, L, S)
    action = torch.arange(2 * 6).reshape(2, 6)
    Spy(z).imagine_open_loop(z, action)
    assert len(seen) == 3
    for k, (states, actions) in enumerate(seen):
        assert torch.equal(states, z[:, k:k + N]) and torch.equal(actions, action[:, k:k + N])


def test_reward_scores_count_only_non_zero_rewards_and_terminal_steps():
    seg = segments()
    logits = torch.full((3, 9, 3), -5.0)
    logits[..., 0] = 5.0  # every step says -1: wrong on the zero-reward steps, which do not count
    logits[0, -1] = torch.tensor([-5.0, -5.0, 5.0])  # segment 0's final +1 right, segment 2's wrong
    world_model = SimpleNamespace(reward_end=ScriptedR(logits))
    scores = reward_end_scores(world_model, torch.zeros(3, 10, 1), seg, first=N)
    assert scores["reward_accuracy"] == pytest.approx(2 / 3)  # +1 right, -1 right, +1 wrong
    assert scores["reward_accuracy_positive"] == 0.5 and scores["reward_accuracy_negative"] == 1.0
    assert scores["end_accuracy"] == 0.0 and scores["no_end_accuracy"] == 1.0
    p = torch.softmax(torch.tensor([5.0, -5.0, -5.0]), 0)
    per_step = float(p[2] - p[0])  # each of the 3 x 5 scored steps but segment 0's last, which gives -per_step
    assert scores["predicted_return"] == pytest.approx((14 * per_step - per_step) / 3, rel=1e-5)


def test_flat_logs_leave_out_measures_without_examples():
    report = {"latent_error": [0.5, 0.25], "real": {"reward_accuracy": math.nan, "predicted_return": 0.0},
              "imagined": {"reward_accuracy": 1.0, "predicted_return": 0.5}, "true_return": 1.0, "state_std": 0.3}
    logs = flat_logs(report)
    assert logs == {"diagnostics/latent_error_step1": 0.5, "diagnostics/latent_error_step2": 0.25,
                    "diagnostics/predicted_return_real": 0.0, "diagnostics/reward_accuracy_imagined": 1.0,
                    "diagnostics/predicted_return_imagined": 0.5, "diagnostics/true_return": 1.0,
                    "diagnostics/state_std": 0.3}


def test_segments_come_from_whole_episodes_that_are_long_enough(tmp_path):
    replay = EpisodeReplay(tmp_path, (2, 2, 3))
    for length, value in ((3, 10), (9, 100)):  # the short episode can never hold a 10-frame segment
        replay.start_episode(np.full((2, 2, 3), value, np.uint8))
        for t in range(length):
            replay.add_step(t % 3, float(t == length - 1), t == length - 1, False, np.full((2, 2, 3), value + t + 1, np.uint8))
    seg = open_loop_segments(replay, np.random.default_rng(0), 5, 10)
    assert seg["obs"].shape == (5, 10, 3, 2, 2)
    assert (seg["obs"][:, :, 0, 0, 0] == torch.arange(100, 110)).all()  # the long episode, frame after frame
    assert (seg["reward"][:, -1] == 1).all() and seg["terminated"][:, -1].all() and not seg["terminated"][:, :-1].any()
    assert open_loop_segments(replay, np.random.default_rng(0), 5, 11) is None


@pytest.fixture(scope="module")
def tiny_runs(tiny_catch_run, plain_tiny_catch_run) -> tuple[Path, Path]:
    """The shared tiny Catch runs (a checkpoint every epoch, one thread), with the diagnostics and without them."""
    return tiny_catch_run, plain_tiny_catch_run


def test_a_fit_logs_the_diagnostics_every_epoch_and_learns_exactly_what_it_learns_without_them(tiny_runs):
    with_diagnostics, without = tiny_runs
    with (with_diagnostics / "csv" / "metrics.csv").open() as f:
        rows = [row for row in csv.DictReader(f) if row.get("diagnostics/latent_error_step1")]
    assert len(rows) == 2  # one per epoch
    for row in rows:
        errors = [float(row[f"diagnostics/latent_error_step{k}"]) for k in range(1, 7)]
        assert all(e > 0 and math.isfinite(e) for e in errors)
        # a 10-frame Catch segment is a whole episode: one reward of +-1 and the end, at its last step; 8 segments,
        # so R's accuracy on the imagined states is right on k of the 8 rewards and ends, and on j of the 32 other steps
        for name, count in (("reward_accuracy", 8), ("end_accuracy", 8), ("no_end_accuracy", 32)):
            hits = float(row[f"diagnostics/{name}_imagined"]) * count
            assert hits == round(hits), (name, hits)
    with (without / "csv" / "metrics.csv").open() as f:
        assert not any(k.startswith("diagnostics/") for k in next(csv.reader(f)))
    a, b = final_state(with_diagnostics), final_state(without)
    assert a.keys() == b.keys() and all(torch.equal(a[k], b[k]) for k in a)


def test_the_logged_scores_of_r_on_real_states_are_those_of_the_epochs_model_on_its_replay(tiny_runs):
    """Recomputed here from each epoch's checkpoint and replay: the diagnostics' segments (their seed and epoch), E's
    states of them, R's reward sign and end along them, scored on the steps after the conditioning."""
    run, _ = tiny_runs
    seed = int(yaml.safe_load((run / "config.yaml").read_text())["seed_everything"])  # diagnostics.seed follows it
    with (run / "csv" / "metrics.csv").open() as f:
        rows = [row for row in csv.DictReader(f) if row.get("diagnostics/latent_error_step1")]
    assert [int(row["epoch"]) for row in rows] == [0, 1]
    for epoch, row in enumerate(rows):
        path = run / "checkpoints" / f"epoch{epoch + 1:04d}.ckpt"
        agent = Agent.load_from_checkpoint(path, map_location="cpu", weights_only=True).eval()
        world_model, n = agent.world_model, agent.world_model.dynamics.num_conditioning
        replay = replay_at_checkpoint(run, torch.load(path, weights_only=True))
        seg = open_loop_segments(replay, np.random.default_rng([seed, epoch]), 8, n + 6)
        with torch.no_grad():
            z = world_model.encode(seg["obs"])  # (8, n + 6, *S)
            reward_logits, end_logits, _ = world_model.reward_end(z[:, :-1], seg["action"],
                                                                   z[:, 1:] if world_model.reward_end.pair else None)
        reward_p, end_p = reward_logits[:, n:].softmax(-1), end_logits[:, n:].softmax(-1)[..., 1]  # (8, 5, 3), (8, 5)
        sign, ended = seg["reward"][:, n:].sign(), seg["terminated"][:, n:].bool()  # (8, 5) each
        rewarded = sign != 0
        assert int(rewarded.sum()) == int(ended.sum()) == 8  # one reward and one end a segment (the other test's counts)
        expected = {"reward_accuracy": (reward_p.argmax(-1) - 1 == sign)[rewarded].float().mean(),
                    "end_accuracy": (end_p > 0.5)[ended].float().mean(),
                    "no_end_accuracy": (end_p <= 0.5)[~ended].float().mean(),
                    "predicted_return": (reward_p[..., 2] - reward_p[..., 0]).sum(-1).mean()}
        # float32 sums of 40 probabilities of at most 1, and logged as float32: within 40 eps of each other
        tolerance = 40 * torch.finfo(torch.float32).eps
        for name, value in expected.items():
            assert float(row[f"diagnostics/{name}_real"]) == pytest.approx(float(value), abs=tolerance), (epoch, name)
        assert float(row["diagnostics/true_return"]) == float(sign.sum(-1).mean())


def test_open_loop_tool_reads_a_periodic_checkpoint_with_the_replay_it_was_saved_with(tiny_runs):
    """tools/analysis/open_loop.py --ckpt: the epoch-1 checkpoint's replay is the one of its epoch, not the grown one on disk."""
    run, _ = tiny_runs
    def steps(name: str) -> int:
        return int(replay_at_checkpoint(run, torch.load(run / "checkpoints" / f"{name}.ckpt", weights_only=True)).lengths.sum())

    assert steps("epoch0001") < steps("last")
    tool = [sys.executable, "-m", "tools.analysis.open_loop", str(run), "--segments", "4", "--json"]
    report = json.loads(subprocess.run([*tool, "--ckpt", "epoch0001"], cwd=ROOT, capture_output=True, text=True,
                                       check=True).stdout)
    (errors,) = [r["latent_error"] for r in report.values()]
    assert len(errors) == 6 and all(e > 0 and math.isfinite(e) for e in errors)
    missing = subprocess.run([*tool, "--ckpt", "epoch0042"], cwd=ROOT, capture_output=True, text=True)
    assert missing.returncode != 0 and "epoch0042.ckpt" in missing.stderr.strip().splitlines()[-1]
