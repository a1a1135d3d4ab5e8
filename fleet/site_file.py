"""Site files read and validated into ``fleet.site_model.Site`` (file, field and line errors)."""

from __future__ import annotations

import csv
import math
from pathlib import Path
from typing import Any

from base.errors import DigsiteError, MachineModelError, SiteFileError
from base.geometry import Pose2D
from base.validation import Fields, read_yaml
from executive.kinds import load_task
from fleet.dispatch import policy_names
from fleet.distributions import (
    DistKind,
    Distribution,
    fit,
    fixed,
    parse_distribution,
    parse_number_or_distribution,
)
from fleet.roads import RoadEdge, RoadNode, Roads
from fleet.site_model import (
    Bed,
    DispatchRules,
    DumpSite,
    Excavator,
    Fault,
    FaultKind,
    HaulModel,
    HaulTravel,
    LoadingSpot,
    Origin,
    Site,
    Soil,
    StopPoint,
    SumoOptions,
    Truck,
    TruckType,
)
from skills.catalogue import get_machine
from skills.kinematics import reach_interval

# the schedule fidelity streams its records past fleet.simulate.RECORD_LIMIT_H, so a long run
# (how a user checks steady state) keeps flat memory
MAX_SHIFT_H = 10_000.0


def load(path: Path, machine_dirs: tuple[str, ...]) -> Site:
    return parse(read_yaml(path, SiteFileError), path, machine_dirs)


def parse(data: Any, path: Path, machine_dirs: tuple[str, ...]) -> Site:
    f = Fields(data, file=path, error=SiteFileError)
    name = f.string("name", path.stem)
    origin = _origin(f.child("origin"))
    seed = f.integer("seed", 0, lo=0, hi=2**32 - 1)
    shift_s = 3600.0 * f.number("shift_h", positive=True, hi=MAX_SHIFT_H, unit="h")
    soil = _soil(f.child("soil"))
    types = _truck_types(f)
    roads = _roads(f.child("roads"), sorted(types))
    dumps = tuple(_dump(d, roads) for d in f.children("dumps"))
    _unique(f, "dumps", [d.id for d in dumps])
    if not dumps:
        raise f.fail("dumps", "a site needs at least one dump site")
    ctx = _Ctx(path, machine_dirs, roads, types, tuple(d.id for d in dumps))
    excavators = tuple(_excavator(e, ctx) for e in f.children("excavators"))
    _unique(f, "excavators", [e.id for e in excavators])
    loaders = [e.id for e in excavators if e.loading is not None]
    if not loaders:
        raise f.fail(
            "excavators",
            "no excavator loads trucks",
            valid="give at least one excavator a loading: section (truck dump mode)",
        )
    park_f = f.child("park")
    park = _stop(park_f, roads, require_edge=False)
    interval = park_f.number("depart_interval_s", 30.0, non_negative=True, unit="s")
    park_f.done()
    trucks = _fleet(f, types, loaders, interval)
    dispatch = _dispatch(f.child("dispatch", {}))
    haul = _haul(f.child("haul_travel", {}))
    sumo = _sumo(f.child("sumo", {}))
    faults = tuple(_fault(x, excavators, trucks, roads, shift_s) for x in f.children("faults", []))
    f.done()
    site = Site(
        name,
        str(path),
        origin,
        seed,
        shift_s,
        soil,
        excavators,
        dumps,
        roads,
        types,
        trucks,
        park,
        dispatch,
        haul,
        sumo,
        faults,
    )
    _check_connected(f, site)
    return site


class _Ctx:
    def __init__(
        self,
        path: Path,
        machine_dirs: tuple[str, ...],
        roads: Roads,
        types: dict[str, TruckType],
        dump_ids: tuple[str, ...],
    ) -> None:
        self.path = path
        self.base = path.resolve().parent
        self.machine_dirs = machine_dirs
        self.roads = roads
        self.types = types
        self.dump_ids = dump_ids


def _unique(f: Fields, key: str, ids: list[str]) -> None:
    seen: set[str] = set()
    for i in ids:
        if i in seen:
            raise f.fail(key, f"the id '{i}' is used twice", valid="unique ids")
        seen.add(i)


def _origin(f: Fields) -> Origin:
    lat = f.number("latitude_deg", lo=-90.0, hi=90.0, unit="deg")
    lon = f.number("longitude_deg", lo=-180.0, hi=180.0, unit="deg")
    alt = f.number("altitude_m", 0.0, unit="m")
    f.done()
    return Origin(lat, lon, alt)


def _soil(f: Fields) -> Soil:
    density = f.number("bank_density_t_m3", lo=0.5, hi=3.5, unit="t/m3")
    swell = f.number("swell", lo=0.0, hi=1.5)
    f.done()
    return Soil(density, swell)


def _pose(f: Fields) -> Pose2D:
    x, y = f.vector("xy_m", 2, unit="m")
    h = math.radians(f.number("heading_deg", unit="deg"))
    f.done()
    return Pose2D(x, y, h)


# -- roads ---------------------------------------------------------------------------------------


def _roads(f: Fields, types: list[str]) -> Roads:
    default_speed = f.number("speed_limit_m_s", 11.0, positive=True, hi=50.0, unit="m/s")
    nodes = []
    for n in f.children("nodes"):
        x, y = n.vector("xy_m", 2, unit="m")
        nodes.append(RoadNode(n.string("id"), x, y))
        n.done()
    _unique(f, "nodes", [n.id for n in nodes])
    names = sorted(n.id for n in nodes)
    edges: list[RoadEdge] = []
    for e in f.children("edges"):
        edges.extend(_edge(e, names, default_speed, types))
    _unique(f, "edges", [e.id for e in edges])
    if not edges:
        raise f.fail("edges", "the haul-road network has no edges")
    f.done()
    return Roads.build(nodes, edges)


def _edge(e: Fields, names: list[str], default_speed: float, types: list[str]) -> list[RoadEdge]:
    a = e.string("from", choices=names)
    b = e.string("to", choices=names)
    if a == b:
        raise e.fail("to", "an edge must join two different nodes")
    eid = e.string("id", f"{a}-{b}")
    speed = e.number("speed_limit_m_s", default_speed, positive=True, hi=50.0, unit="m/s")
    lanes = e.integer("lanes", 1, lo=1, hi=4)
    two_way = e.boolean("two_way", True)
    shape = _shape(e)
    barred = _barred_types(e, types)
    rev = e.string("reverse_id", f"{b}-{a}") if two_way else None
    e.done()
    out = [RoadEdge(eid, a, b, speed, lanes, shape, barred_types=barred)]
    if rev is not None:
        out.append(RoadEdge(rev, b, a, speed, lanes, tuple(reversed(shape)), barred_types=barred))
    return out


def _barred_types(e: Fields, types: list[str]) -> frozenset[str]:
    raw = e.raw("barred_types", [])
    if not isinstance(raw, list) or not all(isinstance(t, str) for t in raw):
        raise e.fail("barred_types", f"expected a list of truck type names, not {raw!r}")
    for t in raw:
        if t not in types:
            raise e.fail("barred_types", f"unknown truck type '{t}'", valid=", ".join(types))
    return frozenset(raw)


def _shape(e: Fields) -> tuple[tuple[float, float], ...]:
    raw = e.raw("shape_m", [])
    if not isinstance(raw, list):
        raise e.fail("shape_m", "expected a list of [x, y] points in metres")
    pts = []
    for i, p in enumerate(raw):
        if (
            not isinstance(p, list)
            or len(p) != 2
            or not all(
                isinstance(v, int | float) and not isinstance(v, bool) and math.isfinite(v)
                for v in p
            )
        ):
            raise e.fail("shape_m", f"item {i} is {p!r}", valid="[x, y] in metres")
        pts.append((float(p[0]), float(p[1])))
    return tuple(pts)


def _stop(
    f: Fields, roads: Roads, *, require_edge: bool = True, default_pose: Pose2D | None = None
) -> StopPoint:
    node = f.string("node", choices=sorted(roads.nodes))
    incoming = roads.incoming(node)
    edge = f.string("edge", None, choices=incoming) if f.has("edge") else None
    if edge is None:
        if len(incoming) == 1:
            edge = incoming[0]
        elif require_edge or incoming:
            if not incoming:
                raise f.fail("node", f"no road arrives at node '{node}'")
            if len(incoming) > 1 and require_edge:
                raise f.fail(
                    "node",
                    f"several roads arrive at node '{node}'; name the one the "
                    "truck stops on with edge:",
                    valid=", ".join(incoming),
                )
            edge = incoming[0]
        else:
            edge = ""
    n = roads.nodes[node]
    x, y = f.vector("xy_m", 2, None, unit="m") or (
        (default_pose.x, default_pose.y) if default_pose else n.xy
    )
    heading_deg = f.number("heading_deg", None, unit="deg")
    if heading_deg is not None:
        heading = math.radians(heading_deg)
    elif default_pose is not None:
        heading = default_pose.heading_rad
    else:
        heading = roads.end_heading_rad(edge) if edge else 0.0
    z = f.number("ground_z_m", 0.0, unit="m")
    return StopPoint(node, edge, Pose2D(x, y, heading), z)


# -- trucks --------------------------------------------------------------------------------------


def _truck_types(f: Fields) -> dict[str, TruckType]:
    out: dict[str, TruckType] = {}
    for t in f.children("truck_types"):
        tt = _truck_type(t)
        if tt.name in out:
            raise t.fail("name", f"truck type '{tt.name}' is defined twice")
        out[tt.name] = tt
    if not out:
        raise f.fail("truck_types", "a site needs at least one truck type")
    return out


def _truck_type(t: Fields) -> TruckType:
    name = t.string("name")
    rated = t.number("rated_payload_t", positive=True, hi=500.0, unit="t")
    max_t = t.number("max_payload_t", positive=True, hi=600.0, unit="t")
    if max_t < rated:
        raise t.fail(
            "max_payload_t",
            f"maximum payload {max_t:g} t is below the rated {rated:g} t",
            valid=f"a number >= {rated:g}",
        )
    bed = _bed(t.child("bed"))
    empty = t.number("empty_speed_m_s", positive=True, hi=30.0, unit="m/s")
    loaded = t.number("loaded_speed_m_s", positive=True, hi=30.0, unit="m/s")
    if loaded > empty:
        raise t.fail(
            "loaded_speed_m_s",
            f"loaded speed {loaded:g} m/s is above the empty speed {empty:g} m/s",
        )
    length = t.number("length_m", positive=True, hi=30.0, unit="m")
    if bed.length_m > length:
        raise t.fail("bed", f"the bed ({bed.length_m:g} m) is longer than the truck ({length:g} m)")
    width = t.number("width_m", max(bed.width_m, 2.5), positive=True, hi=12.0, unit="m")
    accel = t.number("accel_m_s2", 0.8, positive=True, hi=5.0, unit="m/s2")
    decel = t.number("decel_m_s2", 3.0, positive=True, hi=9.0, unit="m/s2")
    gap = t.number("min_gap_m", 5.0, non_negative=True, hi=50.0, unit="m")
    t.done()
    return TruckType(name, rated, max_t, bed, empty, loaded, length, width, accel, decel, gap)


def _bed(b: Fields) -> Bed:
    length = b.number("length_m", positive=True, hi=20.0, unit="m")
    width = b.number("width_m", positive=True, hi=8.0, unit="m")
    depth = b.number("depth_m", positive=True, hi=5.0, unit="m")
    floor = b.number("floor_height_m", positive=True, hi=8.0, unit="m")
    heaped = b.number("heaped_m3", None, positive=True, unit="m3")
    b.done()
    if heaped is None:
        heaped = Bed.heaped_2to1(length, width, depth)
    return Bed(length, width, depth, floor, heaped)


def _fleet(
    f: Fields, types: dict[str, TruckType], loaders: list[str], interval_s: float
) -> tuple[Truck, ...]:
    trucks: list[Truck] = []
    counters: dict[str, int] = {}
    for entry in f.children("fleet"):
        tt = types[entry.string("type", choices=sorted(types))]
        count = entry.integer("count", 1, lo=1, hi=500)
        prefix = entry.string("prefix", "t")
        home = entry.string("home", None, choices=loaders) if entry.has("home") else None
        entry.done()
        for _ in range(count):
            counters[prefix] = counters.get(prefix, 0) + 1
            k = len(trucks)
            trucks.append(
                Truck(
                    f"{prefix}{counters[prefix]}",
                    tt,
                    home or loaders[k % len(loaders)],
                    k * interval_s,
                )
            )
    if not trucks:
        raise f.fail("fleet", "the fleet has no trucks")
    _unique(f, "fleet", [t.id for t in trucks])
    return tuple(trucks)


# -- excavators ----------------------------------------------------------------------------------


def _excavator(e: Fields, ctx: _Ctx) -> Excavator:
    exc_id = e.string("id")
    machine = e.string("machine")
    try:
        model = get_machine(machine, ctx.machine_dirs)
    except MachineModelError as exc:
        raise SiteFileError(
            exc.message,
            file=e.file,
            field=e.path("machine"),
            line=e.line_of("machine"),
            valid=exc.valid,
        ) from None
    pose = _pose(e.child("pose"))
    which = e.one_of(["task", "tree"])
    ref = ctx.base / e.string(which)
    if not ref.is_file():
        raise e.fail(which, f"file not found: {ref}")
    task = _task(e, ref, machine) if which == "task" else None
    loading = _loading(e, ctx, exc_id, model, pose, task) if e.has("loading") else None
    if task is not None and task.dump.mode.value == "truck" and loading is None:
        raise e.fail(
            "loading",
            f"{exc_id}'s task dumps into trucks but has no loading: section",
            valid="a loading: section with stand and staging",
        )
    e.done()
    return Excavator(
        exc_id,
        machine,
        pose,
        str(ref) if task else None,
        str(ref) if which == "tree" else None,
        loading,
        model.bucket_heaped_m3,
        task,
        model,
    )


def _task(e: Fields, ref: Path, machine: str) -> Any:
    task = load_task(ref)
    if task.machine != machine:
        raise e.fail(
            "task",
            f"the task file is for machine '{task.machine}' but the site puts '{machine}' here",
            valid=f"machine: {task.machine}, or edit the task",
        )
    return task


def _loading(e: Fields, ctx: _Ctx, exc_id: str, model: Any, pose: Pose2D, task: Any) -> LoadingSpot:
    lf = e.child("loading")
    if task is not None and task.dump.mode.value != "truck":
        raise e.fail(
            "loading",
            f"{exc_id}'s task dumps in '{task.dump.mode.value}' mode; only "
            "truck dump mode loads trucks",
            valid="remove loading:, or set dump: {mode: truck} in the task file",
        )
    sf = lf.child("stand")
    stand = _stop(sf, ctx.roads, default_pose=_task_stand(task, pose))
    sf.done()
    gf = lf.child("staging")
    staging = _stop(gf, ctx.roads)
    gf.done()
    if staging.node == stand.node:
        raise lf.fail("staging", "the staging point must be a different road node from the stand")
    _check_reach(lf, exc_id, model, pose, stand, ctx.types)
    spot = lf.number("spot_time_s", 30.0, non_negative=True, hi=600.0, unit="s")
    first = lf.number("first_pass_delay_s", 0.0, non_negative=True, hi=600.0, unit="s")
    cycle = _pass_cycle(lf, ctx, exc_id)
    fill = _fill(lf)
    dumps = _dump_list(lf, ctx)
    material = lf.number("material_bank_m3", _task_volume(task), positive=True, unit="m3")
    lf.done()
    return LoadingSpot(stand, staging, spot, first, cycle, fill, dumps, material)


def _task_volume(task: Any) -> float | None:
    """Bank m3 in a task's zone between its top and target heights (a prism: an estimate)."""
    if task is None:
        return None
    return (
        task.zone.length_m * task.zone.width_m * max(task.top_height_m - task.target_height_m, 0.0)
    )


def _task_stand(task: Any, pose: Pose2D) -> Pose2D | None:
    if task is None or task.dump.truck_stand_base_m is None:
        return None
    x, y = task.dump.truck_stand_base_m
    return pose.compose(x, y, math.radians(task.dump.truck_heading_deg))


def _check_reach(
    lf: Fields, exc_id: str, model: Any, pose: Pose2D, stand: StopPoint, types: dict[str, TruckType]
) -> None:
    d = math.hypot(stand.pose.x - pose.x, stand.pose.y - pose.y)
    for tt in types.values():
        z = stand.ground_z_m + tt.bed.floor_height_m + tt.bed.depth_m + 0.5
        try:
            _, r_max = reach_interval(model, z)
        except DigsiteError:
            r_max = 0.0
        if d > r_max:
            raise lf.fail(
                "stand",
                f"the bed centre is {d:.1f} m from {exc_id}'s swing axis, "
                f"beyond the {model.name}'s reach of {r_max:.1f} m at "
                f"{z:.1f} m (above a {tt.name}'s rails)",
                valid=f"a stand within {r_max:.1f} m",
            )
        clear = model.tail_swing_radius_m + tt.bed.width_m / 2.0
        if d < clear:
            raise lf.fail(
                "stand",
                f"the bed centre is {d:.1f} m from {exc_id}'s swing axis: a "
                f"{tt.name} there is inside the tail swing",
                valid=f"a stand at least {clear:.1f} m away",
            )


def _pass_cycle(lf: Fields, ctx: _Ctx, exc_id: str) -> Distribution:
    raw = lf.raw("pass_cycle", 16.0)
    if isinstance(raw, dict) and "measured_from" in raw:
        return _measured(lf.child("pass_cycle"), ctx, exc_id)
    if isinstance(raw, dict):
        return parse_distribution(lf.child("pass_cycle"), min_value=1.0)
    return fixed(lf.number("pass_cycle", 16.0, positive=True, hi=600.0, unit="s"))


def _measured(f: Fields, ctx: _Ctx, exc_id: str) -> Distribution:
    """Fit a distribution to the pass cycle times an earlier run wrote to its passes CSV."""
    path = ctx.base / f.string("measured_from")
    kind = f.string("distribution", "lognormal", choices=[k.value for k in DistKind])
    source = f.string("excavator", exc_id)
    f.done()
    try:
        with path.open(newline="", encoding="utf-8") as fh:
            rows = list(csv.DictReader(fh))
    except OSError:
        raise f.fail(
            "measured_from",
            f"cannot read {path}",
            valid="a passes.csv written by digsite fleet simulate",
        ) from None
    if rows and not {"excavator", "cycle_s"} <= set(rows[0]):
        raise f.fail(
            "measured_from",
            f"{path} has no excavator and cycle_s columns",
            valid="a passes.csv written by digsite fleet simulate",
        )
    samples = [float(r["cycle_s"]) for r in rows if r["excavator"] == source and r["cycle_s"]]
    if len(samples) < 2:
        raise f.fail(
            "measured_from",
            f"{path} has {len(samples)} pass(es) of excavator "
            f"'{source}'; at least 2 are needed to fit",
            valid=None,
        )
    return fit(kind, samples, min_value=1.0)


def _fill(lf: Fields) -> Distribution:
    raw = lf.raw("bucket_fill", 0.9)
    if isinstance(raw, dict):
        dist = parse_distribution(lf.child("bucket_fill"), unit="", min_value=0.05)
    else:
        dist = fixed(lf.number("bucket_fill", 0.9, positive=True, hi=1.5))
    if dist.mean > 1.5:
        raise lf.fail(
            "bucket_fill",
            f"a fill of {dist.mean:g} of the heaped bucket is not physical",
            valid="0.05 to 1.5",
        )
    return dist


def _dump_list(lf: Fields, ctx: _Ctx) -> tuple[str, ...]:
    raw = lf.raw("dumps", list(ctx.dump_ids))
    if not isinstance(raw, list) or not raw or not all(isinstance(d, str) for d in raw):
        raise lf.fail(
            "dumps", "expected a non-empty list of dump ids", valid=", ".join(ctx.dump_ids)
        )
    for d in raw:
        if d not in ctx.dump_ids:
            raise lf.fail("dumps", f"unknown dump '{d}'", valid=", ".join(ctx.dump_ids))
    return tuple(raw)


# -- dumps, rules, faults ------------------------------------------------------------------------


def _dump(d: Fields, roads: Roads) -> DumpSite:
    dump_id = d.string("id")
    stop = _stop(d, roads)
    duration = parse_number_or_distribution(d, "duration_s", 60.0)
    capacity = d.integer("capacity", 1, lo=1, hi=100)
    d.done()
    return DumpSite(dump_id, stop, duration, capacity)


def _dispatch(f: Fields) -> DispatchRules:
    policy = f.string("policy", "least_truck_wait", choices=policy_names())
    band = f.vector("payload_band", 2, (0.95, 1.05), positive=True)
    if not band[0] <= 1.0 <= band[1] or band[1] > 1.5:
        raise f.fail(
            "payload_band",
            f"[{band[0]:g}, {band[1]:g}] must contain 1.0 (the rated payload)",
            valid="[low, high] fractions, e.g. [0.95, 1.05]",
        )
    f.done()
    return DispatchRules(policy, (band[0], band[1]))


def _haul(f: Fields) -> HaulTravel:
    model = HaulModel(f.string("model", "sumo", choices=[m.value for m in HaulModel]))
    if f.has("factor"):
        factor = parse_distribution(f.child("factor"), unit="", min_value=0.3)
    else:
        factor = fixed(1.0)
    f.done()
    return HaulTravel(model, factor)


def _sumo(f: Fields) -> SumoOptions:
    step = f.number("step_length_s", 1.0, positive=True, hi=1.0, unit="s")
    if abs(round(1.0 / step) * step - 1.0) > 1e-9:
        raise f.fail(
            "step_length_s",
            f"{step:g} s does not divide one second",
            valid="1.0, 0.5, 0.25, 0.2 or 0.1 (the executive tick)",
        )
    teleport = f.number("time_to_teleport_s", 300.0, non_negative=True, unit="s")
    jam = f.number("jam_threshold_s", 60.0, positive=True, unit="s")
    f.done()
    return SumoOptions(step, teleport, jam)


def _fault(
    x: Fields,
    excavators: tuple[Excavator, ...],
    trucks: tuple[Truck, ...],
    roads: Roads,
    shift_s: float,
) -> Fault:
    kind = FaultKind(x.string("type", choices=[k.value for k in FaultKind]))
    if kind is FaultKind.EXCAVATOR_BREAKDOWN:
        target = x.string("excavator", choices=[e.id for e in excavators if e.loading])
    elif kind is FaultKind.TRUCK_BREAKDOWN:
        target = x.string("truck", choices=[t.id for t in trucks])
    else:
        target = x.string("edge", choices=sorted(roads.edges))
    at = x.number("at_s", non_negative=True, unit="s")
    if at >= shift_s:
        raise x.fail(
            "at_s", f"{at:g} s is not within the {shift_s:g} s shift", valid=f"0 to {shift_s:g} s"
        )
    duration = x.number("duration_s", None, positive=True, unit="s")
    x.done()
    return Fault(kind, target, at, duration)


def _check_connected(f: Fields, site: Site) -> None:
    """Every leg a truck may drive must exist on the roads, or the site file is wrong."""
    roads = site.roads
    for exc in site.loaders:
        assert exc.loading is not None
        lo = exc.loading
        legs = [
            ("park", None, site.park.node, lo.staging, "staging"),
            (f"{exc.id}'s staging", lo.staging.edge, lo.staging.node, lo.stand, "stand"),
        ]
        for d in lo.dumps:
            dump = site.dump(d)
            legs.append((f"{exc.id}'s stand", lo.stand.edge, lo.stand.node, dump.stop, d))
        for dump in site.dumps:  # an empty truck may be sent from any dump to any loader
            legs.append((f"dump {dump.id}", dump.stop.edge, dump.stop.node, lo.staging, "staging"))
        for tt in sorted(site.truck_types):
            barred = roads.barred(tt)
            for what, edge, node, to, name in legs:
                if roads.leg(edge, node, to.edge, 10.0, blocked=barred) is None:
                    who = f" for a {tt} (barred from {', '.join(sorted(barred))})" if barred else ""
                    raise f.fail(
                        "roads",
                        f"no road from {what} (node {node}) to {exc.id}'s {name} "
                        f"(edge {to.edge}){who}",
                        valid="edges that connect them",
                    )


def load_site(path: str | Path, *, machine_dirs: tuple[str, ...] = ()) -> Site:
    """Read and validate a site file (task and tree paths relative to it)."""
    return load(Path(path), machine_dirs)
