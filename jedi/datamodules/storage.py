"""A file-backed array that grows by appending: the replay's frames and step data live in these."""

from __future__ import annotations

import os
from pathlib import Path

import numpy as np

FIRST_ITEMS = 1024  # a new file's first chunk; each later one doubles the file ...
GROWTH_BYTES = 64 * 2**20  # ... up to this much at a time


class StorageFullError(RuntimeError):
    """A replay file could not grow (full disk, quota, file-size limit); the message names the file."""


class AppendOnlyArray:
    """Items of one dtype and shape in a raw file, memory-mapped, grown in chunks as items are written.

    The array has no length of its own: the owner keeps the logical length (and so may ignore a tail
    written after its last checkpoint). Rows below that length are never rewritten by appending.
    Each chunk's disk space is allocated when the file grows (`posix_fallocate`): a write into a sparse memory
    map on a full disk kills the process with SIGBUS, an allocation fails with a StorageFullError instead.
    """

    def __init__(self, path: Path, dtype: np.dtype | str, item_shape: tuple[int, ...] = ()) -> None:
        self.path = Path(path)
        self.dtype = np.dtype(dtype)
        self.item_shape = tuple(item_shape)
        self.item_bytes = self.dtype.itemsize * int(np.prod(self.item_shape, dtype=np.int64))
        self.max_chunk = max(1, GROWTH_BYTES // self.item_bytes)
        self.path.parent.mkdir(parents=True, exist_ok=True)
        self.path.touch(exist_ok=True)
        self._map: np.memmap | None = None
        self._remap()

    @property
    def capacity(self) -> int:
        """Items the file holds now."""
        return 0 if self._map is None else len(self._map)

    def _remap(self) -> None:
        """Map the whole file (after it was created or grown)."""
        items = self.path.stat().st_size // self.item_bytes
        if self._map is not None:
            self._map.flush()
        self._map = np.memmap(self.path, self.dtype, "r+", shape=(items, *self.item_shape)) if items else None

    def reserve(self, n: int) -> None:
        """Make room for items [0, n): the file doubles (1024 items at first, at most 64 MB at a time), its disk
        space allocated."""
        if n <= self.capacity:
            return
        items = max(n, self.capacity + min(max(self.capacity, FIRST_ITEMS), self.max_chunk))
        start, size = self.capacity * self.item_bytes, items * self.item_bytes
        try:
            with self.path.open("r+b") as f:
                if hasattr(os, "posix_fallocate"):
                    os.posix_fallocate(f.fileno(), start, size - start)
                else:  # macOS: a sparse file, as before
                    f.truncate(size)
        except OSError as e:
            raise StorageFullError(f"{self.path}: cannot grow the replay file to {size / 2**20:.1f} MB ({e.strerror})") from None
        self._remap()

    def write(self, start: int, values: np.ndarray) -> None:
        """Write items [start, start + len(values))."""
        self.reserve(start + len(values))
        self._map[start : start + len(values)] = values

    def read(self, index: np.ndarray | slice) -> np.ndarray:
        """Items at `index` (a slice or an integer array of any shape), copied out of the map."""
        if self._map is None:
            raise IndexError(f"{self.path} holds no items")
        return np.asarray(self._map[index])

    def flush(self) -> None:
        """Write dirty pages to disk."""
        if self._map is not None:
            self._map.flush()
