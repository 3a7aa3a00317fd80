"""A video in a run's TensorBoard: an animated GIF image summary (what `SummaryWriter.add_video` writes, without moviepy)."""

from __future__ import annotations

import io
from pathlib import Path

import numpy as np

from jedi.envs.gif import save_gif


def add_video(log_dir: Path, tag: str, frames: np.ndarray, fps: int = 4, step: int = 0) -> None:
    """Append frames (T, H, W, 3) uint8 as an animated image under `tag` to the TensorBoard logs in `log_dir`."""
    from tensorboard.compat.proto.summary_pb2 import Summary
    from torch.utils.tensorboard import SummaryWriter

    buffer = io.BytesIO()
    save_gif(buffer, frames, fps)
    image = Summary.Image(height=frames.shape[1], width=frames.shape[2], colorspace=3,
                          encoded_image_string=buffer.getvalue())
    writer = SummaryWriter(str(log_dir))
    try:
        writer.file_writer.add_summary(Summary(value=[Summary.Value(tag=tag, image=image)]), step)
    finally:
        writer.close()
