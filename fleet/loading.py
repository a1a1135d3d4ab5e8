"""Loading a truck under an excavator's bucket: payload limits, pass sizing, the ``Loader`` port.

The coordinator owns the payload. When a truck is spotted it tells the excavator's ``Loader``
(``truck_spotted``) with the truck's ``skills.machine_port.TruckBed`` and its ``PayloadLimits``; the
loader reports passes (time, bank m3) from ``advance``; after each pass the coordinator either
releases the truck (payload in the target band) or hands the loader the updated bed
(``bed_changed``). ``ScheduleLoader`` draws pass cycle times from a distribution (the schedule
fidelity); the full fidelity's ``TreeLoader`` (in the executive) reports the passes the
excavator's behaviour tree dumps into the simulated bed, and puts the bed on its blackboard
through the coordinator's ``on_spotted`` hook.

Volumes: bank m3 (in situ) x density = tonnes; loose m3 = bank x (1 + swell) is what fills a
bucket or a bed.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass
from typing import Protocol, runtime_checkable

import numpy as np

from fleet.distributions import Distribution
from fleet.site_model import Soil, StopPoint, TruckType
from skills.machine_port import TruckBed

SpottedHook = Callable[[str, "TruckBed | None"], None]
"""``on_spotted(excavator_id, bed)``: a truck was spotted under that excavator (``bed``) or left
it (``None``). The full fidelity puts ``bed`` on the excavator's blackboard for the MRSP."""

EPS_T = 1e-9


@dataclass(frozen=True)
class PayloadLimits:
    """Where loading a truck stops, in tonnes.

    ``lo_t``: release once the payload reaches it; ``target_t``: a partial last pass aims here;
    ``hi_t``: a full pass may not take the payload above it; ``cap_t``: never above (the smaller
    of the maximum payload and the heaped bed full of loose soil).
    """

    lo_t: float
    target_t: float
    hi_t: float
    cap_t: float

    @staticmethod
    def for_truck(tt: TruckType, soil: Soil, band: tuple[float, float]) -> PayloadLimits:
        volume_cap_t = soil.tonnes(tt.bed.heaped_m3 / (1.0 + soil.swell))
        cap = min(tt.max_payload_t, volume_cap_t)
        target = min(tt.rated_payload_t, cap)
        lo = min(band[0] * tt.rated_payload_t, target)
        hi = max(min(band[1] * tt.rated_payload_t, cap), target)
        return PayloadLimits(lo, target, hi, cap)

    def in_band(self, payload_t: float) -> bool:
        return payload_t >= self.lo_t - EPS_T


def plan_pass_bank_m3(
    payload_t: float, limits: PayloadLimits, full_pass_bank_m3: float, soil: Soil
) -> float:
    """Bank m3 of the next pass: a full bucket while the payload stays at or under ``hi_t``,
    else a partial one bringing it to ``target_t``; 0 once the payload is in the band."""
    if limits.in_band(payload_t):
        return 0.0
    full_t = soil.tonnes(full_pass_bank_m3)
    if payload_t + full_t <= limits.hi_t + EPS_T:
        return full_pass_bank_m3
    return soil.bank_m3(max(limits.target_t - payload_t, 0.0))


def expected_passes(limits: PayloadLimits, full_pass_bank_m3: float, soil: Soil) -> int:
    """Passes to load an empty truck with every bucket at its mean fill."""
    payload, n = 0.0, 0
    while not limits.in_band(payload) and n < 1000:
        payload += soil.tonnes(plan_pass_bank_m3(payload, limits, full_pass_bank_m3, soil))
        n += 1
    return n


def bed_at(truck_id: str, tt: TruckType, stand: StopPoint, payload_t: float) -> TruckBed:
    """The ``TruckBed`` of a truck spotted at ``stand`` (the stand pose is the bed centre)."""
    floor = stand.ground_z_m + tt.bed.floor_height_m
    return TruckBed(
        truck_id,
        stand.pose,
        tt.bed.length_m,
        tt.bed.width_m,
        floor,
        floor + tt.bed.depth_m,
        payload_t,
        tt.rated_payload_t,
        tt.max_payload_t,
    )


@dataclass(frozen=True)
class PassEvent:
    """One bucket emptied into the truck under the bucket at ``t_s``."""

    excavator_id: str
    truck_id: str
    t_s: float
    bank_m3: float
    cycle_s: float


@runtime_checkable
class Loader(Protocol):
    """An excavator loading the truck under its bucket, as the coordinator sees it."""

    @property
    def excavator_id(self) -> str: ...

    def truck_spotted(self, bed: TruckBed, limits: PayloadLimits, t_s: float) -> None: ...

    def bed_changed(self, bed: TruckBed, t_s: float) -> None:
        """The bed after a pass the coordinator accepted (the payload rose); keep loading."""
        ...

    def truck_released(self, truck_id: str, t_s: float) -> None:
        """The truck leaves (loaded, or moved off by a breakdown); stop dumping into it."""
        ...

    def breakdown(self, t_s: float) -> None: ...

    def repaired(self, t_s: float) -> None: ...

    def advance(self, t_s: float) -> list[PassEvent]:
        """Passes completed up to and including ``t_s``, in time order."""
        ...

    def next_event_s(self) -> float:
        """When the next pass may land (``inf`` if none is pending)."""
        ...


class ScheduleLoader:
    """Pass cycles drawn from the site's distribution; bucket fill drawn per pass.

    Loading time per truck = ``first_pass_delay_s`` + the sum of the pass cycles; each pass's
    soil lands at the end of its cycle.
    """

    def __init__(
        self,
        excavator_id: str,
        *,
        pass_cycle: Distribution,
        bucket_fill: Distribution,
        bucket_heaped_m3: float,
        soil: Soil,
        first_pass_delay_s: float,
        rng: np.random.Generator,
        material_bank_m3: float | None = None,
    ) -> None:
        self._id = excavator_id
        self.pass_cycle = pass_cycle
        self.bucket_fill = bucket_fill
        self.bucket_heaped_m3 = bucket_heaped_m3
        self.soil = soil
        self.first_pass_delay_s = first_pass_delay_s
        self.rng = rng
        self._bed: TruckBed | None = None
        self._limits: PayloadLimits | None = None
        self._pending: PassEvent | None = None
        self._broken = False
        self.remaining_bank_m3 = math.inf if material_bank_m3 is None else material_bank_m3

    @property
    def excavator_id(self) -> str:
        return self._id

    def full_pass_bank_m3(self, fill: float | None = None) -> float:
        f = self.bucket_fill.mean if fill is None else fill
        return self.bucket_heaped_m3 * f / (1.0 + self.soil.swell)

    def truck_spotted(self, bed: TruckBed, limits: PayloadLimits, t_s: float) -> None:
        self._bed, self._limits = bed, limits
        self._schedule(t_s, self.first_pass_delay_s)

    def bed_changed(self, bed: TruckBed, t_s: float) -> None:
        if self._bed is not None and bed.truck_id == self._bed.truck_id:
            self._bed = bed
            self._schedule(t_s, 0.0)

    def truck_released(self, truck_id: str, t_s: float) -> None:
        if self._bed is not None and self._bed.truck_id == truck_id:
            self._bed = self._limits = self._pending = None

    def breakdown(self, t_s: float) -> None:
        self._broken = True
        self._pending = None

    def repaired(self, t_s: float) -> None:
        self._broken = False

    def _schedule(self, t_s: float, delay_s: float) -> None:
        assert self._bed is not None and self._limits is not None
        if self._broken:
            return
        cycle = self.pass_cycle.sample(self.rng)
        fill = self.bucket_fill.sample(self.rng)
        volume = plan_pass_bank_m3(
            self._bed.payload_t, self._limits, self.full_pass_bank_m3(fill), self.soil
        )
        volume = min(volume, self.remaining_bank_m3)  # the last bucket of the pile
        if volume <= 1e-9:
            self._pending = None
            return
        self._pending = PassEvent(
            self._id, self._bed.truck_id, t_s + delay_s + cycle, volume, delay_s + cycle
        )

    def advance(self, t_s: float) -> list[PassEvent]:
        p = self._pending
        if p is None or p.t_s > t_s:
            return []
        self._pending = None
        self.remaining_bank_m3 -= p.bank_m3
        return [p]

    def next_event_s(self) -> float:
        return self._pending.t_s if self._pending is not None else math.inf
