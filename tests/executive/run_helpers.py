"""Small tasks and process helpers for the tests of ``digsite run`` and ``digsite ros``."""

from __future__ import annotations

import socket
import subprocess
import sys
from pathlib import Path

TINY_PILE = """\
kind: pile
name: tiny pile
machine: cat-320
zone:
  corner_m: [0.0, -1.0]
  heading_deg: 0.0
  length_m: 2.0
  width_m: 2.0
material_top_m: 0.3
goal_height_m: 0.0
dump:
  mode: {dump}
end_condition:
  mode: regular
  margin_m: 0.1
"""
FIXED_DUMP = "fixed\n  point_base_m: [0.5, -5.0, 1.5]"
TRUCK_DUMP = "truck\n  truck_stand_base_m: [0.0, -6.0]\n  truck_heading_deg: 0.0"


AT_ROUTE_POINT = "start_pose: {xy_m: [-4.5, 0.0], heading_deg: 0.0}\n"  # no base move


def tiny_pile(
    directory: Path, *, truck: bool = False, name: str = "tiny.yaml", at_route_point: bool = False
) -> Path:
    """A 2 x 2 x 0.3 m pile (1.2 m3) for the Cat 320: a few cycles, about 3 simulated minutes;
    the excavator starts 3 m before its route point, or on it (``at_route_point``)."""
    path = directory / name
    text = TINY_PILE.format(dump=TRUCK_DUMP if truck else FIXED_DUMP)
    path.write_text(text + (AT_ROUTE_POINT if at_route_point else ""))
    return path


def digsite(*args: str, **kw) -> subprocess.Popen:
    """``digsite ARGS`` in a child process (the CLI as a user runs it)."""
    return subprocess.Popen([sys.executable, "-m", "app.cli", *args], text=True, **kw)


def free_udp_port() -> int:
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s:
        s.bind(("127.0.0.1", 0))
        return int(s.getsockname()[1])


TINY_SITE = """\
# one Cat 320 loading one 20 t truck from the tiny pile; roads of a few tens of metres
name: tiny site
origin: {{latitude_deg: 47.3769, longitude_deg: 8.5417, altitude_m: 410.0}}
seed: 1
shift_h: {hours}
soil: {{bank_density_t_m3: 1.8, swell: 0.25}}
excavators:
  - id: exc1
    machine: cat-320
    pose: {{xy_m: [-4.5, 0.0], heading_deg: 0.0}}   # the tiny pile's route point
    task: {task}
    loading:
      stand: {{node: L1}}                           # the task's stand: 6 m to the right
      staging: {{node: S1, edge: P-S1}}
      spot_time_s: 5
      pass_cycle: 16
      material_bank_m3: 100.0
dumps:
  - {{id: D1, node: D1, duration_s: 30}}
roads:
  speed_limit_m_s: 8.0
  nodes:
    - {{id: L1, xy_m: [-4.5, -6.0]}}
    - {{id: S1, xy_m: [-30.0, -6.0]}}
    - {{id: P, xy_m: [-40.0, -20.0]}}
    - {{id: D1, xy_m: [-120.0, -6.0]}}
  edges:
    - {{from: S1, to: L1, speed_limit_m_s: 4.0}}
    - {{from: P, to: S1}}
    - {{from: S1, to: D1}}
truck_types:
  - name: tipper-20t
    rated_payload_t: 20.0
    max_payload_t: 24.0
    bed: {{length_m: 5.2, width_m: 2.3, depth_m: 1.2, floor_height_m: 1.7}}
    empty_speed_m_s: 8.0
    loaded_speed_m_s: 6.0
    length_m: 8.6
    width_m: 2.55
fleet:
  - {{type: tipper-20t, count: 1, prefix: t}}
park: {{node: P, depart_interval_s: 10}}
haul_travel: {{model: distribution}}
"""


def tiny_site(directory: Path, task: Path, *, hours: float = 1.0) -> Path:
    """A site around ``tiny_pile(truck=True)``: exc1 at its route point, one truck."""
    path = directory / "site.yaml"
    path.write_text(TINY_SITE.format(task=task.name, hours=hours))
    return path
