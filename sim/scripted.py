"""A plausible scripted dig-dump cycle from IK waypoints, for tests, benchmarks and pictures.

Not the motion primitives (``skills.primitives`` makes those from the MRSP's dig parameters):
this is the simulator's own fixture. The cycle follows the paper's dig motion (section 4.1.2):
raise the curled bucket, approach above the point of attack, penetrate (depth and length),
drag towards the base, curl the bucket level, lift, swing over the dump point, open, close,
return. Penetrate and drag are straight lines of the teeth (IK per sample); the other moves
interpolate joints. All moves use minimum-jerk timing inside ``speed_fraction`` of the rate and
acceleration limits, sampled at 100 Hz; penetrate, drag and curl are marked ``may_cut``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import NDArray

from base.errors import KinematicsError
from base.geometry import Pose2D, rectangle
from sim.terrain import Terrain
from sim.truck import TruckSpec
from sim.world import World
from skills.catalogue import JOINTS, MachineModel, get_machine
from skills.kinematics import inverse, planar_inverse
from skills.machine_port import JointTrajectory

FloatArray = NDArray[np.float64]
CURLED = -math.pi


@dataclass(frozen=True)
class DigPlan:
    """Where to dig (base frame of the machine) and where to dump (map)."""

    swing_rad: float
    attack_r_m: float  # teeth radius of the point of attack
    surface_z_m: float  # terrain height there (base frame z)
    depth_m: float = 0.4
    penetrate_m: float = 0.6
    drag_m: float = 1.8
    dump_xy_map: tuple[float, float] = (0.0, 0.0)
    dump_z_map: float = 4.0  # bucket pin height when dumping (clear of rails)
    leak_open_deg: float = 40.0  # the world's SoilParams.leak_open_deg


def _min_jerk(n: int) -> tuple[FloatArray, FloatArray]:
    s = np.linspace(0.0, 1.0, n)
    return 10 * s**3 - 15 * s**4 + 6 * s**5, (30 * s**2 - 60 * s**3 + 30 * s**4)


def _duration(model: MachineModel, dq: FloatArray, frac: float) -> float:
    """Shortest min-jerk duration keeping every joint inside ``frac`` of its limits."""
    t = 0.3
    for j, name in enumerate(JOINTS):
        lim = model.joint(name)
        d = abs(float(dq[j]))
        t = max(
            t, 1.875 * d / (frac * lim.rate_rad_s), math.sqrt(5.78 * d / (frac * lim.accel_rad_s2))
        )
    return t


def joint_move(
    model: MachineModel, q0: FloatArray, q1: FloatArray, frac: float, dt: float
) -> tuple[FloatArray, FloatArray]:
    """Min-jerk joint interpolation: positions and velocities, (n, 4), n >= 2."""
    dq = q1 - q0
    T = _duration(model, dq, frac)
    n = max(2, math.ceil(T / dt) + 1)
    T = (n - 1) * dt
    s, ds = _min_jerk(n)
    return q0 + s[:, None] * dq, (ds / T)[:, None] * dq


def line_move(
    model: MachineModel,
    swing: float,
    a: tuple[float, float, float],
    b: tuple[float, float, float],
    frac: float,
    dt: float,
    q_start: FloatArray,
) -> tuple[FloatArray, FloatArray]:
    """Teeth along the straight line a -> b (r, z, pitch) in the swing plane, IK per sample."""
    qa = np.array([swing, *_planar(model, *a)])
    qb = np.array([swing, *_planar(model, *b)])
    T = _duration(model, qb - qa, frac) * 1.3  # straight lines need some slack
    n = max(2, math.ceil(T / dt) + 1)
    s, _ = _min_jerk(n)
    r = a[0] + s * (b[0] - a[0])
    z = a[1] + s * (b[1] - a[1])
    p = a[2] + s * (b[2] - a[2])
    boom, stick, bucket, ok = planar_inverse(model, r, z, p)
    if not ok.all():
        k = int(np.flatnonzero(~ok)[0])
        raise KinematicsError(
            f"scripted line move leaves the workspace at r={r[k]:.2f} m, "
            f"z={z[k]:.2f} m, pitch {math.degrees(p[k]):.0f} deg"
        )
    pos = np.column_stack([np.full(n, swing), boom, stick, bucket])
    pos[0] = q_start if np.allclose(pos[0], q_start, atol=1e-6) else pos[0]
    vel = np.gradient(pos, dt, axis=0)
    vel[0] = vel[-1] = 0.0
    return pos, vel


def _planar(model: MachineModel, r: float, z: float, pitch: float) -> tuple[float, float, float]:
    q = inverse(model, (r, 0.0, z), pitch)
    return float(q[1]), float(q[2]), float(q[3])


def dig_dump_trajectory(
    model: MachineModel,
    q_start: tuple[float, ...] | FloatArray,
    base: Pose2D,
    base_z_m: float,
    plan: DigPlan,
    *,
    speed_fraction: float = 0.8,
    dt: float = 0.01,
) -> JointTrajectory:
    """One dig-dump cycle as a 100 Hz ``JointTrajectory`` (``KinematicsError`` if out of reach).

    ``base`` / ``base_z_m`` are the machine's pose and height in the map (tilt is ignored: this is
    a fixture, the real primitives compensate roll and pitch).
    """
    frac = speed_fraction
    q0 = np.asarray(q_start, dtype=float)
    sw = plan.swing_rad
    r0, zs = plan.attack_r_m, plan.surface_z_m
    r_now, z_now = _teeth(model, q0)
    above = (r_now, max(z_now, zs + 1.0), CURLED)
    a = (r0, zs + 0.3, -math.radians(100))
    b = (r0 - plan.penetrate_m, zs - plan.depth_m, -math.radians(115))
    c = (r0 - plan.penetrate_m - plan.drag_m, zs - plan.depth_m, -math.radians(140))
    segments: list[tuple[str, FloatArray, FloatArray, bool]] = []

    def add(name: str, move: tuple[FloatArray, FloatArray], cut: bool) -> FloatArray:
        segments.append((name, move[0], move[1], cut))
        return move[0][-1]

    q = add(
        "raise", joint_move(model, q0, np.array([sw, *_planar(model, *above)]), frac, dt), False
    )
    q = add("approach", line_move(model, sw, above, a, frac, dt, q), False)
    q = add("penetrate", line_move(model, sw, a, b, frac, dt, q), True)
    q = add("drag", line_move(model, sw, b, c, frac, dt, q), True)
    q_curl = q.copy()
    q_curl[3] = CURLED - q[1] - q[2]
    q = add("curl", joint_move(model, q, q_curl, frac, dt), True)
    pin_r, pin_z = _pin(model, q_curl)
    q_lift = np.array(
        [
            sw,
            *_planar(model, pin_r - model.bucket_m, max(pin_z, plan.dump_z_map - base_z_m), CURLED),
        ]
    )
    q = add("lift", joint_move(model, q, q_lift, frac, dt), False)
    q_dump = _dump_pose(model, base, base_z_m, plan)
    q = add("swing", joint_move(model, q, q_dump, frac, dt), False)
    q_open = q_dump.copy()
    q_open[3] = min(q_dump[3] + math.radians(95), model.joint("bucket").hi_rad)
    q = add("open", joint_move(model, q, q_open, 1.0, dt), False)
    q = add("close", joint_move(model, q, q_dump, 1.0, dt), False)
    add("return", joint_move(model, q, q0, frac, dt), False)
    return _concatenate(segments, dt, label="scripted dig-dump")


def _teeth(model: MachineModel, q: FloatArray) -> tuple[float, float]:
    r, z = _pin(model, q)
    p = q[1] + q[2] + q[3]
    return r + model.bucket_m * math.cos(p), z + model.bucket_m * math.sin(p)


def _pin(model: MachineModel, q: FloatArray) -> tuple[float, float]:
    a2 = q[1] + q[2]
    r = model.boom_foot_x_m + model.boom_m * math.cos(q[1]) + model.stick_m * math.cos(a2)
    z = model.boom_foot_z_m + model.boom_m * math.sin(q[1]) + model.stick_m * math.sin(a2)
    return r, z


def _dump_pose(model: MachineModel, base: Pose2D, base_z: float, plan: DigPlan) -> FloatArray:
    """Curled bucket placed so that, opened past the leak angle, its centre is over the dump."""
    local = base.to_local(np.array([plan.dump_xy_map]))[0]
    swing = math.atan2(local[1], local[0])
    target_r = math.hypot(local[0], local[1])
    leak_pitch = CURLED + math.radians(plan.leak_open_deg)
    pin_r = target_r - 0.5 * model.bucket_m * math.cos(leak_pitch)
    pin_z = plan.dump_z_map - base_z
    q = inverse(model, (pin_r - model.bucket_m, 0.0, pin_z), CURLED)
    q[0] = swing
    return q


def _concatenate(
    segments: list[tuple[str, FloatArray, FloatArray, bool]], dt: float, label: str
) -> JointTrajectory:
    pos: list[FloatArray] = []
    vel: list[FloatArray] = []
    cut: list[NDArray[np.bool_]] = []
    phases: list[tuple[str, int, int]] = []
    n = 0
    for k, (name, p, v, c) in enumerate(segments):
        if k > 0:  # the first sample repeats the previous segment's last
            p, v = p[1:], v[1:]
        pos.append(p)
        vel.append(v)
        cut.append(np.full(len(p), c))
        phases.append((name, n, n + len(p) - 1))
        n += len(p)
    P = np.concatenate(pos).astype(np.float64)
    times = (np.arange(len(P)) * dt).astype(np.float64)
    return JointTrajectory(
        times, P, np.concatenate(vel).astype(np.float64), tuple(phases), np.concatenate(cut), label
    )


def plan_toward(
    terrain: Terrain,
    model: MachineModel,
    base: Pose2D,
    base_z_m: float,
    swing_rad: float,
    dump_xy_map: tuple[float, float],
    dump_z_map: float,
    *,
    depth_m: float = 0.4,
) -> DigPlan:
    """A ``DigPlan`` attacking at the far edge of the band along ``swing_rad``, on the surface."""
    r = model.r_max_m - 0.3
    x, y = base.point_to_map(r * math.cos(swing_rad), r * math.sin(swing_rad))
    zs = terrain.height_at_xy(x, y) - base_z_m
    drag = min(1.8, r - model.r_min_m - 0.6)
    return DigPlan(
        swing_rad,
        r,
        zs,
        depth_m=depth_m,
        drag_m=drag,
        dump_xy_map=dump_xy_map,
        dump_z_map=dump_z_map,
    )


# -- the demo scenario: one excavator, a pile in front, a truck beside ---------------------------


def demo_world(
    seed: int = 0,
    machine: str = "cat-320",
    *,
    lidar: object | None = None,
    resolution_m: float = 0.1,
    site_m: float = 30.0,
) -> tuple[Any, Any, Any]:
    """A ``site_m`` square site: excavator at the origin facing +x, a 6 x 6 x 1 m pile ahead,
    a 20 t tipper to its right. Returns (world, machine, truck)."""

    model = get_machine(machine)
    half = site_m / 2.0
    terrain = Terrain.flat(-half + 5.0, -half, site_m, site_m, resolution_m=resolution_m)
    ahead = model.r_min_m + 2.5
    terrain.add_pile(rectangle((ahead, 0.0), 0.0, 6.0, 6.0), 1.0, side_slope_deg=35.0)
    world = World(terrain, seed=seed)
    kw = {} if lidar is None else {"lidar": lidar}
    m = world.add_excavator("ex1", model, Pose2D(0.0, 0.0, 0.0), **kw)  # type: ignore[arg-type]
    spec = TruckSpec.tipper_20t()
    side = model.r_min_m + 1.0 + spec.width_m / 2
    truck = world.add_truck("t1", spec, Pose2D(-spec.bed_offset_m, -side, 0.0))
    return world, m, truck


def cycle_trajectory(
    world: Any, machine: Any, truck: Any, *, swing_rad: float = 0.0, depth_m: float = 0.4
) -> JointTrajectory:
    """The scripted cycle for ``machine`` digging along ``swing_rad`` and dumping into ``truck``."""
    model = machine.model
    pose = machine.true_pose2d()
    bed = truck.bed()
    plan = plan_toward(
        world.terrain,
        model,
        pose,
        machine.base.z,
        swing_rad,
        (bed.pose.x, bed.pose.y),
        bed.rail_z_m + model.bucket_m + 0.4,
        depth_m=depth_m,
    )
    plan = DigPlan(**{**plan.__dict__, "leak_open_deg": world.soil.leak_open_deg})
    return dig_dump_trajectory(model, machine.joints_true(), pose, machine.base.z, plan)


def run_cycle(
    world: Any,
    machine: Any,
    truck: Any,
    *,
    swing_rad: float = 0.0,
    depth_m: float = 0.4,
    observe_every_s: float | None = 0.1,
    timeout_s: float = 120.0,
) -> Any:
    """Run one scripted cycle to its end, observing like a 10 Hz executive; returns the handle."""
    handle = machine.start_joint_trajectory(
        cycle_trajectory(world, machine, truck, swing_rad=swing_rad, depth_m=depth_m)
    )
    tick = 0.1 if observe_every_s is None else observe_every_s
    end = world.time_s + timeout_s
    while handle.status.value == "RUNNING" and world.time_s < end:
        world.advance(tick)
        if observe_every_s is not None:
            machine.observe()
    return handle
