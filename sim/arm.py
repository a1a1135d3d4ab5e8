"""The excavator arm at 100 Hz: PID + valve table (``skills.controllers``) over a hydraulic plant.

Plant, per joint: the valve current becomes a velocity through the valve's true table (its dead
band a little wider than the controller's look-up table assumes, so the PID's integral has an
offset to remove; zero inside the dead band; scaled by a gain a fault test can spoil), the
joint velocity follows it with a first-order lag, is clipped to the joint's rate limit and
integrated; the range limits are hard stops. All of it is plain float math over four joints:
one physics step of the arm costs a few microseconds, which is what lets whole tasks run far
faster than real time.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from base.errors import SimulationError
from skills.catalogue import JOINTS, MachineModel
from skills.controllers import PidController, PidGains, ValveTable, joint_tables
from skills.machine_port import JointTrajectory


@dataclass(frozen=True)
class ArmParams:
    """Plant, controller and watchdog figures of a simulated arm."""

    lag_s: float = 0.08  # valve + cylinder first-order time constant
    dead_band_ma: float = 180.0  # the controller's look-up table
    plant_dead_band_ma: float = 190.0  # the valve's true dead band: a calibration error
    max_current_ma: float = 600.0
    pid: PidGains = field(default_factory=PidGains)
    encoder_noise_rad: float = math.radians(0.1)  # paper section 5: 0.1 degree at 100 Hz
    start_tolerance_rad: float = math.radians(5.0)  # first sample this close to the joints
    range_tolerance_rad: float = 1e-6
    tracking_bound_rad: float = math.radians(10.0)
    tracking_time_s: float = 0.5  # beyond the bound this long: FAILED
    settle_tolerance_rad: float = math.radians(1.0)
    settle_timeout_s: float = 3.0
    stall_time_s: float = 0.3  # teeth held by the hard layer this long: FAILED
    collision_tolerance_m: float = 0.15  # teeth this far below a surface outside may_cut: FAILED


class ArmDrive:
    """Joint state plus the per-joint controller and plant; one ``step`` per physics step."""

    def __init__(self, model: MachineModel, q0: tuple[float, ...], params: ArmParams) -> None:
        self.params = params
        lims = [model.joint(n) for n in JOINTS]
        self.lo = [j.lo_rad for j in lims]
        self.hi = [j.hi_rad for j in lims]
        self.rate = [j.rate_rad_s for j in lims]
        self.tables: tuple[ValveTable, ...] = joint_tables(
            model, dead_band_ma=params.dead_band_ma, max_current_ma=params.max_current_ma
        )
        self.plant_tables: tuple[ValveTable, ...] = joint_tables(
            model, dead_band_ma=params.plant_dead_band_ma, max_current_ma=params.max_current_ma
        )
        self.pids = [PidController(params.pid, r) for r in self.rate]
        self.gain = [1.0, 1.0, 1.0, 1.0]  # plant flow gain per joint (fault injection)
        self.q = [float(v) for v in q0]
        self.v = [0.0, 0.0, 0.0, 0.0]
        self.current_ma = [0.0, 0.0, 0.0, 0.0]
        self.at_limit = [False, False, False, False]

    def reset_controllers(self) -> None:
        for pid in self.pids:
            pid.reset()

    def step(
        self, ref: list[float], ref_v: list[float], meas: list[float], dt: float, alpha: float
    ) -> None:
        """Control and integrate one step; ``alpha = 1 - exp(-dt / lag)``."""
        q, v, lo, hi, rate = self.q, self.v, self.lo, self.hi, self.rate
        pids, tables, plant, gain, current = (
            self.pids,
            self.tables,
            self.plant_tables,
            self.gain,
            self.current_ma,
        )
        for j in range(4):
            u = pids[j].update(ref[j], ref_v[j], meas[j], dt)
            cur = tables[j].current_for(u)
            current[j] = cur
            target = plant[j].velocity_for(cur) * gain[j]
            vj = v[j] + (target - v[j]) * alpha
            r = rate[j]
            vj = r if vj > r else (-r if vj < -r else vj)
            qj = q[j] + vj * dt
            if qj > hi[j]:
                qj, vj, self.at_limit[j] = hi[j], 0.0, True
            elif qj < lo[j]:
                qj, vj, self.at_limit[j] = lo[j], 0.0, True
            else:
                self.at_limit[j] = False
            q[j] = qj
            v[j] = vj

    def stop(self) -> None:
        """Valves closed: the joints stop where they are."""
        self.v = [0.0, 0.0, 0.0, 0.0]
        self.current_ma = [0.0, 0.0, 0.0, 0.0]


class TrajectoryRun:
    """A joint trajectory in progress: reference lookup and the watchdog counters."""

    __slots__ = (
        "duration_s",
        "err_steps",
        "handle",
        "k",
        "may_cut",
        "n",
        "pos",
        "stall_steps",
        "steps",
        "times",
        "traj",
        "vel",
    )

    def __init__(self, traj: JointTrajectory, handle: object) -> None:
        self.traj = traj
        self.handle = handle
        self.times: list[float] = np.asarray(traj.times_s, dtype=float).tolist()
        self.pos: list[list[float]] = np.asarray(traj.positions_rad, dtype=float).tolist()
        self.vel: list[list[float]] = np.asarray(traj.velocities_rad_s, dtype=float).tolist()
        mc = traj.may_cut
        self.may_cut: list[bool] = (
            [False] * len(self.times) if mc is None else np.asarray(mc, dtype=bool).tolist()
        )
        self.n = len(self.times)
        self.duration_s = self.times[-1]
        self.steps = 0  # physics steps since the start
        self.k = 0  # sample at or before the current reference time
        self.err_steps = 0
        self.stall_steps = 0

    def reference(self, tau: float) -> tuple[list[float], list[float], bool]:
        """Linearly interpolated reference at ``tau`` s; holds the last sample afterwards."""
        times = self.times
        if tau >= self.duration_s:
            self.k = self.n - 1
            return self.pos[-1], [0.0, 0.0, 0.0, 0.0], self.may_cut[-1]
        k = self.k
        while times[k + 1] <= tau:
            k += 1
        self.k = k
        t0, t1 = times[k], times[k + 1]
        w = (tau - t0) / (t1 - t0)
        p0, p1, v0, v1 = self.pos[k], self.pos[k + 1], self.vel[k], self.vel[k + 1]
        ref = [p0[j] + (p1[j] - p0[j]) * w for j in range(4)]
        ref_v = [v0[j] + (v1[j] - v0[j]) * w for j in range(4)]
        return ref, ref_v, self.may_cut[k]


def validate_trajectory(
    traj: JointTrajectory, model: MachineModel, q_now: list[float], params: ArmParams
) -> None:
    """Refuse a trajectory the arm cannot follow, naming what is wrong (nothing is changed)."""
    t = np.asarray(traj.times_s, dtype=float)
    p = np.asarray(traj.positions_rad, dtype=float)
    v = np.asarray(traj.velocities_rad_s, dtype=float)
    label = f"trajectory '{traj.label}'" if traj.label else "trajectory"
    if t.ndim != 1 or len(t) < 1:
        raise SimulationError(f"{label}: times_s must be a non-empty 1-D array")
    if p.shape != (len(t), 4) or v.shape != (len(t), 4):
        raise SimulationError(
            f"{label}: positions_rad and velocities_rad_s must be "
            f"({len(t)}, 4) in {JOINTS} order, got {p.shape} and {v.shape}"
        )
    for name, arr in (("times_s", t), ("positions_rad", p), ("velocities_rad_s", v)):
        if not np.isfinite(arr).all():
            bad = int(np.flatnonzero(~np.isfinite(arr).reshape(len(t), -1).all(axis=1))[0])
            raise SimulationError(f"{label}: {name} has a NaN or infinite value at sample {bad}")
    if abs(t[0]) > 1e-9 or (len(t) > 1 and not (np.diff(t) > 0).all()):
        raise SimulationError(f"{label}: times_s must start at 0 and increase strictly")
    if traj.may_cut is not None and np.asarray(traj.may_cut).shape != (len(t),):
        raise SimulationError(f"{label}: may_cut must have one flag per sample ({len(t)})")
    tol = params.range_tolerance_rad
    for j, name in enumerate(JOINTS):
        lim = model.joint(name)
        out = (p[:, j] < lim.lo_rad - tol) | (p[:, j] > lim.hi_rad + tol)
        if out.any():
            k = int(np.flatnonzero(out)[0])
            raise SimulationError(
                f"{label}: {name} {math.degrees(p[k, j]):.1f} deg at sample {k} (t={t[k]:.2f} s) "
                f"leaves its range [{math.degrees(lim.lo_rad):.1f}, "
                f"{math.degrees(lim.hi_rad):.1f}] deg"
            )
    gap = np.abs(p[0] - np.asarray(q_now))
    if (gap > params.start_tolerance_rad).any():
        j = int(np.argmax(gap))
        raise SimulationError(
            f"{label}: starts {math.degrees(gap[j]):.1f} deg away from the current {JOINTS[j]} "
            f"angle ({math.degrees(q_now[j]):.1f} deg); start from the observed joint state "
            f"(within {math.degrees(params.start_tolerance_rad):.1f} deg)"
        )
