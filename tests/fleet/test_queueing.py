"""The schedule fidelity against the exact finite-source queue (M/M/1//N).

One loader, N trucks, each truck loaded in one bucket pass (exponential pass cycle, no spotting
time) and a think time dominated by an exponential dump with a slot for every truck: the
closed queue of a machine-repair model. Its utilisation and throughput, from the realised mean
stand time S and mean time away T (haul + dump + return), are
``1 - P0`` and ``(1 - P0) / S`` with ``P0 = 1 / sum_k N!/(N-k)! (S/T)^k`` (fleet.rates). The
residual differences come from the few seconds of deterministic driving in S and T and from
sampling; 150 h runs keep both under 4 %.
"""

from __future__ import annotations

import copy
import itertools
from pathlib import Path

import pytest

from fleet.kpis import loader_time_s, loader_times
from fleet.rates import finite_source_p0
from fleet.schedule import CycleRecord, CycleStatus
from fleet.simulate import simulate
from fleet.site_file import load_site
from tests.fleet.conftest import TRUCK, base_site, write_site

SMALL_TRUCK = {
    **copy.deepcopy(TRUCK),
    "name": "small-5t",
    "rated_payload_t": 5.0,
    "max_payload_t": 5.5,
    "bed": {"length_m": 3.0, "width_m": 2.0, "depth_m": 0.6, "floor_height_m": 1.2},
    "length_m": 5.0,
    "width_m": 2.2,
}


def _site(tmp: Path, trucks: int, hours: float, pass_s: float, dump_s: float):  # type: ignore[no-untyped-def]
    data = base_site(loaders=1, trucks=trucks, shift_h=hours)
    lo = data["excavators"][0]["loading"]
    lo["spot_time_s"] = 0.0
    lo["pass_cycle"] = {"distribution": "exponential", "mean_s": pass_s}
    lo["bucket_fill"] = 0.9  # one 4 m3 bucket: 5.2 t, inside the 5 t truck's band
    data["truck_types"] = [SMALL_TRUCK]
    data["fleet"] = [{"type": "small-5t", "count": trucks}]
    data["dumps"][0].update(
        duration_s={"distribution": "exponential", "mean_s": dump_s}, capacity=trucks
    )
    (tmp / "tree.xml").write_text("<root/>\n", encoding="utf-8")
    return load_site(write_site(tmp, data))


@pytest.mark.parametrize(("trucks", "pass_s", "dump_s"), [(1, 60, 300), (3, 60, 300), (6, 45, 200)])
def test_schedule_fidelity_matches_the_finite_source_queue(
    tmp_path: Path, trucks: int, pass_s: float, dump_s: float
) -> None:
    site = _site(tmp_path, trucks, 150.0, pass_s, dump_s)
    r = simulate(site)
    done = [c for c in r.schedule.cycles if c.status is CycleStatus.COMPLETE and c.cycle > 1]
    assert all(c.passes == 1 for c in done)
    stand_s = sum(loader_time_s(c) for c in done) / len(done)
    away = _away_s(r.schedule.cycles)
    away_s = sum(away) / len(away)
    p0 = finite_source_p0(trucks, stand_s / away_s)
    lt = loader_times(r.schedule)["exc2"]
    busy = (lt["loading_s"] + lt["exchange_s"]) / (r.schedule.shift_s - lt["down_s"])
    throughput_per_h = len(done) / (r.schedule.shift_s / 3600.0)
    assert busy == pytest.approx(1.0 - p0, rel=0.04)
    assert throughput_per_h == pytest.approx(3600.0 * (1.0 - p0) / stand_s, rel=0.04)


def _away_s(cycles: tuple[CycleRecord, ...]) -> list[float]:
    """Per truck, each time from release to its next queue arrival (haul, dump, return)."""
    by: dict[str, list[CycleRecord]] = {}
    for c in cycles:
        by.setdefault(c.truck, []).append(c)
    out = []
    for rows in by.values():
        rows.sort(key=lambda c: c.cycle)
        for a, b in itertools.pairwise(rows):
            if a.load_end_s is not None and b.queue_arrival_s is not None:
                out.append(b.queue_arrival_s - a.load_end_s)
    return out
