"""``SimTrucks``: the fleet's trucks inside a simulator served over ROS 2 (``digsite ros sim``).

The fleet coordinator (``digsite ros fleet``) spots a truck under an excavator by publishing its
bed on ``/<id>/truck/bed``. The simulator puts a truck of that bed's size there (created on first
sight: the bed's length, width, floor and rails, a cab in front), so the bucket's soil lands in
a simulated bed the LiDAR sees; a DELETE marker sends it away with its load (hauled). The truck's
on-board scale goes out on ``/site/trucks/<truck>/payload`` (tonnes) whenever the load changes,
which is how the fleet counts the passes. Beds received are applied by the ``SimNode``'s stepping
timer (``after_step``), so the world is never touched from two threads.
"""

from __future__ import annotations

import logging
from collections import deque
from typing import Any

from app.ros import conversions as cv
from app.ros.runtime import publisher, subscription
from app.ros.topics import TRUCK_PAYLOAD, ExcavatorTopics, truck_payload_topic
from base.errors import LinkError
from sim.truck import TruckSpec
from skills.machine_port import Observation, TruckBed

log = logging.getLogger("digsite.ros.sim")

CAB_LENGTH_M = 3.0  # a truck's length in front of its bed (the bed sits at the rear)
BODY_MARGIN_M = 0.2  # body wider than the bed
REPUBLISH_S = 1.0


class SimTrucks:
    """Trucks the fleet spots at ``machine_id``, simulated in ``world``."""

    def __init__(self, node: Any, machine_id: str, world: Any, group: Any) -> None:
        self._node, self._world = node, world
        self.topics = ExcavatorTopics(machine_id)
        rel = "truck/bed"
        self._sub = subscription(
            node,
            self.topics.name(rel),
            self.topics.type_of(rel),
            self.topics.qos_of(rel),
            self._on_bed,
            group,
        )
        self._pubs: dict[str, Any] = {}
        self._versions: dict[str, int] = {}
        self.spotted: str | None = None
        self._inbox: deque[tuple[str, TruckBed | None]] = deque()
        self.errors: list[str] = []
        self._next_s = 0.0

    def _on_bed(self, msg: Any) -> None:
        truck_id = str(cv.field(msg, "ns")).rsplit("/", 1)[-1]
        try:
            bed = cv.truck_bed_or_none(msg)
        except LinkError as exc:
            self.errors.append(str(exc))
            log.warning("%s: %s", self.topics.name("truck/bed"), exc)
            return
        self._inbox.append((truck_id, bed))  # applied by the stepping timer

    def _apply(self) -> None:
        while self._inbox:
            truck_id, bed = self._inbox.popleft()
            if bed is None:
                self._leave(truck_id)
            else:
                self._spot(bed)

    def _spot(self, bed: TruckBed) -> None:
        if self.spotted not in (None, bed.truck_id):
            self._leave(self.spotted)
        truck = self._world.trucks.get(bed.truck_id)
        ground = float(self._world.terrain.height_at_xy(bed.pose.x, bed.pose.y))
        if truck is None:
            spec = TruckSpec(
                name=f"fleet-{bed.truck_id}",
                length_m=bed.length_m + CAB_LENGTH_M,
                width_m=bed.width_m + BODY_MARGIN_M,
                bed_length_m=bed.length_m,
                bed_width_m=bed.width_m,
                bed_depth_m=bed.rail_z_m - bed.floor_z_m,
                rail_height_m=bed.rail_z_m - ground,
                rated_payload_t=bed.rated_payload_t or 20.0,
                max_payload_t=bed.max_payload_t or bed.rated_payload_t or 24.0,
            )
            truck = self._world.add_truck(bed.truck_id, spec, self._centre(bed, spec))
        elif self.spotted != bed.truck_id:
            truck.set_pose(self._centre(bed, truck.spec))
        truck.spotted = True
        self.spotted = bed.truck_id
        self._pub(bed.truck_id)  # matched before the first pass lands

    @staticmethod
    def _centre(bed: TruckBed, spec: Any) -> Any:
        return bed.pose.compose(-spec.bed_offset_m, 0.0)

    def _leave(self, truck_id: str) -> None:
        truck = self._world.trucks.get(truck_id)
        if truck is not None and truck.on_site:
            truck.empty_bed()  # hauled away: it counts in the soil budget
            truck.depart()
            self._publish(truck_id, 0.0)
        if self.spotted == truck_id:
            self.spotted = None

    def after_step(self, obs: Observation) -> None:
        """Publish the spotted truck's payload when its load changed, and once a second
        (simulated) anyway: a reading lost in discovery is replaced by the next."""
        self._apply()
        truck_id = self.spotted
        if truck_id is None:
            return
        truck = self._world.trucks[truck_id]
        changed = self._versions.get(truck_id) != truck.version
        if changed or obs.time_s + 1e-9 >= self._next_s:
            self._versions[truck_id] = truck.version
            self._next_s = obs.time_s + REPUBLISH_S
            self._publish(truck_id, float(truck.payload_t()))

    def _pub(self, truck_id: str) -> Any:
        pub = self._pubs.get(truck_id)
        if pub is None:
            pub = publisher(self._node, truck_payload_topic(truck_id), *TRUCK_PAYLOAD)
            self._pubs[truck_id] = pub
        return pub

    def _publish(self, truck_id: str, payload_t: float) -> None:
        self._pub(truck_id).publish(cv.to_ros(TRUCK_PAYLOAD[0], cv.float_msg(payload_t)))
