"""``digsite fleet simulate|sweep|study`` through the real CLI entry point."""

from __future__ import annotations

import json
import re
import subprocess
import sys
from pathlib import Path

import pytest

from app.cli import main
from tests.fleet.conftest import EXAMPLES, REPO, base_site, write_site

KEYS = {
    "production_m3_per_h",
    "production_t_per_h",
    "truck_cycles",
    "mean_passes",
    "truck_queue_s_mean",
    "truck_queue_s_p95",
    "excavator_utilisation",
    "excavator_hang_s",
    "match_factor",
}


def test_simulate_json_prints_only_the_kpis(tmp_path: Path) -> None:
    # a subprocess, so stdout is the real file descriptor SUMO and HiGHS could write to
    out = tmp_path / "run"
    proc = subprocess.run(
        [
            sys.executable,
            "-m",
            "app.cli",
            "fleet",
            "simulate",
            str(EXAMPLES / "site_default.yaml"),
            "--hours",
            "0.25",
            "--policy",
            "lp_guided",
            "--seed",
            "11",
            "--out",
            str(out),
            "--json",
        ],
        capture_output=True,
        text=True,
        check=False,
        cwd=REPO,
    )
    assert proc.returncode == 0, proc.stderr
    kpis = json.loads(proc.stdout)
    assert set(kpis) >= KEYS
    assert kpis["policy"] == "lp_guided" and kpis["seed"] == 11 and kpis["shift_h"] == 0.25
    assert set(kpis["excavator_utilisation"]) == {"exc2"}
    assert kpis["invariants"] == "ok"
    for name in (
        "schedule.csv",
        "kpis.json",
        "gantt.png",
        "passes.csv",
        "events.csv",
        "site.sumocfg",
        "report.md",
    ):
        assert (out / name).is_file(), name
    header = (out / "schedule.csv").read_text().splitlines()[0].split(",")
    for col in (
        "queue_arrival_s",
        "spot_start_s",
        "load_start_s",
        "load_end_s",
        "passes",
        "payload_t",
        "haul_start_s",
        "haul_end_s",
        "dump_start_s",
        "dump_end_s",
        "return_start_s",
        "return_end_s",
    ):
        assert col in header


def test_simulate_table_and_overrides(
    tmp_path: Path, site_dir: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    site = write_site(site_dir, base_site())
    code = main(
        [
            "fleet",
            "simulate",
            str(site),
            "--travel",
            "distribution",
            "--trucks",
            "3",
            "--out",
            str(tmp_path / "o"),
        ]
    )
    assert code == 0
    text = capsys.readouterr().out
    assert "production_t_per_h" in text and "wrote gantt" in text
    kpis = json.loads((tmp_path / "o" / "kpis.json").read_text())
    assert kpis["trucks"] == 3


@pytest.mark.parametrize(
    ("argv", "code", "message"),
    [
        (["--mode", "full"], 2, "has a tree file but no task"),
        (["--policy", "least_hanq"], 2, "did you mean 'least_hang'"),
        (["--hours", "0"], 2, "--hours 0 is not a shift length"),
        (["--trucks", "0"], 2, "--trucks 0 is not a fleet size"),
    ],
)
def test_simulate_errors_are_one_line(
    site_dir: Path,
    tmp_path: Path,
    capsys: pytest.CaptureFixture[str],
    argv: list[str],
    code: int,
    message: str,
) -> None:
    site = write_site(site_dir, base_site())
    assert main(["fleet", "simulate", str(site), "--out", str(tmp_path), *argv]) == code
    err = capsys.readouterr().err
    assert message in err and "Traceback" not in err and err.count("\n") == 1


def test_bad_site_file_exits_2_naming_file_and_line(
    site_dir: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    data = base_site()
    data["dumps"][0]["capacty"] = 2
    site = write_site(site_dir, data)
    assert main(["fleet", "simulate", str(site)]) == 2
    err = capsys.readouterr().err
    assert re.search(
        rf"{re.escape(str(site))}:\d+: dumps\[0\].capacty: unknown field "
        r"'capacty'; did you mean 'capacity'\?",
        err,
    )


def test_sweep_marks_the_knee(
    site_dir: Path, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    site = write_site(site_dir, base_site(shift_h=0.5))
    code = main(
        [
            "fleet",
            "sweep",
            str(site),
            "--trucks",
            "1..9..2",
            "--travel",
            "distribution",
            "--workers",
            "0",
            "--out",
            str(tmp_path),
            "--json",
        ]
    )
    assert code == 0
    result = json.loads(capsys.readouterr().out)
    trucks = [p["trucks"] for p in result["points"]]
    assert trucks == [1, 3, 5, 7, 9]
    prod = [p["production_t_per_h"] for p in result["points"]]
    assert prod[1] > prod[0]  # more trucks, more production at first
    assert result["knee_trucks"] in trucks[1:-1]
    assert all(p["invariants"] == "ok" for p in result["points"])
    png = (tmp_path / "sweep.png").read_bytes()
    assert png[:4] == b"\x89PNG" and (tmp_path / "sweep.csv").is_file()


def test_sweep_says_when_the_material_ran_out(
    site_dir: Path, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    data = base_site(shift_h=1.0)
    for e in data["excavators"]:
        e["loading"]["material_bank_m3"] = 150.0
    site = write_site(site_dir, data)
    args = ["fleet", "sweep", str(site), "--trucks", "1,8", "--workers", "0"]
    assert main([*args, "--out", str(tmp_path), "--json"]) == 0
    result = json.loads(capsys.readouterr().out)
    few, many = result["points"]
    assert few["material_out_s"] is None and many["material_out_s"] < 3600.0
    assert "the material ran out within the shift from 8 trucks" in result["material_note"]
    assert main([*args, "--out", str(tmp_path)]) == 0
    assert "material ran out" in capsys.readouterr().out


def test_study_writes_rows_summary_and_plot(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    study = tmp_path / "study.yaml"
    study.write_text(
        f"site: {EXAMPLES / 'site_four_loaders.yaml'}\nhours: 0.25\n"
        "factors: {trucks: [4, 8, 12], policy: [sptf], seed: [1, 2]}\n",
        encoding="utf-8",
    )
    out = tmp_path / "report"
    assert main(["fleet", "study", str(study), "--workers", "0", "--out", str(out), "--json"]) == 0
    doc = json.loads(capsys.readouterr().out)
    assert doc["runs"] == 6 and doc["ran_now"] == 6
    assert [s["trucks"] for s in doc["summary"]] == [4, 8, 12]
    assert (tmp_path / "study.parquet").is_file()
    assert (out / "production.png").read_bytes()[:4] == b"\x89PNG"
    bad = tmp_path / "bad.yaml"
    bad.write_text(f"site: {EXAMPLES / 'site_four_loaders.yaml'}\nfactors: {{trucks: [0]}}\n")
    assert main(["fleet", "study", str(bad), "--workers", "0"]) == 2
    assert "factors.trucks" in capsys.readouterr().err
