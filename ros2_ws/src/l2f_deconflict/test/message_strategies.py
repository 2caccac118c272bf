"""Hypothesis strategies for the protocol's messages, valid and corrupted (not a test module).

``lookaheads()`` draws valid LookAhead messages; ``corrupted_lookaheads(name)`` draws one
with a single field broken (non-finite, out of range, wrong length, absurd stamp) and the
field name the receiver's error must give. The node-level tests (``tests/nodes``) load this
file by path as well.
"""

from __future__ import annotations

import math

import numpy as np
from builtin_interfaces.msg import Time
from hypothesis import strategies as st
from l2f_interfaces.msg import LookAhead

from l2f_deconflict.nodes.conversions import array_to_flat

NON_FINITE = (math.nan, math.inf, -math.inf)
F32 = st.floats(width=32, allow_nan=False, allow_infinity=False)
"""Every finite float32: a look-ahead's arrays travel as float32."""
UINT32 = st.integers(0, 2**32 - 1)
INT32 = st.integers(-(2**31), 2**31 - 1)


def times(max_sec: int = 2**31 - 1) -> st.SearchStrategy[Time]:
    """Valid ROS times: ``0 <= sec <= max_sec``, ``nanosec < 1e9``."""
    return st.builds(Time, sec=st.integers(0, max_sec), nanosec=st.integers(0, 999_999_999))


BAD_TIMES = st.one_of(
    st.builds(Time, sec=st.integers(-(2**31), -1), nanosec=st.integers(0, 999_999_999)),
    st.builds(Time, sec=st.integers(0, 2**31 - 1), nanosec=st.integers(10**9, 2**32 - 1)),
)
"""Times no clock gives: before 0, or a nanosec of 1e9 or more."""


@st.composite
def lookaheads(draw, max_sec: int = 2**31 - 1, steps: int | None = None) -> LookAhead:
    """Valid look-aheads of 2..12 steps (``steps`` fixes the count)."""
    n1 = draw(st.integers(2, 12)) if steps is None else steps
    m = draw(st.integers(0, n1))
    msg = LookAhead()
    msg.header.frame_id = "map"
    msg.header.stamp = draw(times())
    msg.uas_id = draw(st.integers(1, 2**32 - 1))
    msg.priority = draw(INT32)
    msg.sequence = draw(UINT32)
    msg.source = draw(st.sampled_from([LookAhead.SOURCE_PLAN, LookAhead.SOURCE_REVISED]))
    msg.t0 = draw(times(max_sec))
    msg.dt = draw(st.floats(1e-3, 10.0))
    msg.rho = draw(st.floats(-10.0, 10.0))
    msg.validity = draw(st.floats(1e-3, 100.0))
    msg.positions = draw(_flat(n1))
    msg.velocities = draw(_flat(n1))
    msg.tube_centers = draw(_flat(m))
    return msg


def _flat(steps: int) -> st.SearchStrategy:
    return st.lists(F32, min_size=3 * steps, max_size=3 * steps).map(
        lambda v: array_to_flat(np.asarray(v, dtype=np.float64).reshape(-1, 3))
    )


def _with_value(msg: LookAhead, field: str, index: int, value: float) -> None:
    arr = np.asarray(getattr(msg, field), dtype=np.float64)
    arr[index % arr.size] = value
    setattr(msg, field, array_to_flat(arr.reshape(-1, 3)))


@st.composite
def corrupted_lookaheads(draw, name: str = "lookahead", steps: int | None = None):
    """(look-ahead with one field broken, the field's name as the error must give it)."""
    msg = draw(lookaheads(steps=steps))
    n1 = len(msg.positions) // 3
    kind = draw(
        st.sampled_from(
            [
                "uas_id",
                "non_finite",
                "ragged",
                "too_few_steps",
                "velocity_steps",
                "too_many_centres",
                "dt",
                "rho",
                "validity",
                "t0",
            ]
        )
    )
    if kind == "uas_id":
        msg.uas_id = 0
        return msg, f"{name}.uas_id"
    if kind == "non_finite":
        field = draw(st.sampled_from(["positions", "velocities", "tube_centers"]))
        if field == "tube_centers" and len(msg.tube_centers) == 0:
            msg.tube_centers = array_to_flat(np.zeros((1, 3)))
        index = draw(st.integers(0, 3 * n1 - 1))
        _with_value(msg, field, index, draw(st.sampled_from(NON_FINITE)))
        return msg, f"{name}.{field}["
    if kind == "ragged":
        field = draw(st.sampled_from(["positions", "velocities", "tube_centers"]))
        values = list(getattr(msg, field)) + [0.0] * draw(st.integers(1, 2))
        setattr(msg, field, values)
        return msg, f"{name}.{field} must hold 3 values per step"
    if kind == "too_few_steps":
        steps_left = draw(st.integers(0, 1))
        msg.positions = msg.positions[: 3 * steps_left]
        msg.tube_centers = []
        return msg, f"{name}.positions has {steps_left} steps"
    if kind == "velocity_steps":
        other = draw(st.integers(0, 20).filter(lambda k: k != n1))
        msg.velocities = array_to_flat(np.zeros((other, 3)))
        return msg, f"{name}.velocities has {other} steps"
    if kind == "too_many_centres":
        msg.tube_centers = array_to_flat(np.zeros((n1 + draw(st.integers(1, 5)), 3)))
        return msg, f"{name}.tube_centers has"
    if kind == "t0":
        msg.t0 = draw(BAD_TIMES)
        return msg, f"{name}.t0"
    bad = {
        "dt": st.sampled_from([*NON_FINITE, 0.0, -0.0]) | st.floats(max_value=-1e-300),
        "rho": st.sampled_from(NON_FINITE),
        "validity": st.sampled_from([*NON_FINITE, 0.0]) | st.floats(max_value=-1e-300),
    }[kind]
    setattr(msg, kind, draw(bad))
    return msg, f"{name}.{kind}"
