"""The lockstep harness' methods by name: the registry ``./l2f fleet --method`` reads.

:data:`METHODS` maps a name to a zero-argument factory returning a fresh
:class:`~l2f_sim.lockstep.methods.FleetMethod`; each factory imports its method only
when called, so a method's dependencies (``rvo23d`` for ``orca``) are needed only by
the runs that fly it. A new method is one more entry here.
"""

from __future__ import annotations

import importlib.util
from collections.abc import Callable

from l2f_sim.lockstep.methods import FleetMethod, NoneMethod


def _pairwise() -> FleetMethod:
    from l2f_sim.lockstep.protocol_methods import ProtocolMethod

    return ProtocolMethod("pairwise")


def _paper() -> FleetMethod:
    from l2f_sim.lockstep.protocol_methods import ProtocolMethod

    return ProtocolMethod("paper")


def _orca() -> FleetMethod:
    from l2f_sim.lockstep.orca import OrcaMethod

    return OrcaMethod()


def _multi() -> FleetMethod:
    """The multi-UAS agents (:mod:`l2f_deconflict.multi`) behind the look-ahead interface.

    ``MultiAgent`` has ProtocolAgent's interface (``set_plan``, ``on_lookahead``,
    ``tick``, ``lookahead``, ``setpoint``, ``conflict_request`` -> None), so the protocol
    driver flies it.
    """
    from l2f_sim.lockstep.protocol_methods import ProtocolMethod

    return ProtocolMethod("multi")


def multi_available() -> bool:
    """Whether the multi-UAS package is installed."""
    try:
        return importlib.util.find_spec("l2f_deconflict.multi") is not None
    except ModuleNotFoundError:
        return False


METHODS: dict[str, Callable[[], FleetMethod]] = {
    "none": NoneMethod,
    "pairwise": _pairwise,
    "paper": _paper,
    "orca": _orca,
    "multi": _multi,
}
"""Method name -> factory. ``multi`` is offered only when :func:`multi_available`."""

DEFAULT_METHOD = "pairwise"
"""The CA-MPC node's shipped method: the pairwise protocol with config/onboard.yaml."""


def method_names() -> tuple[str, ...]:
    """The methods this installation offers."""
    return tuple(m for m in METHODS if m != "multi" or multi_available())


def make_method(name: str) -> FleetMethod:
    """A fresh method by name (``ValueError`` naming ``--method`` when unknown)."""
    if name not in method_names():
        raise ValueError(f"--method: unknown method {name!r} (known: {', '.join(method_names())})")
    return METHODS[name]()
