"""Simulated trucks: spec checks, bed geometry and load, payload, hauling, the TruckBed report."""

from __future__ import annotations

import math

import numpy as np
import pytest

from base.errors import SimulationError
from base.geometry import Pose2D
from sim.truck import SimTruck, TruckSpec


def test_spec_is_validated() -> None:
    with pytest.raises(SimulationError, match="bed_depth_m"):
        TruckSpec(bed_depth_m=0.0)
    with pytest.raises(SimulationError, match="does not fit"):
        TruckSpec(bed_length_m=20.0)
    with pytest.raises(SimulationError, match="max_payload_t"):
        TruckSpec(max_payload_t=10.0)
    assert TruckSpec.rigid_40t().rated_payload_t == 36.3


def test_bed_geometry_and_report() -> None:
    spec = TruckSpec()
    truck = SimTruck("t1", spec, Pose2D(10.0, 5.0, math.pi / 2), ground_fn=lambda x, y: 0.5)
    bed = truck.bed()
    assert bed.truck_id == "t1"
    assert bed.pose.x == pytest.approx(10.0)
    assert bed.pose.y == pytest.approx(5.0 + spec.bed_offset_m)
    assert bed.floor_z_m == pytest.approx(0.5 + spec.rail_height_m - spec.bed_depth_m)
    assert bed.rail_z_m == pytest.approx(0.5 + spec.rail_height_m)
    assert (bed.length_m, bed.width_m) == (spec.bed_length_m, spec.bed_width_m)
    assert bed.payload_t == 0.0 and bed.max_payload_t == spec.max_payload_t
    assert truck.bed_contains(bed.pose.x, bed.pose.y)
    assert not truck.bed_contains(10.0 + spec.bed_width_m, bed.pose.y)
    assert not truck.spotted


def test_dumps_heap_inside_the_bed_and_count_as_payload() -> None:
    truck = SimTruck("t1", TruckSpec(), Pose2D(0.0, 0.0, 0.3), density_t_m3=1.8)
    bp = truck.bed_pose()
    total = 0.0
    for k in range(8):
        total += truck.deposit(bp.x + 0.3 * (k % 3 - 1), bp.y, 1.19, 35.0)
    assert total == pytest.approx(8 * 1.19, rel=1e-12)
    assert truck.load_m3() == pytest.approx(total, rel=1e-12)
    assert truck.payload_t() == pytest.approx(total * 1.8, rel=1e-12)
    assert truck.bed().payload_t == pytest.approx(truck.payload_t())
    assert (truck.load >= 0.0).all()
    # the heap spreads across the bed floor rather than towering at one spot
    assert float(truck.load.max()) < 2.5
    assert float((truck.load > 0).mean()) > 0.5


def test_empty_bed_hauls_the_load_away() -> None:
    truck = SimTruck("t1", TruckSpec(), Pose2D(0.0, 0.0, 0.0))
    truck.deposit(truck.bed_pose().x, 0.0, 2.0, 35.0)
    assert truck.empty_bed() == pytest.approx(2.0)
    assert truck.load_m3() == 0.0 and truck.hauled_m3 == pytest.approx(2.0)
    truck.depart()
    assert not truck.on_site
    truck.set_pose(Pose2D(1.0, 1.0, 0.0))
    assert truck.on_site


def test_bad_pose_is_refused() -> None:
    truck = SimTruck("t1", TruckSpec(), Pose2D(0.0, 0.0, 0.0))
    with pytest.raises(SimulationError, match="finite"):
        truck.set_pose(Pose2D(np.nan, 0.0, 0.0))
    assert truck.pose == Pose2D(0.0, 0.0, 0.0)
