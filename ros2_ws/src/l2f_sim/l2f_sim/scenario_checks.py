"""Checks of scenario-file entries: each refusal a ``ValueError`` naming the entry's path.

Shared by the scenario parser (:mod:`l2f_sim.scenario_parse`) and the ``deconfliction``
settings (:mod:`l2f_sim.scenario_deconfliction`). No rclpy here.
"""

from __future__ import annotations

import math
from collections.abc import Mapping


def entry_error(path: str, msg: str) -> ValueError:
    """The error "``path``: ``msg``"."""
    return ValueError(f"{path}: {msg}")


def check_mapping(value, path: str, allowed: set[str]) -> dict:
    """``value`` as a dict (None: empty) whose keys are all in ``allowed``."""
    if value is None:
        return {}
    if not isinstance(value, Mapping):
        raise entry_error(path, f"must be a mapping, got {value!r}")
    unknown = sorted(set(map(str, value)) - allowed)
    if unknown:
        raise entry_error(
            path, f"unknown key {unknown[0]!r} (known: {', '.join(sorted(allowed))})"
        )
    return dict(value)


def check_number(value, path: str, *, positive=False, nonneg=False) -> float:
    """``value`` as a finite float (> 0 with ``positive``, >= 0 with ``nonneg``)."""
    if isinstance(value, bool) or not isinstance(value, int | float):
        raise entry_error(path, f"must be a number, got {value!r}")
    v = float(value)
    if not math.isfinite(v):
        raise entry_error(path, f"must be finite, got {value!r}")
    if positive and v <= 0.0:
        raise entry_error(path, f"must be > 0, got {value!r}")
    if nonneg and v < 0.0:
        raise entry_error(path, f"must be >= 0, got {value!r}")
    return v


def check_integer(value, path: str, minimum: int = 1) -> int:
    """``value`` as an int >= ``minimum`` (a bool is not one)."""
    if isinstance(value, bool) or not isinstance(value, int) or value < minimum:
        raise entry_error(path, f"must be an integer >= {minimum}, got {value!r}")
    return int(value)


def check_triple(value, path: str) -> tuple[float, float, float]:
    """``value`` as three finite floats."""
    if not isinstance(value, list | tuple) or len(value) != 3:
        raise entry_error(path, f"must be a list of 3 numbers, got {value!r}")
    return tuple(check_number(v, f"{path}[{i}]") for i, v in enumerate(value))
