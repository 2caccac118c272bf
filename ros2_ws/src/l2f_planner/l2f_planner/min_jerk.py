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
