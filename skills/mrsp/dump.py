"""Dump targets by dump mode (paper 4.1.3): fixed, floating or truck."""

from __future__ import annotations

import math
from dataclasses import replace

import numpy as np
from numpy.typing import ArrayLike

from base.errors import PlanningError
from base.geometry import FloatArray
from base.tasks import DumpMode, DumpSpec
from skills.catalogue import MachineModel
from skills.heightmap import finite_points
from skills.machine_port import BasePose, PointCloud, TruckBed
from skills.mrsp.dump_geometry import (
    DUMP_WHY,
    GROUND_OPEN_PITCH_RAD,
    DumpTarget,
    lowest_dump_height,
    make_target,
    pins_for_drops,
    sweep_clearance_z,
)
from skills.mrsp.frames import base_to_level, level_to_map, map_to_level
from skills.mrsp.obstacles import obstacle_heights, with_fresh_heap
from skills.mrsp.options import DEFAULT_OPTIONS, MrspOptions
from skills.mrsp.truck_dump import truck_target

Point3 = tuple[float, float, float]


def dump_target(
    spec: DumpSpec | DumpMode,
    base: BasePose,
    model: MachineModel,
    *,
    points_map: ArrayLike | PointCloud | None = None,
    truck: TruckBed | None = None,
    plan_point_map: Point3 | None = None,
    point_base_m: Point3 | None = None,
    bucket_load_t: float | None = None,
    options: MrspOptions = DEFAULT_OPTIONS,
) -> DumpTarget | None:
    """Where to open the bucket this cycle, by dump mode (paper 4.1.3).

    * fixed: ``point_base_m`` (or the spec's) in ``base_link``, the same point every cycle;
    * floating: ``plan_point_map`` (or the spec's point nearest the base) in the map;
    * truck: the lowest spot of ``truck``'s bed seen in ``points_map``, reachable, with every
      place the load may leave the bucket clear of the rails by ``options.rail_margin_m``;
      ``None`` when no truck is spotted (the caller waits). With ``bucket_load_t`` it refuses
      a load that would take the truck past its maximum payload.

    A point's x, y is where the load should land (the bucket centre as it opens); its z is the
    lowest pin height wanted. The pin is raised as needed so the opening bucket (the teeth
    swing a bucket length below the pin) clears the ground, rails and load by
    ``options.dump_margin_m`` and the arm can open it there. Raises ``PlanningError`` when the
    target cannot be reached.
    """
    mode = spec.mode if isinstance(spec, DumpSpec) else DumpMode(spec)
    pts = None if points_map is None else finite_points(points_map)[0]
    if mode is DumpMode.TRUCK:
        if truck is None:
            return None
        check_payload(truck, bucket_load_t)
        return truck_target(base, model, pts, truck, options)
    if mode is DumpMode.FIXED:
        level = _fixed_point(spec, base, point_base_m)
    else:
        level = _floating_point(spec, base, plan_point_map)
    # over a spoil heap the bucket need only open past the load's release (40 deg), not to
    # 90 deg as over a bed whose rails the whole release span must clear
    target = _point_target(mode, base, model, pts, level, options.dump_margin_m)
    return replace(target, open_pitch_rad=GROUND_OPEN_PITCH_RAD)


def check_payload(truck: TruckBed, bucket_load_t: float | None) -> None:
    """Raise when the bucket's load would take the truck past its maximum payload."""
    if bucket_load_t is None or truck.max_payload_t <= 0.0:
        return
    if truck.payload_t + bucket_load_t > truck.max_payload_t + 1e-9:
        raise PlanningError(
            f"truck '{truck.truck_id}' is full: {truck.payload_t:.1f} t aboard "
            f"plus {bucket_load_t:.1f} t in the bucket is over its maximum "
            f"payload of {truck.max_payload_t:.1f} t; wait for the next truck"
        )


def _fixed_point(
    spec: DumpSpec | DumpMode, base: BasePose, point_base_m: Point3 | None
) -> FloatArray:
    p = point_base_m or (spec.point_base_m if isinstance(spec, DumpSpec) else None)
    if p is None:
        raise PlanningError("fixed dump mode needs a point in the base frame (point_base_m)")
    if not all(math.isfinite(v) for v in p):
        raise PlanningError(f"fixed dump point must be finite, got {p}")
    return base_to_level(base, np.array([p], dtype=float))[0]


def _floating_point(
    spec: DumpSpec | DumpMode, base: BasePose, plan_point_map: Point3 | None
) -> FloatArray:
    if plan_point_map is not None:
        cands = np.array([plan_point_map], dtype=float)
    elif isinstance(spec, DumpSpec) and spec.points_map_m:
        cands = np.array(spec.points_map_m, dtype=float)
    else:
        raise PlanningError("floating dump mode needs a map point from the plan (plan_point_map)")
    if not np.isfinite(cands).all():
        raise PlanningError(f"floating dump point must be finite, got {cands.tolist()}")
    level = map_to_level(base, cands)
    return level[int(np.argmin(np.hypot(level[:, 0], level[:, 1])))]


def _point_target(
    mode: DumpMode,
    base: BasePose,
    model: MachineModel,
    pts: FloatArray | None,
    level: FloatArray,
    margin_m: float,
) -> DumpTarget:
    pin_xy = pins_for_drops(model, level[None, :2])[0]
    drop_map = level_to_map(base, np.array([[level[0], level[1], 0.0]]))[:, :2]
    # out of the LiDAR's view the ground is taken level with the machine's
    obstacles = with_fresh_heap(
        obstacle_heights(pts, unseen_z=base.z), drop_map, model.bucket_heaped_m3
    )
    sweep = sweep_clearance_z(model, base, pin_xy[None, :], obstacles, margin_m)[0]
    z_min = max(float(level[2]), sweep, -base.z + model.bucket_m + margin_m)
    z = lowest_dump_height(model, pin_xy[None, :], np.array([z_min]))[0]
    if not math.isfinite(z):
        raise PlanningError(
            f"{mode.value} dump point ({level[0]:.2f}, {level[1]:.2f}, "
            f"{z_min:.2f}) m (level base frame) is out of reach: {DUMP_WHY}"
        )
    pin = np.array([*pin_xy, z])
    return make_target(mode, base, model, pin, level[:2], pts=pts, margin_m=margin_m)
