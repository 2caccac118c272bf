"""The pieces of the CA-MPC's LP: input checks, dynamics rows, face selectors, state bounds.

Shared by the CA-MPC (:mod:`~l2f_deconflict.campc.solver`), the joint LP
(:mod:`~l2f_deconflict.campc.joint`) and the MILP (:mod:`l2f_deconflict.milp`).
"""

from __future__ import annotations

import numpy as np
import scipy.sparse as sp

from l2f_core.model import DoubleIntegrator


def check_states(value, name: str, n_steps: int) -> np.ndarray:
    """``value`` as a finite (N+1, 6) float array; ValueError naming ``name`` otherwise."""
    arr = np.asarray(value, dtype=float)
    if arr.shape != (n_steps + 1, 6):
        raise ValueError(f"{name} must have shape ({n_steps + 1}, 6), got {arr.shape}")
    if not np.all(np.isfinite(arr)):
        bad = np.argwhere(~np.isfinite(arr))[0].tolist()
        raise ValueError(f"{name} holds a non-finite value at index {bad}")
    return arr


def check_radius(rho, name: str = "rho") -> float:
    """``rho`` as a finite float >= 0 [m]; ValueError naming ``name`` otherwise."""
    try:
        r = float(rho)
    except (TypeError, ValueError):
        raise ValueError(f"{name} must be a finite number >= 0, got {rho!r}") from None
    if not np.isfinite(r) or r < 0.0:
        raise ValueError(f"{name} must be finite and >= 0, got {rho!r}")
    return r


def check_decisions(decisions, n_steps: int, n_faces: int = 6) -> np.ndarray:
    """Validate a decision sequence: (N+1,) integers in ``0..n_faces-1``.

    Raises
    ------
    ValueError
        Naming ``decisions`` and what is wrong with it.
    """
    arr = np.asarray(decisions)
    if arr.shape != (n_steps + 1,):
        raise ValueError(f"decisions must have shape ({n_steps + 1},), got {arr.shape}")
    if arr.dtype.kind == "f":
        if not np.all(np.isfinite(arr)) or np.any(arr != np.round(arr)):
            raise ValueError(f"decisions must be integers, got {arr!r}")
    elif arr.dtype.kind not in "iu":
        raise ValueError(f"decisions must be integers, got dtype {arr.dtype}")
    d = arr.astype(np.int64)
    if np.any(d < 0) or np.any(d >= n_faces):
        bad = int(d[(d < 0) | (d >= n_faces)][0])
        raise ValueError(f"decisions must lie in 0..{n_faces - 1}, got {bad}")
    return d


def check_prty(prty) -> int:
    """The CA-MPC side, -1 (lower priority) or +1; ValueError otherwise."""
    if prty not in (-1, 1):
        raise ValueError(f"prty must be -1 or +1, got {prty!r}")
    return int(prty)


def dynamics_block(model: DoubleIntegrator, n_steps: int) -> sp.csc_matrix:
    """(6N, 6(N+1) + 3N) rows ``x_{k+1} - A x_k - B u_k = 0`` over ``[X, U]`` columns."""
    a, b = model.A, model.B
    n = n_steps
    e = sp.eye(n + 1, k=1, format="csr")[:n]  # picks x_{k+1}
    s = sp.eye(n + 1, format="csr")[:n]  # picks x_k
    ax = sp.kron(e, sp.eye(6)) - sp.kron(s, sp.csr_matrix(a))
    bu = -sp.kron(sp.eye(n), sp.csr_matrix(b))
    return sp.hstack([ax, bu], format="csc")


def position_selector(n_steps: int, normals: np.ndarray) -> sp.csr_matrix:
    """((N+1) m, 6(N+1)) rows ``H^i C x_k`` ordered step-major, face-minor."""
    m = normals.shape[0]
    hc = np.hstack([normals, np.zeros((m, 3))])
    return sp.kron(sp.eye(n_steps + 1), sp.csr_matrix(hc), format="csr")


def state_bounds(
    model: DoubleIntegrator, x_plan: np.ndarray, rho: float, margin: float = 0.0
) -> tuple[np.ndarray, np.ndarray]:
    """Bounds of the state columns: ``x_0`` fixed, tube on positions, ``v_max`` after k=0.

    ``margin`` [m, m/s] shrinks the tube and the velocity box (never below zero width).

    Returns
    -------
    (lo, hi) : (6(N+1),) arrays, step-major.
    """
    n1 = x_plan.shape[0]
    r = max(rho - margin, 0.0)
    vm = np.maximum(model.v_max - margin, 0.0)
    lo = np.empty((n1, 6))
    hi = np.empty((n1, 6))
    lo[:, 0:3] = x_plan[:, 0:3] - r
    hi[:, 0:3] = x_plan[:, 0:3] + r
    lo[:, 3:6] = -vm
    hi[:, 3:6] = vm
    lo[0] = x_plan[0]
    hi[0] = x_plan[0]
    return lo.ravel(), hi.ravel()


def cube_offsets(delta) -> np.ndarray:
    """(6,) cube offsets ``-delta`` without building a SeparationFaces per solve."""
    d = float(delta)
    if not np.isfinite(d) or d <= 0.0:
        raise ValueError(f"delta must be finite and > 0, got {delta!r}")
    return np.full(6, -d)


def clip_and_simulate(
    model: DoubleIntegrator, x0: np.ndarray, u: np.ndarray
) -> tuple[np.ndarray, np.ndarray]:
    """(inputs clipped to ``u_max``, the states they fly from ``x0``) [m/s^2; m, m/s]."""
    u = np.clip(u, -model.u_max, model.u_max)
    return u, model.simulate(x0, u)
