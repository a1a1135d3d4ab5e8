"""Message conversion between digsite's types and ROS 2 messages: the one module that knows both.

Every ``*_msg`` function builds a message as plain data in the message's own shape (dicts keyed by
field name, lists, ``bytes`` / ``array.array`` for numeric arrays). mcap-ros2 serialises that to
CDR without a ROS installation (``app.recording``), and ``to_ros`` turns it into the rclpy
message class for publishing. Every ``*_from_msg`` reader takes either form, and also the objects
rosbags deserialises, because it only reads fields by name.

Nothing here imports rclpy or the message packages at module level.
"""

from __future__ import annotations

import array
import importlib
import json
import math
from collections.abc import Mapping, Sequence
from functools import cache
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from app.ros.cdr import decode_trajectory, encode_trajectory
from base.errors import LinkError
from base.geometry import Pose2D
from skills.catalogue import JOINTS
from skills.machine_port import (
    BasePath,
    BasePose,
    JointState,
    JointTrajectory,
    PointCloud,
    TruckBed,
)

Msg = dict[str, Any]

MAP_FRAME = "map"
FLOAT32 = 7  # sensor_msgs/PointField datatypes
FLOAT64 = 8
MARKER_CUBE, MARKER_LINE_STRIP, MARKER_ARROW, MARKER_TEXT = 1, 4, 0, 9
MARKER_DELETE, MARKER_DELETEALL = 2, 3


def field(msg: Any, name: str) -> Any:
    """Read a field from a dict message or an rclpy / rosbags message object."""
    if isinstance(msg, Mapping):
        return msg[name]
    return getattr(msg, name)


# --- time --------------------------------------------------------------------------------------


def stamp(t_s: float) -> Msg:
    """``builtin_interfaces/Time`` (or ``Duration``) for ``t_s`` seconds."""
    ns = round(t_s * 1e9)
    return {"sec": int(ns // 1_000_000_000), "nanosec": int(ns % 1_000_000_000)}


def seconds(t: Any) -> float:
    return float(field(t, "sec")) + float(field(t, "nanosec")) * 1e-9


def header(t_s: float, frame_id: str = MAP_FRAME) -> Msg:
    return {"stamp": stamp(t_s), "frame_id": frame_id}


def header_seconds(msg: Any) -> float:
    return seconds(field(field(msg, "header"), "stamp"))


# --- orientation -------------------------------------------------------------------------------


def quaternion_from_rpy(
    roll_rad: float, pitch_rad: float, yaw_rad: float
) -> tuple[float, float, float, float]:
    """(x, y, z, w) of the rotation yaw about z, then pitch about y, then roll about x (REP-103)."""
    cr, sr = math.cos(roll_rad / 2), math.sin(roll_rad / 2)
    cp, sp = math.cos(pitch_rad / 2), math.sin(pitch_rad / 2)
    cy, sy = math.cos(yaw_rad / 2), math.sin(yaw_rad / 2)
    return (
        sr * cp * cy - cr * sp * sy,
        cr * sp * cy + sr * cp * sy,
        cr * cp * sy - sr * sp * cy,
        cr * cp * cy + sr * sp * sy,
    )


def rpy_from_quaternion(x: float, y: float, z: float, w: float) -> tuple[float, float, float]:
    """(roll, pitch, yaw) of a quaternion; normalises it first, pitch clamped to [-pi/2, pi/2]."""
    n = math.sqrt(x * x + y * y + z * z + w * w)
    if not n > 1e-12:
        raise LinkError(f"quaternion ({x}, {y}, {z}, {w}) has no rotation: its norm is {n}")
    x, y, z, w = x / n, y / n, z / n, w / n
    roll = math.atan2(2 * (w * x + y * z), 1 - 2 * (x * x + y * y))
    pitch = math.asin(max(-1.0, min(1.0, 2 * (w * y - z * x))))
    yaw = math.atan2(2 * (w * z + x * y), 1 - 2 * (y * y + z * z))
    return roll, pitch, yaw


def quaternion_msg(roll_rad: float, pitch_rad: float, yaw_rad: float) -> Msg:
    x, y, z, w = quaternion_from_rpy(roll_rad, pitch_rad, yaw_rad)
    return {"x": x, "y": y, "z": z, "w": w}


def rpy_from_msg(q: Any) -> tuple[float, float, float]:
    return rpy_from_quaternion(*(float(field(q, k)) for k in "xyzw"))


def pose_fields(x: float, y: float, z: float, roll: float, pitch: float, yaw: float) -> Msg:
    """``geometry_msgs/Pose``."""
    return {
        "position": {"x": float(x), "y": float(y), "z": float(z)},
        "orientation": quaternion_msg(roll, pitch, yaw),
    }


# --- point clouds ------------------------------------------------------------------------------


def _xyz_fields() -> list[Msg]:
    return [
        {"name": n, "offset": 4 * i, "datatype": FLOAT32, "count": 1} for i, n in enumerate("xyz")
    ]


def point_cloud_msg(points: ArrayLike, t_s: float, frame_id: str = MAP_FRAME) -> Msg:
    """``sensor_msgs/PointCloud2`` of (N, 3) points: unorganised, x/y/z float32, little endian.

    The byte buffer is built by numpy in one copy; nothing loops over points in Python.
    """
    pts = np.ascontiguousarray(points, dtype="<f4").reshape(-1, 3)
    return {
        "header": header(t_s, frame_id),
        "height": 1,
        "width": len(pts),
        "fields": _xyz_fields(),
        "is_bigendian": False,
        "point_step": 12,
        "row_step": 12 * len(pts),
        "data": pts.tobytes(),
        "is_dense": bool(np.isfinite(pts).all()),
    }


def grid_cloud_msg(
    heights_m: ArrayLike,
    origin_xy_m: tuple[float, float],
    resolution_m: float,
    t_s: float,
    frame_id: str = MAP_FRAME,
) -> Msg:
    """An organised ``PointCloud2`` of a height grid: row i, column j at the cell centre
    (x0 + (j + 0.5) r, y0 + (i + 0.5) r, heights[i, j]); NaN heights stay (``is_dense`` False)."""
    h = np.asarray(heights_m, dtype=np.float64)
    if h.ndim != 2:
        raise LinkError(f"a height grid must be 2-D, got shape {h.shape}")
    rows, cols = h.shape
    x = origin_xy_m[0] + (np.arange(cols) + 0.5) * resolution_m
    y = origin_xy_m[1] + (np.arange(rows) + 0.5) * resolution_m
    pts = np.empty((rows, cols, 3), dtype="<f4")
    pts[..., 0] = x[None, :]
    pts[..., 1] = y[:, None]
    pts[..., 2] = h
    return {
        "header": header(t_s, frame_id),
        "height": rows,
        "width": cols,
        "fields": _xyz_fields(),
        "is_bigendian": False,
        "point_step": 12,
        "row_step": 12 * cols,
        "data": pts.tobytes(),
        "is_dense": bool(np.isfinite(h).all()),
    }


def _buffer(data: Any) -> NDArray[np.uint8]:
    if isinstance(data, np.ndarray):
        return data.view(np.uint8).reshape(-1)
    if isinstance(data, bytes | bytearray | memoryview | array.array):
        return np.frombuffer(data, dtype=np.uint8)
    return np.asarray(data, dtype=np.uint8)


def _xyz_dtype(msg: Any) -> np.dtype:
    order = ">" if field(msg, "is_bigendian") else "<"
    found: dict[str, tuple[str, int]] = {}
    for f in field(msg, "fields"):
        name, datatype = str(field(f, "name")), int(field(f, "datatype"))
        if name in ("x", "y", "z"):
            if datatype not in (FLOAT32, FLOAT64):
                raise LinkError(
                    f"PointCloud2 field {name!r} has datatype {datatype}",
                )
            found[name] = (order + ("f4" if datatype == FLOAT32 else "f8"), int(field(f, "offset")))
    missing = [n for n in "xyz" if n not in found]
    if missing:
        raise LinkError(
            f"PointCloud2 has no field(s) {', '.join(missing)} "
            "(valid: a cloud with float32 or float64 x, y, z)"
        )
    return np.dtype(
        {
            "names": list("xyz"),
            "formats": [found[n][0] for n in "xyz"],
            "offsets": [found[n][1] for n in "xyz"],
            "itemsize": int(field(msg, "point_step")),
        }
    )


def points_from_cloud(msg: Any) -> NDArray[np.float32]:
    """The (H*W, 3) float32 x/y/z of a PointCloud2 of any layout (padding, float64, big endian),
    NaN points included."""
    height, width = int(field(msg, "height")), int(field(msg, "width"))
    row_step, point_step = int(field(msg, "row_step")), int(field(msg, "point_step"))
    raw = _buffer(field(msg, "data"))
    if len(raw) < height * row_step or width * point_step > row_step:
        raise LinkError(
            f"PointCloud2 data has {len(raw)} bytes, the header says "
            f"{height} rows x {row_step} bytes with {width} points of {point_step}"
        )
    rows = raw[: height * row_step].reshape(height, row_step)[:, : width * point_step]
    rec = np.ascontiguousarray(rows).reshape(-1).view(_xyz_dtype(msg))
    out = np.empty((len(rec), 3), dtype=np.float32)
    for i, n in enumerate("xyz"):
        out[:, i] = rec[n]
    return out


def cloud_from_msg(msg: Any, *, expected_frame: str = MAP_FRAME) -> PointCloud:
    """A ``PointCloud`` in the map frame, NaN/inf points removed and counted."""
    frame = str(field(field(msg, "header"), "frame_id"))
    if frame != expected_frame:
        raise LinkError(
            f"point cloud is in frame {frame!r}; digsite needs it in "
            f"{expected_frame!r} (transform it upstream)"
        )
    pts = points_from_cloud(msg)
    ok = np.isfinite(pts).all(axis=1)
    return PointCloud(pts[ok], header_seconds(msg), dropped_invalid=int((~ok).sum()))


def grid_from_cloud(msg: Any) -> tuple[NDArray[np.float64], tuple[float, float], float]:
    """Heights, origin and resolution back from ``grid_cloud_msg``."""
    rows, cols = int(field(msg, "height")), int(field(msg, "width"))
    pts = points_from_cloud(msg).reshape(rows, cols, 3).astype(np.float64)
    res = float(pts[0, 1, 0] - pts[0, 0, 0]) if cols > 1 else float(pts[1, 0, 1] - pts[0, 0, 1])
    origin = (float(pts[0, 0, 0]) - res / 2, float(pts[0, 0, 1]) - res / 2)
    return pts[..., 2], origin, res


# --- joints and trajectories -------------------------------------------------------------------


def _f64(values: ArrayLike) -> array.array:
    return array.array("d", np.ascontiguousarray(values, dtype=np.float64).tobytes())


def joint_state_msg(js: JointState) -> Msg:
    """``sensor_msgs/JointState`` (no efforts)."""
    return {
        "header": header(js.stamp_s, ""),
        "name": list(js.names),
        "position": _f64(js.position_rad),
        "velocity": _f64(js.velocity_rad_s),
        "effort": _f64([]),
    }


def _joint_order(names: Sequence[str], what: str) -> list[int]:
    index = {str(n): i for i, n in enumerate(names)}
    missing = [j for j in JOINTS if j not in index]
    if missing:
        raise LinkError(
            f"{what} has no joint(s) {', '.join(missing)} "
            f"(valid: names including {', '.join(JOINTS)})"
        )
    return [index[j] for j in JOINTS]


def joint_state_from_msg(msg: Any) -> JointState:
    """A ``JointState`` in ``JOINTS`` order, whatever order the message uses."""
    order = _joint_order(list(field(msg, "name")), "joint_states")
    pos = np.asarray(field(msg, "position"), dtype=float)
    vel = np.asarray(field(msg, "velocity"), dtype=float)
    if len(pos) <= max(order):
        raise LinkError(f"joint_states has {len(pos)} positions for its names")
    a, b, c, d = (float(pos[i]) for i in order)
    va, vb, vc, vd = (float(vel[i]) for i in order) if len(vel) > max(order) else (0.0,) * 4
    return JointState((a, b, c, d), (va, vb, vc, vd), header_seconds(msg))


def trajectory_msg(traj: JointTrajectory, t_s: float = 0.0) -> Msg:
    """``trajectory_msgs/JointTrajectory``. ``t_s`` 0 (the default) means "start on receipt", as
    ros2_control's joint_trajectory_controller reads it."""
    # one bytes buffer per array, sliced per sample: no numpy call per point
    pos = np.ascontiguousarray(traj.positions_rad, dtype="<f8").tobytes()
    vel = np.ascontiguousarray(traj.velocities_rad_s, dtype="<f8").tobytes()
    ns = np.round(np.asarray(traj.times_s, dtype=float) * 1e9).astype(np.int64)
    row = 8 * len(JOINTS)
    points = [
        {
            "positions": array.array("d", pos[i * row : (i + 1) * row]),
            "velocities": array.array("d", vel[i * row : (i + 1) * row]),
            "accelerations": array.array("d"),
            "effort": array.array("d"),
            "time_from_start": {"sec": int(t // 1_000_000_000), "nanosec": int(t % 1_000_000_000)},
        }
        for i, t in enumerate(ns.tolist())
    ]
    return {"header": header(t_s, ""), "joint_names": list(JOINTS), "points": points}


def trajectory_meta(traj: JointTrajectory) -> Msg:
    """``std_msgs/String`` with what a JointTrajectory message cannot carry: label, phases and the
    samples that may cut, as JSON (``joint_trajectory/meta``, sent just before the trajectory)."""
    cut = traj.may_cut
    runs: list[list[int]] = []
    if cut is not None:
        c = np.asarray(cut, dtype=bool)
        edges = np.flatnonzero(np.diff(np.concatenate(([0], c.astype(np.int8), [0]))))
        runs = [[int(a), int(b) - 1] for a, b in edges.reshape(-1, 2)]
    body = {
        "label": traj.label,
        "phases": [list(p) for p in traj.phases],
        "may_cut": runs,
        "has_may_cut": cut is not None,
        "n_points": len(traj.times_s),
        "duration_s": traj.duration_s,
    }
    return {"data": json.dumps(body)}


def meta_matches(meta: Mapping[str, Any], n_points: int, duration_s: float) -> bool:
    """Whether a ``trajectory_meta`` body belongs to a trajectory of this size and duration."""
    return (
        n_points == meta.get("n_points")
        and abs(duration_s - float(meta.get("duration_s", -1.0))) < 1e-6
    )


def trajectory_from_msg(msg: Any, meta: Mapping[str, Any] | None = None) -> JointTrajectory:
    """A ``JointTrajectory`` in ``JOINTS`` order from a message object; missing velocities are
    differentiated. ``meta`` (a ``trajectory_meta`` body) restores label, phases and may_cut."""
    names = [str(n) for n in field(msg, "joint_names")]
    pts = list(field(msg, "points"))
    times = np.array([seconds(field(p, "time_from_start")) for p in pts], dtype=float)
    pos = np.array([np.asarray(field(p, "positions"), dtype=float) for p in pts])
    vel = None
    if all(len(field(p, "velocities")) == len(names) for p in pts):
        vel = np.array([np.asarray(field(p, "velocities"), dtype=float) for p in pts])
    if any(len(field(p, "positions")) != len(names) for p in pts):
        raise LinkError("joint_trajectory: a point has not one position per joint name")
    return trajectory_from_arrays(names, times, pos, vel, meta)


def trajectory_from_cdr(data: bytes, meta: Mapping[str, Any] | None = None) -> JointTrajectory:
    """The same from a serialised message (a ``raw=True`` subscription), without rclpy objects."""

    _, names, times, pos, vel = decode_trajectory(data)
    return trajectory_from_arrays(names, times, pos, vel, meta)


def trajectory_from_arrays(
    names: Sequence[str],
    times: NDArray[np.float64],
    positions: NDArray[np.float64],
    velocities: NDArray[np.float64] | None,
    meta: Mapping[str, Any] | None = None,
) -> JointTrajectory:
    order = _joint_order(names, "joint_trajectory")
    n = len(times)
    pos = np.asarray(positions, dtype=float).reshape(n, -1)[:, order]
    if velocities is not None:
        vel = np.asarray(velocities, dtype=float).reshape(n, -1)[:, order]
    else:
        vel = np.gradient(pos, times, axis=0) if n > 1 else np.zeros_like(pos)
    if n and (times[0] < 0 or np.any(np.diff(times) <= 0)):
        raise LinkError("joint_trajectory time_from_start must start >= 0 and increase")
    meta = meta or {}
    may_cut = None
    if meta.get("has_may_cut"):
        may_cut = np.zeros(n, dtype=bool)
        for a, b in meta.get("may_cut", []):
            may_cut[int(a) : int(b) + 1] = True
    phases = tuple((str(name), int(a), int(b)) for name, a, b in meta.get("phases", []))
    return JointTrajectory(
        np.asarray(times, dtype=float),
        pos,
        vel,
        phases=phases,
        may_cut=may_cut,
        label=str(meta.get("label", "")),
    )


def trajectory_cdr(traj: JointTrajectory, t_s: float = 0.0) -> bytes:
    """``trajectory_msg`` serialised by numpy (publish it as bytes): about 1 ms for 2000
    samples, where building and serialising rclpy objects takes about 30 ms."""

    return encode_trajectory(
        np.asarray(traj.times_s, dtype=float),
        np.asarray(traj.positions_rad, dtype=float),
        np.asarray(traj.velocities_rad_s, dtype=float),
        JOINTS,
        stamp_s=t_s,
    )


# --- base --------------------------------------------------------------------------------------


def pose_msg(pose: BasePose, frame_id: str = MAP_FRAME) -> Msg:
    """``geometry_msgs/PoseStamped`` of the base in the map frame."""
    return {
        "header": header(pose.stamp_s, frame_id),
        "pose": pose_fields(pose.x, pose.y, pose.z, pose.roll_rad, pose.pitch_rad, pose.yaw_rad),
    }


def base_pose_from_msg(msg: Any) -> BasePose:
    p = field(msg, "pose")
    pos = field(p, "position")
    roll, pitch, yaw = rpy_from_msg(field(p, "orientation"))
    return BasePose(
        float(field(pos, "x")),
        float(field(pos, "y")),
        float(field(pos, "z")),
        roll,
        pitch,
        yaw,
        header_seconds(msg),
    )


def twist_msg(v_m_s: float, omega_rad_s: float) -> Msg:
    """``geometry_msgs/Twist`` in base_link: forward speed and yaw rate."""
    return {
        "linear": {"x": float(v_m_s), "y": 0.0, "z": 0.0},
        "angular": {"x": 0.0, "y": 0.0, "z": float(omega_rad_s)},
    }


def twist_from_msg(msg: Any) -> tuple[float, float]:
    return float(field(field(msg, "linear"), "x")), float(field(field(msg, "angular"), "z"))


def path_msg(path: BasePath | None, t_s: float, frame_id: str = MAP_FRAME) -> Msg:
    """``nav_msgs/Path`` of a base path's waypoints (z 0); ``None`` gives the empty path, which
    says "no base path is running"."""
    poses = (
        []
        if path is None
        else [
            {"header": header(t_s, frame_id), "pose": pose_fields(x, y, 0.0, 0.0, 0.0, h)}
            for x, y, h in np.asarray(path.poses, dtype=float)
        ]
    )
    return {"header": header(t_s, frame_id), "poses": poses}


def base_path_from_msg(
    msg: Any,
    *,
    speed_limit_m_s: float,
    goal_tolerance_m: float = 0.2,
    goal_tolerance_rad: float = math.radians(3.0),
) -> BasePath | None:
    """A ``BasePath`` from a Path (``None`` if empty). Path carries no driving direction, so a
    waypoint is marked reverse when the next one lies behind its heading."""
    poses = []
    for ps in field(msg, "poses"):
        p = field(ps, "pose")
        pos = field(p, "position")
        poses.append(
            (
                float(field(pos, "x")),
                float(field(pos, "y")),
                rpy_from_msg(field(p, "orientation"))[2],
            )
        )
    if not poses:
        return None
    arr = np.array(poses, dtype=float)
    step = np.diff(arr[:, :2], axis=0)
    ahead = step[:, 0] * np.cos(arr[:-1, 2]) + step[:, 1] * np.sin(arr[:-1, 2])
    reverse = np.append(ahead < -1e-9, ahead[-1] < -1e-9 if len(ahead) else False)
    return BasePath(arr, reverse, speed_limit_m_s, goal_tolerance_m, goal_tolerance_rad)


# --- trucks ------------------------------------------------------------------------------------


def truck_bed_msg(bed: TruckBed, t_s: float, frame_id: str = MAP_FRAME) -> Msg:
    """A ``visualization_msgs/Marker`` CUBE of the bed, which carries the whole ``TruckBed``:
    centre and heading in ``pose`` (z half-way between floor and rails), length x width x
    (rail - floor) in ``scale``, the truck id in ``ns`` and the payloads as JSON in ``text``."""
    depth = max(bed.rail_z_m - bed.floor_z_m, 1e-3)
    payload = {
        "truck_id": bed.truck_id,
        "payload_t": bed.payload_t,
        "rated_payload_t": bed.rated_payload_t,
        "max_payload_t": bed.max_payload_t,
        "floor_z_m": bed.floor_z_m,
        "rail_z_m": bed.rail_z_m,
    }
    return {
        "header": header(t_s, frame_id),
        "ns": f"truck_bed/{bed.truck_id}",
        "id": 0,
        "type": MARKER_CUBE,
        "action": 0,
        "pose": pose_fields(
            bed.pose.x,
            bed.pose.y,
            (bed.floor_z_m + bed.rail_z_m) / 2,
            0.0,
            0.0,
            bed.pose.heading_rad,
        ),
        "scale": {"x": bed.length_m, "y": bed.width_m, "z": depth},
        "color": _rgba(0.85, 0.65, 0.1, 0.6),
        "text": json.dumps(payload),
    }


def truck_bed_gone_msg(truck_id: str, t_s: float, frame_id: str = MAP_FRAME) -> Msg:
    """The DELETE ``Marker`` for a truck's bed: the truck left the excavator (no bed spotted)."""
    msg = truck_bed_msg(
        TruckBed(truck_id, Pose2D(0.0, 0.0, 0.0), 1.0, 1.0, 0.0, 1.0), t_s, frame_id
    )
    msg["action"] = MARKER_DELETE
    return msg


def truck_bed_or_none(msg: Any) -> TruckBed | None:
    """The bed in a ``truck/bed`` marker, or None for a DELETE (the truck left)."""
    if int(field(msg, "action")) in (MARKER_DELETE, MARKER_DELETEALL):
        return None
    return truck_bed_from_msg(msg)


def truck_bed_from_msg(msg: Any) -> TruckBed:
    p = field(msg, "pose")
    pos = field(p, "position")
    scale = field(msg, "scale")
    try:
        extra = json.loads(str(field(msg, "text")) or "{}")
    except json.JSONDecodeError as exc:
        raise LinkError(f"truck bed marker text is not JSON: {exc}") from exc
    z, depth = float(field(pos, "z")), float(field(scale, "z"))
    return TruckBed(
        str(extra.get("truck_id", str(field(msg, "ns")).rsplit("/", 1)[-1])),
        Pose2D(
            float(field(pos, "x")), float(field(pos, "y")), rpy_from_msg(field(p, "orientation"))[2]
        ),
        float(field(scale, "x")),
        float(field(scale, "y")),
        float(extra.get("floor_z_m", z - depth / 2)),
        float(extra.get("rail_z_m", z + depth / 2)),
        float(extra.get("payload_t", 0.0)),
        float(extra.get("rated_payload_t", 0.0)),
        float(extra.get("max_payload_t", 0.0)),
    )


def truck_pose_msg(truck_id: str, pose: Pose2D, t_s: float, z_m: float = 0.0) -> Msg:
    """``geometry_msgs/PoseStamped`` of a truck (frame ``map``); the id is in the topic name."""
    del truck_id
    return {
        "header": header(t_s),
        "pose": pose_fields(pose.x, pose.y, z_m, 0.0, 0.0, pose.heading_rad),
    }


# --- plan markers ------------------------------------------------------------------------------


def _rgba(r: float, g: float, b: float, a: float = 1.0) -> Msg:
    return {"r": float(r), "g": float(g), "b": float(b), "a": float(a)}


LAYER_COLOURS = (
    (0.12, 0.47, 0.71),
    (1.0, 0.5, 0.05),
    (0.17, 0.63, 0.17),
    (0.84, 0.15, 0.16),
    (0.58, 0.4, 0.74),
    (0.55, 0.34, 0.29),
)


def _marker(t_s: float, ns: str, mid: int, mtype: int, **kw: Any) -> Msg:
    m = {
        "header": header(t_s),
        "ns": ns,
        "id": mid,
        "type": mtype,
        "action": 0,
        "pose": pose_fields(0, 0, 0, 0, 0, 0),
        "scale": {"x": 0.1, "y": 0.1, "z": 0.1},
        "color": _rgba(1, 1, 1),
        "frame_locked": False,
        "points": [],
        "text": "",
    }
    m.update(kw)
    return m


def _pt(x: float, y: float, z: float) -> Msg:
    return {"x": float(x), "y": float(y), "z": float(z)}


def plan_markers_msg(plan: Any, t_s: float) -> Msg:
    """``visualization_msgs/MarkerArray`` of a ``base.plan.Plan``: a DELETEALL, then each
    sub-task region outline (coloured by layer, at its target height) with its id, each route
    point as an arrow and the nominal base path as a line."""
    markers = [_marker(t_s, "", 0, MARKER_CUBE, action=MARKER_DELETEALL)]
    top = float(plan.task.top_height_m)
    for k, sub in enumerate(plan.subtasks):
        ring = [*sub.region.polygon_map, sub.region.polygon_map[0]]
        colour = _rgba(*LAYER_COLOURS[sub.layer % len(LAYER_COLOURS)])
        z = float(sub.target_height_m)
        markers.append(
            _marker(
                t_s,
                "regions",
                k,
                MARKER_LINE_STRIP,
                color=colour,
                scale={"x": 0.08, "y": 0.0, "z": 0.0},
                points=[_pt(x, y, z) for x, y in ring],
            )
        )
        cx, cy = np.mean(np.asarray(sub.region.polygon_map, dtype=float), axis=0)
        markers.append(
            _marker(
                t_s,
                "region_ids",
                k,
                MARKER_TEXT,
                text=sub.id,
                color=colour,
                pose=pose_fields(cx, cy, top + 0.5, 0, 0, 0),
                scale={"x": 0.0, "y": 0.0, "z": 0.6},
            )
        )
    path: list[Msg] = []
    for rp in plan.route_points:
        p = rp.pose
        markers.append(
            _marker(
                t_s,
                "route_points",
                rp.index,
                MARKER_ARROW,
                pose=pose_fields(p.x, p.y, top, 0, 0, p.heading_rad),
                scale={"x": 1.5, "y": 0.25, "z": 0.25},
                color=_rgba(0.9, 0.9, 0.2),
            )
        )
        for seg in rp.move.path:
            path.extend(_pt(q.x, q.y, top) for q in seg.sample(0.5))
    if len(path) > 1:
        markers.append(
            _marker(
                t_s,
                "base_path",
                0,
                MARKER_LINE_STRIP,
                points=path,
                scale={"x": 0.05, "y": 0.0, "z": 0.0},
                color=_rgba(0.8, 0.8, 0.8),
            )
        )
    return {"markers": markers}


# --- strings and tree status -------------------------------------------------------------------


def string_msg(text: str) -> Msg:
    """``std_msgs/String`` (tree XML, JSON payloads)."""
    return {"data": str(text)}


def float_msg(value: float) -> Msg:
    """``std_msgs/Float64`` (the bucket load estimate, m3)."""
    return {"data": float(value)}


def json_msg(body: Mapping[str, Any] | str) -> Msg:
    """``std_msgs/String`` holding JSON: tree status and KPIs."""
    return {"data": body if isinstance(body, str) else json.dumps(body, sort_keys=True)}


def json_from_msg(msg: Any) -> dict[str, Any]:
    try:
        body = json.loads(str(field(msg, "data")))
    except json.JSONDecodeError as exc:
        raise LinkError(f"expected a JSON std_msgs/String: {exc}") from exc
    if not isinstance(body, dict):
        raise LinkError("expected a JSON object in the std_msgs/String")
    return body


def tree_status(root: Any, t_s: float) -> dict[str, Any]:
    """The tree status digsite publishes each tick: root status, the running tip, and every
    node's status, parents before children (names need not be unique, so a list of pairs)."""
    tip = root.tip()
    return {
        "t": float(t_s),
        "root": root.name,
        "status": root.status.value,
        "tip": tip.name if tip is not None else None,
        "nodes": [[b.name, b.status.value] for b in _preorder(root)],
    }


def _preorder(node: Any) -> list[Any]:
    """Parents before children, iteratively (a recursive generator costs a call per level per
    node, and this runs every tick)."""
    out, stack = [], [node]
    while stack:
        n = stack.pop()
        out.append(n)
        stack.extend(reversed(getattr(n, "children", ())))
    return out


# --- rclpy messages ----------------------------------------------------------------------------


@cache
def ros_class(type_name: str) -> type:
    """The rclpy message class for ``"pkg/msg/Type"`` (or ``"pkg/Type"``)."""
    parts = type_name.split("/")
    module = importlib.import_module(f"{parts[0]}.msg")
    cls: type = getattr(module, parts[-1])
    return cls


_ARRAY_CODES = {
    "double": "d",
    "float": "f",
    "uint8": "B",
    "octet": "B",
    "int8": "b",
    "int16": "h",
    "uint16": "H",
    "int32": "i",
    "uint32": "I",
    "int64": "q",
    "uint64": "Q",
}
_INTS = {"int8", "uint8", "int16", "uint16", "int32", "uint32", "int64", "uint64", "octet", "char"}


def to_ros(type_name: str, data: Mapping[str, Any]) -> Any:
    """Fill the rclpy message ``type_name`` from the plain form the ``*_msg`` functions build."""
    cls, converters = _plan(type_name)
    return cls(**{name: converters[name](value) for name, value in data.items()})


@cache
def _plan(type_name: str) -> tuple[type, dict[str, Any]]:
    """The message class and one converter per field, worked out once per type: a 2000-point
    trajectory builds 4000 messages, so the per-field type parsing must not repeat."""
    cls = ros_class(type_name)
    fields: dict[str, str] = cls.get_fields_and_field_types()  # type: ignore[attr-defined]
    return cls, {name: _converter(ftype) for name, ftype in fields.items()}


def _converter(ftype: str) -> Any:
    if ftype.startswith("sequence<"):
        inner = ftype[len("sequence<") : -1].split(",")[0]
        if "/" in inner:
            return lambda value: [to_ros(inner, v) for v in value]
        code = _ARRAY_CODES.get(inner)
        if code is None:
            one = _converter(inner)
            return lambda value: [one(v) for v in value]
        return lambda value: _typed_array(code, value)
    if "/" in ftype:
        return lambda value: to_ros(ftype, value)
    if ftype in _INTS:
        return int
    if ftype in ("double", "float"):
        return float
    if ftype == "boolean":
        return bool
    return lambda value: value


def _typed_array(code: str, value: Any) -> array.array:
    if isinstance(value, array.array) and value.typecode == code:
        return value
    if isinstance(value, bytes | bytearray | memoryview) and code == "B":
        return array.array("B", value)
    return array.array(code, np.asarray(value, dtype=np.dtype(code)).tobytes())
