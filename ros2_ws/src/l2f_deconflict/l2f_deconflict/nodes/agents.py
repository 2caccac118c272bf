"""The CA-MPC node's agent from its parameters: the pairwise protocol or the multi-UAS method.

:func:`make_agent` builds a :class:`~l2f_deconflict.protocol.ProtocolAgent` for
``method: pairwise`` and a :class:`MultiNodeAgent` for ``method: multi``. The node calls
the same methods on either: the multi-UAS method exchanges no proposals, so the adapter
answers the exchange calls with nothing (no request, empty :class:`Actions`). No rclpy here.
"""

from __future__ import annotations

import time

import numpy as np

from l2f_deconflict.campc import CampcConfig
from l2f_deconflict.multi import MultiAgent
from l2f_deconflict.nodes.ca_mpc_parameters import multi_config, protocol_config
from l2f_deconflict.protocol import (
    Actions,
    EventCode,
    Level,
    OutcomeCode,
    ProtocolAgent,
    ProtocolEvent,
)


class MultiNodeAgent:
    """A :class:`MultiAgent` behind the node's protocol calls.

    Every look-ahead call goes to the agent (``agent``). Each adoption of a cycle is
    reported as an event for the bag: ``resolved`` for a checked revision, value its least
    separation to the neighbours [m]; ``resolution_failed`` (a warning) for a brake to
    hover or an uncleared trajectory.
    """

    def __init__(self, agent: MultiAgent) -> None:
        self.agent = agent

    @property
    def config(self):
        """The agent's :class:`~l2f_deconflict.multi.MultiConfig` (priority, resolve_delta)."""
        return self.agent.config

    @property
    def model(self):
        """The agent's vehicle model (the node's onboard policy is built on it)."""
        return self.agent.model

    def warm_up(self) -> None:
        """Build and solve the CA-MPC once, before the flight."""
        self.agent.warm_up()

    def set_plan(self, t0: float, dt: float, states: np.ndarray, rho: float) -> Actions:
        """Adopt a mission plan."""
        return self.agent.set_plan(t0, dt, states, rho)

    def on_odometry(self, t: float, state: np.ndarray) -> None:
        """Measured state ``[p, v]`` at ``t``."""
        self.agent.on_odometry(t, state)

    def on_lookahead(self, la, now: float) -> Actions:
        """A neighbour's look-ahead."""
        return self.agent.on_lookahead(la, now)

    def lookahead(self, now: float):
        """Look-ahead of this UAS from the step at or before ``now``."""
        return self.agent.lookahead(now)

    def setpoint(self, t: float):
        """Setpoint of the intended trajectory at ``t``."""
        return self.agent.setpoint(t)

    def tick(self, now: float) -> Actions:
        """The method's cycle, its adoptions also reported as events."""
        actions = self.agent.tick(now)
        events = []
        for a in actions.adoptions:
            revised = a.outcome is OutcomeCode.REVISED
            events.append(
                ProtocolEvent(
                    EventCode.RESOLVED if revised else EventCode.RESOLUTION_FAILED,
                    Level.INFO if revised else Level.WARN,
                    a.peer,
                    f"multi: {'revision' if revised else 'fallback'} adopted from "
                    f"{a.first_step * self.agent.config.dt:.3f} s, nearest neighbour {a.peer}",
                    a.min_separation,
                )
            )
        return actions + Actions(events=tuple(events)) if events else actions

    def conflict_request(self, now: float, peer: int | None = None) -> None:
        """None: the method asks no conflict-resolution service."""
        return None

    def unanswered_request(self, now: float) -> None:
        """None: no exchange is ever left unanswered."""
        return None

    def begin_exchange(self, *args, **kwargs) -> Actions:
        """Nothing: the method starts no exchange."""
        return Actions()

    def on_proposal(self, proposal, now: float) -> Actions:
        """Nothing: proposals are not part of the method."""
        return Actions()

    def on_outcome(self, outcome, now: float) -> Actions:
        """Nothing: outcomes are not part of the method."""
        return Actions()


def make_agent(values: dict) -> ProtocolAgent | MultiNodeAgent:
    """The agent of the node's parameter values (name -> value), by ``method``.

    ``pairwise``: the protocol agent, its exchange ids seeded from the wall clock and the
    id (so that a restarted node's ids differ); with ``smooth_inputs`` its CA-MPCs prefer
    inputs close to the plan's. ``multi``: the multi-UAS agent.
    """
    method = values.get("method", "pairwise")
    if method == "multi":
        return MultiNodeAgent(MultiAgent(multi_config(values)))
    if method != "pairwise":
        raise ValueError(f"method must be 'pairwise' or 'multi', got {method!r}")
    cfg = protocol_config(values)
    # The paper's CA-MPC minimises slack only; its LP vertices switch the accelerations
    # between the bounds every step, which a real vehicle cannot track. The smooth
    # variant keeps the same slack optimum and prefers inputs close to the plan's.
    smooth = CampcConfig.smooth(input_rate_weight=values["input_rate_weight"])
    return ProtocolAgent(
        cfg,
        epoch=(time.time_ns() ^ (cfg.uas_id << 20)) & 0xFFFFFFFF,
        campc_config=smooth if values["smooth_inputs"] else None,
    )
