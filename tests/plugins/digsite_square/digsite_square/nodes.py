"""The leaf this plugin adds (entry point ``digsite.nodes``): every leaf class with a ``SPEC``."""

from __future__ import annotations

from typing import Any

from py_trees.common import Status

from trees.leaf import Leaf
from trees.specs import LeafSpec, PortSpec

__all__ = ["SquareIsClear"]


class SquareIsClear(Leaf):
    """SUCCESS once the square pile's remaining height is at most ``tolerance_m``."""

    SPEC = LeafSpec(
        "SquareIsClear",
        "Condition",
        ports=(
            PortSpec("height_m", "input", float, description="material left above the goal"),
            PortSpec(
                "tolerance_m", "input", float, default=0.05, description="what counts as clear"
            ),
        ),
        description="whether the square pile is cleared (digsite-square example plugin)",
    )

    def setup(self, **kwargs: Any) -> None:
        pass

    def update(self) -> Status:
        clear = float(self.ports.get("height_m")) <= float(self.ports.get("tolerance_m"))
        return Status.SUCCESS if clear else Status.FAILURE
