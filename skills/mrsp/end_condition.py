"""The sub-task's end condition (paper 4.1.4) on what the LiDAR sees of its region.

One function, ``check_end_condition``: the ``SubtaskDone`` leaf and the tests both call it.
"""

from __future__ import annotations

from dataclasses import dataclass

from numpy.typing import ArrayLike

from base.regions import LocalRegion
from base.tasks import EndCondition
from skills.machine_port import PointCloud
from skills.mrsp.region import RegionState, region_state

# A scan that sees less of the region than this cannot tell (face the region and look again;
# the dump's return swing can end facing its centre).
MIN_COVERAGE = 0.5


@dataclass(frozen=True)
class EndCheck:
    """Whether the end condition holds on one scan, the state it was judged on, and why not."""

    done: bool
    state: RegionState
    why_not: str = ""  # "" when done


def check_end_condition(
    points_map: ArrayLike | PointCloud,
    region: LocalRegion,
    end: EndCondition,
    goal_m: float,
    *,
    min_coverage: float = MIN_COVERAGE,
    resolution_m: float = 0.1,
) -> EndCheck:
    """Whether ``end`` (rigid / regular / loose) holds in ``region`` for goal height ``goal_m``.

    Raises ``PlanningError`` (from ``region_state``) when no point falls in the region.
    """
    st = region_state(points_map, region, resolution_m=resolution_m)
    if st.coverage < min_coverage:
        return EndCheck(False, st, f"only {st.coverage:.0%} of the region is known")
    if end.holds(st.highest_m, st.average_m, goal_m):
        return EndCheck(True, st)
    return EndCheck(
        False,
        st,
        f"end condition {end.mode.value} not yet met (highest {st.highest_m:.2f} m, "
        f"average {st.average_m:.2f} m, goal {goal_m:.2f} m)",
    )
