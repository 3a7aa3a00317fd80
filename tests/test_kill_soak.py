"""The 5-kill soak (`tools/faults/kill_soak.py`): every kill resumes bit-identical to the uninterrupted run, and the
comparison it relies on sees a one-bit change."""

from __future__ import annotations

import json
import re
import shutil
import signal
import sys
from pathlib import Path

import numpy as np
import pytest
import torch

from jedi.datamodules.replay import ReplayError
from tools.faults import kill_soak


@pytest.fixture(scope="module")
def soak(tmp_path_factory) -> tuple[Path, dict]:
    out = tmp_path_factory.mktemp("soak")
    status = kill_soak.main(["--kills", "5", "--out", str(out), "--json", str(out / "soak.json")])
    return out, {"status": status, **json.loads((out / "soak.json").read_text())}


@pytest.mark.soak
def test_five_kills_each_land_inside_the_run_and_resume_bit_exact(soak):
    _, result = soak
    points = [k["point"] for k in result["kills"]]
    assert points[0].startswith("inside checkpoint write") and points[1].startswith("inside replay append")
    for kill in result["kills"]:  # every kill landed inside its run, none after the run had finished
        inside = kill["landed"] in ("before the first checkpoint", "after the last checkpoint") or re.fullmatch(
            r"in epoch [12]", kill["landed"])
        assert inside, kill
    assert [k["resumed"] for k in result["kills"]] == [True] * 5
    assert [k["bit_exact"] for k in result["kills"]] == [True] * 5, result["kills"]
    assert result["status"] == 0


@pytest.mark.soak
def test_the_comparison_sees_one_changed_bit_in_a_weight_and_in_a_frame(soak, tmp_path):
    out, _ = soak
    run = tmp_path / "run"
    shutil.copytree(out / "reference", run)
    reference = kill_soak.final_state(out / "reference")
    checkpoint = torch.load(run / "checkpoints" / "last.ckpt", weights_only=True)
    name = next(iter(checkpoint["state_dict"]))
    weight = checkpoint["state_dict"][name]
    weight.view(-1)[0] = torch.nextafter(weight.view(-1)[0], torch.tensor(float("inf")))
    torch.save(checkpoint, run / "checkpoints" / "last.ckpt")
    assert kill_soak.differences(reference, kill_soak.final_state(run)) == [f"state_dict.{name}"]
    frames = run / "replay" / "frames.u8"
    first = frames.read_bytes()[0]
    with frames.open("r+b") as f:
        f.write(bytes([first ^ 1]))  # one bit of the first frame (older than the tail the replay's fingerprint hashes)
    with pytest.raises(ReplayError, match="frames.u8: corrupted"):  # the replay's checksums refuse it first
        kill_soak.final_state(run)


def test_a_timed_kill_that_finds_the_run_finished_is_redrawn_before_its_end_and_lands(tmp_path):
    marker = tmp_path / "ran once"  # outside the run directory, which each draw starts afresh
    command = [sys.executable, "-c", f"import pathlib, sys, time; m = pathlib.Path({str(marker)!r})\n"
               "if not m.exists():\n    m.touch(); sys.exit(0)\ntime.sleep(600)"]  # first: done at once; then: runs on
    rc, kill_after, draws = kill_soak.killed_run(tmp_path / "run", command, tmp_path / "log", 300.0, 0.5,
                                                 np.random.default_rng(0))
    assert marker.exists() and rc == -signal.SIGKILL and draws == 2  # the second draw landed inside the run
    assert 0 < kill_after < 300.0 and "redrawn" in (tmp_path / "log").read_text()
