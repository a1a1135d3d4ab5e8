"""The SUMO side, with the real libsumo and netconvert.

libsumo runs one simulation per process; pytest-xdist gives each worker its own process and the
tests of one worker run one after another, so every test here starts SUMO and closes it
(``run_shift`` closes in ``finally``; direct users go through the context manager).
"""

from __future__ import annotations

import json
import subprocess
from pathlib import Path

import pytest
from defusedxml import ElementTree

from base.errors import SimulationError
from fleet.invariants import check_schedule
from fleet.report import schedule_csv
from fleet.roads import sumo_binary
from fleet.schedule import Schedule
from fleet.simulate import run_shift, schedule_loaders, simulate
from fleet.site_file import load_site
from fleet.site_model import Site
from fleet.sumo import SumoTravel, write_sumo_inputs
from tests.fleet.conftest import base_site, write_site


def sumo_site(
    d: Path,
    *,
    faults: list[dict] | None = None,
    trucks: int = 4,
    shift_h: float = 0.25,
    teleport_s: float = 120.0,
) -> Site:
    (d / "tree.xml").write_text("<root/>\n", encoding="utf-8")
    data = base_site(trucks=trucks, haul="sumo", shift_h=shift_h)
    data["sumo"]["time_to_teleport_s"] = teleport_s
    data["faults"] = faults or []
    return load_site(write_site(d, data))


def run_sumo(site: Site, d: Path) -> Schedule:
    return run_shift(site, loaders=schedule_loaders(site), travel=SumoTravel(site, d / "run"))


def test_inputs_land_in_the_run_dir_and_open_in_sumo(tmp_path: Path) -> None:
    site = sumo_site(tmp_path)
    files = write_sumo_inputs(site, tmp_path / "run", step_length_s=1.0)
    assert files.config == tmp_path / "run" / "site.sumocfg"
    for name in ("site.nod.xml", "site.edg.xml", "site.net.xml", "site.rou.xml", "site.add.xml"):
        assert (tmp_path / "run" / "sumo" / name).is_file()
    vtype = ElementTree.parse(files.routes).getroot().find("vType[@id='rigid-30t']")
    assert vtype is not None and vtype.get("vClass") == "truck"
    assert (vtype.get("length"), vtype.get("accel"), vtype.get("maxSpeed")) == ("9", "0.6", "11")
    # the same configuration sumo-gui would open loads in the sumo binary
    proc = subprocess.run(
        [str(sumo_binary("sumo")), "-c", str(files.config), "--end", "5", "--no-step-log", "true"],
        capture_output=True,
        text=True,
        check=False,
        cwd=tmp_path,
    )
    assert proc.returncode == 0, proc.stderr


def test_sumo_schedule_is_sound_deterministic_and_on_the_step_grid(tmp_path: Path) -> None:
    site = sumo_site(tmp_path)
    a = run_sumo(site, tmp_path / "a")
    b = run_sumo(site, tmp_path / "b")
    assert check_schedule(a, site) == []
    assert schedule_csv(a) == schedule_csv(b)
    assert sum(c.status.value == "complete" for c in a.cycles) >= 3
    arrivals = [c.queue_arrival_s for c in a.cycles if c.queue_arrival_s is not None]
    assert arrivals and all(t == round(t) for t in arrivals)  # 1 s SUMO steps
    trips = ElementTree.parse(tmp_path / "a" / "run" / "sumo" / "tripinfo.xml").getroot()
    stops = ElementTree.parse(tmp_path / "a" / "run" / "sumo" / "stops.xml").getroot()
    assert len(stops) >= 3 * len(site.trucks)  # staging, stand and dump stops, driven
    assert all(t.get("vType") == "rigid-30t" for t in trips)
    assert a.dispatch_cycle_s == 1.0


def test_excavator_breakdown_reassigns_within_one_step(tmp_path: Path) -> None:
    site = sumo_site(
        tmp_path,
        trucks=6,
        faults=[
            {"type": "excavator_breakdown", "excavator": "exc2", "at_s": 300.0, "duration_s": 300.0}
        ],
    )
    s = run_sumo(site, tmp_path)
    assert check_schedule(s, site) == []
    (down,) = s.events_of("excavator_breakdown")
    moved = s.events_of("reassign")
    assert moved and all(down.t_s <= e.t_s <= down.t_s + s.dispatch_cycle_s for e in moved)
    rows = [c for c in s.cycles if "exc2" in c.reassigned_from.split(";")]
    assert {c.truck for c in rows} == {e.subject for e in moved}
    for c in rows:  # each drove on in SUMO and queued at exc3 instead
        assert c.excavator == "exc3"
        assert c.queue_arrival_s is None or c.queue_arrival_s > down.t_s


def test_closed_road_jams_teleports_and_reroutes(tmp_path: Path) -> None:
    site = sumo_site(
        tmp_path,
        trucks=5,
        shift_h=0.4,
        teleport_s=90.0,
        faults=[{"type": "road_block", "edge": "A-D1", "at_s": 120.0, "duration_s": 700.0}],
    )
    s = run_sumo(site, tmp_path)
    assert check_schedule(s, site) == []
    kinds = {e.kind for e in s.events}
    assert {"road_block", "road_open", "jam_start", "jam_end", "teleport_start"} <= kinds
    jam = next(e for e in s.events if e.kind == "jam_start")
    assert jam.t_s >= 120.0 + site.sumo.jam_threshold_s - 1.0
    # the obstacle stands on the dump's only road: SUMO teleports the waiting trucks past the
    # end of their route, which would drop them; each is re-added at the dump and carries on
    readded = s.events_of("readded")
    assert readded and {e.subject for e in readded} <= {
        e.subject for e in s.events_of("teleport_start")
    }
    for e in readded:
        row = next(
            c
            for c in s.cycles
            if c.truck == e.subject
            and c.haul_end_s is not None
            and c.haul_start_s is not None
            and c.haul_start_s < e.t_s
        )
        assert row.haul_end_s is not None and row.haul_end_s >= e.t_s


def test_blocked_road_with_a_way_round_reroutes(tmp_path: Path) -> None:
    site = sumo_site(
        tmp_path,
        trucks=4,
        faults=[{"type": "road_block", "edge": "A-J", "at_s": 200.0, "duration_s": 600.0}],
    )
    s = run_sumo(site, tmp_path)
    assert check_schedule(s, site) == []
    assert any("round the blocked road A-J" in e.detail for e in s.events_of("reroute"))


def test_a_broken_truck_blocks_the_road_behind_it(tmp_path: Path) -> None:
    site = sumo_site(
        tmp_path,
        trucks=4,
        teleport_s=0.0,
        faults=[{"type": "truck_breakdown", "truck": "t1", "at_s": 3.0, "duration_s": 240.0}],
    )
    s = run_sumo(site, tmp_path)  # t1 breaks down as it pulls out of the park
    assert check_schedule(s, site) == []
    jams = s.events_of("jam_start")
    assert jams and all(e.subject != "t1" for e in jams)  # broken down is not jammed
    assert any("cannot enter the road" in e.detail for e in jams)
    assert {e.subject for e in s.events_of("jam_end")} >= {e.subject for e in jams}
    (repair,) = s.events_of("truck_repair")
    assert repair.t_s == pytest.approx(s.events_of("truck_breakdown")[-1].t_s + 240.0)
    t2 = next(c for c in s.cycles if c.truck == "t2")
    assert t2.queue_arrival_s is not None and t2.queue_arrival_s > 240.0


def test_one_sumo_per_process(tmp_path: Path) -> None:
    site = sumo_site(tmp_path)
    with SumoTravel(site, tmp_path / "one") as first:
        first.start(0.0)
        with pytest.raises(SimulationError, match="already running in this process"):
            SumoTravel(site, tmp_path / "two").start(0.0)
    with SumoTravel(site, tmp_path / "three") as again:  # closed: a new one may start
        again.start(0.0)
        assert again.time_s == 0.0


def test_full_fidelity_steps_at_the_executive_tick(tmp_path: Path) -> None:
    site = sumo_site(tmp_path).with_changes(shift_s=200.0)
    travel = SumoTravel(site, tmp_path / "run", full_fidelity=True)
    assert travel.step_length_s == 0.1
    ticks: list[float] = []
    s = run_shift(
        site, loaders=schedule_loaders(site), travel=travel, tick_s=0.1, on_tick=ticks.append
    )
    assert check_schedule(s, site) == []
    assert travel.steps == 2000 and len(ticks) == 2000
    arrivals = [c.queue_arrival_s for c in s.cycles if c.queue_arrival_s is not None]
    assert arrivals and all(abs(t * 10 - round(t * 10)) < 1e-6 for t in arrivals)
    with pytest.raises(SimulationError, match="does not divide"):
        SumoTravel(site, tmp_path, step_length_s=0.3, full_fidelity=True)


def test_simulate_writes_the_sumo_report(tmp_path: Path) -> None:
    site = sumo_site(tmp_path)
    r = simulate(site, out_dir=tmp_path / "out")
    assert r.violations == ()
    assert (tmp_path / "out" / "site.sumocfg").is_file()
    assert "sumo-gui -c" in (tmp_path / "out" / "report.md").read_text()
    run = json.loads((tmp_path / "out" / "run.json").read_text())
    assert run["sumo"]["teleports_total"] == 0.0 and run["sumo"]["sumo_real_time_factor"] > 1


def test_truck_poses_come_from_sumo(tmp_path: Path) -> None:
    from fleet.coordinator import Coordinator

    site = sumo_site(tmp_path)
    with SumoTravel(site, tmp_path / "run") as travel:
        coord = Coordinator(site, loaders=schedule_loaders(site), travel=travel)
        coord.start(0.0)
        coord.run(12.0)
        pose, _ = coord.truck_poses()["t1"]
        # on P-J, driving north from (-150, -80): heading +90 deg, x on the road's axis
        assert abs(pose.heading_rad - 1.5708) < 0.05
        assert -80.0 < pose.y < -9.0 and abs(pose.x + 150.0) < 3.0
