"""The machine's limit: the kinematic lower bound of one dig-dump cycle (issue 14, part 1).

A cycle, as an operator runs it with the motions overlapped:

* **dig** (penetrate, drag, curl): the teeth enter the material at the far edge of the band,
  drag a layer of ``layer_m`` towards the machine for the length that fills the heaped bucket
  (``heaped / (bucket width x layer)``, at most the band's depth), and curl. The teeth follow
  straight lines, so this phase is timed along its joint path: every step takes at least the
  longest of the joints' travel / rate limit. Accelerations inside the dig are not limited, so
  the figure stays a lower bound.
* **lift, swing and dump**: from the curled bucket to the dump point ``swing_rad`` away, the
  swing, boom, stick and bucket move together (the boom rises while the machine swings, the
  bucket opens during the swing's last part): one synchronised rest-to-rest move, time-optimal
  under every joint's rate and acceleration limits (``ruckig``).
* **return**: back to the attack pose, the return swing lowering the boom: one such move.

Truck loading dumps over a truck's rails (``rail_height_m`` plus clearance) at the middle of the
band; spoil goes on a heap beside the cut at ground level plus clearance, at the far edge of the
band; the bucket opens as far as its linkage allows there (at most to 30 deg below horizontal).
Joints start and end at rest, jerk unbounded (the catalogue gives no jerk limits).
"""

from __future__ import annotations

import itertools
import math
from dataclasses import asdict, dataclass

import numpy as np

from base.errors import KinematicsError
from skills.kinematics import inverse
from skills.machine_model import JOINTS, MachineModel

ATTACK_PITCH_RAD = -math.pi / 3  # teeth entering the material, 60 deg below horizontal
DRAG_END_PITCH_RAD = -math.pi / 2
CURLED_PITCH_RAD = -math.pi  # the bucket level, nothing leaks
# dumped: the bucket as open as the linkage allows there, from 30 deg below horizontal to 90
OPEN_PITCHES_RAD = tuple(np.linspace(-math.pi / 6, -math.pi / 2, 13))
TRUCK_RAIL_HEIGHT_M = 2.9  # sim.truck.TruckSpec's rails
DUMP_CLEARANCE_M = 0.5  # teeth over the rails / the heap while dumping
SPOIL_HEIGHT_M = 1.0  # the heap's top beside the cut
PATH_SAMPLES = 60


@dataclass(frozen=True)
class CycleLimit:
    """The lower bound of one cycle, by phase (seconds)."""

    machine: str
    target: str  # "truck" or "spoil"
    swing_deg: float
    layer_m: float
    drag_m: float
    fill_ratio: float  # of the heaped bucket the drag can fill within the band
    dig_s: float
    lift_swing_dump_s: float
    return_s: float

    @property
    def total_s(self) -> float:
        return self.dig_s + self.lift_swing_dump_s + self.return_s

    def to_dict(self) -> dict[str, float | str]:
        return {**asdict(self), "total_s": self.total_s}


def cycle_limit(
    model: MachineModel,
    *,
    target: str = "truck",
    swing_rad: float = math.pi / 2,
    layer_m: float | None = None,
) -> CycleLimit:
    """The kinematic lower bound of a dig-dump cycle of ``model`` (see the module docstring)."""
    if target not in ("truck", "spoil"):
        raise ValueError(f"target must be 'truck' or 'spoil', not {target!r}")
    band_m = model.r_max_m - model.r_min_m
    heaped, width = model.bucket_heaped_m3, model.bucket_width_m
    # the thinnest layer that fills the bucket within the band, at most a bucket length deep
    layer = layer_m if layer_m is not None else min(model.bucket_m, heaped / (width * band_m))
    drag = min(band_m, heaped / (width * layer))
    fill = min(1.0, width * layer * drag / heaped)
    r0 = model.r_max_m
    attack = _ik(model, (r0, 0.0, 0.0), ATTACK_PITCH_RAD)
    dig_path = [
        ((r0, 0.0, 0.0), ATTACK_PITCH_RAD),
        ((r0, 0.0, -layer), ATTACK_PITCH_RAD),
        ((r0 - drag, 0.0, -layer), DRAG_END_PITCH_RAD),
        ((r0 - drag, 0.0, -layer + 0.5 * model.bucket_m), CURLED_PITCH_RAD),
    ]
    dig_s, curled = _path_time(model, dig_path)
    if target == "truck":
        radius, height = 0.5 * (model.r_min_m + model.r_max_m), TRUCK_RAIL_HEIGHT_M
    else:
        radius, height = model.r_max_m, SPOIL_HEIGHT_M
    c, s = math.cos(swing_rad), math.sin(swing_rad)
    dump_at = (radius * c, radius * s, height + DUMP_CLEARANCE_M)  # the open teeth clear it
    dumped = _ik_open(model, dump_at)
    return CycleLimit(
        machine=model.name,
        target=target,
        swing_deg=math.degrees(swing_rad),
        layer_m=layer,
        drag_m=drag,
        fill_ratio=fill,
        dig_s=dig_s,
        lift_swing_dump_s=rest_to_rest_s(model, curled, dumped),
        return_s=rest_to_rest_s(model, dumped, attack),
    )


def rest_to_rest_s(model: MachineModel, q0: np.ndarray, q1: np.ndarray) -> float:
    """Time-optimal synchronised move of all four joints from rest to rest (ruckig)."""
    from ruckig import InputParameter, Result, Ruckig, Trajectory

    limits = [model.joint(name) for name in JOINTS]
    inp = InputParameter(len(JOINTS))
    inp.current_position = [float(v) for v in q0]
    inp.target_position = [float(v) for v in q1]
    inp.max_velocity = [lim.rate_rad_s for lim in limits]
    inp.max_acceleration = [lim.accel_rad_s2 for lim in limits]
    inp.max_jerk = [math.inf] * len(JOINTS)
    trajectory = Trajectory(len(JOINTS))
    if Ruckig(len(JOINTS)).calculate(inp, trajectory) not in (Result.Working, Result.Finished):
        raise KinematicsError(f"{model.name}: no time-optimal move between {q0} and {q1}")
    return float(trajectory.duration)


def _path_time(
    model: MachineModel, waypoints: list[tuple[tuple[float, float, float], float]]
) -> tuple[float, np.ndarray]:
    """Velocity-limited time along straight teeth lines between ``waypoints``, and the end."""
    rates = np.array([model.joint(name).rate_rad_s for name in JOINTS])
    total = 0.0
    q_prev = _ik(model, waypoints[0][0], waypoints[0][1])
    for (p0, a0), (p1, a1) in itertools.pairwise(waypoints):
        for u in np.linspace(0.0, 1.0, PATH_SAMPLES)[1:]:
            point = tuple(float(x0 + u * (x1 - x0)) for x0, x1 in zip(p0, p1, strict=True))
            q = _ik(model, point, a0 + u * (a1 - a0))
            total += float(np.max(np.abs(q - q_prev) / rates))
            q_prev = q
    return total, q_prev


def _ik_open(model: MachineModel, teeth: tuple[float, ...]) -> np.ndarray:
    for pitch in OPEN_PITCHES_RAD:
        try:
            return _ik(model, teeth, float(pitch))
        except KinematicsError:
            continue
    return _ik(model, teeth, OPEN_PITCHES_RAD[-1])  # raises with the reason


def _ik(model: MachineModel, teeth: tuple[float, ...], pitch_rad: float) -> np.ndarray:
    return inverse(model, np.asarray(teeth, dtype=float), pitch_rad)
