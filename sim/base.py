"""The undercarriage: a unicycle on two tracks, standing on the terrain by a plane fit.

Commands ``(v, omega)`` from a ``BaseTracker`` are clipped to the model's travel speed and turn
rate, split into left/right track speeds, matched to travel-motor currents by the track valve
table (paper section 4.3) and turned back into track speeds by the plant (dead band, first-order
lag). The pose integrates exactly along an arc. z, roll and pitch come from a least-squares plane
through the terrain heights under both tracks, so the arm works in a tilted base frame.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from base.geometry import Pose2D
from sim.terrain import Terrain
from skills.catalogue import MachineModel
from skills.controllers import ValveTable, track_table


@dataclass(frozen=True)
class BaseParams:
    lag_s: float = 0.3  # travel motors respond slower than the arm
    dead_band_ma: float = 200.0
    max_current_ma: float = 600.0
    samples_per_track: int = 5  # terrain samples along each track for the plane fit


class BaseDrive:
    """Base state (pose, track speeds) and its terrain attitude."""

    def __init__(self, model: MachineModel, pose: Pose2D, params: BaseParams) -> None:
        self.model = model
        self.params = params
        self.table: ValveTable = track_table(
            model, dead_band_ma=params.dead_band_ma, max_current_ma=params.max_current_ma
        )
        self.half_gauge = model.track_gauge_m / 2.0
        self.x, self.y, self.yaw = float(pose.x), float(pose.y), float(pose.heading_rad)
        self.v_left = self.v_right = 0.0
        self.cur_left = self.cur_right = 0.0
        self.gain = 1.0
        self.z = self.roll = self.pitch = 0.0
        self.rot: tuple[float, ...] = (1.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 1.0)
        n = params.samples_per_track
        xs = np.linspace(-model.track_length_m / 2, model.track_length_m / 2, n)
        self._local = np.array([(x, s * self.half_gauge) for s in (-1.0, 1.0) for x in xs])
        design = np.column_stack([np.ones(len(self._local)), self._local])
        self._pinv = np.linalg.pinv(design)  # (3, 2n): heights -> (z0, dz/dx, dz/dy)
        self._fit_key: tuple[float, float, float, int] | None = None

    @property
    def moving(self) -> bool:
        return self.v_left != 0.0 or self.v_right != 0.0

    def pose2d(self) -> Pose2D:
        return Pose2D(self.x, self.y, self.yaw)

    def command(self, v: float, omega: float) -> None:
        """Set the travel-motor currents for a (v, omega) request (clipped to the model)."""
        m = self.model
        v = max(-m.travel_speed_m_s, min(m.travel_speed_m_s, v))
        omega = max(-m.turn_rate_rad_s, min(m.turn_rate_rad_s, omega))
        self.cur_left = self.table.current_for(v - omega * self.half_gauge)
        self.cur_right = self.table.current_for(v + omega * self.half_gauge)

    def stop(self) -> None:
        self.cur_left = self.cur_right = 0.0
        self.v_left = self.v_right = 0.0

    def step(self, dt: float, alpha: float) -> None:
        """Track plant and exact unicycle integration over one step."""
        t = self.table
        tl = t.velocity_for(self.cur_left) * self.gain
        tr = t.velocity_for(self.cur_right) * self.gain
        self.v_left += (tl - self.v_left) * alpha
        self.v_right += (tr - self.v_right) * alpha
        if abs(self.v_left) < 1e-6 and abs(self.v_right) < 1e-6 and tl == 0.0 and tr == 0.0:
            self.v_left = self.v_right = 0.0
            return
        v = 0.5 * (self.v_left + self.v_right)
        w = (self.v_right - self.v_left) / (2.0 * self.half_gauge)
        if abs(w) < 1e-9:
            self.x += v * dt * math.cos(self.yaw)
            self.y += v * dt * math.sin(self.yaw)
        else:
            y2 = self.yaw + w * dt
            self.x += v / w * (math.sin(y2) - math.sin(self.yaw))
            self.y -= v / w * (math.cos(y2) - math.cos(self.yaw))
            self.yaw = (y2 + math.pi) % (2.0 * math.pi) - math.pi

    def fit(self, terrain: Terrain, *, force: bool = False) -> None:
        """Plane fit of the terrain under the tracks (only when the pose or terrain changed)."""
        key = (self.x, self.y, self.yaw, terrain.version)
        if key == self._fit_key and not force:
            return
        self._fit_key = key
        c, s = math.cos(self.yaw), math.sin(self.yaw)
        lx, ly = self._local[:, 0], self._local[:, 1]
        pts = np.column_stack([self.x + c * lx - s * ly, self.y + s * lx + c * ly])
        z0, bx, by = (float(v) for v in self._pinv @ terrain.height_at(pts))
        norm = math.sqrt(1.0 + bx * bx + by * by)
        self.z = z0
        self.pitch = -math.atan(bx)
        self.roll = math.asin(max(-1.0, min(1.0, by / norm)))
        self.rot = rotation_rows(self.roll, self.pitch, self.yaw)


def rotation_rows(roll: float, pitch: float, yaw: float) -> tuple[float, ...]:
    """Row-major Rz(yaw) Ry(pitch) Rx(roll) (REP-103: positive pitch turns x towards -z), as
    nine floats: the base's 100 Hz step reads it element by element, faster than an array."""
    cr, sr, cp, sp, cy, sy = (
        math.cos(roll),
        math.sin(roll),
        math.cos(pitch),
        math.sin(pitch),
        math.cos(yaw),
        math.sin(yaw),
    )
    return (
        cy * cp,
        cy * sp * sr - sy * cr,
        cy * sp * cr + sy * sr,
        sy * cp,
        sy * sp * sr + cy * cr,
        sy * sp * cr - cy * sr,
        -sp,
        cp * sr,
        cp * cr,
    )
