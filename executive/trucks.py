"""A truck shuttle for single-excavator runs in truck-dump mode (``digsite run``).

Without a fleet, two trucks take turns at the excavator's truck stand: once the spotted one's
payload reaches the target band (the rated payload, or the next pass would pass the maximum) it
leaves with its load (counted as hauled) and the other one arrives after the exchange time. The
fleet layer replaces this with the coordinator and SUMO traffic.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

from base.geometry import Pose2D
from skills.machine_port import TruckBed

POOL = ("truck1", "truck2")
FOLLOW_M = 1.5


def add_truck_pool(world: Any, spec: Any, park: Pose2D) -> None:
    """Create the shuttle's trucks (parked off site) when the world is built, so the scenario
    is the same for a fresh run and a resumed one."""
    for tid in POOL:
        world.add_truck(tid, spec, park).depart()


class TruckShuttle:
    def __init__(
        self, world: Any, stand: Callable[[], Pose2D], *, bucket_m3: float, exchange_s: float = 45.0
    ) -> None:
        self.world = world
        self.stand = stand
        self.bucket_t = bucket_m3 * world.soil.density_t_m3
        self.exchange_s = exchange_s
        self.current: str | None = None
        self.next_index = 0
        self.arrive_at_s = 0.0
        self.loads: list[tuple[str, float]] = []

    def bed(self) -> TruckBed | None:
        """The spotted truck's bed (None while trucks exchange)."""
        if self.current is None:
            return None
        truck = self.world.trucks[self.current]
        return truck.bed() if truck.spotted else None

    def tick(self, now_s: float, excavator_busy: bool) -> None:
        """Release a full truck, bring the next one; call once per executive tick."""
        if self.current is not None and not excavator_busy:
            truck = self.world.trucks[self.current]
            stand = self.stand()
            if truck.pose.distance(stand) > FOLLOW_M:  # the excavator moved on: drive along
                truck.set_pose(stand)
            payload = truck.payload_t()
            spec = truck.spec
            if payload >= spec.rated_payload_t or payload + self.bucket_t > spec.max_payload_t:
                self.loads.append((truck.id, payload))
                truck.empty_bed()
                truck.depart()
                self.current = None
                self.arrive_at_s = now_s + self.exchange_s
        if self.current is None and now_s >= self.arrive_at_s - 1e-9:
            tid = POOL[self.next_index % len(POOL)]
            self.next_index += 1
            truck = self.world.trucks[tid]
            truck.set_pose(self.stand())
            truck.spotted = True
            self.current = tid

    def to_state(self) -> dict[str, Any]:
        return {
            "current": self.current,
            "next_index": self.next_index,
            "arrive_at_s": self.arrive_at_s,
            "loads": self.loads,
        }

    def restore(self, state: dict[str, Any]) -> None:
        self.current = state.get("current")
        self.next_index = int(state.get("next_index", 0))
        self.arrive_at_s = float(state.get("arrive_at_s", 0.0))
        self.loads = [(str(a), float(b)) for a, b in state.get("loads", [])]
