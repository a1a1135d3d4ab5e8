"""Port and leaf specifications: what a node accepts, typed, as data.

A ``PortSpec`` says what one port of a node carries (direction, type, default); a ``LeafSpec``
names a leaf, its kind, its ports and the ``"module:Class"`` factory that builds it. The same
``PortSpec`` describes the parameters of the standard nodes (``Timeout.msec`` ...), so literal
conversion, error messages and the Groot2 palette share one code path.
"""

from __future__ import annotations

import enum
import importlib
import math
import re
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any, Literal

from base.errors import RegistryError

Direction = Literal["input", "output", "inout"]
LeafKind = Literal["Action", "Condition"]
# A port's type: a Python scalar type, "any", a tuple of allowed strings, or a str-valued Enum.
PortType = type | str | tuple[str, ...]

IDENTIFIER = re.compile(r"^[A-Za-z_][A-Za-z0-9_]*$")
RESERVED_ATTRIBUTES = frozenset({"name", "ID"})
_TRUE = frozenset({"true", "1"})
_FALSE = frozenset({"false", "0"})


class LiteralError(ValueError):
    """A literal text does not convert to a port's type; ``valid`` says what would."""

    def __init__(self, message: str, valid: str) -> None:
        super().__init__(message)
        self.valid = valid


def _check_type(port_type: PortType) -> None:
    if port_type in (float, int, str, bool, "any"):
        return
    if isinstance(port_type, tuple) and port_type and all(isinstance(c, str) for c in port_type):
        return
    if isinstance(port_type, type) and issubclass(port_type, enum.Enum):
        return
    raise ValueError(
        f"unsupported port type {port_type!r} (valid: float, int, str, bool, "
        "'any', a tuple of strings, an Enum)"
    )


def choices_of(port_type: PortType) -> tuple[str, ...] | None:
    """The allowed strings of an enum-like type, else None."""
    if isinstance(port_type, tuple):
        return port_type
    if isinstance(port_type, type) and issubclass(port_type, enum.Enum):
        return tuple(str(m.value) for m in port_type)
    return None


def type_name(port_type: PortType) -> str:
    """A short human name: ``float``, ``int``, ``one of a|b``."""
    choices = choices_of(port_type)
    if choices is not None:
        return "one of " + "|".join(choices)
    if isinstance(port_type, type):
        return port_type.__name__
    return str(port_type)


def groot_type(port_type: PortType) -> str | None:
    """The C++ type name Groot2 and BT.CPP show for a port type (None: untyped)."""
    if port_type is float:
        return "double"
    if port_type is int:
        return "int"
    if port_type is bool:
        return "bool"
    if port_type is str or choices_of(port_type) is not None:
        return "std::string"
    return None


def _valid_text(port_type: PortType) -> str:
    names: dict[object, str] = {float: "a number", int: "an integer", bool: "true or false"}
    return names.get(port_type, type_name(port_type))


def convert_literal(text: str, port_type: PortType) -> Any:
    """Convert a literal from a tree file to ``port_type`` (``LiteralError`` if it does not)."""
    t = text.strip()
    if port_type is float:
        try:
            value = float(t)
        except ValueError:
            raise LiteralError(
                f"'{text}' is not a number", "a number, or a {blackboard_key}"
            ) from None
        if not math.isfinite(value):
            raise LiteralError(f"'{text}' is not a finite number", "a finite number")
        return value
    if port_type is int:
        try:
            return int(t)
        except ValueError:
            raise LiteralError(
                f"'{text}' is not an integer", "an integer, or a {blackboard_key}"
            ) from None
    if port_type is bool:
        if t.lower() in _TRUE:
            return True
        if t.lower() in _FALSE:
            return False
        raise LiteralError(f"'{text}' is not a boolean", "true, false, 1, 0, or a {blackboard_key}")
    choices = choices_of(port_type)
    if choices is not None:
        if t not in choices:
            raise LiteralError(f"'{text}' is not an allowed value", ", ".join(choices))
        if isinstance(port_type, type) and issubclass(port_type, enum.Enum):
            return port_type(t)
        return t
    return text  # str and "any" keep the text as written


def format_literal(value: Any) -> str:
    """The text a tree file holds for a literal value (inverse of ``convert_literal``)."""
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, enum.Enum):
        return str(value.value)
    if isinstance(value, float):
        return repr(value)
    return str(value)


def check_value(value: Any, port_type: PortType) -> Any:
    """Check a run-time value against ``port_type``, returning it (ints widen to float).

    Raises ``TypeError`` naming the expected type. Strings convert like literals, as BT.CPP does
    for entries written as text.
    """
    if port_type == "any":
        return value
    if isinstance(value, str) and port_type is not str:
        try:
            return convert_literal(value, port_type)
        except LiteralError as exc:
            raise TypeError(f"{exc} (expected {_valid_text(port_type)})") from None
    if port_type is float and isinstance(value, int | float) and not isinstance(value, bool):
        return float(value)
    # BT.CPP casts numbers that fit (scripts compute in double): 2.0 reads as int 2, 0/1 as bool
    if port_type is int and isinstance(value, float) and value.is_integer():
        return int(value)
    if port_type is bool and isinstance(value, int | float) and value in (0, 1):
        return bool(value)
    if port_type is int and isinstance(value, int) and not isinstance(value, bool):
        return value
    if (port_type is str or port_type is bool) and isinstance(value, port_type):
        return value
    is_enum = isinstance(port_type, type) and issubclass(port_type, enum.Enum)
    if is_enum and isinstance(value, port_type):  # type: ignore[arg-type]
        return value
    raise TypeError(f"{type(value).__name__} {value!r} is not {_valid_text(port_type)}")


def is_pointer(text: str) -> bool:
    """Whether a port text addresses the blackboard (``{key}``, ``{=}``, ``{@key}``)."""
    t = text.strip()
    return len(t) >= 3 and t.startswith("{") and t.endswith("}")


@dataclass(frozen=True)
class PortSpec:
    """One port of a node: its direction, type and default.

    ``default`` is a typed value, or a ``"{key}"`` string meaning "bound to this blackboard key
    unless the tree file binds it". A port with a default never has to be written in the file.
    """

    name: str
    direction: Direction = "input"
    type: PortType = "any"
    default: Any = None
    required: bool = True
    description: str = ""

    def __post_init__(self) -> None:
        if not IDENTIFIER.match(self.name) or self.name in RESERVED_ATTRIBUTES:
            raise ValueError(
                f"port name {self.name!r} must be an identifier other than "
                "'name'/'ID' and not start with '_'"
            )
        if self.name.startswith("_"):
            raise ValueError(f"port name {self.name!r} must not start with '_' (reserved)")
        if self.direction not in ("input", "output", "inout"):
            raise ValueError(f"port {self.name!r}: direction must be input, output or inout")
        _check_type(self.type)
        if self.default is not None and not self.default_is_pointer:
            object.__setattr__(self, "default", check_value(self.default, self.type))

    @property
    def default_is_pointer(self) -> bool:
        return isinstance(self.default, str) and is_pointer(self.default)

    @property
    def mandatory(self) -> bool:
        """Whether a tree file must write this port."""
        return self.required and self.default is None

    @property
    def reads(self) -> bool:
        return self.direction in ("input", "inout")

    @property
    def writes(self) -> bool:
        return self.direction in ("output", "inout")

    def describe(self) -> str:
        text = f"{self.name} ({self.direction} {type_name(self.type)}"
        if self.default is not None:
            text += f", default {format_literal(self.default)}"
        return text + ")"


Factory = str | Callable[..., Any]


@dataclass(frozen=True)
class LeafSpec:
    """A registered leaf: its BT.CPP ID, kind, ports and the factory that builds it.

    A leaf class carries its spec as ``SPEC = LeafSpec("Dig", "Action", ports=...)`` with no
    factory: registering the class fills it in as the class's ``"module:Class"`` string.
    ``factory`` is such a string (imported on first use), or a callable (test registries). It
    is called as ``factory(name=..., ports=PortBinding)``. ``origin`` says who declared the
    leaf (``digsite``, a plugin's entry point, a palette file); a leaf that is not
    ``runnable`` (declared by a foreign palette) validates but cannot be instantiated.
    """

    id: str
    kind: LeafKind
    factory: Factory = ""
    ports: tuple[PortSpec, ...] = ()
    description: str = ""
    origin: str = "digsite"
    runnable: bool = True
    _by_name: dict[str, PortSpec] = field(init=False, repr=False, compare=False)

    def __post_init__(self) -> None:
        if not IDENTIFIER.match(self.id):
            raise ValueError(f"leaf id {self.id!r} must be an identifier")
        if self.kind not in ("Action", "Condition"):
            raise ValueError(f"leaf {self.id!r}: kind must be 'Action' or 'Condition'")
        if (
            isinstance(self.factory, str)
            and self.factory
            and not re.match(r"^[\w.]+:[\w.]+$", self.factory)
        ):
            raise ValueError(
                f"leaf {self.id!r}: factory must be 'module:Class', got {self.factory!r}"
            )
        by_name: dict[str, PortSpec] = {}
        for port in self.ports:
            if port.name in by_name:
                raise ValueError(f"leaf {self.id!r}: port {port.name!r} declared twice")
            by_name[port.name] = port
        object.__setattr__(self, "ports", tuple(self.ports))
        object.__setattr__(self, "_by_name", by_name)

    def port(self, name: str) -> PortSpec | None:
        return self._by_name.get(name)

    @property
    def port_names(self) -> tuple[str, ...]:
        return tuple(self._by_name)

    def load_factory(self) -> Callable[..., Any]:
        """Import the factory (``"module:Class"``) or return the callable."""
        if callable(self.factory):
            return self.factory

        if not self.runnable:
            raise RegistryError(
                f"leaf '{self.id}' is declared by {self.origin} but digsite has no "
                "implementation of it (a foreign node: it validates, it cannot run)"
            )
        if not self.factory:
            raise RegistryError(
                f"leaf '{self.id}' has no factory: register the class that carries it as "
                "SPEC (trees.registry.SkillRegistry.register_leaf)"
            )
        module_name, _, attr = self.factory.partition(":")
        try:
            obj: Any = importlib.import_module(module_name)
            for part in attr.split("."):
                obj = getattr(obj, part)
        except (ImportError, AttributeError) as exc:
            raise RegistryError(
                f"leaf '{self.id}': cannot import its factory '{self.factory}': {exc}"
            ) from exc
        return obj


ControlKind = Literal["Control", "Decorator"]


@dataclass(frozen=True)
class ControlSpec:
    """A registered control or decorator (a node with children): ID, kind, literal parameters.

    ``factory`` (a ``"module:Class"`` string or a callable) is called as
    ``factory(name=..., children=[...], **params)`` for a Control and
    ``factory(name=..., child=..., **params)`` for a Decorator, and returns a py_trees
    ``Behaviour``. Its ports are parameters: literals checked against their types when the tree
    is loaded (as BT.CPP's standard nodes take them). ``runnable=False``: declared by a foreign
    palette, it validates but cannot be built to run.
    """

    id: str
    kind: ControlKind
    factory: Factory = ""
    ports: tuple[PortSpec, ...] = ()
    min_children: int = 1
    max_children: int | None = None
    description: str = ""
    origin: str = "digsite"
    runnable: bool = True

    def __post_init__(self) -> None:
        if not IDENTIFIER.match(self.id):
            raise ValueError(f"node id {self.id!r} must be an identifier")
        if self.kind not in ("Control", "Decorator"):
            raise ValueError(f"node {self.id!r}: kind must be 'Control' or 'Decorator'")
        if self.kind == "Decorator" and (self.min_children, self.max_children) != (1, 1):
            object.__setattr__(self, "min_children", 1)
            object.__setattr__(self, "max_children", 1)
        if self.runnable and not self.factory:
            raise ValueError(f"node {self.id!r}: a runnable control needs a factory")
        object.__setattr__(self, "ports", tuple(self.ports))

    def load_factory(self) -> Callable[..., Any]:
        """Import the factory (``"module:Class"``) or return the callable."""
        return LeafSpec(self.id, "Action", self.factory, origin=self.origin).load_factory()
