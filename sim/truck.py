"""Simulated haul trucks: a pose, a bed box with a heightmap receiving dumps, a spotted flag.

The bed heightmap lives in the bed frame (x along the truck, origin at the bed centre) and holds
the load's thickness above the bed floor; its edges are the bed walls, so a dump heaps up inside
the box. Soil in the bed is bank m^3 like everywhere in the simulator.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from base.errors import SimulationError
from base.geometry import Pose2D
from sim.terrain import deposit_cone
from skills.machine_port import TruckBed

FloatArray = NDArray[np.float64]


@dataclass(frozen=True)
class TruckSpec:
    """A haul truck model. Heights are above the ground the truck stands on."""

    name: str = "tipper-20t"
    length_m: float = 8.6
    width_m: float = 2.55
    bed_length_m: float = 5.2
    bed_width_m: float = 2.3
    bed_depth_m: float = 1.2
    rail_height_m: float = 2.9
    rated_payload_t: float = 20.0
    max_payload_t: float = 24.0
    bed_resolution_m: float = 0.1
    rail_width_m: float = 0.1

    def __post_init__(self) -> None:
        for name in (
            "length_m",
            "width_m",
            "bed_length_m",
            "bed_width_m",
            "bed_depth_m",
            "rail_height_m",
            "rated_payload_t",
            "max_payload_t",
            "bed_resolution_m",
        ):
            v = getattr(self, name)
            if not (isinstance(v, int | float) and math.isfinite(v) and v > 0):
                raise SimulationError(
                    f"truck spec '{self.name}': {name} must be a positive number, got {v!r}"
                )
        if self.bed_length_m > self.length_m or self.bed_width_m > self.width_m:
            raise SimulationError(
                f"truck spec '{self.name}': the bed "
                f"({self.bed_length_m} x {self.bed_width_m} m) does not fit the "
                f"truck ({self.length_m} x {self.width_m} m)"
            )
        if self.bed_depth_m >= self.rail_height_m:
            raise SimulationError(
                f"truck spec '{self.name}': bed_depth_m must be below rail_height_m"
            )
        if self.max_payload_t < self.rated_payload_t:
            raise SimulationError(
                f"truck spec '{self.name}': max_payload_t must be at least rated_payload_t"
            )

    @property
    def bed_offset_m(self) -> float:
        """Bed centre ahead of the truck centre (negative: the bed sits flush with the rear)."""
        return -(self.length_m - self.bed_length_m) / 2.0

    @staticmethod
    def tipper_20t() -> TruckSpec:
        """A 3-axle road tipper, about 20 t payload (typical figures of the class; estimates)."""
        return TruckSpec()

    @staticmethod
    def rigid_40t() -> TruckSpec:
        """A Cat 770-class rigid hauler: 36.3 t rated (Cat 770G); bed figures are estimates."""
        return TruckSpec(
            name="rigid-40t",
            length_m=9.8,
            width_m=4.6,
            bed_length_m=6.2,
            bed_width_m=3.9,
            bed_depth_m=1.6,
            rail_height_m=3.6,
            rated_payload_t=36.3,
            max_payload_t=40.0,
        )


class SimTruck:
    """One simulated truck; the world moves it with ``set_pose`` and reads its ``bed()``."""

    def __init__(
        self,
        id: str,
        spec: TruckSpec,
        pose: Pose2D,
        *,
        density_t_m3: float = 1.8,
        ground_fn: Callable[[float, float], float] | None = None,
    ) -> None:
        self.id = id
        self.spec = spec
        self.density_t_m3 = density_t_m3
        nx = max(2, round(spec.bed_length_m / spec.bed_resolution_m))
        ny = max(2, round(spec.bed_width_m / spec.bed_resolution_m))
        self.load = np.zeros((ny, nx))  # thickness above the bed floor (m)
        self.spotted = False
        self.on_site = True
        self.hauled_m3 = 0.0  # soil taken off site by empty_bed()
        self.ground_z_m = 0.0
        self.version = 0
        self._ground_fn = ground_fn
        self._listeners: list[Callable[[], None]] = []
        self._pose = Pose2D(0.0, 0.0, 0.0)
        self._cs = (1.0, 0.0)
        self.set_pose(pose)

    # -- pose and state -------------------------------------------------------------------------

    @property
    def pose(self) -> Pose2D:
        return self._pose

    def set_pose(self, pose: Pose2D) -> None:
        """Move the truck (its centre, heading along it); it stands on the terrain under it."""
        vals = (pose.x, pose.y, pose.heading_rad)
        if not all(isinstance(v, int | float) and math.isfinite(v) for v in vals):
            raise SimulationError(f"truck '{self.id}': pose must be finite, got {pose}")
        ground = self._ground_fn(pose.x, pose.y) if self._ground_fn is not None else 0.0
        self._changing()
        self._pose = Pose2D(float(pose.x), float(pose.y), float(pose.heading_rad))
        self._cs = (math.cos(self._pose.heading_rad), math.sin(self._pose.heading_rad))
        self.ground_z_m = ground
        self.on_site = True

    def depart(self) -> None:
        """The truck leaves the site (hauling): not seen by LiDAR, not a dump target."""
        self._changing()
        self.on_site = False
        self.spotted = False

    def empty_bed(self) -> float:
        """Dump the load off site (at the tip); the volume counts as hauled. Returns m^3."""
        vol = self.load_m3()
        self._changing()
        self.load[:] = 0.0
        self.hauled_m3 += vol
        return vol

    def add_listener(self, fn: Callable[[], None]) -> None:
        self._listeners.append(fn)

    def _changing(self) -> None:
        for fn in self._listeners:
            fn()
        self.version += 1

    # -- bed geometry ---------------------------------------------------------------------------

    @property
    def floor_z_m(self) -> float:
        return self.ground_z_m + self.spec.rail_height_m - self.spec.bed_depth_m

    @property
    def rail_z_m(self) -> float:
        return self.ground_z_m + self.spec.rail_height_m

    def bed_pose(self) -> Pose2D:
        return self._pose.compose(self.spec.bed_offset_m, 0.0)

    def bed_extent_local(self) -> tuple[float, float, float, float]:
        s = self.spec
        return -s.bed_length_m / 2, -s.bed_width_m / 2, s.bed_length_m / 2, s.bed_width_m / 2

    def bed_local(self, x: float, y: float) -> tuple[float, float]:
        """Map point to the bed frame."""
        p = self.bed_pose()
        c, s = math.cos(p.heading_rad), math.sin(p.heading_rad)
        dx, dy = x - p.x, y - p.y
        return c * dx + s * dy, -s * dx + c * dy

    def bed_contains(self, x: float, y: float) -> bool:
        """Whether a map point lies over the bed's inside (between the rails)."""
        lx, ly = self.bed_local(x, y)
        return abs(lx) <= self.spec.bed_length_m / 2 and abs(ly) <= self.spec.bed_width_m / 2

    def footprint_contains(self, x: float, y: float) -> bool:
        c, s = self._cs
        dx, dy = x - self._pose.x, y - self._pose.y
        lx, ly = c * dx + s * dy, -s * dx + c * dy
        return abs(lx) <= self.spec.length_m / 2 and abs(ly) <= self.spec.width_m / 2

    def surface_z_at(self, x: float, y: float) -> float:
        """Top of the truck at a map point in its footprint: load surface inside the rails, rail
        height on the rails and the rest of the body (as the LiDAR sees it)."""
        lx, ly = self.bed_local(x, y)
        s = self.spec
        if (
            abs(lx) < s.bed_length_m / 2 - s.rail_width_m
            and abs(ly) < s.bed_width_m / 2 - s.rail_width_m
        ):
            iy, ix = self._bed_cell(lx, ly)
            return self.floor_z_m + float(self.load[iy, ix])
        return self.rail_z_m

    def _bed_cell(self, lx: float, ly: float) -> tuple[int, int]:
        ny, nx = self.load.shape
        r = self.spec.bed_resolution_m
        ix = min(max(int((lx + self.spec.bed_length_m / 2) // r), 0), nx - 1)
        iy = min(max(int((ly + self.spec.bed_width_m / 2) // r), 0), ny - 1)
        return iy, ix

    # -- soil -----------------------------------------------------------------------------------

    def load_m3(self) -> float:
        return float(self.load.sum()) * self.spec.bed_resolution_m**2

    def payload_t(self, density_t_m3: float | None = None) -> float:
        d = self.density_t_m3 if density_t_m3 is None else density_t_m3
        return self.load_m3() * d

    def deposit(self, x: float, y: float, volume_m3: float, repose_deg: float) -> float:
        """Dump ``volume_m3`` at map point (x, y) over the bed; returns the volume added."""

        lx, ly = self.bed_local(x, y)
        hl, hw = self.spec.bed_length_m / 2, self.spec.bed_width_m / 2
        lx, ly = min(max(lx, -hl), hl), min(max(ly, -hw), hw)
        self._changing()
        return deposit_cone(
            self.load,
            (-hl, -hw),
            self.spec.bed_resolution_m,
            lx,
            ly,
            volume_m3,
            math.tan(math.radians(repose_deg)),
            relax=True,
            hard_z=np.zeros_like(self.load),
        )

    def bed(self) -> TruckBed:
        """The bed as the fleet reports it onto an excavator's blackboard."""
        s = self.spec
        return TruckBed(
            self.id,
            self.bed_pose(),
            s.bed_length_m,
            s.bed_width_m,
            self.floor_z_m,
            self.rail_z_m,
            self.payload_t(),
            s.rated_payload_t,
            s.max_payload_t,
        )
