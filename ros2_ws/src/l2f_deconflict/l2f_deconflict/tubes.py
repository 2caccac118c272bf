"""Robustness tubes (Definition 2) and Assumption 1 of the paper.

A tube of radius ``rho`` around planned positions ``p_k`` is the per-step inf-norm box
``[p_k - rho, p_k + rho]``; a trajectory stays in it when every step's position lies in
its box. Assumption 1 asks ``min(rho1, rho2) >= delta / 2``: the tubes are just wide
enough to place the two UAS on opposite edges of a cube and still reach ``delta``.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

TUBE_TOL = 1e-6
"""Default tolerance [m] of tube membership checks (solver round-off, not modelling)."""


def _positions(value, name: str) -> np.ndarray:
    arr = np.asarray(value, dtype=float)
    if arr.ndim < 2 or arr.shape[-1] not in (3, 6):
        raise ValueError(f"{name} must have shape (..., N+1, 3) or (..., N+1, 6), got {arr.shape}")
    if not np.all(np.isfinite(arr)):
        raise ValueError(f"{name} holds a non-finite value")
    return arr[..., 0:3]


def _radius(rho, name: str = "rho") -> float:
    r = float(rho)
    if not np.isfinite(r) or r < 0.0:
        raise ValueError(f"{name} must be finite and >= 0, got {rho!r}")
    return r


def tube_bounds(planned, rho: float) -> tuple[np.ndarray, np.ndarray]:
    """Per-step box of the tube.

    Parameters
    ----------
    planned : (N+1, 3) positions or (N+1, 6) states [m, ENU]
        Planned trajectory the tube is built around.
    rho : float
        Radius [m], >= 0.

    Returns
    -------
    (lo, hi) : (N+1, 3) arrays [m], ``planned p_k -+ rho``.
    """
    p = _positions(planned, "planned")
    r = _radius(rho)
    return p - r, p + r


def tube_violation(positions, planned, rho: float) -> np.ndarray:
    """(..., N+1) per-step excess ``max(0, |p_k - planned p_k|_inf - rho)`` [m]."""
    p = _positions(positions, "positions")
    q = _positions(planned, "planned")
    if p.shape != q.shape:
        raise ValueError(f"positions shape {p.shape} differs from planned shape {q.shape}")
    r = _radius(rho)
    return np.maximum(0.0, np.max(np.abs(p - q), axis=-1) - r)


def in_tube(positions, planned, rho: float, tol: float = TUBE_TOL) -> bool:
    """True when every step lies in the tube, ``|p_k - planned p_k|_inf <= rho + tol``."""
    return bool(np.all(tube_violation(positions, planned, rho) <= tol))


def difference_box(planned1, rho1: float, planned2, rho2: float) -> tuple[np.ndarray, np.ndarray]:
    """Box that holds ``z_k = p1_k - p2_k`` whenever both UAS stay in their tubes.

    Returns
    -------
    (z_lo, z_hi) : (N+1, 3) arrays [m]: ``planned z_k -+ (rho1 + rho2)`` per axis.
    """
    p1 = _positions(planned1, "planned1")
    p2 = _positions(planned2, "planned2")
    if p1.shape != p2.shape:
        raise ValueError(f"planned1 shape {p1.shape} differs from planned2 shape {p2.shape}")
    r = _radius(rho1, "rho1") + _radius(rho2, "rho2")
    z = p1 - p2
    return z - r, z + r


@dataclass(frozen=True)
class Assumption1Check:
    """Outcome of Assumption 1, ``min(rho1, rho2) >= delta / 2``.

    Attributes
    ----------
    holds : bool
        Whether the assumption holds.
    min_rho : float
        ``min(rho1, rho2)`` [m].
    required : float
        ``delta / 2`` [m].
    excess : float
        ``min_rho - required`` [m] (negative where it fails).
    """

    holds: bool
    min_rho: float
    required: float
    excess: float

    def __str__(self) -> str:
        """One line for logs and reports."""
        verdict = "holds" if self.holds else "FAILS"
        return (
            f"Assumption 1 {verdict}: min(rho1, rho2) = {self.min_rho:.6g} m, "
            f"delta/2 = {self.required:.6g} m (excess {self.excess:+.3g} m)"
        )


def check_assumption1(rho1: float, rho2: float, delta: float) -> Assumption1Check:
    """Evaluate Assumption 1 for tube radii ``rho1``, ``rho2`` and separation ``delta`` [m]."""
    r1, r2 = _radius(rho1, "rho1"), _radius(rho2, "rho2")
    d = float(delta)
    if not np.isfinite(d) or d <= 0.0:
        raise ValueError(f"delta must be finite and > 0, got {delta!r}")
    m = min(r1, r2)
    return Assumption1Check(holds=m >= 0.5 * d, min_rho=m, required=0.5 * d, excess=m - 0.5 * d)
