"""The numpy JointTrajectory CDR codec agrees with rclpy's own serialisation, both ways."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st
from rclpy.serialization import deserialize_message, serialize_message

from app.ros import conversions as cv
from app.ros.cdr import decode_trajectory, encode_trajectory
from base.errors import LinkError

TYPE = "trajectory_msgs/msg/JointTrajectory"


def _rclpy_message(times, pos, vel, names, stamp_s, frame):
    points = [
        {
            "positions": pos[i].tolist(),
            "velocities": [] if vel is None else vel[i].tolist(),
            "time_from_start": cv.stamp(float(times[i])),
        }
        for i in range(len(times))
    ]
    return cv.to_ros(
        TYPE, {"header": cv.header(stamp_s, frame), "joint_names": names, "points": points}
    )


@given(
    st.integers(0, 40),
    st.integers(1, 7),
    st.booleans(),
    st.text("abc_", max_size=9),
    st.lists(st.text("xyz", min_size=1, max_size=6), min_size=7, max_size=7),
    st.floats(0, 1e5),
)
def test_rclpy_reads_what_numpy_writes_and_back(n, j, with_vel, frame, names, stamp_s):
    rng = np.random.default_rng(n * 10 + j)
    names = names[:j]
    times = np.cumsum(rng.uniform(0.001, 0.5, n))
    pos, vel = rng.normal(size=(n, j)), (rng.normal(size=(n, j)) if with_vel else None)
    ours = encode_trajectory(times, pos, vel, names, stamp_s=stamp_s, frame_id=frame)
    theirs = _rclpy_message(times, pos, vel, names, stamp_s, frame)
    assert deserialize_message(ours, cv.ros_class(TYPE)) == theirs
    stamp, got_names, got_t, got_pos, got_vel = decode_trajectory(serialize_message(theirs))
    assert stamp == pytest.approx(stamp_s, abs=1e-9) and got_names == names
    assert np.allclose(got_t, times, atol=1e-9) and np.array_equal(got_pos, pos.reshape(n, j))
    if with_vel and n:
        assert np.array_equal(got_vel, vel)
    else:
        assert got_vel is None or n == 0


def test_trajectory_cdr_round_trip_through_conversions():
    t = np.linspace(0, 20, 2001)
    pos = np.stack([np.sin(t), np.cos(t), t / 20, -t / 10], axis=1)
    from skills.machine_port import JointTrajectory

    traj = JointTrajectory(t, pos, np.gradient(pos, t, axis=0), label="x")
    back = cv.trajectory_from_cdr(cv.trajectory_cdr(traj))
    assert np.array_equal(back.positions_rad, pos) and np.allclose(back.times_s, t, atol=1e-9)
    assert np.array_equal(back.velocities_rad_s, traj.velocities_rad_s)


def test_garbage_is_a_link_error():
    with pytest.raises(LinkError):
        decode_trajectory(b"\x00\x01\x00\x00\xff\xff")
    with pytest.raises(LinkError, match="little-endian"):
        decode_trajectory(b"\x00\x00\x00\x00" + b"\x00" * 40)


def test_irregular_messages_take_the_general_path():
    """Accelerations on some points (a real planner's output) still decode exactly."""
    rng = np.random.default_rng(4)
    names = ["swing", "boom", "stick", "bucket"]
    pos, vel = rng.normal(size=(5, 4)), rng.normal(size=(5, 4))
    points = [
        {
            "positions": pos[i].tolist(),
            "velocities": vel[i].tolist(),
            "accelerations": [0.5] * 4 if i % 2 else [],
            "time_from_start": cv.stamp(0.1 * (i + 1)),
        }
        for i in range(5)
    ]
    msg = cv.to_ros(TYPE, {"header": cv.header(0.0, ""), "joint_names": names, "points": points})
    _, _, times, got_pos, got_vel = decode_trajectory(serialize_message(msg))
    assert np.allclose(times, 0.1 * np.arange(1, 6)) and np.array_equal(got_pos, pos)
    assert np.array_equal(got_vel, vel)
