"""The trajectory a UAS can always fly: brake along its path to hover.

From any state within the bounds, a deceleration opposite to the velocity, scaled
alike on every axis (so the UAS stays on the line it flies along) and limited to
``u_max`` per axis, stops the UAS; it then hovers. Nothing can make it infeasible.
:func:`stop_tail` ends every look-ahead of the multi-UAS method that way.
"""

from __future__ import annotations

import numpy as np

from l2f_core.model import DoubleIntegrator


def brake_inputs(model: DoubleIntegrator, x0: np.ndarray, n_steps: int) -> np.ndarray:
    """(N, 3) inputs that bring ``x0`` (6,) [m, m/s] to rest along its velocity [m/s^2]."""
    x0 = np.asarray(x0, dtype=float)
    if x0.shape != (6,) or not np.all(np.isfinite(x0)):
        raise ValueError(f"x0 must be a finite (6,) state, got {x0!r}")
    if int(n_steps) < 1:
        raise ValueError(f"n_steps must be >= 1, got {n_steps!r}")
    u_max = float(np.min(model.u_max))
    v = x0[3:6].copy()
    u = np.zeros((int(n_steps), 3))
    for k in range(int(n_steps)):
        speed = float(np.max(np.abs(v)))
        if speed == 0.0:
            break
        # The whole velocity in one step if the bound allows it, else u_max on the
        # fastest axis and the same fraction on the others.
        scale = min(1.0 / model.dt, u_max / speed)
        u[k] = -v * scale
        v = v + model.dt * u[k]
        if float(np.max(np.abs(v))) < 1e-12:
            v[:] = 0.0
    return u


def brake_to_hover(model: DoubleIntegrator, x0: np.ndarray, n_steps: int) -> np.ndarray:
    """(N+1, 6) states of :func:`brake_inputs` from ``x0``: the fallback revision."""
    states = model.simulate(np.asarray(x0, dtype=float), brake_inputs(model, x0, n_steps))
    # Exact rest once stopped (the simulation leaves round-off in the velocity).
    stopped = np.max(np.abs(states[:, 3:6]), axis=1) < 1e-12
    states[stopped, 3:6] = 0.0
    return states


def stop_tail(model: DoubleIntegrator, states: np.ndarray, start: int) -> np.ndarray:
    """(N+1, 6) ``states`` braked to hover (:func:`brake_to_hover`) from step ``start`` on."""
    n = states.shape[0] - 1
    if int(start) != start or not 0 <= start < n:
        raise ValueError(f"start must be an int in [0, {n}), got {start!r}")
    out = np.array(states, dtype=float, copy=True)
    out[start:] = brake_to_hover(model, out[start], n - int(start))
    return out


def stopped(model: DoubleIntegrator, states: np.ndarray, config) -> np.ndarray:
    """``states`` braked to rest over the window's last ``config.stop_steps``.

    ``config`` is a :class:`~l2f_deconflict.multi.config.MultiConfig`; every look-ahead of
    the method ends so.
    """
    return stop_tail(model, states, config.horizon - config.stop_steps)
