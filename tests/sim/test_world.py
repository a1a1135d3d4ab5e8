"""World: determinism, checkpoints, scenario identity, bad input, the dig-dump picture."""

from __future__ import annotations

import numpy as np
import pytest

from base.errors import SimulationError
from base.geometry import Pose2D
from sim.checkpoint import load, restore_into, save
from sim.render import render_world
from sim.scripted import cycle_trajectory, demo_world, run_cycle
from sim.truck import TruckSpec
from sim.world import SoilParams, World
from skills.machine_port import HandleStatus


def scripted_run(seed: int) -> tuple[str, World]:
    w, m, t = demo_world(seed=seed)
    for sw in (0.0, 0.3):
        h = run_cycle(w, m, t, swing_rad=sw, depth_m=0.5)
        assert h.status is HandleStatus.SUCCEEDED, h.reason
    return w.terrain.digest(), w


def test_same_scenario_and_seed_give_bit_identical_terrain() -> None:
    a, wa = scripted_run(11)
    b, wb = scripted_run(11)
    assert a == b
    assert wa.trucks["t1"].load.tobytes() == wb.trucks["t1"].load.tobytes()
    c, _ = scripted_run(12)  # the encoders' noise reaches the valves: seeds differ
    assert c != a


def test_checkpoint_mid_trajectory_restores_bit_exactly(tmp_path) -> None:
    w, m, t = demo_world(seed=5)
    h = m.start_joint_trajectory(cycle_trajectory(w, m, t, depth_m=0.5))
    w.advance(7.3)  # in the middle of the drag
    assert h.status is HandleStatus.RUNNING and m.bucket_m3 > 0
    assert len(m.observe().cloud.points_map) > 0  # a scan in the cache travels too
    path = save(w, tmp_path / "mid.npz")
    w.advance(12.0)
    reference = (w.terrain.digest(), t.load.tobytes(), m.joints_true(), m.observe().base)
    fresh, m2, t2 = demo_world(seed=5)
    restore_into(fresh, path)
    assert fresh.time_s == pytest.approx(7.3)
    h2 = m2.active_joint_handle
    assert h2 is not None and h2.status is HandleStatus.RUNNING
    fresh.advance(12.0)
    assert (
        fresh.terrain.digest(),
        t2.load.tobytes(),
        m2.joints_true(),
        m2.observe().base,
    ) == reference
    loaded = load(path, expected_fingerprint=w.fingerprint())
    loaded.advance(12.0)
    assert loaded.terrain.digest() == reference[0]
    assert loaded.machines["ex1"].joints_true() == reference[2]


def test_checkpoint_between_commands_and_with_a_base_path(tmp_path) -> None:
    from skills.machine_port import BasePath

    w, m, _t = demo_world(seed=2)
    poses = np.column_stack([np.linspace(0, -4, 20), np.zeros(20), np.zeros(20)])
    m.start_base_path(BasePath(poses, np.ones(20, bool), speed_limit_m_s=1.0))
    w.advance(2.0)
    p = save(w, tmp_path / "drive.npz")
    w.run_until_idle(60)
    end = m.true_pose2d()
    w2 = load(p)
    w2.run_until_idle(60)
    assert w2.machines["ex1"].true_pose2d() == end
    assert w2.time_s == w.time_s


def test_checkpoint_of_another_scenario_is_refused(tmp_path) -> None:
    w, _, _ = demo_world(seed=5)
    path = save(w, tmp_path / "a.npz")
    other, m, _ = demo_world(seed=6)
    other.advance(1.0)
    before = (other.terrain.digest(), other.time_s, m.joints_true())
    with pytest.raises(SimulationError, match="another scenario"):
        restore_into(other, path)
    assert (other.terrain.digest(), other.time_s, m.joints_true()) == before
    with pytest.raises(SimulationError, match="another scenario"):
        load(path, expected_fingerprint=other.fingerprint())
    (tmp_path / "junk.npz").write_bytes(b"not a checkpoint")
    with pytest.raises(SimulationError, match="checkpoint"):
        load(tmp_path / "junk.npz")


def test_fingerprint_names_the_scenario() -> None:
    a, _, _ = demo_world(seed=1)
    b, _, _ = demo_world(seed=1)
    assert a.fingerprint() == b.fingerprint()
    b.add_truck("t2", TruckSpec.rigid_40t(), Pose2D(10.0, 8.0, 0.0))
    assert a.fingerprint() != b.fingerprint()
    a.advance(1.0)
    assert a.fingerprint() == demo_world(seed=1)[0].fingerprint(), "state is not scenario"


def test_bad_world_input_is_refused(cat320) -> None:
    w, _m, _ = demo_world(seed=1)
    with pytest.raises(SimulationError, match="off the site"):
        w.add_excavator("ex2", cat320, Pose2D(100.0, 0.0, 0.0))
    with pytest.raises(SimulationError, match="finite"):
        w.add_excavator("ex2", cat320, Pose2D(float("nan"), 0.0, 0.0))
    with pytest.raises(SimulationError, match="already"):
        w.add_truck("ex1", TruckSpec(), Pose2D(0.0, 8.0, 0.0))
    with pytest.raises(SimulationError, match="outside the site"):
        w.trucks["t1"].set_pose(Pose2D(500.0, 0.0, 0.0))
    with pytest.raises(SimulationError, match="whole number"):
        w.advance(0.015)
    with pytest.raises(SimulationError, match="non-negative"):
        w.advance(float("nan"))
    with pytest.raises(SimulationError, match="seed"):
        World(w.terrain, seed=-1)
    with pytest.raises(SimulationError, match="SoilParams"):
        SoilParams(repose_deg=95.0)
    assert list(w.machines) == ["ex1"] and w.time_s == 0.0


def test_idle_world_advances_cheaply_and_exactly() -> None:
    w, m, _ = demo_world(seed=1)
    q = m.joints_true()
    for _ in range(50):
        w.advance(0.1)
    assert w.steps == 500 and w.time_s == pytest.approx(5.0)
    assert m.joints_true() == q


def test_dig_dump_cycle_moves_soil_into_the_truck(tmp_path) -> None:
    import matplotlib.image as mpimg

    w, m, truck = demo_world(seed=3)
    before_png = render_world(w, tmp_path / "before.png", title="before")
    b0 = w.soil_budget()
    for sw in (0.0, 0.25, -0.25):
        h = run_cycle(w, m, truck, swing_rad=sw, depth_m=0.5)
        assert h.status is HandleStatus.SUCCEEDED, h.reason
        assert m.last_dump is not None and m.last_dump.target == "truck:t1"
    after_png = render_world(w, tmp_path / "after.png", title="after")
    b1 = w.soil_budget()
    moved = b0["terrain_m3"] - b1["terrain_m3"]
    assert moved > 1.0
    assert b1["beds_m3"] == pytest.approx(moved, rel=1e-9)
    assert truck.payload_t() == pytest.approx(moved * 1.8, rel=1e-9)
    assert abs(b1["error_m3"]) <= 1e-9 * b1["initial_m3"]
    img0, img1 = mpimg.imread(before_png), mpimg.imread(after_png)
    assert img0.shape == img1.shape
    assert float(np.abs(img0 - img1).mean()) > 1e-3, "the pictures differ where soil moved"


def test_spill_when_a_dump_misses_the_site(cat320) -> None:
    from sim.scripted import DigPlan, dig_dump_trajectory
    from sim.terrain import Terrain

    w = World(Terrain.flat(-7.0, -7.0, 14.0, 14.0), seed=0)
    m = w.add_excavator("ex1", cat320, Pose2D(0.0, 0.0, 0.0))
    plan = DigPlan(0.0, 6.5, 0.0, depth_m=0.4, dump_xy_map=(0.0, -7.6), dump_z_map=3.0)
    h = m.start_joint_trajectory(
        dig_dump_trajectory(cat320, m.joints_true(), m.true_pose2d(), m.base.z, plan)
    )
    w.run_until_idle(60.0)
    assert h.status is HandleStatus.SUCCEEDED, h.reason
    assert m.last_dump is not None and m.last_dump.target == "spill"
    b = w.soil_budget()
    assert b["spill_m3"] == pytest.approx(m.last_dump.volume_m3) and b["spill_m3"] > 0.1
    assert abs(b["error_m3"]) <= 1e-9 * b["initial_m3"]


def test_two_excavators_and_two_trucks_work_side_by_side(cat320) -> None:
    from base.geometry import rectangle
    from sim.scripted import cycle_trajectory
    from sim.terrain import Terrain

    t = Terrain.flat(-10.0, -20.0, 40.0, 40.0)
    for y in (-8.0, 8.0):
        t.add_pile(rectangle((7.0, y), 0.0, 6.0, 6.0), 1.0, side_slope_deg=35.0)
    w = World(t, seed=8)
    pairs = []
    for k, y in enumerate((-8.0, 8.0)):
        m = w.add_excavator(f"ex{k}", cat320, Pose2D(0.0, y, 0.0))
        side = -6.8 if y < 0 else 6.8
        truck = w.add_truck(f"t{k}", TruckSpec(), Pose2D(1.7, y + side, 0.0))
        pairs.append((m, truck))
    handles = [m.start_joint_trajectory(cycle_trajectory(w, m, tr, depth_m=0.5)) for m, tr in pairs]
    while any(h.status is HandleStatus.RUNNING for h in handles):
        w.advance(0.1)
        for m, _ in pairs:
            m.observe()
    assert all(h.status is HandleStatus.SUCCEEDED for h in handles), [h.reason for h in handles]
    for m, truck in pairs:
        assert m.last_dump is not None and m.last_dump.target == f"truck:{truck.id}"
    b = w.soil_budget()
    assert b["beds_m3"] > 1.0 and abs(b["error_m3"]) <= 1e-9 * b["initial_m3"]


def test_checkpoint_refuses_a_base_path_it_cannot_save(tmp_path, cat320) -> None:
    from sim.terrain import Terrain
    from skills.controllers import PurePursuitTracker
    from skills.machine_port import BasePath

    class Opaque:  # a tracker without state_dict()
        def __init__(self, model):  # type: ignore[no-untyped-def]
            self.inner = PurePursuitTracker(model)

        def reset(self, path):  # type: ignore[no-untyped-def]
            self.inner.reset(path)

        def command(self, pose, v, w, t):  # type: ignore[no-untyped-def]
            return self.inner.command(pose, v, w, t)

    w = World(Terrain.flat(-15.0, -15.0, 30.0, 30.0), seed=0)
    m = w.add_excavator("ex1", cat320, Pose2D(0.0, 0.0, 0.0), tracker_factory=Opaque)
    poses = np.array([[0.0, 0.0, 0.0], [5.0, 0.0, 0.0]])
    m.start_base_path(BasePath(poses, np.zeros(2, bool), speed_limit_m_s=1.0))
    w.advance(1.0)
    with pytest.raises(SimulationError, match="state_dict"):
        save(w, tmp_path / "c.npz")
    w.run_until_idle(60.0)
    save(w, tmp_path / "c.npz")  # between commands it is fine
