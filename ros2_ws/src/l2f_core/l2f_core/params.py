"""Parameter tables: each node parameter written once, with its type, range and meaning.

The idea of PickNik's ``generate_parameter_library``, small and in plain Python: a node's
parameters are a :class:`ParamTable` of :class:`ParamSpec` rows, defined beside the code that
owns them. From the table come the node's declarations with their descriptors
(:mod:`l2f_core.ros.parameters`), the validation of a value wherever it enters (a node's
start, ``ros2 param set``, a scenario file, a command-line flag), the scenario-file keys and
command-line flags that set it, and the reference in ``docs/parameters.md``
(:func:`tables_markdown`).

No rclpy here: scenario files and the command line are checked before any node runs.
"""

from __future__ import annotations

import enum
import math
from collections.abc import Iterable, Mapping
from dataclasses import dataclass

RCLPY_PARAMETERS = frozenset(("use_sim_time", "start_type_description_service"))
"""The parameters rclpy declares on every node itself (in no table)."""


class Kind(enum.Enum):
    """A parameter's ROS 2 type."""

    BOOL = "bool"
    INT = "int"
    FLOAT = "float"
    STRING = "string"
    INT_ARRAY = "int[]"
    FLOAT_ARRAY = "float[]"
    STRING_ARRAY = "string[]"


class ScenarioUse(enum.Enum):
    """How a scenario file's ``deconfliction`` settings reach a parameter."""

    NONE = "none"
    """Not a scenario key."""
    WHEN_SET = "when_set"
    """A scenario key, passed to the node only when the file sets it."""
    ALWAYS = "always"
    """A scenario key, always passed (the file's value, else the default)."""


_ELEMENTS = {
    Kind.INT_ARRAY: Kind.INT,
    Kind.FLOAT_ARRAY: Kind.FLOAT,
    Kind.STRING_ARRAY: Kind.STRING,
}
"""Array kind -> its elements' kind."""

_PY_TYPES = {
    Kind.BOOL: (bool,),
    Kind.INT: (int,),
    Kind.FLOAT: (int, float),
    Kind.STRING: (str,),
}


@dataclass(frozen=True)
class ParamSpec:
    """One parameter of a node.

    Attributes
    ----------
    name : str
        The ROS 2 parameter name.
    kind : Kind
        Its type.
    default
        The value declared when nothing overrides it.
    description : str
        One line: what it sets (``ros2 param describe`` shows it).
    unit : str
        Unit of the value (``m``, ``s, wall``, ``Hz``); empty for none.
    low, high : float or None
        Allowed range of a number (of each element of an array); None: unbounded.
    low_open : bool
        ``low`` itself is refused (``> low`` rather than ``>= low``).
    finite : bool
        A non-finite float (inf, nan) is refused (nan always is).
    choices : tuple of str
        The allowed values of a string; empty: any.
    rule : str
        The requirement in words for error messages, where the one derived from range
        and choices does not read well; empty: derived.
    dynamic : bool
        May change on a running node (applied at its next cycle); otherwise read-only
        after start.
    default_from : str
        Name of an earlier parameter of the table whose value is the default (e.g. a
        priority that defaults to the vehicle's id); empty: ``default``.
    scenario : ScenarioUse
        Whether a scenario file's ``deconfliction`` settings set it.
    flag : bool
        ``./l2f sim`` has a flag ``--<name with dashes>`` that sets it.
    """

    name: str
    kind: Kind
    default: object
    description: str
    unit: str = ""
    low: float | None = None
    high: float | None = None
    low_open: bool = False
    finite: bool = False
    choices: tuple[str, ...] = ()
    rule: str = ""
    dynamic: bool = False
    default_from: str = ""
    scenario: ScenarioUse = ScenarioUse.NONE
    flag: bool = False

    def __post_init__(self) -> None:
        if not self.name or not self.name.replace("_", "").isalnum():
            raise ValueError(f"ParamSpec.name must be a ROS 2 parameter name, got {self.name!r}")
        if not self.description or "\n" in self.description:
            raise ValueError(f"ParamSpec {self.name}: description must be one line")
        if self.choices and self.kind is not Kind.STRING:
            raise ValueError(f"ParamSpec {self.name}: choices need kind STRING, got {self.kind}")
        problem = self.problem(self.default)
        if problem:
            raise ValueError(f"ParamSpec {self.name}: default {problem}")

    @property
    def flag_name(self) -> str:
        """The command-line flag that sets it (``--separation-margin``)."""
        return "--" + self.name.replace("_", "-")

    @property
    def bounds_text(self) -> str:
        """The allowed range in words (``> 0``, ``>= 0``, ``in [0, 1]``); empty: none."""
        if self.low is not None and self.high is not None:
            left = "(" if self.low_open else "["
            return f"in {left}{_number_text(self.low)}, {_number_text(self.high)}]"
        if self.low is not None:
            return f"{'>' if self.low_open else '>='} {_number_text(self.low)}"
        if self.high is not None:
            return f"<= {_number_text(self.high)}"
        return ""

    @property
    def requirement(self) -> str:
        """What a valid value is, in words (``finite and > 0``, ``one of osqp, highs``)."""
        if self.rule:
            return self.rule
        if self.choices:
            return "one of " + ", ".join(self.choices)
        # "finite and > 0" where zero and infinity are both refused; ">= 0" reads as enough
        # where zero is allowed (the value is still checked for being finite).
        floating = self.kind in (Kind.FLOAT, Kind.FLOAT_ARRAY)
        bounded = self.low is not None or self.high is not None
        finite = "finite" if self.finite and floating and (self.low_open or not bounded) else ""
        return " and ".join(t for t in (finite, self.bounds_text) if t)

    @property
    def range_text(self) -> str:
        """The allowed values as the documentation shows them (finiteness included)."""
        text = self.requirement
        floating = self.kind in (Kind.FLOAT, Kind.FLOAT_ARRAY)
        if self.finite and floating and "finite" not in text:
            return f"finite, {text}" if text else "finite"
        return text

    def problem(self, value) -> str:
        """Why ``value`` is refused (``must be > 0, got 0.0``); empty when it is valid."""
        if self.kind in _ELEMENTS:
            if not isinstance(value, list | tuple):
                return f"must be a list, got {value!r}"
            element = _ELEMENTS[self.kind]
            for item in value:
                numeric = element is not Kind.STRING
                if not _is_kind(item, element) or (numeric and not self._in_range(item)):
                    what = self.requirement or f"{element.value}s"
                    return f"must hold {what}, got {list(value)!r}"
            return ""
        if not _is_kind(value, self.kind):
            return f"must be {_kind_text(self.kind, self.bounds_text)}, got {value!r}"
        if self.choices and value not in self.choices:
            return f"must be {self.requirement}, got {value!r}"
        if self.kind in (Kind.INT, Kind.FLOAT) and not self._in_range(value):
            return f"must be {self.requirement}, got {value!r}"
        return ""

    def validate(self, value, label: str):
        """``value`` as its kind (an int given for a float becomes a float).

        Raises ``ValueError`` "``label`` must be ..., got ..." when it is refused; ``label``
        names where it came from (``parameter rate_hz``, ``deconfliction.comm_range:``).
        """
        problem = self.problem(value)
        if problem:
            raise ValueError(f"{label} {problem}")
        if self.kind is Kind.FLOAT:
            return float(value)
        if self.kind is Kind.FLOAT_ARRAY:
            return [float(v) for v in value]
        if self.kind is Kind.INT_ARRAY:
            return [int(v) for v in value]
        if self.kind is Kind.STRING_ARRAY:
            return [str(v) for v in value]
        return value

    def _in_range(self, value) -> bool:
        v = float(value)
        if math.isnan(v):
            return False
        if self.finite and self.kind in (Kind.FLOAT, Kind.FLOAT_ARRAY) and math.isinf(v):
            return False
        if self.low is not None and (v < self.low or (self.low_open and v == self.low)):
            return False
        return self.high is None or v <= self.high

    def default_text(self) -> str:
        """The default as the documentation shows it."""
        if self.default_from:
            return f"= {self.default_from}"
        if isinstance(self.default, bool):
            return "true" if self.default else "false"
        if isinstance(self.default, str):
            return f'"{self.default}"'
        return str(self.default)


def _is_kind(value, kind: Kind) -> bool:
    if kind is Kind.BOOL:
        return isinstance(value, bool)
    return isinstance(value, _PY_TYPES[kind]) and not isinstance(value, bool)


def _kind_text(kind: Kind, bounds: str) -> str:
    if kind is Kind.BOOL:
        return "true or false"
    if kind is Kind.INT:
        return f"an integer {bounds}".rstrip()
    if kind is Kind.FLOAT:
        return "a number"
    return "a string"


def _number_text(x: float) -> str:
    return f"{x:g}"


@dataclass(frozen=True)
class ParamTable:
    """The parameters of one node, in declaration order.

    Attributes
    ----------
    node : str
        The node's name (``ca_mpc``), the heading of its table in the documentation.
    summary : str
        One line: what the node is.
    specs : tuple of ParamSpec
    """

    node: str
    summary: str
    specs: tuple[ParamSpec, ...]

    def __post_init__(self) -> None:
        seen: set[str] = set()
        for spec in self.specs:
            if spec.name in seen:
                raise ValueError(f"ParamTable {self.node}: parameter {spec.name} twice")
            if spec.default_from and spec.default_from not in seen:
                raise ValueError(
                    f"ParamTable {self.node}: {spec.name}.default_from {spec.default_from!r} "
                    "must name an earlier parameter"
                )
            seen.add(spec.name)

    def __getitem__(self, name: str) -> ParamSpec:
        for spec in self.specs:
            if spec.name == name:
                return spec
        raise KeyError(f"{self.node} has no parameter {name!r}")

    def __contains__(self, name: object) -> bool:
        return any(spec.name == name for spec in self.specs)

    @property
    def names(self) -> frozenset[str]:
        """Every parameter name."""
        return frozenset(spec.name for spec in self.specs)

    def select(self, *, scenario: bool = False, flag: bool = False) -> tuple[ParamSpec, ...]:
        """The rows a scenario file sets (``scenario``) or a flag sets (``flag``)."""
        return tuple(
            s
            for s in self.specs
            if (not scenario or s.scenario is not ScenarioUse.NONE) and (not flag or s.flag)
        )

    def markdown(self) -> str:
        """The table as a Markdown section (heading, summary, one row per parameter)."""
        lines = [
            f"## `{self.node}`",
            "",
            self.summary,
            "",
            "| name | type | default | unit | range | dynamic | description |",
            "| --- | --- | --- | --- | --- | --- | --- |",
        ]
        for s in self.specs:
            cells = (
                f"`{s.name}`",
                s.kind.value,
                f"`{s.default_text()}`",
                s.unit,
                s.range_text,
                "yes" if s.dynamic else "no",
                s.description,
            )
            lines.append("| " + " | ".join(c.replace("|", "\\|") for c in cells) + " |")
        return "\n".join(lines)


def tables_markdown(
    tables: Iterable[ParamTable], intro: str, notes: Mapping[str, str] | None = None
) -> str:
    """The parameter reference: ``intro``, then one section per table.

    ``notes``: node name -> a paragraph printed below that node's table.
    """
    parts = [intro.strip()]
    for table in tables:
        note = (notes or {}).get(table.node, "")
        parts.append(table.markdown() + (f"\n\n{note}" if note else ""))
    return "\n\n".join(parts) + "\n"


def validate_values(table: ParamTable, values: Mapping, label: str = "parameter") -> dict:
    """``values`` (name -> value) checked against ``table``; errors name the parameter.

    Raises ``ValueError`` for an unknown name or a refused value ("``label`` rate_hz must
    be finite and > 0, got inf").
    """
    out = {}
    for name, value in values.items():
        if name not in table:
            raise ValueError(f"{label} {name}: not a parameter of {table.node}")
        out[name] = table[name].validate(value, f"{label} {name}")
    return out
