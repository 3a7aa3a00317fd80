"""The epoch's phases: exactly dynamics, reward_end, actor_critic, in that order, whatever order a config lists them."""

from __future__ import annotations

from types import SimpleNamespace

import pytest

from jedi.datamodules.online import OnlineReplayDataModule
from jedi.datamodules.phases import PHASES, Phase, PhaseError, check_phases, diamond_phases


def test_the_epoch_trains_the_dynamics_then_r_then_the_actor_critic():
    assert PHASES == ("dynamics", "reward_end", "actor_critic")
    assert tuple(diamond_phases()) == PHASES


def test_phases_listed_in_another_order_run_in_the_epochs_order():
    given = {name: Phase(steps_per_epoch=k) for k, name in enumerate(reversed(PHASES))}
    checked = check_phases(given)
    assert tuple(checked) == PHASES and checked["actor_critic"] is given["actor_critic"]
    module = OnlineReplayDataModule(game="Catch", phases=given)
    assert tuple(module.schedule()) == PHASES  # no trainer yet: the first epoch's counts, in the epoch's order


def test_a_misspelled_phase_is_one_line_with_the_name_it_meant():
    phases = diamond_phases()
    phases["actor_critc"] = phases.pop("actor_critic")
    with pytest.raises(PhaseError, match=r"unknown phase 'actor_critc' \(did you mean 'actor_critic'\?\)") as e:
        OnlineReplayDataModule(game="Catch", phases=phases)
    assert "\n" not in str(e.value)


def test_a_missing_phase_is_refused_rather_than_never_trained():
    phases = diamond_phases()
    del phases["actor_critic"]
    with pytest.raises(PhaseError, match="missing 'actor_critic'"):
        check_phases(phases)


def test_a_phase_starts_after_its_epochs_and_never_makes_the_first_epochs_count_then():
    phase = Phase(steps_per_epoch=40, first_epoch_steps=200, start_after_epochs=3)
    assert [phase.steps_in_epoch(e) for e in range(1, 6)] == [0, 0, 0, 40, 40]  # DIAMOND: trains when epoch > 3
    assert [Phase(steps_per_epoch=40, first_epoch_steps=200).steps_in_epoch(e) for e in (1, 2)] == [200, 40]


def test_the_datamodules_schedule_counts_epochs_from_the_trainer_as_diamond_does():
    phases = {name: Phase(steps_per_epoch=4, first_epoch_steps=9) for name in PHASES}
    phases["actor_critic"] = Phase(steps_per_epoch=4, first_epoch_steps=9, start_after_epochs=1)
    module = OnlineReplayDataModule(game="Catch", phases=phases)
    counts = []
    for epoch in range(3):
        module.trainer = SimpleNamespace(current_epoch=epoch)  # only current_epoch is read: no Trainer needed
        counts.append(tuple(module.schedule().values()))
    assert counts == [(9, 9, 0), (4, 4, 4), (4, 4, 4)]
