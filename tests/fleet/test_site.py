"""Site files: the bundled default site, and a clear error for every bad field."""

from __future__ import annotations

import math
from collections.abc import Callable
from pathlib import Path
from typing import Any

import pytest

from base.errors import SiteFileError, TaskFileError
from fleet.distributions import DistKind
from fleet.site_file import load_site
from fleet.site_model import Bed, FaultKind, HaulModel
from tests.fleet.conftest import EXAMPLES, base_site, write_site


def test_default_site_loads_every_section() -> None:
    site = load_site(EXAMPLES / "site_default.yaml")
    assert [e.id for e in site.excavators] == ["exc1", "exc2"]
    assert [e.id for e in site.loaders] == ["exc2"]  # the trench one spoils beside it
    exc1, exc2 = site.excavators
    assert exc1.task is not None and exc1.task.dump.mode.value == "fixed"
    assert exc2.task is not None and exc2.task.dump.mode.value == "truck"
    assert Path(exc1.task_file or "").name == "site_trench.yaml"  # resolved next to the site
    lo = exc2.loading
    assert lo is not None
    # the stand comes from the pile task's truck_stand_base_m composed with exc2's pose
    assert (lo.stand.pose.x, lo.stand.pose.y) == pytest.approx((-0.5, -9.0))
    assert lo.staging.edge == "J-S2"
    assert lo.pass_cycle.kind is DistKind.LOGNORMAL and lo.pass_cycle.mean == 16.0
    assert lo.material_bank_m3 == pytest.approx(30.0 * 6.0 * 2.0)
    assert len(site.trucks) == 6 and {t.home for t in site.trucks} == {"exc2"}
    assert site.shift_s == 3600.0 and site.haul.model is HaulModel.SUMO
    assert site.roads.edges["A-B"].length_m == pytest.approx(math.hypot(1200.0, 150.0))
    assert "B-A" in site.roads.edges  # two-way by default
    lat, lon = site.origin.to_geo(0.0, 1000.0)
    assert lat - site.origin.latitude_deg == pytest.approx(1000.0 / 6_378_137.0 * 180 / math.pi)
    assert lon == site.origin.longitude_deg


def test_heaped_capacity_is_struck_plus_a_2to1_heap() -> None:
    # 5.5 x 3.2 x 1.2 struck = 21.12 m3; hip roof of rise W/4: W^2 (3L - W) / 24 = 5.675 m3
    assert Bed.heaped_2to1(5.5, 3.2, 1.2) == pytest.approx(21.12 + 3.2**2 * (16.5 - 3.2) / 24)


def test_fleet_size_override_repeats_trucks_and_keeps_spacing(make_site) -> None:
    site = make_site(trucks=2)
    big = site.with_fleet_size(5)
    assert [t.id for t in big.trucks] == ["t1", "t2", "t1_2", "t2_2", "t1_3"]
    assert [t.depart_s for t in big.trucks] == [0.0, 15.0, 30.0, 45.0, 60.0]
    assert [t.id for t in site.with_fleet_size(1).trucks] == ["t1"]


def _set(path: str, value: Any) -> Callable[[dict[str, Any]], None]:
    def f(d: dict[str, Any]) -> None:
        keys = path.split(".")
        node: Any = d
        for k in keys[:-1]:
            node = node[int(k)] if k.isdigit() else node[k]
        last = keys[-1]
        if value is _DELETE:
            del node[last]
        else:
            node[int(last) if last.isdigit() else last] = value

    return f


_DELETE = object()

BAD: list[tuple[str, Callable[[dict[str, Any]], None], str, str]] = [
    ("typo", _set("shift_hours", 1.0), "unknown field 'shift_hours'; did you mean 'shift_h'", ""),
    ("no shift", _set("shift_h", _DELETE), "missing required field 'shift_h'", ""),
    ("negative shift", _set("shift_h", -1.0), "must be positive", "shift_h"),
    ("latitude", _set("origin.latitude_deg", 95.0), "out of range", "origin.latitude_deg"),
    (
        "density",
        _set("soil.bank_density_t_m3", "heavy"),
        "expected a number",
        "soil.bank_density_t_m3",
    ),
    ("node ref", _set("roads.edges.0.to", "Q"), "unknown value 'Q'", "roads.edges[0].to"),
    ("self loop", _set("roads.edges.0.to", "S2"), "two different nodes", "roads.edges[0].to"),
    (
        "machine",
        _set("excavators.0.machine", "cat-32O"),
        "unknown machine 'cat-32O'; did you mean 'cat-320'",
        "excavators[0].machine",
    ),
    (
        "both files",
        _set("excavators.0.task", "x.yaml"),
        "give exactly one of task, tree",
        "excavators[0]",
    ),
    ("missing tree", _set("excavators.0.tree", "nope.xml"), "file not found", "excavators[0].tree"),
    (
        "stand node",
        _set("excavators.0.loading.stand.node", "X"),
        "unknown value 'X'",
        "excavators[0].loading.stand.node",
    ),
    (
        "ambiguous staging",
        _set("excavators.0.loading.staging", {"node": "S2"}),
        "several roads arrive at node 'S2'",
        "excavators[0].loading.staging.node",
    ),
    (
        "staging is stand",
        _set("excavators.0.loading.staging", {"node": "L2"}),
        "must be a different road node",
        "excavators[0].loading.staging",
    ),
    (
        "out of reach",
        _set("excavators.0.pose.xy_m", [30.0, 0.0]),
        "beyond the cat-365cl's reach",
        "excavators[0].loading.stand",
    ),
    (
        "inside tail swing",
        _set("excavators.0.loading.stand.xy_m", [0.0, -2.0]),
        "inside the tail swing",
        "excavators[0].loading.stand",
    ),
    (
        "dump list",
        _set("excavators.0.loading.dumps", ["D9"]),
        "unknown dump 'D9'",
        "excavators[0].loading.dumps",
    ),
    (
        "pass kind",
        _set("excavators.0.loading.pass_cycle.distribution", "gamma"),
        "unknown value 'gamma'",
        "excavators[0].loading.pass_cycle.distribution",
    ),
    (
        "pass std",
        _set("excavators.0.loading.pass_cycle", {"distribution": "normal", "mean_s": 16.0}),
        "missing required field 'excavators[0].loading.pass_cycle.std_s'",
        "",
    ),
    (
        "exp shift",
        _set(
            "excavators.0.loading.pass_cycle",
            {"distribution": "exponential", "mean_s": 16.0, "shift_s": 20.0},
        ),
        "must be below the mean",
        "excavators[0].loading.pass_cycle.shift_s",
    ),
    (
        "fill",
        _set("excavators.0.loading.bucket_fill", 2.0),
        "out of range",
        "excavators[0].loading.bucket_fill",
    ),
    (
        "max below rated",
        _set("truck_types.0.max_payload_t", 20.0),
        "below the rated 30 t",
        "truck_types[0].max_payload_t",
    ),
    (
        "loaded faster",
        _set("truck_types.0.loaded_speed_m_s", 20.0),
        "above the empty speed",
        "truck_types[0].loaded_speed_m_s",
    ),
    (
        "bed too long",
        _set("truck_types.0.bed.length_m", 12.0),
        "longer than the truck",
        "truck_types[0].bed",
    ),
    ("fleet type", _set("fleet.0.type", "rigid-40t"), "unknown value 'rigid-40t'", "fleet[0].type"),
    ("home", _set("fleet.0.home", "exc9"), "unknown value 'exc9'", "fleet[0].home"),
    (
        "policy",
        _set("dispatch.policy", "least_hanq"),
        "did you mean 'least_hang'",
        "dispatch.policy",
    ),
    (
        "band",
        _set("dispatch.payload_band", [1.05, 1.2]),
        "must contain 1.0",
        "dispatch.payload_band",
    ),
    (
        "haul",
        _set("haul_travel.model", "teleport"),
        "unknown value 'teleport'",
        "haul_travel.model",
    ),
    ("step", _set("sumo.step_length_s", 0.3), "does not divide one second", "sumo.step_length_s"),
    ("dump capacity", _set("dumps.0.capacity", 0), "out of range", "dumps[0].capacity"),
    (
        "dup dump",
        lambda d: d["dumps"].append(dict(d["dumps"][0])),
        "the id 'D1' is used twice",
        "dumps",
    ),
    (
        "fault kind",
        _set("faults", [{"type": "flood", "at_s": 1.0}]),
        "unknown value 'flood'",
        "faults[0].type",
    ),
    (
        "fault truck",
        _set("faults", [{"type": "truck_breakdown", "truck": "t9", "at_s": 1.0}]),
        "unknown value 't9'",
        "faults[0].truck",
    ),
    (
        "fault late",
        _set("faults", [{"type": "road_block", "edge": "J-A", "at_s": 9000.0}]),
        "not within the 1800 s shift",
        "faults[0].at_s",
    ),
    (
        "fault on non-loader",
        _set("faults", [{"type": "excavator_breakdown", "excavator": "exc1", "at_s": 1.0}]),
        "unknown value 'exc1'",
        "faults[0].excavator",
    ),
    (
        "disconnected",
        lambda d: (
            d["roads"]["edges"].remove({"from": "J", "to": "A"})
            or d["roads"]["edges"].remove({"from": "K", "to": "A"})
        ),
        "no road from",
        "roads",
    ),
    (
        "no loader",
        lambda d: [e.pop("loading") for e in d["excavators"]],
        "no excavator loads trucks",
        "excavators",
    ),
]


@pytest.mark.parametrize(("name", "mutate", "message", "field"), BAD, ids=[b[0] for b in BAD])
def test_bad_fields_name_file_field_line_and_what_is_valid(
    site_dir: Path, name: str, mutate: Callable[[dict[str, Any]], None], message: str, field: str
) -> None:
    data = base_site()
    mutate(data)
    path = write_site(site_dir, data)
    with pytest.raises(SiteFileError) as err:
        load_site(path)
    text = str(err.value)
    assert message in text
    assert text.startswith(str(path))
    assert err.value.line is not None
    if field:
        assert err.value.field == field


def test_yaml_syntax_error_has_a_line(site_dir: Path) -> None:
    path = site_dir / "broken.yaml"
    path.write_text("name: x\nshift_h: [1,\n", encoding="utf-8")
    with pytest.raises(SiteFileError) as err:
        load_site(path)
    assert "invalid YAML" in str(err.value) and err.value.line is not None


def test_task_file_problems_name_the_task_file(site_dir: Path) -> None:
    data = base_site()
    data["excavators"][0].pop("tree")
    (site_dir / "task.yaml").write_text("kind: pile\nmachine: cat-365cl\n", encoding="utf-8")
    data["excavators"][0]["task"] = "task.yaml"
    with pytest.raises(TaskFileError) as err:
        load_site(write_site(site_dir, data))
    assert str(err.value).startswith(str(site_dir / "task.yaml"))


def test_task_machine_must_match_and_truck_mode_needs_loading(site_dir: Path) -> None:
    data = base_site()
    ex = data["excavators"][0]
    ex.pop("tree")
    ex["task"] = str(EXAMPLES / "site_trench.yaml")  # xcmg, fixed dump mode
    with pytest.raises(SiteFileError, match="the task file is for machine 'xcmg-xe490dk'"):
        load_site(write_site(site_dir, data))
    ex["machine"] = "xcmg-xe490dk"
    with pytest.raises(SiteFileError, match="dumps in 'fixed' mode; only truck dump mode"):
        load_site(write_site(site_dir, data))
    ex["machine"] = "cat-365cl"
    ex["task"] = str(EXAMPLES / "site_pile.yaml")
    ex.pop("loading")
    with pytest.raises(SiteFileError, match="task dumps into trucks but has no loading"):
        load_site(write_site(site_dir, data))


def test_pass_cycle_measured_from_an_earlier_runs_passes(site_dir: Path) -> None:
    (site_dir / "passes.csv").write_text(
        "excavator,truck,cycle,index,t_s,cycle_s,bank_m3,tonnes,payload_after_t\n"
        "exc2,t1,1,1,10,14.0,2.9,5.2,5.2\nexc2,t1,1,2,26,16.0,2.9,5.2,10.4\n"
        "exc2,t1,1,3,44,18.0,2.9,5.2,15.6\nexc3,t2,1,1,10,40.0,2.9,5.2,5.2\n",
        encoding="utf-8",
    )
    data = base_site()
    data["excavators"][0]["loading"]["pass_cycle"] = {
        "measured_from": "passes.csv",
        "distribution": "normal",
    }
    site = load_site(write_site(site_dir, data))
    cycle = site.excavators[0].loading.pass_cycle  # type: ignore[union-attr]
    assert cycle.kind is DistKind.NORMAL
    assert cycle.mean == pytest.approx(16.0) and cycle.std == pytest.approx(2.0)
    data["excavators"][1]["loading"]["pass_cycle"] = {"measured_from": "passes.csv"}
    with pytest.raises(SiteFileError, match="1 pass\\(es\\) of excavator 'exc3'"):
        load_site(write_site(site_dir, data))
    data["excavators"][1]["loading"]["pass_cycle"] = {"measured_from": "none.csv"}
    with pytest.raises(SiteFileError, match="cannot read"):
        load_site(write_site(site_dir, data))


def test_faults_parse(make_site) -> None:
    data = base_site()
    data["faults"] = [
        {"type": "excavator_breakdown", "excavator": "exc2", "at_s": 60.0, "duration_s": 120.0},
        {"type": "road_block", "edge": "J-A", "at_s": 10.0},
    ]
    site = make_site(data)
    assert [f.kind for f in site.faults] == [FaultKind.EXCAVATOR_BREAKDOWN, FaultKind.ROAD_BLOCK]
    assert site.faults[0].end_s == 180.0 and math.isinf(site.faults[1].end_s)
