"""Task files: YAML parsed once into frozen dataclasses, validated with file/field messages.

This module holds the vocabulary every task kind shares (the zone, dump, end condition, start
pose) and the parse of a task file's common fields. What a kind adds (its zone fields, its
planner, its simulated terrain) is registered in ``executive.kinds``; ``parse_task`` takes the
kind's own field reader as an argument, so this layer knows no kind by name.
``docs/task-files.md`` documents every field.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from enum import Enum
from pathlib import Path
from typing import Any

import numpy as np

from base.errors import TaskFileError
from base.geometry import FloatArray, Point, Pose2D, rectangle
from base.validation import Fields

TaskKind = str  # a registered task kind's name: "trench", "pile", "large_pile", a plugin's

# Physical bounds of a task file's figures: a site is at most 100 km across, a zone at most
# 500 m long and 200 m wide (plans and simulated terrain grow with both), digging at most 30 m.
SITE_M = 1.0e5
ZONE_LENGTH_M = 500.0
ZONE_WIDTH_M = 200.0
DEPTH_M = 30.0
HEIGHT_M = 1.0e4
ANGLE_DEG = 360.0
BASE_FRAME_M = 100.0


class DumpMode(str, Enum):
    FIXED = "fixed"  # one point in the base frame, every cycle
    FLOATING = "floating"  # point(s) in the map frame given by the plan
    TRUCK = "truck"  # the bed of the truck spotted at this excavator


class EndMode(str, Enum):
    RIGID = "rigid"  # h < g
    REGULAR = "regular"  # a < g and h < g + b
    LOOSE = "loose"  # a < g


@dataclass(frozen=True)
class EndCondition:
    mode: EndMode = EndMode.REGULAR
    margin_m: float = 0.1

    def holds(self, highest_m: float, average_m: float, goal_m: float) -> bool:
        """Paper section 4.1.4, with g the goal height, h the highest and a the average height."""
        if self.mode is EndMode.RIGID:
            return highest_m < goal_m
        if self.mode is EndMode.LOOSE:
            return average_m < goal_m
        return average_m < goal_m and highest_m < goal_m + self.margin_m


@dataclass(frozen=True)
class DumpSpec:
    mode: DumpMode
    point_base_m: tuple[float, float, float] | None = None
    points_map_m: tuple[tuple[float, float, float], ...] = ()
    line_map_m: tuple[tuple[float, float, float], ...] = ()  # floating: a spoil line
    wait_timeout_s: float = 600.0
    truck_stand_base_m: tuple[float, float] | None = None
    truck_heading_deg: float = 0.0


@dataclass(frozen=True)
class Zone:
    """A rectangular task zone. Zone frame: u along ``heading_rad`` from the start edge (0..length),
    v to the left of it (-width/2..width/2); the origin is the middle of the start edge."""

    origin_x: float
    origin_y: float
    heading_rad: float
    length_m: float
    width_m: float

    @property
    def frame(self) -> Pose2D:
        return Pose2D(self.origin_x, self.origin_y, self.heading_rad)

    def to_map(self, u: float, v: float) -> Point:
        return self.frame.point_to_map(u, v)

    def polygon_map(self) -> FloatArray:
        """Corners, counter-clockwise, starting at the start edge's right corner."""
        cx, cy = self.to_map(self.length_m / 2.0, 0.0)
        return rectangle((cx, cy), self.heading_rad, self.length_m, self.width_m)

    def strip_map(self, u0: float, u1: float, v0: float, v1: float) -> FloatArray:
        """Corners (CCW) of the zone-frame box [u0, u1] x [v0, v1] in the map frame."""
        pts = np.array([[u0, v0], [u1, v0], [u1, v1], [u0, v1]], dtype=float)
        return self.frame.to_map(pts)


@dataclass(frozen=True)
class KindFields:
    """What a task kind's reader takes from the task file beside the common fields."""

    zone: Zone
    top_height_m: float  # trench ground, or the material top
    target_height_m: float  # trench floor, or the goal height
    layer_thickness_m: float | None = None
    sectors_per_route_point: int | None = None
    columns: int | None = None
    options: Any = None  # the kind's own frozen options, if it has any


KindReader = Callable[[Fields], KindFields]


@dataclass(frozen=True)
class Task:
    """A parsed task file. ``kind`` names the registered kind that plans and simulates it."""

    kind: TaskKind
    name: str
    machine: str
    zone: Zone
    target_height_m: float  # trench floor, or the pile's goal height
    top_height_m: float  # trench ground, or the material top
    dump: DumpSpec
    end: EndCondition
    layer_thickness_m: float | None = None
    sectors_per_route_point: int | None = None
    columns: int | None = None
    start_pose: Pose2D | None = None
    source_file: str = ""
    field_lines: dict[str, int] = field(default_factory=dict, compare=False, repr=False)
    options: Any = None  # the kind's own frozen options (``KindFields.options``)

    @property
    def depth_m(self) -> float:
        return self.top_height_m - self.target_height_m

    def error(self, field_name: str, message: str, valid: str | None = None) -> TaskFileError:
        """An error about one field of this task's file (with its line, if known)."""
        return TaskFileError(
            message,
            file=self.source_file or None,
            field=field_name,
            line=self.field_lines.get(field_name, self.field_lines.get(field_name.split(".")[0])),
            valid=valid,
        )


# -- parsing -------------------------------------------------------------------------------------


def parse_task(
    data: Any,
    path: str | Path,
    *,
    kinds: Sequence[str],
    reader: Callable[[str], KindReader],
    machine: str | None = None,
) -> Task:
    """A task from parsed YAML: the common fields here, the kind's own through ``reader(kind)``
    (one of ``kinds``); ``machine`` overrides the file's machine."""
    f = Fields(data, file=path, error=TaskFileError)
    kind = f.string("kind", choices=list(kinds))
    name = f.string("name", Path(str(path)).stem)
    machine_name = f.string("machine") if machine is None else machine
    if machine is not None and f.has("machine"):
        f.raw("machine")
    own = reader(kind)(f)
    dump = _dump(f.child("dump"))
    end = _end(f.child("end_condition", {}))
    start = _start_pose(f) if f.has("start_pose") else None
    f.done()
    lines = dict(getattr(f.data, "key_lines", {}))
    for key in ("dump", "zone", "end_condition", "start_pose"):  # nested fields' lines too
        sub = f.data.get(key)
        lines |= {f"{key}.{k}": n for k, n in getattr(sub, "key_lines", {}).items()}
    return Task(
        kind,
        name,
        machine_name,
        own.zone,
        own.target_height_m,
        own.top_height_m,
        dump,
        end,
        own.layer_thickness_m,
        own.sectors_per_route_point,
        own.columns,
        start,
        str(path),
        lines,
        own.options,
    )


def read_line_zone(f: Fields) -> tuple[Zone, float, float]:
    """A zone given by its start point, heading, length and width (a trench): zone, ground,
    floor."""
    sx, sy = f.vector("start_m", 2, unit="m", lo=-SITE_M, hi=SITE_M)
    heading = math.radians(f.number("heading_deg", lo=-ANGLE_DEG, hi=ANGLE_DEG, unit="deg"))
    length = f.number("length_m", positive=True, hi=ZONE_LENGTH_M, unit="m")
    width = f.number("width_m", positive=True, hi=ZONE_WIDTH_M, unit="m")
    depth = f.number("depth_m", positive=True, hi=DEPTH_M, unit="m")
    ground = f.number("ground_height_m", 0.0, lo=-HEIGHT_M, hi=HEIGHT_M, unit="m")
    return Zone(sx, sy, heading, length, width), ground, ground - depth


def read_area_zone(f: Fields) -> tuple[Zone, float, float]:
    """A ``zone:`` mapping (heading, length, width, corner or centre) with the material top and
    goal height (a pile): zone, top, goal."""
    z = f.child("zone")
    heading = math.radians(z.number("heading_deg", lo=-ANGLE_DEG, hi=ANGLE_DEG, unit="deg"))
    length = z.number("length_m", positive=True, hi=ZONE_LENGTH_M, unit="m")
    width = z.number("width_m", positive=True, hi=ZONE_WIDTH_M, unit="m")
    anchor = z.one_of(["corner_m", "centre_m"])
    ax, ay = z.vector(anchor, 2, unit="m", lo=-SITE_M, hi=SITE_M)
    c, s = math.cos(heading), math.sin(heading)
    if anchor == "corner_m":  # the start edge's right-hand corner, looking along the heading
        ox, oy = ax - s * width / 2.0, ay + c * width / 2.0
    else:
        ox, oy = ax - c * length / 2.0, ay - s * length / 2.0
    z.done()
    top = f.number("material_top_m", lo=-HEIGHT_M, hi=HEIGHT_M, unit="m")
    goal = f.number("goal_height_m", 0.0, lo=-HEIGHT_M, hi=HEIGHT_M, unit="m")
    if not top > goal:
        raise f.fail(
            "material_top_m", f"material top {top} m must be above the goal height {goal} m"
        )
    if top - goal > DEPTH_M:
        raise f.fail(
            "material_top_m",
            f"material top {top} m is {top - goal:g} m above the goal height {goal} m",
            valid=f"at most {DEPTH_M:g} m above goal_height_m",
        )
    return Zone(ox, oy, heading, length, width), top, goal


def _dump(d: Fields) -> DumpSpec:
    mode = DumpMode(d.string("mode", choices=[m.value for m in DumpMode]))
    if mode is DumpMode.FIXED:
        x, y, z = d.vector("point_base_m", 3, unit="m", lo=-BASE_FRAME_M, hi=BASE_FRAME_M)
        if math.hypot(x, y) < 1.0:
            raise d.fail(
                "point_base_m",
                "the dump point is on top of the machine",
                valid="a point at least 1 m from the swing axis",
            )
        d.done()
        return DumpSpec(mode, point_base_m=(x, y, z))
    if mode is DumpMode.FLOATING:
        key = d.one_of(["points_map_m", "line_map_m"])
        pts = _xyz_list(d, key, minimum=1 if key == "points_map_m" else 2)
        d.done()
        if key == "line_map_m":
            return DumpSpec(mode, line_map_m=pts)
        return DumpSpec(mode, points_map_m=pts)
    timeout = d.number("wait_timeout_s", 600.0, positive=True, hi=86400.0, unit="s")
    stand = d.vector("truck_stand_base_m", 2, None, unit="m", lo=-BASE_FRAME_M, hi=BASE_FRAME_M)
    heading = d.number("truck_heading_deg", 0.0, lo=-ANGLE_DEG, hi=ANGLE_DEG, unit="deg")
    d.done()
    return DumpSpec(
        mode,
        wait_timeout_s=timeout,
        truck_stand_base_m=(stand[0], stand[1]) if stand else None,
        truck_heading_deg=heading,
    )


def _xyz_list(d: Fields, key: str, minimum: int) -> tuple[tuple[float, float, float], ...]:
    raw = d.raw(key)
    if not isinstance(raw, list) or not minimum <= len(raw) <= 1000:
        raise d.fail(key, f"expected a list of {minimum} to 1000 [x, y, z] points in metres")
    pts = []
    for i, p in enumerate(raw):
        finite = (
            isinstance(p, list)
            and len(p) == 3
            and all(
                isinstance(v, int | float)
                and not isinstance(v, bool)
                and abs(v) <= SITE_M  # also keeps float() of a 400-digit integer from overflowing
                and math.isfinite(v)
                for v in p
            )
        )
        if not finite:
            raise d.fail(
                key,
                f"item {i} is {str(p)[:60]}",
                valid=f"[x, y, z] in metres, each within +-{SITE_M:g}",
            )
        pts.append((float(p[0]), float(p[1]), float(p[2])))
    return tuple(pts)


def _end(e: Fields) -> EndCondition:
    mode = EndMode(e.string("mode", "regular", choices=[m.value for m in EndMode]))
    margin = e.number("margin_m", 0.1, positive=True, hi=10.0, unit="m")
    e.done()
    return EndCondition(mode, margin)


def _start_pose(f: Fields) -> Pose2D:
    s = f.child("start_pose")
    x, y = s.vector("xy_m", 2, unit="m", lo=-SITE_M, hi=SITE_M)
    h = math.radians(s.number("heading_deg", lo=-ANGLE_DEG, hi=ANGLE_DEG, unit="deg"))
    s.done()
    return Pose2D(x, y, h)
