"""Task files of any registered kind: ``load_task``, ``parse_task_text``."""

from __future__ import annotations

from pathlib import Path
from typing import Any

from base.errors import TaskFileError
from base.tasks import KindReader, Task, parse_task
from base.validation import parse_yaml, read_yaml
from executive.kinds.spec import TASK_KINDS


def _reader(kind: str) -> KindReader:
    return TASK_KINDS.get(kind, field="kind").read


def parse_task_data(data: Any, path: str | Path, *, machine: str | None = None) -> Task:
    """A task from parsed YAML; ``machine`` overrides the file's machine."""
    return parse_task(data, path, kinds=TASK_KINDS.names(), reader=_reader, machine=machine)


def load_task(path: str | Path, *, machine: str | None = None) -> Task:
    """Read and validate a task file; ``machine`` overrides the file's machine."""
    return parse_task_data(read_yaml(path, TaskFileError), path, machine=machine)


def parse_task_text(text: str, path: str = "<task>", *, machine: str | None = None) -> Task:
    return parse_task_data(parse_yaml(text, path, TaskFileError), path, machine=machine)
