"""`format_duration`: the one format of every duration a run prints (progress lines, ETAs, the CPU estimate)."""

from __future__ import annotations

UNITS = (("d", 86400), ("h", 3600), ("m", 60), ("s", 1))


def format_duration(seconds: float) -> str:
    """`3d04h`, `1h02m`, `3m05s` or `12s`: the largest unit and the next, zero-padded, like a clock."""
    seconds = int(round(seconds))
    for (unit, size), (next_unit, next_size) in zip(UNITS, UNITS[1:], strict=False):
        if seconds >= size:
            return f"{seconds // size}{unit}{seconds % size // next_size:02d}{next_unit}"
    return f"{seconds}s"
