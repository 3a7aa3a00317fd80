"""The reward gate (jedi/agent/reward_recall.py) and recorded datasets (tools/analysis/record_dataset.py)."""

from __future__ import annotations

import json
from types import SimpleNamespace

import numpy as np
import pytest
import torch

from jedi.agent import reward_recall as rr
from jedi.datamodules.online import OnlineReplayDataModule
from jedi.datamodules.phases import PHASES, Phase
from jedi.datamodules.replay import EpisodeReplay, ReplayError, open_recorded, write_contents
from jedi.training.collector import EnvCollector
from tools.analysis import record_dataset

N = 4  # conditioning states
REWARDED = (7, 8, 13)  # steps of the one episode with a positive reward


def marked_replay(tmp_path, outcome: bool = False) -> EpisodeReplay:
    """One 20-step episode whose frame t is bright exactly when step t is rewarded (reward 1), dark otherwise; with
    `outcome`, frame t + 1 is (the rewarded step's outcome)."""
    replay = EpisodeReplay(tmp_path / "replay", (4, 4, 3))
    shift = 1 if outcome else 0
    bright = lambda t: np.full((4, 4, 3), 200 if t - shift in REWARDED else 0, dtype=np.uint8)  # noqa: E731
    replay.start_episode(bright(0))
    for t in range(20):
        replay.add_step(0, 1.0 if t in REWARDED else 0.0, t == 19, False, bright(t + 1))
    return replay


def seeing_world_model(imagine, pair: bool = False) -> SimpleNamespace:
    """A world model whose state is a frame's brightness and whose R calls a bright state rewarded (it reads the
    reward off the state, so the scores test only which step is scored against which reward)."""

    def reward_end(z, action, nxt=None):
        positive = (z if nxt is None else nxt)[..., 0] > 100  # (B, T) the pair R reads the step's outcome
        logits = torch.stack([torch.zeros_like(z[..., 0]), torch.ones_like(z[..., 0]), 2.0 * positive], -1) * 10
        return logits, torch.zeros(*z.shape[:2], 2), None

    return SimpleNamespace(encode=lambda obs: obs.float().mean(dim=(2, 3, 4))[..., None],  # (B, L, 1)
                           dynamics=SimpleNamespace(num_conditioning=N, imagine_open_loop=imagine,
                                                    imagine_step=action_moved),
                           reward_end=reward_end_module(reward_end, pair))


def action_moved(history: torch.Tensor, actions: torch.Tensor, generator=None) -> torch.Tensor:
    """A D whose next state (B, 1) is the last state moved by the last action."""
    return history[:, -1] + actions[:, -1:].float()


def test_the_action_effect_is_how_far_the_last_action_moves_d_s_prediction():
    dynamics = SimpleNamespace(imagine_step=action_moved)
    actions = torch.tensor([[0, 1], [2, 3], [0, 0]])  # last actions 1, 3, 0; each window gets the one before's
    effect = rr.one_step_action_effect(dynamics, torch.zeros(3, 2, 1), actions, seed=0)
    assert effect.tolist() == [(1 - 0) ** 2, (3 - 1) ** 2, (0 - 3) ** 2]


def reward_end_module(fn, pair: bool) -> SimpleNamespace:
    """`fn` as a callable with R's `pair` attribute."""

    class R:
        def __init__(self) -> None:
            self.pair = pair

        def __call__(self, *args):
            return fn(*args)

    return R()


def test_every_window_is_scored_at_the_step_d_drew(tmp_path):
    replay = marked_replay(tmp_path)
    assert sum(1 for _ in rr.windows(replay, N + 5 + 1, 1)) == 20 - (N + 5) + 1
    perfect = rr.reward_recall_by_step(seeing_world_model(lambda z, a, g: z), replay, steps=5, batch_size=4)
    # step j of the window starting at s is step s + N + j - 1: each rewarded step >= N + j - 1 is counted once per j
    last = 20 - (N + 5)  # the last window's start
    positives = [sum(1 for t in REWARDED if N + j - 1 <= t <= last + N + j - 1) for j in range(1, 6)]
    assert perfect["real"]["positives"] == positives == perfect["imagined"]["positives"]
    assert perfect["real"]["recall"] == [1.0] * 5 and perfect["real"]["precision"] == [1.0] * 5
    assert perfect["imagined"]["recall"] == [1.0] * 5  # D drew the real states
    assert perfect["real"]["average_precision"] == perfect["imagined"]["average_precision"] == [1.0] * 5
    dark = lambda z, a, g: torch.cat([z[:, :N], torch.zeros_like(z[:, N:])], 1)  # noqa: E731 (D loses the reward)
    blind = rr.reward_recall_by_step(seeing_world_model(dark), replay, steps=5, batch_size=3)
    assert blind["imagined"]["recall"] == [0.0] * 5 and blind["real"]["recall"] == [1.0] * 5
    z = np.array([200.0 if t in REWARDED else 0.0 for t in range(21)])  # the states: frame t's brightness
    starts = range(last + 1)
    copy = [np.mean([(z[s + N - 1] - z[s + N + j - 1]) ** 2 for s in starts]) for j in range(1, 6)]
    assert perfect["latent_error"] == {"imagined": [0.0] * 5, "copy_last": pytest.approx(copy)}
    assert perfect["action_effect"] == 0.0  # the episode's actions are all 0
    assert blind["latent_error"]["imagined"] == pytest.approx([np.mean([z[s + N + j - 1] ** 2 for s in starts])
                                                              for j in range(1, 6)])


def test_the_pair_r_is_scored_from_d_s_one_step_prediction_on(tmp_path):
    replay = marked_replay(tmp_path, outcome=True)
    perfect = rr.reward_recall_by_step(seeing_world_model(lambda z, a, g: z, pair=True), replay, steps=5, batch_size=4)
    last = 20 - (N + 5)
    # step j reads the outcome D drew j-th, state s + N + j - 1: the reward of step s + N + j - 2
    positives = [sum(1 for t in REWARDED if N + j - 2 <= t <= last + N + j - 2) for j in range(1, 6)]
    assert perfect["real"]["positives"] == positives and perfect["imagined"]["recall"] == [1.0] * 5
    late = lambda z, a, g: torch.cat([z[:, :N + 1], torch.zeros_like(z[:, N + 1:])], 1)  # noqa: E731 (D's 2nd state on lost)
    blind = rr.reward_recall_by_step(seeing_world_model(late, pair=True), replay, steps=5, batch_size=3)
    assert blind["imagined"]["hits"][0] == positives[0] > 0 and blind["imagined"]["recall"][1:] == [0.0] * 4


def test_the_gate_holds_imagined_recall_to_a_share_of_the_real_one():
    def result(real_hits, imagined_hits, predicted=(400,) * 5):
        def counts(hits, pred):
            precision = [h / p for h, p in zip(hits, pred, strict=True)]
            return {"hits": list(hits), "positives": [400] * 5, "predicted": list(pred),
                    "recall": [h / 400 for h in hits], "precision": precision}

        return {"real": counts(real_hits, (400,) * 5), "imagined": counts(imagined_hits, predicted), "steps": 5}

    ok = rr.gate(result([300] * 5, [220] * 5, (300,) * 5))  # real recall 0.75, imagined 0.55 >= 0.7 x 0.75
    assert ok["passed"] and ok["real_recall"] == 0.75
    low = rr.gate(result([300] * 5, [220] * 4 + [200], (300,) * 5))  # step 5: 0.5 < 0.525
    assert not low["passed"] and low["checks"] == {"positives": True, "real_recall": True, "imagined_recall": False,
                                                   "imagined_precision": True}
    imprecise = rr.gate(result([300] * 5, [300] * 5, (600,) * 5))  # precision 0.5 against the real 0.75
    assert not imprecise["checks"]["imagined_precision"]
    assert not rr.gate(result([100] * 5, [100] * 5))["checks"]["real_recall"]


def test_a_recorded_dataset_is_read_whole_and_checked(tmp_path):
    assert record_dataset.main(["Pong", str(tmp_path / "pong"), "--steps", "30", "--heldout-steps", "30"]) == 0
    info = json.loads((tmp_path / "pong" / "dataset.json").read_text())
    for part in ("train", "heldout"):
        replay = open_recorded(tmp_path / "pong" / part)
        assert replay.n_steps == info[part]["steps"] >= 30 and replay.n_episodes == info[part]["episodes"]
        assert all(replay.episode(k)["terminated"][-1] or replay.episode(k)["truncated"][-1]
                   for k in range(replay.n_episodes))  # whole episodes only
    assert record_dataset.main(["Pong", str(tmp_path / "pong")]) == 2  # recorded once
    with open(tmp_path / "pong" / "train" / "reward.bin", "r+b") as f:
        f.write(b"\x7f" * 8)  # corrupt it
    with pytest.raises(ReplayError, match="corrupted"):
        open_recorded(tmp_path / "pong" / "train")
    with pytest.raises(ReplayError, match="not a recorded dataset"):
        open_recorded(tmp_path)


def test_write_contents_closes_a_replay_for_open_recorded(tmp_path):
    replay = marked_replay(tmp_path)
    write_contents(replay)
    again = open_recorded(tmp_path / "replay")
    assert again.n_steps == 20 and np.array_equal(again.episode(0)["reward"], replay.episode(0)["reward"])


def test_a_run_on_a_recorded_dataset_samples_it_and_collects_nothing(tmp_path):
    assert record_dataset.main(["Pong", str(tmp_path / "pong"), "--steps", "30", "--heldout-steps", "1"]) == 0
    dm = OnlineReplayDataModule("Pong", fixed_replay=str(tmp_path / "pong" / "train"),
                                phases={name: Phase(2, 4, 1, 1) for name in PHASES})
    dm.setup("fit")
    recorded = json.loads((tmp_path / "pong" / "dataset.json").read_text())["train"]["steps"]
    assert dm.replay.n_steps == recorded and dm.sample("dynamics")["obs"].shape == (2, 4, 3, 64, 64)
    trainer = SimpleNamespace(datamodule=dm)
    with pytest.raises(ValueError, match="collector.budget must be 0 with data.fixed_replay"):
        EnvCollector("Pong", budget=100).setup(trainer, None, "fit")
    shape = OnlineReplayDataModule("Pong", fixed_replay=str(tmp_path / "pong" / "train"), frame_shape=(32, 32, 3))
    with pytest.raises(ReplayError, match="frame_shape"):
        shape.setup("fit")
