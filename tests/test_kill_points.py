"""The kill soak's kill points (`jedi.run.kill_points`) in this process, with the kill itself replaced by an exception:
each leaves exactly the half-written state it stands for (the soak, `pytest -m soak`, kills real fits with them)."""

from __future__ import annotations

import io
from types import SimpleNamespace

import numpy as np
import pytest
import torch

from jedi.datamodules.replay import EpisodeReplay
from jedi.run import kill_points
from jedi.run.kill_points import KillInCheckpointWrite, KillInReplayAppend
from tests.helpers import frame


def io_bytes(checkpoint: dict) -> bytes:
    """What torch.save writes for `checkpoint`."""
    buffer = io.BytesIO()
    torch.save(checkpoint, buffer)
    return buffer.getvalue()


class Killed(Exception):
    """Raised where the process would have been SIGKILLed."""


@pytest.fixture(autouse=True)
def no_kill(monkeypatch):
    """Replace the SIGKILL by an exception: a test that reached a kill point sees Killed."""

    def kill_now() -> None:
        raise Killed

    monkeypatch.setattr(kill_points, "kill_now", kill_now)


def test_the_chosen_checkpoint_save_leaves_half_a_temporary_file_and_the_previous_checkpoint(tmp_path):
    writer = KillInCheckpointWrite(at_save=2)
    path = tmp_path / "checkpoints" / "last.ckpt"
    writer.save_checkpoint({"step": torch.tensor(1)}, path)
    first = path.read_bytes()
    second = {"step": torch.tensor(2), "weights": torch.arange(1000.0)}
    with pytest.raises(Killed):
        writer.save_checkpoint(second, path)
    assert path.read_bytes() == first  # never renamed over the last good checkpoint
    [tmp] = path.parent.glob(".last.ckpt.tmp-*")
    whole = io_bytes(second)
    assert tmp.read_bytes() == whole[: len(whole) // 2]  # the first half of what the save would have written
    with pytest.raises(Exception):  # noqa: B017  (torch raises several kinds on a truncated file)
        torch.load(tmp, weights_only=True)


def test_the_chosen_replay_append_writes_the_steps_fields_and_half_its_frame_but_not_the_length(tmp_path):
    replay = EpisodeReplay(tmp_path)
    KillInReplayAppend(at_step=3).on_train_start(SimpleNamespace(datamodule=SimpleNamespace(replay=replay)), None)
    replay.start_episode(frame(0))
    replay.add_step(1, 0.0, False, False, frame(0, 1))
    replay.add_step(2, 0.0, False, False, frame(0, 2))
    with pytest.raises(Killed):
        replay.add_step(0, 1.0, False, False, frame(0, 3))
    assert replay.n_steps == 2  # the length was not advanced
    assert int(replay.steps["reward"].read(slice(2, 3))[0]) == 1  # the step's fields were written
    written = replay.frames.read(slice(3, 4))[0].reshape(-1)  # (64 * 64 * 3,)
    half = written.size // 2
    assert np.array_equal(written[:half], frame(0, 3).reshape(-1)[:half]) and (written[half:] == 255).all()
