"""One UAS' CA-MPC of one cycle against all its obstacles at once (:class:`CyclePlanner`).

A few persistent LPs per UAS (:class:`~l2f_deconflict.campc.CampcSolver`, prty -1, room
for 1, 3 and K trajectories): each solve changes bounds only, so HiGHS keeps its basis
from cycle to cycle. The obstacles a trajectory in the tube can meet get separation
rows, the nearest K of them; after a solve every obstacle is checked, and those the
solution meets are brought in (in place of the farthest). The LP minimises the
separation slack; where it keeps slack the faces are repaired and solved again, and
where no solution in the mission tube keeps separation the tube is widened step by step
up to :attr:`MultiConfig.exit_tube_radius`.
"""

from __future__ import annotations

from dataclasses import dataclass, replace
from enum import Enum

import numpy as np

from l2f_core.model import DoubleIntegrator
from l2f_deconflict.campc import CampcConfig, CampcResult, CampcSolver
from l2f_deconflict.multi.check import Obstacles, conflicts
from l2f_deconflict.multi.config import MultiConfig
from l2f_deconflict.multi.faces import pair_faces, repair_faces
from l2f_deconflict.registry import make_policy

SWAP_ROUNDS = 2
"""Most re-solves that bring obstacles the solution meets into the LP."""
FAR_M = 100.0
"""Distance [m] of the trajectory whose rows hold whatever the LP does (:func:`free_row`)."""


LP_SIZES = (1, 3)
"""Sizes of the persistent LPs below K (trajectories with separation rows)."""
_FREE = -1
"""Key of the row block that constrains nothing (a trajectory far away)."""


def free_row(x_plan: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """A trajectory :data:`FAR_M` east of the tube with face X_NEG: rows that always hold."""
    far = x_plan[:, 0:3] + np.array([FAR_M, 0.0, 0.0])
    return far, np.full(x_plan.shape[0], 1, dtype=np.int64)


def relevant(
    x_plan: np.ndarray, rho: float, obstacles: Obstacles, delta: float, k: int
) -> list[int]:
    """The up to ``k`` obstacles (nearest first) that a trajectory in the tube can meet.

    One whose inf-norm distance from the tube centres stays ``>= delta + rho`` is
    cleared by every trajectory in the tube: it needs no rows (the check after the solve
    still covers it, and brings it in for a wider tube).
    """
    d = np.abs(obstacles.states[:, :, 0:3] - x_plan[None, :, 0:3])
    gaps = d.max(axis=2).min(axis=1)
    near = np.flatnonzero(gaps < delta + rho)
    return [int(i) for i in near[np.argsort(gaps[near], kind="stable")][:k]]


EXIT_STEPS_M = (0.05, 0.15, 0.3)
"""Widenings of the tube [m] tried in turn before :attr:`MultiConfig.exit_tube_radius`:
a UAS leaves its tube no farther than the first that gives a clear solution."""


def exit_radii(rho: float, limit: float) -> list[float]:
    """Tube radii [m] to try when none in ``rho`` is clear, smallest first, up to ``limit``.

    Around the same centres as ``rho`` (the plan, or the way back to it of a UAS that
    starts outside its tube), so a UAS out of its tube is never pushed farther out by
    a radius that grows with its offset.
    """
    out = sorted({min(rho + w, limit) for w in EXIT_STEPS_M} | {max(limit, rho)})
    return [r for r in out if r > rho]


class _Rows(dict):
    """Obstacle index -> (positions, faces), the faces proposed when first asked for.

    Most obstacles in reach never enter the LP: their faces are not proposed.
    """

    def __init__(self, make) -> None:
        super().__init__()
        self._make = make

    def __missing__(self, i: int) -> tuple[np.ndarray, np.ndarray]:
        self[i] = row = self._make(i)
        return row


def _spent(counts: dict, max_lps: int) -> bool:
    """Whether ``max_lps`` LP solves (0: no limit) are used up."""
    return 0 < max_lps <= counts["lp_solves"]


class PlanStatus(Enum):
    """What a cycle's plan is."""

    CLEAR = "clear"
    """In the mission tube and clear of every obstacle (checked)."""
    TUBE_EXIT = "tube_exit"
    """Clear of every obstacle (checked), outside the mission tube: no solution in it was."""
    UNRESOLVED = "unresolved"
    """No solution found clear of every obstacle; ``states`` is the closest attempt."""


@dataclass(frozen=True)
class PlanResult:
    """A cycle's plan.

    Attributes
    ----------
    status : PlanStatus
        See :class:`PlanStatus`.
    states : (N+1, 6) array or None
        The revision from ``k_a`` [m, m/s] (None: the LP returned no solution at all).
    slack : float
        Exact separation slack of the LP set [m].
    lp_solves, repairs, swaps : int
        LP solves, face repairs and obstacles swapped into the LP.
    """

    status: PlanStatus
    states: np.ndarray | None
    slack: float
    lp_solves: int
    repairs: int
    swaps: int


class CyclePlanner:
    """The CA-MPC of one UAS against up to K obstacles, built once.

    Parameters
    ----------
    config : MultiConfig
        Settings (horizon, margins, K, repairs, policy, exit tube).
    model : DoubleIntegrator
        Dynamics and bounds.
    """

    def __init__(self, config: MultiConfig, model: DoubleIntegrator) -> None:
        self.config = config
        self.model = model
        base = CampcConfig.smooth() if config.smooth_inputs else CampcConfig()
        self.campc_config = replace(
            base,
            backend=config.backend,
            segment_separation=True,
            terminal_margin=float(config.terminal_margin),
            others_weight=1.0,
        )
        self._solvers: dict[int, CampcSolver] = {}
        self.policy = make_policy(config.policy, model, seed=0)

    @property
    def lp_sizes(self) -> tuple[int, ...]:
        """Trajectories the persistent LPs hold rows for (:data:`LP_SIZES` and K)."""
        k = int(self.config.max_neighbours)
        return tuple(sorted({min(s, k) for s in LP_SIZES} | {k}))

    def solver(self, n_obstacles: int) -> CampcSolver:
        """The persistent CA-MPC of the smallest size that holds ``n_obstacles``.

        A CA-MPC pays for every row block it holds, used or not, so a few sizes are
        kept; each keeps its HiGHS basis from one cycle to the next.
        """
        size = next(s for s in self.lp_sizes if s >= n_obstacles)
        if size not in self._solvers:
            self._solvers[size] = CampcSolver(
                self.model,
                self.config.horizon,
                -1,
                config=self.campc_config,
                n_others=size - 1,
            )
        return self._solvers[size]

    def warm_up(self) -> None:
        """One solve of each LP on a conflict-free problem: builds them before the flight."""
        n = self.config.horizon
        hover = np.zeros((n + 1, 6))
        far = hover + np.array([10.0, 0, 0, 0, 0, 0])
        for size in self.lp_sizes:
            self.solver(size).solve(
                hover, far, 0.1, np.zeros(n + 1, dtype=np.int64), self.config.resolve_delta
            )

    def plan(
        self,
        x_plan: np.ndarray,
        mine: np.ndarray,
        rho: float,
        obstacles: Obstacles,
        rhos: np.ndarray,
        in_tube: bool = True,
        widen: bool = True,
        max_lps: int = 0,
    ) -> PlanResult:
        """Plan the revision from ``x_plan[0]`` clear of ``obstacles``.

        Parameters
        ----------
        x_plan : (N+1, 6) array
            Mission plan on the window, ``x_plan[0]`` the start state [m, m/s].
        mine : (N+1, 6) array
            This UAS' intended window (what the faces are proposed from) [m, m/s].
        rho : float
            Mission tube radius the LP keeps [m].
        obstacles : Obstacles
            Every obstacle (at least one).
        rhos : (P,) array
            Their tube radii [m] (the policy's input).
        in_tube, widen : bool
            Solve in the tube ``rho``; then, where nothing clear was found, in the wider
            tubes of :func:`exit_radii`.
        max_lps : int
            No LP is started once this many were solved (0: no limit); the first always is.
        """
        cfg = self.config
        if obstacles.count == 0:
            raise ValueError("obstacles must hold at least one trajectory, got none")
        delta = cfg.resolve_delta

        def face_row(i: int) -> tuple[np.ndarray, np.ndarray]:
            d = pair_faces(
                self.policy, mine, obstacles.states[i], rho, float(rhos[i]), delta, cfg.dt
            )
            return obstacles.states[i, :, 0:3], d

        rows = _Rows(face_row)
        rows[_FREE] = free_row(x_plan)
        active = relevant(x_plan, rho, obstacles, delta, cfg.max_neighbours) or [_FREE]
        counts = {"lp_solves": 0, "repairs": 0, "swaps": 0}
        cap = int(max_lps)
        best = None
        if in_tube:
            best = self._solve_repaired(x_plan, rho, active, rows, counts, cap=cap)
        for _ in range(SWAP_ROUNDS if in_tube else 0):
            if best is None or len(active) == obstacles.count or _spent(counts, cap):
                break
            hit = np.flatnonzero(conflicts(best.states, obstacles, delta, cfg.dt) >= 0)
            fresh = [int(i) for i in hit if int(i) not in active]
            if not fresh:
                break
            active = self._swap_in([i for i in active if i != _FREE], fresh, best.states, rows)
            counts["swaps"] += len(fresh)
            again = self._solve_repaired(x_plan, rho, active, rows, counts, 1, cap)
            if again is not None:
                best = again
        status = PlanStatus.CLEAR
        if best is None or not self._clear(best, obstacles):
            status = PlanStatus.UNRESOLVED
            for wide_rho in exit_radii(rho, float(cfg.exit_tube_radius)) if widen else ():
                if _spent(counts, cap):
                    break
                more = relevant(x_plan, wide_rho, obstacles, delta, cfg.max_neighbours)
                kept = [i for i in active if i != _FREE]
                active = (kept + [i for i in more if i not in kept])[: cfg.max_neighbours]
                active = active or [_FREE]
                wide = self._solve_repaired(x_plan, wide_rho, active, rows, counts, 0, cap)
                if wide is not None and self._clear(wide, obstacles):
                    best, status = wide, PlanStatus.TUBE_EXIT
                    break
                if best is None or (
                    wide is not None
                    and wide.slack + wide.others_slack < best.slack + best.others_slack
                ):
                    best = wide
        if best is None:
            return PlanResult(status, None, np.inf, **counts)
        return PlanResult(status, best.states, float(best.slack + best.others_slack), **counts)

    def plan_free(self, x_plan: np.ndarray, rho: float) -> PlanResult:
        """Plan the revision from ``x_plan[0]`` with no obstacle: the way back to the tube."""
        counts = {"lp_solves": 0, "repairs": 0, "swaps": 0}
        rows = {_FREE: free_row(x_plan)}
        status = PlanStatus.CLEAR
        for r in [rho, *exit_radii(rho, float(self.config.exit_tube_radius))]:
            res = self._solve(x_plan, r, [_FREE], rows)
            counts["lp_solves"] += res.lp_solves
            if res.status.has_solution:
                return PlanResult(status, res.states, 0.0, **counts)
            status = PlanStatus.TUBE_EXIT
        return PlanResult(PlanStatus.UNRESOLVED, None, np.inf, **counts)

    def _clear(self, res: CampcResult, obstacles: Obstacles) -> bool:
        return bool(
            np.all(conflicts(res.states, obstacles, self.config.resolve_delta, self.config.dt) < 0)
        )

    def _swap_in(self, active: list, fresh: list, states: np.ndarray, rows: dict) -> list:
        """``active`` with ``fresh`` in place of the members farthest from ``states``."""
        room = self.config.max_neighbours
        keep = len(active) + len(fresh) - room
        if keep > 0:
            far = sorted(
                active, key=lambda i: -np.max(np.abs(states[:, 0:3] - rows[i][0]), axis=1).min()
            )
            drop = set(far[:keep])
            active = [i for i in active if i not in drop]
        return (active + fresh)[:room]

    def _solve_repaired(self, x_plan, rho, active, rows, counts, repairs=None, cap=0):
        """Solve with the faces of ``active``; repair and re-solve while slack remains.

        Repaired faces are kept in ``rows`` for the next solves of the cycle. No re-solve
        starts once ``counts["lp_solves"]`` reaches ``cap`` (0: no limit).
        """
        n_repairs = self.config.repairs if repairs is None else repairs
        best = None
        for attempt in range(n_repairs + 1):
            if attempt > 0 and _spent(counts, cap):
                break
            res = self._solve(x_plan, rho, active, rows)
            counts["lp_solves"] += res.lp_solves
            if not res.status.has_solution:
                break
            if best is None or res.slack + res.others_slack < best.slack + best.others_slack:
                best = res
            if res.slack + res.others_slack <= res.slack_tol or attempt == n_repairs:
                break
            changed = False
            for i in active:
                pos, d = rows[i]
                d2 = repair_faces(res.states[:, 0:3], pos, d, self.config.resolve_delta)
                if not np.array_equal(d2, d):
                    rows[i] = (pos, d2)
                    changed = True
            if not changed:
                break
            counts["repairs"] += 1
        return best

    def _solve(self, x_plan, rho, active, rows) -> CampcResult:
        """One CA-MPC solve of the obstacles ``active`` in a tube of radius ``rho``.

        Screened: a first point with slack ends the solve (only clear points are flown,
        and a repair or a wider tube follows). With a terminal margin the screened LP can
        leave slack where the paper's LP has none (a conflict at the window's end), so a
        point with slack is then solved again in full.
        """
        first = rows[active[0]]
        others = [rows[i] for i in active[1:]]
        solver = self.solver(len(active))
        args = (x_plan, first[0], rho, first[1], self.config.resolve_delta, others)
        res = solver.solve(*args, screen=True)
        if (
            self.campc_config.terminal_margin > 0.0
            and res.status.has_solution
            and res.slack + res.others_slack > res.slack_tol
        ):
            full = solver.solve(*args)
            return replace(full, lp_solves=res.lp_solves + full.lp_solves)
        return res
