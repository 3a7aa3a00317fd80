"""`CpuEstimate`: a CPU run's first line, what its updates will take there, printed as training starts."""

import json
import random
import re
from pathlib import Path
from types import SimpleNamespace

import torch

from jedi.agent.actor_critic import ActorCriticConfig
from jedi.agent.agent import Agent
from jedi.agent.world_model import RewardEndConfig
from jedi.datamodules.phases import Phase
from jedi.datamodules.replay import EpisodeReplay
from jedi.training import estimate
from jedi.training.estimate import CpuEstimate, timed_updates
from tests.helpers import fill
from tests.models.tiny import FRAME, tiny_dynamics

CLOCK = r"(\d+[dhm]\d\d[hms]|\d+s)"  # format_duration's
PHASES = {"dynamics": Phase(4, 6, 2, 3), "reward_end": Phase(4, 6, 2, 3), "actor_critic": Phase(4, 4, 2, 3)}


def tiny_agent() -> Agent:
    """An agent small enough to time in a test."""
    return Agent(3, tiny_dynamics(), reward_end=RewardEndConfig(channels=8, depths=(1,), cond_dim=8, lstm_dim=16),
                 actor_critic=ActorCriticConfig(lstm_dim=16, horizon=5))


def trainer(current_epoch: int, max_epochs: int, root: Path) -> SimpleNamespace:
    """The Trainer attributes the callback reads, without a progress bar."""
    datamodule = SimpleNamespace(phases=PHASES, frame_shape=(FRAME, FRAME, 3), replay=None)  # nothing collected
    return SimpleNamespace(datamodule=datamodule, current_epoch=current_epoch, max_epochs=max_epochs,
                           progress_bar_callback=None, is_global_zero=True, default_root_dir=str(root))


def test_a_cpu_run_starts_with_one_line_for_the_epochs_it_has_left(capsys, tmp_path):
    agent = tiny_agent()
    callback, fit = CpuEstimate(), trainer(current_epoch=2, max_epochs=5, root=tmp_path)
    callback.on_train_start(fit, agent)
    callback.on_train_epoch_start(fit, agent)
    line, = capsys.readouterr().out.splitlines()
    assert re.fullmatch(rf"jedi fit: no GPU: the updates of epochs 3-5 take about {CLOCK} on this CPU \(\d+ threads?; "
                        rf"D\(\+E\) {CLOCK}, R\(\+E\) {CLOCK}, actor-critic {CLOCK}; {CLOCK} per later epoch, "
                        rf"from one timed update of each phase, \d+ / \d+ / \d+ GFLOP/s\)", line), line
    record, = [json.loads(line) for line in (tmp_path / estimate.ESTIMATE_FILE).read_text().splitlines()]
    assert (record["first_epoch"], record["last_epoch"]) == (3, 5) and set(record["phase_s"]) == set(PHASES)
    assert record["total_s"] == sum(record["phase_s"].values())
    callback.on_train_epoch_start(fit, agent)  # once per fit
    assert capsys.readouterr().out == ""
    finished = trainer(current_epoch=5, max_epochs=5, root=tmp_path)  # a finished run resumed: nothing left
    callback.on_train_start(finished, agent)
    callback.on_train_epoch_start(finished, agent)
    assert capsys.readouterr().out == ""
    assert len((tmp_path / estimate.ESTIMATE_FILE).read_text().splitlines()) == 1


def test_timing_the_updates_changes_neither_the_networks_nor_the_random_streams():
    agent = tiny_agent()
    before = {k: v.clone() for k, v in agent.state_dict().items()}
    seconds = timed_updates(agent, PHASES, (FRAME, FRAME, 3), repeats=1)
    assert set(seconds) == set(PHASES) and all(s > 0 for s in seconds.values())
    after = agent.state_dict()
    assert all(torch.equal(before[k], after[k]) for k in before)  # the updates ran on copies
    state = torch.get_rng_state()
    python = random.getstate()
    timed_updates(agent, PHASES, (FRAME, FRAME, 3), repeats=1)
    assert torch.equal(torch.get_rng_state(), state) and random.getstate() == python


def test_the_estimate_is_the_timed_update_times_the_updates_of_each_epoch(monkeypatch):
    agent = tiny_agent()
    monkeypatch.setattr(estimate, "timed_updates", lambda *a, **k: {"dynamics": 1.0, "reward_end": 2.0, "actor_critic": 4.0})
    est = estimate.training_seconds(agent, PHASES, (FRAME, FRAME, 3), first_epoch=1, last_epoch=3)
    # Phase(batch, segment, steps_per_epoch=2, first_epoch_steps=3): epochs 1-3 make 3 + 2 + 2 updates of each phase
    assert est["phase_s"] == {"dynamics": 7.0, "reward_end": 14.0, "actor_critic": 28.0}
    assert est["total_s"] == 49.0 and est["epoch_s"] == 2 * (1 + 2 + 4)
    flops = estimate.update_flops(agent, PHASES, (FRAME, FRAME, 3))
    assert est["flops_per_s"]["reward_end"] == flops["reward_end"] / 2.0


def test_the_end_rate_is_the_replays_terminations_per_step(tmp_path):
    replay = EpisodeReplay(tmp_path / "replay", (64, 64, 3))
    assert estimate.replay_end_rate(replay) == 0.0
    fill(replay, [3, 5, 4], close_last=False)  # two episodes end, the third is still open
    assert estimate.replay_end_rate(replay) == 2 / 12


def test_an_anchor_adds_one_forward_of_the_actor_critic_per_imagined_and_burn_in_step():
    plain = tiny_agent()
    anchored = Agent(3, tiny_dynamics(), reward_end=RewardEndConfig(channels=8, depths=(1,), cond_dim=8, lstm_dim=16),
                     actor_critic=ActorCriticConfig(lstm_dim=16, horizon=5, anchor_weight=0.1))
    with_anchor = estimate.update_flops(anchored, PHASES, (FRAME, FRAME, 3))
    without = estimate.update_flops(plain, PHASES, (FRAME, FRAME, 3))
    f_ac = estimate.network_flops(plain, (FRAME, FRAME, 3))["actor_critic"]
    k, steps = plain.world_model.dynamics.num_conditioning, 5  # horizon 5, backup_every unset: one horizon per update
    assert with_anchor["actor_critic"] - without["actor_critic"] == PHASES["actor_critic"].batch_size * f_ac * (steps + k - 1)
    assert (with_anchor["dynamics"], with_anchor["reward_end"]) == (without["dynamics"], without["reward_end"])
