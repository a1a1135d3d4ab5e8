"""What a simulated excavator reports: RTK at 10 Hz, encoders at 100 Hz, LiDAR at 10 Hz, load.

Paper section 5: RTK with centimetre accuracy at 10 Hz, joint angles at 100 Hz with 0.1 degree
accuracy, a Livox Mid-100 at 10 Hz. Noise comes from counter-based streams (``sim.noise``), so a
reading depends only on the seed, the machine and its time stamp, never on who asked first.
"""

from __future__ import annotations

import functools
import math
import weakref
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import NDArray

from sim import noise
from sim.lidar import LazyPointCloud, LidarConfig, scan, sensor_rotation
from skills.machine_port import BasePose, PointCloud


@dataclass(frozen=True)
class RtkConfig:
    horizontal_noise_m: float = 0.01  # "centimetre positioning accuracy"
    vertical_noise_m: float = 0.02
    heading_noise_rad: float = math.radians(0.1)  # dual-antenna heading
    tilt_noise_rad: float = math.radians(0.05)  # IMU roll / pitch


@dataclass(frozen=True)
class FrameState:
    """True state captured at a 10 Hz frame: base pose, its rotation and the swing angle.

    The LiDAR's pose follows from these only when a scan is actually computed.
    """

    frame: int
    stamp_s: float
    base: tuple[float, float, float, float, float, float]  # x, y, z, roll, pitch, yaw
    base_rot: tuple[float, ...]  # row-major 3 x 3, base to map
    swing_rad: float
    mount_m: tuple[float, float, float]
    tilt_deg: float

    @functools.cached_property
    def sensor_pose(self) -> tuple[tuple[float, float, float], NDArray[np.float64]]:
        return lidar_pose(self.base[:3], self.base_rot, self.swing_rad, self.mount_m, self.tilt_deg)


class SensorSuite:
    """Readings of one machine, cached per frame (10 Hz) and per step (100 Hz)."""

    def __init__(
        self,
        seed: int,
        machine_index: int,
        lidar: LidarConfig,
        rtk: RtkConfig,
        encoder_noise_rad: float,
    ) -> None:
        self.seed = seed
        self.index = machine_index
        self.lidar = lidar
        self.rtk = rtk
        self.encoder_noise_rad = encoder_noise_rad
        self.encoders = noise.NoiseStream(seed, noise.stream_key(machine_index, noise.ENCODERS), 4)
        self.rtk_noise = noise.NoiseStream(
            seed, noise.stream_key(machine_index, noise.RTK), 6, block_size=256
        )
        self.load_noise = noise.NoiseStream(
            seed, noise.stream_key(machine_index, noise.LOAD), 1, block_size=256
        )
        self.r_samples = lidar.range_samples()
        self._fix: tuple[int, BasePose] | None = None
        self._cloud: tuple[int, Any] | None = None

    def encoder_noise(self, step: int) -> list[float]:
        sig = self.encoder_noise_rad
        n = self.encoders.sample(step)
        return [sig * n[0], sig * n[1], sig * n[2], sig * n[3]]

    def rtk_fix(self, frame: FrameState) -> BasePose:
        """The RTK/IMU pose of a frame (cached: the same frame gives the same object)."""
        if self._fix is not None and self._fix[0] == frame.frame:
            return self._fix[1]
        e = self.rtk_noise.sample(frame.frame)
        x, y, z, roll, pitch, yaw = frame.base
        c = self.rtk
        fix = BasePose(
            x + c.horizontal_noise_m * e[0],
            y + c.horizontal_noise_m * e[1],
            z + c.vertical_noise_m * e[2],
            roll + c.tilt_noise_rad * e[3],
            pitch + c.tilt_noise_rad * e[4],
            _wrap(yaw + c.heading_noise_rad * e[5]),
            frame.stamp_s,
        )
        self._fix = (frame.frame, fix)
        return fix

    def load_estimate(self, frame: int, load_m3: float) -> float:
        """Bucket load from cylinder pressures: about 3 % (1 sigma) off, exact when empty."""
        if load_m3 <= 0.0:
            return 0.0
        return max(0.0, load_m3 * (1.0 + 0.03 * self.load_noise.sample(frame)[0]))

    def cloud(
        self,
        frame: FrameState,
        surface_factory: Callable[[], object],
        make_lazy: Callable[[float, Callable[[], NDArray[np.float32]]], PointCloud],
    ) -> PointCloud:
        """The frame's scan: computed on first access of its points (or now if ``eager``)."""
        cached = self.cached_cloud()
        if cached is not None and cached[0] == frame.frame:
            return cached[1]
        surface = surface_factory()
        cfg, r_k = self.lidar, self.r_samples
        seed, key = self.seed, noise.stream_key(self.index, noise.LIDAR)

        def produce() -> NDArray[np.float32]:
            g = noise.generator(seed, key, frame.frame)
            origin, rot = frame.sensor_pose
            return scan(surface, origin, rot, cfg, g, r_k)  # type: ignore[arg-type]

        if cfg.eager:
            cloud: PointCloud = LazyPointCloud(frame.stamp_s, produce)
            cloud.evaluate()  # type: ignore[attr-defined]
            self._cloud = (frame.frame, cloud)
        else:
            # held weakly: a lazy cloud nobody keeps is dropped and never ray-cast
            cloud = make_lazy(frame.stamp_s, produce)
            self._cloud = (frame.frame, weakref.ref(cloud))
        return cloud

    def cached_cloud(self) -> tuple[int, PointCloud] | None:
        if self._cloud is None:
            return None
        frame, held = self._cloud
        cloud = held() if isinstance(held, weakref.ref) else held
        return None if cloud is None else (frame, cloud)

    def set_cached_cloud(self, frame: int, points: NDArray[np.float32], stamp_s: float) -> None:
        pts = np.array(points, dtype=np.float32)
        self._cloud = (frame, LazyPointCloud(stamp_s, lambda: pts))


def lidar_pose(
    base_xyz: tuple[float, ...],
    base_rot: tuple[float, ...],
    swing: float,
    mount: tuple[float, float, float],
    tilt_deg: float,
) -> tuple[tuple[float, float, float], NDArray[np.float64]]:
    """Origin and rotation (sensor to map) of the cab-mounted LiDAR: it turns with the swing."""
    c, s = math.cos(swing), math.sin(swing)
    mx, my, mz = mount
    px, py, pz = c * mx - s * my, s * mx + c * my, mz
    r = base_rot
    origin = (
        base_xyz[0] + r[0] * px + r[1] * py + r[2] * pz,
        base_xyz[1] + r[3] * px + r[4] * py + r[5] * pz,
        base_xyz[2] + r[6] * px + r[7] * py + r[8] * pz,
    )
    base_r = np.array(r).reshape(3, 3)
    local = sensor_rotation(0.0, math.radians(tilt_deg), swing)
    return origin, base_r @ local


def _wrap(a: float) -> float:
    return (a + math.pi) % (2.0 * math.pi) - math.pi
