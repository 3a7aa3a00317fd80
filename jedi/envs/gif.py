"""Animated GIFs of frames: the recorded test episodes, the dream video's fallback, TensorBoard's video image."""

from __future__ import annotations

from pathlib import Path
from typing import BinaryIO

import numpy as np
from PIL import Image


def save_gif(target: Path | BinaryIO, frames: np.ndarray, fps: int) -> None:
    """Write frames (T, H, W, 3) uint8 as an endlessly looping GIF at `fps` frames per second to a path or stream."""
    images = [Image.fromarray(frame) for frame in frames]
    images[0].save(target, format="GIF", save_all=True, append_images=images[1:], duration=int(1000 / fps), loop=0)
