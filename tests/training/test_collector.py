"""EnvCollector in real Lightning runs on Catch: DIAMOND's first epoch, the exact budget, kill and resume."""

import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
import torch

from jedi.datamodules.replay import EpisodeReplay
from jedi.run.checkpoints import CheckpointWriteError, load_checkpoint_file

from .collect_run import BUDGET, build

SCRIPT = Path(__file__).with_name("collect_run.py")


def collected_per_epoch(root: Path) -> list[int]:
    """Env steps after each epoch, from the per-epoch checkpoints."""
    steps = []
    for ckpt in sorted((root / "checkpoints").glob("epoch=*.ckpt"), key=lambda p: int(p.stem.split("=")[1].split("-")[0])):
        state = load_checkpoint_file(ckpt)
        steps.append(next(v for k, v in state["callbacks"].items() if k.startswith("EnvCollector"))["env_steps"])
    return steps


def test_first_epoch_rule_then_fixed_steps_until_the_exact_budget(tmp_path):
    trainer, module, dm = build(str(tmp_path), max_epochs=7)
    trainer.fit(module, datamodule=dm)
    per_epoch = collected_per_epoch(tmp_path)
    # Catch pays +-1 every 9 steps: 10 non-zero rewards need 90 steps > the 80 cap, so the first epoch stops at 80
    assert per_epoch == [80, 100, 120, 130, 130, 130, 130]
    assert dm.replay.n_steps == BUDGET
    # every step's data is real Catch data: an episode is 9 steps, rewards only at its end
    ep = dm.replay.episode(0)
    assert len(ep["action"]) == 9 and ep["terminated"][-1] and np.count_nonzero(ep["reward"]) == 1
    assert module.seen == {"dynamics": 3 + 6 * 2, "reward_end": 3 + 6 * 2}  # first epoch 3, then 2 per epoch


def test_checkpoints_hold_no_frames_and_load_weights_only(tmp_path):
    trainer, module, dm = build(str(tmp_path), max_epochs=2)
    trainer.fit(module, datamodule=dm)
    ckpt = tmp_path / "checkpoints" / "last.ckpt"
    assert ckpt.stat().st_size < 100_000  # 100 steps of 64x64x3 frames would be 1.2 MB
    state = torch.load(ckpt, weights_only=True)
    assert state["OnlineReplayDataModule"]["replay"]["n_steps"] == 100


def run_script(root: Path, max_epochs: int, *args: str) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, str(SCRIPT), str(root), str(max_epochs), *args], capture_output=True,
                          text=True, timeout=300, cwd=SCRIPT.parents[2])


@pytest.mark.integration
@pytest.mark.parametrize("policy", [[], ["--stateful-policy"]], ids=["random", "stateful_policy"])
def test_kill_and_resume_keeps_the_exact_budget(tmp_path, policy):
    """With a module policy, it acted in epoch 1 and its seed and state must survive the kill to act the same in 2."""
    uninterrupted = tmp_path / "uninterrupted"
    assert run_script(uninterrupted, 6, *policy).returncode == 0
    killed = tmp_path / "killed"
    r = run_script(killed, 6, "--kill-at", "2", *policy)
    assert r.returncode == -9  # SIGKILL at the start of epoch 2: epochs 0 and 1 were checkpointed
    before = load_checkpoint_file(killed / "checkpoints" / "last.ckpt")
    assert before["epoch"] == 1
    r = run_script(killed, 6, "--resume", *policy)
    assert r.returncode == 0, r.stderr
    assert "env_steps=130 replay_steps=130" in r.stdout
    assert collected_per_epoch(killed) == collected_per_epoch(uninterrupted) == [80, 100, 120, 130, 130, 130]
    # the resumed run continued the open episode and the RNG exactly: the same data as without the kill
    replays = []
    for root in (uninterrupted, killed):
        replay = EpisodeReplay(root / "replay")
        replay.load_state_dict(load_checkpoint_file(root / "checkpoints" / "last.ckpt")["OnlineReplayDataModule"]["replay"])
        replays.append(replay)
    np.testing.assert_array_equal(replays[0].lengths, replays[1].lengths)
    for k in range(replays[0].n_episodes):
        for name, value in replays[0].episode(k).items():
            np.testing.assert_array_equal(value, replays[1].episode(k)[name], err_msg=f"episode {k} {name}")


def test_a_crash_while_saving_leaves_the_previous_pair_usable(tmp_path, monkeypatch):
    trainer, module, dm = build(str(tmp_path), max_epochs=2)
    trainer.fit(module, datamodule=dm)
    last = tmp_path / "checkpoints" / "last.ckpt"
    good = last.read_bytes()

    def crash(obj, f, *args, **kwargs):
        f.write(b"partial")  # the start of a checkpoint, then the process dies
        raise OSError("killed while saving")

    trainer, module, dm = build(str(tmp_path), max_epochs=3)
    monkeypatch.setattr(torch, "save", crash)
    with pytest.raises(CheckpointWriteError, match=r"\.ckpt: cannot write the checkpoint \(killed while saving\)"):
        trainer.fit(module, datamodule=dm, ckpt_path=str(last))  # collects epoch 2, crashes saving it
    monkeypatch.undo()
    assert last.read_bytes() == good  # the previous checkpoint is untouched ...
    assert not list(last.parent.glob(".*tmp*"))  # ... and no temp file is left behind
    trainer, module, dm = build(str(tmp_path), max_epochs=3)
    trainer.fit(module, datamodule=dm, ckpt_path=str(last))  # ... and its replay still matches it
    assert dm.replay.n_steps == 120


def collect_steps(collector, replay_dir: Path, steps: int) -> EpisodeReplay:
    """`steps` env steps of random actions (policy seed 0) into a new replay."""
    from jedi.envs.policy import RandomPolicy

    replay = EpisodeReplay(replay_dir, (32, 32, 3))
    collector._collect(replay, RandomPolicy(3, seed=0), 0.0, lambda steps_, _: steps_ >= steps, [], [])
    return replay


def test_a_checkpoint_between_episodes_keeps_the_envs_rng(tmp_path):
    """Saved right after an episode ended (no episode open), the env's RNG still decides every later reset: a
    resumed collector's episodes start where the uninterrupted one's do (Catch's ball column is drawn at reset)."""
    from jedi.training.collector import EnvCollector

    def collector() -> EnvCollector:
        made = EnvCollector(game="Catch", env_kwargs={"size": 32}, budget=1000, seed=7)
        made._ensure_env()
        return made

    first = collector()
    collect_steps(first, tmp_path / "first", 9)  # one whole Catch episode (9 steps): none open at the save
    assert first._obs is None
    resumed = collector()
    resumed.load_state_dict(first.state_dict())
    went_on, after_resume = collect_steps(first, tmp_path / "a", 45), collect_steps(resumed, tmp_path / "b", 45)
    columns = [went_on.episode(k)["obs"][0].argmax() for k in range(5)]  # where each episode's ball starts
    assert len(set(columns)) > 1  # (the check below means something: the columns vary)
    assert np.array_equal(went_on.frames.read(slice(0, 50)), after_resume.frames.read(slice(0, 50)))
