"""Three digsite nodes in three processes finish a small truck-loading task over DDS.

``digsite ros sim`` serves the simulated site (3x faster than real time, ``/clock``),
``digsite ros fleet`` runs the coordinator (it spots a truck under the excavator and counts the
passes from the truck's scale) and ``digsite ros excavator`` ticks the compiled tree against a
``RosMachine`` on sim time. They share only a random ``ROS_DOMAIN_ID`` with localhost-only
discovery. The test process listens in as a fourth participant.

The excavator starts on its route point, which keeps the run short and clear of the MPC's
latency in simulated time (a solve takes 3x longer in simulated time at 3x real time); the base
move over DDS is covered by ``test_ros_sim.py`` (the MPC over ``cmd_vel`` at real time).
"""

from __future__ import annotations

import json
import os
import secrets
import signal
import subprocess
import time

import pytest

from tests.executive.run_helpers import digsite, tiny_pile, tiny_site

# 3x: at 4x, with the machine's load average at 4-5 from other work, about one run in six saw
# a scan more than 0.5 simulated seconds old (LidarAlive's limit, 125 ms of wall time) and
# paused mid-dig; 0.5 s simulated is 167 ms at 3x
RTF = "3"


def _node(*args: str, env: dict[str, str]) -> subprocess.Popen:
    return digsite("ros", *args, env=env, stdout=subprocess.PIPE, stderr=subprocess.PIPE)


def _summary(proc: subprocess.Popen, timeout_s: float) -> dict:
    out, err = proc.communicate(timeout=timeout_s)
    lines = [ln for ln in out.splitlines() if ln.startswith("{")]
    assert lines, f"no summary (exit {proc.returncode}): {err[-2000:]}"
    return json.loads(lines[-1])


class _Listener:
    """The test's own participant: what the executive and the fleet publish."""

    def __init__(self, ros) -> None:
        from app.ros.qos import QosKind
        from app.ros.runtime import subscription

        self.got: dict[str, list] = {"xml": [], "markers": [], "status": [], "bed": []}
        for key, topic, kind, qos in (
            ("xml", "/exc1/tree/xml", "std_msgs/msg/String", QosKind.LATCHED),
            (
                "markers",
                "/exc1/plan/markers",
                "visualization_msgs/msg/MarkerArray",
                QosKind.LATCHED,
            ),
            ("status", "/exc1/tree/status", "std_msgs/msg/String", QosKind.STATUS),
            ("bed", "/exc1/truck/bed", "visualization_msgs/msg/Marker", QosKind.LATCHED),
        ):
            subscription(ros.node, topic, kind, qos, self.got[key].append)


@pytest.mark.timeout(240)
def test_sim_fleet_and_executive_nodes_finish_a_task_over_dds(tmp_path, monkeypatch):
    from app.ros.runtime import RosRuntime

    task = tiny_pile(tmp_path, truck=True, at_route_point=True)
    site = tiny_site(tmp_path, task)
    domain = str(1 + secrets.randbelow(101))  # not seeded: concurrent runs must not share it
    # every participant on LARGE_DATA (docs/ros.md): the default transports drop scans at 3x
    transports = {
        "ROS_AUTOMATIC_DISCOVERY_RANGE": "LOCALHOST",
        "FASTDDS_BUILTIN_TRANSPORTS": "LARGE_DATA",
    }
    env = {**os.environ, **transports}
    ros = ["--domain-id", domain, "--localhost-only"]
    for key, value in transports.items():  # the listener in this process too
        monkeypatch.setenv(key, value)
    sim = _node(
        "sim",
        "--id",
        "exc1",
        str(task),
        "--real-time-factor",
        RTF,
        "--resolution",
        "0.2",
        *ros,
        env=env,
    )
    fleet = _node(
        "fleet", str(site), "--use-sim-time", "--out", str(tmp_path / "fleet"), *ros, env=env
    )
    procs = [sim, fleet]
    try:
        with RosRuntime("listener", domain_id=int(domain), localhost_only=True) as rt:
            heard = _Listener(rt)
            exc = _node("excavator", "--id", "exc1", str(task), "--use-sim-time", *ros, env=env)
            procs.append(exc)
            executive = _summary(exc, 180)
            time.sleep(1.0)  # the last pass settles on the scale (1 s simulated) and is counted
        for proc in (sim, fleet):
            proc.send_signal(signal.SIGTERM)
        simulated, shift = _summary(sim, 30), _summary(fleet, 30)
    finally:
        for proc in procs:
            if proc.poll() is None:
                proc.kill()
                proc.wait()

    assert executive["status"] == "SUCCESS", executive["reason"]
    assert executive["subtasks_done"] == 1 and executive["cycles"] >= 2
    assert simulated["volume_removed_m3"] >= 0.9 * simulated["volume_target_m3"]
    assert abs(simulated["soil_budget_relative_error"]) < 1e-6
    # how fast the simulator ran against the wall clock is a benchmark's figure (digsite bench
    # ros), not a test's: on a loaded machine it dropped below the 3x it was asked for
    # the fleet's truck took the soil; the coordinator counted it from the truck's scale
    assert simulated["trucks"]["t1"] > 1.0
    assert shift["loaded_t"] == pytest.approx(simulated["trucks"]["t1"], abs=0.05)
    assert len(heard.got["xml"]) == 1 and "BTCPP_format" in heard.got["xml"][0].data
    assert len(heard.got["markers"]) == 1
    statuses = [json.loads(m.data) for m in heard.got["status"]]
    assert len(statuses) >= 0.9 * executive["ticks"] and statuses[-1]["status"] == "SUCCESS"
    beds = [json.loads(m.text) for m in heard.got["bed"] if m.action == 0]
    assert beds and beds[0]["truck_id"] == "t1"
