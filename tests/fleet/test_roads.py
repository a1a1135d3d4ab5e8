"""Roads: shortest paths, plain XML, netconvert and its cache (the real netconvert)."""

from __future__ import annotations

from pathlib import Path

import pytest
from defusedxml import ElementTree

from base.errors import SiteFileError
from fleet.roads import Roads, build_network, network_key, plain_xml
from fleet.site_file import load_site
from fleet.travel import PARK, Place, PlaceKind, RoadTimes


def test_shortest_path_prefers_the_faster_road(make_site) -> None:
    site = make_site()
    roads: Roads = site.roads
    p = roads.shortest_path("P", "D1", 11.0)
    assert p is not None and p.edges == ("P-J", "J-A", "A-D1")
    blocked = roads.shortest_path("P", "D1", 11.0, blocked=frozenset({"J-A"}))
    assert blocked is not None and blocked.edges == ("P-J", "J-K", "K-A", "A-D1")
    assert blocked.time_s > p.time_s
    assert roads.shortest_path("D1", "P", 11.0, blocked=frozenset({"A-J", "A-K"})) is None


def test_a_leg_ends_on_the_stop_edge_and_u_turns_at_dead_ends(make_site) -> None:
    site = make_site()
    times = RoadTimes(site)
    truck = site.trucks[0]
    stand, dump = Place(PlaceKind.STAND, "exc2"), Place(PlaceKind.DUMP, "D1")
    leg = times.path(truck, stand, dump, loaded=True)
    assert leg is not None and leg.edges == ("L2-S2", "S2-J", "J-A", "A-D1")
    first = times.path(truck, PARK, Place(PlaceKind.STAGING, "exc2"), loaded=False)
    assert first is not None and first.edges == ("P-J", "J-S2")
    # loaded is slower: 7.5 m/s against the 11 m/s limit, plus starting and stopping
    t = times.free_flow_s(truck, stand, dump, loaded=True)
    assert t == pytest.approx(leg.length_m / 7.5 + 7.5 / 1.2 + 7.5 / 5.0)


def test_plain_xml_and_netconvert_keep_the_site_coordinates(
    make_site, tmp_path: Path, monkeypatch
) -> None:
    monkeypatch.setenv("DIGSITE_CACHE", str(tmp_path / "cache"))
    site = make_site()
    nod, edg = plain_xml(site.roads)
    nodes = ElementTree.fromstring(nod.encode())
    assert {n.get("id") for n in nodes} == set(site.roads.nodes)
    assert len(ElementTree.fromstring(edg.encode())) == len(site.roads.edges)
    net, cached = build_network(site.roads, tmp_path / "run1")
    assert not cached and net.is_file()
    root = ElementTree.parse(net).getroot()
    loc = root.find("location")
    assert loc is not None and loc.get("netOffset") == "0.00,0.00"
    junction = next(j for j in root.iter("junction") if j.get("id") == "D1")
    assert (float(junction.get("x")), float(junction.get("y"))) == (-1000.0, 40.0)
    edges = {e.get("id") for e in root.iter("edge") if not e.get("id", "").startswith(":")}
    assert edges == set(site.roads.edges)
    # the same roads come from the cache; other roads get another key
    net2, cached2 = build_network(site.roads, tmp_path / "run2")
    assert cached2 and net2.read_bytes() == net.read_bytes()
    assert (tmp_path / "run2" / "site.nod.xml").is_file()
    other = Roads.build(
        site.roads.nodes.values(), [e for e in site.roads.edges.values() if e.id != "K-A"]
    )
    assert network_key(*plain_xml(other)) != network_key(nod, edg)


def test_a_barred_truck_type_goes_round(tmp_path: Path) -> None:
    path = Path(__file__).resolve().parents[2] / "examples" / "site_mixed_fleet.yaml"
    site = load_site(path)
    t30 = next(t for t in site.trucks if t.type.name == "rigid-30t")
    t55 = next(t for t in site.trucks if t.type.name == "rigid-55t")
    times = RoadTimes(site)
    stand, near = Place(PlaceKind.STAND, "big1"), Place(PlaceKind.DUMP, "near")
    short = times.path(t30, stand, near, loaded=True)
    round_ = times.path(t55, stand, near, loaded=True)
    assert short is not None and round_ is not None
    assert "H-N" in short.edges and "H-N" not in round_.edges
    assert round_.length_m > short.length_m + 200.0
    bad = tmp_path / "bad.yaml"
    bad.write_text(path.read_text().replace("barred_types: [rigid-55t]", "barred_types: [r55]"))
    with pytest.raises(SiteFileError, match="unknown truck type 'r55'"):
        load_site(bad)
