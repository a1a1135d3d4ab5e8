"""A third-party package extends digsite through its entry points only (docs/extending.md).

The example plugin ``tests/plugins/digsite_square`` is installed for real with pip into a
temporary folder (never into the venv), so its ``*.dist-info/entry_points.txt`` is what
``importlib.metadata`` finds: in this process through ``sys.path``, in a fresh ``digsite``
process through ``PYTHONPATH``.
"""

from __future__ import annotations

import json
import os
import shutil
import subprocess
import sys
from collections.abc import Iterator
from importlib.metadata import distributions
from pathlib import Path

import numpy as np
import pytest

from base.geometry import Pose2D
from base.registry import Registry, load_entry_point
from executive.kinds import TASK_KINDS, load_task
from executive.kinds.check import check_task_kind
from executive.planner import plan_task
from fleet.dispatch import REGISTRY as DISPATCH_POLICIES
from fleet.simulate import simulate
from fleet.site_file import load_site
from skills.bmsp import BASE_MOVE_PLANNERS, plan_base_move
from skills.catalogue import MACHINE_DIRS, get_machine, load_catalogue
from skills.occupancy import occupancy_from_points

ROOT = Path(__file__).resolve().parents[1]
PLUGIN = ROOT / "tests" / "plugins" / "digsite_square"
REGISTRIES: dict[str, Registry] = {
    "digsite.task_kinds": TASK_KINDS,
    "digsite.base_move_planners": BASE_MOVE_PLANNERS,
    "digsite.machines": MACHINE_DIRS,
    "digsite.dispatch_policies": DISPATCH_POLICIES,
}
GROUPS_LOADED_HERE = set(REGISTRIES)  # digsite.nodes: checked in the fresh process below


@pytest.fixture(scope="module")
def site_dir(tmp_path_factory: pytest.TempPathFactory) -> Path:
    tmp = tmp_path_factory.mktemp("plugin")
    src = shutil.copytree(PLUGIN, tmp / "src")  # builds leave nothing in the source tree
    target = tmp / "site"
    subprocess.run(
        [
            sys.executable,
            "-m",
            "pip",
            "install",
            "--quiet",
            "--no-deps",
            "--no-build-isolation",
            "--target",
            str(target),
            str(src),
        ],
        check=True,
        capture_output=True,
    )
    return target


@pytest.fixture
def plugin(site_dir: Path, monkeypatch: pytest.MonkeyPatch) -> Iterator[Path]:
    """The plugin's entry points loaded into digsite's registries, removed afterwards."""
    for registry in REGISTRIES.values():
        registry.names()  # the installed plugins load first, without this one
    monkeypatch.syspath_prepend(str(site_dir))
    (dist,) = [d for d in distributions(path=[str(site_dir)]) if d.name == "digsite-square"]
    added: list[tuple[Registry, str]] = []
    for ep in dist.entry_points:
        if ep.group not in GROUPS_LOADED_HERE:
            continue
        registry = REGISTRIES[ep.group]
        before = set(registry.names())
        load_entry_point(ep, registry)
        added += [(registry, name) for name in set(registry.names()) - before]
    assert {name for _, name in added} == {
        "square_pile",
        "straight_line",
        "digsite_square",
        "least_backlog",
    }
    yield site_dir
    for registry, name in added:
        registry.unregister(name)


def test_plugin_task_kind_passes_the_conformance_check(plugin: Path) -> None:
    spec = TASK_KINDS.get("square_pile")
    assert check_task_kind(spec) == []
    task = load_task(spec.example)
    plan = plan_task(task, get_machine(task.machine))
    assert plan.task.requested_kind == "square_pile" and plan.subtasks


def test_plugin_machine_and_planner(plugin: Path) -> None:
    assert "square-320" in load_catalogue()
    model = get_machine("square-320")
    xs, ys = np.meshgrid(np.arange(-20.0, 20.0, 0.2), np.arange(-20.0, 20.0, 0.2))
    flat = np.column_stack([xs.ravel(), ys.ravel(), np.zeros(xs.size)])
    grid, _ = occupancy_from_points(flat, origin_xy=(-20.0, -20.0), size_m=40.0, ground_z=0.0)
    target = Pose2D(6.0, 0.0, 0.0)
    path = plan_base_move(
        Pose2D(0.0, 0.0, 0.0), target, grid, model, backend="straight_line", use_nominal=False
    )
    assert path.label.startswith("straight_line")
    end = path.poses[-1]
    assert Pose2D(float(end[0]), float(end[1]), float(end[2])).distance(target) < 1e-9


def test_plugin_dispatch_policy_runs_a_shift(plugin: Path) -> None:
    site = load_site(ROOT / "examples" / "site_four_loaders.yaml")
    r = simulate(site.with_changes(policy="least_backlog", shift_s=1800.0))
    assert r.kpis["policy"] == "least_backlog" and r.kpis["invariants"] == "ok"
    assert r.kpis["truck_cycles"] > 0


def test_a_fresh_digsite_process_finds_the_plugin(site_dir: Path, tmp_path: Path) -> None:
    env = {**os.environ, "PYTHONPATH": os.pathsep.join([str(site_dir), str(ROOT)])}

    def digsite(*args: str) -> str:
        proc = subprocess.run(
            [sys.executable, "-m", "app.cli", *args], capture_output=True, text=True, env=env
        )
        assert proc.returncode == 0, proc.stderr
        return proc.stdout

    names = [m["name"] for m in json.loads(digsite("machines", "--json"))]
    assert "square-320" in names
    plan = json.loads(digsite("plan", str(site_dir / "digsite_square" / "example.yaml"), "--json"))
    assert plan["task"]["requested_kind"] == "square_pile"
    palette = digsite("trees", "nodes-model")
    assert '<Condition ID="SquareIsClear">' in palette and 'name="tolerance_m"' in palette
    site = ROOT / "examples" / "site_four_loaders.yaml"
    out = digsite(
        "fleet",
        "simulate",
        str(site),
        "--policy",
        "least_backlog",
        "--hours",
        "0.25",
        "--out",
        str(tmp_path / "fleet"),
        "--json",
    )
    assert json.loads(out)["policy"] == "least_backlog"


def test_a_broken_plugin_names_itself(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    dist = tmp_path / "broken-0.1.dist-info"
    dist.mkdir()
    (dist / "METADATA").write_text("Metadata-Version: 2.1\nName: broken\nVersion: 0.1\n")
    (dist / "entry_points.txt").write_text("[digsite.test]\nbad = no_such_module:register\n")
    monkeypatch.syspath_prepend(str(tmp_path))
    registry: Registry[object] = Registry("thing", "digsite.test")
    with pytest.raises(Exception, match=r"bad = no_such_module:register.*ModuleNotFoundError"):
        registry.names()
