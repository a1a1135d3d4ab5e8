"""Payload limits, pass sizing and the schedule loader."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

from base.geometry import Pose2D
from fleet.distributions import DistKind, Distribution, fixed
from fleet.loading import (
    Loader,
    PayloadLimits,
    ScheduleLoader,
    bed_at,
    expected_passes,
    plan_pass_bank_m3,
)
from fleet.site_model import Bed, Soil, StopPoint, TruckType

SOIL = Soil(1.8, 0.25)


def truck(rated: float = 30.0, max_t: float = 33.0, heaped: float = 26.8) -> TruckType:
    return TruckType(
        "t", rated, max_t, Bed(5.5, 3.2, 1.2, 2.0, heaped), 11.0, 7.5, 9.0, 3.6, 0.6, 2.5
    )


def test_limits_follow_the_band_and_never_pass_max_payload() -> None:
    lim = PayloadLimits.for_truck(truck(), SOIL, (0.95, 1.05))
    assert (lim.lo_t, lim.target_t, lim.hi_t) == pytest.approx((28.5, 30.0, 31.5))
    assert lim.cap_t == 33.0  # 26.8 m3 heaped holds 38.6 t of loose soil: weight limits
    wide = PayloadLimits.for_truck(truck(), SOIL, (0.95, 1.3))
    assert wide.hi_t == 33.0  # the band is cut at the maximum payload


def test_a_small_bed_limits_by_volume() -> None:
    # 15 m3 heaped of loose soil (1.44 t/m3) is 21.6 t: below the 30 t rated payload
    lim = PayloadLimits.for_truck(truck(heaped=15.0), SOIL, (0.95, 1.05))
    assert lim.cap_t == pytest.approx(21.6)
    assert lim.target_t == pytest.approx(21.6) and lim.lo_t == pytest.approx(21.6)


def test_passes_are_full_then_one_partial_to_the_target() -> None:
    lim = PayloadLimits.for_truck(truck(), SOIL, (0.95, 1.05))
    full = 2.88  # 4.0 m3 x 0.9 fill / 1.25 swell, bank m3
    assert plan_pass_bank_m3(0.0, lim, full, SOIL) == full
    # at 5 x 5.184 = 25.92 t a full pass would give 31.1 t <= 31.5: still full
    assert plan_pass_bank_m3(25.92, lim, full, SOIL) == full
    # at 27 t a full pass gives 32.2 t > 31.5: a partial one to 30 t
    assert SOIL.tonnes(plan_pass_bank_m3(27.0, lim, full, SOIL)) == pytest.approx(3.0)
    assert plan_pass_bank_m3(28.6, lim, full, SOIL) == 0.0  # in the band: release
    assert expected_passes(lim, full, SOIL) == 6


@given(st.floats(0.5, 6.0), st.floats(0.8, 1.0), st.floats(1.0, 1.3), st.floats(20.0, 60.0))
def test_passes_never_overfill_and_always_end(
    full_m3: float, lo: float, hi: float, rated: float
) -> None:
    lim = PayloadLimits.for_truck(truck(rated, rated * 1.1, 40.0), SOIL, (lo, hi))
    payload, n = 0.0, 0
    while not lim.in_band(payload):
        payload += SOIL.tonnes(plan_pass_bank_m3(payload, lim, full_m3, SOIL))
        n += 1
        assert payload <= lim.cap_t + 1e-9 and payload <= rated * 1.1 + 1e-9
        assert n < 200
    assert lim.lo_t - 1e-9 <= payload <= lim.hi_t + 1e-9


def _loader(seed: int, material: float | None = None) -> ScheduleLoader:
    return ScheduleLoader(
        "exc",
        pass_cycle=Distribution(DistKind.LOGNORMAL, 16.0, 2.4, min_value=10.0),
        bucket_fill=fixed(0.9),
        bucket_heaped_m3=4.0,
        soil=SOIL,
        first_pass_delay_s=5.0,
        rng=np.random.default_rng(seed),
        material_bank_m3=material,
    )


def _load(loader: ScheduleLoader, tt: TruckType) -> list[tuple[float, float]]:
    stand = StopPoint("L", "e", Pose2D(1.0, 2.0, 0.5))
    lim = PayloadLimits.for_truck(tt, SOIL, (0.95, 1.05))
    bed = bed_at("t1", tt, stand, 0.0)
    loader.truck_spotted(bed, lim, 100.0)
    out, payload = [], 0.0
    while math.isfinite(loader.next_event_s()):
        (p,) = loader.advance(loader.next_event_s())
        payload += SOIL.tonnes(p.bank_m3)
        out.append((p.t_s, p.bank_m3))
        if lim.in_band(payload):
            loader.truck_released("t1", p.t_s)
            break
        loader.bed_changed(bed_at("t1", tt, stand, payload), p.t_s)
    return out


def test_schedule_loader_draws_passes_reproducibly() -> None:
    a, b, c = _load(_loader(1), truck()), _load(_loader(1), truck()), _load(_loader(2), truck())
    assert a == b and a != c
    assert len(a) == 6
    gaps = np.diff([100.0] + [t for t, _ in a])
    assert gaps[0] >= 5.0 + 10.0 and all(g >= 10.0 for g in gaps[1:])
    assert isinstance(_loader(1), Loader)


def test_schedule_loader_stops_at_the_end_of_its_material() -> None:
    passes = _load(_loader(1, material=4.0), truck())
    assert sum(v for _, v in passes) == pytest.approx(4.0)
    assert len(passes) == 2


def test_bed_at_the_stand_carries_heights_and_limits() -> None:
    bed = bed_at("t1", truck(), StopPoint("L", "e", Pose2D(1.0, 2.0, 0.5), 0.3), 12.0)
    assert bed.pose == Pose2D(1.0, 2.0, 0.5)
    assert (bed.floor_z_m, bed.rail_z_m) == pytest.approx((2.3, 3.5))
    assert (bed.payload_t, bed.rated_payload_t, bed.max_payload_t) == (12.0, 30.0, 33.0)


def test_truck_types_map_onto_the_simulators_trucks() -> None:
    """The bed the coordinator reports is the bed the simulator's truck has at that stand."""
    from sim.truck import SimTruck

    tt = truck()
    stand = StopPoint("L", "e", Pose2D(-0.5, -9.0, 0.3))
    sim_truck = SimTruck("t1", tt.to_sim_spec(), tt.centre_for_bed(stand.pose))
    theirs, ours = sim_truck.bed(), bed_at("t1", tt, stand, 0.0)
    assert (theirs.pose.x, theirs.pose.y, theirs.pose.heading_rad) == pytest.approx(
        (ours.pose.x, ours.pose.y, ours.pose.heading_rad)
    )
    assert (theirs.length_m, theirs.width_m) == (ours.length_m, ours.width_m)
    assert (theirs.floor_z_m, theirs.rail_z_m) == pytest.approx((ours.floor_z_m, ours.rail_z_m))
    assert (theirs.rated_payload_t, theirs.max_payload_t) == (30.0, 33.0)
