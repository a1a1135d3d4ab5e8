"""Fleet studies: the study file, resume from Parquet, and the same rows serially and on a real
dask.distributed LocalCluster of two worker processes."""

from __future__ import annotations

import math
from pathlib import Path

import pytest

from base.errors import SiteFileError
from fleet.site_file import load_site
from fleet.study import load_study, mean_ci, run_study, summarise, vary

EXAMPLES = Path(__file__).resolve().parents[2] / "examples"


def _study(tmp: Path, body: str) -> Path:
    tmp.mkdir(parents=True, exist_ok=True)
    p = tmp / "study.yaml"
    p.write_text(
        f"site: {EXAMPLES / 'site_four_loaders.yaml'}\nout: {tmp / 'rows.parquet'}\n{body}"
    )
    return p


SMALL = """hours: 0.5
factors:
  trucks: [6, 10]
  policy: [least_truck_wait, lookahead]
  seed: {from: 3, count: 2}
"""


def test_serial_and_two_local_workers_give_the_same_rows(tmp_path: Path) -> None:
    pytest.importorskip("dask.distributed")
    serial = run_study(load_study(_study(tmp_path / "a", SMALL)), workers=0)
    dask = run_study(load_study(_study(tmp_path / "b", SMALL)), workers=2)
    assert serial.ran == dask.ran == 8

    def strip(rows: tuple[dict, ...]) -> list[dict]:
        def same(v: object) -> object:  # NaN (material never ran out) equals itself here
            return None if isinstance(v, float) and math.isnan(v) else v

        return sorted(
            ({k: same(v) for k, v in r.items() if k != "wall_s"} for r in rows),
            key=lambda r: str(r["key"]),
        )

    assert strip(serial.rows) == strip(dask.rows)
    assert len({r["production_t_per_h"] for r in serial.rows}) > 1


def test_a_study_resumes_and_extends(tmp_path: Path) -> None:
    first = run_study(load_study(_study(tmp_path, SMALL)), workers=0)
    again = run_study(load_study(_study(tmp_path, SMALL)), workers=0)
    assert (first.ran, again.ran, again.skipped) == (8, 0, 8)
    more = SMALL.replace("count: 2", "count: 3")
    extended = run_study(load_study(_study(tmp_path, more)), workers=0)
    assert (extended.ran, extended.skipped, len(extended.rows)) == (4, 8, 12)
    lines = summarise(extended.rows)
    assert len(lines) == 4 and all(line["runs"] == 3 for line in lines)


def test_factors_change_the_site(tmp_path: Path) -> None:
    site = load_site(EXAMPLES / "site_four_loaders.yaml")
    f = {
        "trucks": 7,
        "policy": "sptf",
        "pass_cycle_scale": 1.5,
        "speed_scale": 0.5,
        "faults": False,
        "seed": 9,
    }
    v = vary(site, f, 2.0)
    assert (len(v.trucks), v.dispatch.policy, v.seed, v.faults, v.shift_s) == (
        7,
        "sptf",
        9,
        (),
        7200.0,
    )
    e0, v0 = site.loaders[0].loading, v.loaders[0].loading
    assert v0.pass_cycle.mean == pytest.approx(1.5 * e0.pass_cycle.mean)
    edge = next(iter(site.roads.edges))
    assert v.roads.edges[edge].speed_limit_m_s == pytest.approx(
        0.5 * site.roads.edges[edge].speed_limit_m_s
    )


def test_bad_study_files_name_the_field(tmp_path: Path) -> None:
    with pytest.raises(SiteFileError, match="unknown dispatch policy"):
        load_study(_study(tmp_path, "factors:\n  policy: [lookahed]\n"))
    with pytest.raises(SiteFileError, match="trucks"):
        load_study(_study(tmp_path, "factors:\n  trucks: [0]\n"))


def test_mean_ci_is_a_student_t_interval() -> None:
    m, h, n = mean_ci([1.0, 2.0, 3.0, 4.0])
    assert (m, n) == (2.5, 4)
    assert h == pytest.approx(3.182446 * 1.2909944 / 2.0, rel=1e-5)


def test_a_scheduler_address_runs_there(tmp_path: Path) -> None:
    distributed = pytest.importorskip("dask.distributed")
    one = SMALL.replace("trucks: [6, 10]", "trucks: [6]").replace("count: 2", "count: 1")
    serial = run_study(load_study(_study(tmp_path / "a", one)), workers=0)
    with distributed.LocalCluster(
        n_workers=1, threads_per_worker=1, processes=True, dashboard_address=None
    ) as cluster:
        remote = run_study(
            load_study(_study(tmp_path / "b", one)), scheduler=cluster.scheduler_address
        )

    def figures(rows: tuple[dict, ...]) -> list[tuple[str, float]]:
        return sorted((r["key"], r["production_t_per_h"]) for r in rows)

    assert figures(serial.rows) == figures(remote.rows)
    assert len(serial.rows) == 2
