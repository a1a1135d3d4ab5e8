"""Fixtures for the fleet tests: small sites built from a dict, so each test can bend one field."""

from __future__ import annotations

import copy
from pathlib import Path
from typing import Any

import pytest
import yaml

REPO = Path(__file__).resolve().parents[2]
EXAMPLES = REPO / "examples"

TRUCK = {
    "name": "rigid-30t",
    "rated_payload_t": 30.0,
    "max_payload_t": 33.0,
    "bed": {"length_m": 5.5, "width_m": 3.2, "depth_m": 1.2, "floor_height_m": 2.0},
    "empty_speed_m_s": 11.0,
    "loaded_speed_m_s": 7.5,
    "length_m": 9.0,
    "width_m": 3.6,
    "accel_m_s2": 0.6,
    "decel_m_s2": 2.5,
}


def loading(stand: str, staging: str, edge: str) -> dict[str, Any]:
    return {
        "stand": {"node": stand},
        "staging": {"node": staging, "edge": edge},
        "spot_time_s": 20.0,
        "pass_cycle": {"distribution": "lognormal", "mean_s": 16.0, "std_s": 2.4, "min_s": 10.0},
        "bucket_fill": {
            "distribution": "normal",
            "mean": 0.9,
            "std": 0.05,
            "min": 0.7,
            "max": 1.05,
        },
    }


def base_site(
    *,
    loaders: int = 2,
    trucks: int = 4,
    policy: str = "least_truck_wait",
    haul: str = "distribution",
    shift_h: float = 0.5,
) -> dict[str, Any]:
    """Two truck-loading Cat 365s (tree files) 100 m apart, a 450 m haul to one dump."""
    excavators = [
        {
            "id": "exc2",
            "machine": "cat-365cl",
            "pose": {"xy_m": [0.0, 0.0], "heading_deg": 0.0},
            "tree": "tree.xml",
            "loading": loading("L2", "S2", "J-S2"),
        },
        {
            "id": "exc3",
            "machine": "cat-365cl",
            "pose": {"xy_m": [0.0, 100.0], "heading_deg": 0.0},
            "tree": "tree.xml",
            "loading": loading("L3", "S3", "K-S3"),
        },
    ][:loaders]
    nodes = {
        "L2": [0.0, -9.0],
        "S2": [-60.0, -9.0],
        "J": [-150.0, -9.0],
        "L3": [0.0, 91.0],
        "S3": [-60.0, 91.0],
        "K": [-150.0, 91.0],
        "P": [-150.0, -80.0],
        "A": [-600.0, 40.0],
        "D1": [-1000.0, 40.0],
    }
    edges = [
        ("S2", "L2"),
        ("J", "S2"),
        ("K", "S3"),
        ("S3", "L3"),
        ("J", "K"),
        ("P", "J"),
        ("J", "A"),
        ("K", "A"),
        ("A", "D1"),
    ]
    return {
        "name": "test site",
        "origin": {"latitude_deg": 47.0, "longitude_deg": 8.0},
        "seed": 3,
        "shift_h": shift_h,
        "soil": {"bank_density_t_m3": 1.8, "swell": 0.25},
        "excavators": excavators,
        "dumps": [{"id": "D1", "node": "D1", "duration_s": 45.0, "capacity": 1}],
        "roads": {
            "speed_limit_m_s": 11.0,
            "nodes": [{"id": k, "xy_m": v} for k, v in nodes.items()],
            "edges": [{"from": a, "to": b} for a, b in edges],
        },
        "truck_types": [copy.deepcopy(TRUCK)],
        "fleet": [{"type": "rigid-30t", "count": trucks}],
        "park": {"node": "P", "depart_interval_s": 15.0},
        "dispatch": {"policy": policy},
        "haul_travel": {"model": haul},
        "sumo": {"step_length_s": 1.0, "time_to_teleport_s": 120.0, "jam_threshold_s": 30.0},
    }


@pytest.fixture
def site_dir(tmp_path: Path) -> Path:
    (tmp_path / "tree.xml").write_text('<root BTCPP_format="4"/>\n', encoding="utf-8")
    return tmp_path


def write_site(d: Path, data: dict[str, Any], name: str = "site.yaml") -> Path:
    path = d / name
    path.write_text(yaml.safe_dump(data, sort_keys=False), encoding="utf-8")
    return path


@pytest.fixture
def make_site(site_dir: Path):  # type: ignore[no-untyped-def]
    """``make_site(data=None, **base_kw)`` -> a parsed ``Site`` written under a temp dir."""
    from fleet.site_file import load_site

    def make(data: dict[str, Any] | None = None, **kw: Any):  # type: ignore[no-untyped-def]
        return load_site(write_site(site_dir, data if data is not None else base_site(**kw)))

    return make
