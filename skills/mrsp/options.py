"""The MRSP's knobs, in one frozen object passed down instead of one argument each."""

from __future__ import annotations

from dataclasses import dataclass, fields, replace

from base.errors import PlanningError


@dataclass(frozen=True, kw_only=True)
class MrspOptions:
    """How the MRSP plans its attack point, dig and dump (paper 4.1.1-4.1.3).

    Attack point: ``offset_m`` beyond the highest point on the line from the base origin.
    Dig: the teeth stay above ``target - floor_tolerance_m`` (the tolerance lets the average
    fall strictly below the goal, as the end conditions require) and no deeper than
    ``max_cut_depth_m`` below the estimated surface (None: 0.6 bucket lengths, 1.0 without
    ``contain_bucket``); the drag ends ``near_margin_m`` inside the region's near edge; the
    predicted volume aims at ``fill_target`` heaped buckets within ``fill_tolerance``, on a
    ``resolution_m`` grid of the strip under the swing plane. ``penetration_scale`` below 1
    shrinks the depths (a shallower retry after a stall). With ``contain_bucket`` the bucket
    stays inside the region's sides (a trench); without, it may pass them (a pile).
    Dump: the load lands clear of a truck's rails by ``rail_margin_m``; the opening bucket
    clears ground, rails and load by ``dump_margin_m``; bed spots are tried every
    ``spot_step_m``.
    """

    offset_m: float = 0.5
    penetration_scale: float = 1.0
    floor_tolerance_m: float = 0.05
    fill_target: float = 1.0
    fill_tolerance: float = 0.05
    resolution_m: float = 0.2
    near_margin_m: float = 1.0
    max_cut_depth_m: float | None = None
    contain_bucket: bool = True
    rail_margin_m: float = 0.3
    dump_margin_m: float = 0.3
    spot_step_m: float = 0.25

    def __post_init__(self) -> None:
        if not 0.0 < self.penetration_scale <= 1.0:
            raise PlanningError(
                f"penetration_scale must be in (0, 1], got {self.penetration_scale}"
            )

    def updated(self, **knobs: float | bool | None) -> MrspOptions:
        """These options with the named fields replaced; an unknown name is a ``TypeError``
        that lists the valid ones."""
        names = [f.name for f in fields(self)]
        unknown = sorted(set(knobs) - set(names))
        if unknown:
            raise TypeError(f"unknown MRSP option(s) {unknown}; valid: {', '.join(names)}")
        return replace(self, **knobs)  # type: ignore[arg-type]


DEFAULT_OPTIONS = MrspOptions()
