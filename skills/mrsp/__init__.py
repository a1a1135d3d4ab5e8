"""Material-removal sub-task planner (paper section 4.1).

``frames`` (map, level base frame, base_link), ``region`` (what the LiDAR shows of a region:
h and a), ``end_condition`` (4.1.4), ``attack`` (4.1.1 point of attack and the lines beside it),
``dig_motion`` (4.1.2 D and its teeth path), ``strip`` (the terrain under a swing plane),
``dig_search`` and ``dig`` (4.1.2 dig parameters), ``dump_geometry``, ``obstacles``,
``truck_dump`` and ``dump`` (4.1.3 dump modes); ``options`` holds the knobs. docs/mrsp.md
describes the search.
"""

from skills.mrsp.attack import AttackPoint, attack_point
from skills.mrsp.dig import MAX_CUT_DEPTH_BUCKETS, dig_parameters
from skills.mrsp.dig_motion import (
    ATTACK_PITCH_RAD,
    CURLED_PITCH_RAD,
    DRAG_PITCH_RAD,
    DigParams,
    cut_depth_profile,
    dig_knots,
    dig_pitch_along,
    teeth_profile,
)
from skills.mrsp.dump import dump_target
from skills.mrsp.dump_geometry import (
    DROP_OPENING_RAD,
    GROUND_OPEN_PITCH_RAD,
    OPEN_PITCH_RAD,
    DumpTarget,
    drop_offset_m,
)
from skills.mrsp.end_condition import MIN_COVERAGE, EndCheck, check_end_condition
from skills.mrsp.frames import (
    base_to_level,
    level_to_base,
    level_to_map,
    map_to_level,
    swing_elevation_rad,
)
from skills.mrsp.options import MrspOptions
from skills.mrsp.region import RegionState, region_points, region_state

__all__ = [
    "ATTACK_PITCH_RAD",
    "CURLED_PITCH_RAD",
    "DRAG_PITCH_RAD",
    "DROP_OPENING_RAD",
    "GROUND_OPEN_PITCH_RAD",
    "MAX_CUT_DEPTH_BUCKETS",
    "MIN_COVERAGE",
    "OPEN_PITCH_RAD",
    "AttackPoint",
    "DigParams",
    "DumpTarget",
    "EndCheck",
    "MrspOptions",
    "RegionState",
    "attack_point",
    "base_to_level",
    "check_end_condition",
    "cut_depth_profile",
    "dig_knots",
    "dig_parameters",
    "dig_pitch_along",
    "drop_offset_m",
    "dump_target",
    "level_to_base",
    "level_to_map",
    "map_to_level",
    "region_points",
    "region_state",
    "swing_elevation_rad",
    "teeth_profile",
]
