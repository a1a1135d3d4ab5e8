"""Fleet studies: many schedule-fidelity runs of one site over a grid or a sample of factors.

A study file (``digsite fleet study STUDY.yaml``, fields in docs/fleet.md) names a site and the
factors to vary: fleet size, dispatch policy, a scale on every pass-cycle distribution, a scale
on every road's speed limit, faults on or off, and seeds. Each combination is one run; the runs
go to ``dask.distributed`` (a ``LocalCluster`` of worker processes by default, or the scheduler
a user already runs), each worker loads the site once. Every result is one row of a Parquet
file (pyarrow) keyed by the site's digest and the run's factors, so a study resumes where it
stopped and extends when factors are added: rows already there are not run again.

A run depends only on its factors (each truck, loader and dump has its own random stream from
the seed), so the same factors give the same row serially, on local workers or on a remote
scheduler. ``summarise`` gives each figure's mean and 95 % interval (Student t) per combination
of the factors other than the seed; ``plot_study`` draws production against fleet size, one line
per policy, with the Kneedle knee.
"""

from __future__ import annotations

import functools
import hashlib
import itertools
import json
import math
import time
from collections.abc import Iterable, Mapping, Sequence
from dataclasses import dataclass, replace
from pathlib import Path
from typing import Any

import numpy as np
from scipy import stats

from base.errors import SiteFileError
from base.validation import Fields, read_yaml
from fleet.dispatch import policy_names
from fleet.parallel import run_tasks
from fleet.roads import Roads
from fleet.simulate import simulate
from fleet.site_file import load_site
from fleet.site_model import Site
from fleet.sweep import find_knee, parse_range

FACTORS = ("trucks", "policy", "pass_cycle_scale", "speed_scale", "faults", "seed")
FIGURES = (
    "production_t_per_h",
    "production_t_per_truck_h",
    "truck_queue_s_mean",
    "excavator_utilisation_mean",
    "match_factor",
    "truck_cycles",
)


@dataclass(frozen=True)
class Study:
    name: str
    site_file: str
    hours: float
    runs: tuple[dict[str, Any], ...]  # one dict of factor values per run
    out: str  # the Parquet file


# -- the study file ------------------------------------------------------------------------------


def load_study(path: str | Path) -> Study:
    """Read and check a study file; every factor list is non-empty and of the right type."""
    p = Path(path)
    f = Fields(read_yaml(p, SiteFileError), file=p, error=SiteFileError)
    site_ref = p.resolve().parent / f.string("site")
    if not site_ref.is_file():
        raise f.fail("site", f"file not found: {site_ref}")
    name = f.string("name", p.stem)
    hours = f.number("hours", 8.0, positive=True, hi=10_000.0, unit="h")
    design = f.string("design", "grid", choices=["grid", "sample"])
    ff = f.child("factors")
    site = load_site(site_ref)
    levels: dict[str, list[Any]] = {
        "trucks": _ints(ff, "trucks", [len(site.trucks)], 1, 500),
        "policy": _policies(ff, site.dispatch.policy),
        "pass_cycle_scale": _floats(ff, "pass_cycle_scale", [1.0], 0.2, 5.0),
        "speed_scale": _floats(ff, "speed_scale", [1.0], 0.2, 5.0),
        "faults": _bools(ff, "faults", [True]),
        "seed": _seeds(ff),
    }
    ff.done()
    if design == "grid":
        runs = [dict(zip(FACTORS, combo, strict=True)) for combo in _grid(levels)]
    else:
        runs = _sample(levels, f.integer("samples", 100, lo=1, hi=1_000_000), f)
    out = str(p.resolve().parent / f.string("out", f"{p.stem}.parquet"))
    f.done()
    return Study(name, str(site_ref), hours, tuple(runs), out)


def _grid(levels: Mapping[str, list[Any]]) -> Iterable[tuple[Any, ...]]:
    return itertools.product(*(levels[k] for k in FACTORS))


def _sample(levels: Mapping[str, list[Any]], n: int, f: Fields) -> list[dict[str, Any]]:
    """``n`` runs, each factor drawn uniformly from its levels (seeded by ``sample_seed``)."""
    rng = np.random.default_rng(f.integer("sample_seed", 0, lo=0))
    runs = []
    for _ in range(n):
        runs.append({k: levels[k][int(rng.integers(len(levels[k])))] for k in FACTORS})
    return runs


def _list(ff: Fields, key: str, default: list[Any]) -> list[Any]:
    raw = ff.raw(key, default)
    items = raw if isinstance(raw, list) else [raw]
    if not items:
        raise ff.fail(key, "an empty list of levels", valid="at least one value")
    return items


def _ints(ff: Fields, key: str, default: list[int], lo: int, hi: int) -> list[int]:
    raw = ff.raw(key, default)
    if isinstance(raw, str):
        return parse_range(raw)
    items = _list(ff, key, default)
    if not all(isinstance(v, int) and not isinstance(v, bool) and lo <= v <= hi for v in items):
        raise ff.fail(key, f"{items!r} are not all whole numbers", valid=f"{lo} to {hi}")
    return items


def _floats(ff: Fields, key: str, default: list[float], lo: float, hi: float) -> list[float]:
    items = _list(ff, key, default)
    ok = all(isinstance(v, int | float) and not isinstance(v, bool) for v in items)
    if not ok or not all(lo <= float(v) <= hi for v in items):
        raise ff.fail(key, f"{items!r} are not all scale factors", valid=f"{lo:g} to {hi:g}")
    return [float(v) for v in items]


def _bools(ff: Fields, key: str, default: list[bool]) -> list[bool]:
    items = _list(ff, key, default)
    if not all(isinstance(v, bool) for v in items):
        raise ff.fail(key, f"{items!r} are not all true/false", valid="true, false")
    return items


def _policies(ff: Fields, default: str) -> list[str]:
    items = _list(ff, "policy", [default])
    names = policy_names()
    for v in items:
        if v not in names:
            raise ff.fail("policy", f"unknown dispatch policy {v!r}", valid=", ".join(names))
    return items


def _seeds(ff: Fields) -> list[int]:
    raw = ff.raw("seed", [0])
    if isinstance(raw, dict):
        sf = ff.child("seed")
        first = sf.integer("from", 0, lo=0, hi=2**32 - 1)
        count = sf.integer("count", lo=1, hi=1_000_000)
        sf.done()
        return list(range(first, first + count))
    return _ints(ff, "seed", [0], 0, 2**32 - 1)


# -- one run -------------------------------------------------------------------------------------


def site_digest(path: str | Path) -> str:
    """A short hash of the site file's bytes: rows of another version of the site never mix."""
    return hashlib.sha256(Path(path).read_bytes()).hexdigest()[:16]


def run_key(digest: str, hours: float, factors: Mapping[str, Any]) -> str:
    text = json.dumps({"site": digest, "hours": hours, **factors}, sort_keys=True)
    return hashlib.sha256(text.encode()).hexdigest()[:20]


def vary(site: Site, factors: Mapping[str, Any], hours: float) -> Site:
    """The site with one run's factors applied."""
    out = site.with_changes(
        shift_s=hours * 3600.0, policy=str(factors["policy"]), seed=int(factors["seed"])
    )
    out = out.with_fleet_size(int(factors["trucks"]))
    if not factors["faults"]:
        out = replace(out, faults=())
    scale = float(factors["pass_cycle_scale"])
    if scale != 1.0:
        excs = tuple(
            replace(e, loading=replace(e.loading, pass_cycle=e.loading.pass_cycle.scaled(scale)))
            if e.loading is not None
            else e
            for e in out.excavators
        )
        out = replace(out, excavators=excs)
    speed = float(factors["speed_scale"])
    if speed != 1.0:
        edges = [
            replace(e, speed_limit_m_s=e.speed_limit_m_s * speed) for e in out.roads.edges.values()
        ]
        out = replace(out, roads=Roads.build(out.roads.nodes.values(), edges))
    return out


@functools.lru_cache(maxsize=8)
def site_from_file(path: str) -> Site:
    """The site of a file, parsed once per process (a Dask worker runs many of its runs)."""
    return load_site(path)


def run_one(site_file: str, digest: str, hours: float, factors: dict[str, Any]) -> dict[str, Any]:
    """One run of the study: its factors, its figures, the site's digest and its key."""
    site = vary(site_from_file(site_file), factors, hours)
    t0 = time.perf_counter()
    r = simulate(site)
    wall = time.perf_counter() - t0
    k = r.kpis
    util = list(k["excavator_utilisation"].values())
    out_at = k["excavator_finished_at_s"]
    return {
        "key": run_key(digest, hours, factors),
        "site_digest": digest,
        "hours": hours,
        **factors,
        "production_t_per_h": k["production_t_per_h"],
        "production_t_per_truck_h": k["production_t_per_truck_h"],
        "truck_queue_s_mean": _nan(k["truck_queue_s_mean"]),
        "excavator_utilisation_mean": float(np.mean(util)) if util else math.nan,
        "match_factor": _nan(k["match_factor"]),
        "truck_cycles": int(k["truck_cycles"]),
        "material_out_s": max(out_at.values()) if len(out_at) == len(util) and util else math.nan,
        "invariants": k["invariants"],
        "wall_s": wall,
    }


def _nan(v: float | None) -> float:
    return math.nan if v is None else float(v)


# -- many runs -----------------------------------------------------------------------------------


def read_rows(path: str | Path) -> list[dict[str, Any]]:
    p = Path(path)
    if not p.is_file():
        return []
    import pyarrow.parquet as pq

    return pq.read_table(p).to_pylist()


def write_rows(path: str | Path, rows: Sequence[dict[str, Any]]) -> None:
    import pyarrow as pa
    import pyarrow.parquet as pq

    p = Path(path)
    p.parent.mkdir(parents=True, exist_ok=True)
    tmp = p.with_suffix(p.suffix + ".tmp")
    pq.write_table(pa.Table.from_pylist(list(rows)), tmp)
    tmp.replace(p)  # a crash mid-write leaves the previous file whole


@dataclass(frozen=True)
class StudyRun:
    rows: tuple[dict[str, Any], ...]  # every row of the study (old and new)
    ran: int  # runs done now
    skipped: int  # runs already in the file
    wall_s: float


def run_study(
    study: Study,
    *,
    workers: int = 2,
    scheduler: str | None = None,
    checkpoint_every: int = 50,
) -> StudyRun:
    """Run the study's runs that its Parquet file does not hold yet; rewrite the file as rows
    come in (every ``checkpoint_every``) so an interrupted study resumes."""
    digest = site_digest(study.site_file)
    old = [r for r in read_rows(study.out) if r.get("site_digest") == digest]
    others = [r for r in read_rows(study.out) if r.get("site_digest") != digest]
    have = {r["key"] for r in old}
    todo = []
    for factors in study.runs:
        key = run_key(digest, study.hours, factors)
        if key not in have:
            have.add(key)
            todo.append((study.site_file, digest, study.hours, dict(factors)))
    new: list[dict[str, Any]] = []

    def keep(row: dict[str, Any]) -> None:
        new.append(row)
        if len(new) % checkpoint_every == 0:
            write_rows(study.out, others + old + new)

    t0 = time.perf_counter()
    run_tasks(run_one, todo, workers=workers, scheduler=scheduler, on_row=keep)
    wall = time.perf_counter() - t0
    rows = others + old + sorted(new, key=lambda r: r["key"])
    write_rows(study.out, rows)
    mine = tuple(r for r in rows if r.get("site_digest") == digest)
    return StudyRun(mine, len(todo), len(study.runs) - len(todo), wall)


# -- the report ----------------------------------------------------------------------------------


def t95(n: int) -> float:
    """Two-sided 95 % Student t quantile with ``n - 1`` degrees of freedom."""
    return float(stats.t.ppf(0.975, n - 1)) if n > 1 else math.nan


def mean_ci(values: Sequence[float]) -> tuple[float, float, int]:
    """Mean and the half-width of its 95 % interval (NaN values dropped)."""
    v = np.asarray([x for x in values if not math.isnan(x)], dtype=float)
    if v.size == 0:
        return math.nan, math.nan, 0
    half = t95(v.size) * float(v.std(ddof=1)) / math.sqrt(v.size) if v.size > 1 else math.nan
    return float(v.mean()), half, int(v.size)


def summarise(
    rows: Sequence[dict[str, Any]], figures: Sequence[str] = FIGURES
) -> list[dict[str, Any]]:
    """One line per combination of the factors other than the seed: mean and 95 % half-width
    of each figure, the number of seeds, and the earliest time the material ran out."""
    groups: dict[tuple[Any, ...], list[dict[str, Any]]] = {}
    keys = [k for k in FACTORS if k != "seed"]
    for r in rows:
        groups.setdefault(tuple(r[k] for k in keys), []).append(r)
    out = []
    for combo in sorted(groups):
        rs = groups[combo]
        line: dict[str, Any] = dict(zip(keys, combo, strict=True))
        line["runs"] = len(rs)
        for fig in figures:
            m, h, _ = mean_ci([float(r[fig]) for r in rs])
            line[fig] = m
            line[f"{fig}_ci95"] = h
        outs = [r["material_out_s"] for r in rs if not math.isnan(r["material_out_s"])]
        line["material_out_runs"] = len(outs)
        line["material_out_s_min"] = min(outs) if outs else math.nan
        out.append(line)
    return out


def knees(summary: Sequence[dict[str, Any]]) -> dict[str, int | None]:
    """The Kneedle knee of mean production against fleet size, per policy (other factors at
    their first level)."""
    out: dict[str, int | None] = {}
    for policy, pts in _curves(summary).items():
        k = find_knee([p[0] for p in pts], [p[1] for p in pts])
        out[policy] = pts[k][0] if k is not None else None
    return out


def _curves(summary: Sequence[dict[str, Any]]) -> dict[str, list[tuple[int, float, float]]]:
    if not summary:
        return {}
    first = summary[0]
    base = {k: first[k] for k in ("pass_cycle_scale", "speed_scale", "faults")}
    curves: dict[str, list[tuple[int, float, float]]] = {}
    for s in summary:
        if all(s[k] == v for k, v in base.items()):
            curves.setdefault(s["policy"], []).append(
                (int(s["trucks"]), s["production_t_per_h"], s["production_t_per_h_ci95"])
            )
    return {p: sorted(v) for p, v in curves.items()}


def plot_study(summary: Sequence[dict[str, Any]], path: str | Path, *, title: str = "") -> Path:
    """Production against fleet size with 95 % bands, one line per policy, knees starred."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(9, 5))
    kn = knees(summary)
    for policy, pts in _curves(summary).items():
        n = [p[0] for p in pts]
        m = np.array([p[1] for p in pts])
        h = np.nan_to_num(np.array([p[2] for p in pts]))
        (line,) = ax.plot(n, m, "o-", label=policy)
        ax.fill_between(n, m - h, m + h, color=line.get_color(), alpha=0.2)
        if kn.get(policy) is not None:
            k = n.index(kn[policy])  # type: ignore[arg-type]
            ax.plot([n[k]], [m[k]], "*", color=line.get_color(), markersize=15)
    ax.set_xlabel("trucks")
    ax.set_ylabel("production [t/h], mean and 95 % interval")
    ax.set_title(title + "  (* knee, Kneedle)")
    ax.grid(alpha=0.3)
    ax.legend()
    fig.tight_layout()
    out = Path(path)
    fig.savefig(out, dpi=110)
    plt.close(fig)
    return out
