"""The one error hierarchy of digsite.

Every error a person can cause (a bad file, an impossible task) is an ``InputError`` that names
the file, the field and what would be valid; the CLI prints ``str(error)`` and exits with
``exit_code``, never a traceback.
"""

from __future__ import annotations

import importlib
from pathlib import Path


class DigsiteError(Exception):
    """Base of every error digsite raises on purpose."""

    exit_code = 1


class InputError(DigsiteError):
    """A file a user wrote is wrong: says where, what and what would be valid."""

    exit_code = 2

    def __init__(
        self,
        message: str,
        *,
        file: str | Path | None = None,
        field: str | None = None,
        line: int | None = None,
        valid: str | None = None,
    ) -> None:
        self.message = message
        self.file = str(file) if file is not None else None
        self.field = field
        self.line = line
        self.valid = valid
        super().__init__(self.__str__())

    def __str__(self) -> str:
        # a command-line option has no file: its field says where
        where = "" if self.file is None and self.field else self.file or "<input>"
        if self.line is not None:
            where += f":{self.line}"
        text = f"{where}: " if where else ""
        if self.field:
            text += f"{self.field}: "
        text += self.message
        if self.valid:
            text += f" (valid: {self.valid})"
        return text


class MachineModelError(InputError):
    """A machine model file is invalid or physically inconsistent."""


class TaskFileError(InputError):
    """A task file is invalid, or describes a task the machine cannot work."""


class TreeFileError(InputError):
    """A behaviour-tree XML file is invalid."""


class SiteFileError(InputError):
    """A site (fleet) file is invalid."""


class TreeFileErrors(TreeFileError):
    """Several problems found in tree files at once; ``errors`` holds each one."""

    def __init__(self, errors: list[TreeFileError]) -> None:
        self.errors = list(errors)
        first = self.errors[0]
        super().__init__(
            first.message, file=first.file, field=first.field, line=first.line, valid=first.valid
        )

    def __str__(self) -> str:
        return "\n".join(str(e) for e in self.errors)  # ScriptError adds its column


class RegistryError(DigsiteError):
    """A registered skill or leaf is broken: its factory cannot be imported or built."""


class TreeExportError(DigsiteError):
    """A py_trees tree holds a node that BehaviorTree.CPP XML cannot express."""


class PlanningError(DigsiteError):
    """A planner could not produce a result (no path, unreachable target) and says why."""


class KinematicsError(PlanningError):
    """A target the arm cannot reach, or joints outside their ranges."""


class SimulationError(DigsiteError):
    """The simulator refused a command or state (NaN command, pose off site, bad checkpoint)."""


class MissingExtraError(DigsiteError):
    """An optional backend is not installed; names the extra that brings it."""

    exit_code = 3

    def __init__(self, module: str, extra: str) -> None:
        self.module = module
        self.extra = extra
        super().__init__(
            f"{module} is not installed: install the '{extra}' extra "
            f"(pip install 'digsite[{extra}]', or `make install`)"
        )


def require(module: str, extra: str) -> object:
    """Import an optional backend lazily, raising ``MissingExtraError`` naming its extra."""

    try:
        return importlib.import_module(module)
    except ImportError as exc:
        raise MissingExtraError(module, extra) from exc


class LinkError(DigsiteError):
    """An outside link (ROS 2 topics, MAVLink, a recording) is down or sent something unusable."""
