"""Counter-based sensor noise: sample k of a stream is the same whenever and however often drawn.

Each stream is a ``numpy.random.Generator`` over ``Philox`` keyed by (world seed, stream key);
block ``b`` starts at counter ``(0, b, 0, 0)``, so blocks never overlap. Because a sample depends
only on the seed, the stream and its index, the simulator needs no random state in checkpoints
and a LiDAR scan computed lazily (later, or never) leaves every other stream untouched.
"""

from __future__ import annotations

import numpy as np

ENCODERS, RTK, LIDAR, LOAD = 1, 2, 3, 4


def stream_key(machine_index: int, stream: int) -> int:
    return machine_index * 16 + stream


def generator(seed: int, key: int, index: int) -> np.random.Generator:
    """A fresh generator for item ``index`` (one LiDAR frame, one RTK fix) of stream ``key``."""
    bits = np.random.Philox(
        key=np.array([seed, key], dtype=np.uint64),
        counter=np.array([0, index, 0, 0], dtype=np.uint64),
    )
    return np.random.Generator(bits)


class NoiseStream:
    """Standard normal vectors of ``width`` per index, drawn a block at a time."""

    __slots__ = ("_block", "_block_no", "block_size", "key", "seed", "width")

    def __init__(self, seed: int, key: int, width: int, block_size: int = 1024) -> None:
        self.seed = seed
        self.key = key
        self.width = width
        self.block_size = block_size
        self._block_no = -1
        self._block: list[list[float]] = []

    def sample(self, index: int) -> list[float]:
        b, k = divmod(index, self.block_size)
        if b != self._block_no:
            g = generator(self.seed, self.key, b)
            self._block = g.standard_normal((self.block_size, self.width)).tolist()
            self._block_no = b
        return self._block[k]
