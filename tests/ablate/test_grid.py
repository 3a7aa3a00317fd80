"""`jedi ablate` without training: the grid, the commands, progress lines, the table, the local scheduler, bad input."""

from __future__ import annotations

import io
import json
import os
import sys
import time
from pathlib import Path

import pytest
from rich.console import Console

from jedi.ablate import local
from jedi.ablate.command import main
from jedi.ablate.grid import GridError, cell_command, parse_games, parse_seeds, parse_variants
from jedi.ablate.table import DONE, FAILED, PENDING, RUNNING, GridDisplay, Progress, Status, last_progress, parse_progress
from jedi.games import UnknownGameError, games
from jedi.scoring.subsets import derive_split
from tests.helpers import ABLATE_CONFIGS, DEBUG, Recorder, cells, finish

HERE = ABLATE_CONFIGS
GRID = ["--base", str(DEBUG), "--configs-dir", str(HERE)]


def checkpoint(cell) -> None:
    """Leave a last.ckpt, as a killed fit does."""
    cell.last_checkpoint.parent.mkdir(parents=True, exist_ok=True)
    cell.last_checkpoint.write_bytes(b"ckpt")


@pytest.mark.parametrize(("text", "seeds"), [("1-5", (1, 2, 3, 4, 5)), ("1,3,7", (1, 3, 7)), ("3", (3,)),
                                             ("1-3,7", (1, 2, 3, 7)), (" 2 , 2,0", (2, 0))])
def test_seeds_are_ranges_lists_or_one(text, seeds):
    assert parse_seeds(text) == seeds


@pytest.mark.parametrize("text", ["", "a", "5-1", "1-", "-1", "1,,2", "1.5"])
def test_bad_seeds_are_refused(text):
    with pytest.raises(GridError, match="--seeds"):
        parse_seeds(text)


def test_subsets_are_the_papers_split_and_names_are_canonical():
    split = derive_split()
    assert parse_games("AO") == split.agent_optimal and parse_games("ho") == split.human_optimal
    assert set(parse_games("all")) == set(games()) and len(parse_games("all")) == 26
    assert parse_games("breakout, ALE/ms_pacman-v5,catch,Breakout") == ("Breakout", "MsPacman", "Catch")
    with pytest.raises(UnknownGameError, match="did you mean 'Breakout'"):
        parse_games("Breakot")


def test_the_grid_is_variant_major_with_one_run_directory_per_cell(tmp_path):
    grid = cells(tmp_path, games_="Breakout,BankHeist", seeds="1-2")
    assert [c.name for c in grid] == [f"{v}/{g}-seed{s}" for v in ("jedi", "variant_b") for g in ("Breakout", "BankHeist")
                                      for s in (1, 2)]
    assert grid[0].run_dir == tmp_path / "out" / "jedi" / "Breakout-seed1"
    assert grid[0].configs == (DEBUG,) and grid[-1].configs == (DEBUG, HERE / "variant_b.yaml")
    assert parse_variants("jedi,variant_b,jedi", HERE) == ("jedi", "variant_b")
    with pytest.raises(GridError, match="available in .*: jedi, variant_b"):
        parse_variants("jedi,nope", HERE)


def test_the_command_resumes_only_an_unfinished_run_with_a_checkpoint(tmp_path):
    jedi_cell, variant_cell = cells(tmp_path)
    command = cell_command(variant_cell, ["--trainer.max_epochs", "3"])
    assert command[:4] == [sys.executable, "-m", "jedi", "fit"]
    assert command[4:] == ["--config", str(DEBUG), "--config", str(HERE / "variant_b.yaml"), "--data.game", "Breakout",
                           "--seed_everything", "1", "--trainer.default_root_dir", str(variant_cell.run_dir),
                           "--trainer.max_epochs", "3"]
    checkpoint(jedi_cell)
    command = cell_command(jedi_cell, [])
    assert command.count("--config") == 1
    assert command[-2:] == ["--ckpt_path", str(jedi_cell.run_dir / "checkpoints" / "last.ckpt")]
    finish(jedi_cell)
    assert "--ckpt_path" not in cell_command(jedi_cell, [])


def test_a_finished_cell_is_not_run_again(tmp_path, monkeypatch):
    cell = cells(tmp_path)[0]
    finish(cell)
    monkeypatch.setattr(local, "start_cell", lambda *a: pytest.fail("started a finished cell"))
    assert local.run_cell(cell, [], threads=1) == 0


LINE = "epoch 12/1000 | env 11,100/100,000 | return -3.50 | D 0.120 R 0.310 AC -0.020 | 41.2s/epoch | ETA 11h17m"


def test_progress_lines_are_parsed_and_other_lines_are_not():
    assert parse_progress(LINE) == Progress(12, 1000, 11100, 100000, -3.5, "11h17m")
    early = "epoch 1/2 | env 200/400 | D 0.775 R 1.799 AC 0.616 | 18.0s/epoch | ETA 18s"
    assert parse_progress(early) == Progress(1, 2, 200, 400, None, "18s")
    for other in ("Epoch 3: 100%|", "epoch 1/2", "evaluation: Breakout, 1 episodes, mean return 1.000", "",
                  "epoch 1/2 | env 200/400 | return oops | ETA 1s"):
        assert parse_progress(other) is None


def test_the_last_progress_line_is_read_from_the_end_of_the_log(tmp_path):
    log = tmp_path / "fit.log"
    assert last_progress(log) is None
    log.write_text("== jedi ablate ...\nSeed set to 1\n" + LINE.replace("12/", "11/") + "\n" + LINE + "\n"
                   + "warning: something\n" * 2000 + "`Trainer.fit` stopped\n")
    assert last_progress(log) is None  # beyond the tail that is read
    log.write_text(LINE.replace("12/", "11/") + "\n" + LINE + "\n`Trainer.fit` stopped: `max_epochs=1` reached.\n")
    assert last_progress(log).epoch == 12


def test_the_plain_table_is_printed_only_when_a_state_changes(tmp_path):
    grid = cells(tmp_path)
    grid[0].run_dir.mkdir(parents=True)
    grid[0].log.write_text(LINE + "\n")
    statuses = {cell: Status() for cell in grid}
    out = io.StringIO()
    with GridDisplay(statuses, Console(file=out, width=200)) as display:
        display.refresh()
        assert out.getvalue().count("┏") == 1
        statuses[grid[0]] = Status(RUNNING)
        display.refresh()
        statuses[grid[1]] = Status(FAILED, "exit 1")
        display.refresh()
    last = out.getvalue().split("┏")[-1]
    assert out.getvalue().count("┏") == 3
    rows = [[field.strip() for field in line.split("│")[1:-1]] for line in last.splitlines() if line.startswith("│")]
    assert rows[0] == ["jedi", "Breakout", "1", "running", "12/1000", "11,100/100,000", "-3.50", "11h17m"]
    assert "failed (exit 1)" in last and "1 running, 0 pending, 0 done, 1 failed, 0 skipped(done)" in last


def fake_fit(tmp_path: Path, sleep_s: float | dict[str, float]):
    """A start_cell that runs a small Python process: records its CUDA_VISIBLE_DEVICES and OMP_NUM_THREADS, sleeps
    (per game, if a dict), writes scores.json."""
    def start(cell, extra, env):
        sleep = sleep_s[cell.game] if isinstance(sleep_s, dict) else sleep_s
        code = (f"import os, time; open({str(tmp_path / cell.game)!r}, 'w').write(os.environ.get('CUDA_VISIBLE_DEVICES', '-')"
                f" + '|' + os.environ['OMP_NUM_THREADS']);"
                f" time.sleep({sleep}); os.makedirs({str(cell.run_dir)!r}, exist_ok=True); open({str(cell.scores)!r}, 'w')")
        return local.subprocess.Popen([sys.executable, "-c", code], env=env, start_new_session=True)
    return start


def test_the_local_launcher_runs_n_at_once_each_on_the_least_busy_gpu(tmp_path, monkeypatch):
    grid = cells(tmp_path, variants="jedi", games_="Breakout,Pong,Boxing")
    monkeypatch.setenv("CUDA_VISIBLE_DEVICES", "3,5")
    # Breakout runs long, Pong short: Boxing, started when Pong ends, must go to Pong's GPU, the free one
    monkeypatch.setattr(local, "start_cell", fake_fit(tmp_path, {"Breakout": 4.0, "Pong": 0.2, "Boxing": 0.2}))
    statuses = {cell: Status() for cell in grid}
    display = Recorder(statuses)
    local.run_local(statuses, [], display, max_parallel=None)  # one per GPU: 2 at once
    assert all(s.state == DONE for s in statuses.values())
    assert max(display.running) == 2
    gpu = {game: (tmp_path / game).read_text().split('|')[0] for game in ("Breakout", "Pong", "Boxing")}
    assert {gpu["Breakout"], gpu["Pong"]} == {"3", "5"} and gpu["Boxing"] == gpu["Pong"]


@pytest.mark.parametrize(("omp", "max_parallel", "expected"), [(None, 2, "4"), (None, 3, "2"), (None, 16, "1"), ("3", 2, "3")])
def test_each_local_cell_gets_its_share_of_the_cores_as_threads_unless_omp_num_threads_is_set(
        tmp_path, monkeypatch, omp, max_parallel, expected):
    grid = cells(tmp_path, variants="jedi", games_="Breakout,Pong")
    monkeypatch.setenv("CUDA_VISIBLE_DEVICES", "")
    monkeypatch.setattr(local.os, "sched_getaffinity", lambda pid: set(range(8)))  # an 8-core machine
    if omp is None:
        monkeypatch.delenv("OMP_NUM_THREADS", raising=False)
    else:
        monkeypatch.setenv("OMP_NUM_THREADS", omp)
    monkeypatch.setattr(local, "start_cell", fake_fit(tmp_path, 0.1))
    statuses = {cell: Status() for cell in grid}
    local.run_local(statuses, [], Recorder(statuses), max_parallel=max_parallel)
    assert [(tmp_path / game).read_text().split('|')[1] for game in ("Breakout", "Pong")] == [expected, expected]


def test_an_interrupted_local_launcher_stops_its_fits(tmp_path, monkeypatch):
    grid = cells(tmp_path, games_="Breakout,Pong")
    monkeypatch.setenv("CUDA_VISIBLE_DEVICES", "")
    started = []
    fake = fake_fit(tmp_path, 60)
    monkeypatch.setattr(local, "start_cell", lambda *a: started.append(fake(*a)) or started[-1])
    statuses = {cell: Status() for cell in grid}
    t0 = time.monotonic()
    with pytest.raises(KeyboardInterrupt):
        local.run_local(statuses, [], Recorder(statuses, interrupt_at=2), max_parallel=3)
    assert time.monotonic() - t0 < 20
    assert len(started) == 3 and all(p.returncode == -15 for p in started)  # SIGTERM, no scores.json
    assert [s.label for s in statuses.values()] == ["failed (interrupted)"] * 3 + [PENDING]


def test_report_only_writes_the_tables_and_plots_over_existing_results(tmp_path, capsys):
    ao, ho = derive_split().agent_optimal[0], derive_split().human_optimal[0]
    grid = cells(tmp_path, games_=f"{ao},{ho}", seeds="1-2")
    for cell in grid:
        finish(cell, method="JEDI" if cell.variant == "jedi" else "JEDI-b", returns=(float(cell.seed),))
    out = tmp_path / "out"
    assert main(["--report", "--variants", "jedi,variant_b", "--games", f"{ao},{ho}", "--seeds", "1-2", *GRID,
                 "--out", str(out)]) == 0
    report = json.loads((out / "report.json").read_text())
    assert set(report["methods"]) == {"JEDI", "JEDI-b"} and report["methods"]["JEDI"]["all"]["n_runs"] == 4
    assert "JEDI-b" in (out / "report.md").read_text() and any((out / "plots").glob("*.png"))
    assert not any(cell.log.exists() for cell in grid)  # nothing was run
    assert main(["--report", "--out", str(out / "jedi"), "--games", "AO"]) == 2
    assert "give all of --variants, --games, --seeds" in capsys.readouterr().err


@pytest.mark.parametrize(("args", "message"), [
    (["--variants", "jedi,nope"], "unknown variant nope; available in"),
    (["--games", "Breakot"], "unknown game 'Breakot'; did you mean 'Breakout'?"),
    (["--seeds", "1-x"], "--seeds '1-x'"),
    (["--base", "missing.yaml"], "--base missing.yaml: no such config file"),
    (["--max-parallel", "0"], "--max-parallel 0: must be >= 1"),
    (["--cpus-per-cell", "1"], "--cpus-per-cell is a --launcher ray or slurm option"),
    (["--launcher", "ray", "--time", "1:00:00"], "--time is a --launcher slurm option"),
    (["--cells-per-gpu", "2", "--gpus-per-cell", "0.25"], "--gpus-per-cell 0.25 and --cells-per-gpu 2 disagree"),
    (["--launcher", "ray", "--max-parallel", "2"], "--max-parallel is a --launcher local option"),
    (["--", "--data.game=Pong"], "extra argument --data.game is set by the grid"),
    (["--launcher", "kubernetes"], "invalid choice: 'kubernetes'"),
])
def test_bad_input_is_one_line_exit_2_and_starts_nothing(args, message, tmp_path, capsys):
    grid = ["--variants", "jedi", "--games", "Breakout", "--seeds", "1", *GRID, "--out", str(tmp_path / "out")]
    assert main(grid + args) == 2
    err = capsys.readouterr().err
    assert err.startswith("jedi ablate: error: ") and message in err and err.count("\n") == 1
    assert not (tmp_path / "out").exists()


@pytest.mark.parametrize(("launcher", "module", "hint"), [
    ("ray", "ray", 'needs Ray: pip install "jedi-mbrl[ray]"'),
    ("slurm", "submitit", 'needs submitit: pip install "jedi-mbrl[slurm]" (or pip install submitit)'),
])
def test_a_launcher_without_its_extra_is_a_one_line_error(launcher, module, hint, tmp_path, monkeypatch, capsys):
    monkeypatch.setitem(sys.modules, module, None)  # `import MODULE` fails as if it were not installed
    assert main(["--launcher", launcher, "--variants", "jedi", "--games", "Breakout", "--seeds", "1", *GRID,
                 "--out", str(tmp_path / "out")]) == 2
    err = capsys.readouterr().err
    assert err.startswith("jedi ablate: error: ") and hint in err and err.count("\n") == 1
    assert not (tmp_path / "out").exists()


def test_dry_run_prints_each_cells_exact_command_and_starts_nothing(tmp_path, capsys):
    jedi_cell, variant_cell = cells(tmp_path)
    finish(variant_cell, "JEDI-b")
    checkpoint(jedi_cell)
    assert main(["--variants", "jedi,variant_b", "--games", "Breakout", "--seeds", "1", *GRID, "--out", str(tmp_path / "out"),
                 "--dry-run", "--", "--trainer.max_epochs", "3"]) == 0
    out = capsys.readouterr().out
    assert " ".join(cell_command(jedi_cell, ["--trainer.max_epochs", "3"])) in out
    assert "# jedi/Breakout-seed1: resume from last.ckpt" in out
    assert f"# variant_b/Breakout-seed1: skipped, {variant_cell.scores} exists" in out
    assert "skipped(done)" in out and not jedi_cell.log.exists() and os.listdir(jedi_cell.run_dir) == ["checkpoints"]
