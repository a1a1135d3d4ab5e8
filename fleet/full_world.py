"""One simulated world for a whole site (the full fidelity): terrain, every excavator, every truck.

``build_site_world`` makes a ``sim.world.World`` covering every excavator's task zone, route
points, dump points and truck stands with room to work: level ground at the tasks' ground
height, each pile task's material as a box on its zone (as ``executive.scenario`` does for one
task), trenches dug into the ground. Each excavator stands at its site-file pose with the MPC
base tracker and its bucket raised clear of the material; every truck of the fleet is created
once, parked off site (``depart()``), so the world's scenario fingerprint never changes during
a run. ``stand_rules`` says where each loader's trucks stand (``fleet.full_loader.StandRule``).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np

from base.errors import SiteFileError
from base.geometry import Pose2D, clip_polygon, polygon_area, rectangle
from base.plan import Plan
from executive.kinds import task_kind
from executive.planner import plan_task
from executive.scenario import place_excavator, shape_task_terrain, site_terrain
from executive.scenario import site_bounds as task_bounds
from fleet.full_loader import StandRule
from fleet.site_model import Excavator, Site
from sim.world import SoilParams, World

SITE_MARGIN_M = 6.0  # ground beyond the furthest thing anyone reaches


@dataclass(frozen=True)
class Member:
    """One excavator of the site, ready for the simulator: its site entry, task plan, model."""

    exc: Excavator
    plan: Plan

    @property
    def task(self) -> Any:
        return self.exc.task

    @property
    def model(self) -> Any:
        return self.exc.model


def members(site: Site) -> list[Member]:
    """Plan every excavator's task (the full fidelity needs a task: a tree alone has no plan)."""

    out = []
    for exc in site.excavators:
        if exc.task is None or exc.model is None:
            raise SiteFileError(
                f"excavator {exc.id} has a tree file but no task: the full fidelity builds the "
                "simulated site and the tree's plan from the task",
                file=site.source_file,
                field=f"excavators[{exc.id}].tree",
                valid="task: FILE.yaml (the compiled tree runs it), or --mode schedule",
            )
        out.append(Member(exc, plan_task(exc.task, exc.model)))
    return out


def ground_height_m(site: Site, group: list[Member]) -> float:
    """The site's level ground: a trench's top, a pile's goal height; the tasks must agree."""
    heights = {m.exc.id: task_kind(m.task.kind).ground_height_m(m.task) for m in group}
    first = next(iter(heights.values()))
    odd = {k: v for k, v in heights.items() if abs(v - first) > 1e-6}
    if odd:
        raise SiteFileError(
            f"the tasks stand on different ground: {heights} (m); the full fidelity simulates "
            "one level site",
            file=site.source_file,
            field="excavators[].task",
            valid="tasks whose ground (trench ground_height_m, pile goal_height_m) is the same",
        )
    return first


def stand_rules(site: Site, group: list[Member]) -> dict[str, StandRule]:
    """Each loader's stand: following its route points when the stand comes from the task's
    base frame, fixed when the site file puts it in map coordinates; checked clear of the zone."""
    out = {}
    for m in group:
        lo = m.exc.loading
        if lo is None:
            continue
        d = m.task.dump
        rule = StandRule(fixed=lo.stand.pose)
        if d.truck_stand_base_m is not None:
            x, y = d.truck_stand_base_m
            offset = Pose2D(x, y, math.radians(d.truck_heading_deg))
            default = m.exc.pose.compose(offset.x, offset.y, offset.heading_rad)
            if _same_pose(default, lo.stand.pose):
                rps = tuple(rp.pose for rp in m.plan.route_points)
                rule = StandRule(offset=offset, route_points=rps)
        _check_stands(site, m, rule)
        out[m.exc.id] = rule
    return out


def _same_pose(a: Pose2D, b: Pose2D) -> bool:
    dh = abs(math.remainder(a.heading_rad - b.heading_rad, 2 * math.pi))
    return a.distance(b) < 1e-6 and dh < 1e-6


def truck_footprint(site: Site, truck_type: str, bed_pose: Pose2D) -> np.ndarray:
    tt = site.truck_types[truck_type]
    c = tt.centre_for_bed(bed_pose)
    return rectangle((c.x, c.y), c.heading_rad, tt.length_m, tt.width_m)


def _check_stands(site: Site, m: Member, rule: StandRule) -> None:
    zone = np.asarray(m.plan.task.zone_polygon_map)
    for k, pose in enumerate(rule.all_bed_poses()):
        for name in site.truck_types:
            overlap = clip_polygon(zone, truck_footprint(site, name, pose))
            if len(overlap) >= 3 and polygon_area(overlap) > 0.01:
                where = f"at route point {k}" if rule.follows else "at the stand"
                raise SiteFileError(
                    f"{where} a {name} would stand on {m.exc.id}'s task zone "
                    f"({polygon_area(overlap):.1f} m2 of it)",
                    file=site.source_file,
                    field=f"excavators[{m.exc.id}].loading.stand",
                    valid="a stand beside the zone (the task's dump.truck_stand_base_m)",
                )


def site_bounds(
    site: Site, group: list[Member], stands: dict[str, StandRule]
) -> tuple[float, float, float, float]:
    boxes = [np.array(task_bounds(m.task, m.plan, m.model, m.exc.pose)) for m in group]
    lo = np.min([b[:2] for b in boxes], axis=0)
    hi = np.max([b[2:] for b in boxes], axis=0)
    for rule in stands.values():
        for pose in rule.all_bed_poses():
            for name in site.truck_types:
                pts = truck_footprint(site, name, pose)
                lo = np.minimum(lo, pts.min(axis=0) - SITE_MARGIN_M)
                hi = np.maximum(hi, pts.max(axis=0) + SITE_MARGIN_M)
    return float(lo[0]), float(lo[1]), float(hi[0]), float(hi[1])


def build_site_world(
    site: Site, group: list[Member], stands: dict[str, StandRule], *, resolution_m: float
) -> Any:
    """The site's ``World`` (see the module docstring)."""

    ground = ground_height_m(site, group)
    terrain = site_terrain(site_bounds(site, group, stands), resolution_m, ground)
    for m in group:
        shape_task_terrain(terrain, m.task, m.plan)
    world = World(
        terrain, seed=site.seed, soil=SoilParams(density_t_m3=site.soil.bank_density_t_m3)
    )
    for m in group:
        place_excavator(world, m.exc.id, m.model, m.exc.pose, m.task, ground)
    x0, y0 = terrain.origin_xy
    park = Pose2D(x0 + 1.0, y0 + 1.0, 0.0)
    for t in site.trucks:
        world.add_truck(t.id, t.type.to_sim_spec(), park).depart()
    return world
