"""``digsite run --record``: a short truck-mode run recorded as MCAP and read back with rosbags
(its own .msg parser and CDR decoder), then summarised and redrawn by ``digsite replay``."""

from __future__ import annotations

import json
import subprocess
from pathlib import Path

import numpy as np
import pytest

from executive.journal import Journal
from tests.executive.run_helpers import digsite, tiny_pile


def _run(tmp: Path, name: str, *extra: str) -> dict:
    proc = digsite(
        "run",
        str(tiny_pile(tmp, truck=True)),
        "--resolution",
        "0.2",
        "--out",
        str(tmp / name),
        "--json",
        *extra,
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
    )
    out, err = proc.communicate(timeout=120)
    assert out, err
    return json.loads(out)


@pytest.fixture(scope="module")
def recorded(tmp_path_factory):
    tmp = tmp_path_factory.mktemp("record")
    summary = _run(tmp, "run", "--record", str(tmp / "run.mcap"))
    assert summary["status"] == "SUCCESS", summary["reason"]
    return tmp, summary


@pytest.fixture(scope="module")
def messages(recorded):
    from rosbags.highlevel import AnyReader

    tmp, _ = recorded
    out: dict[str, list[tuple[float, object]]] = {}
    with AnyReader([tmp / "run.mcap"]) as reader:
        for conn, t_ns, raw in reader.messages():
            out.setdefault(conn.topic, []).append(
                (t_ns * 1e-9, reader.deserialize(raw, conn.msgtype))
            )
    return out


def test_every_tick_records_state_and_tree_status(recorded, messages):
    _, summary = recorded
    ticks = round(summary["sim_time_s"] / 0.1) + 1
    for rel in ("joint_states", "pose", "bucket_load", "tree/status"):
        assert len(messages[f"/exc1/{rel}"]) == ticks, rel
    scans = messages["/exc1/points"]
    assert abs(len(scans) - summary["sim_time_s"]) <= 2  # one a second
    assert scans[0][1].width > 1000  # the simulated LiDAR's scan, in the map frame
    statuses = [json.loads(m.data) for _, m in messages["/exc1/tree/status"]]
    assert statuses[-1]["status"] == "SUCCESS" and statuses[0]["status"] == "RUNNING"
    assert {"t", "root", "tip", "nodes"} <= statuses[0].keys()
    assert any(s["tip"] and s["tip"].startswith("dig") for s in statuses)


def test_commands_are_recorded_as_the_tree_started_them(recorded, messages):
    tmp, _ = recorded
    starts = [
        e
        for e in Journal(tmp / "run", create=False).events("primitive")
        if e["name"] in ("dig", "dump")
    ]
    assert len(messages["/exc1/joint_trajectory"]) == len(starts)
    assert len(messages["/exc1/joint_trajectory/meta"]) == len(starts)
    traj = messages["/exc1/joint_trajectory"][0][1]
    assert list(traj.joint_names) == ["swing", "boom", "stick", "bucket"] and traj.points
    paths = [m for _, m in messages["/exc1/plan/path"]]
    assert len(paths[0].poses) > 1 and len(paths[-1].poses) == 0  # driven, then ended
    assert len(messages["/exc1/cmd_vel"]) > 10  # the MPC's commands while driving


def test_tree_xml_markers_trucks_and_kpis(recorded, messages):
    tmp, summary = recorded
    ((_, xml),) = messages["/exc1/tree/xml"]
    assert xml.data == (tmp / "run" / "tree.xml").read_text()
    ((_, markers),) = messages["/exc1/plan/markers"]
    assert {m.ns for m in markers.markers} >= {"regions", "route_points"}
    beds = [json.loads(m.text) for _, m in messages["/exc1/truck/bed"] if m.action == 0]
    assert beds and beds[-1]["payload_t"] > beds[0]["payload_t"]  # the bed fills pass by pass
    assert len(messages["/site/trucks/truck1/pose"]) >= summary["sim_time_s"] - 1
    ((_, kpis),) = messages["/site/kpis"]
    body = json.loads(kpis.data)
    assert body["volume_removed_m3"] == summary["volume_removed_m3"]
    ((_, removed),) = messages["/site/kpi/volume_removed_m3"]
    assert removed.data == summary["volume_removed_m3"]


def test_terrain_snapshots_show_the_pile_removed(recorded, messages):
    from app.ros.conversions import grid_from_cloud

    _, summary = recorded
    snaps = messages["/site/terrain"]
    assert len(snaps) == int(summary["sim_time_s"] // 60) + 2  # start, every minute, end
    (h0, origin, res), (h1, _, _) = grid_from_cloud(snaps[0][1]), grid_from_cloud(snaps[-1][1])
    assert res == pytest.approx(0.2, abs=1e-4)  # cell centres travel as float32
    xs = origin[0] + (np.arange(h0.shape[1]) + 0.5) * res
    ys = origin[1] + (np.arange(h0.shape[0]) + 0.5) * res
    inner = np.ix_((ys > -0.8) & (ys < 0.8), (xs > 0.2) & (xs < 1.8))  # inside the 2 x 2 m pile
    assert np.allclose(h0[inner], 0.3, atol=0.01)
    assert float(np.max(h1[inner])) <= 0.1 + 1e-6


def test_recording_does_not_change_the_run(recorded, tmp_path):
    _, summary = recorded
    plain = _run(tmp_path, "plain")
    assert plain["terrain_digest"] == summary["terrain_digest"]
    assert plain["sim_time_s"] == summary["sim_time_s"]


def test_replay_prints_counts_and_redraws_the_report(recorded, messages, tmp_path):
    tmp, _ = recorded
    proc = digsite(
        "replay",
        str(tmp / "run.mcap"),
        "--json",
        "--report",
        str(tmp_path / "rep"),
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
    )
    out, err = proc.communicate(timeout=60)
    assert proc.returncode == 0, err
    body = json.loads(out[: out.rindex("}") + 1])
    assert body["profile"] == "ros2"
    counts = {t["topic"]: t["count"] for t in body["topics"]}
    assert counts == {topic: len(msgs) for topic, msgs in messages.items()}
    assert body["metadata"]["digsite"]["command"] == "run"
    for name in (
        "terrain.png",
        "trajectories.png",
        "tree_status.png",
        "fill_exc1.png",
        "kpis.json",
    ):
        assert (tmp_path / "rep" / name).stat().st_size > 0


def test_the_cycles_fills_come_back_from_the_recording(recorded):
    from app.commands.replay import recorded_cycles
    from skills.catalogue import get_machine

    tmp, summary = recorded
    cycles = recorded_cycles(tmp / "run.mcap")["exc1"]
    heaped = get_machine(summary["machine"]).bucket_heaped_m3
    assert len(cycles) == summary["cycles"]
    mean = sum(load for _, load in cycles) / len(cycles) / heaped
    assert mean == pytest.approx(summary["mean_fill_ratio"], rel=1e-9)
