"""Algorithm 1 in the lockstep harness: one ProtocolAgent per UAS, as the CA-MPC node runs it.

``pairwise`` flies the shipped settings (``config/onboard.yaml``, the settings of the
shipped scenarios), ``paper`` the paper's (``config/paper.yaml``, what ``./l2f sim
--paper-campc`` flies: the paper's CA-MPC LP, pairwise exchanges). Each file's CA-MPC
entry goes over the node's parameter table defaults and becomes the agent's
:class:`~l2f_deconflict.protocol.ProtocolConfig` through the node's own conversion
(:func:`~l2f_deconflict.nodes.ca_mpc_parameters.protocol_config`); ``smooth_inputs``
selects the smooth CA-MPC as the node does. The conflict-resolution service is the
``greedy`` policy (the scenarios' default), answered within the cycle.

Per cycle a UAS gets its odometry, runs ``tick``, starts at most one exchange
(:func:`~l2f_deconflict.protocol.fleet_sim.start_exchange`) and broadcasts its
look-ahead; look-aheads, proposals and outcomes are handled as they arrive
(:func:`~l2f_deconflict.protocol.fleet_sim.deliver`), through the harness' delayed and
lossy link. ``multi`` drives the agents of :mod:`l2f_deconflict.multi` the same way, with
the settings the node converts from the same file
(:func:`~l2f_deconflict.nodes.ca_mpc_parameters.multi_config`); they start no exchange
and send look-aheads only.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import replace
from pathlib import Path

import numpy as np

import l2f_deconflict
from l2f_core.model import DoubleIntegrator
from l2f_deconflict.campc import CampcConfig
from l2f_deconflict.multi import make_multi_agents
from l2f_deconflict.nodes.ca_mpc_parameters import (
    CA_MPC_PARAMETERS,
    multi_config,
    protocol_config,
)
from l2f_deconflict.protocol import LookAheadData, Outcome, Proposal, ProtocolConfig
from l2f_deconflict.protocol.fleet_sim import PlanSpec, deliver, make_agents, start_exchange
from l2f_deconflict.registry import make_policy
from l2f_sim.lockstep.methods import Command, FleetMethod, Message

SETTINGS_FILES = {"pairwise": "onboard.yaml", "paper": "paper.yaml", "multi": "onboard.yaml"}
"""Method -> the CA-MPC parameter file (l2f_deconflict/config) of its settings."""
POLICY = "greedy"
"""Conflict-resolution policy of the emulated service (the scenarios' default)."""

LOOKAHEAD_FIXED_BYTES = 80
"""Serialised LookAhead without its arrays' elements: header, scalars, length prefixes,
CDR padding [bytes] (a plan look-ahead of N = 40 is 80 + 2 * 41 * 12 = 1,064 bytes)."""
PROPOSAL_FIXED_BYTES = 72
"""ResolutionProposal without its decisions, policy name and look-ahead [bytes]."""
OUTCOME_FIXED_BYTES = 64
"""ResolutionOutcome without its look-ahead [bytes]."""


def config_dir() -> Path:
    """``l2f_deconflict/config`` (source tree, else the package's installed share)."""
    source = Path(l2f_deconflict.__file__).resolve().parents[1] / "config"
    if source.is_dir():
        return source
    from ament_index_python.packages import get_package_share_directory

    return Path(get_package_share_directory("l2f_deconflict")) / "config"


def node_parameters(method: str) -> dict:
    """The CA-MPC node parameter values of ``method``: table defaults, then its file."""
    from l2f_sim.run_parameters import read_ca_mpc_parameters

    values = {s.name: s.default for s in CA_MPC_PARAMETERS.specs}
    values.update(read_ca_mpc_parameters(config_dir() / SETTINGS_FILES[method])[0])
    return values


def method_config(method: str, delta: float) -> tuple[ProtocolConfig, CampcConfig | None]:
    """(protocol settings, CA-MPC settings or None: the paper's LP) of ``method``."""
    values = node_parameters(method)
    config = replace(protocol_config(values), delta=float(delta))
    smooth = CampcConfig.smooth(input_rate_weight=values["input_rate_weight"])
    return config, (smooth if values["smooth_inputs"] else None)


def lookahead_bytes(la: LookAheadData | None) -> int:
    """Serialised size of the LookAhead message of ``la`` (float32 arrays) [bytes].

    Tube centres are sent only up to the last step where they differ from the positions.
    """
    if la is None:
        return LOOKAHEAD_FIXED_BYTES
    steps = len(la.states)
    differs = np.flatnonzero(np.any(la.tube_centers != la.states[:, 0:3], axis=1))
    centres = int(differs[-1]) + 1 if differs.size else 0
    return LOOKAHEAD_FIXED_BYTES + 2 * 12 * steps + 12 * centres


def message_bytes(kind: str, payload) -> int:
    """Serialised size of the l2f_interfaces message of a protocol message [bytes]."""
    if kind == "lookahead":
        return lookahead_bytes(payload)
    if kind == "proposal":
        fixed = PROPOSAL_FIXED_BYTES + len(payload.decisions) + len(payload.policy)
        return fixed + lookahead_bytes(payload.revised)
    return OUTCOME_FIXED_BYTES + lookahead_bytes(payload.revised)


class ProtocolMethod(FleetMethod):
    """Algorithm 1 agents (see the module docstring); ``variant``: a key of SETTINGS_FILES."""

    reactive = True

    def __init__(self, variant: str, multi: Mapping | None = None) -> None:
        """``multi``: MultiConfig fields over its defaults (variant ``multi`` only)."""
        if variant not in SETTINGS_FILES:
            raise ValueError(f"variant must be one of {sorted(SETTINGS_FILES)}, got {variant!r}")
        if multi and variant != "multi":
            raise ValueError(f"multi settings apply to variant 'multi' only, got {variant!r}")
        self.name = variant
        self.multi_settings = dict(multi or {})

    def start(self, plans: Mapping[int, PlanSpec], delta: float, seed: int) -> None:
        """One agent per UAS, warmed up as the nodes are at start-up."""
        if self.name == "multi":
            base = replace(
                multi_config(node_parameters(self.name)),
                delta=float(delta),
                fleet_size=len(plans),
                **self.multi_settings,
            )
            self.agents = make_multi_agents(plans, base)
            dt = base.dt
        else:
            config, campc = method_config(self.name, delta)
            self.agents = make_agents(plans, config, campc)
            dt = config.dt
        for agent in self.agents.values():
            if hasattr(agent, "warm_up"):
                agent.warm_up()
        self.policy = make_policy(POLICY, DoubleIntegrator(dt=dt), seed=int(seed))

    def _messages(self, uid: int, actions) -> list[Message]:
        sent = [("proposal", p) for p in actions.proposals]
        sent += [("outcome", o) for o in actions.outcomes]
        return [Message(kind, uid, m, message_bytes(kind, m)) for kind, m in sent]

    def cycle(self, uid, now, inbox, state) -> list[Message]:
        """Odometry, tick, at most one exchange, the look-ahead broadcast."""
        agent = self.agents[uid]
        agent.on_odometry(now, state)
        out = self._messages(uid, agent.tick(now))
        out += self._messages(uid, start_exchange(agent, self.policy, now))
        la = agent.lookahead(now)
        if la is not None:
            out.append(Message("lookahead", uid, la, lookahead_bytes(la)))
        return out

    def on_message(self, uid: int, now: float, message: Message) -> list[Message]:
        """A peer's look-ahead, proposal or outcome (every UAS hears the shared topics)."""
        if not isinstance(message.payload, LookAheadData | Proposal | Outcome):
            return []
        return self._messages(uid, deliver(self.agents[uid], message.kind, message.payload, now))

    def setpoint(self, uid: int, t: float) -> Command:
        """The agent's intended trajectory at ``t``."""
        sp = self.agents[uid].setpoint(t)
        return Command(sp.position, sp.velocity, sp.acceleration)
