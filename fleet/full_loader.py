"""The full fidelity's ``Loader``: an excavator's behaviour tree dumping into a simulated truck.

``TreeLoader`` implements ``fleet.loading.Loader`` for one truck-loading excavator running its
tree on the simulator (``fleet.full``). The coordinator spots a truck (``truck_spotted``): the
truck's ``sim.truck.SimTruck`` moves onto the stand beside the excavator, ``spotted``, and the
tree's ``WaitForTruck`` finds its bed through ``truck_bed`` (the context's ``truck_source``); the
MRSP's truck dump mode aims at the lowest spot of that bed. A *pass* is a real dump: the rise of
the SimTruck's ``load_m3()`` seen after a world step (``scan``), reported to the coordinator,
which releases the truck once the payload is in the target band. Before each dump the loader
checks the bucket against the payload left: a bucket that would take the truck past its
maximum is held back (the tree waits with it) and the truck leaves with what it has. When the
truck leaves, its SimTruck departs and its bed is emptied off site (the soil counts as hauled).

A stand given in the task's base frame (``dump.truck_stand_base_m``) follows the excavator: the
truck stands at that offset from the route point the excavator works at (``StandRule``). A
stand given in map coordinates in the site file stays where it is.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

from base.geometry import Pose2D
from fleet.loading import PassEvent, PayloadLimits
from skills.machine_port import TruckBed

# The bucket load estimate is ~3 % (1 sigma) off (sim.sensors): hold back a bucket unless it fits
# with four sigma to spare, so an under-read never takes a truck past its maximum.
LOAD_ESTIMATE_MARGIN = 0.12
PASS_MIN_M3 = 1e-6  # a bed rising less than this is rounding, not a pass

ReleaseHook = Callable[[str, float, str], bool]
"""``release(excavator_id, t_s, note)``: send the truck under the bucket off with what it has."""


@dataclass(frozen=True)
class StandRule:
    """Where a truck's bed centre stands for one excavator.

    ``fixed``: a map pose (the site file's ``stand.xy_m``). Otherwise ``offset`` (the task's
    ``truck_stand_base_m`` and ``truck_heading_deg``) from the route point nearest the
    excavator: the stand moves along with the excavator from route point to route point.
    """

    fixed: Pose2D | None = None
    offset: Pose2D | None = None
    route_points: tuple[Pose2D, ...] = ()

    @property
    def follows(self) -> bool:
        return self.fixed is None

    def bed_pose(self, base: Pose2D) -> Pose2D:
        if self.fixed is not None:
            return self.fixed
        assert self.offset is not None and self.route_points
        rp = min(self.route_points, key=base.distance)  # first of equals: ties stay put
        return rp.compose(self.offset.x, self.offset.y, self.offset.heading_rad)

    def all_bed_poses(self) -> tuple[Pose2D, ...]:
        if self.fixed is not None:
            return (self.fixed,)
        assert self.offset is not None
        o = self.offset
        return tuple(rp.compose(o.x, o.y, o.heading_rad) for rp in self.route_points)


class TreeLoader:
    """``fleet.loading.Loader`` over one excavator's tree on the simulator (module docstring)."""

    def __init__(
        self,
        excavator_id: str,
        *,
        world: Any,
        stand: StandRule,
        centre_for_bed: Callable[[str, Pose2D], Pose2D],
        control: Any,
        release: ReleaseHook | None = None,
        margin: float = LOAD_ESTIMATE_MARGIN,
    ) -> None:
        self._id = excavator_id
        self.world = world
        self.machine = world.machines[excavator_id]
        self.stand = stand
        self.centre_for_bed = centre_for_bed  # truck id, bed pose -> the truck's centre pose
        self.control = control
        self.release = release
        self.restart: Callable[[float], None] | None = None  # rebuilds the tree after a repair
        self.margin = margin
        self.truck_id: str | None = None
        self.limits: PayloadLimits | None = None
        self.broken = False
        self.held_back = 0  # buckets held back because they would overload the truck
        self.loads: list[tuple[str, float]] = []  # (truck, tonnes) as each truck left
        self._seen_m3 = 0.0
        self._last_s = 0.0
        self._bed_pose: Pose2D | None = None
        self._pending: list[PassEvent] = []

    @property
    def excavator_id(self) -> str:
        return self._id

    # -- the Loader port (the coordinator calls these) -----------------------------------------
    def truck_spotted(self, bed: TruckBed, limits: PayloadLimits, t_s: float) -> None:
        truck = self.world.trucks[bed.truck_id]
        self.truck_id, self.limits = bed.truck_id, limits
        self._place(truck, self.stand.bed_pose(self.machine.true_pose2d()))
        truck.spotted = True
        self._seen_m3 = truck.load_m3()
        self._last_s = t_s

    def bed_changed(self, bed: TruckBed, t_s: float) -> None:
        """Nothing to do: the SimTruck's bed is the truth the tree reads."""

    def truck_released(self, truck_id: str, t_s: float) -> None:
        if truck_id != self.truck_id:
            return
        truck = self.world.trucks[truck_id]
        self.loads.append((truck_id, truck.payload_t()))
        truck.depart()
        truck.empty_bed()  # hauled off site: the dump's soil leaves the world's budget here
        self.truck_id = self.limits = self._bed_pose = None

    def breakdown(self, t_s: float) -> None:
        """The excavator stops where it is: its tree is paused (motions cancelled)."""
        self.broken = True
        self.control.apply("pause", source="breakdown")

    def repaired(self, t_s: float) -> None:
        self.broken = False
        self.control.apply("resume", source="repair")
        if self.restart is not None:
            self.restart(t_s)

    def advance(self, t_s: float) -> list[PassEvent]:
        due = [p for p in self._pending if p.t_s <= t_s]
        self._pending = [p for p in self._pending if p.t_s > t_s]
        return due

    def next_event_s(self) -> float:
        return min((p.t_s for p in self._pending), default=math.inf)

    # -- the executive side -------------------------------------------------------------------
    def truck_bed(self) -> TruckBed | None:
        """The context's ``truck_source``: the spotted truck's bed, or ``None`` (no truck, the
        excavator broken down, or the bucket would overload the truck: then it is sent off)."""
        if self.truck_id is None or self.broken:
            return None
        truck = self.world.trucks[self.truck_id]
        if not truck.spotted:
            return None
        bed: TruckBed = truck.bed()
        if self._would_overload(bed):
            self._send_off(bed)
            return None
        return bed

    def _would_overload(self, bed: TruckBed) -> bool:
        if self.limits is None or bed.payload_t <= 0.0:
            return False
        bucket_t = self.machine.observe().bucket_load_m3 * self.world.soil.density_t_m3
        return bed.payload_t + bucket_t * (1.0 + self.margin) > self.limits.cap_t

    def _send_off(self, bed: TruckBed) -> None:
        self.held_back += 1
        note = (
            f"partial load: the next bucket would take {bed.truck_id} past "
            f"{self.limits.cap_t if self.limits else bed.max_payload_t:.1f} t"
        )
        if self.release is not None:
            self.release(self._id, self.world.time_s, note)

    def scan(self, t_s: float) -> None:
        """After a world step: soil that fell into the spotted bed is a pass at ``t_s``."""
        if self.truck_id is None:
            return
        now_m3 = self.world.trucks[self.truck_id].load_m3()
        if now_m3 > self._seen_m3 + PASS_MIN_M3:
            self._pending.append(
                PassEvent(self._id, self.truck_id, t_s, now_m3 - self._seen_m3, t_s - self._last_s)
            )
            self._last_s = t_s
        self._seen_m3 = now_m3

    def follow(self) -> None:
        """Move the spotted truck along when the excavator has moved to another route point
        (only base moves change the nearest route point, and the arm does not dump then)."""
        if self.truck_id is None or not self.stand.follows:
            return
        pose = self.stand.bed_pose(self.machine.true_pose2d())
        if self._bed_pose is not None and pose.distance(self._bed_pose) > 1e-6:
            self._place(self.world.trucks[self.truck_id], pose)

    def _place(self, truck: Any, bed_pose: Pose2D) -> None:
        truck.set_pose(self.centre_for_bed(truck.id, bed_pose))
        self._bed_pose = bed_pose
