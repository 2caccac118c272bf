"""The simulator node's parameters, defined once (see :mod:`l2f_core.params`).

All are read once at start and read-only after it: a ``ros2 param set`` on the running
simulator is refused, naming the parameter. No rclpy here.
"""

from __future__ import annotations

from l2f_core.params import Kind, ParamSpec, ParamTable
from l2f_sim.config import ForceModel, SetpointHold

BOOL, INT, FLOAT, STR = Kind.BOOL, Kind.INT, Kind.FLOAT, Kind.STRING

SIMULATOR_PARAMETERS = ParamTable(
    "simulator",
    "Every vehicle of a scenario in PyBullet; publishes `/clock`, odometry and collision "
    "events (`simulator_node`).",
    (
        ParamSpec("vehicle_ids", Kind.INT_ARRAY, [1], "vehicle ids (distinct, > 0)"),
        ParamSpec("initial_positions", Kind.FLOAT_ARRAY, [0.0, 0.0, 1.0],
                  "spawn positions, x y z per vehicle", "m, ENU"),
        ParamSpec("initial_yaws", Kind.FLOAT_ARRAY, [0.0], "spawn yaws, one per vehicle (or one)",
                  "rad"),
        ParamSpec("physics_hz", INT, 240, "PyBullet step rate", "Hz", low=0, low_open=True),
        ParamSpec("control_hz", INT, 48, "low-level control rate", "Hz", low=0, low_open=True),
        ParamSpec("odom_rate_hz", INT, 40, "odometry rate", "Hz", low=0, low_open=True),
        ParamSpec("clock_rate_hz", INT, 10,
                  "/clock rate; divides odom_rate_hz; sim-time timers fire at most this often",
                  "Hz"),
        ParamSpec("real_time_factor", FLOAT, 1.0,
                  "simulated s per wall s (0: as fast as possible)", low=0.0, finite=True),
        ParamSpec("lockstep", BOOL, True, "wait for each vehicle's setpoint stream"),
        ParamSpec("setpoint_period_s", FLOAT, 0.1, "setpoint stream period", "s, simulated",
                  low=0.0, low_open=True),
        ParamSpec("lockstep_timeout_s", FLOAT, 0.5, "longest wait for a due setpoint", "s, wall",
                  low=0.0, low_open=True, finite=True, rule="> 0"),
        ParamSpec("start_timeout_s", FLOAT, 20.0, "longest wait at t=0 for every stream",
                  "s, wall", finite=True),
        ParamSpec("duration_s", FLOAT, 0.0, "stop at this simulated time (0: never)", "s",
                  low=0.0, finite=True),
        ParamSpec("frame_id", STR, "map", "world frame (ENU)"),
        ParamSpec("events_topic", STR, "/l2f/events", "events topic"),
        ParamSpec("setpoint_hold", STR, "zero_order",
                  "what the controller tracks between setpoints",
                  choices=tuple(h.value for h in SetpointHold)),
        ParamSpec(
            "follow_intended", BOOL, False,
            "a vehicle whose setpoint is a period overdue tracks its newest intended "
            "look-ahead (/uas_<id>/intended), evaluated exactly, until one comes",
        ),
        ParamSpec(
            "track_intended", BOOL, False,
            "every vehicle flies its newest intended look-ahead (/uas_<id>/intended) as an "
            "onboard follower, evaluated at each control tick; setpoints act only for a "
            "vehicle without one",
        ),
        ParamSpec(
            "lateral_lead_s", FLOAT, -1.0,
            "a followed look-ahead's horizontal acceleration is taken this far ahead (the "
            "attitude loop's lag); negative: from the controller's k_rate / k_attitude",
            "s",
        ),
        ParamSpec("force_model", STR, "per_rotor", "how rotor thrusts reach PyBullet",
                  choices=tuple(f.value for f in ForceModel)),
        ParamSpec(
            "estimate_jerk", BOOL, False,
            "jerk feed-forward from consecutive setpoint accelerations (for smooth streams; "
            "wrong for piecewise-constant accelerations)",
        ),
        ParamSpec("run_info", STR, "", "JSON recorded in the sim_started event"),
        ParamSpec(
            "wait_for_recorder", BOOL, False,
            "also wait at t=0 for a subscriber of the events topic and for the bag recorder "
            "to read every odometry topic and /clock, and every other /l2f or /uas_ topic "
            "that has a publisher",
        ),
        ParamSpec(
            "wait_for_service", STR, "",
            "also wait at t=0 until this service is offered (the conflict-resolution "
            "service, whose model takes seconds to load); empty: none",
        ),
        ParamSpec(
            "wait_plan_subscribers", INT, 0,
            "also wait at t=0 until every vehicle's plan topic has this many subscribers "
            "(the UAS nodes that need the latched plan); 0: no wait",
            low=0,
        ),
        ParamSpec(
            "wait_plans_held", INT, 0,
            "also wait at t=0 until this many nodes of every vehicle have reported on the "
            "readiness topic that they hold the plan (a subscriber on the graph may get the "
            "latched plan seconds later); 0: no wait",
            low=0,
        ),
        ParamSpec(
            "start_grace_s", FLOAT, 2.0,
            "a vehicle whose setpoint and plan topics have publishers this long counts as "
            "ready at t=0 without a first setpoint",
            "s, wall",
        ),
    ),
)  # fmt: skip
"""Every parameter of the simulator node."""
