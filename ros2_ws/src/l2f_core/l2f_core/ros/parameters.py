"""A parameter table on a node: declarations with descriptors, validation, run-time changes.

:class:`ParameterBinding` declares every row of a :class:`l2f_core.params.ParamTable` on a
node with a ``ParameterDescriptor`` (description with its unit, the allowed range as
``FloatingPointRange`` / ``IntegerRange``, the requirement as ``additional_constraints``,
``read_only`` unless the row is dynamic), so that ``ros2 param describe`` tells what each
one is. A value that the table refuses stops the node at start with a ``ValueError``
naming the parameter and the value.

On a running node (``ros2 param set``, the ``rcl_interfaces`` SetParameters service) a
read-only parameter is refused by rclpy with a reason naming it; a dynamic one is checked
against the table by an on-set callback, refused with ``SetParametersResult(successful=
False, reason=...)`` naming it and the value, or accepted and held for the node to apply at
its next cycle boundary (:meth:`ParameterBinding.take_changes`). No parameter is accepted
and then ignored.
"""

from __future__ import annotations

import sys
import threading

from rcl_interfaces.msg import (
    FloatingPointRange,
    IntegerRange,
    ParameterDescriptor,
    SetParametersResult,
)
from rclpy.node import Node
from rclpy.parameter import Parameter

from l2f_core.params import Kind, ParamSpec, ParamTable

_INT_MAX = 2**63 - 1


def descriptor_of(spec: ParamSpec) -> ParameterDescriptor:
    """The descriptor a row declares: description, unit, range, requirement, read-only."""
    unit = f" [{spec.unit}]" if spec.unit else ""
    desc = ParameterDescriptor(
        description=spec.description + unit,
        additional_constraints=spec.requirement,
        read_only=not spec.dynamic,
    )
    if spec.low is None and spec.high is None:
        return desc
    if spec.kind in (Kind.FLOAT, Kind.FLOAT_ARRAY):
        top = sys.float_info.max if spec.finite else float("inf")
        desc.floating_point_range = [
            FloatingPointRange(
                from_value=float(spec.low) if spec.low is not None else -top,
                to_value=float(spec.high) if spec.high is not None else top,
                step=0.0,
            )
        ]
    elif spec.kind in (Kind.INT, Kind.INT_ARRAY):
        low = -_INT_MAX if spec.low is None else int(spec.low) + int(spec.low_open)
        high = _INT_MAX if spec.high is None else int(spec.high)
        desc.integer_range = [IntegerRange(from_value=low, to_value=high, step=1)]
    return desc


class ParameterBinding:
    """The parameters of ``table`` declared on ``node``, their values, and their changes.

    Parameters
    ----------
    node : rclpy.node.Node
        The node that declares them (in its ``__init__``).
    table : ParamTable
        What to declare, in order (a row's ``default_from`` takes an earlier row's value).
    defaults : mapping, optional
        Name -> default over the table's, for a node whose constructor takes one (checked
        like any value).

    Raises
    ------
    ValueError
        "parameter rate_hz must be finite and > 0, got inf": a start-up value the table
        refuses.
    """

    def __init__(self, node: Node, table: ParamTable, defaults: dict | None = None) -> None:
        self._node = node
        self._table = table
        self._lock = threading.Lock()
        self._pending: dict[str, object] = {}
        values: dict[str, object] = {}
        for spec in table.specs:
            default = values[spec.default_from] if spec.default_from else spec.default
            default = (defaults or {}).get(spec.name, default)
            # Declared plain first: a start-up value out of range is then refused by the
            # table, naming it, rather than by rclpy's range check.
            declared = node.declare_parameter(
                spec.name, default, ParameterDescriptor(description=spec.description)
            )
            values[spec.name] = spec.validate(declared.value, f"parameter {spec.name}")
            full = descriptor_of(spec)
            full.type = declared.type_.value
            node.set_descriptor(spec.name, full)
        self.values = values
        """Name -> value at start (dynamic ones as last applied by :meth:`take_changes`)."""
        node.add_on_set_parameters_callback(self._on_set)

    @property
    def table(self) -> ParamTable:
        """The table declared."""
        return self._table

    def _on_set(self, parameters: list[Parameter]) -> SetParametersResult:
        """Check dynamic parameters set on the running node; hold the accepted ones."""
        accepted = {}
        for p in parameters:
            if p.name not in self._table:
                continue  # rclpy's own (use_sim_time, ...)
            spec = self._table[p.name]
            if not spec.dynamic:  # rclpy refuses read-only ones first; kept for clarity
                return SetParametersResult(
                    successful=False, reason=f"parameter {p.name} is read-only on a running node"
                )
            problem = spec.problem(p.value)
            if problem:
                return SetParametersResult(
                    successful=False, reason=f"parameter {p.name} {problem}"
                )
            accepted[p.name] = spec.validate(p.value, f"parameter {p.name}")
        with self._lock:
            self._pending.update(accepted)
        return SetParametersResult(successful=True)

    def take_changes(self) -> dict:
        """The dynamic values accepted since the last call (name -> value), now applied."""
        with self._lock:
            changes, self._pending = self._pending, {}
        self.values.update(changes)
        return changes
