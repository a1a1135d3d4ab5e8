"""SUMO haul traffic through libsumo: the one module that imports libsumo (lazily).

``write_sumo_inputs`` puts every SUMO input into the run directory (``sumo/site.{nod,edg,net}.xml``,
``sumo/site.rou.xml`` with one vType per truck type, ``sumo/site.add.xml`` with the stands,
staging points, dumps and park as POIs) and ``site.sumocfg`` beside them, so
``sumo-gui -c site.sumocfg`` opens the same roads. ``SumoTravel`` implements the
``TravelModel`` port: each truck is a vehicle of vClass ``truck`` with its type's length, width,
acceleration, braking and empty speed (loaded speed while loaded); every leg is
``changeTarget`` + a parking ``setStop`` at the end of the destination edge, and ``resume``
ends the stop when the coordinator sends the truck on. Vehicles are added when trucks first
leave the park. Teleports, jams (a truck not at a stop, below 0.1 m/s for
``jam_threshold_s``), collisions and reroutes come back as ``TravelIncident``.

libsumo holds one simulation per process: ``SumoTravel`` refuses to start a second one while
one is open, and ``close()`` (or the context manager) always ends it.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path
from typing import Any
from xml.sax.saxutils import quoteattr

from defusedxml import ElementTree

from base.errors import SimulationError, require
from base.geometry import Pose2D
from fleet.roads import build_network
from fleet.site_model import Site
from fleet.travel import (
    PARK,
    Arrival,
    Place,
    RoadTimes,
    TravelEvent,
    TravelIncident,
    stop_of,
)

EXECUTIVE_TICK_S = 0.1
STOP_FOREVER_S = 1.0e7  # a parking stop the coordinator ends with resume()
_ACTIVE: list[SumoTravel] = []


@dataclass(frozen=True)
class SumoFiles:
    config: Path
    net: Path
    routes: Path
    additional: Path
    net_from_cache: bool


def write_sumo_inputs(site: Site, run_dir: Path, *, step_length_s: float) -> SumoFiles:
    """Every SUMO input of the site, in ``run_dir`` (``site.sumocfg``) and ``run_dir/sumo``."""
    sdir = run_dir / "sumo"
    net, cached = build_network(site.roads, sdir)
    routes = sdir / "site.rou.xml"
    routes.write_text(_vtypes_xml(site), encoding="utf-8")
    additional = sdir / "site.add.xml"
    additional.write_text(_pois_xml(site), encoding="utf-8")
    cfg = run_dir / "site.sumocfg"
    cfg.write_text(_config_xml(site, step_length_s), encoding="utf-8")
    return SumoFiles(cfg, net, routes, additional, cached)


def _vtypes_xml(site: Site) -> str:
    lines = ['<?xml version="1.0" encoding="UTF-8"?>', "<routes>"]
    for tt in sorted(site.truck_types.values(), key=lambda t: t.name):
        lines.append(
            f'    <vType id={quoteattr(tt.name)} vClass="truck" guiShape="truck" '
            f'length="{tt.length_m:g}" width="{tt.width_m:g}" minGap="{tt.min_gap_m:g}" '
            f'accel="{tt.accel_m_s2:g}" decel="{tt.decel_m_s2:g}" '
            f'emergencyDecel="{max(tt.decel_m_s2 * 1.5, tt.decel_m_s2):g}" '
            f'maxSpeed="{tt.empty_speed_m_s:g}" sigma="0" tau="1.5"/>'
        )
    lines.append(
        '    <vType id="obstacle" vClass="truck" length="8" width="3" color="1,0,0" sigma="0"/>'
    )
    lines.append("</routes>")
    return "\n".join(lines) + "\n"


def _pois_xml(site: Site) -> str:
    lines = ['<?xml version="1.0" encoding="UTF-8"?>', "<additional>"]
    points = [("park", site.park.pose, "0,0,1")]
    for e in site.loaders:
        assert e.loading is not None
        points.append((f"stand_{e.id}", e.loading.stand.pose, "0,0.6,0"))
        points.append((f"staging_{e.id}", e.loading.staging.pose, "1,0.6,0"))
        points.append((f"excavator_{e.id}", e.pose, "1,1,0"))
    for e in site.excavators:
        if e.loading is None:
            points.append((f"excavator_{e.id}", e.pose, "1,1,0"))
    for d in site.dumps:
        points.append((f"dump_{d.id}", d.stop.pose, "0.5,0.3,0"))
    for pid, pose, colour in points:
        lines.append(
            f'    <poi id={quoteattr(pid)} x="{pose.x:.2f}" y="{pose.y:.2f}" '
            f'color="{colour}" layer="10"/>'
        )
    lines.append("</additional>")
    return "\n".join(lines) + "\n"


def _config_xml(site: Site, step_length_s: float) -> str:
    return f"""<?xml version="1.0" encoding="UTF-8"?>
<!-- digsite site {site.name!s}: open with `sumo-gui -c site.sumocfg` (roads, truck types, stops).
     The trucks are added by the fleet coordinator through libsumo during a run; the vehicles
     each run drove are in sumo/vehroutes.xml. -->
<configuration>
    <input>
        <net-file value="sumo/site.net.xml"/>
        <route-files value="sumo/site.rou.xml"/>
        <additional-files value="sumo/site.add.xml"/>
    </input>
    <time>
        <begin value="0"/>
        <end value="{site.shift_s:g}"/>
        <step-length value="{step_length_s:g}"/>
    </time>
    <processing>
        <time-to-teleport value="{site.sumo.time_to_teleport_s:g}"/>
        <collision.action value="warn"/>
    </processing>
    <random_number>
        <seed value="{site.seed}"/>
    </random_number>
</configuration>
"""


class SumoTravel:
    """Trucks as SUMO vehicles (see the module docstring)."""

    def __init__(
        self,
        site: Site,
        run_dir: str | Path,
        *,
        step_length_s: float | None = None,
        full_fidelity: bool = False,
        outputs: bool = True,
    ) -> None:
        self.site = site
        self.run_dir = Path(run_dir)
        step = (
            EXECUTIVE_TICK_S
            if full_fidelity and step_length_s is None
            else (step_length_s or site.sumo.step_length_s)
        )
        ticks = EXECUTIVE_TICK_S / step
        if full_fidelity and abs(ticks - round(ticks)) > 1e-9:
            raise SimulationError(
                f"SUMO step {step:g} s does not divide the executive's {EXECUTIVE_TICK_S:g} s tick"
            )
        self.step_length_s = step
        self.outputs = outputs
        self.times = RoadTimes(site)
        self._trucks = {t.id: t for t in site.trucks}
        self._k = 0
        self._traci: Any = None
        self._dest: dict[str, Place] = {}  # truck -> where it is driving (stop pending)
        self._stopped: set[str] = set()  # trucks standing at a stop
        self._added: set[str] = set()
        self._halt_until: dict[str, float] = {}
        self._jammed: dict[str, str] = {}
        self._lane_len: dict[str, float] = {}
        self._blocks = 0
        self._closed: dict[str, float] = {}  # blocked edge -> when it opens
        self._pending: dict[str, float] = {}  # truck added, not yet on the road -> since
        self._incidents: list[TravelEvent] = []
        self.files: SumoFiles | None = None
        self.steps = 0

    # -- life cycle ----------------------------------------------------------------------------
    def start(self, t_s: float) -> None:
        if _ACTIVE:
            raise SimulationError(
                "a SUMO simulation is already running in this process "
                "(libsumo allows one); close it first"
            )
        self._traci = require("libsumo", "sumo")
        self.files = write_sumo_inputs(self.site, self.run_dir, step_length_s=self.step_length_s)
        sdir = self.run_dir / "sumo"
        cmd = [
            "sumo",
            "-c",
            str(self.files.config),
            "--begin",
            f"{t_s:g}",
            "--no-step-log",
            "true",
            "--no-warnings",
            "true",
            "--duration-log.disable",
            "true",
            "--message-log",
            str(sdir / "messages.log"),
            "--error-log",
            str(sdir / "warnings.log"),
        ]
        if self.outputs:
            cmd += [
                "--tripinfo-output",
                str(sdir / "tripinfo.xml"),
                "--stop-output",
                str(sdir / "stops.xml"),
                "--statistic-output",
                str(sdir / "statistics.xml"),
                "--vehroute-output",
                str(sdir / "vehroutes.xml"),
            ]
        try:
            self._traci.start(cmd)
        except Exception as exc:
            raise SimulationError(f"SUMO did not start: {exc}") from None
        _ACTIVE.append(self)
        self._k = round(t_s / self.step_length_s)

    def close(self) -> None:
        if self in _ACTIVE:
            try:
                self._traci.close()
            finally:
                _ACTIVE.remove(self)

    def __enter__(self) -> SumoTravel:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    @property
    def time_s(self) -> float:
        return self._k * self.step_length_s

    # -- stops ---------------------------------------------------------------------------------
    def _stop_args(self, place: Place) -> tuple[str, float, float]:
        edge = stop_of(self.site, place).edge
        if edge not in self._lane_len:
            self._lane_len[edge] = float(self._traci.lane.getLength(f"{edge}_0"))
        length = self._lane_len[edge]
        end = max(length - 1.0, 0.1)
        return edge, end, max(end - 25.0, 0.0)

    def _set_stop(self, truck_id: str, place: Place) -> None:
        edge, end, begin = self._stop_args(place)
        self._traci.vehicle.setStop(
            truck_id, edge, pos=end, laneIndex=0, duration=STOP_FOREVER_S, flags=1, startPos=begin
        )

    def depart(self, truck_id: str, dest: Place, *, loaded: bool, t_s: float) -> None:
        v = self._traci.vehicle
        tt = self._trucks[truck_id].type
        try:
            if truck_id not in self._added:
                self._add(truck_id, dest)
            else:
                if truck_id in self._stopped:
                    v.resume(truck_id)
                    self._stopped.discard(truck_id)
                elif truck_id in self._dest:
                    v.replaceStop(truck_id, 0, "")  # redirected mid-leg: drop the old stop
                    self._incidents.append(
                        TravelIncident("reroute", self.time_s, truck_id, f"redirected to {dest}")
                    )
                v.changeTarget(truck_id, self._stop_args(dest)[0])
                self._set_stop(truck_id, dest)
                self._report_detour(truck_id, dest, loaded)
            v.setMaxSpeed(truck_id, tt.loaded_speed_m_s if loaded else tt.empty_speed_m_s)
        except self._traci.TraCIException as exc:
            raise SimulationError(
                f"SUMO could not send truck {truck_id} to {dest}: {exc}"
            ) from None
        self._dest[truck_id] = dest

    def _add(self, truck_id: str, dest: Place) -> None:
        truck = self._trucks[truck_id]
        path = self.times.path(truck, PARK, dest, loaded=False)
        if path is None or not path.edges:
            raise SimulationError(f"no road from the park to {dest} for truck {truck_id}")
        route = f"route_{truck_id}"
        self._traci.route.add(route, list(path.edges))
        self._traci.vehicle.add(
            truck_id,
            route,
            typeID=truck.type.name,
            depart="now",
            departPos="base",
            departSpeed="0",
            departLane="first",
        )
        self._added.add(truck_id)
        self._pending[truck_id] = self.time_s
        self._set_stop(truck_id, dest)

    def halt(self, truck_id: str, t_s: float, duration_s: float | None) -> None:
        try:
            self._traci.vehicle.setSpeed(truck_id, 0.0)
        except self._traci.TraCIException as exc:
            raise SimulationError(f"SUMO could not stop truck {truck_id}: {exc}") from None
        self._halt_until[truck_id] = math.inf if duration_s is None else t_s + duration_s

    def block_road(self, edge_id: str, t_s: float, duration_s: float | None) -> None:
        """Put a stationary obstacle on the road (a broken-down water cart, a rock fall) and
        reroute the trucks that can go round it."""
        tc = self._traci
        self._blocks += 1
        vid = f"obstacle_{self._blocks}"
        length = float(tc.lane.getLength(f"{edge_id}_0"))
        hold = (self.site.shift_s - t_s + 3600.0) if duration_s is None else duration_s
        tc.route.add(f"route_{vid}", [edge_id])
        tc.vehicle.add(
            vid,
            f"route_{vid}",
            typeID="obstacle",
            depart="now",
            departPos=f"{length / 2:.2f}",
            departSpeed="0",
        )
        tc.vehicle.setStop(vid, edge_id, pos=min(length / 2 + 8.0, length - 0.1), duration=hold)
        tc.edge.adaptTraveltime(edge_id, 1.0e6, t_s, t_s + hold)
        self._closed[edge_id] = t_s + hold
        for truck_id in sorted(self._dest):
            if truck_id in self._stopped or truck_id not in self._added:
                continue
            route = tc.vehicle.getRoute(truck_id)
            ahead = route[tc.vehicle.getRouteIndex(truck_id) :]
            if edge_id in ahead[1:]:
                tc.vehicle.rerouteTraveltime(truck_id, False)
                now_route = tc.vehicle.getRoute(truck_id)[tc.vehicle.getRouteIndex(truck_id) :]
                if edge_id not in now_route:
                    self._incidents.append(
                        TravelIncident(
                            "reroute", self.time_s, truck_id, f"round the blocked road {edge_id}"
                        )
                    )

    def _report_detour(self, truck_id: str, dest: Place, loaded: bool) -> None:
        """SUMO's router already avoids a closed road (its travel time is adapted): say so."""
        closed = [e for e, until in self._closed.items() if until > self.time_s]
        if not closed:
            return
        tc = self._traci
        route = tc.vehicle.getRoute(truck_id)[tc.vehicle.getRouteIndex(truck_id) :]
        for edge in closed:
            if edge not in route and self._would_use(truck_id, edge, route, dest, loaded):
                self._incidents.append(
                    TravelIncident(
                        "reroute", self.time_s, truck_id, f"round the blocked road {edge}"
                    )
                )

    def _would_use(
        self, truck_id: str, edge: str, route: tuple[str, ...], dest: Place, loaded: bool
    ) -> bool:
        if not route:
            return False
        free = self.site.roads.shortest_path(
            self.site.roads.edges[route[0]].to_node,
            self.site.roads.edges[route[-1]].from_node,
            RoadTimes.speed(self._trucks[truck_id], loaded),
        )
        return free is not None and edge in free.edges

    # -- stepping ------------------------------------------------------------------------------
    def next_event_s(self) -> float:
        return (self._k + 1) * self.step_length_s

    def advance(self, t_s: float) -> list[TravelEvent]:
        out = list(self._incidents)
        self._incidents.clear()
        while (self._k + 1) * self.step_length_s <= t_s + 1e-9:
            self._traci.simulationStep()
            self._k += 1
            self.steps += 1
            self._collect(out)
        return out

    def _collect(self, out: list[TravelEvent]) -> None:
        tc, now = self._traci, self.time_s
        sim = tc.simulation
        for vid in sim.getDepartedIDList():
            if vid in self._pending:
                since = self._pending.pop(vid)
                if now - since >= self.site.sumo.jam_threshold_s:
                    out.append(TravelIncident("jam_end", now, vid, "entered the road"))
            if vid in self._trucks:
                tc.vehicle.subscribe(
                    vid,
                    [
                        tc.constants.VAR_WAITING_TIME,
                        tc.constants.VAR_SPEED,
                        tc.constants.VAR_POSITION,
                        tc.constants.VAR_ANGLE,
                    ],
                )
        for vid in sim.getStopStartingVehiclesIDList():
            place = self._dest.pop(vid, None)
            if place is not None:
                self._stopped.add(vid)
                out.append(Arrival(vid, place, now))
        for vid in sim.getStartingTeleportIDList():
            if vid in self._trucks:
                out.append(TravelIncident("teleport_start", now, vid, "SUMO teleports it"))
        for vid in sim.getEndingTeleportIDList():
            if vid in self._trucks:
                out.append(TravelIncident("teleport_end", now, vid, tc.vehicle.getRoadID(vid)))
                self._keep_stop(vid, out)
        for vid in sim.getArrivedIDList():
            if vid in self._trucks:
                self._readd(vid, out)
        for c in sim.getCollisions():
            if c.collider in self._trucks or c.victim in self._trucks:
                out.append(
                    TravelIncident("collision", now, c.collider, f"with {c.victim} on {c.lane}")
                )
        self._jams(out)
        self._blocked_entries(out)
        for vid, until in sorted(self._halt_until.items()):
            if now >= until - 1e-9:
                tc.vehicle.setSpeed(vid, -1.0)
                del self._halt_until[vid]

    def _jams(self, out: list[TravelEvent]) -> None:
        tc, now = self._traci, self.time_s
        wait_key = tc.constants.VAR_WAITING_TIME
        for vid, values in sorted(tc.vehicle.getAllSubscriptionResults().items()):
            if vid not in self._trucks or vid in self._stopped:
                continue
            waiting = float(values.get(wait_key, 0.0))
            if waiting >= self.site.sumo.jam_threshold_s and vid not in self._jammed:
                if vid in self._halt_until:
                    continue  # broken down, not jammed
                road = tc.vehicle.getRoadID(vid)
                self._jammed[vid] = road
                out.append(
                    TravelIncident("jam_start", now, vid, f"standing {waiting:.0f} s on {road}")
                )
            elif waiting == 0.0 and vid in self._jammed:
                road = self._jammed.pop(vid)
                out.append(TravelIncident("jam_end", now, vid, f"moving on {road}"))

    def _blocked_entries(self, out: list[TravelEvent]) -> None:
        """A truck SUMO cannot insert (its first road is blocked) waits off the network: a jam
        at the entry, reported like one."""
        now = self.time_s
        for vid, since in sorted(self._pending.items()):
            if abs(now - since - self.site.sumo.jam_threshold_s) < self.step_length_s / 2:
                out.append(
                    TravelIncident(
                        "jam_start", now, vid, f"cannot enter the road for {now - since:.0f} s"
                    )
                )

    def _keep_stop(self, vid: str, out: list[TravelEvent]) -> None:
        """A teleport can jump past the stop; put it back so the truck still arrives."""
        place = self._dest.get(vid)
        if place is None or self._traci.vehicle.getStops(vid):
            return
        try:
            self._traci.vehicle.changeTarget(vid, self._stop_args(place)[0])
            self._set_stop(vid, place)
        except self._traci.TraCIException:
            out.append(
                TravelIncident("lost", self.time_s, vid, f"cannot reach {place} after a teleport")
            )

    def _readd(self, vid: str, out: list[TravelEvent]) -> None:
        """A truck SUMO removed (it reached its route end without the stop): put it back at its
        destination, reported, so no truck is lost."""
        place = self._dest.get(vid)
        out.append(
            TravelIncident(
                "readded",
                self.time_s,
                vid,
                f"left the SUMO network (a teleport past its stop); re-added at {place}",
            )
        )
        if place is None:
            self._added.discard(vid)
            return
        edge, end, _ = self._stop_args(place)
        route = f"route_{vid}_{self._k}"
        self._traci.route.add(route, [edge])
        self._traci.vehicle.add(
            vid,
            route,
            typeID=self._trucks[vid].type.name,
            depart="now",
            departPos=f"{max(end - 20.0, 0.0):.2f}",
            departSpeed="0",
        )
        self._set_stop(vid, place)
        self._pending[vid] = self.time_s

    # -- queries ---------------------------------------------------------------------------------
    def estimate_s(self, truck_id: str, origin: Place, dest: Place, *, loaded: bool) -> float:
        return self.times.estimate_s(self._trucks[truck_id], origin, dest, loaded=loaded)

    def learn(self, loaded: bool, predicted_s: float, actual_s: float) -> None:
        self.times.learn(loaded, predicted_s, actual_s)

    def pose(self, truck_id: str, t_s: float | None = None) -> Pose2D | None:
        """The truck's front-bumper position and heading from its subscription (SUMO's angle is
        clockwise from north in degrees; the map heading is counter-clockwise from east)."""
        if self._traci is None or truck_id not in self._added:
            return None
        res = self._traci.vehicle.getSubscriptionResults(truck_id)
        if not res:
            return None
        x, y = res[self._traci.constants.VAR_POSITION]
        heading = math.radians(90.0 - float(res[self._traci.constants.VAR_ANGLE]))
        return Pose2D(float(x), float(y), math.atan2(math.sin(heading), math.cos(heading)))


def sumo_statistics(run_dir: Path) -> dict[str, float]:
    """Figures from SUMO's own ``statistics.xml`` (teleports, jams) for the report."""
    path = run_dir / "sumo" / "statistics.xml"
    if not path.is_file():
        return {}

    root = ElementTree.parse(path).getroot()
    out: dict[str, float] = {}
    tele = root.find("teleports")
    if tele is not None:
        for key in ("total", "jam", "yield", "wrongLane"):
            if key in tele.attrib:
                out[f"teleports_{key}"] = float(tele.attrib[key])
    perf = root.find("performance")
    if perf is not None and "realTimeFactor" in perf.attrib:
        out["sumo_real_time_factor"] = float(perf.attrib["realTimeFactor"])
    return out
