"""Hypothesis strategies for random machines and zones (shared by the planner tests)."""

from __future__ import annotations

import dataclasses
import math

from hypothesis import strategies as st

from base.errors import PlanningError
from base.tasks import DumpMode, DumpSpec, EndCondition, Task, Zone
from skills.catalogue import MachineModel, load_catalogue
from skills.kinematics import reach_interval
from skills.machine_port import BasePose
from skills.mrsp import dump_target

_BASE = load_catalogue()


@st.composite
def machines(draw: st.DrawFn) -> MachineModel:
    """A catalogue model scaled as a whole (so its kinematics stay consistent), with a random
    digging band inside its reach and a random overlap and turning radius."""
    base = _BASE[draw(st.sampled_from(sorted(_BASE)))]
    k = draw(st.floats(0.6, 1.5))
    scaled = {
        f: getattr(base, f) * k
        for f in (
            "boom_m",
            "stick_m",
            "bucket_m",
            "boom_foot_x_m",
            "boom_foot_z_m",
            "bucket_width_m",
            "track_length_m",
            "track_gauge_m",
            "shoe_width_m",
            "tail_swing_radius_m",
            "typical_dig_depth_m",
            "max_dig_depth_m",
        )
    }
    m = dataclasses.replace(base, name=f"{base.name}-x{k:.3f}", reach_cache={}, **scaled)
    # a band every generated task can work: trenches to the typical depth, piles up to 1 m high
    intervals = [reach_interval(m, z) for z in (-m.typical_dig_depth_m, 0.0, 1.0)]
    lo = max(a for a, _ in intervals)
    hi = min(b for _, b in intervals)
    r_o = draw(st.floats(0.2, 1.0))
    r_max = draw(st.floats(0.55 * hi, 0.8 * hi))
    r_min = draw(st.floats(max(lo, 0.3 * r_max), r_max - r_o - 0.5))
    turn = draw(st.floats(1.0, 12.0))
    return dataclasses.replace(
        m, r_min_m=r_min, r_max_m=r_max, r_o_m=r_o, min_turning_radius_soft_m=turn, reach_cache={}
    )


def _zone(draw: st.DrawFn, length: float, width: float) -> Zone:
    x = draw(st.floats(-100, 100))
    y = draw(st.floats(-100, 100))
    heading = draw(st.floats(-math.pi, math.pi))
    return Zone(x, y, heading, length, width)


def fixed_dump(model: MachineModel) -> DumpSpec:
    """A fixed dump point beside the machine that its arm reaches (the planner checks that)."""
    for radius in (6.0, 0.5 * (model.r_min_m + model.r_max_m), model.r_min_m):
        spec = DumpSpec(DumpMode.FIXED, point_base_m=(0.5, radius, 1.5))
        try:
            dump_target(spec, BasePose(0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0), model)
        except PlanningError:
            continue
        return spec
    raise AssertionError(f"no reachable fixed dump point for {model.name}")


@st.composite
def trench_tasks(draw: st.DrawFn, model: MachineModel) -> Task:
    width = draw(
        st.floats(model.bucket_width_m, min(1.9 * model.r_min_m, 3 * model.bucket_width_m))
    )
    length = draw(st.floats(0.5, 60.0))
    depth = draw(st.floats(0.3, model.typical_dig_depth_m))
    return Task(
        "trench",
        "t",
        model.name,
        _zone(draw, length, width),
        -depth,
        0.0,
        fixed_dump(model),
        EndCondition(),
    )


@st.composite
def pile_tasks(draw: st.DrawFn, model: MachineModel, *, large: bool) -> Task:
    from executive.kinds.pile import column_limits

    limit = column_limits(model).width_m
    width = draw(st.floats(limit * 1.01, limit * 4.0) if large else st.floats(0.5, limit))
    length = draw(st.floats(0.5, 60.0))
    height = draw(st.floats(0.1, 1.0))
    layer = draw(st.none() | st.floats(0.15, 0.6))
    sectors = draw(st.none() | st.integers(1, 6))
    return Task(
        "pile",
        "p",
        model.name,
        _zone(draw, length, width),
        0.0,
        height,
        fixed_dump(model),
        EndCondition(),
        layer_thickness_m=layer,
        sectors_per_route_point=sectors,
    )
