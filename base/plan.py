"""The ``Plan``: the high-level task planner's output, and its JSON form (docs/plan-json.md).

A plan is an ordered list of route points. Each route point is a base move (the ``move`` that
reaches it, with its constraints and nominal path) followed by its material-removal sub-tasks in
order; ``Plan.steps()`` flattens that into the step sequence the executive runs.
"""

from __future__ import annotations

import json
import math
from dataclasses import dataclass, field
from enum import Enum
from typing import Any

from base.geometry import Point, Pose2D
from base.regions import LocalRegion, RegionShape
from base.tasks import DumpMode, DumpSpec, EndCondition, EndMode

PLAN_SCHEMA_VERSION = 1


class RouteKind(str, Enum):
    WORK = "work"  # has material-removal sub-tasks
    TRANSIT = "transit"  # a route point without sub-tasks (e.g. before a U-turn)


class SegmentKind(str, Enum):
    LINE = "line"
    ARC = "arc"


@dataclass(frozen=True)
class PathSegment:
    """A piece of the nominal base path: a line, or an arc about ``centre`` sweeping ``sweep_rad``
    (positive counter-clockwise, i.e. turning left when driving forward)."""

    kind: SegmentKind
    start: Pose2D
    end: Pose2D
    reverse: bool = False
    centre: Point | None = None
    radius_m: float = 0.0
    sweep_rad: float = 0.0

    @property
    def length_m(self) -> float:
        if self.kind is SegmentKind.LINE:
            return self.start.distance(self.end)
        return self.radius_m * abs(self.sweep_rad)

    def sample(self, step_m: float = 0.25) -> list[Pose2D]:
        """Poses along the segment every ``step_m`` (both ends included)."""
        n = max(1, math.ceil(self.length_m / step_m))
        if self.kind is SegmentKind.LINE:
            return [
                Pose2D(
                    self.start.x + (self.end.x - self.start.x) * i / n,
                    self.start.y + (self.end.y - self.start.y) * i / n,
                    self.start.heading_rad,
                )
                for i in range(n + 1)
            ]
        assert self.centre is not None
        cx, cy = self.centre
        a0 = math.atan2(self.start.y - cy, self.start.x - cx)
        out = []
        for i in range(n + 1):
            a = a0 + self.sweep_rad * i / n
            out.append(
                Pose2D(
                    cx + self.radius_m * math.cos(a),
                    cy + self.radius_m * math.sin(a),
                    math.remainder(self.start.heading_rad + self.sweep_rad * i / n, 2 * math.pi),
                )
            )
        return out


@dataclass(frozen=True)
class BaseMove:
    """How to reach a route point: target pose, nominal path and constraints for the BMSP."""

    target: Pose2D
    path: tuple[PathSegment, ...] = ()
    reverse_allowed: bool = False
    speed_limit_m_s: float = 0.5
    min_turning_radius_m: float = 0.0


@dataclass(frozen=True)
class Subtask:
    """One material-removal sub-task: a region to bring down to ``target_height_m``."""

    id: str
    region: LocalRegion
    target_height_m: float
    layer: int
    dump: DumpSpec
    end: EndCondition


@dataclass(frozen=True)
class RoutePoint:
    index: int
    kind: RouteKind
    move: BaseMove
    subtasks: tuple[Subtask, ...] = ()

    @property
    def pose(self) -> Pose2D:
        return self.move.target


@dataclass(frozen=True)
class TaskSummary:
    kind: str  # the kind planned (a registered task kind)
    name: str
    requested_kind: str  # the kind the task file asked for
    zone_polygon_map: tuple[Point, ...]
    length_m: float
    width_m: float
    top_height_m: float
    target_height_m: float
    columns: int = 1
    layers: int = 1


@dataclass(frozen=True)
class Plan:
    machine: str
    task: TaskSummary
    route_points: tuple[RoutePoint, ...]
    parameters: dict[str, float] = field(default_factory=dict)
    notes: tuple[str, ...] = ()

    def steps(self) -> list[BaseMove | Subtask]:
        """The ordered steps: each route point's base move, then its sub-tasks."""
        out: list[BaseMove | Subtask] = []
        for rp in self.route_points:
            out.append(rp.move)
            out.extend(rp.subtasks)
        return out

    @property
    def subtasks(self) -> list[Subtask]:
        return [s for rp in self.route_points for s in rp.subtasks]

    def to_dict(self) -> dict[str, Any]:
        return _plan_to_dict(self)

    def to_json(self, indent: int | None = 2) -> str:
        return json.dumps(self.to_dict(), indent=indent)

    @staticmethod
    def from_dict(data: dict[str, Any]) -> Plan:
        return _plan_from_dict(data)

    @staticmethod
    def from_json(text: str) -> Plan:
        return _plan_from_dict(json.loads(text))


# -- JSON ----------------------------------------------------------------------------------------


def _pose(p: Pose2D) -> dict[str, float]:
    return {"x": p.x, "y": p.y, "heading_rad": p.heading_rad}


def _unpose(d: dict[str, Any]) -> Pose2D:
    return Pose2D(float(d["x"]), float(d["y"]), float(d["heading_rad"]))


def _pts(points: tuple[Point, ...]) -> list[list[float]]:
    return [[x, y] for x, y in points]


def _unpts(data: list[list[float]]) -> tuple[Point, ...]:
    return tuple((float(x), float(y)) for x, y in data)


def _dump_to(d: DumpSpec) -> dict[str, Any]:
    return {
        "mode": d.mode.value,
        "point_base_m": list(d.point_base_m) if d.point_base_m else None,
        "points_map_m": [list(p) for p in d.points_map_m],
        "line_map_m": [list(p) for p in d.line_map_m],
        "wait_timeout_s": d.wait_timeout_s,
        "truck_stand_base_m": list(d.truck_stand_base_m) if d.truck_stand_base_m else None,
        "truck_heading_deg": d.truck_heading_deg,
    }


def _dump_from(d: dict[str, Any]) -> DumpSpec:
    pb, ts = d.get("point_base_m"), d.get("truck_stand_base_m")
    return DumpSpec(
        DumpMode(d["mode"]),
        point_base_m=(float(pb[0]), float(pb[1]), float(pb[2])) if pb else None,
        points_map_m=tuple((float(a), float(b), float(c)) for a, b, c in d["points_map_m"]),
        line_map_m=tuple((float(a), float(b), float(c)) for a, b, c in d.get("line_map_m", [])),
        wait_timeout_s=float(d["wait_timeout_s"]),
        truck_stand_base_m=(float(ts[0]), float(ts[1])) if ts else None,
        truck_heading_deg=float(d["truck_heading_deg"]),
    )


def _subtask_to(s: Subtask) -> dict[str, Any]:
    r = s.region
    return {
        "id": s.id,
        "shape": r.shape.value,
        "alpha_rad": r.alpha_rad,
        "beta": r.beta,
        "r_min_m": r.r_min_m,
        "r_max_m": r.r_max_m,
        "target_height_m": s.target_height_m,
        "layer": s.layer,
        "anchor": _pose(r.anchor),
        "clip_map": _pts(r.clip_map),
        "polygon_map": _pts(r.polygon_map),
        "dump": _dump_to(s.dump),
        "end_condition": {"mode": s.end.mode.value, "margin_m": s.end.margin_m},
    }


def _subtask_from(d: dict[str, Any]) -> Subtask:
    region = LocalRegion(
        RegionShape(d["shape"]),
        float(d["alpha_rad"]),
        float(d["beta"]),
        float(d["r_min_m"]),
        float(d["r_max_m"]),
        _unpose(d["anchor"]),
        _unpts(d["clip_map"]),
        _unpts(d["polygon_map"]),
    )
    end = EndCondition(EndMode(d["end_condition"]["mode"]), float(d["end_condition"]["margin_m"]))
    return Subtask(
        d["id"], region, float(d["target_height_m"]), int(d["layer"]), _dump_from(d["dump"]), end
    )


def _segment_to(s: PathSegment) -> dict[str, Any]:
    return {
        "kind": s.kind.value,
        "start": _pose(s.start),
        "end": _pose(s.end),
        "reverse": s.reverse,
        "centre": list(s.centre) if s.centre else None,
        "radius_m": s.radius_m,
        "sweep_rad": s.sweep_rad,
    }


def _segment_from(d: dict[str, Any]) -> PathSegment:
    c = d.get("centre")
    return PathSegment(
        SegmentKind(d["kind"]),
        _unpose(d["start"]),
        _unpose(d["end"]),
        bool(d["reverse"]),
        (float(c[0]), float(c[1])) if c else None,
        float(d["radius_m"]),
        float(d["sweep_rad"]),
    )


def _plan_to_dict(plan: Plan) -> dict[str, Any]:
    t = plan.task
    return {
        "schema_version": PLAN_SCHEMA_VERSION,
        "machine": plan.machine,
        "task": {
            "kind": t.kind,
            "requested_kind": t.requested_kind,
            "name": t.name,
            "zone_polygon_map": _pts(t.zone_polygon_map),
            "length_m": t.length_m,
            "width_m": t.width_m,
            "top_height_m": t.top_height_m,
            "target_height_m": t.target_height_m,
            "columns": t.columns,
            "layers": t.layers,
        },
        "parameters": dict(plan.parameters),
        "notes": list(plan.notes),
        "route_points": [
            {
                "index": rp.index,
                "kind": rp.kind.value,
                **_pose(rp.pose),
                "move": {
                    "reverse_allowed": rp.move.reverse_allowed,
                    "speed_limit_m_s": rp.move.speed_limit_m_s,
                    "min_turning_radius_m": rp.move.min_turning_radius_m,
                    "path": [_segment_to(s) for s in rp.move.path],
                },
                "subtasks": [_subtask_to(s) for s in rp.subtasks],
            }
            for rp in plan.route_points
        ],
    }


def _plan_from_dict(d: dict[str, Any]) -> Plan:
    if d.get("schema_version") != PLAN_SCHEMA_VERSION:
        raise ValueError(
            f"plan schema_version {d.get('schema_version')!r} is not "
            f"{PLAN_SCHEMA_VERSION}; re-run `digsite plan`"
        )
    t = d["task"]
    task = TaskSummary(
        str(t["kind"]),
        t["name"],
        str(t["requested_kind"]),
        _unpts(t["zone_polygon_map"]),
        float(t["length_m"]),
        float(t["width_m"]),
        float(t["top_height_m"]),
        float(t["target_height_m"]),
        int(t["columns"]),
        int(t["layers"]),
    )
    rps = []
    for r in d["route_points"]:
        m = r["move"]
        move = BaseMove(
            _unpose(r),
            tuple(_segment_from(s) for s in m["path"]),
            bool(m["reverse_allowed"]),
            float(m["speed_limit_m_s"]),
            float(m["min_turning_radius_m"]),
        )
        rps.append(
            RoutePoint(
                int(r["index"]),
                RouteKind(r["kind"]),
                move,
                tuple(_subtask_from(s) for s in r["subtasks"]),
            )
        )
    return Plan(
        d["machine"],
        task,
        tuple(rps),
        {k: float(v) for k, v in d["parameters"].items()},
        tuple(d["notes"]),
    )
