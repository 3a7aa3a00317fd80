"""Reading score files: CSV, published per-seed JSON, run directories, and their errors."""

import json

import numpy as np
import pytest

from jedi.scoring.hns import hns
from jedi.scoring.io import ScoreFileError, group_runs, load_baselines, read_run_dirs, read_score_file
from tests.helpers import write_csv


def test_baselines_have_means_for_seven_and_runs_for_six():
    methods = {m.name: m for m in load_baselines()}
    assert list(methods) == ["SimPLE", "TWM", "IRIS", "DreamerV3", "STORM", "DIAMOND", "JEDI"]
    assert not methods["SimPLE"].has_runs
    assert all(methods[n].has_runs and methods[n].n_runs == 130 for n in list(methods)[1:])
    assert methods["DIAMOND"].game_means["Breakout"] == pytest.approx(hns("Breakout", 132.5), abs=0.05)


def test_csv_raw_scores_become_hns(tmp_path):
    path = write_csv(tmp_path / "s.csv", ["method", "game", "seed", "score"],
                     [["A", "Breakout", 1, 30.5], ["A", "breakout", 2, 1.7], ["B", "Pong", 1, -20.7]])
    methods = {m.name: m for m in group_runs(read_score_file(path))}
    np.testing.assert_allclose(methods["A"].runs["Breakout"], [1.0, 0.0])
    assert methods["A"].game_means["Breakout"] == pytest.approx(0.5)
    assert methods["B"].game_means == {"Pong": 0.0}


def test_csv_with_hns_column_is_taken_as_is(tmp_path):
    path = write_csv(tmp_path / "s.csv", ["method", "game", "seed", "hns"], [["A", "Pong", 1, 0.25]])
    assert group_runs(read_score_file(path))[0].runs["Pong"].tolist() == [0.25]


def test_published_json_format(tmp_path):
    path = tmp_path / "DIAMOND.json"
    path.write_text(json.dumps({"Breakout": [30.5, 1.7, 59.3], "MsPacman": [307.3]}))
    (m,) = group_runs(read_score_file(path))
    assert m.name == "DIAMOND"
    np.testing.assert_allclose(m.runs["Breakout"], [1.0, 0.0, 2.0])
    (renamed,) = group_runs(read_score_file(path, name="Mine"))
    assert renamed.name == "Mine"


def _run_file(path, **overrides):
    doc = {"method": "JEDI-repro", "game": "Breakout", "seed": 1, "env_steps": 100_000,
           "episode_returns": [10.0, 20.0], "mean_return": 15.0} | overrides
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(json.dumps(doc))
    return path


def test_run_directories_are_searched_recursively(tmp_path):
    _run_file(tmp_path / "grid" / "Breakout" / "s1" / "scores.json")
    _run_file(tmp_path / "grid" / "Breakout" / "s2" / "scores.json", seed=2, mean_return=30.5)
    _run_file(tmp_path / "grid" / "Pong" / "s1" / "scores.json", game="Pong", mean_return=14.6)
    (m,) = group_runs(read_run_dirs([tmp_path / "grid"]))
    assert m.name == "JEDI-repro"
    np.testing.assert_allclose(sorted(m.runs["Breakout"]), [hns("Breakout", 15.0), 1.0])
    assert m.runs["Pong"].tolist() == [1.0]


def test_the_same_run_twice_is_an_error(tmp_path):
    _run_file(tmp_path / "a" / "scores.json")
    _run_file(tmp_path / "b" / "scores.json")
    with pytest.raises(ScoreFileError, match="duplicate run"):
        group_runs(read_run_dirs([tmp_path]))


@pytest.mark.parametrize(
    "name, content, message",
    [
        ("empty.csv", "", "empty file"),
        ("header.csv", "method,game,seed,score\n", "no score rows"),
        ("cols.csv", "method,game,score\nA,Pong,1\n", "missing column.*seed"),
        ("nan.csv", "method,game,seed,score\nA,Pong,1,abc\n", "line 2: score 'abc' is not a number"),
        ("inf.csv", "method,game,seed,score\nA,Pong,1,inf\n", "not a finite number"),
        ("game.csv", "method,game,seed,score\nA,Pnog,1,3\n", "line 2: unknown Atari100k game 'Pnog'; did you mean 'Pong'"),
        ("short.csv", "method,game,seed,score\nA,Pong\n", "line 2: row has missing fields"),
        ("empty.json", "  \n", "empty file"),
        ("bad.json", "{not json", "not valid JSON"),
        ("list.json", "[1, 2]", "expected an object"),
        ("nested.json", '{"Pong": [[1, 2]]}', "must map to a list of numbers"),
        ("str.json", '{"Pong": ["x"]}', "is not a number"),
        ("emptylist.json", '{"Pong": []}', "empty list"),
        ("unknown.json", '{"Brekout": [1]}', "did you mean 'Breakout'"),
        ("run.json", '{"method": "A", "episode_returns": [1]}', "run file lacks field"),
        ("scores.txt", "x", "unknown score file type"),
    ],
)
def test_bad_files_name_the_file_and_the_problem(tmp_path, name, content, message):
    path = tmp_path / name
    path.write_text(content)
    with pytest.raises(ScoreFileError, match=message) as e:
        read_score_file(path)
    assert str(path) in str(e.value)


def test_missing_file_and_binary_file(tmp_path):
    with pytest.raises(ScoreFileError, match="no such file"):
        read_score_file(tmp_path / "nope.csv")
    (tmp_path / "bin.csv").write_bytes(b"\xff\xfe\x00\x81")
    with pytest.raises(ScoreFileError, match="not a UTF-8 text file"):
        read_score_file(tmp_path / "bin.csv")
    with pytest.raises(ScoreFileError, match="no scores.json found"):
        read_run_dirs([tmp_path])
