"""Parity with DIAMOND's code without DIAMOND: our side of tools/parity/diamond_parity.py against the outputs it recorded
from DIAMOND's modules (tests/data/diamond_parity.pt, `--small --record`), and a DIAMOND agent file it saved."""

from __future__ import annotations

import json
from pathlib import Path

import pytest
import torch

from jedi.cli.fit import main, make_cli
from jedi.models.diamond_state import agent_state_dict
from tools.parity import _ours as ours
from tools.parity import diamond_parity as dp
from tools.parity._inputs import SIZES, agent_frames

ROOT = Path(__file__).resolve().parents[1]

DATA = ROOT / "tests" / "data"
DEBUG, PIXEL = ROOT / "configs" / "debug.yaml", ROOT / "configs" / "ablations" / "pixel_diffusion.yaml"


@pytest.fixture(scope="module")
def record() -> dict:
    """What DIAMOND's code computed: its weights (its own names), the seed, its outputs, its structure and configs."""
    return dp.unpack(torch.load(DATA / "diamond_parity.pt", weights_only=True))


def test_our_models_compute_diamonds_numbers(record):
    # denoiser outputs, samples with and without churn, the denoising loss and its gradients, R, the actor-critic,
    # lambda-returns and two updates of imagination, for the pixel baseline and JEDI
    mine = ours.our_outputs(SIZES["small"], record["weights"], record["seed"])
    diffs = dp.differences(record["outputs"], mine, record["weights"])
    ok = dp.verdicts(diffs, mine, record["outputs"])
    assert len(diffs) == 58
    assert all(ok.values()), {k: v for k, v in diffs.items() if not ok[k]}


def test_the_configs_build_diamonds_parameters_and_weight_decay_groups(record):
    # configs/jedi.yaml and the pixel baseline at 18 actions against DIAMOND's modules at the paper's sizes
    mismatches = dp.structure_differences(record["structure"], ours.our_structure())
    assert len(mismatches) == 14 and not any(mismatches.values()), mismatches


def test_segments_are_drawn_where_diamonds_batch_sampler_draws_them(record):
    mine = ours.our_segments()
    for case, theirs in record["structure"]["segments"].items():
        assert set(mine[case]) == set(theirs), case  # e.g. never an episode's final observation as D's target
        assert dp.total_variation(mine[case], theirs) <= dp.SEGMENT_TOLERANCE, case


def test_the_configs_are_diamonds_but_for_the_papers_changes(record):
    assert dp.config_differences(record["structure"]["configs"], ours.our_configs()) == {"pixel": [], "jedi": []}


def test_a_diamond_agent_maps_onto_the_pixel_plugin_and_acts_as_in_diamonds_code(record, tmp_path):
    agent = make_cli(["--config", str(DEBUG), "--config", str(PIXEL), "--config", str(DATA / "diamond_agent.yaml"),
                      "--trainer.default_root_dir", str(tmp_path)], run=False).model
    agent.load_state_dict(agent_state_dict(torch.load(DATA / "diamond_agent.pt", weights_only=True)))  # strict
    net = agent.actor_critic.net
    hx = net.initial_state(1, "cpu")
    logits, values = [], []
    with torch.no_grad():
        for frame in agent_frames():
            lg, v, hx = net(agent.world_model.encode(frame[None, None])[:, 0], hx)
            logits.append(lg[0])
            values.append(v[0])
    torch.testing.assert_close(torch.stack(logits), record["agent_outputs"]["logits"], rtol=0, atol=1e-5)
    torch.testing.assert_close(torch.stack(values), record["agent_outputs"]["values"], rtol=0, atol=1e-5)


def test_jedi_evaluate_scores_a_diamond_agent(tmp_path):
    run = tmp_path / "diamond"
    args = ["--config", str(DEBUG), "--config", str(PIXEL), "--config", str(DATA / "diamond_agent.yaml"),
            "--ckpt_path", str(DATA / "diamond_agent.pt"), "--trainer.default_root_dir", str(run), "--episodes", "2"]
    assert main(["evaluate", *args]) == 0
    scores = json.loads((run / "scores_diamond_agent.json").read_text())  # named after the checkpoint
    assert scores["method"] == "DIAMOND" and scores["game"] == "Breakout" and len(scores["episode_returns"]) == 2
    assert main(["evaluate", *args, "--output", str(run / "scores.json")]) == 0  # the README's command for report
    assert json.loads((run / "scores.json").read_text())["episode_returns"] == scores["episode_returns"]


def test_a_diamond_agent_without_the_pixel_plugin_is_refused_in_one_line(tmp_path, capsys):
    args = ["--config", str(DEBUG), "--ckpt_path", str(DATA / "diamond_agent.pt"), "--trainer.default_root_dir",
            str(tmp_path / "run")]
    assert main(["evaluate", *args]) == 2
    lines = capsys.readouterr().err.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("jedi evaluate: error:") and "pixel_diffusion" in lines[0], lines
    assert not (tmp_path / "run" / "scores.json").exists()
