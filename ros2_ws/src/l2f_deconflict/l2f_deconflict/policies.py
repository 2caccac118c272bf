"""The classic conflict-resolution policies: map a conflict to decisions ``d = (d_0, ..., d_N)``.

The paper's baselines (Section "Results and comparison to other methods"):

* ``random``: each ``d_k`` drawn uniformly from the six faces;
* ``greedy``: "the discrete decisions for which the most distance between the two UAS
  [is] available at each time step": per step, the face with the largest margin
  ``g^i - H^i z_k`` of the planned ``z_k = p1_k - p2_k`` (ties: the lowest Face value);
* ``milp``: the decisions of the centralised MILP; where the MILP has no solution the
  policy falls back (to greedy by default) and records it in ``last_fell_back``.

Every policy returns an (N+1,) int64 array of :class:`~l2f_core.geometry.Face`
values. The learned policy (:mod:`l2f_deconflict.lstm_policy`) implements the same
protocol; :func:`l2f_deconflict.registry.make_policy` builds any of them by name.
"""

from __future__ import annotations

from typing import Protocol, runtime_checkable

import numpy as np

from l2f_core.geometry import NUM_FACES, face_margins
from l2f_core.model import DoubleIntegrator
from l2f_deconflict.case import ConflictCase
from l2f_deconflict.milp import MilpConfig, MilpResult, solve_milp


@runtime_checkable
class ConflictResolutionPolicy(Protocol):
    """Anything with a ``name`` and ``decide(case) -> (N+1,) int Face values``."""

    name: str

    def decide(self, case: ConflictCase) -> np.ndarray:
        """(N+1,) int64 decisions, each a valid Face value."""
        ...


def _check_case(case) -> ConflictCase:
    if not isinstance(case, ConflictCase):
        raise ValueError(f"case must be a ConflictCase, got {type(case).__name__}")
    return case


class RandomPolicy:
    """Uniform random faces, reproducible from ``seed`` (a stream over successive calls)."""

    name = "random"

    def __init__(self, seed: int | None = None) -> None:
        self.seed = seed
        self._rng = np.random.default_rng(seed)

    def decide(self, case: ConflictCase) -> np.ndarray:
        """(N+1,) faces drawn uniformly and independently per step."""
        case = _check_case(case)
        return self._rng.integers(0, NUM_FACES, size=case.n_steps + 1).astype(np.int64)


def greedy_decisions(z: np.ndarray, delta: float) -> np.ndarray:
    """Per-step face of largest margin ``g^i - H^i z_k`` for z (N+1, 3) [m]; ties: lowest."""
    z = np.asarray(z, dtype=float)
    if z.ndim != 2 or z.shape[1] != 3 or not np.all(np.isfinite(z)):
        raise ValueError(f"z must be a finite (N+1, 3) array, got shape {z.shape}")
    return np.argmax(face_margins(z, delta), axis=1).astype(np.int64)


class GreedyPolicy:
    """The paper's greedy baseline on the planned difference ``case.z``."""

    name = "greedy"

    def decide(self, case: ConflictCase) -> np.ndarray:
        """(N+1,) faces, the largest planned margin at each step."""
        case = _check_case(case)
        return greedy_decisions(case.z, case.delta)


class MilpPolicy:
    """Decisions of the centralised MILP (the oracle the LSTM learns from).

    Parameters
    ----------
    model : DoubleIntegrator
        Dynamics and bounds.
    config : MilpConfig, optional
        MILP settings.
    fallback : ConflictResolutionPolicy, optional
        Used where the MILP returns no solution (default :class:`GreedyPolicy`).

    Attributes
    ----------
    last_result : MilpResult or None
        The MILP of the latest :meth:`decide`.
    last_fell_back : bool
        Whether the latest decisions came from the fallback.
    """

    name = "milp"

    def __init__(
        self,
        model: DoubleIntegrator,
        config: MilpConfig | None = None,
        fallback: ConflictResolutionPolicy | None = None,
    ) -> None:
        self.model = model
        self.config = config or MilpConfig()
        self.fallback = fallback if fallback is not None else GreedyPolicy()
        self.last_result: MilpResult | None = None
        self.last_fell_back = False

    def decide(self, case: ConflictCase) -> np.ndarray:
        """(N+1,) faces from the MILP, or from the fallback where it has no solution."""
        case = _check_case(case)
        res = solve_milp(case, self.model, config=self.config)
        self.last_result = res
        self.last_fell_back = not res.feasible
        if res.feasible:
            return res.decisions.copy()
        return np.asarray(self.fallback.decide(case), dtype=np.int64)
