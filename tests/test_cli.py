"""The `jedi fit` / `jedi evaluate` command line: one-line parse errors, no abbreviations, --print_config, --help.

Every test here parses configs in this process and builds at most tiny models: none trains. The error cases also
pass `--print_config`, so that a parser that wrongly accepted them would print and exit rather than train.
"""

from __future__ import annotations

import ast
import logging
import warnings
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path

import pytest
import yaml

from jedi.cli.fit import make_cli
from jedi.cli.parse_errors import error_line
from jedi.cli.print_config import split_print_config
from jedi.cli.quiet import LITLOGGER_TIP, quiet_lightning
from jedi.cli.run_config import portable, resolve_run_config
from tests.helpers import DEBUG, ROOT


@contextmanager
def lightning_log() -> Iterator[list[str]]:
    """The messages Lightning's `rank_zero_info` logs within (Lightning's logger may not propagate to caplog's)."""
    from lightning.pytorch.utilities.rank_zero import rank_zero_module

    messages: list[str] = []
    handler = logging.Handler(logging.INFO)
    handler.emit = lambda record: messages.append(record.getMessage())
    rank_zero_module.log.addHandler(handler)
    try:
        yield messages
    finally:
        rank_zero_module.log.removeHandler(handler)


@pytest.mark.parametrize(("args", "line"), [
    (("--trainer.max_epoch", "10"), "unknown key 'trainer.max_epoch' (did you mean 'trainer.max_epochs'?)"),
    (("--trainer.max_epoch=10",), "unknown key 'trainer.max_epoch' (did you mean 'trainer.max_epochs'?)"),
    (("--config", "{yaml}"), "unknown key 'trainer.max_epochz' (did you mean 'trainer.max_epochs'?)"),
    (("--model.dynamics.init_args.chanels", "[8]"), "unknown key 'chanels' in 'model.dynamics' (did you mean 'channels'?)"),
    (("--collector.epsilon", "abc"), "invalid value for 'collector.epsilon': Expected a <class 'float'>. Got value: abc"),
    (("--trainer.max_epochs", "abc"), "invalid value for 'trainer.max_epochs': Expected a <class 'int'>. Got value: abc"),
    (("--data.game", "Breakot"), "invalid value for 'data.game': unknown game 'Breakot'; did you mean 'Breakout'?"),
    (("--print_config=bogus",), "invalid flag 'bogus' for --print_config"),
])
def test_a_parse_error_is_one_line_and_a_hint_exit_2_and_writes_nothing(args, line, tmp_path, jedi_main):
    bad = tmp_path / "bad.yaml"
    bad.write_text("trainer:\n  max_epochz: 3\n")
    run = tmp_path / "run"
    args = tuple(a.replace("{yaml}", str(bad)) for a in args)
    status, out, err = jedi_main("fit", "--config", str(DEBUG), "--trainer.default_root_dir", str(run), *args,
                                "--print_config")
    assert status == 2 and out == ""
    first, hint = err.splitlines()  # exactly two lines
    assert first.startswith(f"jedi fit: error: {line}")
    assert hint == "jedi fit --help lists every key"
    assert not run.exists()


@pytest.mark.parametrize(("args", "line"), [
    (("--model.actor_critic.policy_steps", "0"), "invalid value: actor_critic.policy_steps must be >= 1 or null, got 0"),
    (("--model.reward_end.balance", "-1"), "invalid value: model.reward_end.balance is an exponent >= 0, got -1.0"),
])
def test_a_value_a_config_class_refuses_is_one_line_and_a_hint_exit_2(args, line, tmp_path, jedi_main):
    status, out, err = jedi_main("fit", "--config", str(DEBUG), "--trainer.default_root_dir", str(tmp_path / "run"), *args)
    assert status == 2
    first, hint = err.strip().splitlines()[-2:]
    assert first == f"jedi fit: error: {line}" and hint == "jedi fit --help lists every key"
    assert "Traceback" not in err


def test_options_are_never_abbreviated(tmp_path, jedi_main):
    """`--episode` would have been taken as `--episodes` (argparse's allow_abbrev)."""
    status, out, err = jedi_main("evaluate", "--config", str(DEBUG), "--trainer.default_root_dir", str(tmp_path),
                                "--episode", "3", "--print_config")
    assert status == 2 and out == ""
    assert err.startswith("jedi evaluate: error: unknown key 'episode' (did you mean 'episodes'?)\n")


def test_an_unknown_key_with_nothing_close_gets_no_suggestion():
    assert error_line("unrecognized arguments: --zzz 1", ["trainer.max_epochs"]) == "unknown key 'zzz'"
    assert error_line("unrecognized arguments: stray", ["trainer.max_epochs"]) == "unrecognized arguments: stray"


def test_print_config_flags_are_split_off_and_checked():
    assert split_print_config(["fit", "--print_config", "--a", "1"]) == (["fit", "--a", "1"], {})
    assert split_print_config(["fit", "--print_config=skip_default,comments"]) == (
        ["fit"], {"skip_default": True, "with_comments": True})
    assert split_print_config(["fit", "--a", "1"]) == (["fit", "--a", "1"], None)


@pytest.fixture()
def printed(tmp_path, monkeypatch, jedi_main) -> dict:
    """`jedi fit --print_config` for Pong, seed 7 and no run directory given, run in an empty directory."""
    monkeypatch.chdir(tmp_path)
    status, out, _ = jedi_main("fit", "--config", str(DEBUG), "--data.game", "Pong", "--seed_everything", "7",
                              "--trainer.default_root_dir", "null", "--print_config")
    assert status == 0
    return yaml.safe_load(out)


def test_print_config_shows_the_run_directory_and_what_lives_in_it_and_creates_nothing(printed, tmp_path):
    run = "runs/Pong-seed7"
    trainer = printed["trainer"]
    assert trainer["default_root_dir"] == run
    assert printed["checkpoint"]["dirpath"] == printed["periodic_checkpoint"]["dirpath"] == f"{run}/checkpoints"
    assert printed["data"]["replay_dir"] == f"{run}/replay"
    assert [(lg["class_path"].rsplit(".", 1)[1], lg["init_args"]) for lg in trainer["logger"]] == [
        ("TensorBoardLogger", {"save_dir": run, "name": "tensorboard", "version": ""}),
        ("ResumableCSVLogger", {"save_dir": run, "name": "csv", "version": ""})]
    assert [p["class_path"] for p in trainer["plugins"]] == ["jedi.run.checkpoints.AtomicCheckpointIO"]
    assert trainer["reload_dataloaders_every_n_epochs"] == 1
    assert list(tmp_path.iterdir()) == []  # no run directory, no lock


def test_print_config_is_what_the_run_uses(printed, tmp_path):
    """The same arguments, the classes built (nothing run): the Trainer, loggers and replay use the printed values."""
    with lightning_log() as logged:
        cli = make_cli(["--config", str(DEBUG), "--data.game", "Pong", "--seed_everything", "7",
                        "--trainer.default_root_dir", "null"], run=False)
    trainer = cli.trainer
    assert trainer.default_root_dir == printed["trainer"]["default_root_dir"]
    assert [(type(lg).__name__, lg.log_dir) for lg in trainer.loggers] == [
        ("TensorBoardLogger", "runs/Pong-seed7/tensorboard/"), ("ResumableCSVLogger", "runs/Pong-seed7/csv/")]
    assert type(trainer.strategy.checkpoint_io).__name__ == "AtomicCheckpointIO"
    assert Path(trainer.checkpoint_callback.dirpath) == (tmp_path / printed["checkpoint"]["dirpath"]).resolve()  # made absolute
    assert cli.datamodule.replay_dir == printed["data"]["replay_dir"]
    assert trainer.reload_dataloaders_every_n_epochs == 1
    assert logged and not any(m.startswith(LITLOGGER_TIP) for m in logged)  # built within quiet_lightning
    assert list(tmp_path.iterdir()) == []


def test_help_describes_the_projects_keys(jedi_main):
    status, out, _ = jedi_main("fit", "--help")
    assert status == 0 and out.startswith("usage: jedi [options] fit")
    text = " ".join(out.split())  # help lines wrap with the terminal's width
    for key, help_text in [
        ("--collector.epsilon EPSILON", "probability of a uniformly random action instead of the policy's"),
        ("--data.phases PHASES", "per training phase (`dynamics`, `reward_end`, `actor_critic`, trained in this order)"),
        ("--model.method METHOD", "the name of the run in scores.json"),
        ("--diagnostics.segments SEGMENTS", "real replay segments imagined open loop per measurement"),
        ("--evaluation.episodes EPISODES", "test episodes at the end of the fit"),
        ("--progress.every_n_epochs EVERY_N_EPOCHS", "print the summary line at the end of every this-many epochs"),
    ]:
        assert f"{key} {help_text}" in text, key


def test_quiet_lightning_drops_the_litlogger_tip_that_every_trainer_logs():
    from lightning.pytorch import Trainer

    options = {"accelerator": "cpu", "devices": 1, "logger": False, "enable_checkpointing": False,
               "enable_progress_bar": False, "enable_model_summary": False}
    with lightning_log() as logged:
        Trainer(**options)
    assert any(m.startswith(LITLOGGER_TIP) for m in logged)  # the path this test covers still logs it
    with lightning_log() as logged, quiet_lightning():
        Trainer(**options)
    assert not any(m.startswith(LITLOGGER_TIP) for m in logged)
    assert any(m.startswith("GPU available") for m in logged)  # only the tip is dropped


def test_quiet_lightning_drops_lightnings_pytree_and_iterable_dataset_warnings():
    import torch
    from lightning.pytorch.utilities.combined_loader import CombinedLoader
    from lightning.pytorch.utilities.data import has_len_all_ranks
    from torch.utils.data import DataLoader, IterableDataset

    class Sized(IterableDataset):
        def __iter__(self):
            return iter(range(3))

        def __len__(self) -> int:
            return 3

    class Strategy:
        root_device = torch.device("cpu")

        def reduce(self, tensor, reduce_op):
            return tensor

    def lightning_warnings() -> list[str]:
        with warnings.catch_warnings(record=True) as caught:
            warnings.simplefilter("always")
            CombinedLoader(DataLoader(range(3)))  # what every fit does with the train loader
            has_len_all_ranks(DataLoader(Sized(), batch_size=None), Strategy())
            with quiet_lightning():
                CombinedLoader(DataLoader(range(3)))
                has_len_all_ranks(DataLoader(Sized(), batch_size=None), Strategy())
                warnings.warn("any other warning", UserWarning, stacklevel=1)
        return [str(w.message) for w in caught]

    shown = lightning_warnings()
    assert sum("LeafSpec" in m for m in shown) == 1 and sum("`IterableDataset` has `__len__`" in m for m in shown) == 1
    assert "any other warning" in shown


def test_an_agent_built_from_modules_warns_nothing():
    from jedi.agent.agent import Agent
    from jedi.models.dynamics import LatentDiffusion

    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        agent = Agent(4, LatentDiffusion(4, channels=(16,), cond_dim=16))
    assert not [str(w.message) for w in caught if "nn.Module" in str(w.message)]
    assert agent.hparams["dynamics"]["class_path"] == "jedi.models.dynamics.latent_diffusion.LatentDiffusion"
    assert agent.hparams["dynamics"]["init_args"]["channels"] == (16,)  # the plugin's arguments (docs/plugins.md)


def module_level_warning_filters(path: Path) -> list[int]:
    """Lines of `warnings.filterwarnings` / `simplefilter` calls that run when the module is imported."""
    lines = []

    def visit(node: ast.AST) -> None:
        if isinstance(node, (ast.FunctionDef, ast.AsyncFunctionDef, ast.Lambda)):
            return
        if isinstance(node, ast.Call) and isinstance(node.func, ast.Attribute) and node.func.attr in (
                "filterwarnings", "simplefilter"):
            lines.append(node.lineno)
        for child in ast.iter_child_nodes(node):
            visit(child)

    visit(ast.parse(path.read_text()))
    return lines


def test_no_module_sets_a_warning_filter_when_imported():
    found = {str(p.relative_to(ROOT)): lines for p in sorted((ROOT / "jedi").rglob("*.py"))
             if (lines := module_level_warning_filters(p))}
    assert found == {}


def test_a_runs_saved_config_reused_elsewhere_derives_its_paths_for_the_new_directory(tmp_path):
    cli = make_cli(["--config", str(DEBUG), "--trainer.default_root_dir", str(tmp_path / "A")], run=False)
    saved = portable(cli.config)  # what config.yaml holds
    assert [saved[k] for k in ("data.replay_dir", "checkpoint.dirpath", "trainer.logger", "trainer.plugins")] == [None] * 4
    saved.trainer.default_root_dir = str(tmp_path / "B")
    resolve_run_config(saved)
    assert saved["data.replay_dir"] == str(tmp_path / "B" / "replay")
    assert saved["checkpoint.dirpath"] == saved["periodic_checkpoint.dirpath"] == str(tmp_path / "B" / "checkpoints")
    assert [lg.init_args.save_dir for lg in saved.trainer.logger] == [str(tmp_path / "B")] * 2
    assert cli.config["data.replay_dir"] == str(tmp_path / "A" / "replay")  # the run's own config is left alone
