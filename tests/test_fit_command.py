"""`jedi fit` and `jedi evaluate` run as a user runs them: real ALE Breakout with configs/debug.yaml, in subprocesses."""

from __future__ import annotations

import csv
import json
import os
import re
import signal

import pytest
import torch
import yaml

from jedi.scoring.hns import hns
from jedi.scoring.io import read_run_dirs
from tests.helpers import DEBUG, HELP_LINE, PARSE_ERRORS, ROOT, hold_in_subprocess, jedi, replay_steps

PROGRESS = re.compile(r"^epoch (\d+)/2 \| env ([\d,]+)/400 \|.* ETA", re.MULTILINE)


def test_a_debug_run_leaves_everything_in_its_run_directory(debug_run):
    run, done = debug_run
    for name in ("config.yaml", "checkpoints/last.ckpt", "replay/frames.u8", "scores.json", "csv/metrics.csv"):
        assert (run / name).is_file(), name
    assert any((run / "tensorboard").glob("events.out.tfevents.*"))
    with (run / "csv" / "metrics.csv").open() as f:
        columns = set(next(csv.reader(f)))
    for column in ("dynamics/loss", "reward_end/loss", "actor_critic/loss", "actor_critic/entropy",
                   "actor_critic/imagined_reward", "env/return", "env/steps", "env/collect_s", "time/epoch_s",
                   "lr/dynamics", "lr/reward_end", "lr/actor_critic", "eval/final_return_mean"):
        assert column in columns, column
    scores = json.loads((run / "scores.json").read_text())
    assert scores["method"] == "JEDI" and scores["game"] == "Breakout" and len(scores["episode_returns"]) == 2
    assert scores["env_steps"] == replay_steps(run)
    [record] = read_run_dirs([run])  # `jedi report --runs` reads it: this run, its HNS from the evaluation's mean
    assert (record.method, record.game, record.seed) == ("JEDI", "Breakout", "0")
    assert record.hns == pytest.approx(hns("Breakout", scores["mean_return"]))
    epochs = [(int(e), int(steps.replace(",", ""))) for e, steps in PROGRESS.findall(done.stdout)]  # a line per epoch
    assert [e for e, _ in epochs] == [1, 2]
    first, second = (steps for _, steps in epochs)
    assert 200 <= first <= 300 and second == first + 50 == replay_steps(run)  # debug.yaml's collector


def test_the_checkpoint_loads_with_weights_only_and_rebuilds_the_agent_bit_identically(debug_run):
    run, _ = debug_run
    from jedi.agent.agent import Agent

    checkpoint = torch.load(run / "checkpoints" / "last.ckpt", weights_only=True)
    agent = Agent.load_from_checkpoint(run / "checkpoints" / "last.ckpt", weights_only=True)
    assert agent.num_actions == 4 and type(agent.world_model.dynamics).__name__ == "LatentDiffusion"
    recorded = json.loads(json.dumps(agent.world_model.dynamics.config()["init_args"]))  # tuples as lists
    trained = yaml.safe_load((run / "config.yaml").read_text())["model"]["dynamics"]["init_args"]
    assert {key: recorded[key] for key in trained} == trained  # the architecture the run trained, not the defaults
    assert recorded["channels"] == [32] and recorded["cond_dim"] == 64  # debug.yaml's
    saved = checkpoint["imagination"]  # the imagination stream goes on after a resume
    assert saved["batch_size"] == 4 and saved["state"]["z"].shape == (4, 4, 16, 8, 8)
    restored = agent.actor_critic.stream.state
    assert all(torch.equal(restored[k], saved["state"][k]) for k in ("z", "a", "length"))
    assert all(torch.equal(h, g) for h, g in zip(restored["ac"], saved["state"]["ac"], strict=True))


@pytest.mark.integration
def test_a_killed_run_resumed_from_last_collects_exactly_as_many_steps(debug_run, tmp_path):
    run, _ = debug_run
    killed = tmp_path / "killed"
    done = jedi("fit", "--config", str(DEBUG), "--config", str(ROOT / "tests" / "kill_at.yaml"),
                "--trainer.default_root_dir", str(killed), check=False)
    assert done.returncode == -signal.SIGKILL
    assert not (killed / "scores.json").exists()
    partial = replay_steps(killed)
    assert 0 < partial < replay_steps(run)
    jedi("fit", "--config", str(DEBUG), "--trainer.default_root_dir", str(killed), "--ckpt_path", "last")
    assert replay_steps(killed) == replay_steps(run)
    assert json.loads((killed / "scores.json").read_text())["env_steps"] == replay_steps(run)


def test_evaluate_writes_scores_and_gifs_from_the_runs_config(debug_run, tmp_path):
    run, _ = debug_run
    out = tmp_path / "eval.json"
    jedi("evaluate", "--config", str(run / "config.yaml"), "--ckpt_path", "last", "--episodes", "3", "--num_envs", "2",
         "--record", "1", "--output", str(out))
    scores = json.loads(out.read_text())
    assert len(scores["episode_returns"]) == 3 and scores["env_steps"] == replay_steps(run)
    from PIL import Image

    gif = Image.open(run / "episodes" / "episode_000.gif")  # (GIF encoders merge repeated frames: no exact count)
    assert gif.size == (256, 256) and 1 < gif.n_frames <= scores["episode_lengths"][0] + 1
    assert not (run / "episodes" / "episode_001.gif").exists()


@pytest.mark.parametrize(("args", "message"), [
    (("--data.game", "Breakot"), "did you mean 'Breakout'"),
    (("--data.phases", '{"dynamics": {}, "reward_end": {}, "actor_critc": {}}'), "did you mean 'actor_critic'"),
    (("--model.no_such_key", "1"), "no_such_key"),
    (("--ckpt_path", "{corrupt}"), "not a readable checkpoint"),
    (("--ckpt_path", "{missing}"), "no such checkpoint file"),
    (("--trainer.devices", "2"), "--trainer.devices 2: a run trains on one device"),
    (("--trainer.devices", "[0, 1]"), "--trainer.devices [0, 1]: a run trains on one device"),
    (("--trainer.devices", "auto"), "--trainer.devices auto: a run trains on one device"),
    (("--trainer.strategy", "ddp"), "--trainer.strategy ddp: a run trains on one device"),
    (("--trainer.num_nodes", "2"), "--trainer.num_nodes 2: a run trains on one device"),
])
def test_bad_input_is_a_one_line_error_and_exit_status_2(args, message, tmp_path, jedi_main):
    corrupt = tmp_path / "corrupt.ckpt"
    corrupt.write_bytes(b"not a checkpoint")
    args = tuple(a.replace("{corrupt}", str(corrupt)).replace("{missing}", str(tmp_path / "missing.ckpt")) for a in args)
    done = jedi_main("fit", "--config", str(DEBUG), "--trainer.default_root_dir", str(tmp_path / "run"), *args)
    assert done.returncode == 2
    lines = done.stderr.strip().splitlines()
    assert lines[0].startswith("jedi fit: error: ") and message in lines[0], lines
    assert lines[1:] == ([HELP_LINE] if message in PARSE_ERRORS else []), lines  # a parse error adds the --help line
    assert not (tmp_path / "run").exists()  # refused before the run directory is created


def test_the_refusal_and_its_status_reach_the_shell_through_python_m_jedi(tmp_path):
    """The cases above run through `main` in this process; this one as a user runs the command."""
    done = jedi("fit", "--config", str(DEBUG), "--trainer.default_root_dir", str(tmp_path / "run"), "--data.game", "Breakot",
                check=False)
    assert done.returncode == 2 and "Traceback" not in done.stderr
    assert done.stderr.strip().splitlines()[0].startswith("jedi fit: error: ") and "did you mean 'Breakout'" in done.stderr
    assert not (tmp_path / "run").exists()


def test_a_second_fit_on_a_running_runs_directory_is_refused_and_touches_nothing(tmp_path, jedi_main):
    run = tmp_path / "run"
    holder = hold_in_subprocess(run)
    try:
        done = jedi_main("fit", "--config", str(DEBUG), "--trainer.default_root_dir", str(run))
    finally:
        holder.kill()
        holder.wait()
    assert done.returncode == 2 and "Traceback" not in done.stderr
    assert f"another jedi fit (pid {holder.pid}) is running in {run}" in done.stderr
    assert sorted(p.name for p in run.iterdir()) == [".lock"]  # no config.yaml, checkpoints or replay written


@pytest.mark.parametrize(("given", "expected"), [("1", 1), ("3", 3), (None, None), ("0", None), ("two", None)])
def test_fit_takes_omp_num_threads_when_it_is_a_positive_integer_else_every_core_it_may_use(monkeypatch, given, expected):
    from jedi.run.resources import cpu_threads

    monkeypatch.delenv("OMP_NUM_THREADS", raising=False)
    if given is not None:
        monkeypatch.setenv("OMP_NUM_THREADS", given)
    assert cpu_threads() == (expected or len(os.sched_getaffinity(0)))
