"""`jedi dream RUN`: roll a run's world model from real replay contexts; write the video, the numbers and a table."""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

import numpy as np
import torch
from PIL import Image

from jedi.agent.agent import Agent
from jedi.cli.fit import set_cpu_threads
from jedi.datamodules.replay import replay_at_checkpoint
from jedi.dream.contexts import sample_contexts
from jedi.dream.fidelity import dream_metrics
from jedi.dream.probe import Probe, ProbeReport, frames_to_uint8, load_probe, save_probe, train_probe
from jedi.dream.rollout import ActionSource, dream
from jedi.dream.strip import dream_strip
from jedi.dream.tensorboard_video import add_video
from jedi.dream.video import dream_frames, write_video
from jedi.run.checkpoints import CheckpointError, checkpoint_path, load_checkpoint_file
from jedi.run.scores import write_json_atomic


def build_parser() -> argparse.ArgumentParser:
    """The `jedi dream` argument parser."""
    p = argparse.ArgumentParser(prog="jedi dream", description="Roll a run's world model forward from real replay "
                                "contexts and write, side by side, the real continuation and the imagined frames.")
    p.add_argument("run", type=Path, help="a run directory (config.yaml, checkpoints/, replay/)")
    p.add_argument("--ckpt", default="last", help="checkpoint: a name in RUN/checkpoints (last, epoch0010) or a path")
    p.add_argument("--horizon", type=int, default=15, help="imagined steps (default: %(default)s, DIAMOND's horizon)")
    p.add_argument("--contexts", type=int, default=4, help="real contexts dreamt from, one row each (default: %(default)s)")
    p.add_argument("--actions", default="policy",
                   help="policy (the agent's), real (the replay's while the episode lasts) or comma-separated actions")
    p.add_argument("--metric-contexts", type=int, default=64,
                   help="contexts the numbers are averaged over (default: %(default)s)")
    p.add_argument("--probe-steps", type=int, default=1500, help="probe-decoder updates on first use (default: %(default)s)")
    p.add_argument("--probe-batch", type=int, default=64, help="frames per probe-decoder update (default: %(default)s)")
    p.add_argument("--retrain-probe", action="store_true", help="train the probe decoder again even if one is cached")
    p.add_argument("--output", type=Path, help="directory for the video and JSON (default: RUN/dream)")
    p.add_argument("--tensorboard", action="store_true", help="also add the video to the run's TensorBoard")
    p.add_argument("--fps", type=int, default=4, help="video frames per second (default: %(default)s)")
    p.add_argument("--seed", type=int, default=0, help="contexts, policy and sampler seed (default: %(default)s)")
    p.add_argument("--interactive", action="store_true",
                   help="play in the world model in a pygame window (the `dream` extra): arrows/space act, Esc quits")
    return p


def action_meanings(run_dir: Path) -> list[str]:
    """The names of the run's game's actions (ALE's), from the game its config.yaml trains on."""
    import yaml

    from jedi.envs import make_env

    data = yaml.safe_load((run_dir / "config.yaml").read_text())["data"]
    env = make_env(data["game"], **(data.get("env") or {}))
    try:
        return list(env.unwrapped.get_action_meanings())
    finally:
        env.close()


def action_source(text: str) -> ActionSource:
    """`policy`, `real` or a list of integer actions from `--actions`."""
    if text in ("policy", "real"):
        return text
    try:
        return [int(a) for a in text.split(",")]
    except ValueError:
        raise ValueError(f"--actions: policy, real or comma-separated integers, got {text!r}") from None


def probe_for(run_dir: Path, ckpt: Path, agent: Agent, replay, args) -> tuple[Probe, ProbeReport | None]:
    """The run's probe decoder for this checkpoint: cached in `RUN/dream` (whatever --output), else trained now."""
    dynamics = agent.world_model.dynamics
    path = run_dir / "dream" / f"probe_{ckpt.stem}.pt"
    identity = Probe(dynamics)
    if identity.pixels:  # the states are frames: nothing to train or cache
        return identity, None
    if path.is_file() and not args.retrain_probe:
        try:
            probe, report = load_probe(path, dynamics)
        except RuntimeError:  # load_state_dict: a cache written for another decoder layout
            print(f"probe decoder: {path} was saved for another decoder layout; training a new one", flush=True)
        else:
            print(f"probe decoder: {path} (held-out MSE {report.held_out_mse:.4f}, mean frame {report.mean_frame_mse:.4f})")
            return probe, report
    print(f"probe decoder: training {args.probe_steps} updates on {run_dir / 'replay'} (E's latents detached) ...", flush=True)
    probe, report = train_probe(agent.world_model, replay, steps=args.probe_steps, batch_size=args.probe_batch,
                                 seed=args.seed, log=lambda line: print(line, flush=True))
    save_probe(path, probe, report)
    print(f"probe decoder: held-out MSE {report.held_out_mse:.4f} (the mean frame: {report.mean_frame_mse:.4f}) -> {path}")
    return probe, report


def table(metrics: dict) -> str:
    """The per-step numbers as a text table."""
    keys = ("latent_error", "psnr", "ssim", "probe_psnr", "reward_agreement", "reward_agreement_base",
            "end_agreement", "end_agreement_base")
    heads = ("latent_error", "psnr", "ssim", "probe_psnr", "reward", "reward_base", "end", "end_base")
    lines = ["step  real " + " ".join(f"{k:>12}" for k in heads)]
    for t in range(metrics["steps"]):
        cells = [metrics[k][t] for k in keys]
        lines.append(f"{t + 1:>4} {metrics['real_steps'][t]:>5} "
                     + " ".join(f"{c:>12.3f}" if c is not None else f"{'-':>12}" for c in cells))
    recall = lambda k: "-" if metrics[f"{k}_recall"] is None else f"{metrics[f'{k}_recall']:.2f}"  # noqa: E731
    lines.append(f"R on the real events: {recall('reward')} of {metrics['reward_events']} nonzero rewards, "
                 f"{recall('end')} of {metrics['end_events']} terminations (`_base`: always predicting none)")
    return "\n".join(lines)


def run(args: argparse.Namespace) -> int:
    """Load, dream, write; returns the exit status."""
    if args.horizon < 1 or args.contexts < 1 or args.metric_contexts < 1:
        raise ValueError("--horizon, --contexts and --metric-contexts must be >= 1")
    actions = action_source(args.actions)
    set_cpu_threads()
    ckpt = checkpoint_path(args.run, args.ckpt)
    checkpoint = load_checkpoint_file(ckpt)
    agent = Agent.load_from_checkpoint(ckpt, map_location="cpu", weights_only=True).eval()
    replay = replay_at_checkpoint(args.run, checkpoint)
    out_dir = args.output or args.run / "dream"
    probe, report = probe_for(args.run, ckpt, agent, replay, args)
    n = agent.world_model.dynamics.num_conditioning
    rng = np.random.default_rng(args.seed)
    generator = torch.Generator().manual_seed(args.seed)
    net = agent.actor_critic.net
    if args.interactive:
        from jedi.dream.play import WorldModelGame, play

        game = WorldModelGame(agent.world_model, probe, sample_contexts(replay, rng, 1, n, 1), generator)
        taken = play(game, action_meanings(args.run))
        print(f"played {len(taken)} imagined steps")
        return 0
    shown = sample_contexts(replay, rng, args.contexts, n, args.horizon)
    shown_dream = dream(agent.world_model, net, shown, args.horizon, actions, generator)
    measured = sample_contexts(replay, rng, args.metric_contexts, n, args.horizon)
    metrics = dream_metrics(dream(agent.world_model, net, measured, args.horizon, actions, generator), measured, probe)
    with torch.no_grad():
        decoded = probe(shown_dream.z.flatten(0, 1))  # (K H, 3, H, W)
    imagined = frames_to_uint8(decoded).view(*shown_dream.z.shape[:2], *decoded.shape[-2:], 3)  # (K, H, H, W, 3)
    title = "imagined (pixels)" if probe.pixels else "imagined latents, decoded by the probe"
    frames = dream_frames(shown_dream, shown, imagined, title, scale=max(1, 256 // imagined.shape[-2]))
    video = write_video(out_dir / f"dream_{ckpt.stem}", frames, fps=args.fps)
    still = out_dir / f"dream_{ckpt.stem}.png"
    Image.fromarray(dream_strip(shown, imagined, scale=max(1, 128 // imagined.shape[-2]))).save(still)
    doc = {"run": str(args.run), "checkpoint": str(ckpt), "method": agent.method, "horizon": args.horizon,
           "actions": args.actions, "seed": args.seed, "decoded_by_probe": not probe.pixels,
           "probe": None if report is None else vars(report), "video": str(video), "still": str(still),
           **metrics}
    write_json_atomic(out_dir / f"dream_{ckpt.stem}.json", doc)
    if args.tensorboard:
        add_video(args.run / "tensorboard", f"dream/{ckpt.stem}", frames, fps=args.fps)
    print(table(metrics))
    print(f"wrote {video} ({len(frames)} frames of {frames.shape[2]}x{frames.shape[1]}), {still} and "
          f"{out_dir / f'dream_{ckpt.stem}.json'}")
    return 0


def main(argv: list[str] | None = None) -> int:
    """Entry point of `jedi dream`; bad input gives a one-line error and exit status 2."""
    args = build_parser().parse_args(argv)
    try:
        return run(args)
    except (CheckpointError, ValueError, FileNotFoundError) as e:
        print(f"jedi dream: error: {e}", file=sys.stderr)
        return 2
