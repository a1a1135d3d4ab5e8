"""The layering of ARCHITECTURE.md, checked on the import graph (``ast``, no imports run).

Layers, lowest first: ``base`` -> ``skills``, ``sim`` -> ``trees`` -> ``executive`` (the engine)
-> ``fleet`` -> ``app`` (the application edge) -> ``bench``. A module may import its own layer
and those below, never one above. An import inside a function is allowed only where it loads an
optional or heavy extra lazily: a third-party module, or one of digsite's own modules that
imports such an extra at module level (``app.ros.*`` imports rclpy, for example).
"""

from __future__ import annotations

import ast
from functools import cache
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
LAYERS = {
    "base": 0,
    "skills": 1,
    "sim": 1,
    "trees": 2,
    "executive": 3,
    "fleet": 4,
    "app": 5,
    "bench": 6,
}
# Within a layer shared by two packages, the one-way rule still holds: sim implements the
# skills' Machine port, so sim may import skills and not the other way round.
SAME_LAYER_ORDER = {("skills", "sim")}
# Extras loaded lazily (ARCHITECTURE.md rule 1) and heavy libraries whose import cost a command
# that does not need them should not pay.
LAZY = {
    # the optional extras of pyproject.toml
    "rclpy",
    "rosidl_runtime_py",
    "libsumo",
    "sumolib",
    "sumo",  # the eclipse-sumo wheel: netconvert and the sumo binaries
    "pymavlink",
    "mcap",
    "mcap_ros2",
    "zmq",
    "msgpack",  # with zmq, the groot extra (--groot)
    "dask",
    "distributed",
    "pyarrow",
    "foxglove",
    "foxglove_sdk",
    "rosbags",
    # heavy to import (0.3-1.5 s each): a command that does not draw or solve skips them
    "matplotlib",
    "cvxpy",
    "ompl",
    "scipy",
    "highspy",
    "numba",
    "toppra",
    "ruckig",
}


def modules() -> dict[str, Path]:
    found = {}
    for package in LAYERS:
        for path in (ROOT / package).rglob("*.py"):
            parts = path.relative_to(ROOT).with_suffix("").parts
            if parts[-1] == "__init__":
                parts = parts[:-1]
            found[".".join(parts)] = path
    return found


MODULES = modules()


def imports(path: Path) -> list[tuple[str, int, bool]]:
    """(module imported, line, inside a function) for every import statement of ``path``."""
    tree = ast.parse(path.read_text(encoding="utf-8"), filename=str(path))
    found: list[tuple[str, int, bool]] = []

    def visit(node: ast.AST, in_function: bool) -> None:
        for child in ast.iter_child_nodes(node):
            inner = in_function or isinstance(child, (ast.FunctionDef, ast.AsyncFunctionDef))
            if isinstance(child, ast.Import):
                found.extend((alias.name, child.lineno, in_function) for alias in child.names)
            elif isinstance(child, ast.ImportFrom) and child.level == 0 and child.module:
                found.append((child.module, child.lineno, in_function))
                # ``from pkg import module`` names a module too
                found.extend(
                    (f"{child.module}.{alias.name}", child.lineno, in_function)
                    for alias in child.names
                    if f"{child.module}.{alias.name}" in MODULES
                )
            visit(child, inner)

    visit(tree, False)
    return found


def own(name: str) -> str | None:
    """The digsite module an import names, or None for a third-party one."""
    while name and name not in MODULES:
        name = name.rpartition(".")[0]
    return name or None


@cache
def loads_extra(module: str) -> bool:
    """Whether importing ``module`` imports a lazy extra at module level (directly or through
    another of digsite's modules)."""
    seen, todo = {module}, [module]
    while todo:
        for name, _, in_function in imports(MODULES[todo.pop()]):
            if in_function:
                continue
            target = own(name)
            if target is None and name.split(".")[0] in LAZY:
                return True
            if target is not None and target not in seen:
                seen.add(target)
                todo.append(target)
    return False


def layer(module: str) -> str:
    return module.split(".")[0]


def upward(importer: str, imported: str) -> bool:
    a, b = layer(importer), layer(imported)
    if LAYERS[b] != LAYERS[a]:
        return LAYERS[b] > LAYERS[a]
    return (a, b) in SAME_LAYER_ORDER


def test_no_module_imports_from_a_layer_above_its_own() -> None:
    bad = []
    for module, path in sorted(MODULES.items()):
        for name, line, _ in imports(path):
            target = own(name)
            if target is not None and upward(module, target):
                bad.append(f"{path.relative_to(ROOT)}:{line}: {layer(module)} imports {target}")
    assert not bad, "upward imports:\n" + "\n".join(bad)


def test_function_level_imports_only_load_extras_lazily() -> None:
    bad = []
    for module, path in sorted(MODULES.items()):
        for name, line, in_function in imports(path):
            if not in_function:
                continue
            target = own(name)
            if target is None:
                if name.split(".")[0] not in LAZY | {"tests"}:  # tests: the test below
                    bad.append(f"{path.relative_to(ROOT)}:{line}: imports {name} inside a function")
                continue
            if loads_extra(target) or target == module:
                continue
            bad.append(f"{path.relative_to(ROOT)}:{line}: imports {target} inside a function")
    assert not bad, f"{len(bad)} function-level imports that load no extra:\n" + "\n".join(bad)


def test_nothing_imports_the_tests() -> None:
    bad = [
        f"{path.relative_to(ROOT)}:{line}: imports {name}"
        for module, path in sorted(MODULES.items())
        for name, line, _ in imports(path)
        if name.split(".")[0] == "tests"
    ]
    assert not bad, "\n".join(bad)
