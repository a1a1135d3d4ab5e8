"""The full fidelity on small sites: trees dig and dump into simulated trucks, SUMO drives them.

The sites are small on purpose (a 6 x 5 x 2 m pile per Cat 365, 15 t trucks on a 300 m haul,
a 0.2 m terrain grid instead of the default 0.1 m) so the whole file runs in well under a
minute; the default site's hour is the ``fleet_full`` benchmark's and ``make demo``'s.
"""

from __future__ import annotations

import json
import math
import subprocess
import sys
from pathlib import Path
from typing import Any

import pytest
import yaml

from base.errors import SiteFileError
from base.geometry import Pose2D
from fleet.full import FullOptions, FullRun
from fleet.full_loader import StandRule
from fleet.full_report import simulate_full
from fleet.invariants import check_schedule
from fleet.loading import Loader
from fleet.schedule import CycleStatus
from fleet.site_file import load_site

RES_M = 0.2  # coarse terrain keeps the tests fast; the MRSP works at it

PILE_TASK = {
    "kind": "pile",
    "name": "short pile",
    "machine": "cat-365cl",
    "zone": {"corner_m": [6.0, -2.5], "heading_deg": 0.0, "length_m": 6.0, "width_m": 5.0},
    "material_top_m": 2.0,
    "goal_height_m": 0.0,
    "dump": {"mode": "truck", "truck_stand_base_m": [0.0, -9.0], "truck_heading_deg": 0.0},
    "end_condition": {"mode": "regular", "margin_m": 0.1},
}

TRUCK = {
    "name": "tipper-15t",
    "rated_payload_t": 15.0,
    "max_payload_t": 17.0,
    "bed": {"length_m": 4.8, "width_m": 2.4, "depth_m": 1.1, "floor_height_m": 1.7},
    "empty_speed_m_s": 11.0,
    "loaded_speed_m_s": 8.0,
    "length_m": 8.0,
    "width_m": 2.6,
    "accel_m_s2": 0.8,
    "decel_m_s2": 3.0,
}


def _loader(exc_id: str, y: float, stand: str, staging: str, edge: str) -> dict[str, Any]:
    return {
        "id": exc_id,
        "machine": "cat-365cl",
        "pose": {"xy_m": [-0.5, y], "heading_deg": 0.0},
        "task": f"pile_{exc_id}.yaml",
        "loading": {
            "stand": {"node": stand},
            "staging": {"node": staging, "edge": edge},
            "spot_time_s": 20,
        },
    }


def small_site(
    tmp: Path,
    *,
    loaders: int = 1,
    trucks: int = 2,
    shift_s: float = 600.0,
    policy: str = "least_truck_wait",
    faults: list[dict[str, Any]] | None = None,
    home: str | None = None,
    stand_offset: tuple[float, float] = (0.0, -9.0),
) -> Path:
    """One or two Cat 365s each on its own short pile, 15 t trucks, a 300 m haul to one dump."""
    tmp.mkdir(parents=True, exist_ok=True)
    excavators = [
        _loader("exc2", 0.0, "L2", "S2", "J-S2"),
        _loader("exc3", 100.0, "L3", "S3", "K-S3"),
    ]
    for k, e in enumerate(excavators[:loaders]):
        task = dict(PILE_TASK, dump=dict(PILE_TASK["dump"], truck_stand_base_m=list(stand_offset)))
        task["zone"] = dict(task["zone"], corner_m=[6.0, -2.5 + 100.0 * k])
        (tmp / f"pile_{e['id']}.yaml").write_text(yaml.safe_dump(task), encoding="utf-8")
    nodes = {
        "L2": [-0.5, -9.0],
        "S2": [-40.0, -9.0],
        "J": [-80.0, -9.0],
        "L3": [-0.5, 91.0],
        "S3": [-40.0, 91.0],
        "K": [-80.0, 91.0],
        "P": [-80.0, -60.0],
        "D": [-300.0, 40.0],
    }
    edges = [
        {"from": "S2", "to": "L2", "speed_limit_m_s": 4.0},
        {"from": "J", "to": "S2", "speed_limit_m_s": 8.0},
        {"from": "P", "to": "J"},
        {"from": "J", "to": "D"},
    ]
    if loaders > 1:
        edges += [
            {"from": "S3", "to": "L3", "speed_limit_m_s": 4.0},
            {"from": "K", "to": "S3", "speed_limit_m_s": 8.0},
            {"from": "J", "to": "K"},
        ]
    fleet = {"type": "tipper-15t", "count": trucks, "prefix": "t"}
    if home:
        fleet["home"] = home
    site = {
        "name": "small full site",
        "origin": {"latitude_deg": 47.0, "longitude_deg": 8.0},
        "seed": 3,
        "shift_h": shift_s / 3600.0,
        "soil": {"bank_density_t_m3": 1.8, "swell": 0.25},
        "excavators": excavators[:loaders],
        "dumps": [{"id": "D", "node": "D", "duration_s": 30, "capacity": 1}],
        "roads": {
            "speed_limit_m_s": 11.0,
            "nodes": [{"id": k, "xy_m": v} for k, v in nodes.items()],
            "edges": edges,
        },
        "truck_types": [TRUCK],
        "fleet": [fleet],
        "park": {"node": "P", "depart_interval_s": 10},
        "dispatch": {"policy": policy},
        "haul_travel": {"model": "sumo"},
        "sumo": {"jam_threshold_s": 20},
        "faults": faults or [],
    }
    path = tmp / "site.yaml"
    path.write_text(yaml.safe_dump(site, sort_keys=False), encoding="utf-8")
    return path


@pytest.fixture(scope="module")
def ten_minutes(tmp_path_factory: pytest.TempPathFactory) -> Any:
    """Ten simulated minutes of one loader and two trucks, with the report written."""
    tmp = tmp_path_factory.mktemp("full10")
    site = load_site(small_site(tmp / "site"))
    return simulate_full(site, out_dir=tmp / "out", options=FullOptions(resolution_m=RES_M))


def test_trucks_are_loaded_by_the_trees_real_dumps(ten_minutes: Any) -> None:
    r = ten_minutes
    s = r.schedule
    assert s.mode == "full" and s.dispatch_cycle_s == pytest.approx(0.1)
    assert len(s.passes) >= 5 and all(p.bank_m3 > 0.0 for p in s.passes)
    assert any(c.status is CycleStatus.COMPLETE for c in s.cycles)  # hauled and dumped
    soil = r.kpis["soil"]
    # every tonne the coordinator counts was dumped by the excavator into a simulated bed
    assert soil["schedule_loaded_t"] > 20.0
    assert soil["trucks_t"] == pytest.approx(soil["schedule_loaded_t"], abs=1e-6)
    exc = r.kpis["excavators"]["exc2"]
    assert exc["cycles"] >= len(s.passes) - 1  # each pass is one of the tree's dump cycles
    assert exc["volume_removed_m3"] > 10.0 and exc["stand"] == "follows the route points"


def test_payload_never_above_the_maximum_and_invariants_hold(ten_minutes: Any) -> None:
    r = ten_minutes
    site = load_site(_site_of(r))
    assert check_schedule(r.schedule, site) == [] and r.violations == ()
    for c in r.schedule.cycles:
        assert c.payload_t <= TRUCK["max_payload_t"] + 1e-9
        if c.status is CycleStatus.COMPLETE and c.payload_t < 0.95 * TRUCK["rated_payload_t"]:
            assert "partial load" in c.notes  # held back: the next bucket would overload it
    held = r.kpis["excavators"]["exc2"]["buckets_held_back"]
    partial = [c for c in r.schedule.cycles if "the next bucket" in c.notes]
    assert len(partial) <= held


def _site_of(r: Any) -> Path:
    return Path(json.loads((r.out_dir / "run.json").read_text())["site_file"])


def test_soil_is_conserved_in_the_world(ten_minutes: Any) -> None:
    soil = ten_minutes.kpis["soil"]
    assert abs(soil["relative_error"]) < 1e-9
    assert soil["hauled_m3"] > 0.0 and soil["spill_m3"] == 0.0


def test_report_files(ten_minutes: Any) -> None:
    files = ten_minutes.files
    for name in ("schedule", "kpis", "gantt", "terrain_before", "terrain_after", "excavators"):
        assert files[name].is_file() and files[name].stat().st_size > 0
    run = json.loads(files["run"].read_text())
    assert set(run["phases_s"]) == {"trees", "world", "fleet", "sumo"}
    assert "## Excavators" in files["report"].read_text()


def test_same_seed_same_kpis(ten_minutes: Any, tmp_path: Path) -> None:
    from fleet.simulate import simulate

    site = load_site(_site_of(ten_minutes))
    # through the fidelity switch of the API, as `digsite fleet simulate --mode full` uses it
    again = simulate(site, mode="full", full_options=FullOptions(resolution_m=RES_M))
    assert again.kpis == ten_minutes.kpis
    assert again.schedule.passes == ten_minutes.schedule.passes


def test_excavator_breakdown_reassigns_its_trucks_within_one_dispatch_cycle(
    tmp_path: Path,
) -> None:
    faults = [
        {"type": "excavator_breakdown", "excavator": "exc2", "at_s": 120.05, "duration_s": 150},
        {"type": "truck_breakdown", "truck": "t3", "at_s": 30, "duration_s": 20},
        {"type": "road_block", "edge": "J-D", "at_s": 200, "duration_s": 60},
    ]
    path = small_site(
        tmp_path, loaders=2, trucks=3, shift_s=480.0, policy="fixed", home="exc2", faults=faults
    )
    site = load_site(path)
    run = FullRun(site, tmp_path / "run", FullOptions(resolution_m=RES_M))
    assert all(isinstance(r.loader, Loader) for r in run.excavators)  # the coordinator's port
    seen: dict[float, bool] = {}
    run.on_tick = lambda t: seen.setdefault(round(t, 1), run.excavators[0].control.paused)
    schedule = run.run()
    assert check_schedule(schedule, run.site) == []
    ev = schedule.events
    down = [e for e in ev if e.kind == "excavator_breakdown"]
    assert [(e.t_s, e.subject) for e in down] == [(pytest.approx(120.1), "exc2")]  # on the tick
    t_down = down[0].t_s
    reassigned = [e for e in ev if e.kind == "reassign"]
    assert len(reassigned) >= 1  # every truck sent to exc2 had one (all three are its own)
    for e in reassigned:
        assert t_down - 1e-9 <= e.t_s <= t_down + schedule.dispatch_cycle_s + 1e-9
        assert e.detail == "exc2 -> exc3"
    # the broken excavator's tree stood still: paused, no dump into any truck until repaired
    assert all(paused for t, paused in seen.items() if t_down + 0.1 <= t <= t_down + 150 - 0.1)
    assert not any(p.excavator == "exc2" and t_down < p.t_s < t_down + 150 for p in schedule.passes)
    assert any(p.excavator == "exc3" for p in schedule.passes)  # exc3 loads the reassigned trucks
    # repaired, exc2 restarts its mission (a fresh tree over what is left) and loads again
    exc2 = run.excavators[0]
    assert not exc2.agent.done and "repaired" in exc2.agent.context.records.notes[-1]
    assert any(p.excavator == "exc2" and p.t_s > t_down + 150 for p in schedule.passes)
    kinds = {e.kind for e in ev}
    assert {"truck_breakdown", "truck_repair", "road_block", "road_open"} <= kinds
    assert abs(run.world.soil_budget()["relative_error"]) < 1e-9


def test_stand_follows_the_route_point_the_excavator_works_at() -> None:
    rps = (Pose2D(0.0, 0.0, 0.0), Pose2D(2.5, 0.0, 0.0), Pose2D(5.0, 0.0, math.pi / 2))
    rule = StandRule(offset=Pose2D(0.0, -9.0, 0.0), route_points=rps)
    assert rule.follows
    bed = rule.bed_pose(Pose2D(0.2, 0.1, 0.0))
    assert (bed.x, bed.y) == pytest.approx((0.0, -9.0))
    bed = rule.bed_pose(Pose2D(2.0, 0.0, 0.0))  # nearer rp1 on the way there
    assert (bed.x, bed.y) == pytest.approx((2.5, -9.0))
    bed = rule.bed_pose(Pose2D(5.0, 0.3, 1.5))  # the route point's frame turns the offset
    assert (bed.x, bed.y, bed.heading_rad) == pytest.approx((14.0, 0.0, math.pi / 2))
    fixed = StandRule(fixed=Pose2D(1.0, 2.0, 0.0))
    assert not fixed.follows and fixed.bed_pose(Pose2D(50.0, 0.0, 0.0)) == Pose2D(1.0, 2.0, 0.0)


def test_a_stand_on_the_task_zone_is_refused(tmp_path: Path) -> None:
    site = load_site(small_site(tmp_path, stand_offset=(8.0, 0.0)))
    with pytest.raises(SiteFileError, match="would stand on exc2's task zone"):
        FullRun(site, tmp_path / "run", FullOptions(resolution_m=RES_M))


def test_a_tree_without_a_task_is_refused(tmp_path: Path) -> None:
    path = small_site(tmp_path)
    data = yaml.safe_load(path.read_text())
    repo = Path(__file__).resolve().parents[2]
    del data["excavators"][0]["task"]
    data["excavators"][0]["tree"] = str(repo / "trees" / "library" / "truck_loading.xml")
    path.write_text(yaml.safe_dump(data), encoding="utf-8")
    with pytest.raises(SiteFileError, match="has a tree file but no task"):
        FullRun(load_site(path), tmp_path / "run", FullOptions(resolution_m=RES_M))


def test_cli_full_mode_prints_the_kpis(tmp_path: Path) -> None:
    site = small_site(tmp_path / "site", shift_s=600.0)
    out = tmp_path / "out"
    cmd = [sys.executable, "-m", "app.cli", "fleet", "simulate", str(site), "--mode"]
    cmd += ["full", "--hours", "0.02", "--resolution", "0.2", "--out", str(out), "--json"]
    p = subprocess.run(cmd, capture_output=True, text=True, timeout=300)
    assert p.returncode == 0, p.stderr
    kpis = json.loads(p.stdout)
    assert kpis["mode"] == "full" and kpis["excavators"]["exc2"]["machine"] == "cat-365cl"
    assert (out / "terrain_after.png").is_file() and (out / "excavators.json").is_file()
    bad = subprocess.run([*cmd[:-1], "--resolution", "5"], capture_output=True, text=True)
    assert bad.returncode == 2 and "--resolution" in bad.stderr and "Traceback" not in bad.stderr


def test_demo_runs_the_default_site_in_the_full_fidelity(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    from app.cli import main

    assert main(["demo", "--out", str(tmp_path), "--hours", "0.005", "--no-plans"]) == 0
    kpis = json.loads((tmp_path / "kpis.json").read_text())
    assert kpis["mode"] == "full" and kpis["site"] == "digsite default site"
    assert set(kpis["excavators"]) == {"exc1", "exc2"} and kpis["trucks"] == 6
    assert (tmp_path / "terrain_after.png").is_file() and "report:" in capsys.readouterr().out
    assert main(["demo", "--out", str(tmp_path), "--hours", "0"]) == 2
