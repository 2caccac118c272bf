"""The CA-MPC node parameters of a ``./l2f sim`` run: the scenario's, a file's, the flags'.

Every CA-MPC node of a run gets the scenario's ``deconfliction`` settings, then those of a
ROS 2 parameter file (``--ca-mpc-params``), then those of the flags; a vehicle's own
settings (the scenario's ``vehicles[i].deconfliction``, a file's ``/uas_<id>/ca_mpc``
entries) go over them for that UAS. The file's keys and the flags come from the CA-MPC
node's parameter table (:data:`l2f_deconflict.nodes.ca_mpc_parameters.CA_MPC_PARAMETERS`),
and each value is checked against its row. No rclpy here.
"""

from __future__ import annotations

import argparse
import difflib
import re
from pathlib import Path

import numpy as np
import yaml

from l2f_core.params import RCLPY_PARAMETERS, Kind, ParamSpec
from l2f_deconflict.nodes.ca_mpc_parameters import CA_MPC_PARAMETERS
from l2f_sim.fleet import BROADCAST_KEYS
from l2f_sim.scenario_deconfliction import SETTINGS, Deconfliction

FLAGS = CA_MPC_PARAMETERS.select(flag=True)
"""The rows that ``./l2f sim`` has a flag for (``--separation-margin``, ...)."""

_CA_MPC_ENTRIES = ("/**", "/**/ca_mpc", "/*/ca_mpc", "ca_mpc")
"""Entries of a parameter file that apply to every UAS' CA-MPC node (``/uas_<id>/ca_mpc``)."""
_VEHICLE_ENTRY = re.compile(r"^/?uas_([0-9]+)/ca_mpc$")
"""An entry for one UAS' CA-MPC node: ``/uas_<id>/ca_mpc`` (or without the leading slash)."""
RUN_OWNED = ("uas_id", "delta", "policy", "fleet_size", "use_sim_time", "horizon_steps", "dt")
"""CA-MPC parameters a run sets itself (from the scenario and the fleet): a file's are left out."""


def read_ca_mpc_parameters(path: Path) -> tuple[dict, dict[int, dict]]:
    """(every UAS' CA-MPC parameters, UAS id -> its own over them) of a ROS 2 parameter file.

    For ``--ca-mpc-params``. The entries that name every UAS' CA-MPC node (``/**``,
    ``/**/ca_mpc``, ``/*/ca_mpc``, ``ca_mpc``) or one of them (``/uas_<id>/ca_mpc``) are
    applied as rcl applies them to a node: in the file's order, a later entry over an
    earlier one (so an id's entry listed before a ``/**`` loses the keys both set). Keys of
    :data:`RUN_OWNED` are left out. Raises ``ValueError`` naming the file and entry when it
    cannot be read or holds no such entry.
    """
    try:
        doc = yaml.safe_load(Path(path).read_text())
    except (OSError, yaml.YAMLError) as exc:
        raise ValueError(f"--ca-mpc-params {path}: {exc}") from None
    if not isinstance(doc, dict):
        raise ValueError(f"--ca-mpc-params {path}: must be a mapping of node names")
    entries: list[tuple[int | None, dict]] = []  # (UAS id or None: every UAS, parameters)
    for node, entry in doc.items():
        one = _VEHICLE_ENTRY.match(str(node))
        if node not in _CA_MPC_ENTRIES and one is None:
            continue
        values = entry.get("ros__parameters") if isinstance(entry, dict) else None
        if not isinstance(values, dict):
            raise ValueError(f"--ca-mpc-params {path}: {node}: needs a ros__parameters mapping")
        for key, value in values.items():
            if isinstance(value, dict | list) or value is None:
                raise ValueError(
                    f"--ca-mpc-params {path}: {node}.{key}: must be a scalar, got {value!r}"
                )
            if isinstance(value, float) and not np.isfinite(value):
                raise ValueError(
                    f"--ca-mpc-params {path}: {node}.{key}: must be finite, got {value}"
                )
            if key not in CA_MPC_PARAMETERS.names | RCLPY_PARAMETERS and key not in RUN_OWNED:
                near = difflib.get_close_matches(key, sorted(CA_MPC_PARAMETERS.names), n=1)
                hint = f" (did you mean {near[0]}?)" if near else ""
                raise ValueError(
                    f"--ca-mpc-params {path}: {node}.{key}: not a parameter of the CA-MPC node"
                    f"{hint}"
                )
            if key in CA_MPC_PARAMETERS and key not in RUN_OWNED:
                problem = CA_MPC_PARAMETERS[key].problem(value)
                if problem:
                    raise ValueError(f"--ca-mpc-params {path}: {node}.{key}: {problem}")
        kept = {k: v for k, v in values.items() if k not in RUN_OWNED}
        entries.append((int(one.group(1)) if one else None, kept))
    if not entries:
        known = ", ".join((*_CA_MPC_ENTRIES, "/uas_<id>/ca_mpc"))
        raise ValueError(f"--ca-mpc-params {path}: no entry for the CA-MPC node ({known})")

    def applied(uas: int | None) -> dict:
        params: dict = {}
        for target, values in entries:
            if target is None or target == uas:
                params.update(values)
        return params

    shared = applied(None)
    own = {}
    for uas in sorted({t for t, _ in entries if t is not None}):
        full = applied(uas)
        own[uas] = {k: v for k, v in full.items() if k not in shared or shared[k] != v}
    return shared, own


def off_the_paper(params: dict) -> dict:
    """The keys of ``params`` that ``--paper-campc`` leaves: all but the improvements' switches.

    The switches are the scenario's ``deconfliction`` settings; the radio
    (:data:`l2f_sim.fleet.BROADCAST_KEYS`) stays, since a vehicle that hears its peers
    within 0.5 m only does so whatever it solves, and so do the node's other parameters
    (timeouts, rates) from ``--ca-mpc-params``.
    """
    switches = set(SETTINGS) - set(BROADCAST_KEYS)
    return {k: v for k, v in params.items() if k not in switches}


def run_ca_mpc_parameters(sc, args) -> dict:
    """CA-MPC node parameters of the run.

    The scenario's, then ``--ca-mpc-params``' (with ``--paper-campc`` the paper's over
    both, see :func:`off_the_paper`), then the flags'.
    """
    params = sc.deconfliction.ca_mpc_parameters()
    if args.ca_mpc_params is not None:
        params.update(read_ca_mpc_parameters(args.ca_mpc_params)[0])
    if args.paper_campc:
        params = {**Deconfliction().ca_mpc_parameters(), **off_the_paper(params)}
    for spec in FLAGS:
        value = getattr(args, spec.name)
        if value is not None:
            params[spec.name] = flag_value(spec, value)
    return params


def vehicle_ca_mpc_parameters(sc, args) -> dict[int, dict]:
    """UAS id -> its own CA-MPC parameters.

    The scenario's, then ``--ca-mpc-params``' entries for it (``/uas_<id>/ca_mpc``); with
    ``--paper-campc`` only what :func:`off_the_paper` leaves of them.
    """
    own = sc.vehicle_ca_mpc_parameters()
    if args.ca_mpc_params is not None:
        for uas, params in read_ca_mpc_parameters(args.ca_mpc_params)[1].items():
            if uas not in sc.uas_ids:
                raise ValueError(
                    f"--ca-mpc-params {args.ca_mpc_params}: /uas_{uas}/ca_mpc: uas {uas} is "
                    f"not in the scenario (has {sc.uas_ids})"
                )
            own[uas] = {**own.get(uas, {}), **params}
    if args.paper_campc:
        own = {u: off_the_paper(p) for u, p in own.items()}
    return {u: p for u, p in own.items() if p}


def flag_value(spec: ParamSpec, given):
    """The parameter value of a flag's argument (``on``/``off`` for a switch), checked."""
    if spec.kind is Kind.BOOL:
        return given == "on"
    if spec.kind is Kind.FLOAT and not np.isfinite(given):
        raise ValueError(f"{spec.flag_name} must be {spec.requirement or 'finite'}, got {given}")
    return spec.validate(given, spec.flag_name)


def add_ca_mpc_flags(parser: argparse.ArgumentParser) -> None:
    """One ``--<name>`` flag per row of :data:`FLAGS`, overriding the scenario and the file."""
    for spec in FLAGS:
        unit = f" [{spec.unit}]" if spec.unit else ""
        text = f"override: {spec.description}{unit}"
        if spec.kind is Kind.BOOL:
            parser.add_argument(spec.flag_name, choices=("on", "off"), default=None, help=text)
        elif spec.choices:
            parser.add_argument(spec.flag_name, choices=spec.choices, default=None, help=text)
        else:
            kind, metavar = (int, "N") if spec.kind is Kind.INT else (float, "X")
            parser.add_argument(
                spec.flag_name, type=kind, default=None, metavar=metavar, help=text
            )
