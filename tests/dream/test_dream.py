"""`jedi dream`: contexts, the rollout, the probe decoder, the numbers and the video, on a real tiny Catch run."""

from __future__ import annotations

import copy
import json
import math
import shutil
from pathlib import Path

import numpy as np
import pytest
import torch
from PIL import Image

from jedi.agent.agent import Agent
from jedi.datamodules.replay import EpisodeReplay, replay_at_checkpoint
from jedi.dream.contexts import sample_contexts
from jedi.dream.fidelity import dream_metrics
from jedi.dream.probe import Probe, split_frames, train_probe
from jedi.dream.rollout import dream
from jedi.dream.strip import GAP, HEADER, LABEL, dream_strip, strip_cell
from jedi.dream.video import CAPTION
from tests.helpers import fill, jedi


@pytest.fixture(scope="module")
def catch_run(tiny_catch_run, tmp_path_factory) -> Path:
    """A copy of the shared tiny Catch run (2 epochs, 32x32 frames, 8x8x8 latents), which `jedi dream` writes into."""
    return Path(shutil.copytree(tiny_catch_run, tmp_path_factory.mktemp("dream") / "run"))


@pytest.fixture(scope="module")
def loaded(catch_run) -> tuple[Agent, EpisodeReplay]:
    checkpoint = torch.load(catch_run / "checkpoints" / "last.ckpt", weights_only=True)
    agent = Agent.load_from_checkpoint(catch_run / "checkpoints" / "last.ckpt", map_location="cpu", weights_only=True)
    return agent.eval(), replay_at_checkpoint(catch_run, checkpoint)


def test_contexts_are_real_frames_and_the_real_continuation_that_followed_them(tmp_path):
    replay = EpisodeReplay(tmp_path)
    fill(replay, [3, 9])  # frame(e, t): channel 0 is the episode + 1, channel 1 the time; action t % 3, reward t
    contexts = sample_contexts(replay, np.random.default_rng(0), count=20, n=4, horizon=5)
    for i in range(20):
        episode = int(contexts.obs[i, 0, 0, 0, 0]) - 1
        start = int(contexts.obs[i, 0, 1, 0, 0])
        steps = (3, 9)[episode]
        assert contexts.obs[i, :, 1, 0, 0].tolist() == list(range(start, start + 4))
        assert contexts.action[i].tolist() == [t % 3 for t in range(start, start + 3)]
        m = int(contexts.real_length[i])
        assert m == min(5, steps - (start + 3))
        assert contexts.real_obs[i, :m, 1, 0, 0].tolist() == list(range(start + 4, start + 4 + m))
        assert contexts.real_reward[i, :m].tolist() == [float(t) for t in range(start + 3, start + 3 + m)]
        assert not contexts.real_obs[i, m:].any() and not contexts.valid[i, m:].any()
    assert {int(c) - 1 for c in contexts.obs[:, 0, 0, 0, 0]} == {0, 1}  # the 3-step episode has 4 frames: usable


def test_imagined_states_differ_when_the_actions_differ_and_not_when_they_are_the_same(loaded):
    agent, replay = loaded
    # two epochs leave D's zero-initialised layers near zero, so its output hardly depends on the actions yet:
    # a copy with every weight drawn at random is a D that reads its inputs
    agent = copy.deepcopy(agent)
    generator = torch.Generator().manual_seed(5)
    for p in agent.world_model.dynamics.parameters():
        p.data = torch.randn(p.shape, generator=generator) * 0.2
    contexts = sample_contexts(replay, np.random.default_rng(1), count=3, n=4, horizon=4)

    def states(actions: list[int]) -> torch.Tensor:
        return dream(agent.world_model, agent.actor_critic.net, contexts, 4, actions, torch.Generator().manual_seed(0)).z

    left, left_again, right = states([0]), states([0]), states([2])
    assert left.shape == (3, 4, *agent.world_model.dynamics.state_shape)
    assert torch.equal(left, left_again)
    assert (left - right).abs().mean() > 0.01 * left.abs().mean()  # 1% of the states' size, per step on average


def test_real_actions_are_the_replays_while_the_episode_lasts(loaded):
    agent, replay = loaded
    contexts = sample_contexts(replay, np.random.default_rng(2), count=8, n=4, horizon=6)
    out = dream(agent.world_model, agent.actor_critic.net, contexts, 6, "real", torch.Generator().manual_seed(0))
    valid = contexts.valid
    assert torch.equal(out.action[valid], contexts.real_action[valid])


def test_rs_reward_and_end_along_the_dream_are_r_reading_the_context_then_the_imagined_states(loaded):
    agent, replay = loaded
    agent = copy.deepcopy(agent)  # an R with every weight drawn at random reads its states and actions (2 epochs: hardly)
    generator = torch.Generator().manual_seed(6)
    for p in agent.world_model.reward_end.parameters():
        p.data = torch.randn(p.shape, generator=generator) * 0.2
    contexts = sample_contexts(replay, np.random.default_rng(2), count=8, n=4, horizon=6)
    out = dream(agent.world_model, agent.actor_critic.net, contexts, 6, "real", torch.Generator().manual_seed(0))
    r, n = agent.world_model.reward_end, contexts.obs.shape[1]
    states = torch.cat([out.context_z, out.z], dim=1)  # (8, n + 6, *S): z_0 .. z_{n-1}, then the imagined ones
    actions = torch.cat([contexts.action, out.action], dim=1)  # (8, n - 1 + 6): the action taken at each state
    with torch.no_grad():  # R over the whole sequence in one pass, its recurrent state carried from the first state
        reward_logits, end_logits, _ = r(states[:, :-1], actions, states[:, 1:] if r.pair else None)
    # the same float32 computation batched otherwise: within sqrt(eps) of probabilities of at most 1 (a step, an
    # action or the burnt-in context off moves them by ~1e-2)
    tolerance = dict(rtol=0, atol=torch.finfo(torch.float32).eps ** 0.5)
    torch.testing.assert_close(out.reward_p, reward_logits[:, n - 1:].softmax(-1), **tolerance)
    torch.testing.assert_close(out.end, end_logits[:, n - 1:].softmax(-1)[..., 1], **tolerance)


def test_the_probe_decodes_held_out_frames_better_than_their_mean_frame_and_leaves_the_agent_unchanged(loaded):
    agent, replay = loaded
    before = {k: v.clone() for k, v in agent.state_dict().items()}
    probe, report = train_probe(agent.world_model, replay, steps=300, seed=0)
    # the bound: the mean training frame, which knows nothing of the latent, for every held-out frame
    assert report.held_out_mse < 0.9 * report.mean_frame_mse
    assert report.held_out_frames > 0
    after = agent.state_dict()
    assert all(torch.equal(before[k], after[k]) for k in before)
    assert not any(p.requires_grad and p.grad is not None for p in agent.parameters())


def test_the_probe_trains_on_the_nhwc_latents_of_a_channels_last_agent(loaded):
    agent, replay = loaded  # torch's CPU backward crashed on NHWC latents (configs/catch.yaml sets channels_last)
    nhwc = copy.deepcopy(agent).to(memory_format=torch.channels_last)
    frame = torch.as_tensor(replay.episode(0)["obs"][:1]).permute(0, 3, 1, 2)[None]  # (1, 1, 3, H, W)
    assert nhwc.world_model.encode(frame)[:, 0].is_contiguous(memory_format=torch.channels_last)
    lines = []
    probe, report = train_probe(nhwc.world_model, replay, steps=20, seed=0, log=lines.append, log_every_s=0)
    assert report.steps == 20 and np.isfinite(report.held_out_mse)
    assert len(lines) == 20 and lines[-1].startswith("probe decoder: update 20/20, loss ")  # progress, every update


def test_the_dreams_latent_error_and_psnr_are_its_imagined_states_against_the_real_continuation(loaded):
    """Recomputed here in float64: the real states are E's of the real frames that followed each context; the
    latent error of step t, the imagined states' squared error over the real states' variance; PSNR, the decoded
    imagined (and, the probe's floor, the decoded real) frames against the real ones."""
    agent, replay = loaded
    contexts = sample_contexts(replay, np.random.default_rng(3), count=6, n=4, horizon=5)
    out = dream(agent.world_model, agent.actor_critic.net, contexts, 5, "real", torch.Generator().manual_seed(0))
    probe = Probe(agent.world_model.dynamics)
    metrics = dream_metrics(out, contexts, probe)
    valid = contexts.valid  # (6, 5)
    eps = torch.finfo(torch.float32).eps
    with torch.no_grad():
        each = agent.world_model.encode(contexts.real_obs[valid][:, None])[:, 0]  # each real frame alone
    torch.testing.assert_close(out.real_z[valid], each, rtol=0, atol=eps ** 0.5 * each.abs().max())
    real_z, z = out.real_z.double(), out.z.double()
    variance = real_z[valid].var()
    # float32 sums of n terms are within n eps of the float64 ones (relative), n the states' or the frames' size
    latent_tolerance = real_z[valid].numel() * eps
    psnr_tolerance = 10 / math.log(10) * contexts.real_obs[0, 0].numel() * eps  # dB, from the MSE's relative error
    for t in range(5):
        rows = valid[:, t]
        if not rows.any():
            assert metrics["latent_error"][t] is None and metrics["psnr"][t] is None
            continue
        error = ((z[rows, t] - real_z[rows, t]) ** 2).flatten(1).mean(1).mean() / variance
        assert metrics["latent_error"][t] == pytest.approx(float(error), rel=latent_tolerance) and error > 0
        real = contexts.real_obs[rows, t].double() / 255  # (k, 3, H, W) in [0, 1]
        with torch.no_grad():
            for name, states in (("psnr", out.z[rows, t]), ("probe_psnr", out.real_z[rows, t])):
                decoded = (probe(states).double() + 1) / 2
                psnr = (10 * torch.log10(1 / ((decoded - real) ** 2).flatten(1).mean(1))).mean()
                assert metrics[name][t] == pytest.approx(float(psnr), abs=psnr_tolerance), (name, t)
    assert metrics["real_steps"] == valid.sum(0).tolist()


def test_r_that_never_predicts_an_event_scores_the_base_rate_and_an_oracle_recalls_every_event(loaded):
    agent, replay = loaded
    contexts = sample_contexts(replay, np.random.default_rng(4), count=32, n=4, horizon=6)
    out = dream(agent.world_model, agent.actor_critic.net, contexts, 6, "real", torch.Generator().manual_seed(0))
    real_class = contexts.real_reward.sign().long() + 1  # (K, H) in {0, 1, 2}
    assert (contexts.valid & (real_class != 1)).any() and (contexts.valid & contexts.real_terminated.bool()).any()
    probe = Probe(agent.world_model.dynamics)
    out.reward_p, out.end = torch.nn.functional.one_hot(torch.ones_like(real_class), 3).float(), torch.zeros_like(out.end)
    never = dream_metrics(out, contexts, probe)  # R predicts "no reward, no termination" everywhere
    assert never["reward_agreement"] == never["reward_agreement_base"] and never["reward_recall"] == 0.0
    assert never["end_agreement"] == never["end_agreement_base"] and never["end_recall"] == 0.0
    assert min(v for v in never["end_agreement_base"] if v is not None) < 1.0
    out.reward_p, out.end = torch.nn.functional.one_hot(real_class, 3).float(), contexts.real_terminated.clone()
    oracle = dream_metrics(out, contexts, probe)
    assert oracle["reward_recall"] == oracle["end_recall"] == 1.0
    assert oracle["reward_events"] == int((contexts.valid & (real_class != 1)).sum()) == never["reward_events"]
    assert all(v == 1.0 for v in oracle["end_agreement"] if v is not None)


def test_jedi_dream_writes_a_video_of_the_context_and_horizon_and_the_numbers(catch_run):
    done = jedi("dream", str(catch_run), "--horizon", "6", "--contexts", "2", "--probe-steps", "50", "--probe-batch", "16",
                "--metric-contexts", "8", "--tensorboard")
    assert "probe decoder: held-out MSE" in done.stdout
    doc = json.loads((catch_run / "dream" / "dream_last.json").read_text())
    video = Path(doc["video"])
    assert video.parent == catch_run / "dream" and video.suffix in (".gif", ".mp4")
    assert doc["decoded_by_probe"] and len(doc["latent_error"]) == 6 and doc["probe"]["steps"] == 50
    assert doc["probe"]["batch_size"] == 16
    # two columns of 32x32 frames at 8x (256 px) and a 4 px gap; a header, then per context a frame + caption
    width, height = 2 * 256 + 4, CAPTION + 2 * (256 + CAPTION)
    if video.suffix == ".gif":
        with Image.open(video) as image:
            assert image.n_frames == 4 + 6  # the 4 context frames, then the 6 imagined steps
            assert image.size == (width, height)
    else:
        import imageio.v2 as imageio

        with imageio.get_reader(video, format="FFMPEG") as reader:
            count, first = reader.count_frames(), reader.get_data(0)
        assert count == 4 + 6
        assert first.shape == (height + (-height) % 16, width + (-width) % 16, 3)  # padded to H.264's 16
    with Image.open(doc["still"]) as still:  # 2 contexts x (real, dream) rows of 4 + 6 frames at 4x (128 px)
        # each frame followed by a gap, and twice the gap between the two contexts
        assert still.size == (LABEL + 10 * (128 + GAP), HEADER + 4 * (128 + GAP) + 2 * GAP)
    again = jedi("dream", str(catch_run), "--horizon", "2", "--contexts", "1", "--metric-contexts", "2")
    assert f"probe decoder: {catch_run / 'dream' / 'probe_last.pt'}" in again.stdout  # cached, not retrained
    from tensorboard.backend.event_processing.event_accumulator import EventAccumulator

    events = EventAccumulator(str(catch_run / "tensorboard"), size_guidance={"images": 0})
    events.Reload()
    assert "dream/last" in events.Tags()["images"]


def test_the_probe_holds_out_whole_episodes_or_the_end_of_a_single_one(tmp_path):
    replay = EpisodeReplay(tmp_path / "two")
    fill(replay, [5, 9, 9])  # frame(e, t): channel 0 is the episode + 1, channel 1 the time
    train, held = split_frames(replay, held_out=0.34)
    assert set(train[:, 0, 0, 0].tolist()) == {1, 2} and set(held[:, 0, 0, 0].tolist()) == {3}  # episodes, whole
    assert len(held) == 10  # the held-out episode's 9 steps and its first frame
    single = EpisodeReplay(tmp_path / "one")
    fill(single, [19], close_last=False)  # one unfinished episode of 20 frames
    train, held = split_frames(single, held_out=0.1)
    assert train[:, 1, 0, 0].tolist() == list(range(18)) and held[:, 1, 0, 0].tolist() == [18, 19]


def test_a_cached_probe_of_another_decoder_layout_is_retrained_not_a_crash(loaded, tmp_path, capsys):
    from argparse import Namespace
    from dataclasses import asdict

    from jedi.cli.dream import probe_for

    agent, replay = loaded
    args = Namespace(retrain_probe=False, probe_steps=5, probe_batch=4, seed=0)
    probe, report = probe_for(tmp_path, Path("last.ckpt"), agent, replay, args)
    state = probe.state_dict()
    key = next(k for k in state if k.endswith("weight") and state[k].dim() == 4)
    state[key] = torch.zeros(*state[key].shape[:-1], state[key].shape[-1] + 1)  # a layout this decoder cannot take
    torch.save({"state_dict": state, "report": asdict(report)}, tmp_path / "dream" / "probe_last.pt")
    capsys.readouterr()
    again, _ = probe_for(tmp_path, Path("last.ckpt"), agent, replay, args)
    assert "another decoder layout" in capsys.readouterr().out
    assert again.state_dict()[key].shape == probe.state_dict()[key].shape  # a new probe of this layout ...
    cached = torch.load(tmp_path / "dream" / "probe_last.pt", weights_only=True)["state_dict"]
    assert cached[key].shape == probe.state_dict()[key].shape  # ... written over the stale cache


def test_the_still_shows_the_context_in_both_rows_then_the_real_and_the_imagined_frames(tmp_path):
    replay = EpisodeReplay(tmp_path)
    fill(replay, [6, 9])  # frame(e, t): channel 0 is the episode + 1, channel 1 the time
    contexts = sample_contexts(replay, np.random.default_rng(1), count=3, n=4, horizon=4)
    imagined = torch.randint(0, 256, (3, 4, 64, 64, 3), dtype=torch.uint8, generator=torch.Generator().manual_seed(0))
    image = dream_strip(contexts, imagined, scale=2)
    up = lambda frame: np.asarray(frame).repeat(2, axis=0).repeat(2, axis=1)  # noqa: E731
    assert (contexts.real_length < 4).any()  # some real row runs past its episode's end
    for i in range(3):
        for j in range(4):
            context = up(contexts.obs[i, j].permute(1, 2, 0))
            assert (image[strip_cell((64, 64), 2, i, 0, j)] == context).all()
            assert (image[strip_cell((64, 64), 2, i, 1, j)] == context).all()
        for t in range(4):
            real = up(contexts.real_obs[i, t].permute(1, 2, 0)) if t < contexts.real_length[i] else 0
            assert (image[strip_cell((64, 64), 2, i, 0, 4 + t)] == real).all()
            assert (image[strip_cell((64, 64), 2, i, 1, 4 + t)] == up(imagined[i, t])).all()


def test_a_missing_checkpoint_is_a_one_line_error(tmp_path):
    done = jedi("dream", str(tmp_path), check=False)
    assert done.returncode == 2
    (line,) = done.stderr.strip().splitlines()
    assert line.startswith("jedi dream: error: ") and "last.ckpt" in line


def test_held_keys_name_the_ale_action():
    from jedi.dream.play import action_for

    breakout = ["NOOP", "FIRE", "RIGHT", "LEFT"]
    assert action_for({"space"}, breakout) == 1 and action_for({"left"}, breakout) == 3
    assert action_for(set(), breakout) == 0 and action_for({"up", "right"}, breakout) == 0  # no UPRIGHT in Breakout
    full = ["NOOP", "FIRE", "UP", "RIGHT", "LEFT", "DOWN", "UPRIGHT", "UPLEFT", "DOWNRIGHT", "DOWNLEFT", "UPFIRE",
            "RIGHTFIRE", "LEFTFIRE", "DOWNFIRE", "UPRIGHTFIRE", "UPLEFTFIRE", "DOWNRIGHTFIRE", "DOWNLEFTFIRE"]
    assert full[action_for({"up", "right", "space"}, full)] == "UPRIGHTFIRE"
    assert full[action_for({"down", "left"}, full)] == "DOWNLEFT"


def test_interactive_play_takes_the_actions_of_a_scripted_key_sequence_headless(loaded, monkeypatch):
    pygame = pytest.importorskip("pygame")
    from jedi.dream.play import WorldModelGame, play

    monkeypatch.setenv("SDL_VIDEODRIVER", "dummy")  # no display: SDL draws into memory
    agent, replay = loaded
    key = pygame.event.Event
    ticks = iter([[key(pygame.KEYDOWN, key=pygame.K_RIGHT)], [], [key(pygame.KEYUP, key=pygame.K_RIGHT),
                  key(pygame.KEYDOWN, key=pygame.K_LEFT)], [key(pygame.KEYUP, key=pygame.K_LEFT)],
                  [key(pygame.KEYDOWN, key=pygame.K_ESCAPE)]])
    contexts = sample_contexts(replay, np.random.default_rng(4), 1, 4, 1)
    game = WorldModelGame(agent.world_model, Probe(agent.world_model.dynamics), contexts, torch.Generator().manual_seed(0))
    frames, shown = [], []  # each step's imagined frame, and the window's pixels at each flip
    step, flip = game.step, pygame.display.flip
    monkeypatch.setattr(game, "step", lambda action: frames.append(step(action)) or frames[-1])
    monkeypatch.setattr(pygame.display, "flip", lambda: shown.append(
        pygame.surfarray.array3d(pygame.display.get_surface()).swapaxes(0, 1)) or flip())
    taken = play(game, ["LEFT", "NOOP", "RIGHT"], scale=3, fps=1000, events=lambda: next(ticks))
    assert taken == [2, 2, 0, 1] and game.steps == 4  # right, still right, left, nothing held: NOOP
    assert len(shown) == len(frames) == 4
    for (frame, _, _), window in zip(frames, shown, strict=True):  # the window shows the imagined frame at 3x
        big = frame.repeat(3, axis=0).repeat(3, axis=1)
        assert window.shape == (big.shape[0] + 24, big.shape[1], 3) and np.array_equal(window[:big.shape[0]], big)
