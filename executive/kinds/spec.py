"""``TaskKindSpec`` and the registry of task kinds."""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

from base.errors import RegistryError
from base.geometry import FloatArray
from base.plan import Plan
from base.registry import Registry
from base.tasks import KindReader, Task
from sim.terrain import Terrain
from skills.machine_model import MachineModel

# digsite's own kinds, imported (and so registered) the first time the registry is asked
BUILTIN_MODULES = (
    "executive.kinds.trench",
    "executive.kinds.pile",
    "executive.kinds.pit",
    "executive.kinds.grade",
    "executive.kinds.backfill",
)

# design height (m) of the task's surface at map points (x, y arrays of one shape)
DesignHeight = Callable[[Task, FloatArray, FloatArray], FloatArray]


@dataclass(frozen=True, kw_only=True)
class TaskKindSpec:
    """Everything the engine needs of one kind of task; the engine names no kind itself.

    * ``read`` takes the kind's own fields from the task file (``base.tasks.Fields``) and
      returns them as ``KindFields``; the common fields (name, machine, dump, end condition,
      start pose) are read for it;
    * ``plan`` is the kind's high-level task planner: route points and sub-task regions;
    * ``ground_height_m`` is the level ground the simulated site starts from, and
      ``shape_terrain`` puts the task's material on it (a pile's box, a spoil heap);
    * ``default_tree`` names the bundled tree file (``trees/library/``) that runs the kind, and
      ``example`` a task file the conformance check (``executive.kinds.check``) plans, compiles
      and runs;
    * ``design_height_m`` (optional) is the surface the task leaves, at map points, and
      ``tolerance_m`` how far from it a point may end; the run's summary reports the share of
      the task area within that tolerance (``within_tolerance``). Without them the design is the
      task's target height and the tolerance its end condition's margin.
    """

    name: str
    summary: str
    read: KindReader
    plan: Callable[[Task, MachineModel], Plan]
    ground_height_m: Callable[[Task], float]
    shape_terrain: Callable[[Terrain, Task, Plan], None]
    default_tree: str | None = None
    example: Path | None = None
    design_height_m: DesignHeight | None = None
    tolerance_m: Callable[[Task], float] | None = None


def _check(name: str, spec: TaskKindSpec) -> None:
    if not isinstance(spec, TaskKindSpec):
        raise RegistryError(f"task kind '{name}' is a {type(spec).__name__}, not a TaskKindSpec")
    if spec.name != name:
        raise RegistryError(f"task kind registered as '{name}' calls itself '{spec.name}'")
    for attr in ("read", "plan", "ground_height_m", "shape_terrain"):
        if not callable(getattr(spec, attr)):
            raise RegistryError(f"task kind '{name}': {attr} is not callable")
    for attr in ("design_height_m", "tolerance_m"):
        if getattr(spec, attr) is not None and not callable(getattr(spec, attr)):
            raise RegistryError(f"task kind '{name}': {attr} is neither None nor callable")


TASK_KINDS: Registry[TaskKindSpec] = Registry(
    "task kind", "digsite.task_kinds", check=_check, builtins=BUILTIN_MODULES
)


def register_task_kind(spec: TaskKindSpec, *, replace: bool = False) -> TaskKindSpec:
    """Add a task kind under ``spec.name`` (a plugin's ``register`` calls this, or
    ``registry.register(spec.name, spec)`` with the registry it is given)."""
    return TASK_KINDS.register(spec.name, spec, replace=replace)


def task_kind(name: str, *, file: str | None = None) -> TaskKindSpec:
    """The registered kind ``name``, else an error listing the kinds there are."""
    return TASK_KINDS.get(name, field="kind", file=file)
