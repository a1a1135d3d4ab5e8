"""Site files: the excavators, trucks, roads, dumps and rules of one site, parsed once.

``load_site(path)`` reads the YAML through ``base.validation`` (every bad field is a
``SiteFileError`` naming file, field, line and what is valid; see ``fleet.site_file``) into the
frozen ``Site`` below. ``docs/fleet.md`` documents every field with its unit.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass, field, replace
from enum import Enum
from pathlib import Path
from typing import TYPE_CHECKING

from base.geometry import Pose2D
from fleet.distributions import Distribution
from fleet.roads import Roads
from sim.truck import TruckSpec

if TYPE_CHECKING:
    from base.tasks import Task
    from sim.truck import TruckSpec
    from skills.catalogue import MachineModel

EARTH_RADIUS_M = 6_378_137.0


@dataclass(frozen=True)
class Origin:
    """Geodetic position of the site's map origin, for telemetry (local tangent plane)."""

    latitude_deg: float
    longitude_deg: float
    altitude_m: float = 0.0

    def to_geo(self, x_m: float, y_m: float) -> tuple[float, float]:
        """Map (x east, y north) to (latitude, longitude) in degrees; fine for a few km."""
        lat = self.latitude_deg + math.degrees(y_m / EARTH_RADIUS_M)
        lon = self.longitude_deg + math.degrees(
            x_m / (EARTH_RADIUS_M * math.cos(math.radians(self.latitude_deg)))
        )
        return lat, lon


@dataclass(frozen=True)
class Soil:
    """Bank density (in situ) and swell: loose m3 = bank m3 x (1 + swell)."""

    bank_density_t_m3: float
    swell: float

    def tonnes(self, bank_m3: float) -> float:
        return bank_m3 * self.bank_density_t_m3

    def bank_m3(self, tonnes: float) -> float:
        return tonnes / self.bank_density_t_m3

    def loose_m3(self, bank_m3: float) -> float:
        return bank_m3 * (1.0 + self.swell)


@dataclass(frozen=True)
class Bed:
    """A truck's body: inside length and width, side depth, floor height above ground, and the
    heaped (SAE 2:1) capacity, computed from the geometry unless the site file gives it."""

    length_m: float
    width_m: float
    depth_m: float
    floor_height_m: float
    heaped_m3: float

    @staticmethod
    def heaped_2to1(length_m: float, width_m: float, depth_m: float) -> float:
        """Struck volume plus a 2:1 heap: a hip roof of rise W/4 over the L x W opening."""
        struck = length_m * width_m * depth_m
        w = min(width_m, length_m)
        return struck + w * w * (3.0 * max(length_m, width_m) - w) / 24.0


@dataclass(frozen=True)
class TruckType:
    """One haul-truck model (mapped to ``sim.truck.TruckSpec`` by the simulator side)."""

    name: str
    rated_payload_t: float
    max_payload_t: float
    bed: Bed
    empty_speed_m_s: float
    loaded_speed_m_s: float
    length_m: float
    width_m: float
    accel_m_s2: float
    decel_m_s2: float
    min_gap_m: float = 5.0

    def to_sim_spec(self) -> TruckSpec:
        """The simulator's ``sim.truck.TruckSpec`` of this type (rails = floor + side depth)."""

        return TruckSpec(
            name=self.name,
            length_m=self.length_m,
            width_m=self.width_m,
            bed_length_m=self.bed.length_m,
            bed_width_m=self.bed.width_m,
            bed_depth_m=self.bed.depth_m,
            rail_height_m=self.bed.floor_height_m + self.bed.depth_m,
            rated_payload_t=self.rated_payload_t,
            max_payload_t=self.max_payload_t,
        )

    def centre_for_bed(self, bed: Pose2D) -> Pose2D:
        """The truck's centre pose when its bed centre is at ``bed`` (the bed sits flush with
        the rear, as in ``sim.truck``): a stand pose is a bed pose."""
        return bed.compose((self.length_m - self.bed.length_m) / 2.0, 0.0)


@dataclass(frozen=True)
class Truck:
    id: str
    type: TruckType
    home: str | None  # the excavator the fixed-assignment policy sends it to
    depart_s: float  # when it leaves the park at the start of the shift


@dataclass(frozen=True)
class StopPoint:
    """Where a truck stops: the end of road ``edge`` arriving at ``node``, and the truck's pose
    there (for a stand: the bed centre, heading along the truck)."""

    node: str
    edge: str
    pose: Pose2D
    ground_z_m: float = 0.0


@dataclass(frozen=True)
class LoadingSpot:
    """How an excavator loads trucks: one truck under the bucket at ``stand``, the rest queue at
    ``staging``. The truck exchange is the drive from staging to stand plus ``spot_time_s``."""

    stand: StopPoint
    staging: StopPoint
    spot_time_s: float
    first_pass_delay_s: float
    pass_cycle: Distribution  # s per bucket pass (schedule fidelity)
    bucket_fill: Distribution  # fraction of the heaped bucket, loose
    dumps: tuple[str, ...]  # where its trucks may dump
    material_bank_m3: float | None = None  # what there is to load (None: no limit)


@dataclass(frozen=True)
class Excavator:
    id: str
    machine: str
    pose: Pose2D
    task_file: str | None
    tree_file: str | None
    loading: LoadingSpot | None
    bucket_heaped_m3: float
    task: Task | None = field(default=None, compare=False, repr=False)
    model: MachineModel | None = field(default=None, compare=False, repr=False)

    @property
    def loads_trucks(self) -> bool:
        return self.loading is not None


@dataclass(frozen=True)
class DumpSite:
    id: str
    stop: StopPoint
    duration: Distribution  # s per truck, spotting at the dump included
    capacity: int  # trucks dumping at once


class FaultKind(str, Enum):
    EXCAVATOR_BREAKDOWN = "excavator_breakdown"
    TRUCK_BREAKDOWN = "truck_breakdown"
    ROAD_BLOCK = "road_block"


@dataclass(frozen=True)
class Fault:
    """A planned fault: ``target`` is an excavator, truck or road edge id; ``duration_s`` None
    means until the end of the shift."""

    kind: FaultKind
    target: str
    at_s: float
    duration_s: float | None = None

    @property
    def end_s(self) -> float:
        return math.inf if self.duration_s is None else self.at_s + self.duration_s


class HaulModel(str, Enum):
    SUMO = "sumo"
    DISTRIBUTION = "distribution"


@dataclass(frozen=True)
class HaulTravel:
    """``distribution``: each leg takes its free-flow road time x a draw of ``factor``."""

    model: HaulModel
    factor: Distribution


@dataclass(frozen=True)
class SumoOptions:
    step_length_s: float = 1.0
    time_to_teleport_s: float = 300.0
    jam_threshold_s: float = 60.0


@dataclass(frozen=True)
class DispatchRules:
    policy: str
    payload_band: tuple[float, float]  # fractions of rated payload; never above max payload


@dataclass(frozen=True)
class Site:
    name: str
    source_file: str
    origin: Origin
    seed: int
    shift_s: float
    soil: Soil
    excavators: tuple[Excavator, ...]
    dumps: tuple[DumpSite, ...]
    roads: Roads
    truck_types: Mapping[str, TruckType]
    trucks: tuple[Truck, ...]
    park: StopPoint
    dispatch: DispatchRules
    haul: HaulTravel
    sumo: SumoOptions
    faults: tuple[Fault, ...] = ()

    @property
    def loaders(self) -> tuple[Excavator, ...]:
        """The excavators that load trucks, in site-file order."""
        return tuple(e for e in self.excavators if e.loading is not None)

    def excavator(self, exc_id: str) -> Excavator:
        return next(e for e in self.excavators if e.id == exc_id)

    def dump(self, dump_id: str) -> DumpSite:
        return next(d for d in self.dumps if d.id == dump_id)

    def truck(self, truck_id: str) -> Truck:
        return next(t for t in self.trucks if t.id == truck_id)

    @property
    def base_dir(self) -> Path:
        return Path(self.source_file).resolve().parent

    def with_fleet_size(self, n: int) -> Site:
        """The same site with ``n`` trucks: the site's trucks repeated in order (new ids
        continue the first truck's prefix), departures spaced as in the file."""
        if n < 1:
            raise ValueError("a fleet needs at least one truck")
        base = self.trucks
        gap = base[1].depart_s - base[0].depart_s if len(base) > 1 else 0.0
        trucks = []
        for k in range(n):
            t = base[k % len(base)]
            tid = t.id if k < len(base) else f"{t.id}_{k // len(base) + 1}"
            trucks.append(replace(t, id=tid, depart_s=base[0].depart_s + k * gap))
        ids = {t.id for t in trucks}
        faults = tuple(
            f for f in self.faults if f.kind is not FaultKind.TRUCK_BREAKDOWN or f.target in ids
        )
        return replace(self, trucks=tuple(trucks), faults=faults)

    def with_changes(
        self,
        *,
        shift_s: float | None = None,
        policy: str | None = None,
        seed: int | None = None,
        haul: HaulModel | None = None,
    ) -> Site:
        """Command-line overrides of the file's shift, policy, seed and haul model."""
        out = self
        if shift_s is not None:  # faults after the new end would never happen
            out = replace(
                out, shift_s=shift_s, faults=tuple(f for f in out.faults if f.at_s < shift_s)
            )
        if policy is not None:
            out = replace(out, dispatch=replace(out.dispatch, policy=policy))
        if seed is not None:
            out = replace(out, seed=seed)
        if haul is not None:
            out = replace(out, haul=replace(out.haul, model=haul))
        return out
