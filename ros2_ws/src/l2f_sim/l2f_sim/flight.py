"""Flying a set-up run: start the node processes, record the bag, watch them, stop them.

:func:`fly` returns the facts of the flight (outcome, node exits, orphans, the topics
recorded and, over the flight, each process' CPU) for the run's report.
"""

from __future__ import annotations

import os
import signal
import time
from pathlib import Path

from l2f_sim.run_setup import run_node_specs
from l2f_sim.scenario import Scenario


class _TerminatedError(Exception):
    """SIGTERM turned into an exception, so the clean-up of a Ctrl-C also runs for it."""


def fly(
    sc: Scenario,
    out: Path,
    duration: float,
    rtf: float,
    deconflict: bool,
    policy: str,
    ca_mpc: dict,
    vehicle_ca_mpc: dict,
    run_info: dict,
    args,
) -> dict:
    """Start the processes, record the bag, watch, stop; facts of the flight.

    ``ca_mpc``: every CA-MPC node's parameters; ``vehicle_ca_mpc``: UAS id -> its own.
    """
    import rclpy
    from l2f_interfaces.msg import Event
    from rclpy.context import Context
    from rclpy.executors import SingleThreadedExecutor
    from rclpy.signals import SignalHandlerOptions

    from l2f_core.ros.qos import EVENTS_QOS
    from l2f_sim.fleet import CA_MPC, executable_installed
    from l2f_sim.launcher import ProcessGroup
    from l2f_sim.nodes.bag_recorder import BagRecorder, record_for
    from l2f_sim.process_cpu import CpuSampler

    specs = run_node_specs(
        sc,
        out,
        duration,
        rtf,
        deconflict,
        policy,
        ca_mpc,
        run_info,
        not args.no_conflict_detection,
        args.compose,
        args.uas_per_host,
        not args.no_viz,
        vehicle_ca_mpc,
    )
    ca_mpc_active = deconflict and executable_installed(*CA_MPC)
    if deconflict and not ca_mpc_active:
        print(
            "[l2f sim] warning: ca_mpc_node is not installed: the vehicles fly their plans",
            flush=True,
        )
    timeout = args.timeout
    if timeout is None:
        timeout = 60.0 + (duration / rtf if rtf > 0 else 10.0 * duration)
    env = dict(os.environ)
    env.setdefault("ROS_AUTOMATIC_DISCOVERY_RANGE", "LOCALHOST")
    env["PYTHONUNBUFFERED"] = "1"

    facts = {
        "nodes": [s.label for s in specs],
        "ca_mpc_active": ca_mpc_active,
        "node_exits": [],
        "pids": [],
    }
    previous = signal.signal(signal.SIGTERM, _raise_stop)
    context = Context()
    rclpy.init(context=context, signal_handler_options=SignalHandlerOptions.NO)
    recorder = sampler = None
    flight: dict[str, float] = {}  # event code -> time.monotonic() of its reception
    group = ProcessGroup(env=env, log_dir=out / "logs")
    outcome, message = "stopped", ""
    try:
        recorder = BagRecorder(str(out / "bag"), context=context, discovery_period_s=0.2)
        # Single-threaded: rclpy's events executor uses less CPU here (5.2 s against 9.0 s
        # in a 24-UAS run) but can starve a topic: 15 odometry messages of a UAS recorded
        # where the single-threaded one records 57-75.
        executor = SingleThreadedExecutor(context=context)
        executor.add_node(recorder)
        for spec in specs:
            group.start(spec)
        facts["pids"] = group.pids
        sampler = CpuSampler({**group.labelled_pids, RECORDER_LABEL: os.getpid()})

        def on_event(msg) -> None:
            if msg.code in ("sim_started", "sim_finished"):
                flight.setdefault(msg.code, time.monotonic())
                sampler.sample(force=True)

        recorder.create_subscription(Event, "/l2f/events", on_event, EVENTS_QOS)
        print(
            f"[l2f sim] {len(specs)} node processes started; flying {duration:.1f} s of "
            f"simulated time (real-time factor {rtf or 'max'}); logs in {out / 'logs'}",
            flush=True,
        )
        deadline = time.monotonic() + timeout
        lost: dict[str, int] = {}  # optional nodes that exited (the run goes on)
        facts["optional_exits"] = lost
        while True:
            record_for(executor, recorder, 0.05)
            sampler.sample()
            for label, code in group.check():
                if label not in lost and not group.required(label):
                    lost[label] = code
                    print(
                        f"[l2f sim] warning: {label} exited with code {code}; the run goes "
                        "on without it",
                        flush=True,
                    )
            exits = group.check(required_only=True)
            if exits:
                label, code = exits[0]
                if label == "simulator" and code == 0 and len(exits) == 1:
                    outcome, message = "completed", f"flew {duration:.1f} s of simulated time"
                    record_for(executor, recorder, 0.5)  # the last messages in flight
                else:
                    outcome = "node_exited"
                    message = (
                        f"node {label} exited with code {code} before the end; "
                        f"run stopped (see {out / 'logs' / (label.replace('/', '_'))}"
                        ".log)"
                    )
                facts["node_exits"] = [list(e) for e in exits]
                break
            if time.monotonic() > deadline:
                outcome, message = "timeout", f"not finished after {timeout:.0f} s wall time"
                break
    except (KeyboardInterrupt, _TerminatedError):
        outcome, message = "interrupted", "stopped by a signal (Ctrl-C / SIGTERM)"
    finally:
        if sampler is not None and "sim_started" in flight and "sim_finished" in flight:
            facts["process_cpu"] = _flight_cpu(
                sampler, flight["sim_started"], flight["sim_finished"]
            )
        group.stop()
        if recorder is not None:
            facts["topic_counts_recorded"] = recorder.counts
            recorder.destroy_node()
        context.try_shutdown()
        signal.signal(signal.SIGTERM, previous)
    facts["outcome"], facts["message"] = outcome, message
    facts["orphans"] = [pid for pid in facts["pids"] if _alive(pid)]
    return facts


RECORDER_LABEL = "l2f sim (recorder)"
"""The launcher's own process in ``process_cpu``: it records the bag."""


def _flight_cpu(sampler, started: float, finished: float) -> dict:
    """``process_cpu`` of the report: each process' CPU over the flight (wall clock)."""
    window = finished - started
    cpu = sampler.between(started, finished)
    return {
        "window_s": window,
        "cpu_s": cpu,
        "cores": {label: c / window for label, c in cpu.items()},
        "total_cores": sum(cpu.values()) / window,
    }


def format_process_cpu(process_cpu: dict, shown: int = 4) -> str:
    """One line: the cores the run's processes used over the flight, the busiest first."""
    cores = sorted(process_cpu["cores"].items(), key=lambda kv: -kv[1])
    busiest = ", ".join(f"{label} {c:.2f}" for label, c in cores[:shown])
    rest = f", {len(cores) - shown} more" if len(cores) > shown else ""
    return (
        f"CPU over the flight's {process_cpu['window_s']:.1f} s: "
        f"{process_cpu['total_cores']:.2f} of {os.cpu_count()} cores ({busiest}{rest})"
    )


def _raise_stop(signum, frame) -> None:
    raise _TerminatedError()


def _alive(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:
        return True
    return True
