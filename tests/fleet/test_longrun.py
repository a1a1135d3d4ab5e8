"""Long runs stream their records: the same figures as the in-memory schedule, flat memory."""

from __future__ import annotations

import csv
from pathlib import Path

import pytest

from fleet.simulate import simulate, simulate_streamed
from fleet.site_file import load_site

EXAMPLES = Path(__file__).resolve().parents[2] / "examples"
SAME = (
    "production_t_per_h",
    "production_m3_per_h",
    "delivered_t",
    "truck_cycles",
    "mean_passes",
    "mean_payload_t",
    "truck_queue_s_mean",
    "truck_queue_s_p95",
    "dump_queue_s_mean",
    "mean_truck_cycle_s",
    "mean_loader_time_s",
    "match_factor",
)


def test_streamed_figures_equal_the_schedules(tmp_path: Path) -> None:
    site = load_site(EXAMPLES / "site_four_loaders.yaml").with_changes(shift_s=3 * 3600.0)
    kept = simulate(site).kpis
    streamed = simulate_streamed(site, out=tmp_path).kpis
    for key in SAME:
        if key == "truck_queue_s_p95":  # nearest rank on 1 s bins, not numpy's interpolation
            assert streamed[key] == pytest.approx(kept[key], rel=0.1)
        else:
            assert streamed[key] == pytest.approx(kept[key], rel=1e-9), key
    for key in ("excavator_utilisation", "excavator_hang_s", "excavator_down_s", "events"):
        assert streamed[key] == pytest.approx(kept[key], rel=1e-6), key
    with (tmp_path / "schedule.csv").open() as fh:
        rows = list(csv.DictReader(fh))
    assert len([r for r in rows if r["status"] == "complete"]) <= kept["truck_cycles"]
    assert len(rows) > 0.9 * kept["truck_cycles"]


def test_past_a_week_the_run_streams() -> None:
    site = load_site(EXAMPLES / "site_default.yaml").with_changes(shift_s=170 * 3600.0)
    r = simulate(site)
    assert r.kpis["records"].startswith("streamed")
    assert r.schedule.passes == () and r.schedule.events == ()
