"""Round trips through ``app.ros.conversions``, in plain form and as real rclpy messages."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

from app.ros import conversions as cv
from base.errors import LinkError
from base.geometry import Pose2D
from skills.machine_port import BasePath, BasePose, JointState, JointTrajectory, TruckBed

angles = st.floats(-3.1, 3.1)


def test_stamp_round_trip_and_negative_time():
    for t in (0.0, 1.5, 12345.000000001, -0.25):
        s = cv.stamp(t)
        assert 0 <= s["nanosec"] < 1_000_000_000
        assert cv.seconds(s) == pytest.approx(t, abs=1e-9)


@given(angles, st.floats(-1.5, 1.5), angles)
def test_quaternion_round_trip(roll, pitch, yaw):
    q = cv.quaternion_from_rpy(roll, pitch, yaw)
    assert math.fsum(c * c for c in q) == pytest.approx(1.0)
    r2, p2, y2 = cv.rpy_from_quaternion(*q)
    # compare rotations, not angles: near gimbal lock roll and yaw trade off
    assert np.allclose(_matrix(r2, p2, y2), _matrix(roll, pitch, yaw), atol=1e-7)


def _matrix(r, p, y):
    cr, sr, cp, sp, cy, sy = (
        math.cos(r),
        math.sin(r),
        math.cos(p),
        math.sin(p),
        math.cos(y),
        math.sin(y),
    )
    rz = np.array([[cy, -sy, 0], [sy, cy, 0], [0, 0, 1]])
    ry = np.array([[cp, 0, sp], [0, 1, 0], [-sp, 0, cp]])
    rx = np.array([[1, 0, 0], [0, cr, -sr], [0, sr, cr]])
    return rz @ ry @ rx


def test_yaw_only_quaternion_matches_textbook():
    x, y, z, w = cv.quaternion_from_rpy(0.0, 0.0, math.pi / 2)
    assert (x, y) == (0.0, 0.0)
    assert z == pytest.approx(math.sqrt(0.5)) and w == pytest.approx(math.sqrt(0.5))


def test_zero_quaternion_is_a_link_error():
    with pytest.raises(LinkError, match="norm"):
        cv.rpy_from_quaternion(0, 0, 0, 0)


def test_point_cloud_round_trip_bytes_exact():
    rng = np.random.default_rng(3)
    pts = rng.normal(size=(1000, 3)).astype(np.float32)
    msg = cv.point_cloud_msg(pts, 4.25)
    assert msg["width"] == 1000 and msg["row_step"] == 12000 and len(msg["data"]) == 12000
    assert msg["is_dense"]
    back = cv.points_from_cloud(msg)
    assert back.dtype == np.float32 and np.array_equal(back, pts)
    cloud = cv.cloud_from_msg(msg)
    assert cloud.stamp_s == 4.25 and cloud.dropped_invalid == 0


def test_cloud_drops_nan_and_counts():
    pts = np.array([[0, 0, 0], [np.nan, 1, 1], [1, 2, np.inf], [3, 4, 5]], dtype=np.float32)
    msg = cv.point_cloud_msg(pts, 0.0)
    assert not msg["is_dense"]
    cloud = cv.cloud_from_msg(msg)
    assert cloud.dropped_invalid == 2
    assert np.array_equal(cloud.points_map, pts[[0, 3]])


def test_cloud_in_another_frame_is_refused():
    msg = cv.point_cloud_msg(np.zeros((2, 3)), 0.0, frame_id="lidar")
    with pytest.raises(LinkError, match="frame 'lidar'"):
        cv.cloud_from_msg(msg)


def test_points_from_foreign_layout():
    """A cloud as a real driver sends it: float64 xyz, extra intensity field, row padding."""
    rng = np.random.default_rng(5)
    rows, cols = 3, 7
    pts = rng.normal(size=(rows, cols, 3))
    dtype = np.dtype(
        {
            "names": ["intensity", "x", "y", "z"],
            "formats": ["<f4", "<f8", "<f8", "<f8"],
            "offsets": [0, 8, 16, 24],
            "itemsize": 40,
        }
    )
    rec = np.zeros((rows, cols), dtype=dtype)
    rec["x"], rec["y"], rec["z"] = pts[..., 0], pts[..., 1], pts[..., 2]
    row_step = cols * 40 + 16
    buf = np.zeros((rows, row_step), dtype=np.uint8)
    buf[:, : cols * 40] = rec.view(np.uint8).reshape(rows, -1)
    msg = {
        "header": cv.header(0.0),
        "height": rows,
        "width": cols,
        "is_bigendian": False,
        "point_step": 40,
        "row_step": row_step,
        "data": buf.tobytes(),
        "is_dense": True,
        "fields": [
            {"name": "intensity", "offset": 0, "datatype": 7, "count": 1},
            *(
                {"name": n, "offset": 8 * (i + 1), "datatype": 8, "count": 1}
                for i, n in enumerate("xyz")
            ),
        ],
    }
    assert np.allclose(cv.points_from_cloud(msg), pts.reshape(-1, 3).astype(np.float32))


def test_cloud_without_z_is_refused():
    msg = cv.point_cloud_msg(np.zeros((2, 3)), 0.0)
    msg["fields"] = msg["fields"][:2]
    with pytest.raises(LinkError, match="no field"):
        cv.points_from_cloud(msg)


def test_truncated_cloud_is_refused():
    msg = cv.point_cloud_msg(np.zeros((4, 3)), 0.0)
    msg["data"] = msg["data"][:20]
    with pytest.raises(LinkError, match="bytes"):
        cv.points_from_cloud(msg)


def test_grid_cloud_round_trip():
    h = np.arange(12, dtype=float).reshape(3, 4) * 0.1
    h[1, 2] = np.nan
    msg = cv.grid_cloud_msg(h, (10.0, -5.0), 0.5, 1.0)
    assert (msg["height"], msg["width"]) == (3, 4) and not msg["is_dense"]
    heights, origin, res = cv.grid_from_cloud(msg)
    assert np.allclose(heights, h.astype(np.float32), equal_nan=True)
    assert origin == pytest.approx((10.0, -5.0)) and res == pytest.approx(0.5)


def test_joint_state_round_trip_and_reordering():
    js = JointState((0.1, -0.2, 0.3, -1.4), (0.01, 0.02, -0.03, 0.0), 7.5)
    back = cv.joint_state_from_msg(cv.joint_state_msg(js))
    assert back == js
    msg = cv.joint_state_msg(js)
    msg["name"] = ["bucket", "stick", "boom", "swing"]
    msg["position"] = [-1.4, 0.3, -0.2, 0.1]
    msg["velocity"] = []
    back = cv.joint_state_from_msg(msg)
    assert back.position_rad == js.position_rad and back.velocity_rad_s == (0.0,) * 4


def test_joint_state_missing_joint_is_refused():
    msg = cv.joint_state_msg(JointState((0.0,) * 4, (0.0,) * 4, 0.0))
    msg["name"] = ["swing", "boom", "stick", "teeth"]
    with pytest.raises(LinkError, match="bucket"):
        cv.joint_state_from_msg(msg)


def _trajectory(n=50, cut=True):
    t = np.linspace(0.0, 2.0, n)
    pos = np.stack([np.sin(t), np.cos(t), t * 0.1, -t], axis=1)
    vel = np.gradient(pos, t, axis=0)
    may_cut = np.zeros(n, dtype=bool)
    may_cut[10:20] = True
    may_cut[30:35] = True
    return JointTrajectory(
        t,
        pos,
        vel,
        phases=(("penetrate", 0, 19), ("lift", 20, n - 1)),
        may_cut=may_cut if cut else None,
        label="dig-3",
    )


def test_trajectory_round_trip_with_meta():
    traj = _trajectory()
    msg = cv.trajectory_msg(traj)
    meta = json.loads(cv.trajectory_meta(traj)["data"])
    assert cv.meta_matches(meta, 50, 2.0)
    back = cv.trajectory_from_msg(msg, meta)
    assert np.allclose(back.times_s, traj.times_s, atol=1e-9)
    assert np.array_equal(back.positions_rad, traj.positions_rad)
    assert np.array_equal(back.velocities_rad_s, traj.velocities_rad_s)
    assert np.array_equal(back.may_cut, traj.may_cut)
    assert back.phases == traj.phases and back.label == "dig-3"
    no_cut = cv.trajectory_from_msg(
        msg, json.loads(cv.trajectory_meta(_trajectory(cut=False))["data"])
    )
    assert no_cut.may_cut is None


def test_trajectory_meta_does_not_match_other_trajectory():
    meta = json.loads(cv.trajectory_meta(_trajectory(50))["data"])
    assert not cv.meta_matches(meta, 60, 2.0) and not cv.meta_matches(meta, 50, 2.5)


def test_trajectory_without_velocities_is_differentiated():
    traj = _trajectory()
    msg = cv.trajectory_msg(traj)
    for p in msg["points"]:
        p["velocities"] = []
    back = cv.trajectory_from_msg(msg)
    assert np.allclose(back.velocities_rad_s, traj.velocities_rad_s, atol=1e-9)


def test_trajectory_with_time_going_back_is_refused():
    msg = cv.trajectory_msg(_trajectory())
    msg["points"][5]["time_from_start"] = cv.stamp(0.0)
    with pytest.raises(LinkError, match="increase"):
        cv.trajectory_from_msg(msg)


@given(
    st.floats(-100, 100),
    st.floats(-100, 100),
    st.floats(-5, 5),
    st.floats(-0.3, 0.3),
    st.floats(-0.3, 0.3),
    angles,
)
def test_pose_round_trip(x, y, z, roll, pitch, yaw):
    pose = BasePose(x, y, z, roll, pitch, yaw, 3.0)
    back = cv.base_pose_from_msg(cv.pose_msg(pose))
    assert (back.x, back.y, back.z, back.stamp_s) == (x, y, z, 3.0)
    assert (back.roll_rad, back.pitch_rad) == pytest.approx((roll, pitch), abs=1e-9)
    assert math.remainder(back.yaw_rad - yaw, 2 * math.pi) == pytest.approx(0.0, abs=1e-9)


def test_twist_round_trip():
    assert cv.twist_from_msg(cv.twist_msg(0.7, -0.2)) == (0.7, -0.2)


def test_base_path_round_trip_infers_reverse():
    poses = np.array(
        [[0, 0, 0], [1, 0, 0], [2, 0, 0], [1.5, 0.0, 0.0], [1.0, 0.0, 0.0]], dtype=float
    )
    reverse = np.array([False, False, True, True, True])
    path = BasePath(poses, reverse, 0.4)
    back = cv.base_path_from_msg(cv.path_msg(path, 2.0), speed_limit_m_s=0.4)
    assert back is not None
    assert np.allclose(back.poses, poses)
    assert back.reverse.tolist() == reverse.tolist()
    assert cv.base_path_from_msg(cv.path_msg(None, 2.0), speed_limit_m_s=0.4) is None


def test_truck_bed_round_trip():
    bed = TruckBed("t3", Pose2D(12.0, -4.0, 0.6), 6.5, 2.8, 1.2, 2.9, 11.0, 20.0, 24.0)
    msg = cv.truck_bed_msg(bed, 5.0)
    assert msg["type"] == cv.MARKER_CUBE and msg["scale"]["z"] == pytest.approx(1.7)
    back = cv.truck_bed_from_msg(msg)
    assert back.truck_id == "t3" and back.length_m == 6.5 and back.width_m == 2.8
    assert (back.floor_z_m, back.rail_z_m, back.payload_t) == (1.2, 2.9, 11.0)
    assert back.pose.heading_rad == pytest.approx(0.6)


@pytest.fixture(scope="module")
def plan():
    from app.commands.plan import make_plan

    return make_plan("examples/paper_trench.yaml", None, [])


def test_plan_markers(plan):
    msg = cv.plan_markers_msg(plan, 1.0)
    markers = msg["markers"]
    assert markers[0]["action"] == cv.MARKER_DELETEALL
    regions = [m for m in markers if m["ns"] == "regions"]
    arrows = [m for m in markers if m["ns"] == "route_points"]
    assert len(regions) == len(plan.subtasks) and len(arrows) == len(plan.route_points)
    first = regions[0]["points"]
    assert first[0] == first[-1]  # closed outline
    assert first[0]["z"] == pytest.approx(plan.subtasks[0].target_height_m)


def test_tree_status_of_a_py_trees_tree():
    import py_trees

    root = py_trees.composites.Sequence(
        "root",
        memory=True,
        children=[py_trees.behaviours.Success("a"), py_trees.behaviours.Running("b")],
    )
    root.tick_once()
    body = cv.tree_status(root, 2.0)
    assert body["status"] == "RUNNING" and body["tip"] == "b"
    assert body["nodes"] == [["root", "RUNNING"], ["a", "SUCCESS"], ["b", "RUNNING"]]
    assert cv.json_from_msg(cv.json_msg(body)) == body


# --- into real rclpy messages ------------------------------------------------------------------


def test_to_ros_builds_real_messages(plan):
    from rclpy.serialization import deserialize_message, serialize_message

    pts = np.random.default_rng(1).normal(size=(500, 3)).astype(np.float32)
    cases = {
        "sensor_msgs/msg/PointCloud2": cv.point_cloud_msg(pts, 1.0),
        "sensor_msgs/msg/JointState": cv.joint_state_msg(
            JointState((0.1, 0.2, 0.3, 0.4), (0.0,) * 4, 1.0)
        ),
        "geometry_msgs/msg/PoseStamped": cv.pose_msg(BasePose(1, 2, 3, 0.1, 0.2, 0.3, 1.0)),
        "trajectory_msgs/msg/JointTrajectory": cv.trajectory_msg(_trajectory()),
        "geometry_msgs/msg/Twist": cv.twist_msg(0.5, 0.1),
        "nav_msgs/msg/Path": cv.path_msg(BasePath(np.zeros((3, 3)), np.zeros(3, bool), 0.5), 1.0),
        "visualization_msgs/msg/MarkerArray": cv.plan_markers_msg(plan, 1.0),
        "visualization_msgs/msg/Marker": cv.truck_bed_msg(
            TruckBed("t1", Pose2D(0, 0, 0), 6, 3, 1, 2), 0.0
        ),
        "std_msgs/msg/String": cv.string_msg("<root/>"),
    }
    for type_name, data in cases.items():
        msg = cv.to_ros(type_name, data)
        again = deserialize_message(serialize_message(msg), cv.ros_class(type_name))
        assert _close(_plain(again), _plain(msg)), type_name
    cloud = cv.to_ros("sensor_msgs/msg/PointCloud2", cases["sensor_msgs/msg/PointCloud2"])
    assert np.array_equal(cv.points_from_cloud(cloud), pts)
    traj = cv.trajectory_from_msg(
        cv.to_ros(
            "trajectory_msgs/msg/JointTrajectory", cases["trajectory_msgs/msg/JointTrajectory"]
        )
    )
    assert np.array_equal(traj.positions_rad, _trajectory().positions_rad)


def _plain(msg):
    """A message as nested lists and floats (colours are float32, so compare approximately)."""
    if hasattr(msg, "get_fields_and_field_types"):
        return [_plain(getattr(msg, name)) for name in msg.get_fields_and_field_types()]
    if isinstance(msg, list | tuple):
        return [_plain(v) for v in msg]
    if hasattr(msg, "tolist"):
        return msg.tolist()
    return msg


def _close(a, b):
    if isinstance(a, list) and isinstance(b, list):
        return len(a) == len(b) and all(_close(x, y) for x, y in zip(a, b, strict=True))
    if isinstance(a, float) or isinstance(b, float):
        return a == pytest.approx(b, rel=1e-6, abs=1e-7)
    return a == b
