"""``FleetNode``: the fleet coordinator as a ROS 2 node (``digsite ros fleet SITE.yaml``).

The coordinator (``fleet.coordinator.Coordinator``, the same state machine as ``digsite fleet
simulate``) runs on the node's clock (``/clock`` from the simulator, or wall time) with the
site's travel model moving the trucks. Each truck-loading excavator's ``Loader`` is a
``RosLoader``: it counts a bucket pass when the spotted truck's on-board scale
(``/site/trucks/<truck>/payload``, tonnes) has risen and then held still for ``settle_s``.
When the coordinator spots a truck at an excavator, or the payload after a pass changes its
bed, the bed goes out on ``/<excavator>/truck/bed`` (latched, the excavator's ``RosMachine``
puts it on the blackboard); when it releases the truck, a DELETE marker. Truck poses go out on
``/site/trucks/<truck>/pose`` once a second and the KPIs on ``/site/kpis`` at the end.
"""

from __future__ import annotations

import logging
import math
import threading
from pathlib import Path
from typing import Any

from app.observers.fleet import fleet_result
from app.ros import conversions as cv
from app.ros.qos import QosKind
from app.ros.runtime import publisher, subscription
from app.ros.topics import (
    SITE_TOPICS,
    TRUCK_PAYLOAD,
    TRUCK_POSE,
    site_topic,
    truck_payload_topic,
    truck_pose_topic,
)
from fleet.coordinator import Coordinator
from fleet.loading import PassEvent, PayloadLimits
from fleet.simulate import make_travel
from skills.machine_port import TruckBed

log = logging.getLogger("digsite.ros.fleet")

EPS_T = 1e-3  # a scale reading this much above the counted payload is soil that landed


class RosLoader:
    """A ``fleet.loading.Loader`` fed by the spotted truck's scale over ROS 2 (thread-safe:
    readings arrive on the executor thread, the coordinator polls from the main one)."""

    def __init__(
        self, excavator_id: str, bank_density_t_m3: float, *, settle_s: float = 1.0
    ) -> None:
        self._id = excavator_id
        self.density = bank_density_t_m3
        self.settle_s = settle_s
        self._lock = threading.Lock()
        self._truck: str | None = None
        self._counted_t = 0.0
        self._last_pass_s = 0.0
        self._pending: tuple[float, float] | None = None  # (payload, when it last changed)
        self._broken = False
        self.readings = 0

    @property
    def excavator_id(self) -> str:
        return self._id

    def on_payload(self, truck_id: str, payload_t: float, t_s: float) -> None:
        with self._lock:
            self.readings += 1
            if truck_id != self._truck or self._broken:
                return
            rose = payload_t > self._counted_t + EPS_T
            if rose and (self._pending is None or abs(payload_t - self._pending[0]) > 1e-9):
                self._pending = (payload_t, t_s)  # still falling in: settle again

    def truck_spotted(self, bed: TruckBed, limits: PayloadLimits, t_s: float) -> None:
        with self._lock:
            self._truck, self._counted_t = bed.truck_id, bed.payload_t
            self._pending, self._last_pass_s = None, t_s

    def bed_changed(self, bed: TruckBed, t_s: float) -> None:
        with self._lock:
            if bed.truck_id == self._truck:
                self._counted_t = max(self._counted_t, bed.payload_t)

    def truck_released(self, truck_id: str, t_s: float) -> None:
        with self._lock:
            if truck_id == self._truck:
                self._truck, self._pending = None, None

    def breakdown(self, t_s: float) -> None:
        with self._lock:
            self._broken, self._pending = True, None

    def repaired(self, t_s: float) -> None:
        with self._lock:
            self._broken = False

    def next_event_s(self) -> float:
        with self._lock:
            return math.inf if self._pending is None else self._pending[1] + self.settle_s

    def advance(self, t_s: float) -> list[PassEvent]:
        with self._lock:
            if self._pending is None or self._truck is None:
                return []
            payload, changed_s = self._pending
            at = changed_s + self.settle_s
            if at > t_s + 1e-9:
                return []
            tonnes = payload - self._counted_t
            self._counted_t, self._pending = payload, None
            cycle, self._last_pass_s = at - self._last_pass_s, at
            return [PassEvent(self._id, self._truck, at, tonnes / self.density, cycle)]


class FleetNode:
    """The coordinator of ``site`` on ``ros.node``; ``start(t)``, then ``tick(t)`` often."""

    def __init__(self, ros: Any, site: Any, run_dir: Path, *, pose_period_s: float = 1.0) -> None:
        self.site = site
        self.node = ros.node
        self._clock = ros.now_s
        self.t0_s = 0.0  # the node's clock when the shift started: shift time = clock - t0
        self.loaders = {e.id: RosLoader(e.id, site.soil.bank_density_t_m3) for e in site.loaders}
        travel = make_travel(site, run_dir)
        self.travel = travel
        self.coordinator = Coordinator(
            site,
            loaders=self.loaders,
            travel=travel,
            on_spotted=self._spotted,
            mode="ros",
            dispatch_cycle_s=getattr(travel, "step_length_s", 0.0),
        )
        self._beds = {
            e.id: publisher(
                self.node, f"/{e.id}/truck/bed", "visualization_msgs/msg/Marker", QosKind.LATCHED
            )
            for e in site.loaders
        }
        self._last_bed: dict[str, str] = {}
        self._poses = {
            t.id: publisher(self.node, truck_pose_topic(t.id), *TRUCK_POSE) for t in site.trucks
        }
        self._kpis = publisher(self.node, site_topic("kpis"), *SITE_TOPICS["kpis"])
        self._subs = [
            subscription(
                self.node, truck_payload_topic(t.id), *TRUCK_PAYLOAD, self._payload_callback(t.id)
            )
            for t in site.trucks
        ]
        self.pose_period_s = pose_period_s
        self._next_pose_s = -math.inf

    def now(self) -> float:
        """Shift time: seconds since ``start``, on the node's clock."""
        return self._clock() - self.t0_s

    def _payload_callback(self, truck_id: str) -> Any:
        def callback(msg: Any) -> None:
            t = self.now()
            for loader in self.loaders.values():
                loader.on_payload(truck_id, float(cv.field(msg, "data")), t)

        return callback

    def _spotted(self, excavator_id: str, bed: TruckBed | None) -> None:
        t = self.coordinator.now_s
        pub = self._beds[excavator_id]
        if bed is not None:
            self._last_bed[excavator_id] = bed.truck_id
            msg = cv.truck_bed_msg(bed, t)
            log.info(
                "%s: truck %s spotted, payload %.1f t", excavator_id, bed.truck_id, bed.payload_t
            )
        elif excavator_id in self._last_bed:
            msg = cv.truck_bed_gone_msg(self._last_bed.pop(excavator_id), t)
        else:
            return
        pub.publish(cv.to_ros("visualization_msgs/msg/Marker", msg))

    def start(self) -> None:
        """The shift starts now (shift time 0)."""
        self.t0_s = self._clock()
        self.coordinator.start(0.0)

    def tick(self) -> float:
        """Process everything due up to now and publish the truck poses when due; returns the
        shift time."""
        t_s = max(self.now(), self.coordinator.now_s)
        self.coordinator.run(t_s)
        if t_s + 1e-9 >= self._next_pose_s:
            self._next_pose_s = t_s + self.pose_period_s
            for truck_id, (pose, _phase) in self.coordinator.truck_poses(t_s).items():
                self._poses[truck_id].publish(
                    cv.to_ros(TRUCK_POSE[0], cv.truck_pose_msg(truck_id, pose, t_s))
                )
        return t_s

    def finish(self, out_dir: Path | None = None, *, wall_s: float = 0.0) -> Any:
        """The schedule so far (the shift cut at now if it stopped early), its KPIs
        (published on ``/site/kpis``) and, with ``out_dir``, the report."""

        t_s = min(self.coordinator.now_s, float(self.site.shift_s))
        self.travel.close()
        schedule = self.coordinator.finish(t_s)
        site = (
            self.site if t_s >= self.site.shift_s else self.site.with_changes(shift_s=max(t_s, 1.0))
        )
        result = fleet_result(site, schedule, wall_s, out_dir, [])
        self._kpis.publish(cv.to_ros(SITE_TOPICS["kpis"][0], cv.json_msg(result.kpis)))
        return result
