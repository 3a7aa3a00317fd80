"""The dream as a video: per context a row of the real continuation beside the imagined frames, each step's action,
predicted reward and termination written under them; MP4 through imageio-ffmpeg, else an animated GIF."""

from __future__ import annotations

import importlib.util
from pathlib import Path

import numpy as np
import torch
from PIL import Image, ImageDraw

from jedi.dream.contexts import Contexts
from jedi.dream.rollout import Dream
from jedi.envs.gif import save_gif

CAPTION = 24  # pixels of text under each frame, and of the header


def _panel(frame: np.ndarray, scale: int, caption: str) -> np.ndarray:
    """A frame (H, W, 3) uint8 upscaled `scale` times, over a caption strip."""
    big = frame.repeat(scale, axis=0).repeat(scale, axis=1)  # (sH, sW, 3)
    strip = Image.new("RGB", (big.shape[1], CAPTION), (20, 20, 20))
    ImageDraw.Draw(strip).text((3, 6), caption, fill=(230, 230, 230))
    return np.concatenate([big, np.asarray(strip)], axis=0)


def _header(width: int, half: int, imagined_title: str) -> np.ndarray:
    """The column titles over the rows: `real` and the imagined column's."""
    strip = Image.new("RGB", (width, CAPTION), (0, 0, 0))
    draw = ImageDraw.Draw(strip)
    draw.text((3, 6), "real", fill=(255, 255, 255))
    draw.text((half + 3, 6), imagined_title, fill=(255, 255, 255))
    return np.asarray(strip)


def dream_frames(dream: Dream, contexts: Contexts, imagined: torch.Tensor, imagined_title: str,
                 scale: int = 4) -> np.ndarray:
    """The video's frames (n + H, height, width, 3) uint8: the n context frames (real on both sides), then H steps.

    `imagined`: the imagined frames as uint8 (K, H, H_img, W_img, 3), decoded by the probe for a latent plugin.
    """
    context = contexts.obs.permute(0, 1, 3, 4, 2).numpy()  # (K, n, H, W, 3)
    real = contexts.real_obs.permute(0, 1, 3, 4, 2).numpy()  # (K, H, H, W, 3)
    imagined = imagined.numpy()
    k, n = context.shape[:2]
    horizon = real.shape[1]
    blank = np.zeros_like(real[0, 0])
    frames = []
    for t in range(n + horizon):
        rows = []
        for i in range(k):
            if t < n:
                left = right = _panel(context[i, t], scale, f"context {t + 1}/{n}")
            else:
                s = t - n
                ended = s >= int(contexts.real_length[i])
                real_caption = "episode over" if ended else (
                    f"real r={contexts.real_reward[i, s]:+.0f}" + (" end" if contexts.real_terminated[i, s] else ""))
                left = _panel(blank if ended else real[i, s], scale, real_caption)
                right = _panel(imagined[i, s], scale, f"t={s + 1} a={int(dream.action[i, s])} "
                                                      f"r={float(dream.reward[i, s]):+.2f} end={float(dream.end[i, s]):.2f}")
            rows.append(np.concatenate([left, np.full((left.shape[0], 4, 3), 80, np.uint8), right], axis=1))
        body = np.concatenate(rows, axis=0)
        frames.append(np.concatenate([_header(body.shape[1], left.shape[1] + 4, imagined_title), body], axis=0))
    return np.stack(frames)


def write_video(path: Path, frames: np.ndarray, fps: int = 4) -> Path:
    """Write frames (T, H, W, 3) uint8 as MP4 when imageio-ffmpeg is installed (the `dream` extra), else as a GIF
    next to `path`; returns the file written."""
    path.parent.mkdir(parents=True, exist_ok=True)
    if importlib.util.find_spec("imageio") and importlib.util.find_spec("imageio_ffmpeg"):
        import imageio.v2 as imageio

        pad_h, pad_w = (-frames.shape[1]) % 16, (-frames.shape[2]) % 16  # H.264 wants multiples of 16
        padded = np.pad(frames, ((0, 0), (0, pad_h), (0, pad_w), (0, 0)))
        out = path.with_suffix(".mp4")
        with imageio.get_writer(out, fps=fps, codec="libx264", quality=8, macro_block_size=16) as writer:
            for frame in padded:
                writer.append_data(frame)
        return out
    out = path.with_suffix(".gif")
    save_gif(out, frames, fps)
    return out
