"""Settings of the CA-MPC LP (:class:`CampcConfig`): backend, tolerances, the extensions."""

from __future__ import annotations

from dataclasses import dataclass
from enum import Enum

import numpy as np

SMOOTH_INPUT_WEIGHT = 1e-4
"""``w_u`` of :meth:`CampcConfig.smooth`. Small enough that the weighted LP alone keeps the
slack optimum on all 300 sampled LPs of ``benchmarks/bench_campc_smooth.py`` (150 greedy,
150 perturbed decisions); at 1e-3 it gives up slack on 23 and at 1e-2 on 134, which the
verification then repairs at the cost of a third LP. Large against HiGHS's dual
tolerance (1e-7), so the input terms are still minimised (cross-checked in
``test_l2f_campc_smooth.py``)."""
OTHERS_WEIGHT = 1.0
"""Default :attr:`CampcConfig.others_weight`: a metre short of separation from a third UAS
costs as much as one from the conflict's peer."""
SMOOTH_RATE_WEIGHT = 0.0
"""``w_du`` of :meth:`CampcConfig.smooth`: off, the rate rows cost ~10x simplex iterations."""
SMOOTH_RATE_PRESET_WEIGHT = 1e-4
"""``w_du`` of the ``greedy-smooth-rate`` pipeline."""


class LpBackend(Enum):
    """LP solver behind the CA-MPC."""

    OSQP = "osqp"
    HIGHS = "highs"


class SmoothMethod(Enum):
    """How a CA-MPC with an input objective keeps the paper's slack optimum exactly.

    ``WEIGHTED``: solve ``min sum lambda + w_u sum|u - u_plan| + w_du sum|du|`` first;
    accept it when its exact slack is zero (no trajectory has less, so it is also the
    lexicographic optimum), else fall through to the lexicographic solve.
    ``LEXICOGRAPHIC``: always solve the faithful LP first, then minimise the input terms
    subject to ``sum lambda <= optimum + lex_tol / 2``.
    """

    WEIGHTED = "weighted"
    LEXICOGRAPHIC = "lexicographic"


@dataclass(frozen=True)
class CampcConfig:
    """Settings of the CA-MPC LP.

    Attributes
    ----------
    backend : LpBackend
        HiGHS (default: dual simplex on a persistent model, exact vertices, faster in
        ``benchmarks/bench_campc.py``) or OSQP (ADMM; converges quickly where the
        decisions are good, but often reaches its iteration limit where they demand large
        slacks; ``osqp_fallback`` then re-solves with HiGHS).
    sep_margin : float
        Tightening [m] of the separation rows, so that zero slack survives round-off
        (ADMM residuals integrate over the horizon: 10 um covers OSQP at 1e-7).
    feas_margin : float
        Tightening [m, m/s] of the tube and velocity bounds for the same reason.
    slack_tol : float
        A CA-MPC has "zero slack" (Algorithm 1's test ``sum_k lambda_k = 0``) when the
        exact slack sum of the re-simulated trajectory is ``<= slack_tol`` [m].
    feas_tol : float
        Tolerance [m, m/s] on the re-simulated tube and velocity bounds.
    osqp_eps_abs, osqp_eps_rel : float
        OSQP termination tolerances (the polish step then recovers a vertex).
    osqp_max_iter : int
        OSQP iteration limit.
    osqp_gap_tol : float
        Optimality check of an OSQP answer: a "solved" status with a duality gap above
        this [m] is treated as inaccurate (and falls back to HiGHS).
    osqp_polish : bool
        OSQP solution polishing (on; on these degenerate LPs it rarely succeeds, the
        returned point is then the ADMM iterate, checked by re-simulation).
    osqp_fallback : bool
        Re-solve with HiGHS when OSQP returns no solution (ADMM converges slowly on LPs
        whose decisions demand large slacks, e.g. random decisions; measured in
        ``benchmarks/bench_campc.py``). The result's ``backend`` says who solved it.
    highs_time_limit : float
        HiGHS time limit per LP [s].
    input_weight : float
        ``w_u`` [m of slack per m/s^2 of input, i.e. s^2] of the secondary objective
        ``w_u sum_k |u_k - u_plan,k|_1`` (an improvement beside the paper; 0, the
        default, is the paper's pure-slack LP).
    input_rate_weight : float
        ``w_du`` of ``w_du sum_k |u_{k+1} - u_k|_1`` (0 by default).
    smooth_method : SmoothMethod
        How the slack optimum is kept with an input objective (see
        :class:`SmoothMethod`; measured in ``benchmarks/bench_campc_smooth.py``).
    segment_separation : bool
        Keep the separation between samples too (an improvement beside the paper, off
        by default): at step ``k >= 1`` the face ``d_{k-1}`` must hold as well as
        ``d_k``, and every separation row is tightened by
        :func:`~l2f_core.geometry.segment_excursion`, so both ends of each ZOH
        segment lie on its face with room for the parabola between them. The paper's
        sampled constraints let two UAS swap sides of an axis within one step (faces
        X_NEG then X_POS: through each other); here that costs slack. Decisions with
        such switches are repaired by :func:`~l2f_core.geometry.bridge_opposite_faces`.
    others_weight : float
        Objective weight of each slack ``mu`` against a further trajectory
        (``CampcSolver(n_others=...)``, an improvement beside the paper) relative to the
        conflict peer's slack ``lambda`` (1) [-]; default :data:`OTHERS_WEIGHT`.
    terminal_margin : float
        At the last step N the position must lie ``terminal_margin`` inside the tube and
        the velocity within ``terminal_margin`` per second of ``x_plan[N, 3:6]`` (the
        plan's) [m] (an improvement beside the paper, 0: off), whenever that leaves no more
        slack than the LP without it: a preference, never a cost in separation (see
        :meth:`CampcSolver._solve_smooth`; without an input objective, the LP is solved
        with the margin and, if that leaves slack, again without it). After
        a revision its UAS returns to the plan through a blend of up to 1 s inside the
        tube; without this a revision tends to end at the tube's edge moving outwards,
        and the blend that fits in the tube is then short and steep (in the 4-UAS case
        study without it, 24 of 26 blends are 0.3 s long and ask about 16 m/s^2).
    lex_tol : float
        Slack tolerance [m] of the lexicographic phase: it solves with ``sum lambda <=
        optimum + lex_tol / 2`` and its answer is kept only if its LP slack is within
        ``lex_tol`` of the faithful LP's (1e-7: HiGHS's primal feasibility tolerance;
        ``max(lex_tol, osqp_gap_tol)`` where OSQP solved the faithful LP).
    """

    backend: LpBackend = LpBackend.HIGHS
    sep_margin: float = 1e-5
    feas_margin: float = 1e-6
    slack_tol: float = 1e-9
    feas_tol: float = 1e-6
    osqp_eps_abs: float = 1e-7
    osqp_eps_rel: float = 1e-7
    osqp_max_iter: int = 4000
    osqp_gap_tol: float = 1e-5
    osqp_polish: bool = True
    osqp_fallback: bool = True
    highs_time_limit: float = 1.0
    input_weight: float = 0.0
    input_rate_weight: float = 0.0
    smooth_method: SmoothMethod = SmoothMethod.WEIGHTED
    lex_tol: float = 1e-7
    segment_separation: bool = False
    terminal_margin: float = 0.0
    others_weight: float = OTHERS_WEIGHT

    def __post_init__(self) -> None:
        if not isinstance(self.backend, LpBackend):
            object.__setattr__(self, "backend", LpBackend(self.backend))
        if not isinstance(self.smooth_method, SmoothMethod):
            try:
                object.__setattr__(self, "smooth_method", SmoothMethod(self.smooth_method))
            except ValueError:
                raise ValueError(
                    f"smooth_method must be 'weighted' or 'lexicographic', "
                    f"got {self.smooth_method!r}"
                ) from None
        for name in (
            "sep_margin",
            "feas_margin",
            "slack_tol",
            "feas_tol",
            "input_weight",
            "input_rate_weight",
            "terminal_margin",
        ):
            v = getattr(self, name)
            if not np.isfinite(v) or v < 0.0:
                raise ValueError(f"{name} must be finite and >= 0, got {v!r}")
        for name in (
            "osqp_eps_abs",
            "osqp_eps_rel",
            "osqp_gap_tol",
            "highs_time_limit",
            "lex_tol",
            "others_weight",
        ):
            v = getattr(self, name)
            if not np.isfinite(v) or v <= 0.0:
                raise ValueError(f"{name} must be finite and > 0, got {v!r}")
        if int(self.osqp_max_iter) < 1:
            raise ValueError(f"osqp_max_iter must be >= 1, got {self.osqp_max_iter!r}")

    @property
    def has_input_objective(self) -> bool:
        """Whether the LP carries the secondary input objective (a weight > 0)."""
        return self.input_weight > 0.0 or self.input_rate_weight > 0.0

    @classmethod
    def smooth(cls, **overrides) -> CampcConfig:
        """The ``smooth`` preset: :data:`SMOOTH_INPUT_WEIGHT`, :data:`SMOOTH_RATE_WEIGHT`.

        ``overrides`` are any other fields (``backend=...``) or the weights themselves.
        """
        kw = {"input_weight": SMOOTH_INPUT_WEIGHT, "input_rate_weight": SMOOTH_RATE_WEIGHT}
        kw.update(overrides)
        return cls(**kw)
