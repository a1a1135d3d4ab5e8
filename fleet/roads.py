"""Haul roads: the site's nodes and edges, shortest paths, and the SUMO network built from them.

The site file is the one source of the roads. ``write_plain_xml`` turns it into SUMO plain XML
(``.nod.xml`` / ``.edg.xml``), ``build_network`` runs ``netconvert`` (from the eclipse-sumo
wheel) and caches the ``.net.xml`` by a hash of its inputs, so the network is never hand-edited
and is rebuilt only when the roads change. Coordinates stay those of the site file
(``--offset.disable-normalization``), so a pose in the site file is the same point in SUMO.

A *stop* at a node is the end of one edge arriving at that node (the truck has driven that edge);
a leg from a stop at the end of edge ``a`` to a stop at the end of edge ``b`` drives the shortest
path from ``a``'s head node to ``b``'s tail node, then ``b``.
"""

from __future__ import annotations

import hashlib
import heapq
import importlib.metadata
import itertools
import math
import os
import shutil
import subprocess
import sys
from collections.abc import Iterable, Mapping
from dataclasses import dataclass, field
from pathlib import Path
from xml.sax.saxutils import quoteattr

from base.errors import MissingExtraError, SimulationError
from base.geometry import Point

NETCONVERT_OPTIONS = (
    "--offset.disable-normalization",
    "true",
    "--no-warnings",
    "true",
    "--junctions.corner-detail",
    "5",
)


@dataclass(frozen=True)
class RoadNode:
    id: str
    x_m: float
    y_m: float

    @property
    def xy(self) -> Point:
        return (self.x_m, self.y_m)


@dataclass(frozen=True)
class RoadEdge:
    """One driving direction of a road; ``shape_m`` are the points between its two nodes."""

    id: str
    from_node: str
    to_node: str
    speed_limit_m_s: float
    lanes: int = 1
    shape_m: tuple[Point, ...] = ()
    length_m: float = 0.0
    barred_types: frozenset[str] = frozenset()  # truck types that may not drive it


@dataclass(frozen=True)
class RoadPath:
    """A driven path: edges in order, length and free-flow time for one truck speed."""

    edges: tuple[str, ...]
    length_m: float
    time_s: float


@dataclass(frozen=True)
class Roads:
    nodes: Mapping[str, RoadNode]
    edges: Mapping[str, RoadEdge]
    _out: Mapping[str, tuple[str, ...]] = field(default_factory=dict, compare=False, repr=False)

    @staticmethod
    def build(nodes: Iterable[RoadNode], edges: Iterable[RoadEdge]) -> Roads:
        node_map = {n.id: n for n in nodes}
        edge_map: dict[str, RoadEdge] = {}
        out: dict[str, list[str]] = {n: [] for n in node_map}
        for e in edges:
            length = polyline_length(_points(node_map, e))
            edge_map[e.id] = RoadEdge(
                e.id,
                e.from_node,
                e.to_node,
                e.speed_limit_m_s,
                e.lanes,
                e.shape_m,
                length,
                e.barred_types,
            )
            out[e.from_node].append(e.id)
        return Roads(node_map, edge_map, {k: tuple(v) for k, v in out.items()})

    def barred(self, truck_type: str) -> frozenset[str]:
        """The edges a truck type may not drive (``roads.edges[].barred_types``)."""
        return frozenset(e.id for e in self.edges.values() if truck_type in e.barred_types)

    def incoming(self, node: str) -> tuple[str, ...]:
        return tuple(e.id for e in self.edges.values() if e.to_node == node)

    def outgoing(self, node: str) -> tuple[str, ...]:
        return self._out.get(node, ())

    def polyline(self, edge_id: str) -> list[Point]:
        return _points(self.nodes, self.edges[edge_id])

    def end_heading_rad(self, edge_id: str) -> float:
        """Heading of the last segment of an edge (the way a truck stopped at its end faces)."""
        pts = self.polyline(edge_id)
        (x0, y0), (x1, y1) = pts[-2], pts[-1]
        return math.atan2(y1 - y0, x1 - x0)

    def edge_time_s(self, edge_id: str, speed_m_s: float) -> float:
        e = self.edges[edge_id]
        return e.length_m / min(speed_m_s, e.speed_limit_m_s)

    def shortest_path(
        self,
        from_node: str,
        to_node: str,
        speed_m_s: float,
        *,
        blocked: frozenset[str] = frozenset(),
    ) -> RoadPath | None:
        """Fastest path by free-flow time (Dijkstra); None if ``to_node`` is unreachable."""
        best: dict[str, float] = {from_node: 0.0}
        back: dict[str, str] = {}
        # the counter breaks ties so the heap never compares node ids and the order is stable
        heap: list[tuple[float, int, str]] = [(0.0, 0, from_node)]
        count = 1
        while heap:
            t, _, node = heapq.heappop(heap)
            if node == to_node:
                return self._path(from_node, to_node, back, speed_m_s)
            if t > best.get(node, math.inf):
                continue
            for eid in self.outgoing(node):
                if eid in blocked:
                    continue
                nxt = self.edges[eid].to_node
                tt = t + self.edge_time_s(eid, speed_m_s)
                if tt < best.get(nxt, math.inf) - 1e-12:
                    best[nxt] = tt
                    back[nxt] = eid
                    heapq.heappush(heap, (tt, count, nxt))
                    count += 1
        return None

    def _path(self, a: str, b: str, back: Mapping[str, str], speed_m_s: float) -> RoadPath:
        edges: list[str] = []
        node = b
        while node != a:
            eid = back[node]
            edges.append(eid)
            node = self.edges[eid].from_node
        edges.reverse()
        return self.path_of(edges, speed_m_s)

    def path_of(self, edges: Iterable[str], speed_m_s: float) -> RoadPath:
        es = tuple(edges)
        return RoadPath(
            es,
            sum(self.edges[e].length_m for e in es),
            sum(self.edge_time_s(e, speed_m_s) for e in es),
        )

    def leg(
        self,
        from_edge: str | None,
        from_node: str,
        to_edge: str,
        speed_m_s: float,
        *,
        blocked: frozenset[str] = frozenset(),
    ) -> RoadPath | None:
        """The path from a stop at ``from_node`` (end of ``from_edge``) to the end of
        ``to_edge``."""
        if from_edge == to_edge:
            return self.path_of((), speed_m_s)
        tail = self.edges[to_edge].from_node
        head = self.shortest_path(from_node, tail, speed_m_s, blocked=blocked)
        if head is None or to_edge in blocked:
            return None
        return self.path_of((*head.edges, to_edge), speed_m_s)


def _points(nodes: Mapping[str, RoadNode], e: RoadEdge) -> list[Point]:
    return [nodes[e.from_node].xy, *e.shape_m, nodes[e.to_node].xy]


def polyline_length(points: list[Point]) -> float:
    return sum(math.hypot(x1 - x0, y1 - y0) for (x0, y0), (x1, y1) in itertools.pairwise(points))


# -- SUMO plain XML and netconvert ---------------------------------------------------------------


def plain_xml(roads: Roads) -> tuple[str, str]:
    """The ``.nod.xml`` and ``.edg.xml`` of the site's roads (sorted, so hashes are stable)."""
    nod = ['<?xml version="1.0" encoding="UTF-8"?>', "<nodes>"]
    for n in sorted(roads.nodes.values(), key=lambda n: n.id):
        nod.append(
            f'    <node id={quoteattr(n.id)} x="{n.x_m:.3f}" y="{n.y_m:.3f}" type="priority"/>'
        )
    nod.append("</nodes>")
    edg = ['<?xml version="1.0" encoding="UTF-8"?>', "<edges>"]
    for e in sorted(roads.edges.values(), key=lambda e: e.id):
        shape = ""
        if e.shape_m:
            pts = roads.polyline(e.id)
            shape = ' shape="' + " ".join(f"{x:.3f},{y:.3f}" for x, y in pts) + '"'
        edg.append(
            f"    <edge id={quoteattr(e.id)} from={quoteattr(e.from_node)} "
            f'to={quoteattr(e.to_node)} numLanes="{e.lanes}" '
            f'speed="{e.speed_limit_m_s:.3f}"{shape}/>'
        )
    edg.append("</edges>")
    return "\n".join(nod) + "\n", "\n".join(edg) + "\n"


def sumo_binary(name: str) -> Path:
    """A SUMO tool from the eclipse-sumo wheel (``sumo/bin``), else next to Python, else PATH."""
    candidates = []
    try:
        import sumo  # the eclipse-sumo wheel (the sumo extra): a plain package of binaries

        candidates.append(Path(sumo.SUMO_HOME) / "bin" / name)
    except ImportError:
        pass
    candidates.append(Path(sys.executable).parent / name)
    found = shutil.which(name)
    if found:
        candidates.append(Path(found))
    for c in candidates:
        if c.is_file() and os.access(c, os.X_OK):
            return c

    raise MissingExtraError(f"SUMO's {name}", "sumo")


def cache_dir() -> Path:
    """Where built networks are cached: ``$DIGSITE_CACHE`` or ``~/.cache/digsite``."""
    root = os.environ.get("DIGSITE_CACHE") or os.path.join(
        os.environ.get("XDG_CACHE_HOME") or os.path.expanduser("~/.cache"), "digsite"
    )
    return Path(root) / "sumo-nets"


def network_key(nod_xml: str, edg_xml: str) -> str:
    h = hashlib.sha256()
    for part in (nod_xml, edg_xml, " ".join(NETCONVERT_OPTIONS), _sumo_version()):
        h.update(part.encode("utf-8"))
        h.update(b"\0")
    return h.hexdigest()[:20]


def _sumo_version() -> str:
    try:
        return importlib.metadata.version("eclipse-sumo")
    except Exception:
        return "unknown"


def build_network(
    roads: Roads, out_dir: Path, *, stem: str = "site", cache: Path | None = None
) -> tuple[Path, bool]:
    """Write plain XML into ``out_dir`` and the ``.net.xml`` beside it (from the cache if built
    before). Returns the net path and whether it came from the cache."""
    out_dir.mkdir(parents=True, exist_ok=True)
    nod_xml, edg_xml = plain_xml(roads)
    nod, edg, net = (
        out_dir / f"{stem}.nod.xml",
        out_dir / f"{stem}.edg.xml",
        out_dir / f"{stem}.net.xml",
    )
    nod.write_text(nod_xml, encoding="utf-8")
    edg.write_text(edg_xml, encoding="utf-8")
    cached = (cache or cache_dir()) / f"{network_key(nod_xml, edg_xml)}.net.xml"
    if cached.is_file():
        shutil.copyfile(cached, net)
        return net, True
    _netconvert(nod, edg, net)
    cached.parent.mkdir(parents=True, exist_ok=True)
    tmp = cached.with_suffix(f".{os.getpid()}.tmp")
    shutil.copyfile(net, tmp)
    os.replace(tmp, cached)  # atomic, so parallel runs never read half a file
    return net, False


def _netconvert(nod: Path, edg: Path, net: Path) -> None:
    cmd = [
        str(sumo_binary("netconvert")),
        "--node-files",
        str(nod),
        "--edge-files",
        str(edg),
        "--output-file",
        str(net),
        *NETCONVERT_OPTIONS,
    ]
    proc = subprocess.run(cmd, capture_output=True, text=True, check=False)
    if proc.returncode != 0 or not net.is_file():
        detail = (proc.stderr or proc.stdout).strip().splitlines()
        raise SimulationError(
            "netconvert could not build the haul-road network from the site "
            f"file: {detail[-1] if detail else 'no output'}"
        )
