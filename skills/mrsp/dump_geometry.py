"""Where the bucket opens for a dump (paper 4.1.3): its pin, the drop point and the clearances.

A dump target's x, y is where the load should land (the bucket centre as it opens); the pin is
put so the bucket centre is over it at the nominal opening, and raised as needed so the opening
bucket (the teeth swing a bucket length below the pin) clears what lies below it.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from base.geometry import FloatArray
from base.tasks import DumpMode
from skills.catalogue import MachineModel
from skills.kinematics import planar_inverse
from skills.machine_port import BasePose, TruckBed
from skills.mrsp.dig_motion import CURLED_PITCH_RAD
from skills.mrsp.frames import level_to_map, map_to_level

OPEN_PITCH_RAD = -math.pi / 2  # opened 90 deg from curled: teeth straight down
GROUND_OPEN_PITCH_RAD = -math.pi + math.radians(60.0)  # opened 60 deg: well past the release
DROP_OPENING_RAD = math.radians(40.0)  # nominal opening where the load leaves (the sim's default)
RELEASE_RANGE_RAD = (math.radians(20.0), math.radians(90.0))  # it leaves somewhere in here
DUMP_RAISE_M = 5.0  # how far above its lowest allowed height a release point may go
# a dump pin this far off in any direction must still be reachable
DUMP_REACH_SLACK_M = 0.15
DUMP_WHY = (
    f"the bucket cannot turn from curled to open ({math.degrees(OPEN_PITCH_RAD):.0f} deg "
    f"pitch) there within the joint ranges, up to {DUMP_RAISE_M:.0f} m higher"
)


@dataclass(frozen=True)
class DumpTarget:
    """Where the bucket opens: its pin, held still while it opens (level frame and map), and
    the drop point, where the bucket's centre is when the load leaves."""

    mode: DumpMode
    x_b: float
    y_b: float
    z_b: float
    x_map: float
    y_map: float
    z_map: float
    clearance_z_m: float  # map height the bucket keeps while swinging
    drop_x_map: float
    drop_y_map: float
    open_pitch_rad: float = OPEN_PITCH_RAD
    truck_id: str | None = None
    spot_height_m: float = math.nan  # truck mode: load height at the chosen spot

    @property
    def swing_rad(self) -> float:
        return math.atan2(self.y_b, self.x_b)

    @property
    def radius_m(self) -> float:
        return math.hypot(self.x_b, self.y_b)


def drop_offset_m(model: MachineModel, opening_rad: float) -> float:
    """Radial offset of the bucket centre from the pin, opened ``opening_rad`` from curled."""
    return -0.5 * model.bucket_m * math.cos(opening_rad)


def pins_for_drops(model: MachineModel, drops_level_xy: FloatArray) -> FloatArray:
    """Pin xy (N, 2) that puts the bucket centre over each drop point at the nominal opening."""
    rho = np.maximum(np.hypot(drops_level_xy[:, 0], drops_level_xy[:, 1]), 1e-9)
    out = -drop_offset_m(model, DROP_OPENING_RAD)
    return drops_level_xy * ((rho + out) / rho)[:, None]


def release_span(model: MachineModel, pins_xy: FloatArray) -> tuple[FloatArray, FloatArray]:
    """Both ends (N, 2) of where the bucket centre can be while the load leaves."""
    rho = np.maximum(np.hypot(pins_xy[:, 0], pins_xy[:, 1]), 1e-9)
    ends = [pins_xy * ((rho + drop_offset_m(model, a)) / rho)[:, None] for a in RELEASE_RANGE_RAD]
    return ends[0], ends[1]


def sweep_clearance_z(
    model: MachineModel,
    base: BasePose,
    pins_xy: FloatArray,
    obstacle_fn: Callable[[FloatArray], FloatArray],
    margin_m: float,
    n: int = 9,
) -> FloatArray:
    """Lowest level-frame pin height at each pin (N, 2) so the teeth clear ``obstacle_fn``
    (map xy (M, 2) -> map z) by ``margin_m`` while the bucket opens: from curled (teeth level
    with the pin, a bucket length nearer the machine) to open (teeth a bucket length below)."""
    rho = np.maximum(np.hypot(pins_xy[:, 0], pins_xy[:, 1]), 1e-9)
    u = pins_xy / rho[:, None]
    need = np.full(len(pins_xy), -np.inf)
    for th in np.linspace(CURLED_PITCH_RAD, OPEN_PITCH_RAD, n):
        teeth = pins_xy + model.bucket_m * math.cos(th) * u
        xy_map = level_to_map(base, np.column_stack([teeth, np.zeros(len(teeth))]))[:, :2]
        ground = np.asarray(obstacle_fn(xy_map), float) - base.z
        need = np.maximum(need, ground + margin_m - model.bucket_m * math.sin(th))
    return need


def lowest_dump_height(
    model: MachineModel, xy_level: FloatArray, z_min: FloatArray, step_m: float = 0.1
) -> FloatArray:
    """Lowest pin height >= ``z_min`` (within ``DUMP_RAISE_M``) at which the bucket can open at
    each level-frame spot; NaN where none."""
    dz = np.arange(0.0, DUMP_RAISE_M + 1e-9, step_m)
    z = z_min[:, None] + dz[None, :]
    pins = np.stack(
        [
            np.broadcast_to(xy_level[:, None, 0], z.shape),
            np.broadcast_to(xy_level[:, None, 1], z.shape),
            z,
        ],
        axis=-1,
    )
    ok = dump_reachable(model, pins.reshape(-1, 3)).reshape(z.shape)
    first = np.argmax(ok, axis=1)
    return np.where(ok.any(axis=1), z[np.arange(len(z)), first], np.nan)


def dump_reachable(model: MachineModel, pins_level: FloatArray) -> NDArray[np.bool_]:
    """Whether the bucket can stand curled and open (and in between) with its pin at each point,
    and ``DUMP_REACH_SLACK_M`` around it: a target on the very edge of the workspace would be
    lost to the base's tilt or the controller's tracking error."""
    r = np.hypot(pins_level[:, 0], pins_level[:, 1])
    z = pins_level[:, 2]
    ok = np.ones(len(r), dtype=bool)
    e = DUMP_REACH_SLACK_M
    for dr, dz in ((0.0, 0.0), (e, 0.0), (-e, 0.0), (0.0, e), (0.0, -e)):
        for pitch in np.linspace(CURLED_PITCH_RAD, OPEN_PITCH_RAD, 7):
            tr = r + dr + model.bucket_m * math.cos(pitch)
            tz = z + dz + model.bucket_m * math.sin(pitch)
            ok &= planar_inverse(model, tr, tz, pitch)[3]
    return ok


def make_target(
    mode: DumpMode,
    base: BasePose,
    model: MachineModel,
    pin: FloatArray,
    drop_xy: FloatArray,
    *,
    pts: FloatArray | None,
    margin_m: float,
    truck: TruckBed | None = None,
    spot_m: float = math.nan,
) -> DumpTarget:
    """The target with the swing clearance: rails, and what the points show along the way."""
    r = math.hypot(pin[0], pin[1])
    clear = float(pin[2]) + base.z
    if pts is not None and len(pts):
        lv = map_to_level(base, pts)
        band = np.abs(np.hypot(lv[:, 0], lv[:, 1]) - r) <= 1.5 * model.bucket_m
        if band.any():
            clear = max(clear, float(lv[band, 2].max()) + base.z + margin_m)
    if truck is not None:
        clear = max(clear, truck.rail_z_m + margin_m)
    m = level_to_map(base, pin[None, :])[0]
    d = level_to_map(base, np.array([[drop_xy[0], drop_xy[1], 0.0]]))[0]
    return DumpTarget(
        mode,
        float(pin[0]),
        float(pin[1]),
        float(pin[2]),
        float(m[0]),
        float(m[1]),
        float(m[2]),
        clear,
        float(d[0]),
        float(d[1]),
        truck_id=truck.truck_id if truck else None,
        spot_height_m=spot_m,
    )
