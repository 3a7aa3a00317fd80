"""tools/analysis/dreamerv3_anchor.py: DreamerV3's task names and the window of agent steps, counted in frames."""

from __future__ import annotations

import gzip
import json

from tools.analysis import dreamerv3_anchor as anchor


def test_task_names_are_dreamerv3s():
    assert anchor.task_name("KungFuMaster") == "atari_kung_fu_master" and anchor.task_name("Boxing") == "atari_boxing"


def test_the_window_counts_four_frames_per_agent_step(tmp_path, capsys):
    # episodes ending at frames 39,996 (agent step 9,999: outside), 40,000 and 80,000 (inside), 80,004 (outside)
    records = [{"task": "atari_boxing", "seed": 0, "xs": [39_996, 40_000], "ys": [100.0, 4.0]},
               {"task": "atari_boxing", "seed": 1, "xs": [80_000, 80_004], "ys": [8.0, 100.0]}]
    path = tmp_path / "scores.json.gz"
    with gzip.open(path, "wt") as f:
        json.dump(records, f)
    assert anchor.main([str(path), "--games", "Boxing"]) == 0
    result = json.loads(capsys.readouterr().out.splitlines()[-1])
    assert result["games"]["Boxing"] == {"mean": 6.0, "episodes": 2, "seeds": 2}


def test_an_unreadable_file_is_one_line_and_exit_2(tmp_path, capsys):
    (tmp_path / "bad.gz").write_text("not gzip")
    assert anchor.main([str(tmp_path / "bad.gz")]) == 2
    assert len(capsys.readouterr().err.strip().splitlines()) == 1
