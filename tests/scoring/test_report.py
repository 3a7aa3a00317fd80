"""`jedi report` end to end through the real command."""

import json
import re
import subprocess
import sys
from functools import partial

import numpy as np
import pytest

from jedi.games import games, read_data_csv
from tests.helpers import jedi as jedi_command
from tests.helpers import write_csv

jedi = partial(jedi_command, check=False, timeout=120)  # the `jedi` command as a user runs it; the tests read its status

SUBSET_KEYS = {"mean", "median", "iqm", "optimality_gap", "superhuman", "mean_ci", "median_ci", "iqm_ci",
               "optimality_gap_ci", "n_games", "n_runs", "missing_games"}


def _published_json(baselines, tmp_path, method="DIAMOND", stem="DIAMOND-repro"):
    """The method's per-run HNS turned back into raw scores, in the {"Game": [score_seed1, ...]} format."""
    doc = {g: [float(h * (games()[g].human - games()[g].random) + games()[g].random) for h in runs]
           for g, runs in baselines[method].runs.items()}
    path = tmp_path / f"{stem}.json"
    path.write_text(json.dumps(doc))
    return path


def test_published_per_seed_json_end_to_end(baselines, paper_aggregates, tmp_path):
    path = _published_json(baselines, tmp_path)
    out = tmp_path / "out.json"
    md = tmp_path / "out.md"
    r = jedi("report", "--scores", str(path), "--json", str(out), "--markdown", str(md), "--plots", str(tmp_path / "fig"))
    assert r.returncode == 0, r.stderr
    doc = json.loads(out.read_text())
    assert list(doc) == ["methods"] and list(doc["methods"]) == ["DIAMOND-repro"]
    s = doc["methods"]["DIAMOND-repro"]
    for row in paper_aggregates:
        if row["method"] == "DIAMOND" and row["metric"] in ("iqm", "optimality_gap", "superhuman"):
            value = s[row["subset"]][row["metric"]]
            assert (f"{value:.3f}" if row["metric"] != "superhuman" else str(value)) == row["value"], row
    assert s["all"]["mean"] == pytest.approx(1.459, abs=2e-3)
    assert "DIAMOND-repro" in r.stdout and "Sym-HNS" in r.stdout
    assert "| DIAMOND-repro |" in md.read_text()
    assert sorted(p.name for p in (tmp_path / "fig").iterdir()) == sorted(
        ["t_plot.png", "per_game.png", "aggregates.png", "profiles.png", "task_features.png"])


def test_the_reports_figures_draw_the_scores_it_was_given(baselines, tmp_path, monkeypatch):
    from jedi.scoring import plots
    from jedi.scoring.report import main

    path = _published_json(baselines, tmp_path)
    drawn = {}
    draw = plots.draw_figures
    monkeypatch.setattr(plots, "draw_figures", lambda *args, **kwargs: drawn.update(draw(*args, **kwargs)) or drawn)
    out, fig = tmp_path / "out.json", tmp_path / "fig"
    assert main(["--scores", str(path), "--json", str(out), "--plots", str(fig), "--quiet", "--reps", "200"]) == 0
    assert sorted(p.name for p in fig.iterdir()) == sorted(drawn)  # the figures saved are these
    doc = json.loads(out.read_text())["methods"]["DIAMOND-repro"]
    (point,) = drawn["t_plot.png"].axes[0].containers  # the method's point at its HO and AO means
    xy = (float(np.atleast_1d(point.lines[0].get_xdata())[0]), float(np.atleast_1d(point.lines[0].get_ydata())[0]))
    assert xy == pytest.approx((doc["human_optimal"]["mean"], doc["agent_optimal"]["mean"]))
    # each game's bar: the mean HNS of the file's raw scores, (score - random) / (human - random), capped at 1 (one method)
    raw = json.loads(path.read_text())
    hns = {g: np.mean([(x - games()[g].random) / (games()[g].human - games()[g].random) for x in xs]) for g, xs in raw.items()}
    ax = drawn["per_game.png"].axes[0]
    (bars,) = ax.containers
    heights = dict(zip((t.get_text() for t in ax.get_xticklabels()), (b.get_height() for b in bars), strict=True))
    assert heights == pytest.approx({g: min(v, 1.0) for g, v in hns.items()})


def test_json_has_the_documented_shape(tmp_path):
    out = tmp_path / "out.json"
    assert jedi("report", "--baselines", "--quiet", "--reps", "200", "--json", str(out)).returncode == 0
    methods = json.loads(out.read_text())["methods"]
    assert list(methods) == ["SimPLE", "TWM", "IRIS", "DreamerV3", "STORM", "DIAMOND", "JEDI"]
    for doc in methods.values():
        assert {"all", "agent_optimal", "human_optimal", "sym_hns", "sym_hns_ci", "asymmetry"} <= set(doc)
        for subset in ("all", "agent_optimal", "human_optimal"):
            assert set(doc[subset]) == SUBSET_KEYS
    ci = methods["JEDI"]["all"]["iqm_ci"]
    assert isinstance(ci, list) and len(ci) == 2 and ci[0] < ci[1]
    assert methods["SimPLE"]["all"]["iqm"] is None


def test_baselines_with_user_scores_methods_filter_and_compare(baselines, tmp_path):
    path = _published_json(baselines, tmp_path, method="JEDI", stem="JEDI")
    out = tmp_path / "out.json"
    clash = jedi("report", "--baselines", "--scores", str(path))
    assert clash.returncode == 2 and "--rename JEDI=NEW" in clash.stderr
    r = jedi("report", "--baselines", "--scores", str(path), "--rename", "JEDI=ours", "--methods", "ours,JEDI",
             "--compare", "ours", "--json", str(out))
    assert r.returncode == 0, r.stderr
    methods = json.loads(out.read_text())["methods"]
    assert list(methods) == ["ours", "JEDI"]
    assert methods["ours"]["all"]["iqm"] == pytest.approx(methods["JEDI"]["all"]["iqm"])
    # identical runs (up to float round-off of the raw round trip): P(ours > JEDI) about 1/2
    p = float(re.search(r"│ JEDI\s+│\s+([0-9.]+)", r.stdout.split("Probability of improvement")[1]).group(1))
    assert 0.45 < p < 0.55


def test_partial_coverage_is_reported(tmp_path, split):
    rows = [["A", g, s, 0.5] for g in split.agent_optimal[:2] + split.human_optimal[:2] for s in (1, 2)]
    path = write_csv(tmp_path / "a.csv", ["method", "game", "seed", "hns"], rows)
    r = jedi("report", "--scores", str(path), "--quiet", "--json", str(tmp_path / "o.json"))
    assert r.returncode == 0, r.stderr
    assert f"A lacks 11 agent_optimal game(s): {split.agent_optimal[2]}" in r.stderr


def test_threshold_changes_the_split(tmp_path, split):
    out = tmp_path / "o.json"
    assert jedi("report", "--baselines", "--quiet", "--reps", "10", "--threshold", "1.0", "--json", str(out)).returncode == 0
    reference = {r["game"]: (float(r["random"]), float(r["human"])) for r in read_data_csv("atari100k_reference_scores.csv")}
    average = {r["game"]: float(r["score"]) for r in read_data_csv("atari100k_average_agent_scores.csv")}
    above = [g for g, s in average.items() if (s - reference[g][0]) / (reference[g][1] - reference[g][0]) > 1.0]
    assert 0 < len(above) < len(split.agent_optimal)  # a higher threshold than the paper's: fewer AO games
    assert json.loads(out.read_text())["methods"]["JEDI"]["agent_optimal"]["n_games"] == len(above)


@pytest.mark.parametrize(
    "files, extra, message",
    [
        ({"a.csv": "method,game,seed,score\nA,Brekout,1,3\n"}, [], "unknown Atari100k game 'Brekout'; did you mean 'Breakout'"),
        ({"a.csv": "method,game,score\nA,Pong,3\n"}, [], "missing column(s) seed"),
        ({"a.csv": "method,game,seed,score\nA,Pong,1,high\n"}, [], "score 'high' is not a number"),
        ({"a.csv": ""}, [], "empty file"),
        ({"a.json": '{"Pong": {"seed1": 3}}'}, [], "must map to a list of numbers"),
        ({"a.json": "[3, 4]"}, [], "expected an object"),
        ({"a.csv": "method,game,seed,score\nA,Pong,1,3\nA,Boxing,1,3\n"}, [], "no game of subset human_optimal"),
        ({}, [], "nothing to report"),
        ({}, ["--baselines", "--methods", "JEDI,Dreamer"], "unknown method(s) Dreamer"),
        ({}, ["--scores", "missing.csv"], "missing.csv: no such file"),
    ],
)
def test_bad_input_is_one_line_and_exit_2(tmp_path, files, extra, message):
    paths = []
    for name, text in files.items():
        (tmp_path / name).write_text(text)
        paths.append(str(tmp_path / name))
    args = (["--scores", *paths] if paths else []) + [a if not a.endswith(".csv") else str(tmp_path / a) for a in extra]
    r = jedi("report", *args)
    assert r.returncode == 2
    lines = r.stderr.strip().splitlines()
    assert len(lines) == 1 and "Traceback" not in r.stderr, r.stderr
    assert lines[0].startswith("jedi report: error: ") and message in lines[0]


def test_report_imports_neither_torch_nor_lightning():
    code = ("import sys; from jedi.cli.main import main; main(['report', '--baselines', '--quiet', '--reps', '10']); "
            "print(sorted(m for m in ('torch', 'lightning', 'matplotlib') if m in sys.modules))")
    r = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=60)
    assert r.returncode == 0, r.stderr
    assert r.stdout.strip().splitlines()[-1] == "[]"


def test_top_level_command():
    assert "report" in jedi("--help").stdout
    r = jedi("frobnicate")
    assert r.returncode == 2 and "unknown command 'frobnicate'" in r.stderr
