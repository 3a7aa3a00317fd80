"""`CpuEstimate`: a CPU run's first line, what its updates will take there, printed as training starts."""

import re
from types import SimpleNamespace

from jedi.agent.actor_critic import ActorCriticConfig
from jedi.agent.agent import Agent
from jedi.agent.world_model import RewardEndConfig
from jedi.datamodules.phases import Phase
from jedi.training.estimate import CpuEstimate
from tests.models.tiny import FRAME, tiny_dynamics

CLOCK = r"(\d+[dhm]\d\d[hms]|\d+s)"  # format_duration's
PHASES = {"dynamics": Phase(4, 6, 2, 3), "reward_end": Phase(4, 6, 2, 3), "actor_critic": Phase(4, 4, 2, 3)}


def trainer(current_epoch: int, max_epochs: int) -> SimpleNamespace:
    """The Trainer attributes the callback reads, without a progress bar."""
    datamodule = SimpleNamespace(phases=PHASES, frame_shape=(FRAME, FRAME, 3))
    return SimpleNamespace(datamodule=datamodule, current_epoch=current_epoch, max_epochs=max_epochs,
                           progress_bar_callback=None)


def test_a_cpu_run_starts_with_one_line_for_the_epochs_it_has_left(capsys):
    agent = Agent(3, tiny_dynamics(), reward_end=RewardEndConfig(channels=8, depths=(1,), cond_dim=8, lstm_dim=16),
                  actor_critic=ActorCriticConfig(lstm_dim=16, horizon=5))
    CpuEstimate().on_train_start(trainer(current_epoch=2, max_epochs=5), agent)
    line, = capsys.readouterr().out.splitlines()
    assert re.fullmatch(rf"jedi fit: no GPU: the updates of epochs 3-5 take about {CLOCK} on this CPU \(\d+ threads?; "
                        rf"{CLOCK} per later epoch, from their FLOPs at the measured \d+ GFLOP/s\)", line), line
    CpuEstimate().on_train_start(trainer(current_epoch=5, max_epochs=5), agent)  # a finished run resumed: nothing left
    assert capsys.readouterr().out == ""
