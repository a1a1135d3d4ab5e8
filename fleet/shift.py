"""A site's shift in the schedule fidelity's parts: the loaders, the travel model, the
coordinator driven over them, and the figures planned before any run.

``run_shift`` is the seam the full fidelity plugs into: the executive passes its own
``TreeLoader`` per truck-loading excavator, a ``SumoTravel(site, run_dir, full_fidelity=True)``
(0.1 s steps, the executive's tick), ``on_spotted`` (puts the ``TruckBed`` on the excavator's
blackboard) and ``tick_s=0.1`` with ``on_tick`` ticking the trees.
"""

from __future__ import annotations

from collections.abc import Callable, Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from base.errors import DigsiteError
from fleet.coordinator import Coordinator, RecordSink
from fleet.distributions import rng_for
from fleet.loading import Loader, PayloadLimits, ScheduleLoader, SpottedHook, expected_passes
from fleet.schedule import Schedule
from fleet.site_model import HaulModel, Site
from fleet.sumo import SumoTravel
from fleet.travel import DistributionTravel, Place, PlaceKind, RoadTimes, TravelModel


@dataclass(frozen=True)
class RunResult:
    schedule: Schedule
    kpis: dict[str, Any]
    violations: tuple[str, ...]
    wall_s: float
    out_dir: Path | None = None
    files: dict[str, Path] = field(default_factory=dict)

    @property
    def rtf(self) -> float:
        """Real-time factor: simulated seconds per wall-clock second."""
        return self.schedule.shift_s / self.wall_s if self.wall_s > 0 else float("inf")


def schedule_loaders(site: Site, *, seed: int | None = None) -> dict[str, Loader]:
    """One ``ScheduleLoader`` per truck-loading excavator, each with its own random stream."""
    seed = site.seed if seed is None else seed
    out: dict[str, Loader] = {}
    for e in site.loaders:
        lo = e.loading
        assert lo is not None
        out[e.id] = ScheduleLoader(
            e.id,
            pass_cycle=lo.pass_cycle,
            bucket_fill=lo.bucket_fill,
            bucket_heaped_m3=e.bucket_heaped_m3,
            soil=site.soil,
            first_pass_delay_s=lo.first_pass_delay_s,
            rng=rng_for(seed, "loader", e.id),
            material_bank_m3=lo.material_bank_m3,
        )
    return out


def make_travel(site: Site, run_dir: Path | None, *, full_fidelity: bool = False) -> TravelModel:
    if site.haul.model is HaulModel.DISTRIBUTION and not full_fidelity:
        return DistributionTravel(site)

    barred = sorted(e.id for e in site.roads.edges.values() if e.barred_types)
    if barred:
        raise DigsiteError(
            f"SUMO travel does not honour roads.edges[].barred_types yet (edges "
            f"{', '.join(barred[:4])}); use --travel distribution for this site"
        )
    if run_dir is None:
        raise ValueError("SUMO travel needs a run directory for its inputs")
    return SumoTravel(site, run_dir, full_fidelity=full_fidelity)


def run_shift(
    site: Site,
    *,
    loaders: Mapping[str, Loader],
    travel: TravelModel,
    policy: str | None = None,
    on_spotted: SpottedHook | None = None,
    mode: str = "schedule",
    tick_s: float | None = None,
    on_tick: Callable[[float], None] | None = None,
    sink: RecordSink | None = None,
) -> Schedule:
    """One shift of the coordinator over the given ports; always closes ``travel``. With a
    ``sink``, records stream to it and the schedule holds only what is still open."""
    step = getattr(travel, "step_length_s", 0.0)
    coord = Coordinator(
        site,
        loaders=loaders,
        travel=travel,
        policy=policy,
        on_spotted=on_spotted,
        mode=mode,
        dispatch_cycle_s=step,
        sink=sink,
    )
    try:
        coord.start(0.0)
        coord.run(site.shift_s, tick_s=tick_s, on_tick=on_tick)
    finally:
        travel.close()
    return coord.finish(site.shift_s)


def planned_figures(site: Site) -> dict[str, float]:
    """The site's figures before any run: loader time per truck, truck cycle and match factor
    from the mean pass cycle, free-flow road times and the mean dump duration."""
    times = RoadTimes(site)
    truck = site.trucks[0]
    limits = PayloadLimits.for_truck(truck.type, site.soil, site.dispatch.payload_band)
    loader_s, cycle_s = [], []
    for e in site.loaders:
        lo = e.loading
        assert lo is not None
        full = e.bucket_heaped_m3 * lo.bucket_fill.mean / (1.0 + site.soil.swell)
        passes = expected_passes(limits, full, site.soil)
        staging, stand = Place(PlaceKind.STAGING, e.id), Place(PlaceKind.STAND, e.id)
        dump = Place(PlaceKind.DUMP, lo.dumps[0])
        load = (
            times.free_flow_s(truck, staging, stand, loaded=False)
            + lo.spot_time_s
            + lo.first_pass_delay_s
            + passes * lo.pass_cycle.mean
        )
        travel = times.free_flow_s(truck, stand, dump, loaded=True) + times.free_flow_s(
            truck, dump, staging, loaded=False
        )
        loader_s.append(load)
        cycle_s.append(load + travel + site.dump(lo.dumps[0]).duration.mean)
    lt = sum(loader_s) / len(loader_s)
    ct = sum(cycle_s) / len(cycle_s)
    return {
        "planned_loader_time_s": lt,
        "planned_truck_cycle_s": ct,
        "match_factor_planned": len(site.trucks) * lt / (len(loader_s) * ct),
    }
