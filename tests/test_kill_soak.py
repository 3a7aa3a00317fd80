"""The 5-kill soak (`tools/kill_soak.py`): every kill resumes bit-identical to the uninterrupted run, and the
comparison it relies on sees a one-bit change."""

from __future__ import annotations

import json
import shutil
import sys
from pathlib import Path

import pytest
import torch

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "tools"))

import kill_soak  # noqa: E402

from jedi.datamodules.replay import ReplayError  # noqa: E402


@pytest.fixture(scope="module")
def soak(tmp_path_factory) -> tuple[Path, dict]:
    out = tmp_path_factory.mktemp("soak")
    status = kill_soak.main(["--kills", "5", "--out", str(out), "--json", str(out / "soak.json")])
    return out, {"status": status, **json.loads((out / "soak.json").read_text())}


def test_five_kills_each_resume_bit_exact(soak):
    _, result = soak
    points = [k["point"] for k in result["kills"]]
    assert points[0].startswith("inside checkpoint write") and points[1].startswith("inside replay append")
    assert all(k["landed"] != "finished before the kill" for k in result["kills"][:2])  # the kill points fired
    assert [k["resumed"] for k in result["kills"]] == [True] * 5
    assert [k["bit_exact"] for k in result["kills"]] == [True] * 5, result["kills"]
    assert result["status"] == 0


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
