"""Jerk-minimising polynomial segments (the motion primitives of Mueller et al., TRO 2015).

A segment of duration ``T`` that minimises the integral of squared jerk between fully
specified end states (position, velocity, acceleration per axis) is the unique quintic
meeting those six boundary conditions; the axes are independent.
"""

from __future__ import annotations

import numpy as np


def quintic_coefficients(p0, v0, a0, pf, vf, af, duration: float) -> np.ndarray:
    """Coefficients ``c[j]`` of ``p(t) = sum_j c[j] t^j`` for each axis.

    Parameters
    ----------
    p0, v0, a0, pf, vf, af : (3,) arrays
        Start and end position [m], velocity [m/s] and acceleration [m/s^2].
    duration : float
        Segment duration ``T`` [s], > 0.

    Returns
    -------
    (6, 3) array of coefficients, lowest order first.
    """
    if not np.isfinite(duration) or duration <= 0.0:
        raise ValueError(f"duration must be finite and > 0, got {duration!r}")
    p0, v0, a0, pf, vf, af = (np.asarray(a, dtype=float) for a in (p0, v0, a0, pf, vf, af))
    T = float(duration)
    c0, c1, c2 = p0, v0, 0.5 * a0
    # Residual conditions at t = T after the known low-order terms.
    dp = pf - (c0 + c1 * T + c2 * T**2)
    dv = vf - (c1 + 2.0 * c2 * T)
    da = af - 2.0 * c2
    m = np.array(
        [[T**3, T**4, T**5], [3 * T**2, 4 * T**3, 5 * T**4], [6 * T, 12 * T**2, 20 * T**3]]
    )
    c345 = np.linalg.solve(m, np.vstack([dp, dv, da]))
    return np.vstack([c0, c1, c2, c345])


def evaluate_quintic(coefficients: np.ndarray, t: np.ndarray) -> tuple[np.ndarray, ...]:
    """Position, velocity, acceleration of a quintic at times ``t``.

    Parameters
    ----------
    coefficients : (6, 3) array from :func:`quintic_coefficients`.
    t : (K,) array of times since the segment's start [s].

    Returns
    -------
    (p, v, a), each (K, 3) [m, m/s, m/s^2].
    """
    c = np.asarray(coefficients, dtype=float)
    t = np.asarray(t, dtype=float)[:, None]
    powers = t ** np.arange(6)
    p = powers @ c
    dpow = np.hstack([np.zeros_like(t), powers[:, :5] * np.arange(1, 6)])
    v = dpow @ c
    ddpow = np.hstack([np.zeros((t.shape[0], 2)), powers[:, :4] * np.array([2, 6, 12, 20])])
    a = ddpow @ c
    return p, v, a


def rest_to_rest(p0, pf, duration: float, dt: float) -> tuple[np.ndarray, np.ndarray]:
    """Min-jerk flight from rest at ``p0`` to rest at ``pf``, sampled every ``dt``.

    Returns
    -------
    positions, velocities : (N+1, 3) arrays with ``N = round(duration / dt)`` [m, m/s].
    """
    if not np.isfinite(dt) or dt <= 0.0:
        raise ValueError(f"dt must be finite and > 0, got {dt!r}")
    n = int(round(duration / dt))
    if n < 1 or abs(n * dt - duration) > 1e-9 * max(1.0, duration):
        raise ValueError(f"duration {duration!r} is not a positive multiple of dt {dt!r}")
    zero = np.zeros(3)
    c = quintic_coefficients(p0, zero, zero, pf, zero, zero, duration)
    p, v, _ = evaluate_quintic(c, np.arange(n + 1) * dt)
    return p, v


def free_end_coefficients(p0, v0, a0, pf, duration: float) -> np.ndarray:
    """Min-jerk segment to the position ``pf`` with free end velocity and acceleration.

    Mueller et al. (TRO 2015), Sec. III-B: with ``dp = pf - p0 - v0 T - a0 T^2 / 2`` the
    jerk-optimal segment has ``p(t) = p0 + v0 t + a0 t^2/2 + gamma t^3/6 + beta t^4/24
    + alpha t^5/120`` with ``(alpha, beta, gamma) = (20, -20 T, 10 T^2) dp / T^5`` (jerk
    and snap vanish at ``T``). This is the primitive Fly-by-logic chains between waypoints.

    Parameters
    ----------
    p0, v0, a0 : (3,) arrays
        Start position [m], velocity [m/s], acceleration [m/s^2].
    pf : (3,) array
        End position [m].
    duration : float
        Segment duration ``T`` [s], > 0.

    Returns
    -------
    (6, 3) array of coefficients, lowest order first (as :func:`quintic_coefficients`).
    """
    if not np.isfinite(duration) or duration <= 0.0:
        raise ValueError(f"duration must be finite and > 0, got {duration!r}")
    p0, v0, a0, pf = (np.asarray(a, dtype=float) for a in (p0, v0, a0, pf))
    T = float(duration)
    dp = pf - p0 - v0 * T - 0.5 * a0 * T**2
    alpha, beta, gamma = 20.0 * dp / T**5, -20.0 * dp / T**4, 10.0 * dp / T**3
    return np.vstack([p0, v0, 0.5 * a0, gamma / 6.0, beta / 24.0, alpha / 120.0])


def waypoint_spline(
    p0, v0, a0, waypoints, waypoint_steps, dt: float
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Chain of free-end min-jerk segments through waypoints, sampled every ``dt``.

    Segment ``m`` starts from the end state (position, velocity, acceleration) of segment
    ``m - 1`` and ends at ``waypoints[m]`` at step ``waypoint_steps[m]``, so the curve is
    continuous up to the acceleration. The samples are linear in ``(waypoints, p0, v0, a0)``.

    Parameters
    ----------
    p0, v0, a0 : (3,) arrays
        Initial position [m], velocity [m/s], acceleration [m/s^2].
    waypoints : (M, 3) array
        Waypoint positions [m].
    waypoint_steps : sequence of M ints
        Strictly increasing steps ``> 0`` at which the waypoints are reached; the last one
        is the horizon ``N``.
    dt : float
        Sampling time [s].

    Returns
    -------
    p, v, a : (N+1, 3) arrays [m, m/s, m/s^2] at steps ``0..N``.
    """
    if not np.isfinite(dt) or dt <= 0.0:
        raise ValueError(f"dt must be finite and > 0, got {dt!r}")
    w = np.asarray(waypoints, dtype=float)
    steps = [int(s) for s in waypoint_steps]
    if w.ndim != 2 or w.shape[1] != 3 or w.shape[0] != len(steps) or not steps:
        raise ValueError(f"waypoints must be (M, 3) with M = {len(steps)}, got {w.shape}")
    if steps[0] <= 0 or any(b <= a for a, b in zip(steps, steps[1:])):
        raise ValueError(f"waypoint_steps must be > 0 and strictly increasing, got {steps}")
    n = steps[-1]
    p, v, a = np.zeros((n + 1, 3)), np.zeros((n + 1, 3)), np.zeros((n + 1, 3))
    state = [np.asarray(x, dtype=float) for x in (p0, v0, a0)]
    p[0], v[0], a[0] = state
    start = 0
    for m, stop in enumerate(steps):
        c = free_end_coefficients(*state, w[m], (stop - start) * dt)
        ps, vs, as_ = evaluate_quintic(c, np.arange(1, stop - start + 1) * dt)
        p[start + 1 : stop + 1], v[start + 1 : stop + 1], a[start + 1 : stop + 1] = ps, vs, as_
        state = [ps[-1], vs[-1], as_[-1]]
        start = stop
    return p, v, a
