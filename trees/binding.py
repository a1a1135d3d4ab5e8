"""Binding a node's port texts to its declared ports: typed literals, resolved keys, and the
problems (with what would be valid) that the loader turns into file:line errors."""

from __future__ import annotations

import difflib
from collections.abc import Mapping
from dataclasses import dataclass, field
from typing import Any

from trees.ports import (
    Binding,
    BlackboardKey,
    Literal,
    Scope,
    check_key,
    pointer_key,
    resolve_text,
)
from trees.specs import LiteralError, PortSpec, convert_literal, is_pointer, type_name


@dataclass(frozen=True)
class PortProblem:
    """A port written wrongly: the message, the attribute it is about, and what is valid."""

    message: str
    field: str | None = None
    valid: str | None = None


def did_you_mean(word: str, options: list[str] | tuple[str, ...]) -> str:
    """``"; did you mean 'x'?"`` for the closest option, or ``""``."""

    close = difflib.get_close_matches(word, list(options), n=1, cutoff=0.6)
    if not close:
        lowered = {o.lower(): o for o in options}
        close = [lowered[word.lower()]] if word.lower() in lowered else []
    return f"; did you mean '{close[0]}'?" if close else ""


def ports_valid_text(ports: tuple[PortSpec, ...]) -> str:
    return ", ".join(p.describe() for p in ports) if ports else "no ports"


@dataclass
class BoundPorts:
    """The result of binding a node's port texts: typed, resolved, with any problems."""

    raw: dict[str, str] = field(default_factory=dict)
    bindings: dict[str, Binding] = field(default_factory=dict)
    values: dict[str, Any] = field(default_factory=dict)
    problems: list[PortProblem] = field(default_factory=list)


def bind_ports(
    node_id: str,
    ports: tuple[PortSpec, ...],
    texts: Mapping[str, str],
    scope: Scope,
    *,
    literal_only: bool = False,
) -> BoundPorts:
    """Bind the attribute texts of one node to its declared ports (no exceptions: problems)."""

    by_name = {p.name: p for p in ports}
    out = BoundPorts(raw=dict(texts))
    misspelt: set[str] = set()
    for name, text in texts.items():
        port = by_name.get(name)
        if port is None:
            hint = did_you_mean(name, [p for p in by_name if p not in texts])
            misspelt.add(hint.split("'")[1] if hint else "")
            out.problems.append(
                PortProblem(f"{node_id} has no port '{name}'{hint}", name, ports_valid_text(ports))
            )
            continue
        _bind_one(node_id, port, text, scope, literal_only, out, convert_literal, LiteralError)
    for port in ports:
        if port.name in texts:
            continue
        if port.default is not None:
            if port.default_is_pointer:
                _accept(
                    node_id,
                    port,
                    resolve_text(port.default, port.name, scope),
                    out,
                    convert_literal,
                    LiteralError,
                    via=port.default,
                )
            else:
                out.values[port.name] = port.default
                out.bindings[port.name] = Literal(str(port.default))
        elif port.required and port.name not in misspelt:
            out.problems.append(
                PortProblem(
                    f"{node_id} is missing its required port '{port.name}' ({port.direction} "
                    f"{_tn(port)})",
                    port.name,
                    f'{port.name}="{{{port.name}}}" or a literal'
                    if port.direction == "input"
                    else f'{port.name}="{{{port.name}}}"',
                )
            )
    return out


def _tn(port: PortSpec) -> str:
    return type_name(port.type)


def _bind_one(
    node_id: str,
    port: PortSpec,
    text: str,
    scope: Scope,
    literal_only: bool,
    out: BoundPorts,
    convert: Any,
    literal_error: type[Exception],
) -> None:
    if is_pointer(text):
        key = pointer_key(text, port.name)
        problem = check_key(key)
        if problem:
            out.problems.append(
                PortProblem(f"{node_id}.{port.name}: {problem}", port.name, "{key}, {=} or {@key}")
            )
            return
        binding = scope.resolve(key)
        if literal_only and not isinstance(binding, Literal):
            out.problems.append(
                PortProblem(
                    f"{node_id}.{port.name}={text} must be known when the tree is loaded: write a "
                    "literal, or a port of the enclosing <SubTree> that is set to a literal "
                    "(standard-node parameters are not read from the blackboard)",
                    port.name,
                    f'{port.name}="{port.default if port.default is not None else "..."}"',
                )
            )
            return
        _accept(node_id, port, binding, out, convert, literal_error, via=text)
        return
    if port.writes:
        out.problems.append(
            PortProblem(
                f"{node_id}.{port.name} is an {port.direction} port and needs a blackboard "
                f"pointer, not the literal '{text}'",
                port.name,
                f'{port.name}="{{{port.name}}}"',
            )
        )
        return
    try:
        out.values[port.name] = convert(text, port.type)
    except literal_error as exc:
        out.problems.append(
            PortProblem(
                f"{node_id}.{port.name}: {exc} ({_tn(port)} expected)",
                port.name,
                getattr(exc, "valid", None),
            )
        )
        return
    out.bindings[port.name] = Literal(text)


def _accept(
    node_id: str,
    port: PortSpec,
    binding: Binding,
    out: BoundPorts,
    convert: Any,
    literal_error: type[Exception],
    *,
    via: str,
) -> None:
    """Record a pointer's resolved binding; a SubTree may have remapped it to a literal."""
    if isinstance(binding, BlackboardKey):
        out.bindings[port.name] = binding
        return
    if port.writes:
        out.problems.append(
            PortProblem(
                f"{node_id}.{port.name} ({port.direction}) points at {via}, which the enclosing "
                f"<SubTree> sets to the literal '{binding.text}'; outputs need a blackboard key",
                port.name,
                f"remap {via} to a {{key}} on the <SubTree>",
            )
        )
        return
    try:
        out.values[port.name] = convert(binding.text, port.type)
    except literal_error as exc:
        out.problems.append(
            PortProblem(
                f"{node_id}.{port.name} points at {via}, set by the enclosing <SubTree> to a value "
                f"that does not fit: {exc}",
                port.name,
                getattr(exc, "valid", None),
            )
        )
        return
    out.bindings[port.name] = binding
