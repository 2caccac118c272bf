"""Benchmark of what the project writes by hand against the library that would do it.

Each pair computes the same thing, timed in one run on the same inputs: medians over
``--repeats`` calls [us], the ratio library / hand-written, and the largest difference of
their results (for the odometry, of the fields read back):

* rotations: 16 quaternions to matrices (``l2f_sim.rotations.quat_to_matrix``, every
  physics step) against ``scipy.spatial.transform.Rotation.from_quat().as_matrix()``;
  16 cross products (``rotations.cross``) against ``numpy.cross``;
* STL robustness: a two-UAS reach-avoid mission over 41 steps
  (``l2f_planner.robustness``) against rtamt's discrete-time offline monitor, for one
  trajectory and for a batch of 64 (the planner scores candidates in batches);
* min-jerk: one rest-to-rest quintic sampled at 41 steps
  (``l2f_core.min_jerk``) against ``scipy.interpolate.BPoly.from_derivatives``;
* odometry CDR: one ``nav_msgs/Odometry`` serialised by patching a template
  (``l2f_sim.nodes.odometry_cdr.OdometryPacker``, 16 per simulator tick) against
  filling the message and ``rclpy.serialization.serialize_message``.

Usage::

    python benchmarks/bench_library_review.py [--repeats 2000]
        [--out runs/bench/bench_library_review.json]
"""

from __future__ import annotations

import argparse
import os
import platform
import sys
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
for pkg in ("l2f_core", "l2f_deconflict", "l2f_planner", "l2f_sim"):
    sys.path.insert(0, str(ROOT / "ros2_ws" / "src" / pkg))

from l2f_core.min_jerk import evaluate_quintic, quintic_coefficients  # noqa: E402
from l2f_planner.robustness import robustness  # noqa: E402
from l2f_planner.stl import Box, InBox, Separated, to_rtamt  # noqa: E402
from l2f_sim.lockstep.campaign import write_json  # noqa: E402
from l2f_sim.rotations import cross, quat_to_matrix  # noqa: E402


def _median_us(fn, repeats: int) -> float:
    fn()
    times = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        fn()
        times.append(time.perf_counter() - t0)
    return float(np.median(times) * 1e6)


def _pair(name: str, hand, library, repeats: int, difference: float, note: str) -> dict:
    h, lib = _median_us(hand, repeats), _median_us(library, repeats)
    row = {
        "name": name,
        "hand_us": h,
        "library_us": lib,
        "library_over_hand": lib / h,
        "max_difference": float(difference),
        "library": note,
    }
    ratio = lib / h
    print(
        f"{name:32s} hand {h:9.1f} us  library {lib:9.1f} us  x{ratio:6.2f}  diff {difference:.1e}"
    )
    return row


def rotations(rng, repeats: int) -> list[dict]:
    from scipy.spatial.transform import Rotation

    q = rng.normal(size=(16, 4))
    q /= np.linalg.norm(q, axis=1, keepdims=True)
    diff = np.abs(quat_to_matrix(q) - Rotation.from_quat(q).as_matrix()).max()
    a, b = rng.normal(size=(16, 3)), rng.normal(size=(16, 3))
    out = [
        _pair(
            "quaternions to matrices (16)",
            lambda: quat_to_matrix(q),
            lambda: Rotation.from_quat(q).as_matrix(),
            repeats,
            diff,
            "scipy.spatial.transform.Rotation",
        )
    ]
    diff = np.abs(cross(a, b) - np.cross(a, b)).max()
    out.append(
        _pair(
            "cross products (16)",
            lambda: cross(a, b),
            lambda: np.cross(a, b),
            repeats,
            diff,
            "numpy.cross",
        )
    )
    return out


def stl(rng, repeats: int) -> list[dict]:
    import rtamt

    n = 41
    goal = Box((1.0, -0.5, 0.5), (2.0, 0.5, 1.5))
    mission = InBox(goal, 0).eventually(20, 40) & Separated(0, 1, 0.1).always(0, 40)
    line = np.linspace(0.0, 1.5, n)[:, None] * np.array([1.0, 0.0, 0.0]) + [0, 0, 1.0]
    batch = line[None, None] + rng.normal(0, 0.05, size=(64, 2, n, 3))
    batch[:, 1] += np.array([0.0, 0.5, 0.0])
    spec = rtamt.StlDiscreteTimeOfflineSpecification()
    for j in range(2):
        for i in range(3):
            spec.declare_var(f"p{j}_{i}", "float")
    spec.spec = to_rtamt(mission)
    spec.parse()

    def data(p):
        out = {"time": list(range(n))}
        for j in range(2):
            for i in range(3):
                out[f"p{j}_{i}"] = p[j, :, i].tolist()
        return out

    def rt(p):
        return spec.evaluate(data(p))[0][1]

    one = batch[0]
    diff = abs(robustness(mission, one) - rt(one))
    batch_diff = np.abs(robustness(mission, batch) - np.array([rt(p) for p in batch])).max()
    few = max(repeats // 20, 20)  # rtamt takes milliseconds per trajectory
    return [
        _pair(
            "STL robustness, 1 trajectory",
            lambda: robustness(mission, one),
            lambda: rt(one),
            few,
            diff,
            f"rtamt {getattr(rtamt, '__version__', '')}".strip(),
        ),
        _pair(
            "STL robustness, 64 trajectories",
            lambda: robustness(mission, batch),
            lambda: [rt(p) for p in batch],
            max(few // 10, 5),
            batch_diff,
            "rtamt, one call per trajectory",
        ),
    ]


def min_jerk(repeats: int) -> list[dict]:
    from scipy.interpolate import BPoly

    p0, pf = np.array([0.0, 0.0, 1.0]), np.array([3.0, -1.0, 1.5])
    zero = np.zeros(3)
    t = np.arange(41) * 0.1
    duration = 4.0

    def hand():
        return evaluate_quintic(quintic_coefficients(p0, zero, zero, pf, zero, zero, duration), t)

    def library():
        y = np.stack([np.stack([p0, zero, zero]), np.stack([pf, zero, zero])])  # (2, 3 derivs, 3)
        poly = BPoly.from_derivatives([0.0, duration], y)
        return poly(t), poly.derivative()(t), poly.derivative(2)(t)

    diff = max(np.abs(a - b).max() for a, b in zip(hand(), library(), strict=True))
    return [_pair("min-jerk leg, 41 samples", hand, library, repeats, diff, "scipy BPoly")]


def odometry(rng, repeats: int) -> list[dict]:
    from nav_msgs.msg import Odometry
    from rclpy.serialization import deserialize_message, serialize_message

    from l2f_sim.nodes.odometry_cdr import OdometryPacker

    packer = OdometryPacker("world", "cf1")
    p, q = rng.normal(size=3), rng.normal(size=4)
    v, w = rng.normal(size=3), rng.normal(size=3)
    q /= np.linalg.norm(q)

    def library():
        msg = Odometry()
        msg.header.frame_id, msg.child_frame_id = "world", "cf1"
        msg.header.stamp.sec, msg.header.stamp.nanosec = 12, 345
        pose, twist = msg.pose.pose, msg.twist.twist
        pose.position.x, pose.position.y, pose.position.z = p.tolist()
        o = pose.orientation
        o.x, o.y, o.z, o.w = q.tolist()
        twist.linear.x, twist.linear.y, twist.linear.z = v.tolist()
        twist.angular.x, twist.angular.y, twist.angular.z = w.tolist()
        return serialize_message(msg)

    def hand():
        return packer.pack(12, 345, p, q, v, w)

    def state(data: bytes) -> np.ndarray:
        m = deserialize_message(data, Odometry)
        pose, twist = m.pose.pose, m.twist.twist
        parts = [pose.position, pose.orientation, twist.linear, twist.angular]
        values = [getattr(o, a) for o in parts for a in "xyzw" if hasattr(o, a)]
        return np.array([m.header.stamp.sec, m.header.stamp.nanosec, *values])

    diff = np.abs(state(hand()) - state(library())).max()
    return [_pair("odometry CDR, 1 message", hand, library, repeats, diff, "rclpy serialize")]


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeats", type=int, default=2000)
    ap.add_argument("--out", type=Path, default=ROOT / "runs/bench/bench_library_review.json")
    args = ap.parse_args(argv)
    if args.repeats < 20:
        ap.error(f"--repeats: must be >= 20, got {args.repeats}")
    rng = np.random.default_rng(0)
    rows = rotations(rng, args.repeats) + stl(rng, args.repeats) + min_jerk(args.repeats)
    rows += odometry(rng, args.repeats)
    doc = {
        "benchmark": "bench_library_review",
        "machine": {"platform": platform.platform(), "cpus": os.cpu_count()},
        "repeats": args.repeats,
        "pairs": rows,
    }
    print(write_json(args.out, doc))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
