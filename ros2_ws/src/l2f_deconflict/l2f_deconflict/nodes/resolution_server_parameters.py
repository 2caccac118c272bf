"""The conflict-resolution server's parameters, defined once (see :mod:`l2f_core.params`).

No rclpy here: the documentation reads the table too.
"""

from __future__ import annotations

from l2f_core.params import Kind, ParamSpec, ParamTable

INT, FLOAT, STR = Kind.INT, Kind.FLOAT, Kind.STRING

RESOLUTION_SERVER_PARAMETERS = ParamTable(
    "conflict_resolution_server",
    "Answers `ResolveConflict` with one separation face per step "
    "(`conflict_resolution_server`, namespace `/l2f`).",
    (
        ParamSpec("policy", STR, "greedy", "policy of a request that names none"),
        ParamSpec("fallback_policy", STR, "greedy", "policy that answers when the policy fails"),
        ParamSpec("u_max", FLOAT, 5.9, "input bound per axis of the policies' model", "m/s^2",
                  low=0.0, low_open=True, finite=True),
        ParamSpec("v_max", FLOAT, 2.0, "velocity bound per axis of the policies' model", "m/s",
                  low=0.0, low_open=True, finite=True),
        ParamSpec("seed", INT, 0, "seed of the randomised policies"),
        ParamSpec("lstm_model_path", STR, "",
                  "model file of the lstm policy ('': the shipped one)"),
    ),
)  # fmt: skip
"""Every parameter of the conflict-resolution server."""
