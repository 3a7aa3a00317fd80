"""The probe decoder: latent -> frame, trained on a run's replay with E's latents detached, so the agent never changes.

It shows what a JEDI latent holds (E is trained only by denoising and reward gradients, never to reconstruct); the
frames of a dream are decoded by it, so they picture what the imagined latents hold, not what D drew.
"""

from __future__ import annotations

import time
from collections.abc import Callable
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import Any

import numpy as np
import torch
from torch import nn

from jedi.datamodules.replay import EpisodeReplay
from jedi.models.decoder import Decoder
from jedi.models.dynamics import PixelDiffusion
from jedi.models.encoder import to_pixels
from jedi.run.checkpoints import load_checkpoint_file
from jedi.run.scores import write_json_atomic


@dataclass
class ProbeReport:
    """How well the probe decodes latents of held-out replay frames (pixels in [-1, 1])."""

    steps: int
    batch_size: int
    train_mse: float  # the last 50 updates' mean loss
    held_out_mse: float  # on frames of episodes the probe never saw
    mean_frame_mse: float  # predicting the training frames' mean frame for every held-out frame: the bar to beat
    held_out_frames: int


def frames_to_uint8(pixels: torch.Tensor) -> torch.Tensor:
    """Pixels in [-1, 1] (..., 3, H, W) -> uint8 frames (..., H, W, 3)."""
    return pixels.clamp(-1, 1).add(1).mul(127.5).round().to(torch.uint8).movedim(-3, -1)


def episode_frames(replay: EpisodeReplay, episodes: np.ndarray) -> torch.Tensor:
    """Every frame of the given episodes, uint8 (N, 3, H, W)."""
    frames = np.concatenate([replay.episode(int(k))["obs"] for k in episodes])  # (N, H, W, 3)
    return torch.as_tensor(frames).permute(0, 3, 1, 2).contiguous()


def split_frames(replay: EpisodeReplay, held_out: float) -> tuple[torch.Tensor, torch.Tensor]:
    """(training frames, held-out frames), uint8 (N, 3, H, W) and (M, 3, H, W): the last `held_out` fraction of the
    replay's episodes held out (at least one); a replay of one episode (a long game's first) holds out the last
    `held_out` fraction of its frames."""
    k = len(replay.lengths)
    if k >= 2:
        cut = kept(k, held_out)
        return episode_frames(replay, np.arange(cut)), episode_frames(replay, np.arange(cut, k))
    frames = episode_frames(replay, np.arange(k))  # (N, 3, H, W)
    if len(frames) < 2:
        raise ValueError("the probe decoder needs a replay of at least 2 frames (the last ones are held out)")
    cut = kept(len(frames), held_out)
    return frames[:cut], frames[cut:]


def kept(n: int, held_out: float) -> int:
    """How many of n items (episodes or frames) train the probe: all but the last `held_out` fraction, 1 to n - 1."""
    return min(n - 1, max(1, int(round(n * (1 - held_out)))))


@torch.no_grad()
def encode_frames(world_model: Any, frames: torch.Tensor, device: torch.device, chunk: int = 256) -> torch.Tensor:
    """E's latents (N, *S) of uint8 frames (N, 3, H, W), `chunk` frames at a time, without gradient."""
    return torch.cat([world_model.encode(part.to(device)[:, None])[:, 0] for part in frames.split(chunk)])


class Probe(nn.Module):
    """States -> frames: a Decoder mirroring E for a latent plugin; the identity for a pixel plugin (its states are frames)."""

    def __init__(self, dynamics: Any) -> None:
        super().__init__()
        self.pixels = isinstance(dynamics, PixelDiffusion)
        self.decoder = None if self.pixels else Decoder(tuple(dynamics.encoder_channels),
                                                             tuple(dynamics.encoder_downsample), stem=dynamics.encoder_stem)

    def forward(self, states: torch.Tensor) -> torch.Tensor:
        """States (B, *S) -> pixels (B, 3, H, W) in [-1, 1]."""
        # NCHW: the latents of a channels_last agent are NHWC, and torch's CPU backward of the decoder on them crashes
        return states if self.pixels else self.decoder(states.contiguous())


def train_probe(world_model: Any, replay: EpisodeReplay, steps: int = 1500, batch_size: int = 64, lr: float = 1e-3,
                held_out: float = 0.1, seed: int = 0, log: Callable[[str], None] | None = None,
                log_every_s: float = 30.0) -> tuple[Probe, ProbeReport | None]:
    """A probe trained `steps` Adam updates on E's detached latents of the replay's training episodes, and its report.

    `log` receives a progress line (update, loss, ETA) every `log_every_s` seconds.
    """
    probe = Probe(world_model.dynamics)
    if probe.pixels:  # nothing to train
        return probe, None
    device = next(world_model.parameters()).device
    probe.to(device)
    frames, held = split_frames(replay, held_out)  # (N, 3, H, W), (M, 3, H, W)
    latents = encode_frames(world_model, frames, device)  # (N, *S) once: no gradient ever reaches E
    generator = torch.Generator().manual_seed(seed)
    optimizer = torch.optim.Adam(probe.parameters(), lr=lr)
    losses = []
    start = last = time.perf_counter()
    for i in range(steps):
        idx = torch.randint(0, len(frames), (batch_size,), generator=generator)  # (B,)
        loss = nn.functional.mse_loss(probe(latents[idx]), to_pixels(frames[idx].to(device)))  # (B, *S) -> (B, 3, H, W)
        optimizer.zero_grad(set_to_none=True)
        loss.backward()
        optimizer.step()
        losses.append(loss.item())
        if log is not None and time.perf_counter() - last >= log_every_s:
            last = time.perf_counter()
            eta = (last - start) / (i + 1) * (steps - i - 1)
            log(f"probe decoder: update {i + 1}/{steps}, loss {np.mean(losses[-50:]):.4f}, ETA {eta:.0f}s")
    with torch.no_grad():
        target = to_pixels(held.to(device))  # (M, 3, H, W)
        decoded = torch.cat([probe(z) for z in encode_frames(world_model, held, device).split(256)])  # (M, 3, H, W)
        mean_frame = to_pixels(frames.to(device)).mean(0, keepdim=True)  # (1, 3, H, W)
        report = ProbeReport(steps=steps, batch_size=batch_size, train_mse=float(np.mean(losses[-50:])),
                             held_out_mse=float(nn.functional.mse_loss(decoded, target)),
                             mean_frame_mse=float(nn.functional.mse_loss(mean_frame.expand_as(target), target)),
                             held_out_frames=len(held))
    return probe.eval(), report


def save_probe(path: Path, probe: Probe, report: ProbeReport) -> None:
    """The probe's weights and report, written atomically (`torch.save` to a temporary file, then a rename)."""
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_name(f".{path.name}.tmp")
    torch.save({"state_dict": probe.state_dict(), "report": asdict(report)}, tmp)
    tmp.replace(path)
    write_json_atomic(path.with_suffix(".json"), asdict(report))


def load_probe(path: Path, dynamics: Any) -> tuple[Probe, ProbeReport]:
    """A probe saved by `save_probe` (weights_only)."""
    saved = load_checkpoint_file(path)
    probe = Probe(dynamics)
    probe.load_state_dict(saved["state_dict"])
    return probe.eval(), ProbeReport(**saved["report"])
