"""A two-UAS conflict as the deconfliction core receives it."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np


def _finite_array(value, name: str, shape_tail: tuple[int, ...]) -> np.ndarray:
    arr = np.array(value, dtype=float)
    if arr.ndim != len(shape_tail) or any(
        want is not None and got != want for got, want in zip(arr.shape, shape_tail)
    ):
        raise ValueError(f"{name} must have shape {shape_tail} (None = any), got {arr.shape}")
    if not np.all(np.isfinite(arr)):
        bad = np.argwhere(~np.isfinite(arr))[0].tolist()
        raise ValueError(f"{name} holds a non-finite value at index {bad}")
    arr.setflags(write=False)
    return arr


def _nonneg_scalar(value, name: str, strictly: bool = False) -> float:
    v = float(value)
    if not np.isfinite(v) or v < 0.0 or (strictly and v == 0.0):
        rel = "> 0" if strictly else ">= 0"
        raise ValueError(f"{name} must be finite and {rel}, got {value!r}")
    return v


@dataclass(frozen=True)
class ConflictCase:
    """Planned look-aheads of two UAS, their tubes and the separation to reach.

    Attributes
    ----------
    x1, x2 : (N+1, 6) arrays
        Planned states ``[px, py, pz, vx, vy, vz]`` at steps 0..N [m, m/s, ENU].
    rho1, rho2 : float
        Robustness-tube radii (inf-norm) around the planned positions [m].
    delta : float
        Minimum separation (inf-norm) [m].
    dt : float
        Step [s].
    between_samples : bool
        Separation is required between the samples too, along the ZOH trajectories
        (:func:`~l2f_core.geometry.continuous_separation`); False: at the samples
        only, Definition 1 of the paper. Pair it with a CA-MPC whose
        ``CampcConfig.segment_separation`` is on.
    """

    x1: np.ndarray
    x2: np.ndarray
    rho1: float
    rho2: float
    delta: float = 0.1
    dt: float = 0.1
    between_samples: bool = False

    def __post_init__(self) -> None:
        x1 = _finite_array(self.x1, "x1", (None, 6))
        x2 = _finite_array(self.x2, "x2", (None, 6))
        if x1.shape != x2.shape:
            raise ValueError(f"x1 shape {x1.shape} differs from x2 shape {x2.shape}")
        if x1.shape[0] < 2:
            raise ValueError(f"a look-ahead needs at least 2 steps, got {x1.shape[0]}")
        object.__setattr__(self, "x1", x1)
        object.__setattr__(self, "x2", x2)
        object.__setattr__(self, "rho1", _nonneg_scalar(self.rho1, "rho1"))
        object.__setattr__(self, "rho2", _nonneg_scalar(self.rho2, "rho2"))
        object.__setattr__(self, "delta", _nonneg_scalar(self.delta, "delta", strictly=True))
        object.__setattr__(self, "dt", _nonneg_scalar(self.dt, "dt", strictly=True))
        if not isinstance(self.between_samples, (bool, np.bool_)):
            raise ValueError(f"between_samples must be a bool, got {self.between_samples!r}")

    @property
    def n_steps(self) -> int:
        """Horizon N (the look-ahead has N+1 states)."""
        return self.x1.shape[0] - 1

    @property
    def z(self) -> np.ndarray:
        """(N+1, 3) planned position difference ``p1 - p2`` [m] (the LSTM's input)."""
        return self.x1[:, 0:3] - self.x2[:, 0:3]


def head_on_case() -> ConflictCase:
    """Two UAS head-on along x over 4 s (N = 40, dt 0.1 s, delta 0.1 m).

    A conflict to answer once at start-up: a policy's first call (the LSTM's first forward
    pass, 12 ms against 2 ms later) is then not paid by a flight's first conflict.
    """
    a = np.zeros((41, 6))
    b = np.zeros((41, 6))
    a[:, 0] = np.linspace(0.0, 2.0, 41)
    b[:, 0] = a[::-1, 0]
    return ConflictCase(a, b, 0.1, 0.1, 0.1, 0.1)
