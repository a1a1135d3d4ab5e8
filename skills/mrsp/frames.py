"""Frames of the MRSP: map, the *level* base frame and ``base_link``.

*Level* base frame: origin at the base (``BasePose`` x, y, z), x along the base heading, z up
along map z; it ignores the base's roll and pitch. Every planned point (the attack point,
``DigParams``, ``DumpTarget``) is in the level frame so a planned cut is level in the map; the
motion primitives turn level targets into ``base_link`` targets with the measured roll and pitch
(``level_to_base``). The *swing plane* of a dig is the vertical plane through the base origin and
the attack point; in it ``s`` is the horizontal distance from the swing axis and ``z`` the level
height.
"""

from __future__ import annotations

import math

import numpy as np
from numpy.typing import ArrayLike

from base.geometry import FloatArray
from skills.machine_port import BasePose


def _tilt_matrix(base: BasePose) -> FloatArray:
    """Ry(pitch) Rx(roll): base_link vectors to level-frame vectors (REP-103 roll/pitch/yaw)."""
    cr, sr = math.cos(base.roll_rad), math.sin(base.roll_rad)
    cp, sp = math.cos(base.pitch_rad), math.sin(base.pitch_rad)
    rx = np.array([[1.0, 0.0, 0.0], [0.0, cr, -sr], [0.0, sr, cr]])
    ry = np.array([[cp, 0.0, sp], [0.0, 1.0, 0.0], [-sp, 0.0, cp]])
    return ry @ rx


def map_to_level(base: BasePose, points_map: ArrayLike) -> FloatArray:
    """Map points (N, 3) to the level base frame."""
    p = np.asarray(points_map, dtype=float)
    out = base.pose2d().to_local(p)
    out[..., 2] = p[..., 2] - base.z
    return out


def level_to_map(base: BasePose, points_level: ArrayLike) -> FloatArray:
    """Level-frame points (N, 3) to the map frame."""
    p = np.asarray(points_level, dtype=float)
    out = base.pose2d().to_map(p)
    out[..., 2] = p[..., 2] + base.z
    return out


def level_to_base(base: BasePose, points_level: ArrayLike) -> FloatArray:
    """Level-frame points (N, 3) to ``base_link`` using the measured roll and pitch."""
    return np.asarray(points_level, dtype=float) @ _tilt_matrix(base)


def base_to_level(base: BasePose, points_base: ArrayLike) -> FloatArray:
    """``base_link`` points (N, 3) to the level frame."""
    return np.asarray(points_base, dtype=float) @ _tilt_matrix(base).T


def swing_elevation_rad(base: BasePose, swing_rad: ArrayLike) -> FloatArray:
    """How far the base tilt raises the arm's radial direction at ``swing_rad`` above level.

    A bucket pitch wanted in the level frame is ``pitch_level - elevation`` in base_link.
    """
    sw = np.asarray(swing_rad, dtype=float)
    radial = np.stack([np.cos(sw), np.sin(sw), np.zeros_like(sw)], axis=-1)
    return np.arcsin(np.clip((radial @ _tilt_matrix(base).T)[..., 2], -1.0, 1.0))
