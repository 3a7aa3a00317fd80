"""The dream as one still image: per context the real frames over the imagined ones, context first, then each step."""

from __future__ import annotations

import numpy as np
import torch
from PIL import Image, ImageDraw

from jedi.dream.contexts import Contexts

LABEL = 64  # pixels of the row-label column
HEADER = 16  # pixels of the column labels
GAP = 2  # pixels between frames (twice that between contexts)


def strip_cell(frame_hw: tuple[int, int], scale: int, i: int, row: int, j: int) -> tuple[slice, slice]:
    """Where column j of context i's row (0: real, 1: dream) lies in `dream_strip`'s image."""
    h, w = frame_hw[0] * scale, frame_hw[1] * scale
    top, left = HEADER + (2 * i + row) * (h + GAP) + i * 2 * GAP, LABEL + j * (w + GAP)
    return slice(top, top + h), slice(left, left + w)


def dream_strip(contexts: Contexts, imagined: torch.Tensor, scale: int = 2) -> np.ndarray:
    """The still image (height, width, 3) uint8: for each context a `real` row over a `dream` row.

    Columns: the n context frames (the same real frames in both rows), then the H steps; the real row is black past
    the episode's end. `imagined`: (K, H, H_img, W_img, 3) uint8, the dream's frames (for a latent plugin, the
    probe's decoding).
    """
    context = contexts.obs.permute(0, 1, 3, 4, 2).numpy()  # (K, n, H, W, 3)
    real = contexts.real_obs.permute(0, 1, 3, 4, 2).numpy()  # (K, T, H, W, 3), zeros (black) past the episode
    rows = (real, imagined.numpy())  # (K, T, H, W, 3) each
    k, n, h, w = context.shape[:4]
    columns = n + real.shape[1]
    bottom = strip_cell((h, w), scale, k - 1, 1, 0)[0].stop
    image = np.full((bottom + GAP, strip_cell((h, w), scale, 0, 0, columns - 1)[1].stop + GAP, 3), 255, np.uint8)
    for i in range(k):
        for row in (0, 1):
            for j in range(columns):
                frame = context[i, j] if j < n else rows[row][i, j - n]  # (H, W, 3)
                image[strip_cell((h, w), scale, i, row, j)] = frame.repeat(scale, axis=0).repeat(scale, axis=1)
    canvas = Image.fromarray(image)
    draw = ImageDraw.Draw(canvas)
    for j in range(columns):
        draw.text((strip_cell((h, w), scale, 0, 0, j)[1].start + 2, 3), f"c{j + 1}" if j < n else f"t={j - n + 1}",
                  fill=(0, 0, 0))
    for i in range(k):
        for row, label in enumerate(("real", "dream")):
            draw.text((4, strip_cell((h, w), scale, i, row, 0)[0].start + h * scale // 2 - 6), f"{label} {i + 1}",
                      fill=(0, 0, 0))
    return np.asarray(canvas)
