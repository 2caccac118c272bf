"""A scenario's ``deconfliction`` settings: the CA-MPC node parameters a scenario file sets.

The keys are the rows of :data:`l2f_deconflict.nodes.ca_mpc_parameters.CA_MPC_PARAMETERS`
marked ``scenario`` (``docs/parameters.md`` lists them), plus ``enabled`` and ``policy``;
each is checked against its row, and a refusal names its path
(``vehicles[0].deconfliction.comm_range: must be > 0, got 0``). A row marked ``always``
reaches the nodes with its default when the file leaves it out; one marked ``when_set``
only when the file sets it (otherwise the node's own default applies). No rclpy here.
"""

from __future__ import annotations

from dataclasses import dataclass, replace

from l2f_core.params import Kind, ScenarioUse
from l2f_deconflict.nodes.ca_mpc_parameters import CA_MPC_PARAMETERS
from l2f_sim.scenario_checks import check_integer, check_mapping, check_number, entry_error

POLICIES = ("greedy", "random", "milp", "lstm")
"""Conflict-resolution policies a scenario may name."""

SCORINGS = CA_MPC_PARAMETERS["candidate_scoring"].choices
"""``deconfliction.candidate_scoring`` values (ProtocolConfig.candidate_scoring)."""

OTHERS_RULES = CA_MPC_PARAMETERS["others_rule"].choices
"""``deconfliction.others_rule`` values (ProtocolConfig.others_rule)."""

SETTINGS = {s.name: s for s in CA_MPC_PARAMETERS.select(scenario=True)}
"""Name -> row of every CA-MPC parameter a scenario's ``deconfliction`` may set."""

DECONFLICTION_KEYS = frozenset({"enabled", "policy", *SETTINGS})
"""Keys of a scenario's ``deconfliction`` mapping."""

VEHICLE_DECONFLICTION_KEYS = frozenset(SETTINGS)
"""Keys of a vehicle's own ``deconfliction`` (its CA-MPC and broadcast nodes'; the service
and its policy are the fleet's)."""


@dataclass(frozen=True)
class Deconfliction:
    """Deconfliction settings (``deconfliction:`` of a scenario).

    Every CA-MPC setting is also an attribute (``d.tube_margin``): the file's value, else
    the row's default for an ``always`` row, else None (the node's default applies).

    Attributes
    ----------
    enabled : bool
        CA-MPC nodes fly the vehicles (else plan followers).
    policy : str
        Conflict-resolution policy of the service.
    settings : tuple of (name, value) pairs
        The CA-MPC settings the file sets, checked against their rows.
    """

    enabled: bool = True
    policy: str = "greedy"
    settings: tuple[tuple[str, object], ...] = ()

    def __getattr__(self, name: str):
        """A CA-MPC setting by name (see the class docstring)."""
        spec = SETTINGS.get(name)
        if spec is None:
            raise AttributeError(f"{type(self).__name__} has no attribute {name!r}")
        given = dict(self.settings)
        if name in given:
            return given[name]
        return spec.default if spec.scenario is ScenarioUse.ALWAYS else None

    def ca_mpc_parameters(self) -> dict:
        """The CA-MPC node parameters these settings stand for."""
        given = dict(self.settings)
        params = {}
        for name, spec in SETTINGS.items():
            if name in given:
                params[name] = given[name]
            elif spec.scenario is ScenarioUse.ALWAYS:
                params[name] = spec.default
        return params


def _setting(name: str, value, path: str):
    """One CA-MPC setting checked against its row; the error names ``path.name``."""
    spec = SETTINGS[name]
    where = f"{path}.{name}"
    if spec.kind is Kind.FLOAT:
        check_number(value, where)  # a scenario's numbers are finite
    elif spec.kind is Kind.INT:
        check_integer(value, where, int(spec.low) if spec.low is not None else 0)
    return spec.validate(value, f"{where}:")


def parse_deconfliction(dec: dict, path: str) -> Deconfliction:
    """The ``deconfliction`` settings of a mapping already checked against its keys.

    ``path`` names the mapping in errors (``deconfliction``, ``vehicles[0].deconfliction``).
    """
    enabled = dec.get("enabled", True)
    if not isinstance(enabled, bool):
        raise entry_error(f"{path}.enabled", f"must be true or false, got {enabled!r}")
    policy = dec.get("policy", "greedy")
    if policy not in POLICIES:
        raise entry_error(
            f"{path}.policy", f"unknown policy {policy!r} (known: {', '.join(POLICIES)})"
        )
    settings = []
    for name, spec in SETTINGS.items():
        if name not in dec or (dec[name] is None and spec.scenario is ScenarioUse.WHEN_SET):
            continue
        settings.append((name, _setting(name, dec[name], path)))
    return Deconfliction(enabled, policy, tuple(settings))


def vehicle_parameters(vehicles: list, raw, fleet: dict, deconfliction: Deconfliction) -> list:
    """``vehicles`` (VehicleSpec) with the CA-MPC parameters their own settings change.

    ``raw``: the file's ``vehicles`` list (None: no vehicle has settings of its own);
    ``fleet``: the file's ``deconfliction`` mapping, which each vehicle's keys override.
    """
    if raw is None:
        return vehicles
    shared = deconfliction.ca_mpc_parameters()
    by_id = {}
    for j, spec in enumerate(raw):
        path = f"vehicles[{j}].deconfliction"
        own = check_mapping(spec.get("deconfliction"), path, VEHICLE_DECONFLICTION_KEYS)
        if own:
            params = parse_deconfliction({**fleet, **own}, path).ca_mpc_parameters()
            by_id[int(spec["id"])] = tuple(
                (k, v) for k, v in params.items() if k not in shared or shared[k] != v
            )
    return [replace(v, ca_mpc_parameters=by_id.get(v.uas_id, ())) for v in vehicles]
