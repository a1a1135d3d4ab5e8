"""Task kinds as registered plugins: each brings its zone fields, planner and simulated terrain.

``register_task_kind(TaskKindSpec(...))`` adds one; ``task_kind(name)`` finds one (digsite's own
kinds load on first use, then the ``digsite.task_kinds`` entry points of installed packages);
``load_task`` / ``parse_task_text`` read a task file of any registered kind. ``docs/extending.md``
shows a kind added by a package of its own.
"""

from __future__ import annotations

from executive.kinds.parse import load_task, parse_task_data, parse_task_text
from executive.kinds.spec import TASK_KINDS, TaskKindSpec, register_task_kind, task_kind

__all__ = [
    "TASK_KINDS",
    "TaskKindSpec",
    "load_task",
    "parse_task_data",
    "parse_task_text",
    "register_task_kind",
    "task_kind",
]
