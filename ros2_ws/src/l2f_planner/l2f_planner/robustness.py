"""Exact discrete-time STL robustness, vectorised in numpy (Fainekos & Pappas 2009).

Distances are inf-norm (the paper's convention). For a signal ``p`` of shape
``(..., U, N+1, 3)`` [m] (agents ``U``, steps ``0..N``; a single ``(N+1, 3)`` trajectory is
agent 0), the robustness signal ``rho(phi, p, t)`` is

* ``InBox(B, j)``: ``min_i min(p_{j,t,i} - lo_i, hi_i - p_{j,t,i})``, the signed inf-norm
  distance of ``p_{j,t}`` to the boundary of ``B`` (inside > 0, outside < 0);
* ``Separated(j, j', delta)``: ``(|p_{j,t} - p_{j',t}|_inf - delta) / 2``;
* ``~phi``: ``-rho(phi)``; ``&`` / ``|``: min / max over the arguments;
* ``F_[a,b] phi``: ``max_{t' in [t+a, t+b]} rho(phi, t')``; ``G_[a,b]``: ``min`` likewise.

A formula is evaluated at ``t = 0`` and needs ``hrz(phi) <= N`` (checked). Signals are
computed at every step at once; windows running past ``N`` are cut off there, which only
affects steps that an evaluation at ``t <= N - hrz(phi)`` never reads.
"""

from __future__ import annotations

import numpy as np
from numpy.lib.stride_tricks import sliding_window_view

from l2f_planner.stl import (
    Always,
    And,
    Eventually,
    Formula,
    InBox,
    Not,
    Or,
    Separated,
    agents,
)


def as_signal(positions) -> np.ndarray:
    """Validate positions and return them as ``(..., U, N+1, 3)`` floats.

    Parameters
    ----------
    positions : (N+1, 3) or (..., U, N+1, 3) array [m]
        A ``(N+1, 3)`` array is one agent's trajectory and becomes ``(1, N+1, 3)``.
    """
    p = np.asarray(positions, dtype=float)
    if p.ndim < 2 or p.shape[-1] != 3:
        raise ValueError(f"positions must be (N+1, 3) or (..., U, N+1, 3), got shape {p.shape}")
    if p.ndim == 2:
        p = p[None]
    if not np.all(np.isfinite(p)):
        raise ValueError("positions must be finite, got NaN or inf")
    return p


def check_signal(formula: Formula, p: np.ndarray, t: int = 0) -> None:
    """Raise ``ValueError`` unless ``p`` (from :func:`as_signal`) covers the formula from ``t``.

    The formula's horizon from ``t`` must fit in the signal's steps and its agents must
    exist.
    """
    n = p.shape[-2] - 1
    if t < 0 or t + formula.horizon > n:
        raise ValueError(
            f"formula horizon {formula.horizon} steps from t={t} exceeds the signal's last "
            f"step N={n}"
        )
    used = agents(formula)
    if used and max(used) >= p.shape[-3]:
        raise ValueError(f"formula reads agent {max(used)} but positions hold {p.shape[-3]}")


def _window(s: np.ndarray, a: int, b: int, reduce, fill: float) -> np.ndarray:
    length = s.shape[-1]
    pad = np.full(s.shape[:-1] + (b,), fill)
    padded = np.concatenate([s, pad], axis=-1)
    windows = sliding_window_view(padded, b - a + 1, axis=-1)[..., a : a + length, :]
    return reduce(windows, axis=-1)


def _signal(f: Formula, p: np.ndarray) -> np.ndarray:
    if isinstance(f, InBox):
        q = p[..., f.agent, :, :]
        return np.minimum(q - np.asarray(f.box.lo), np.asarray(f.box.hi) - q).min(axis=-1)
    if isinstance(f, Separated):
        z = p[..., f.agent_a, :, :] - p[..., f.agent_b, :, :]
        return 0.5 * (np.abs(z).max(axis=-1) - f.delta)
    if isinstance(f, Not):
        return -_signal(f.arg, p)
    if isinstance(f, And):
        return np.min(np.stack([_signal(a, p) for a in f.args]), axis=0)
    if isinstance(f, Or):
        return np.max(np.stack([_signal(a, p) for a in f.args]), axis=0)
    if isinstance(f, Eventually):
        return _window(_signal(f.arg, p), f.a, f.b, np.max, -np.inf)
    if isinstance(f, Always):
        return _window(_signal(f.arg, p), f.a, f.b, np.min, np.inf)
    raise ValueError(f"cannot evaluate formula node {f!r}")


def robustness_signal(formula: Formula, positions) -> np.ndarray:
    """Robustness at every step, ``(..., N+1)`` [m]; only steps ``<= N - hrz`` are exact.

    Parameters
    ----------
    formula : Formula
    positions : (N+1, 3) or (..., U, N+1, 3) array [m]
    """
    p = as_signal(positions)
    check_signal(formula, p, 0)
    return _signal(formula, p)


def robustness(formula: Formula, positions, t: int = 0) -> float | np.ndarray:
    """Exact robustness ``rho(phi, p, t)`` [m]: > 0 satisfies, < 0 violates.

    Parameters
    ----------
    formula : Formula
    positions : (N+1, 3) or (..., U, N+1, 3) array [m]
    t : int
        Evaluation step (0 for a mission).

    Returns
    -------
    float for a single signal, else an array of the batch shape ``...``.
    """
    p = as_signal(positions)
    check_signal(formula, p, t)
    out = _signal(formula, p)[..., t]
    return float(out) if np.ndim(out) == 0 else out
