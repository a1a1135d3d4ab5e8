"""The coordinator in the schedule fidelity with distribution travel (pure, fast): invariants
over seeds, fleet sizes and policies, determinism, faults, and the full fidelity's hooks."""

from __future__ import annotations

from pathlib import Path

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from base.errors import DigsiteError
from fleet.coordinator import Coordinator
from fleet.dispatch import policy_names
from fleet.invariants import check_schedule
from fleet.loading import ScheduleLoader
from fleet.report import schedule_csv
from fleet.schedule import CycleStatus, TruckPhase
from fleet.simulate import run_shift, schedule_loaders, simulate
from fleet.site_model import Site
from fleet.travel import DistributionTravel
from skills.machine_port import TruckBed
from tests.fleet.conftest import base_site, write_site

POLICIES = policy_names()


@pytest.fixture(scope="module")
def sites(tmp_path_factory: pytest.TempPathFactory) -> dict[str, Site]:
    """One parsed site per policy (built once; hypothesis varies seed and fleet size)."""
    from fleet.site_file import load_site

    d = tmp_path_factory.mktemp("sites")
    (d / "tree.xml").write_text("<root/>\n", encoding="utf-8")
    out = {}
    for policy in POLICIES:
        data = base_site(policy=policy, trucks=4, shift_h=0.5)
        data["dumps"][0]["duration_s"] = {
            "distribution": "exponential",
            "mean_s": 50.0,
            "shift_s": 30.0,
        }
        data["haul_travel"]["factor"] = {"distribution": "lognormal", "mean": 1.0, "std": 0.1}
        out[policy] = load_site(write_site(d, data, f"{policy}.yaml"))
    return out


def run(site: Site) -> tuple:
    return simulate(site).schedule, site


@settings(max_examples=40)
@given(
    seed=st.integers(0, 2**31), trucks=st.integers(1, 12), policy=st.sampled_from(sorted(POLICIES))
)
def test_every_schedule_holds_the_invariants(
    sites: dict[str, Site], seed: int, trucks: int, policy: str
) -> None:
    site = sites[policy].with_changes(seed=seed).with_fleet_size(trucks)
    schedule, _ = run(site)
    assert check_schedule(schedule, site) == []
    assert {f.truck for f in schedule.finals} == {t.id for t in site.trucks}
    done = [c for c in schedule.cycles if c.status is CycleStatus.COMPLETE]
    assert done, "half an hour on a 450 m haul completes at least one cycle"
    assert all(c.passes >= 1 for c in done)


def test_same_seed_same_bytes_other_seed_other_schedule(sites: dict[str, Site]) -> None:
    site = sites["least_truck_wait"]
    a = schedule_csv(simulate(site).schedule)
    b = schedule_csv(simulate(site).schedule)
    c = schedule_csv(simulate(site.with_changes(seed=site.seed + 1)).schedule)
    assert a == b
    assert a != c


def test_outputs_are_byte_identical_across_runs(sites: dict[str, Site], tmp_path: Path) -> None:
    site = sites["lp_guided"]
    simulate(site, out_dir=tmp_path / "a")
    simulate(site, out_dir=tmp_path / "b")
    for name in ("schedule.csv", "passes.csv", "events.csv", "kpis.json"):
        assert (tmp_path / "a" / name).read_bytes() == (tmp_path / "b" / name).read_bytes(), name


def test_one_truck_under_the_bucket_the_rest_queue(sites: dict[str, Site]) -> None:
    site = sites["fixed"].with_fleet_size(8)
    schedule, _ = run(site)
    waits = [
        c.spot_start_s - c.queue_arrival_s
        for c in schedule.cycles
        if c.spot_start_s is not None and c.queue_arrival_s is not None
    ]
    assert max(waits) > 60.0  # eight trucks on two short hauls: trucks do queue
    for c in schedule.cycles:  # the exchange: drive from staging onto the stand + spotting
        if c.load_start_s is not None and c.spot_start_s is not None:
            assert c.load_start_s - c.spot_start_s >= 20.0


def test_fixed_sends_each_truck_home(sites: dict[str, Site]) -> None:
    site = sites["fixed"]
    schedule, _ = run(site)
    home = {t.id: t.home for t in site.trucks}
    assert all(c.excavator == home[c.truck] for c in schedule.cycles)
    assert len(set(home.values())) == 2  # round robin over the two loaders


def _fault_site(
    sites: dict[str, Site], policy: str, faults: list[dict], tmp: Path, trucks: int = 6
) -> Site:
    from fleet.site_file import load_site

    data = base_site(policy=policy, trucks=trucks, shift_h=0.5)
    data["faults"] = faults
    (tmp / "tree.xml").write_text("<root/>\n", encoding="utf-8")
    return load_site(write_site(tmp, data))


@pytest.mark.parametrize("policy", sorted(POLICIES))
def test_excavator_breakdown_reassigns_its_trucks_at_once(
    sites: dict[str, Site], tmp_path: Path, policy: str
) -> None:
    # random happens to send no truck to exc2 in the minute before 600 s with this seed
    at = 900.0 if policy == "random" else 600.0
    site = _fault_site(
        sites,
        policy,
        [{"type": "excavator_breakdown", "excavator": "exc2", "at_s": at, "duration_s": 500.0}],
        tmp_path,
    )
    coord = Coordinator(site, loaders=schedule_loaders(site), travel=DistributionTravel(site))
    coord.start(0.0)
    coord.run(at - 1e-6)
    assigned = {
        tid
        for tid, r in coord.trucks.items()
        if r.row
        and r.row.excavator == "exc2"
        and r.phase
        in (TruckPhase.TO_LOADER, TruckPhase.QUEUED, TruckPhase.TO_STAND, TruckPhase.SPOTTING)
    }
    loading = coord.loaders["exc2"].stand
    coord.run(site.shift_s)
    schedule = coord.finish(site.shift_s)
    assert check_schedule(schedule, site) == []
    moved = {e.subject for e in schedule.events if e.kind == "reassign" and e.t_s == at}
    assert assigned and assigned <= moved | {loading}
    # within one dispatch cycle (immediately, with distribution travel): none left waiting
    for c in schedule.cycles:
        if c.excavator == "exc2" and c.load_start_s is not None:
            assert not at < c.load_start_s < at + 500.0
    down = [
        e
        for e in schedule.events
        if e.subject == "exc2" and e.kind in ("excavator_breakdown", "excavator_repair")
    ]
    assert [(e.kind, e.t_s) for e in down] == [
        ("excavator_breakdown", at),
        ("excavator_repair", at + 500.0),
    ]


def test_breakdown_under_the_bucket_sends_a_partial_load(
    sites: dict[str, Site], tmp_path: Path
) -> None:
    # find when exc2 is mid-load, then break it down there
    site = sites["fixed"]
    schedule, _ = run(site)
    c = next(c for c in schedule.cycles if c.excavator == "exc2" and c.passes >= 3)
    first, second = [p.t_s for p in schedule.passes if p.truck == c.truck and p.cycle == c.cycle][
        :2
    ]
    at = (first + second) / 2.0
    broken = _fault_site(
        sites,
        "fixed",
        [{"type": "excavator_breakdown", "excavator": "exc2", "at_s": at}],
        tmp_path,
        trucks=4,
    )
    s2 = simulate(broken).schedule
    assert check_schedule(s2, broken) == []
    partial = [r for r in s2.cycles if "partial load" in r.notes]
    assert len(partial) == 1 and partial[0].passes == 1 and partial[0].load_end_s == at
    assert not any(r.excavator == "exc2" and (r.load_start_s or 0.0) > at for r in s2.cycles)


def test_truck_breakdown_stops_it_on_the_road(sites: dict[str, Site], tmp_path: Path) -> None:
    site = _fault_site(
        sites,
        "least_truck_wait",
        [{"type": "truck_breakdown", "truck": "t2", "at_s": 20.0, "duration_s": 400.0}],
        tmp_path,
    )
    (tmp_path / "plain").mkdir()
    base = simulate(_fault_site(sites, "least_truck_wait", [], tmp_path / "plain")).schedule
    schedule = simulate(site).schedule
    assert check_schedule(schedule, site) == []
    events = schedule.events_of("truck_breakdown", "truck_repair")
    assert [e.kind for e in events] == ["truck_breakdown", "truck_repair"]
    assert events[1].t_s - events[0].t_s == pytest.approx(400.0)
    first = lambda s: next(c for c in s.cycles if c.truck == "t2")  # noqa: E731
    # t2 leaves the park at 15 s, driving: it stops there for 400 s before reaching staging
    assert first(schedule).queue_arrival_s - first(base).queue_arrival_s == pytest.approx(400.0)


def test_a_truck_broken_while_loading_stops_when_it_drives_off(
    sites: dict[str, Site], tmp_path: Path
) -> None:
    schedule, _ = run(sites["fixed"])
    c = next(c for c in schedule.cycles if c.passes >= 3)
    at = c.load_start_s + 1.0
    site = _fault_site(
        sites,
        "fixed",
        [{"type": "truck_breakdown", "truck": c.truck, "at_s": at, "duration_s": 100.0}],
        tmp_path,
        trucks=4,
    )
    s2 = simulate(site).schedule
    assert check_schedule(s2, site) == []
    deferred, applied = s2.events_of("truck_breakdown")
    assert deferred.t_s == at and "when it next drives off" in deferred.detail
    row = next(r for r in s2.cycles if r.truck == c.truck and r.cycle == c.cycle)
    assert applied.t_s == row.load_end_s


def test_road_block_without_a_way_round_holds_the_trucks(
    sites: dict[str, Site], tmp_path: Path
) -> None:
    site = _fault_site(
        sites,
        "least_truck_wait",
        [{"type": "road_block", "edge": "A-D1", "at_s": 300.0, "duration_s": 600.0}],
        tmp_path,
    )
    schedule = simulate(site).schedule
    assert check_schedule(schedule, site) == []
    assert schedule.events_of("blocked")
    for c in schedule.cycles:  # nothing reaches the dump while its only road is closed
        if c.haul_end_s is not None:
            assert not 300.0 + 1e-6 < c.haul_end_s < 900.0


def test_material_runs_out_and_trucks_go_elsewhere(tmp_path: Path) -> None:
    from fleet.site_file import load_site

    data = base_site(trucks=4)
    data["excavators"][0]["loading"]["material_bank_m3"] = 100.0
    (tmp_path / "tree.xml").write_text("<root/>\n", encoding="utf-8")
    site = load_site(write_site(tmp_path, data))
    r = simulate(site)
    assert r.violations == ()
    loaded = sum(p.bank_m3 for p in r.schedule.passes if p.excavator == "exc2")
    assert loaded == pytest.approx(100.0)
    (done,) = r.schedule.events_of("excavator_done")
    assert all(c.excavator == "exc3" for c in r.schedule.cycles if c.dispatch_s > done.t_s)
    assert r.kpis["excavator_finished_at_s"] == {"exc2": pytest.approx(done.t_s)}


class RecordingLoader(ScheduleLoader):
    """The schedule loader, recording what the coordinator tells it (the port's calls)."""

    def __init__(self, inner: ScheduleLoader) -> None:
        self.__dict__.update(inner.__dict__)
        self.calls: list[tuple[str, str, float]] = []

    def truck_spotted(self, bed, limits, t_s):  # type: ignore[no-untyped-def]
        self.calls.append(("spotted", bed.truck_id, t_s))
        super().truck_spotted(bed, limits, t_s)

    def truck_released(self, truck_id, t_s):  # type: ignore[no-untyped-def]
        self.calls.append(("released", truck_id, t_s))
        super().truck_released(truck_id, t_s)


def test_full_fidelity_hooks_spotted_bed_and_ticks(sites: dict[str, Site]) -> None:
    site = sites["least_truck_wait"].with_changes(shift_s=900.0)
    loaders = {k: RecordingLoader(v) for k, v in schedule_loaders(site).items()}  # type: ignore[arg-type]
    beds: list[tuple[str, TruckBed | None]] = []
    ticks: list[float] = []
    schedule = run_shift(
        site,
        loaders=loaders,
        travel=DistributionTravel(site),
        on_spotted=lambda exc, bed: beds.append((exc, bed)),
        tick_s=0.1,
        on_tick=ticks.append,
    )
    assert check_schedule(schedule, site) == []
    assert len(ticks) == 9000 and ticks[-1] == pytest.approx(900.0)
    assert ticks[:3] == [0.1, 0.2, 0.3]  # on the executive's 0.1 s grid, no drift
    spotted = [(e, b) for e, b in beds if b is not None and b.payload_t == 0.0]
    assert spotted
    exc, bed = spotted[0]
    stand = site.excavator(exc).loading.stand  # type: ignore[union-attr]
    assert bed.pose == stand.pose and bed.max_payload_t == 33.0
    assert bed.rail_z_m == pytest.approx(3.2)
    # the hook hears every pass (payload rising) and the release (None)
    payloads = [b.payload_t for e, b in beds if e == exc and b is not None]
    assert payloads[:2][0] == 0.0 and max(payloads) > 0.0
    assert (exc, None) in beds
    rec = loaders[exc]
    assert rec.calls[0][0] == "spotted" and ("released", rec.calls[0][1]) in [
        (k, t) for k, t, _ in rec.calls
    ]


def test_an_unknown_fidelity_is_a_clear_error(sites: dict[str, Site]) -> None:
    # (mode="full" runs the trees: tests/fleet/test_full.py::test_same_seed_same_kpis)
    with pytest.raises(DigsiteError, match=r"unknown fleet mode 'fast'.*schedule"):
        simulate(sites["fixed"], mode="fast")


def test_truck_poses_for_telemetry(sites: dict[str, Site]) -> None:
    site = sites["least_truck_wait"]
    coord = Coordinator(site, loaders=schedule_loaders(site), travel=DistributionTravel(site))
    coord.start(0.0)
    coord.run(40.0)
    poses = coord.truck_poses()
    assert set(poses) == {t.id for t in site.trucks}
    pose, phase = poses["t1"]
    assert phase in (TruckPhase.TO_LOADER, TruckPhase.QUEUED, TruckPhase.TO_STAND)
    # t1 left the park (-150, -80) 40 s ago heading north towards J (-150, -9) or beyond
    assert pose.y > -80.0 and -160.0 <= pose.x <= 0.0
    parked, phase4 = poses["t4"]  # leaves at 45 s: still at the park
    assert phase4 is TruckPhase.PARKED and (parked.x, parked.y) == (-150.0, -80.0)
