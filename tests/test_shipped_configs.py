"""The shipped configs: `--config NAME` and `jedi ablate`'s defaults find them from any directory; a file wins."""

from __future__ import annotations

import re
from pathlib import Path

import pytest

from jedi.ablate.command import main as ablate_main
from jedi.cli.fit import main as fit_main
from jedi.cli.fit import resolve_config_args
from jedi.run.configs import ConfigNotFoundError, resolve_config, resolve_config_dir, shipped_configs, shipped_dir

CONFIGS = Path(__file__).resolve().parents[1] / "configs"


@pytest.fixture(autouse=True)
def elsewhere(tmp_path, monkeypatch) -> Path:
    """Run each test from an empty directory, as a user outside the checkout does."""
    monkeypatch.chdir(tmp_path)
    return tmp_path


def test_the_shipped_configs_are_the_top_level_configs_directory():
    assert shipped_dir() == CONFIGS
    assert set(shipped_configs()) == {p.relative_to(CONFIGS).as_posix() for p in CONFIGS.rglob("*.yaml")}
    assert {"jedi.yaml", "debug.yaml", "catch.yaml", "ablations/pixel_diffusion.yaml"} <= set(shipped_configs())


@pytest.mark.parametrize("name", ["debug.yaml", "configs/debug.yaml", "ablations/mse.yaml", "configs/ablations/mse.yaml"])
def test_a_name_resolves_to_the_shipped_config(name):
    path = Path(resolve_config(name))
    assert path.is_absolute() and path.read_text() == (CONFIGS / name.removeprefix("configs/")).read_text()


def test_an_existing_file_wins_and_inline_yaml_passes_through(elsewhere):
    (elsewhere / "debug.yaml").write_text("seed_everything: 3\n")
    assert resolve_config("debug.yaml") == "debug.yaml"
    assert resolve_config("{trainer: {max_epochs: 1}}") == "{trainer: {max_epochs: 1}}"


@pytest.mark.parametrize("name", ["nope.yaml", "../configs/debug.yaml", "/no/such/debug.yaml"])
def test_an_unknown_name_lists_the_shipped_configs(name):
    listed = re.escape(", ".join(shipped_configs()))
    with pytest.raises(ConfigNotFoundError, match=rf"^{name}: no such config file, nor a shipped config \({listed}\)$"):
        resolve_config(name)


def test_every_config_flag_form_is_resolved():
    argv = resolve_config_args(["fit", "--config", "jedi.yaml", "-c", "ablations/mse.yaml", "--config=debug.yaml",
                                "--data.game", "Pong"])
    assert argv == ["fit", "--config", str(CONFIGS / "jedi.yaml"), "-c", str(CONFIGS / "ablations" / "mse.yaml"),
                    f"--config={CONFIGS / 'debug.yaml'}", "--data.game", "Pong"]


def test_fit_with_an_unknown_config_is_a_one_line_error(capsys):
    assert fit_main(["fit", "--config", "nope.yaml"]) == 2
    err = capsys.readouterr().err
    assert err.startswith("jedi fit: error: --config nope.yaml: no such config file") and err.count("\n") == 1


def test_a_configs_directory_resolves_to_the_shipped_one():
    assert resolve_config_dir(Path("configs/ablations")) == CONFIGS / "ablations"
    with pytest.raises(ConfigNotFoundError, match=r"^configs/nope: no such directory, nor a shipped one \(configs/ablations\)"):
        resolve_config_dir(Path("configs/nope"))


def test_ablate_defaults_find_the_shipped_configs(capsys):
    assert ablate_main(["--variants", "jedi,mse", "--games", "Breakout", "--seeds", "1", "--dry-run"]) == 0
    out = capsys.readouterr().out
    assert f"--config {CONFIGS / 'jedi.yaml'} --config {CONFIGS / 'ablations' / 'mse.yaml'}" in out


def test_ablate_with_an_unknown_base_is_a_one_line_error(capsys):
    assert ablate_main(["--variants", "jedi", "--games", "Breakout", "--seeds", "1", "--base", "nope.yaml"]) == 2
    err = capsys.readouterr().err
    assert err.startswith("jedi ablate: error: --base nope.yaml: no such config file, nor a shipped") and err.count("\n") == 1
