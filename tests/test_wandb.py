"""The W&B logger option: offline files inside the run directory, beside TensorBoard and CSV."""

from __future__ import annotations

import importlib.util

import pytest
import yaml
from jsonargparse import Namespace

from jedi.cli.parse_errors import ConfigError
from jedi.cli.run_config import resolve_run_config
from tests.helpers import TINY_CATCH, jedi


@pytest.mark.integration
@pytest.mark.skipif(importlib.util.find_spec("wandb") is None, reason="the wandb extra is not installed")
def test_a_fit_with_wandb_writes_an_offline_run_inside_the_run_directory_and_keeps_tensorboard_and_csv(tmp_path):
    run = tmp_path / "run"
    jedi("fit", "--config", str(TINY_CATCH), "--trainer.default_root_dir", str(run), "--wandb.enabled", "true",
         "--evaluation.every_n_epochs", "1", "--evaluation.episodes_during_training", "2")
    (offline,) = (run / "wandb").glob("offline-run-*")  # offline by default: nothing leaves the machine
    (log,) = offline.glob("run-*.wandb")
    data = log.read_bytes()
    for key in (b"dynamics/loss", b"actor_critic/loss", b"eval/return_mean"):  # metric names are stored as text
        assert key in data, key
    header = (run / "csv" / "metrics.csv").read_text().splitlines()[0].split(",")
    assert {"dynamics/loss", "eval/return_mean"} <= set(header)
    assert list((run / "tensorboard").glob("events.out.tfevents.*"))
    saved = yaml.safe_load((run / "config.yaml").read_text())
    assert saved["wandb"] == {"enabled": True, "project": "jedi-mbrl", "offline": True}
    assert saved["trainer"]["logger"] is None  # derived from the run directory again when the config is reused


def test_wandb_without_the_package_is_a_one_line_config_error(monkeypatch, tmp_path):
    # find_spec stands in for an environment without the wandb extra (this one may have it installed)
    monkeypatch.setattr(importlib.util, "find_spec", lambda name: None)
    cfg = Namespace(trainer=Namespace(default_root_dir=str(tmp_path), logger=None, enable_progress_bar=True),
                    data=Namespace(game="Catch"), seed_everything=1,
                    wandb=Namespace(enabled=True, project="p", offline=True))
    with pytest.raises(ConfigError, match=r"^wandb.enabled: the wandb package is not installed \(pip install"):
        resolve_run_config(cfg)
