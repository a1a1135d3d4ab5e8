"""Haul travel: the ``TravelModel`` port, places on the roads, and ``DistributionTravel``.

The coordinator sends a truck to a ``Place`` (``depart``) and hears back an ``Arrival`` from
``advance``. Two models implement the port: ``fleet.sumo.SumoTravel`` drives the trucks as SUMO
vehicles; ``DistributionTravel`` (here, pure) takes each leg's free-flow time on the site's roads
(with acceleration and braking at the truck's rates) times a draw of the site's ``factor``.
Incidents (jams, teleports, blocked roads) come back as ``TravelIncident`` so the schedule and
the report show them.
"""

from __future__ import annotations

import heapq
import math
from collections.abc import Iterable
from dataclasses import dataclass
from enum import Enum
from typing import Protocol, runtime_checkable

import numpy as np

from base.geometry import Pose2D
from fleet.distributions import Distribution, rng_for
from fleet.roads import RoadPath
from fleet.site_model import Site, StopPoint, Truck


class PlaceKind(str, Enum):
    PARK = "park"
    STAGING = "staging"
    STAND = "stand"
    DUMP = "dump"


@dataclass(frozen=True, order=True)
class Place:
    """A stop on the roads: the park, an excavator's staging point or stand, or a dump."""

    kind: PlaceKind
    id: str = ""

    def __str__(self) -> str:
        return self.kind.value if self.kind is PlaceKind.PARK else f"{self.kind.value}:{self.id}"


PARK = Place(PlaceKind.PARK, "park")


def stop_of(site: Site, place: Place) -> StopPoint:
    if place.kind is PlaceKind.PARK:
        return site.park
    if place.kind is PlaceKind.DUMP:
        return site.dump(place.id).stop
    loading = site.excavator(place.id).loading
    assert loading is not None, f"{place.id} does not load trucks"
    return loading.staging if place.kind is PlaceKind.STAGING else loading.stand


@dataclass(frozen=True)
class Arrival:
    truck_id: str
    place: Place
    t_s: float


@dataclass(frozen=True)
class TravelIncident:
    """Something on the roads: ``teleport_start``/``teleport_end``, ``jam_start``/``jam_end``,
    ``collision``, ``reroute``, ``blocked`` (a leg waits for a closed road), ``lost``."""

    kind: str
    t_s: float
    truck_id: str | None = None
    detail: str = ""


TravelEvent = Arrival | TravelIncident


@runtime_checkable
class TravelModel(Protocol):
    def start(self, t_s: float) -> None: ...

    def depart(self, truck_id: str, dest: Place, *, loaded: bool, t_s: float) -> None:
        """Send a truck (parked, stopped, or mid-leg: then it is redirected) to ``dest``."""
        ...

    def halt(self, truck_id: str, t_s: float, duration_s: float | None) -> None:
        """The truck breaks down where it is on the road (``None``: for the rest of the run)."""
        ...

    def block_road(self, edge_id: str, t_s: float, duration_s: float | None) -> None: ...

    def advance(self, t_s: float) -> list[TravelEvent]: ...

    def next_event_s(self) -> float: ...

    def estimate_s(self, truck_id: str, origin: Place, dest: Place, *, loaded: bool) -> float:
        """Expected driving time of a leg, for dispatching."""
        ...

    def close(self) -> None: ...


class RoadTimes:
    """Free-flow leg times on the site's roads, with the truck's acceleration and braking, and a
    running correction learnt from the legs actually driven (for dispatch estimates)."""

    def __init__(self, site: Site) -> None:
        self.site = site
        self._cache: dict[tuple[str, str, bool, frozenset[str]], RoadPath | None] = {}
        self._barred = {name: site.roads.barred(name) for name in site.truck_types}
        self._ratio: dict[bool, float] = {True: 1.0, False: 1.0}

    def path(
        self,
        truck: Truck,
        origin: Place,
        dest: Place,
        *,
        loaded: bool,
        blocked: frozenset[str] = frozenset(),
    ) -> RoadPath | None:
        key = (f"{truck.type.name}|{origin}", str(dest), loaded, blocked)
        if key not in self._cache:
            a, b = stop_of(self.site, origin), stop_of(self.site, dest)
            edge = a.edge if origin.kind is not PlaceKind.PARK else None
            barred = blocked | self._barred.get(truck.type.name, frozenset())
            self._cache[key] = self.site.roads.leg(
                edge, a.node, b.edge, self.speed(truck, loaded), blocked=barred
            )
        return self._cache[key]

    @staticmethod
    def speed(truck: Truck, loaded: bool) -> float:
        return truck.type.loaded_speed_m_s if loaded else truck.type.empty_speed_m_s

    def free_flow_s(
        self,
        truck: Truck,
        origin: Place,
        dest: Place,
        *,
        loaded: bool,
        blocked: frozenset[str] = frozenset(),
    ) -> float:
        p = self.path(truck, origin, dest, loaded=loaded, blocked=blocked)
        if p is None:
            return math.inf
        v = min(
            self.speed(truck, loaded),
            max((self.site.roads.edges[e].speed_limit_m_s for e in p.edges), default=1.0),
        )
        # starting from and stopping at rest costs v/2a + v/2b over driving at v throughout
        return p.time_s + v / (2.0 * truck.type.accel_m_s2) + v / (2.0 * truck.type.decel_m_s2)

    def estimate_s(self, truck: Truck, origin: Place, dest: Place, *, loaded: bool) -> float:
        return self.free_flow_s(truck, origin, dest, loaded=loaded) * self._ratio[loaded]

    def learn(self, loaded: bool, predicted_s: float, actual_s: float) -> None:
        if predicted_s > 1.0 and math.isfinite(actual_s) and actual_s > 0.0:
            self._ratio[loaded] = 0.8 * self._ratio[loaded] + 0.2 * (actual_s / predicted_s)


@dataclass
class _Leg:
    origin: Place
    dest: Place
    loaded: bool
    start_s: float
    arrive_s: float
    path: RoadPath | None
    seq: int


class DistributionTravel:
    """Legs take free-flow road time x a draw of ``site.haul.factor`` (one stream per truck)."""

    def __init__(
        self, site: Site, *, seed: int | None = None, factor: Distribution | None = None
    ) -> None:
        self.site = site
        self.times = RoadTimes(site)
        self.factor = factor or site.haul.factor
        seed = site.seed if seed is None else seed
        self._rng = {t.id: rng_for(seed, "travel", t.id) for t in site.trucks}
        self._trucks = {t.id: t for t in site.trucks}
        self._where: dict[str, Place] = {}
        self._legs: dict[str, _Leg] = {}
        self._heap: list[tuple[float, int, str]] = []
        self._seq = 0
        self._blocks: dict[str, float] = {}  # edge -> when it opens again
        self._incidents: list[TravelIncident] = []

    def start(self, t_s: float) -> None:
        for tid in self._trucks:
            self._where[tid] = Place(PlaceKind.PARK, "park")

    def depart(self, truck_id: str, dest: Place, *, loaded: bool, t_s: float) -> None:
        truck = self._trucks[truck_id]
        leg = self._legs.pop(truck_id, None)
        origin = leg.origin if leg is not None else self._where[truck_id]
        blocked = self._blocked(t_s)
        path = self.times.path(truck, origin, dest, loaded=loaded, blocked=blocked)
        wait = 0.0
        if path is None:  # no way round a closed road: wait until it opens
            blocked = frozenset()
            path = self.times.path(truck, origin, dest, loaded=loaded)
            wait = self._wait_for(path, t_s)
            self._incidents.append(
                TravelIncident("blocked", t_s, truck_id, f"waits {wait:.0f} s for a closed road")
            )
        drive = self.times.free_flow_s(truck, origin, dest, loaded=loaded, blocked=blocked)
        drive *= self.factor.sample(self._rng[truck_id])
        done, back = _redirect_s(leg, path, t_s, self.site, self.times.speed(truck, loaded))
        start = leg.start_s if leg is not None else t_s
        self._push(
            truck_id,
            _Leg(origin, dest, loaded, start, t_s + wait + back + max(drive - done, 0.0), path, 0),
        )

    def _push(self, truck_id: str, leg: _Leg) -> None:
        self._seq += 1
        leg.seq = self._seq
        self._legs[truck_id] = leg
        heapq.heappush(self._heap, (leg.arrive_s, leg.seq, truck_id))

    def _blocked(self, t_s: float) -> frozenset[str]:
        return frozenset(e for e, until in self._blocks.items() if until > t_s)

    def _wait_for(self, path: RoadPath | None, t_s: float) -> float:
        if path is None:
            return 0.0
        ends = [self._blocks[e] for e in path.edges if self._blocks.get(e, -1.0) > t_s]
        return (
            max(ends, default=t_s) - t_s
            if ends and math.isfinite(max(ends))
            else (math.inf if ends else 0.0)
        )

    def halt(self, truck_id: str, t_s: float, duration_s: float | None) -> None:
        leg = self._legs.get(truck_id)
        if leg is None:
            return
        leg.arrive_s = math.inf if duration_s is None else leg.arrive_s + duration_s
        self._push(truck_id, leg)

    def block_road(self, edge_id: str, t_s: float, duration_s: float | None) -> None:
        until = math.inf if duration_s is None else t_s + duration_s
        self._blocks[edge_id] = until
        for tid, leg in sorted(self._legs.items()):
            if not self._ahead(leg, edge_id, t_s):
                continue
            leg.arrive_s += until - t_s  # waits at the closure until it opens
            self._incidents.append(
                TravelIncident("blocked", t_s, tid, f"held by the closed road {edge_id}")
            )
            self._push(tid, leg)

    def _ahead(self, leg: _Leg, edge_id: str, t_s: float) -> bool:
        """Whether a truck on ``leg`` still has ``edge_id`` to drive (position by time share)."""
        if leg.path is None or edge_id not in leg.path.edges or leg.arrive_s <= t_s:
            return False
        times = [self.site.roads.edges[e].length_m for e in leg.path.edges]
        total = sum(times) or 1.0
        done_at = sum(times[: leg.path.edges.index(edge_id) + 1]) / total
        span = leg.arrive_s - leg.start_s
        return not math.isfinite(span) or (t_s - leg.start_s) < done_at * span

    def advance(self, t_s: float) -> list[TravelEvent]:
        out: list[TravelEvent] = list(self._incidents)
        self._incidents.clear()
        while self._heap and self._heap[0][0] <= t_s:
            arrive, seq, tid = heapq.heappop(self._heap)
            leg = self._legs.get(tid)
            if leg is None or leg.seq != seq:
                continue  # superseded by a redirect or a breakdown
            del self._legs[tid]
            self._where[tid] = leg.dest
            out.append(Arrival(tid, leg.dest, arrive))
        return out

    def next_event_s(self) -> float:
        if self._incidents:
            return -math.inf
        while self._heap:
            arrive, seq, tid = self._heap[0]
            leg = self._legs.get(tid)
            if leg is not None and leg.seq == seq:
                return arrive
            heapq.heappop(self._heap)
        return math.inf

    def estimate_s(self, truck_id: str, origin: Place, dest: Place, *, loaded: bool) -> float:
        return (
            self.times.free_flow_s(self._trucks[truck_id], origin, dest, loaded=loaded)
            * self.factor.mean
        )

    def pose(self, truck_id: str, t_s: float) -> Pose2D | None:
        """Where a truck is (by time share along its leg's roads), for telemetry and plots."""
        leg = self._legs.get(truck_id)
        if leg is None:
            place = self._where.get(truck_id)
            return stop_of(self.site, place).pose if place else None
        pts = _path_points(self.site, leg.path)
        span = leg.arrive_s - leg.start_s
        frac = (
            1.0
            if not math.isfinite(span) or span <= 0
            else min(max((t_s - leg.start_s) / span, 0.0), 1.0)
        )
        return _along(pts, frac)

    def close(self) -> None:
        self._legs.clear()


def _redirect_s(
    leg: _Leg | None, path: RoadPath | None, t_s: float, site: Site, speed_m_s: float
) -> tuple[float, float]:
    """For a truck redirected ``t_s - leg.start_s`` into a leg: the driving already done that
    the new path keeps (on the shared first edges), and the time to drive back to where the
    paths part if it has passed that point."""
    if leg is None or leg.path is None or path is None:
        return 0.0, 0.0
    elapsed = t_s - leg.start_s
    shared = site.roads.path_of(_common_prefix(leg.path.edges, path.edges), speed_m_s).time_s
    return min(elapsed, shared), max(elapsed - shared, 0.0)


def _common_prefix(a: Iterable[str], b: Iterable[str]) -> tuple[str, ...]:
    out = []
    for x, y in zip(a, b, strict=False):
        if x != y:
            break
        out.append(x)
    return tuple(out)


def _path_points(site: Site, path: RoadPath | None) -> np.ndarray:
    pts: list[tuple[float, float]] = []
    for e in path.edges if path else ():
        pts.extend(site.roads.polyline(e))
    return np.asarray(pts or [(0.0, 0.0)], dtype=float)


def _along(pts: np.ndarray, frac: float) -> Pose2D:
    if len(pts) == 1:
        return Pose2D(float(pts[0, 0]), float(pts[0, 1]), 0.0)
    seg = np.hypot(*np.diff(pts, axis=0).T)
    cum = np.concatenate([[0.0], np.cumsum(seg)])
    s = frac * cum[-1]
    k = int(min(np.searchsorted(cum, s, side="right") - 1, len(seg) - 1))
    dx, dy = pts[k + 1] - pts[k]
    return Pose2D(
        float(np.interp(s, cum, pts[:, 0])),
        float(np.interp(s, cum, pts[:, 1])),
        math.atan2(float(dy), float(dx)),
    )
