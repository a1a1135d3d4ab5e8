"""The machine model: a frozen record of one excavator's figures (the catalogue loads it).

``skills.catalogue`` reads and validates the YAML files; the kinematics and everything else that
only needs the figures imports this module, which imports nothing of digsite's skills.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import asdict, dataclass, field, fields
from typing import Any

JOINTS = ("swing", "boom", "stick", "bucket")


@dataclass(frozen=True)
class JointLimits:
    """Range and rate limits of one joint (radians inside)."""

    lo_rad: float
    hi_rad: float
    rate_rad_s: float
    accel_rad_s2: float

    def contains(self, q_rad: float, tol_rad: float = 1e-9) -> bool:
        return self.lo_rad - tol_rad <= q_rad <= self.hi_rad + tol_rad


@dataclass(frozen=True)
class MachineModel:
    """One excavator model: arm geometry, joint limits, bucket, digging band, undercarriage.

    Arm convention (the swing plane, ``base_link`` at the swing axis on the ground, x forward,
    z up): the boom foot is at (``boom_foot_x_m``, ``boom_foot_z_m``); the boom angle is measured
    from the horizontal, the stick angle relative to the boom (negative folds it in) and the
    bucket angle relative to the stick; the bucket link runs from the bucket pin to the teeth.
    """

    name: str
    display_name: str
    mass_t: float
    boom_m: float
    stick_m: float
    bucket_m: float
    boom_foot_x_m: float
    boom_foot_z_m: float
    joints: Mapping[str, JointLimits]
    bucket_heaped_m3: float
    bucket_width_m: float
    r_min_m: float
    r_max_m: float
    r_o_m: float
    typical_dig_depth_m: float
    max_dig_depth_m: float
    track_length_m: float
    track_gauge_m: float
    shoe_width_m: float
    tail_swing_radius_m: float
    travel_speed_m_s: float
    turn_rate_rad_s: float
    min_turning_radius_soft_m: float
    lidar_mount_m: tuple[float, float, float]
    source_file: str = ""
    sources: Mapping[str, str] = field(default_factory=dict)
    estimates: Mapping[str, str] = field(default_factory=dict)
    # memo of kinematics.reach_interval(height): pure function of the frozen figures
    reach_cache: dict[float, tuple[float, float]] = field(
        default_factory=dict, compare=False, repr=False, hash=False
    )

    @property
    def d_m(self) -> float:
        """Route-point spacing d = r_max - r_min - r_o (paper section 3.2)."""
        return self.r_max_m - self.r_min_m - self.r_o_m

    @property
    def q_m(self) -> float:
        """Widest zone one column of 180-degree sectors covers: q = 2 sqrt(r_max^2 - d^2)."""
        return 2.0 * math.sqrt(max(self.r_max_m**2 - self.d_m**2, 0.0))

    @property
    def footprint_m(self) -> tuple[float, float]:
        """Undercarriage length and overall width (gauge plus one shoe)."""
        return self.track_length_m, self.track_gauge_m + self.shoe_width_m

    def joint(self, name: str) -> JointLimits:
        return self.joints[name]

    def summary(self) -> dict[str, Any]:
        """A JSON-ready description for ``digsite machines --json``."""
        return {
            "name": self.name,
            "display_name": self.display_name,
            "mass_t": self.mass_t,
            "boom_m": self.boom_m,
            "stick_m": self.stick_m,
            "bucket_m": self.bucket_m,
            "bucket_heaped_m3": self.bucket_heaped_m3,
            "bucket_width_m": self.bucket_width_m,
            "r_min_m": self.r_min_m,
            "r_max_m": self.r_max_m,
            "r_o_m": self.r_o_m,
            "d_m": round(self.d_m, 6),
            "q_m": round(self.q_m, 6),
            "max_dig_depth_m": self.max_dig_depth_m,
            "track_length_m": self.track_length_m,
            "track_gauge_m": self.track_gauge_m,
            "travel_speed_m_s": self.travel_speed_m_s,
            "min_turning_radius_soft_m": self.min_turning_radius_soft_m,
            "source_file": self.source_file,
            "estimates": dict(self.estimates),
        }


def model_to_dict(model: MachineModel) -> dict[str, Any]:
    out: dict[str, Any] = {}
    for f in fields(model):
        if f.name == "reach_cache":
            continue
        v = getattr(model, f.name)
        if f.name == "joints":
            v = {k: asdict(j) for k, j in v.items()}
        elif isinstance(v, dict) or hasattr(v, "items"):
            v = dict(v)
        elif isinstance(v, tuple):
            v = list(v)
        out[f.name] = v
    return out


def model_from_dict(d: dict[str, Any]) -> MachineModel:
    kw = dict(d)
    kw["joints"] = {k: JointLimits(**j) for k, j in d["joints"].items()}
    kw["lidar_mount_m"] = tuple(d["lidar_mount_m"])
    return MachineModel(**kw)
