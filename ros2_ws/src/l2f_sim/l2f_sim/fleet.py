"""Which node processes a fleet runs: one description used by ./l2f and by ros2 launch.

:func:`fleet_node_specs` lists, for a plan file and its UAS, the shared conflict-resolution
service and per UAS (namespace ``/uas_<id>``) a planner node and a trajectory-broadcast
node; with ``deconfliction`` a CA-MPC node (``l2f_deconflict``'s ``ca_mpc_node``, when it
is installed), and with ``follow_plans`` a plan follower for every UAS without one (it flies
the plan unmodified). :func:`simulator_node_spec` is the simulator that closes the loop.
:mod:`l2f_sim.launcher` starts these specs as processes here; ``launch/fleet.launch.py``
turns the same specs into ``launch_ros`` actions on a native install.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path

import yaml

from l2f_deconflict.nodes.broadcast_parameters import BROADCAST_PARAMETERS
from l2f_deconflict.nodes.ca_mpc_parameters import CA_MPC_PARAMETERS
from l2f_sim.launcher import NodeSpec, resolve_executable

CA_MPC = ("l2f_deconflict", "ca_mpc_node")
"""Package and executable of the CA-MPC node (Algorithm 1's per-UAS side)."""
PLAN_FOLLOWER = ("l2f_sim", "plan_follower_node")
SIMULATOR = ("l2f_sim", "simulator_node")
VIZ = ("l2f_sim", "viz_node")
UAS_HOST = ("l2f_sim", "uas_host")
RESOLVE_SERVICE = "/l2f/resolve_conflict"
"""The conflict-resolution service as the fleet runs it (the server in namespace /l2f)."""
BROADCAST_KEYS = tuple(
    s.name for s in CA_MPC_PARAMETERS.select(scenario=True) if s.name in BROADCAST_PARAMETERS
)
"""Scenario settings of the CA-MPC node that the trajectory-broadcast node declares too
(same meaning): a vehicle's ``comm_range`` reaches both."""


@dataclass(frozen=True)
class FleetConfig:
    """Settings shared by the fleet's nodes.

    Attributes
    ----------
    policy : str
        Conflict-resolution policy of the service (``greedy``, ``random``, ``milp``, ...).
    delta : float
        Minimum separation [m], inf-norm.
    start_delay_s : float
        Step 0 of every plan is flown this long after its planner node starts [s].
    start_time_s : float
        When > 0, step 0 of every plan is flown at this ROS time instead [s] (one
        departure for a wall-clock fleet whose planners start at different moments).
    horizon_steps : int
        Look-ahead length N.
    deconfliction : bool
        Add a ``ca_mpc_node`` per UAS (only if that executable is installed).
    follow_plans : bool
        Add a ``plan_follower_node`` per UAS that has no CA-MPC node (setpoints = plan).
    use_sim_time : bool
        Every node runs on ``/clock`` (set when a simulator node publishes it).
    conflict_detection : bool
        Include the conflict-resolution service and the trajectory-broadcast nodes.
    ca_mpc_parameters : dict
        Further parameters of every CA-MPC node (margins, ``smooth_inputs``, ...); those
        of :data:`BROADCAST_KEYS` go to the broadcast nodes too.
    vehicle_parameters : dict
        UAS id -> parameters over ``ca_mpc_parameters`` for that UAS' CA-MPC and broadcast
        nodes (a vehicle with settings of its own, e.g. a shorter ``comm_range``). A
        process hosting several UAS gets them from a parameter file keyed by each node's
        fully qualified name (``fleet_node_specs``' ``params_dir``).
    visualization : bool
        Add the visualisation node (paths and markers for RViz / Foxglove).
    mission_file : str
        Mission YAML whose regions the visualisation node draws (optional).
    compose_uas : bool
        With the CA-MPC nodes, run each UAS' planner, broadcast and CA-MPC nodes in one
        process (``uas_host``) instead of three (same nodes, fewer interpreters).
    uas_per_host : int
        With ``compose_uas``, host this many UAS per process (``uas_host --uas-ids``: one
        look-ahead subscription and one ``/clock`` subscription per process, lean nodes:
        see :mod:`l2f_core.ros.hosting`; INFO events on the events topic and in
        the bag, not in the log); 1: one process per UAS.
    """

    policy: str = "greedy"
    delta: float = 0.1
    start_delay_s: float = 3.0
    start_time_s: float = 0.0
    horizon_steps: int = 40
    deconfliction: bool = False
    follow_plans: bool = False
    use_sim_time: bool = False
    conflict_detection: bool = True
    ca_mpc_parameters: dict = field(default_factory=dict)
    vehicle_parameters: dict = field(default_factory=dict)
    visualization: bool = False
    mission_file: str = ""
    compose_uas: bool = False
    uas_per_host: int = 1

    def __post_init__(self) -> None:
        if int(self.uas_per_host) != self.uas_per_host or self.uas_per_host < 1:
            raise ValueError(f"uas_per_host must be an int >= 1, got {self.uas_per_host!r}")
        if not self.delta > 0.0:
            raise ValueError(f"delta must be > 0, got {self.delta!r}")
        if self.horizon_steps < 1:
            raise ValueError(f"horizon_steps must be >= 1, got {self.horizon_steps!r}")
        if self.start_delay_s < 0.0:
            raise ValueError(f"start_delay_s must be >= 0, got {self.start_delay_s!r}")
        if not self.start_time_s >= 0.0:
            raise ValueError(f"start_time_s must be >= 0, got {self.start_time_s!r}")


def uas_namespace(uas_id: int) -> str:
    """Namespace of a UAS' nodes."""
    return f"/uas_{int(uas_id)}"


def executable_installed(package: str, executable: str) -> bool:
    """Whether ``ros2 run package executable`` would find something (ament index)."""
    try:
        resolve_executable(package, executable)
    except ValueError:
        return False
    return True


def _vehicle_params_file(path: Path, chunk: list[int], config: FleetConfig) -> None:
    """The parameter file of a process hosting ``chunk``: every key a vehicle of it sets.

    Each node of the chunk gets each such key it declares (its vehicle's value, else the
    fleet's; a key the fleet leaves unset keeps the node's default), by exact name: a
    ``-p`` on the command line would outrank a named entry listed before it.
    """
    own = {u: config.vehicle_parameters.get(u, {}) for u in chunk}
    keys = sorted({k for params in own.values() for k in params})
    doc = {}
    for uas in chunk:
        values = {k: own[uas].get(k, config.ca_mpc_parameters.get(k)) for k in keys}
        values = {k: v for k, v in values.items() if v is not None}
        by_node = {
            "ca_mpc": values,
            "trajectory_broadcast": {k: v for k, v in values.items() if k in BROADCAST_KEYS},
        }
        for name, params in by_node.items():
            if params:
                doc[f"/uas_{uas}/{name}"] = {"ros__parameters": params}
    path.write_text(yaml.safe_dump(doc, sort_keys=False))


def fleet_node_specs(
    plan_file: str,
    uas_ids: Sequence[int],
    config: FleetConfig = FleetConfig(),
    params_dir: Path | None = None,
) -> list[NodeSpec]:
    """Node processes of a fleet flying the plans of ``plan_file``.

    ``params_dir``: where the parameter files of processes hosting several UAS with
    ``config.vehicle_parameters`` are written (``uas_host_<first id>.yaml``).
    """
    ids = [int(i) for i in uas_ids]
    if not ids or len(set(ids)) != len(ids) or min(ids) <= 0:
        raise ValueError(f"uas_ids must be distinct positive ids, got {list(uas_ids)}")
    unknown = sorted(set(config.vehicle_parameters) - set(ids))
    if unknown:
        raise ValueError(f"vehicle_parameters: uas {unknown[0]} is not in the fleet {ids}")
    sim = {"use_sim_time": True} if config.use_sim_time else {}
    ca_mpc = config.deconfliction and executable_installed(*CA_MPC)
    specs = []
    composed = ca_mpc and config.compose_uas and config.conflict_detection
    if config.conflict_detection:
        specs.append(
            NodeSpec(
                "l2f_deconflict",
                "conflict_resolution_server",
                "/l2f",
                {"policy": config.policy, **sim},
                required=False,  # the CA-MPC nodes fall back to a local policy
            )
        )
    shared = {  # per node kind, the parameters every UAS' node gets
        "planner": {
            "plan_file": plan_file,
            "start_delay_s": config.start_delay_s,
            **({"start_time_s": config.start_time_s} if config.start_time_s > 0.0 else {}),
        },
        "broadcast": {
            "delta": config.delta,
            "horizon_steps": config.horizon_steps,
            **{
                k: config.ca_mpc_parameters[k]
                for k in BROADCAST_KEYS
                if k in config.ca_mpc_parameters
            },
        },
        "campc": {
            "delta": config.delta,
            "policy": config.policy,
            # the start waits until every vehicle has discovered the others' broadcasters
            "fleet_size": len(ids) if config.conflict_detection else 0,
            **config.ca_mpc_parameters,
        },
    }
    hosts = config.uas_per_host if composed else 1
    if hosts > 1:
        # Several UAS per process: their namespaces and uas_ids come from --uas-ids.
        for i in range(0, len(ids), hosts):
            chunk = ids[i : i + hosts]
            params = {k: v for kind in shared.values() for k, v in kind.items()}
            params_file = ""
            if any(u in config.vehicle_parameters for u in chunk):
                if params_dir is None:
                    raise ValueError("vehicle_parameters of a multi-UAS host need a params_dir")
                path = Path(params_dir) / f"uas_host_{chunk[0]}.yaml"
                _vehicle_params_file(path, chunk, config)
                params_file = str(path)
                for u in chunk:
                    for k in config.vehicle_parameters.get(u, {}):
                        params.pop(k, None)  # in the file, by node
            specs.append(
                NodeSpec(
                    *UAS_HOST,
                    "",
                    params | {"lean_uas_nodes": True, "log_info_events": False} | sim,
                    params_file=params_file,
                    name=f"uas_host_{chunk[0]}",
                    arguments=("--uas-ids", ",".join(map(str, chunk))),
                )
            )
    for uas in ids if hosts == 1 else []:
        ns = uas_namespace(uas)
        own = config.vehicle_parameters.get(uas, {})
        planner, broadcast, campc = ({"uas_id": uas, **shared[k]} for k in shared)
        broadcast.update({k: v for k, v in own.items() if k in BROADCAST_KEYS})
        campc.update(own)
        if composed:
            # One process, the same three nodes: each takes the parameters it declares.
            specs.append(NodeSpec(*UAS_HOST, ns, {**planner, **broadcast, **campc, **sim}))
            continue
        specs.append(NodeSpec("l2f_planner", "planner_node", ns, {**planner, **sim}))
        if config.conflict_detection:
            specs.append(
                NodeSpec("l2f_deconflict", "trajectory_broadcast_node", ns, {**broadcast, **sim})
            )
        if ca_mpc:
            specs.append(NodeSpec(*CA_MPC, ns, {**campc, **sim}))
        elif config.follow_plans:
            specs.append(NodeSpec(*PLAN_FOLLOWER, ns, {"uas_id": uas, **sim}))
    if config.visualization:
        viz = {"uas_ids": ids, **sim}
        if config.mission_file:
            viz["mission_file"] = config.mission_file
        specs.append(NodeSpec(*VIZ, "", viz, required=False))  # drawing only
    return specs


def simulator_node_spec(params_file: str, parameters: dict | None = None) -> NodeSpec:
    """The simulator node (root namespace), configured by a ``--params-file``.

    Its parameters (vehicle ids, initial positions, rates, ...) are listed in
    :mod:`l2f_sim.nodes.simulator_node`; ``parameters`` adds ``-p`` overrides.
    """
    return NodeSpec(
        *SIMULATOR, "", dict(parameters or {}), params_file=params_file, name="simulator"
    )
