"""``digsite ros ...``: arguments and files are checked before any DDS traffic, and a node whose
peers are missing says which."""

from __future__ import annotations

import time

import pytest

from app.cli import main


@pytest.mark.parametrize(
    ("argv", "code", "text"),
    [
        (["ros", "excavator", "--id", "exc1"], 2, "give the task file"),
        (
            ["ros", "excavator", "--id", "exc1", "examples/paper_trench.yaml", "--tree", "x.xml"],
            2,
            "x.xml",
        ),
        (["ros", "excavator", "--id", "1exc", "t.yaml"], 2, "not a valid ROS name"),
        (
            ["ros", "sim", "--id", "exc1", "t.yaml", "--real-time-factor", "0"],
            2,
            "must be positive",
        ),
        (
            ["ros", "sim", "--id", "exc1", "examples/paper_trench.yaml", "--resolution", "5"],
            2,
            "--resolution",
        ),
        (["ros", "sim", "--id", "exc1", "missing.yaml"], 2, "missing.yaml"),
        (["ros", "fleet", "site.yaml"], 2, "site.yaml"),
        (["ros", "fleet", "examples/site_default.yaml", "--hours", "0"], 2, "--hours"),
    ],
)
def test_ros_commands_fail_clearly(argv, code, text, capsys):
    assert main(argv) == code
    err = capsys.readouterr().err
    assert text in err and "Traceback" not in err


def test_an_executive_without_its_machine_says_which_topics_are_silent(capsys, monkeypatch):
    import secrets

    monkeypatch.setenv("ROS_AUTOMATIC_DISCOVERY_RANGE", "LOCALHOST")
    domain = str(1 + secrets.randbelow(101))
    argv = [
        "ros",
        "excavator",
        "--id",
        "nobody",
        "examples/paper_trench.yaml",
        "--domain-id",
        domain,
        "--localhost-only",
        "--wait-s",
        "0.5",
    ]
    assert main(argv) == 1
    err = capsys.readouterr().err
    assert "/nobody/pose" in err and "Traceback" not in err


def test_ros_needs_a_node_name(capsys):
    with pytest.raises(SystemExit):
        main(["ros"])
    assert "NODE" in capsys.readouterr().err


def test_serve_sim_serves_a_world_until_stopped(monkeypatch):
    """``serve_sim`` with a world-like object (the kinematic double from ros_peer.py)."""
    import secrets
    import threading
    from types import SimpleNamespace

    from app.commands.ros import serve_sim
    from app.ros.machine import RosMachine
    from app.ros.runtime import RosRuntime
    from skills.catalogue import get_machine
    from tests.executive.ros_peer import KinematicMachine

    monkeypatch.setenv("ROS_AUTOMATIC_DISCOVERY_RANGE", "LOCALHOST")
    domain = 1 + secrets.randbelow(101)  # not seeded: concurrent runs must not share it
    model = get_machine("cat-320")
    sim = KinematicMachine(model, tracker=None)  # type: ignore[arg-type]
    sim.tracker_factory = None  # serve_sim's SimNode rebinds it to its cmd_vel tracker
    world = SimpleNamespace(machines={"exc9": sim}, advance=sim.advance, physics_dt_s=0.01)
    stop = threading.Event()
    server = threading.Thread(
        target=serve_sim,
        args=(world, "exc9"),
        kwargs={"domain_id": domain, "localhost_only": True, "stop": stop},
    )
    server.start()
    try:
        with RosRuntime("probe", domain_id=domain, localhost_only=True) as ros:
            machine = RosMachine(ros.node, "exc9", model, tracker_factory=lambda: None)
            machine.wait_ready(timeout_s=20.0)
            t0 = machine.observe().time_s
            deadline = time.monotonic() + 10
            while machine.observe().time_s < t0 + 0.5:
                assert time.monotonic() < deadline, "sim time does not advance"
                time.sleep(0.05)
            assert sim.tracker_factory is not None  # rebound by SimNode
            machine.close()
    finally:
        stop.set()
        server.join(timeout=10)
    assert not server.is_alive()
