"""The progress display: durations, the ETA projection and the update lines."""

from types import SimpleNamespace

import pytest

from jedi.datamodules.online import Phase
from jedi.training.durations import format_duration
from jedi.training.progress import Progress, projected_epoch_s


@pytest.mark.parametrize(("seconds", "text"), [(0.4, "0s"), (59.6, "1m00s"), (61, "1m01s"), (3599, "59m59s"),
                                                (3600, "1h00m"), (11 * 3600 + 17 * 60 + 5, "11h17m"),
                                                (86399, "23h59m"), (3 * 86400 + 4 * 3600 + 59, "3d04h")])
def test_durations_read_like_a_clock(seconds, text):
    assert format_duration(seconds) == text


def test_later_epochs_are_projected_from_the_first_epochs_update_times():
    # 100 D updates took 10 s and 20 actor-critic updates 6 s, 1 s went to collection: with 5 and 2 updates
    # an epoch takes 1 + 5 * 0.1 + 2 * 0.3 s
    update_s, updates = {"dynamics": 10.0, "actor_critic": 6.0}, {"dynamics": 100, "actor_critic": 20}
    later = {"dynamics": 5, "actor_critic": 2, "reward_end": 3}
    assert projected_epoch_s(update_s, updates, later, other_s=1.0) == pytest.approx(2.1)


def test_the_first_progress_line_projects_the_eta_per_phase():
    # a stand-in Trainer: per_epoch_s reads only the current epoch and the datamodule's phases
    progress = Progress()
    progress._durations = [17.0]
    progress._update_s |= {"dynamics": 10.0, "actor_critic": 6.0}
    progress._updates |= {"dynamics": 100, "actor_critic": 20}
    phases = {"dynamics": Phase(steps_per_epoch=5), "actor_critic": Phase(steps_per_epoch=2)}
    first = SimpleNamespace(current_epoch=0, datamodule=SimpleNamespace(phases=phases))
    assert progress.per_epoch_s(first, elapsed=17.0) == pytest.approx(2.1)
    resumed = SimpleNamespace(current_epoch=7, datamodule=SimpleNamespace(phases=phases))
    assert progress.per_epoch_s(resumed, elapsed=17.0) == 17.0  # a resumed run's first epoch is an ordinary one
    progress._durations.append(3.0)
    assert progress.per_epoch_s(first, elapsed=3.0) == 3.0  # measured epochs after the first replace the projection
