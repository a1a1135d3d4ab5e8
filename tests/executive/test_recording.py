"""MCAP recordings read back by two independent readers: rosbags (its own CDR and .msg parser)
and the mcap library."""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np
import pytest

from app.recording import Recorder
from app.ros import conversions as cv
from base.errors import InputError
from base.geometry import Pose2D
from skills.machine_port import (
    BasePath,
    BasePose,
    JointState,
    JointTrajectory,
    Observation,
    PointCloud,
    TruckBed,
)

RNG = np.random.default_rng(11)
CLOUD = RNG.normal(size=(700, 3)).astype(np.float32)
HEIGHTS = RNG.normal(size=(20, 30))


@pytest.fixture(scope="module")
def plan():
    from app.commands.plan import make_plan

    return make_plan("examples/paper_trench.yaml", None, [])


def _trajectory() -> JointTrajectory:
    t = np.linspace(0, 3, 301)
    pos = np.stack([0.1 * t, -0.2 * t, 0.3 * np.sin(t), -1.0 - 0.1 * t], axis=1)
    return JointTrajectory(
        t,
        pos,
        np.gradient(pos, t, axis=0),
        phases=(("drag", 0, 300),),
        may_cut=np.ones(301, bool),
        label="dig",
    )


@pytest.fixture(scope="module")
def recording(tmp_path_factory, plan) -> Path:
    path = tmp_path_factory.mktemp("rec") / "run.mcap"
    with Recorder(path) as rec:
        rec.metadata("digsite", {"scenario": "test", "seed": 3})
        rec.tree_xml(0.0, "exc1", '<root BTCPP_format="4"/>')
        rec.markers(0.0, "exc1", plan)
        rec.terrain_snapshot(0.0, HEIGHTS, (-5.0, 2.0), 0.25)
        rec.truck_bed(0.0, "exc1", TruckBed("t1", Pose2D(8, 1, 0.5), 6.0, 2.5, 1.0, 2.6, 3.0))
        rec.joint_trajectory(0.5, "exc1", _trajectory())
        rec.path(0.5, "exc2", BasePath(np.array([[0, 0, 0], [2, 0, 0.1]]), np.zeros(2, bool), 0.5))
        for k in range(50):
            t = 0.1 * k
            for mid in ("exc1", "exc2"):
                js = JointState((0.01 * k, 0.0, 0.0, -1.0), (0.1, 0.0, 0.0, 0.0), t)
                pose = BasePose(0.1 * k, 0.0, 0.0, 0.0, 0.0, 0.05 * k, t)
                cloud = PointCloud(CLOUD + k, t - t % 0.5)  # a new scan every 0.5 s
                rec.observation(mid, Observation(t, pose, js, cloud, 0.1 * k))
            rec.cmd_vel(t, "exc2", 0.4, 0.01)
            rec.tree_status(t, "exc1", {"t": t, "status": "RUNNING", "tip": "dig"})
            rec.truck_pose(t, "t1", Pose2D(20 - k * 0.2, 5, math.pi))
        rec.path(5.0, "exc2", None)
        rec.terrain_snapshot(5.0, HEIGHTS - 0.5, (-5.0, 2.0), 0.25)
        rec.kpis(
            5.0,
            {
                "loaded_t": 12.5,
                "trucks": 1,
                "name": "site",
                "match_factor": None,
                "excavator_utilisation": {"exc1": 0.75, "exc2": None},
            },
        )
        counts = dict(rec.counts)
    assert counts["/exc1/joint_states"] == 50
    return path


EXPECTED_COUNTS = {
    "/exc1/joint_states": 50,
    "/exc2/joint_states": 50,
    "/exc1/pose": 50,
    "/exc2/pose": 50,
    "/exc2/bucket_load": 50,
    "/exc1/points": 10,
    "/exc2/points": 10,
    "/exc1/bucket_load": 50,
    "/exc1/joint_trajectory": 1,
    "/exc1/joint_trajectory/meta": 1,
    "/exc2/cmd_vel": 50,
    "/exc2/plan/path": 2,
    "/exc1/plan/markers": 1,
    "/exc1/tree/xml": 1,
    "/exc1/tree/status": 50,
    "/exc1/truck/bed": 1,
    "/site/terrain": 2,
    "/site/trucks/t1/pose": 50,
    "/site/kpis": 1,
    "/site/kpi/loaded_t": 1,
    "/site/kpi/trucks": 1,
    "/site/kpi/excavator_utilisation/exc1": 1,
}


def _rosbags_messages(path: Path) -> dict[str, list[tuple[int, object]]]:
    from rosbags.highlevel import AnyReader

    out: dict[str, list[tuple[int, object]]] = {}
    with AnyReader([path]) as reader:
        types = {c.topic: c.msgtype for c in reader.connections}
        assert types["/exc1/points"] == "sensor_msgs/msg/PointCloud2"
        assert types["/exc1/plan/markers"] == "visualization_msgs/msg/MarkerArray"
        for conn, t_ns, raw in reader.messages():
            out.setdefault(conn.topic, []).append((t_ns, reader.deserialize(raw, conn.msgtype)))
    return out


def test_rosbags_reads_every_topic_and_count(recording):
    msgs = _rosbags_messages(recording)
    assert {k: len(v) for k, v in msgs.items()} == EXPECTED_COUNTS


def test_rosbags_message_contents(recording, plan):
    msgs = _rosbags_messages(recording)
    t_ns, cloud = msgs["/exc1/points"][3]
    assert t_ns == 1_500_000_000
    assert np.array_equal(cv.points_from_cloud(cloud), CLOUD + 15)
    js = cv.joint_state_from_msg(msgs["/exc2/joint_states"][7][1])
    assert js.position_rad == (0.07, 0.0, 0.0, -1.0) and js.stamp_s == pytest.approx(0.7)
    pose = cv.base_pose_from_msg(msgs["/exc1/pose"][20][1])
    assert (pose.x, pose.yaw_rad) == pytest.approx((2.0, 1.0))
    traj_msg = msgs["/exc1/joint_trajectory"][0][1]
    meta = json.loads(msgs["/exc1/joint_trajectory/meta"][0][1].data)
    traj = cv.trajectory_from_msg(traj_msg, meta)
    assert np.array_equal(traj.positions_rad, _trajectory().positions_rad)
    assert traj.label == "dig" and traj.may_cut is not None and traj.may_cut.all()
    markers = msgs["/exc1/plan/markers"][0][1].markers
    assert len([m for m in markers if m.ns == "regions"]) == len(plan.subtasks)
    assert json.loads(msgs["/exc1/tree/status"][-1][1].data)["tip"] == "dig"
    bed = cv.truck_bed_from_msg(msgs["/exc1/truck/bed"][0][1])
    assert (bed.truck_id, bed.rail_z_m, bed.payload_t) == ("t1", 2.6, 3.0)
    assert len(msgs["/exc2/plan/path"][0][1].poses) == 2
    assert len(msgs["/exc2/plan/path"][1][1].poses) == 0
    assert msgs["/site/kpi/loaded_t"][0][1].data == 12.5


def test_terrain_snapshots_round_trip(recording):
    msgs = _rosbags_messages(recording)
    first, last = msgs["/site/terrain"][0][1], msgs["/site/terrain"][-1][1]
    heights, origin, res = cv.grid_from_cloud(first)
    assert np.allclose(heights, HEIGHTS, atol=1e-6)
    assert origin == pytest.approx((-5.0, 2.0)) and res == pytest.approx(0.25)
    assert np.allclose(cv.grid_from_cloud(last)[0], HEIGHTS - 0.5, atol=1e-6)


def test_mcap_reader_sees_ros2_profile_and_schemas(recording):
    from mcap.reader import make_reader
    from mcap_ros2.decoder import DecoderFactory

    with recording.open("rb") as f:
        reader = make_reader(f, decoder_factories=[DecoderFactory()])
        assert reader.get_header().profile == "ros2"
        summary = reader.get_summary()
        assert summary is not None
        assert {s.encoding for s in summary.schemas.values()} == {"ros2msg"}
        assert {c.message_encoding for c in summary.channels.values()} == {"cdr"}
        counts = {
            summary.channels[cid].topic: n
            for cid, n in summary.statistics.channel_message_counts.items()
        }
        assert counts == EXPECTED_COUNTS
        assert summary.statistics.message_end_time == 5_000_000_000
        meta = {m.name: m.metadata for m in reader.iter_metadata()}
        assert meta["digsite"] == {"scenario": "test", "seed": "3"}
        for _, channel, _, decoded in reader.iter_decoded_messages(topics=["/exc1/tree/xml"]):
            assert decoded.data == '<root BTCPP_format="4"/>' and channel.topic.endswith("xml")


def test_schema_text_matches_the_installed_jazzy_definitions():
    """The embedded texts are the ones the ros-jazzy wheels ship (regenerate if this fails)."""
    import sys

    from app.ros_msgs import msg_text
    from app.ros_msgs.definitions import MSG_TEXT

    share = Path(sys.prefix) / "share"
    for name in MSG_TEXT:
        pkg, _, typ = name.split("/")
        assert (share / pkg / "msg" / f"{typ}.msg").read_text() == msg_text(name), name


def test_recorder_wants_an_mcap_path(tmp_path):
    with pytest.raises(InputError, match=r"\.mcap"):
        Recorder(tmp_path / "run.bag")


def test_replay_prints_topics_and_redraws_the_report(recording, tmp_path, capsys):
    from app.cli import main

    assert main(["replay", str(recording), "--json", "--report", str(tmp_path / "r")]) == 0
    out = capsys.readouterr().out
    body = json.loads(out[: out.index("\nwrote ")])
    assert body["profile"] == "ros2" and body["duration_s"] == pytest.approx(5.0)
    assert {t["topic"]: t["count"] for t in body["topics"]} == EXPECTED_COUNTS
    for name in ("summary.json", "terrain.png", "trajectories.png", "tree_status.png", "kpis.json"):
        assert (tmp_path / "r" / name).stat().st_size > 0, name
    assert json.loads((tmp_path / "r" / "kpis.json").read_text())["loaded_t"] == 12.5


def test_replay_of_a_missing_or_foreign_file_is_a_clear_error(tmp_path, capsys):
    from app.cli import main

    assert main(["replay", str(tmp_path / "none.mcap")]) == 2
    (tmp_path / "x.mcap").write_bytes(b"not an mcap file")
    assert main(["replay", str(tmp_path / "x.mcap")]) == 2
    err = capsys.readouterr().err
    assert "no such recording" in err and "not a readable MCAP file" in err
    assert "Traceback" not in err


def test_cloud_period_thins_recorded_scans(tmp_path):
    from rosbags.highlevel import AnyReader

    path = tmp_path / "thin.mcap"
    with Recorder(path, cloud_period_s=1.0) as rec:
        for k in range(50):  # a scan every 0.1 s for 5 s
            t = 0.1 * k
            obs = Observation(
                t,
                BasePose(0, 0, 0, 0, 0, 0, t),
                JointState((0.0,) * 4, (0.0,) * 4, t),
                PointCloud(CLOUD, t),
                0.0,
            )
            rec.observation("exc1", obs)
    with AnyReader([path]) as reader:
        stamps = [t for c, t, _ in reader.messages() if c.topic == "/exc1/points"]
    assert [round(s * 1e-9, 6) for s in stamps] == [0.0, 1.0, 2.0, 3.0, 4.0]


def test_foxglove_layout_uses_the_recorded_topics():
    import re

    from app.ros.topics import EXCAVATOR_TOPICS

    layout = json.loads((Path(__file__).parents[2] / "docs" / "foxglove-layout.json").read_text())
    panels = layout["configById"]
    used = set(panels["3D!digsite"]["topics"])
    for panel in panels.values():
        if "topicPath" in panel:
            used.add(panel["topicPath"].split(".")[0])
        used.update(p["value"].split(".")[0] for p in panel.get("paths", []))
    patterns = [rf"/[a-z]\w*/{re.escape(rel)}" for rel in EXCAVATOR_TOPICS] + [
        r"/site/terrain",
        r"/site/kpis",
        r"/site/kpi(/[a-z]\w*)+",
        r"/site/trucks/[a-z]\w*/pose",
    ]
    unknown = [t for t in used if not any(re.fullmatch(p, t) for p in patterns)]
    assert not unknown
    assert {"/site/terrain", "/exc1/plan/markers", "/exc1/points"} <= used


def test_every_panel_in_the_layout_tree_is_configured():
    layout = json.loads((Path(__file__).parents[2] / "docs" / "foxglove-layout.json").read_text())

    def leaves(node):
        return [node] if isinstance(node, str) else leaves(node["first"]) + leaves(node["second"])

    assert sorted(leaves(layout["layout"])) == sorted(layout["configById"])
