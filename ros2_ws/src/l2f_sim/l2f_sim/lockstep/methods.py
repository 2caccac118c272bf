"""The interface a deconfliction method offers the lockstep harness, and plans flown as-is.

A :class:`FleetMethod` holds the onboard state of every UAS of one run. The harness
(:mod:`l2f_sim.lockstep.harness`) calls, once per 10 Hz cycle and UAS, :meth:`FleetMethod.
cycle` with the UAS' measured state and the peer messages delivered to it, and sends the
:class:`Message` s it returns to the other UAS through a link with delay and loss. A
*reactive* method gets each message as it arrives (:meth:`FleetMethod.on_message`, as a
ROS subscription callback does), the others in the next cycle's inbox. Between cycles
the vehicle tracks :meth:`FleetMethod.setpoint`.

Methods, by name (:data:`l2f_sim.lockstep.registry.METHODS`,
:func:`~l2f_sim.lockstep.registry.make_method`):

``none``
    The plans flown as they are (:class:`NoneMethod`).
``pairwise``, ``paper``
    Algorithm 1 by :class:`~l2f_deconflict.protocol.ProtocolAgent`: with the shipped
    settings (``config/onboard.yaml``) or the paper's (``config/paper.yaml``)
    (:mod:`l2f_sim.lockstep.protocol_methods`).
``orca``
    ORCA-3D (RVO2-3D, :mod:`l2f_sim.lockstep.orca`).
``multi``
    The multi-UAS method of :mod:`l2f_deconflict.multi`, when that package is installed.

A further method is one more entry of the registry's ``METHODS``: a name and a
zero-argument factory returning a :class:`FleetMethod`.
"""

from __future__ import annotations

from abc import ABC, abstractmethod
from collections.abc import Mapping, Sequence
from dataclasses import dataclass

import numpy as np

from l2f_deconflict.protocol.fleet_sim import PlanSpec
from l2f_sim.lockstep.plans import plan_point


@dataclass(frozen=True)
class Message:
    """One message on the shared link.

    Attributes
    ----------
    kind : str
        ``lookahead``, ``proposal``, ``outcome``, ``state``, ...
    sender : int
        UAS id of the sender.
    payload : object
        What the receiving method reads (a ``LookAheadData``, ``Proposal``, ...).
    size_bytes : int
        Serialised size of the equivalent ``l2f_interfaces`` message [bytes].
    to : int or None
        Receiver (None: every other UAS, a shared topic).
    """

    kind: str
    sender: int
    payload: object
    size_bytes: int
    to: int | None = None


@dataclass(frozen=True)
class Command:
    """A setpoint: position [m], velocity [m/s], acceleration feed-forward [m/s^2], (3,) each."""

    position: np.ndarray
    velocity: np.ndarray
    acceleration: np.ndarray


class FleetMethod(ABC):
    """The onboard deconfliction of every UAS of one run (see the module docstring)."""

    name: str = ""
    reactive: bool = False
    """True: :meth:`on_message` handles each message when it arrives; False: inbox."""

    @abstractmethod
    def start(self, plans: Mapping[int, PlanSpec], delta: float, seed: int) -> None:
        """Set every UAS up with its plan; ``delta`` [m, inf-norm]; ``seed`` of any draws."""

    @abstractmethod
    def cycle(
        self, uid: int, now: float, inbox: Sequence[Message], state: np.ndarray
    ) -> list[Message]:
        """One cycle of UAS ``uid`` at ``now`` [s] with its measured state (6,); its sends."""

    def on_message(self, uid: int, now: float, message: Message) -> list[Message]:
        """A reactive method's handling of ``message`` arriving at ``uid`` at ``now``."""
        return []

    @abstractmethod
    def setpoint(self, uid: int, t: float) -> Command:
        """What UAS ``uid`` is commanded to fly at time ``t`` [s]."""


class PlanTracking(FleetMethod):
    """Shared part of methods that start from the plans: holds them, setpoints of the plan."""

    def start(self, plans: Mapping[int, PlanSpec], delta: float, seed: int) -> None:
        """Keep the plans."""
        self.plans = dict(plans)
        self.delta = float(delta)
        self.seed = int(seed)

    def plan_command(self, uid: int, t: float) -> Command:
        """The plan of ``uid`` at ``t``."""
        return Command(*plan_point(self.plans[uid], t))


class NoneMethod(PlanTracking):
    """No deconfliction: every UAS flies its plan, sends nothing."""

    name = "none"

    def cycle(self, uid, now, inbox, state) -> list[Message]:
        """Nothing to do."""
        return []

    def setpoint(self, uid: int, t: float) -> Command:
        """The plan."""
        return self.plan_command(uid, t)
