"""Conformance over every bundled tree file: it validates, and it dry-runs to the end with
test leaves (a fake plan), including the recoveries: a stalled dig retries shallower, a
blocked base path replans, lost LiDAR pauses; exhausted recoveries fail with a clear reason.
"""

from __future__ import annotations

import pytest
from py_trees.common import Status

from tests.trees.helpers import DryWorld, dry_registry
from trees.conformance import dry_run
from trees.controls import PauseUnless
from trees.library import LIBRARY_DIR, library_files
from trees.xml import load_tree, validate_file

TASK_FILES = [
    "trench.xml",
    "pile.xml",
    "large_pile.xml",
    "pit.xml",
    "grade.xml",
    "backfill.xml",
    "truck_loading.xml",
]


def test_the_library_has_the_task_trees():
    assert {p.name for p in library_files()} == {*TASK_FILES, "common.xml"}


@pytest.mark.parametrize("path", library_files(), ids=lambda p: p.name)
def test_every_bundled_file_validates(path):
    loaded = validate_file(path)
    # The library still writes SetBlackboard in digsite's old form (output_key="{key}"), which
    # the loader accepts with a deprecation warning; the conf branch rewrites it in BT.CPP's
    # form. Any other warning fails.
    others = [w for t in loaded for w in t.warnings if "SetBlackboard output_key" not in w]
    assert loaded and others == []


def run(name: str, world: DryWorld, max_ticks: int = 5000):
    tree = load_tree(LIBRARY_DIR / name, dry_registry(world), namespace="/exc1/")
    result = dry_run(tree.root, max_ticks=max_ticks, on_tick=lambda i: setattr(world, "ticks", i))
    return tree, result


@pytest.mark.parametrize("name", TASK_FILES)
def test_every_task_tree_dry_runs_to_success(name):
    world = DryWorld()
    _, result = run(name, world)
    assert result.status == Status.SUCCESS, result.reason
    moves = [e for e in world.log if e.startswith("move")]
    assert moves == ["move rp0 hybrid_astar", "move rp1 hybrid_astar", "move rp2 hybrid_astar"]
    assert world.done_cycles == {"rp0/s0": 2, "rp0/s1": 2, "rp2/s0": 2}
    if name == "truck_loading.xml":
        assert "dump rp0/s0 into t1" in world.log


def test_a_stalled_dig_retries_shallower_and_the_next_cycle_starts_at_full_depth():
    world = DryWorld(stall_digs={"rp0/s1": 2})
    _, result = run("pile.xml", world)
    assert result.status == Status.SUCCESS, result.reason
    digs = [e for e in world.log if e.startswith(("dig rp0/s1", "stall rp0/s1"))]
    assert digs == [
        "stall rp0/s1 scale=1.00",
        "stall rp0/s1 scale=0.70",
        "dig rp0/s1 scale=0.49",
        "dig rp0/s1 scale=1.00",
    ]


def test_dig_recoveries_are_bounded_with_a_clear_reason():
    world = DryWorld(stall_digs={"rp2/s0": 99})
    _, result = run("trench.xml", world)
    assert result.status == Status.FAILURE
    assert result.reason == (
        "dig: failed 4 times (3 recoveries by 'ReduceDepth'): stall: "
        "bucket force over limit at rp2/s0"
    )
    assert world.log.count("stall rp2/s0 scale=1.00") == 1


def test_a_blocked_base_path_replans():
    world = DryWorld(blocked_moves={2})
    _, result = run("large_pile.xml", world)
    assert result.status == Status.SUCCESS, result.reason
    i = world.log.index("replan rp2")
    assert world.log[i + 1] == "move rp2 hybrid_astar"


def test_lost_lidar_pauses_the_work_until_it_is_back():
    baseline = DryWorld()
    _, ok = run("trench.xml", baseline)
    world = DryWorld(lidar_down_ticks=(12, 40))
    tree, result = run("trench.xml", world)
    assert result.status == Status.SUCCESS, result.reason
    assert result.ticks == ok.ticks + 28  # paused, not restarted: same work, 28 ticks later
    assert world.log == baseline.log
    (pause,) = [n for n in tree.root.iterate() if isinstance(n, PauseUnless)]
    assert pause.pauses == 1


def test_lidar_lost_for_too_long_fails_with_the_reason():
    world = DryWorld(lidar_down_ticks=(12, 10**6))
    _, result = run("trench.xml", world)
    assert result.status == Status.FAILURE
    assert result.reason.startswith(
        "pause while localisation or LiDAR is lost: paused 120.0 s "
        "waiting for 'LidarAlive' (max_pause_msec=120000): "
        "LiDAR silent"
    )
    assert result.time_s == pytest.approx(1.2 + 120.0)
