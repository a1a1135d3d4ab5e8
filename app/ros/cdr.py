"""A numpy CDR codec for ``trajectory_msgs/JointTrajectory``, the one message too big for rclpy's
Python objects: a 20 s trajectory at 100 Hz is 2000 point messages, about 30 ms to build and
serialise through rclpy and 25 ms to take apart, which would stall a behaviour-tree tick.

``encode_trajectory`` writes the exact bytes rclpy's ``serialize_message`` writes (plain CDR,
little endian, the layout Fast DDS uses: each primitive aligned to its size from the start of
the payload), so publishers take them as a serialised message (``publisher.publish(bytes)``)
and subscribers with ``raw=True`` hand them to ``decode_trajectory``. Tests check both against
rclpy.
"""

from __future__ import annotations

import struct
from collections.abc import Sequence
from typing import Any

import numpy as np
from numpy.typing import NDArray

from base.errors import LinkError

ENCAPSULATION = b"\x00\x01\x00\x00"  # CDR, little endian


def _pad(offset: int, size: int) -> int:
    return (-offset) % size


class _Writer:
    def __init__(self) -> None:
        self.parts: list[bytes] = []
        self.offset = 0

    def raw(self, data: bytes, align: int) -> None:
        pad = _pad(self.offset, align)
        self.parts.append(b"\x00" * pad + data)
        self.offset += pad + len(data)

    def u32(self, value: int) -> None:
        self.raw(struct.pack("<I", value), 4)

    def string(self, text: str) -> None:
        data = text.encode() + b"\x00"
        self.u32(len(data))
        self.raw(data, 1)


def encode_trajectory(
    times_s: NDArray[np.float64],
    positions: NDArray[np.float64],
    velocities: NDArray[np.float64] | None,
    joint_names: Sequence[str],
    *,
    stamp_s: float = 0.0,
    frame_id: str = "",
) -> bytes:
    """Serialised JointTrajectory: positions and velocities (T, J), no accelerations/efforts."""
    w = _Writer()
    ns = round(stamp_s * 1e9)
    w.raw(struct.pack("<iI", ns // 1_000_000_000, ns % 1_000_000_000), 4)
    w.string(frame_id)
    w.u32(len(joint_names))
    for name in joint_names:
        w.string(name)
    w.u32(len(times_s))
    head = b"".join(w.parts)
    return ENCAPSULATION + head + _points(w.offset, times_s, positions, velocities)


def _point_layout(start: int, j: int, with_vel: bool) -> tuple[list[int], int]:
    """Offsets (relative to the payload) of one point's fields, and where it ends."""
    o = start + _pad(start, 4)
    offs = [o]  # positions length
    o += 4
    o += _pad(o, 8) if j else 0
    offs.append(o)  # positions data
    o += 8 * j
    o += _pad(o, 4)
    offs.append(o)  # velocities length
    o += 4
    nv = j if with_vel else 0
    o += _pad(o, 8) if nv else 0
    offs.append(o)  # velocities data
    o += 8 * nv
    offs += [o, o + 4, o + 8, o + 12]  # accelerations len, effort len, sec, nanosec
    return offs, o + 16


def _layout(start: int, n: int, j: int, with_vel: bool) -> tuple[NDArray[np.int64], int]:
    """Payload offsets of the 8 fields of each of ``n`` regular points (j positions, j or no
    velocities, no accelerations or efforts) from ``start``, and where the last one ends."""
    # a point's layout depends only on its start offset mod 8, so two layouts cover them all
    layouts: dict[int, tuple[list[int], int]] = {}
    rows: list[list[int]] = []
    o = start
    for _ in range(n):
        key = o % 8
        if key not in layouts:
            offs, end = _point_layout(o, j, with_vel)
            layouts[key] = ([x - o for x in offs], end - o)
        rel, size = layouts[key]
        rows.append([o + x for x in rel])
        o += size
    return np.array(rows, dtype=np.int64).reshape(n, 8), o


def _points(
    start: int,
    times_s: NDArray[np.float64],
    positions: NDArray[np.float64],
    velocities: NDArray[np.float64] | None,
) -> bytes:
    n, j = positions.shape if len(positions) else (0, 0)
    if n == 0:
        return b""
    with_vel = velocities is not None
    offs, end = _layout(start, n, j, with_vel)
    base = start % 8  # lay the buffer out on the payload's own alignment
    buf = np.zeros(-(-(base + end - start) // 8) * 8, dtype=np.uint8)
    u32, f64 = buf.view("<u4"), buf.view("<f8")
    offs = offs - start + base
    u32[offs[:, 0] // 4] = j
    f64[(offs[:, 1] // 8)[:, None] + np.arange(j)] = positions
    u32[offs[:, 2] // 4] = j if with_vel else 0
    if with_vel:
        f64[(offs[:, 3] // 8)[:, None] + np.arange(j)] = velocities
    ns = np.round(np.asarray(times_s, dtype=float) * 1e9).astype(np.int64)
    u32[offs[:, 6] // 4] = (ns // 1_000_000_000).astype(np.uint32)  # sec (>= 0 here)
    u32[offs[:, 7] // 4] = (ns % 1_000_000_000).astype(np.uint32)
    return buf[base : base + end - start].tobytes()


class _Reader:
    def __init__(self, data: bytes) -> None:
        if data[:2] != b"\x00\x01":
            raise LinkError("joint_trajectory: only little-endian plain CDR is understood")
        self.data = memoryview(data)[4:]
        self.offset = 0

    def u32(self) -> int:
        self.offset += _pad(self.offset, 4)
        (value,) = struct.unpack_from("<I", self.data, self.offset)
        self.offset += 4
        return int(value)

    def i32(self) -> int:
        self.offset += _pad(self.offset, 4)
        (value,) = struct.unpack_from("<i", self.data, self.offset)
        self.offset += 4
        return int(value)

    def string(self) -> str:
        n = self.u32()
        text = bytes(self.data[self.offset : self.offset + n - 1]).decode()
        self.offset += n
        return text

    def doubles_at(self) -> tuple[int, int]:
        """(offset, count) of a float64 sequence, skipping over it."""
        n = self.u32()
        if n:
            self.offset += _pad(self.offset, 8)
        at = self.offset
        self.offset += 8 * n
        return at, n


def decode_trajectory(
    data: bytes,
) -> tuple[float, list[str], NDArray[np.float64], NDArray[np.float64], NDArray[np.float64] | None]:
    """(stamp s, joint names, times (T,), positions (T, J), velocities (T, J) or None)."""
    try:
        return _decode(data)
    except (struct.error, ValueError, IndexError) as exc:
        raise LinkError(f"joint_trajectory: cannot decode the CDR message ({exc})") from exc


def _decode(
    data: bytes,
) -> tuple[float, list[str], NDArray[np.float64], NDArray[np.float64], NDArray[np.float64] | None]:
    r = _Reader(data)
    sec, nsec = r.i32(), r.u32()
    r.string()
    names = [r.string() for _ in range(r.u32())]
    n = r.u32()
    j = len(names)
    raw = np.frombuffer(r.data, dtype=np.uint8)
    fast = _decode_regular(raw, r.offset, n, j)
    if fast is not None:
        times, pos, vel = fast
        return sec + nsec * 1e-9, names, times, pos, vel
    pos_at = np.empty(n, dtype=np.int64)
    vel_at = np.empty(n, dtype=np.int64)
    times = np.empty(n, dtype=np.float64)
    with_vel = True
    for i in range(n):
        pos_at[i], npos = r.doubles_at()
        vel_at[i], nvel = r.doubles_at()
        r.doubles_at()
        r.doubles_at()
        s, ns = r.i32(), r.u32()
        times[i] = s + ns * 1e-9
        if npos != j:
            raise LinkError(f"joint_trajectory point {i} has {npos} positions for {j} joints")
        with_vel &= nvel == j
    idx = np.arange(8 * j)
    pos = raw[pos_at[:, None] + idx].copy().view("<f8").reshape(n, j)
    vel = raw[vel_at[:, None] + idx].copy().view("<f8").reshape(n, j) if with_vel and n else None
    return (
        sec + nsec * 1e-9,
        names,
        times,
        pos.astype(np.float64),
        None if vel is None else vel.astype(np.float64),
    )


def _gather(raw: NDArray[np.uint8], at: NDArray[np.int64], width: int, dtype: str) -> Any:
    return raw[at.reshape(-1, 1) + np.arange(width)].copy().view(dtype)


def _decode_regular(
    raw: NDArray[np.uint8], start: int, n: int, j: int
) -> tuple[NDArray[np.float64], NDArray[np.float64], NDArray[np.float64] | None] | None:
    """Decode without a per-point loop when every point looks like the first (j positions, j or
    no velocities, nothing else), checked on all length fields; else None (the general path)."""
    if n == 0 or start + 8 > len(raw):
        return None
    first = start + _pad(start, 4)
    npos = int(_gather(raw, np.array([first]), 4, "<u4")[0, 0])
    vel_len_at = first + 4 + (_pad(first + 4, 8) if npos else 0) + 8 * npos
    vel_len_at += _pad(vel_len_at, 4)
    if npos != j or vel_len_at + 4 > len(raw):
        return None
    nvel = int(_gather(raw, np.array([vel_len_at]), 4, "<u4")[0, 0])
    if nvel not in (0, j):
        return None
    offs, end = _layout(start, n, j, nvel == j)
    if end > len(raw):
        return None
    lengths = _gather(raw, offs[:, [0, 2, 4, 5]], 4, "<u4").reshape(n, 4)
    if not (np.all(lengths == np.array([j, nvel, 0, 0], dtype=np.uint32))):
        return None
    pos = _gather(raw, (offs[:, 1:2] + 8 * np.arange(j)).reshape(-1), 8, "<f8").reshape(n, j)
    vel = (
        _gather(raw, (offs[:, 3:4] + 8 * np.arange(j)).reshape(-1), 8, "<f8").reshape(n, j)
        if nvel
        else None
    )
    sec = _gather(raw, offs[:, 6], 4, "<i4").reshape(n).astype(np.float64)
    nsec = _gather(raw, offs[:, 7], 4, "<u4").reshape(n).astype(np.float64)
    return (
        sec + nsec * 1e-9,
        pos.astype(np.float64),
        None if vel is None else vel.astype(np.float64),
    )
