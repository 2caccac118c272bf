"""The CA-MPC node's parameters, defined once: declarations, checks, scenario keys, flags, docs.

:data:`CA_MPC_PARAMETERS` is the table :class:`l2f_deconflict.nodes.ca_mpc_node.CaMpcNode`
declares; :func:`protocol_config` turns its values into the protocol's configuration and
:func:`multi_config` into the multi-UAS method's (``method: multi``). The
rows marked ``scenario`` are a scenario file's ``deconfliction`` settings
(:mod:`l2f_sim.scenario_deconfliction`), those marked ``flag`` are ``./l2f sim`` flags, and
``docs/parameters.md`` is generated from the table (:mod:`l2f_sim.parameter_docs`).

No rclpy here: the simulator's command line checks a parameter file against it before any
node runs.
"""

from __future__ import annotations

import dataclasses

from l2f_core.params import Kind, ParamSpec, ParamTable, ScenarioUse
from l2f_deconflict.campc import OTHERS_WEIGHT, LpBackend
from l2f_deconflict.multi.config import MultiConfig
from l2f_deconflict.protocol import HIGH_OTHERS_WEIGHT, ProtocolConfig

METHODS = ("pairwise", "multi")
"""Values of ``method``: the deconfliction method the node runs."""

SERVICE_TIMEOUT_S = 0.05
"""Default ``service_timeout_s``: the wait for the decisions inside the 0.1 s cycle [s, wall]."""

BOOL, INT, FLOAT, STR = Kind.BOOL, Kind.INT, Kind.FLOAT, Kind.STRING
ALWAYS, WHEN_SET = ScenarioUse.ALWAYS, ScenarioUse.WHEN_SET

CA_MPC_PARAMETERS = ParamTable(
    "ca_mpc",
    "One UAS' side of Algorithm 1 and its setpoints (`ca_mpc_node`, namespace `/uas_<id>`).",
    (
        ParamSpec("uas_id", INT, 1, "this vehicle's id", low=1),
        ParamSpec(
            "method", STR, "pairwise",
            "pairwise: Algorithm 1's exchanges with the conflict-resolution service; multi: "
            "one CA-MPC a cycle against every neighbour in reach, look-aheads only",
            choices=METHODS, scenario=WHEN_SET, flag=True,
        ),
        ParamSpec(
            "priority", INT, 1, "Algorithm 1 priority: the lower (priority, uas_id) yields",
            default_from="uas_id",
        ),
        ParamSpec("horizon_steps", INT, 40, "look-ahead and CA-MPC steps N", low=1),
        ParamSpec("dt", FLOAT, 0.1, "step of the common time grid", "s", low=0.0, low_open=True,
                  finite=True),
        ParamSpec("delta", FLOAT, 0.1, "minimum separation, inf-norm", "m", low=0.0, low_open=True,
                  finite=True),
        ParamSpec("lead_steps", INT, 2, "apply_at = this many step boundaries after the cycle's",
                  low=1),
        ParamSpec("validity_s", FLOAT, 0.5, "this UAS' look-ahead expires this long after its t0",
                  "s", low=0.0, low_open=True, finite=True),
        ParamSpec(
            "comm_range", FLOAT, 10.0, "peers farther than this at the window's start are ignored",
            "m, inf-norm", low=0.0, low_open=True, scenario=WHEN_SET,
        ),
        ParamSpec("odom_timeout_s", FLOAT, 0.3, "odometry older than this is not used", "s",
                  low=0.0, low_open=True, finite=True),
        ParamSpec("u_max", FLOAT, 5.9, "input bound per axis", "m/s^2", low=0.0, low_open=True,
                  finite=True),
        ParamSpec("v_max", FLOAT, 2.0, "velocity bound per axis", "m/s", low=0.0, low_open=True,
                  finite=True),
        ParamSpec("backend", STR, "highs", "CA-MPC LP solver",
                  choices=tuple(b.value for b in LpBackend)),
        ParamSpec("fallback_policy", STR, "greedy",
                  "policy computed locally when the service fails or is late"),
        ParamSpec(
            "separation_margin", FLOAT, 0.0,
            "resolve against delta + this: both UAS' tracking budget (0: the paper)", "m",
            low=0.0, scenario=ALWAYS, flag=True,
        ),
        ParamSpec(
            "tube_margin", FLOAT, 0.0,
            "CA-MPC tubes shrunk by this: one UAS' tracking budget (0: the paper)", "m",
            low=0.0, scenario=ALWAYS, flag=True,
        ),
        ParamSpec(
            "segment_separation", BOOL, False,
            "separation between the samples too (false: the paper's sampled constraints)",
            scenario=ALWAYS, flag=True,
        ),
        ParamSpec(
            "avoid_others", INT, 0,
            "the CA-MPCs also keep apart from this many further peers (0: the paper)",
            low=0, scenario=ALWAYS, flag=True,
        ),
        ParamSpec(
            "candidate_search", INT, 0,
            "decision sequences tried on an emulated exchange when the policy's leave slack "
            "(0: the paper)",
            low=0, scenario=ALWAYS, flag=True,
        ),
        ParamSpec(
            "terminal_margin", FLOAT, 0.0,
            "revisions end this far inside the tube, velocity within this per s of the "
            "plan's (0: the paper)",
            "m", low=0.0, scenario=ALWAYS, flag=True,
        ),
        ParamSpec(
            "candidate_scoring", STR, "flown",
            "flown: the candidate search solves each candidate with the smooth CA-MPC; lp: "
            "with the paper's LP, the chosen one smooth (less CPU)",
            choices=("flown", "lp"), rule="lp or flown", scenario=ALWAYS, flag=True,
        ),
        ParamSpec(
            "others_weight_low", FLOAT, OTHERS_WEIGHT,
            "with avoid_others: weight of a further peer's slack against the conflict "
            "peer's (1) in the low's CA-MPC_1",
            low=0.0, low_open=True, scenario=WHEN_SET, flag=True,
        ),
        ParamSpec(
            "others_weight_high", FLOAT, HIGH_OTHERS_WEIGHT,
            "the same in the high's CA-MPC_2, the exchange's last solve",
            low=0.0, low_open=True, scenario=WHEN_SET, flag=True,
        ),
        ParamSpec(
            "others_rule", STR, "violated",
            "with avoid_others: nearest (the nearest further peers in every solve) or "
            "violated (added where the revision comes within delta of them)",
            choices=("nearest", "violated"), scenario=WHEN_SET, flag=True,
        ),
        ParamSpec(
            "adopt_when_clear", BOOL, False,
            "adopt a zero-slack CA-MPC_1 revision at once and send the proposal as a notice "
            "the high does not answer (false: each revision waits for the high's outcome)",
            scenario=WHEN_SET, flag=True,
        ),
        ParamSpec(
            "search_alone_first", BOOL, False,
            "with candidate_search: take the first candidate whose CA-MPC_1 separates alone "
            "before solving emulated exchanges",
            scenario=WHEN_SET, flag=True,
        ),
        ParamSpec(
            "repeat_proposal", BOOL, False,
            "send an unanswered proposal again each cycle before apply_at (the high answers "
            "a repeat with its outcome): lossy links",
            scenario=WHEN_SET,
        ),
        ParamSpec(
            "follow_late_proposal", BOOL, False,
            "as the high, revise against a proposal that came after its apply_at (its low "
            "flies it, timed out) instead of refusing it: links slower than the lead",
            scenario=WHEN_SET,
        ),
        ParamSpec(
            "high_acts_after_s", FLOAT, 0.0,
            "resolve alone a conflict with a lower-priority peer that has sent no proposal "
            "about it for this long: asymmetric links (0: never)",
            "s, sim time", low=0.0, scenario=WHEN_SET,
        ),
        ParamSpec(
            "multi_neighbours", INT, 8,
            "with method multi: separation rows against at most this many neighbours (the "
            "nearest, K); the others in reach are checked after the solve",
            low=1, scenario=WHEN_SET,
        ),
        ParamSpec(
            "multi_layer_m", FLOAT, 0.3,
            "with method multi: where nothing in the tube and its widenings is clear, try the "
            "path raised or lowered by this much (half the fleet each way; 0: never)",
            "m", low=0.0, scenario=WHEN_SET,
        ),
        ParamSpec(
            "multi_lag_search_steps", INT, 20,
            "with method multi: how far back along its plan a UAS that has waited looks for "
            "the point nearest to it (it then flies the plan that late)",
            "steps", low=1, scenario=WHEN_SET,
        ),
        ParamSpec(
            "multi_lanes", BOOL, True,
            "with method multi: fly the lane of the plan's heading inside the tube (a level "
            "by heading sector and a keep-right offset)",
            scenario=WHEN_SET,
        ),
        ParamSpec(
            "multi_lane_changes", BOOL, True,
            "with method multi: where the wish meets a committed look-ahead, try the other "
            "lanes of the tube (offsets delta + separation_margin apart) before any LP",
            scenario=WHEN_SET,
        ),
        ParamSpec(
            "multi_keep_right", FLOAT, 1.0,
            "with method multi: share of the tube's room by which the lane lies to the right "
            "of the plan",
            low=0.0, high=1.0, finite=True, scenario=WHEN_SET,
        ),
        ParamSpec(
            "multi_sectors_per_level", INT, 4,
            "with method multi: heading sectors per level (the levels repeat every "
            "360 / this degrees; 1: the semicircular rule)",
            low=1, scenario=WHEN_SET,
        ),
        ParamSpec(
            "multi_patience_steps", INT, 25,
            "with method multi: a conflict this many steps into the window or later is "
            "waited out while the committed look-ahead moves on that far (no LP)",
            "steps", low=1, scenario=WHEN_SET,
        ),
        ParamSpec(
            "multi_face_restarts", INT, 5,
            "with method multi: more in-tube tries, faces proposed from the window shifted "
            "ahead of or beside it, before the tube is widened",
            low=0, high=6, scenario=WHEN_SET,
        ),
        ParamSpec(
            "multi_restart_shift_m", FLOAT, 0.35,
            "with method multi: length of the shifts of multi_face_restarts",
            "m", low=0.0, finite=True, scenario=WHEN_SET,
        ),
        ParamSpec(
            "multi_hold_backoff", INT, 4,
            "with method multi: after a search that found nothing clear, hold up to this many "
            "cycles (1, 2, 4, ... doubling) before the next search; 1: search every cycle",
            "cycles", low=1, scenario=WHEN_SET,
        ),
        ParamSpec(
            "multi_cycle_lp_budget", INT, 0,
            "with method multi: LP solves after which a cycle starts no more; the search "
            "goes on with its next try on the next cycle; 0: no limit",
            low=0, scenario=WHEN_SET,
        ),
        ParamSpec(
            "multi_silent_after_s", FLOAT, 0.0,
            "with method multi: a peer unheard this long is an obstacle (its last "
            "look-ahead's path, at rest) until heard again; 0: an expired peer is forgotten",
            "s", low=0.0, finite=True, scenario=WHEN_SET,
        ),
        ParamSpec(
            "multi_repairs", INT, 2,
            "with method multi: re-solves with faces re-picked when the LP keeps slack",
            low=0, scenario=WHEN_SET,
        ),
        ParamSpec(
            "multi_policy", STR, "greedy",
            "with method multi: policy proposing each pair's separation faces, run in the "
            "node", choices=("greedy", "lstm"), scenario=WHEN_SET,
        ),
        ParamSpec(
            "multi_exit_tube_radius", FLOAT, 1.0,
            "with method multi: tube radius of the last solve when no solution in the "
            "mission tube keeps separation (a counted tube exit)",
            "m", low=0.0, low_open=True, finite=True, scenario=WHEN_SET,
        ),
        ParamSpec(
            "multi_return_steps", INT, 20,
            "with method multi: a UAS outside its tube plans back to it over this many steps",
            "steps", low=1, scenario=WHEN_SET,
        ),
        ParamSpec(
            "multi_terminal_margin", FLOAT, 0.0,
            "with method multi: revisions end this far inside the tube, velocity within this "
            "per s of the plan's",
            "m", low=0.0, finite=True, scenario=WHEN_SET,
        ),
        ParamSpec("rate_hz", FLOAT, 10.0, "cycle rate", "Hz", low=0.0, low_open=True, finite=True),
        ParamSpec(
            "service_timeout_s", FLOAT, SERVICE_TIMEOUT_S, "wait for the service's decisions",
            "s, wall", low=0.0, low_open=True, finite=True, dynamic=True,
        ),
        ParamSpec(
            "service_retry_s", FLOAT, 1.0,
            "after a failed answer, or none, use the fallback without asking for this long "
            "(an answer arriving late ends the wait: the service is busy, not down)",
            "s, wall", low=0.0, finite=True, dynamic=True,
        ),
        ParamSpec(
            "service_wait_s", FLOAT, 5.0,
            "hold the plan-held report (the simulator's start) until the conflict-resolution "
            "service is matched, at most this long (0: do not wait)",
            "s, wall", low=0.0, finite=True,
        ),
        ParamSpec(
            "fleet_size", INT, 0,
            "hold the plan-held report until look-aheads of this many UAS (this one "
            "included) have arrived, so that no vehicle takes off unheard (0: do not wait)",
            low=0,
        ),
        ParamSpec(
            "peer_wait_s", FLOAT, 10.0,
            "with fleet_size: report the plan held after this long anyway, with a "
            "peers_missing event",
            "s, wall", low=0.0, finite=True,
        ),
        ParamSpec("policy", STR, "", "policy requested from the service ('': the server's)"),
        ParamSpec(
            "decide_onboard", BOOL, False,
            "run the policy (policy '' is greedy) in this node instead of asking the "
            "conflict-resolution service: no round trip, no shared server",
            flag=True,
        ),
        ParamSpec("lstm_model_path", STR, "",
                  "with decide_onboard: model file of the lstm policy ('': the shipped one)"),
        ParamSpec("frame_id", STR, "map", "world frame"),
        ParamSpec(
            "log_info_events", BOOL, True,
            "log INFO events too (false: warnings only; every event still goes to the "
            "events topic)",
            dynamic=True,
        ),
        ParamSpec("lookahead_topic", STR, "/l2f/lookahead", "shared look-ahead topic"),
        ParamSpec("proposal_topic", STR, "/l2f/resolution/proposal",
                  "shared ResolutionProposal topic"),
        ParamSpec("outcome_topic", STR, "/l2f/resolution/outcome",
                  "shared ResolutionOutcome topic"),
        ParamSpec("events_topic", STR, "/l2f/events", "events topic"),
        ParamSpec("resolve_service", STR, "/l2f/resolve_conflict",
                  "conflict-resolution service"),
        ParamSpec(
            "smooth_inputs", BOOL, False,
            "CA-MPC secondary objective: inputs close to the plan's, same slack optimum "
            "(false: the paper's LP, whose inputs jump between the bounds)",
            scenario=ALWAYS, flag=True,
        ),
        ParamSpec(
            "input_rate_weight", FLOAT, 0.0,
            "with smooth_inputs: weight of sum |u_k+1 - u_k| too (0: off; L1 alone allows "
            "single-step impulses)",
            low=0.0, finite=True, scenario=ALWAYS,
        ),
    ),
)  # fmt: skip
"""Every parameter of the CA-MPC node."""

_CONFIG_FIELDS = {"horizon_steps": "horizon"}
"""Table name -> :class:`ProtocolConfig` field, where they differ."""


def protocol_config(values: dict) -> ProtocolConfig:
    """The protocol's configuration from the node's parameter values (name -> value)."""
    fields = {f.name for f in dataclasses.fields(ProtocolConfig)}
    kwargs = {}
    for name, value in values.items():
        field = _CONFIG_FIELDS.get(name, name)
        if field in fields:
            kwargs[field] = value
    kwargs["backend"] = LpBackend(kwargs["backend"])
    return ProtocolConfig(**kwargs)


MULTI_FIELDS = {
    "uas_id": "uas_id",
    "priority": "priority",
    "horizon_steps": "horizon",
    "dt": "dt",
    "delta": "delta",
    "separation_margin": "separation_margin",
    "tube_margin": "tube_margin",
    "lead_steps": "lead_steps",
    "validity_s": "validity_s",
    "u_max": "u_max",
    "v_max": "v_max",
    "smooth_inputs": "smooth_inputs",
    "backend": "backend",
    "multi_neighbours": "max_neighbours",
    "multi_layer_m": "layer_m",
    "multi_lag_search_steps": "lag_search_steps",
    "multi_lanes": "lanes",
    "multi_lane_changes": "lane_changes",
    "fleet_size": "fleet_size",
    "multi_keep_right": "keep_right",
    "multi_sectors_per_level": "sectors_per_level",
    "multi_patience_steps": "patience_steps",
    "multi_face_restarts": "face_restarts",
    "multi_restart_shift_m": "restart_shift_m",
    "multi_hold_backoff": "hold_backoff",
    "multi_cycle_lp_budget": "cycle_lp_budget",
    "multi_silent_after_s": "silent_after_s",
    "multi_repairs": "repairs",
    "multi_policy": "policy",
    "multi_exit_tube_radius": "exit_tube_radius",
    "multi_return_steps": "return_steps",
    "multi_terminal_margin": "terminal_margin",
}
"""Table name -> :class:`MultiConfig` field: every setting of the multi-UAS method. The
pairwise protocol's own rows (``avoid_others``, ``candidate_search``, ``terminal_margin``,
the service's) do not apply to it."""


def multi_config(values: dict) -> MultiConfig:
    """The multi-UAS method's configuration from the node's parameter values (name -> value)."""
    kwargs = {field: values[name] for name, field in MULTI_FIELDS.items() if name in values}
    kwargs["backend"] = LpBackend(kwargs.get("backend", LpBackend.HIGHS.value))
    return MultiConfig(**kwargs)
