"""Evaluation during training and the progress display inside epochs, in real `jedi fit` runs of tiny Catch."""

from __future__ import annotations

import csv
import math
import re
import sys
from pathlib import Path

import pytest
import torch

from jedi.run.scores import EVALUATION_COLUMNS, EVALUATIONS_FILE
from tests.helpers import ONE_THREAD, TINY_CATCH, TINY_CATCH_RUN, final_state, jedi

UPDATE_LINE = re.compile(r"^epoch (\d+)/2 \| (D|R|AC) (\d+)/(\d+) \| env ([\d,]+)/120 \| loss (-?[\d.]+) \| "
                         r"[\d.]+ updates/s \| epoch ETA \w+$")


def rows(path: Path) -> list[dict[str, str]]:
    with path.open() as f:
        return list(csv.DictReader(f))


@pytest.fixture(scope="module")
def runs(tiny_catch_run, plain_tiny_catch_run, tmp_path_factory) -> dict[str, Path]:
    """tiny Catch fitted 2 epochs: evaluated every epoch (with timed progress lines; the shared run), not evaluated,
    and evaluated but stopped after epoch 1 and resumed (one thread each: compared bit for bit)."""
    resumed = tmp_path_factory.mktemp("evaluation") / "resumed"
    fit = ("fit", "--config", str(TINY_CATCH), *TINY_CATCH_RUN, "--trainer.default_root_dir", str(resumed))
    jedi(*fit, "--trainer.max_epochs", "1", env=ONE_THREAD)
    jedi(*fit, "--ckpt_path", "last", env=ONE_THREAD)
    return {"evaluated": tiny_catch_run, "plain": plain_tiny_catch_run, "resumed": resumed}


def test_each_evaluation_is_a_row_of_evaluations_csv_at_the_env_steps_of_its_epoch(runs):
    table = rows(runs["evaluated"] / EVALUATIONS_FILE)
    assert [tuple(row) for row in table] == [EVALUATION_COLUMNS] * 2
    # tiny Catch collects 90 random steps before epoch 1 and 30 before epoch 2 (collector budget 120)
    assert [(int(r["epoch"]), int(r["env_steps"]), int(r["episodes"])) for r in table] == [(1, 90, 3), (2, 120, 3)]
    rounding = 16 * sys.float_info.epsilon  # a few float64 roundings of numbers of size 1
    for row in table:  # a Catch episode returns +1 (caught) or -1: 3 episodes, k caught, mean (2k - 3) / 3
        mean, std = float(row["return_mean"]), float(row["return_std"])
        caught = (mean + 1) / 2 * 3
        assert caught == pytest.approx(round(caught), abs=rounding) and 0 <= round(caught) <= 3, row
        assert std == pytest.approx(math.sqrt(1 - mean**2), abs=rounding), row  # the std of k +1s and 3 - k -1s
    assert 0 < float(table[0]["train_s"]) < float(table[1]["train_s"])


def test_the_loggers_hold_the_evaluation_returns_with_env_steps_as_their_step(runs):
    table = rows(runs["evaluated"] / EVALUATIONS_FILE)
    logged = [r for r in rows(runs["evaluated"] / "csv" / "metrics.csv") if r.get("eval/return_mean")]
    assert [(int(r["step"]), float(r["eval/return_mean"])) for r in logged] == [
        (int(r["env_steps"]), float(r["return_mean"])) for r in table]


def test_evaluating_during_training_does_not_change_what_is_learned(runs):
    a, b = final_state(runs["evaluated"]), final_state(runs["plain"])
    assert a.keys() == b.keys() and all(torch.equal(a[k], b[k]) for k in a)
    assert not (runs["plain"] / EVALUATIONS_FILE).exists()


def test_a_resumed_run_has_the_evaluations_of_an_uninterrupted_one(runs):
    def without_time(table: list[dict[str, str]]) -> list[dict[str, str]]:
        return [{k: v for k, v in row.items() if k != "train_s"} for row in table]

    resumed = rows(runs["resumed"] / EVALUATIONS_FILE)
    assert without_time(resumed) == without_time(rows(runs["evaluated"] / EVALUATIONS_FILE))
    assert float(resumed[0]["train_s"]) < float(resumed[1]["train_s"])  # the clock goes on across the resume


def test_off_a_terminal_each_update_can_print_its_phase_position_env_steps_and_loss(runs):
    lines = [m.groups() for m in map(UPDATE_LINE.match, (runs["evaluated"] / "stdout.txt").read_text().splitlines()) if m]
    # tiny Catch: 3 updates of each phase in epoch 1, 2 in epoch 2, phases in the epoch's order D, R, AC
    expected = [(epoch, phase, done, total) for epoch, total in ((1, 3), (2, 2)) for phase in ("D", "R", "AC")
                for done in range(1, total + 1)]
    assert [(int(e), p, int(d), int(t)) for e, p, d, t, _, _ in lines] == expected
    assert {int(e): env for e, _, _, _, env, _ in lines} == {1: "90", 2: "120"}
