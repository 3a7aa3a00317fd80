"""Every example command of README.md and docs/*.md runs as documented, with the shipped configs at tiny sizes
(tools/docs/check_commands.py), or is skipped there for a stated reason.

The commands run in subprocesses, each in its own scratch directory, a group at a time (fits, then what reads their
runs, the reports, the sweeps); the tiny fits that make the run directories later commands read are made once per
config and copied. The whole file takes a few minutes on 2 cores, most of it in the `jedi fit`s.
"""

from __future__ import annotations

import json
import os
from pathlib import Path

import pytest
import torch

from tools.docs import check_commands as dc

COMMANDS = dc.unique(dc.extract())
# The commands neither skipped nor of an unknown kind: known from their text alone, so that collecting this file
# parses no config (test_every_documented_command_is_run_or_skipped_with_a_reason plans each of them).
RUN = [t for t in COMMANDS if dc.skip_reason(t) is None and dc.handler(t) is not None]
GROUPS = ("jedi fit", "jedi evaluate", "jedi dream", "python -m tools.", "jedi report", "jedi ablate")
JOBS = min(2, len(os.sched_getaffinity(0)))


def group(text: str) -> str:
    command = dc.environment(text)[1]  # after a leading `OMP_NUM_THREADS=1 `
    return next(g for g in GROUPS if command.startswith(g))


def test_every_documented_command_is_run_or_skipped_with_a_reason():
    statuses = {text: dc.classify(text) for text in COMMANDS}
    assert [t for t, s in statuses.items() if s.startswith("unhandled")] == []
    assert RUN == [t for t, s in statuses.items() if s == "run"]
    assert all(s == "run" or (s.startswith("skip: ") and len(s) > 20) for s in statuses.values())
    assert {group(t) for t in RUN} == set(GROUPS)  # every kind of command is run, not only listed
    # the docs' multi-line commands are joined, their comments stripped
    assert ("jedi ablate --launcher slurm --partition gpu --cells-per-gpu 4 --cpus-per-cell 4 --mem 24G "
            "--variants jedi,decoder --games all --seeds 1-5 --out /shared/ablate") in COMMANDS
    assert "jedi dream runs/Catch-seed1 --ckpt epoch0010 --actions real" in RUN
    assert sum(len(sources) for sources in COMMANDS.values()) == len(dc.extract())


def test_extraction_reads_bash_blocks_only_joins_continuations_and_strips_comments(tmp_path):
    (tmp_path / "docs").mkdir()
    (tmp_path / "README.md").write_text("text `jedi fit --inline`\n```bash\njedi fit --config a.yaml \\\n"
                                        "    --seed_everything 2   # a comment\n# a comment line\n\n"
                                        "jedi report --baselines\n```\n```\njedi fit --output-block\n```\n")
    (tmp_path / "docs" / "x.md").write_text("```python\nimport jedi\n```\n```bash\npython -m tools.analysis.open_loop RUN\n```\n")
    assert dc.extract(tmp_path) == [dc.DocCommand("jedi fit --config a.yaml --seed_everything 2", "README.md:3"),
                                    dc.DocCommand("jedi report --baselines", "README.md:7"),
                                    dc.DocCommand("python -m tools.analysis.open_loop RUN", "docs/x.md:5")]


def test_a_command_of_a_kind_no_handler_knows_is_flagged_not_skipped():
    assert dc.classify("jedi frobnicate --all").startswith("unhandled")
    assert dc.classify("make everything").startswith("unhandled")
    assert dc.classify("jedi dream runs/Unknown/run").startswith("unhandled")  # no documented fit writes it
    assert dc.classify("python -m tools.analysis.open_loop RUN").startswith("unhandled")  # a placeholder, not a run
    assert dc.classify("jedi ablate --launcher ray --address auto --variants jedi").startswith("skip: ")


def test_a_tool_reads_the_tiny_run_s_last_checkpoint_for_the_one_it_names(tmp_path):
    plan = dc.plan("python -m tools.analysis.policy_push runs/Boxing-seed1 --ckpt epoch0030 --updates 40", tmp_path)
    assert plan.argv[2:] == ["tools.analysis.policy_push", "runs/Boxing-seed1", "--ckpt", "last", "--updates", "40"]
    assert [f.dest for f in plan.fixtures] == ["runs/Boxing-seed1"]


def test_a_fit_gets_the_tiny_sizes_after_the_docs_configs_and_keeps_the_docs_flags(tmp_path):
    plan = dc.plan("jedi fit --config configs/jedi.yaml --config configs/ablations/pixel_diffusion.yaml "
                   "--data.game Pong --seed_everything 2", tmp_path)
    tiny = tmp_path / "tiny_atari_pixel.yaml"
    assert plan.argv[3:] == ["fit", "--config", "configs/jedi.yaml", "--config", "configs/ablations/pixel_diffusion.yaml",
                             "--config", str(tiny), "--data.game", "Pong", "--seed_everything", "2"]
    values = dc.yaml.safe_load(tiny.read_text())
    assert "seed_everything" not in values and "game" not in values["data"]  # the doc's flags and configs choose them
    assert "class_path" not in values["model"]["dynamics"] and values["model"]["dynamics"]["init_args"]["channels"] == [8] * 4
    assert "runs/Pong-seed2/scores.json" in plan.outputs
    catch = dc.plan("jedi fit --config configs/catch.yaml", tmp_path)
    assert "runs/Catch-seed1/checkpoints/epoch0010.ckpt" in catch.outputs  # catch.yaml: one every 5 epochs, kept
    assert "periodic_checkpoint" not in dc.yaml.safe_load((tmp_path / "tiny_catch.yaml").read_text())


@pytest.fixture(scope="module")
def runner(tmp_path_factory):
    """One runner for the whole file: the tiny runs the fits make serve the later groups."""
    return dc.Runner(tmp_path_factory.mktemp("doc-commands"))


@pytest.fixture(scope="module")
def results(runner):
    """The results of each group, run on first use, `JOBS` commands at a time (a group's commands share fixtures)."""
    done: dict[str, dc.Result] = {}

    def of(text: str) -> dc.Result:
        if text not in done:
            done.update(runner.run_all({t: COMMANDS[t] for t in RUN if group(t) == group(text)}, JOBS))
        return done[text]

    return of


def run_path(result: dc.Result, path: str) -> Path:
    return Path(result.directory) / path


@pytest.mark.integration
@pytest.mark.parametrize("text", RUN)
def test_the_documented_command_runs_and_writes_its_files(results, text):
    result = results(text)
    assert result.ok, f"{text}\n  as run: {result.as_run}\n  {result.status}"
    check = CHECKS.get(text)
    if check is not None:
        check(result)


def check_fit(result: dc.Result) -> None:
    """scores.json names the documented game, seed and method; the run trained its epochs (the tiny config's, or the
    documented `--trainer.max_epochs`)."""
    words = dc.environment(result.text)[1].split()
    run = dc.run_dir(words[2:])
    scores = json.loads(run_path(result, f"{run}/scores.json").read_text())
    config = dc.resolved(tuple(words[2:]))
    assert (scores["game"], scores["seed"]) == (config["data"]["game"], config["seed_everything"])
    assert scores["method"] == (config["model"]["method"] or "JEDI")
    last = torch.load(run_path(result, f"{run}/checkpoints/last.ckpt"), weights_only=True)
    documented = dc.options(words[2:]).get("--trainer.max_epochs")
    assert last["epoch"] == (int(documented[0]) - 1 if documented else 9 if scores["game"] == "Catch" else 1)


def check_resume(result: dc.Result) -> None:
    """The run stopped after its first epoch and went on to the tiny config's second."""
    last = torch.load(run_path(result, "runs/Breakout-seed1/checkpoints/last.ckpt"), weights_only=True)
    assert last["epoch"] == 1 and (run_path(result, "runs/Breakout-seed1/scores.json")).is_file()


def check_evaluate(run: str) -> None:
    def check(result: dc.Result) -> None:
        scores = json.loads(run_path(result, f"{run}/scores_last.json").read_text())
        fit = json.loads(run_path(result, f"{run}/scores.json").read_text())
        assert len(scores["episode_returns"]) == 1 and "train_s" not in scores and "train_s" in fit
    return check


def check_dream(run: str, ckpt: str, actions: str, horizon: int = 15) -> None:
    def check(result: dc.Result) -> None:
        numbers = json.loads(run_path(result, f"{run}/dream/dream_{ckpt}.json").read_text())
        assert numbers["checkpoint"] == f"{run}/checkpoints/{ckpt}.ckpt" and numbers["actions"] == actions
        assert numbers["horizon"] == horizon and len(numbers["latent_error"]) == horizon
        events = list(run_path(result, f"{run}/tensorboard").glob("events.out.tfevents.*"))
        assert len(events) == (2 if "--tensorboard" in result.text else 1)  # the fit's, and the dream's
    return check


def check_report(methods: set[str], path: str | None = "report.json") -> None:
    def check(result: dc.Result) -> None:
        if path is not None:
            report = json.loads(run_path(result, path).read_text())
            assert methods <= report["methods"].keys(), sorted(report["methods"])
    return check


def check_grid(result: dc.Result) -> None:
    """Each cell ran one seed and wrote its variant's method."""
    method = {"jedi": "JEDI", "pixel_diffusion": "PixelDiffusion", "decoder": "JEDI-decoder"}
    for variant, name in method.items():
        for game in ("Breakout", "BankHeist"):
            scores = json.loads(run_path(result, f"runs/ablate/{variant}/{game}-seed1/scores.json").read_text())
            assert (scores["method"], scores["game"], scores["seed"]) == (name, game, 1)
    assert not run_path(result, "runs/ablate/jedi/Breakout-seed2").exists()


CHECKS = {t: check_fit for t in RUN if group(t) == "jedi fit" and "--ckpt_path" not in t} | {
    "jedi fit --config configs/jedi.yaml --ckpt_path last": check_resume,
    "jedi evaluate --config runs/Pong-seed2/config.yaml --ckpt_path last --episodes 100 --record 4":
        check_evaluate("runs/Pong-seed2"),
    "jedi evaluate --config runs/Breakout-seed1/config.yaml --ckpt_path last --episodes 100 --record 4":
        check_evaluate("runs/Breakout-seed1"),
    "jedi dream runs/Catch-seed1": check_dream("runs/Catch-seed1", "last", "policy"),
    "jedi dream runs/Catch-seed1 --actions 0,2,2,1 --horizon 30": check_dream("runs/Catch-seed1", "last", "0,2,2,1", 30),
    "jedi dream runs/Catch-seed1 --ckpt epoch0010 --actions real": check_dream("runs/Catch-seed1", "epoch0010", "real"),
    "jedi dream runs/Catch-seed1 --actions real --ckpt epoch0010 --tensorboard":
        check_dream("runs/Catch-seed1", "epoch0010", "real"),
    "jedi dream runs/Catch-seed1 --tensorboard": check_dream("runs/Catch-seed1", "last", "policy"),
    "jedi report --scores my_runs.csv --runs runs/ --json report.json --markdown report.md --plots figures/":
        check_report({"mine", "JEDI"}),
    "jedi ablate --variants jedi,mse --games all --seeds 1-5 --report": check_report({"JEDI"}, "runs/ablate/report.json"),
    "jedi ablate --variants jedi,pixel_diffusion,decoder --games Breakout,BankHeist --seeds 1-5": check_grid,
}


def test_every_extra_check_names_a_documented_command():
    assert set(CHECKS) <= set(RUN), sorted(set(CHECKS) - set(RUN))


@pytest.mark.parametrize(("text", "why"), [
    ("jedi report --baselines --no-such-flag", "exit 2"),  # a wrong flag
    ("jedi dream runs/Catch-seed1 --ckpt epoch0011", "exit 2"),  # a checkpoint name configs/catch.yaml never writes
])
@pytest.mark.integration
def test_a_command_that_does_not_run_as_written_fails(runner, results, text, why):
    results("jedi dream runs/Catch-seed1")  # its Catch run, made once for the dream group
    result = runner.run(text)
    assert result.status.startswith(f"failed: {why}"), result.status
