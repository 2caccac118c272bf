"""Settings of the multi-UAS method (:class:`MultiConfig`), with their units."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from l2f_deconflict.campc import LpBackend
from l2f_deconflict.multi.faces import RESTARTS
from l2f_deconflict.multi.lanes import lane_offset


@dataclass(frozen=True)
class MultiConfig:
    """Settings of one :class:`~l2f_deconflict.multi.agent.MultiAgent`.

    Attributes
    ----------
    uas_id : int
        Id of this UAS (> 0).
    priority : int
        Its priority; ordered with the id by :func:`~l2f_deconflict.multi.priority.rank`.
    horizon : int
        Look-ahead and CA-MPC horizon N [steps].
    dt : float
        Step of the common grid [s].
    delta : float
        Minimum separation, inf-norm [m].
    separation_margin : float
        Added to ``delta`` wherever the method plans or checks (:attr:`resolve_delta`)
        [m]: room for tracking errors.
    tube_margin : float
        The CA-MPC keeps ``rho - tube_margin`` of the plan [m] (:meth:`tube_radius`).
    lead_steps : int
        A cycle at grid step k revises from ``k_a = k + lead_steps`` [steps]; the steps
        before are committed. Every revision ends at rest (:attr:`stop_steps`).
    validity_s : float
        Life of a published look-ahead [s].
    u_max, v_max : float
        Acceleration [m/s^2] and velocity [m/s] bounds per axis.
    max_neighbours : int
        K: the LP holds separation rows against at most this many trajectories (the
        nearest); the others in reach are checked after the solve and brought in
        where the solution meets them.
    repairs : int
        Re-solves with faces re-picked from the solution's relative positions when the
        LP keeps slack.
    policy : str
        Policy that proposes the faces of each pair (:func:`l2f_deconflict.registry.make_policy`
        name: ``greedy`` or ``lstm``).
    exit_tube_radius : float
        Tube radius [m] of the last solve, when no solution in the mission tube keeps
        separation (a tube exit, counted in ``stats["tube_exits"]``).
    return_steps : int
        A UAS that starts a cycle outside its tube plans in a tube around a path that
        takes its offset from the plan linearly to zero over this many steps [steps].
    layer_m : float
        Where no revision in the tube and its widenings is clear, one more is tried
        around the path raised or lowered by this much [m] (half the fleet up, half
        down); 0: none.
    lanes : bool
        Fly the lane of the plan's heading inside the tube
        (:mod:`~l2f_deconflict.multi.lanes`): crossing traffic starts apart.
    lane_changes : bool
        Where the wish meets a committed look-ahead, try the other lanes of the tube
        before any LP (:mod:`~l2f_deconflict.multi.lane_change`): the first clear one is
        the revision, and the UAS stays on it.
    fleet_size : int
        UAS in the fleet, this one included (0: not known). A lane change is tried only
        while a look-ahead of every one of them is held: an unheard UAS may fly the lane.
    keep_right : float
        The lane lies this share of the tube's room to the right of the plan [-], in [0, 1].
    sectors_per_level : int
        Heading sectors per level: the levels repeat every ``360 / sectors_per_level``
        degrees of heading; 1: one sector per level (the semicircular rule).
    patience_steps : int
        A conflict of the extension that starts this many steps into the window or later
        is waited out while the committed look-ahead moves on that far: no LP
        (``stats["waited"]``) [steps].
    face_restarts : int
        Where the faces of the intended window give no revision in the tube, this many
        more tries in the tube, with the faces proposed from that window shifted ahead
        of or beside it (:data:`~l2f_deconflict.multi.faces.RESTARTS`, at most 6).
    restart_shift_m : float
        Length of those shifts [m].
    hold_backoff : int
        After a cycle whose search found nothing clear (it holds), the UAS holds 0, 1, 3,
        ... cycles without searching before the next search: one less than 1, 2, 4, ...
        doubling with every search that finds nothing, up to this many cycles; a search
        that finds a revision starts over. It holds only while its committed look-ahead
        stays clear of every higher-ranked one [cycles]; 1: search every cycle.
    cycle_lp_budget : int
        LP solves after which a cycle starts no more (0: no limit). A search that has
        used them up holds the committed look-ahead and goes on with its next try on the
        next cycle, so a cycle's CPU stays bounded where a search takes tens of LPs.
    silent_after_s : float
        A peer unheard this long since its last look-ahead arrived is an obstacle, the
        whole path of that look-ahead at rest, ranked above this UAS, until it is heard
        again (:mod:`~l2f_deconflict.multi.silent`); 0: never, a peer whose look-ahead
        expires is forgotten. On a link that loses look-aheads expiry is not silence:
        set it well above the longest gap the link leaves [s].
    lag_search_steps : int
        A UAS that has waited flies its plan late: each cycle that needs an LP looks
        this many steps further back along its plan (and half as many forward) for the
        point nearest to where it is [steps].
    terminal_margin : float
        The revision ends this far inside the tube with a velocity within this much per
        second of the plan's [m] (:attr:`CampcConfig.terminal_margin`). Default 0: with
        a margin a screened solve that leaves slack is solved again in full
        (:meth:`CyclePlanner._solve <l2f_deconflict.multi.planner.CyclePlanner._solve>`),
        one to three more LPs in the cycles that need them most.
    smooth_inputs : bool
        Among the solutions of least slack, the one whose inputs stay closest to the
        plan's (:meth:`CampcConfig.smooth`); otherwise the paper's LP vertex.
    backend : LpBackend
        LP solver of the CA-MPC.
    """

    uas_id: int
    priority: int
    horizon: int = 40
    dt: float = 0.1
    delta: float = 0.1
    separation_margin: float = 0.04
    tube_margin: float = 0.02
    lead_steps: int = 2
    validity_s: float = 0.5
    u_max: float = 5.9
    v_max: float = 2.0
    max_neighbours: int = 8
    repairs: int = 2
    policy: str = "greedy"
    exit_tube_radius: float = 1.0
    return_steps: int = 20
    lag_search_steps: int = 20
    patience_steps: int = 25
    face_restarts: int = 5
    restart_shift_m: float = 0.35
    hold_backoff: int = 4
    cycle_lp_budget: int = 0
    silent_after_s: float = 0.0
    layer_m: float = 0.3
    lanes: bool = True
    lane_changes: bool = True
    fleet_size: int = 0
    keep_right: float = 1.0
    sectors_per_level: int = 4
    terminal_margin: float = 0.0
    smooth_inputs: bool = True
    backend: LpBackend = LpBackend.HIGHS

    @property
    def resolve_delta(self) -> float:
        """Separation planned and checked [m]: ``delta + separation_margin``."""
        return float(self.delta) + float(self.separation_margin)

    @property
    def stop_steps(self) -> int:
        """Last steps of a revision window that brake and rest [steps].

        ``lead_steps`` at rest (so the look-ahead sent from ``k = k_a - lead_steps`` ends
        at rest too) after the steps that braking from ``v_max`` at ``u_max`` takes.
        """
        brake = int(np.ceil(float(self.v_max) / (float(self.u_max) * float(self.dt)) - 1e-9))
        return int(self.lead_steps) + brake

    def tube_radius(self, rho: float) -> float:
        """Tube radius the CA-MPC keeps for a plan of robustness ``rho`` [m]."""
        return max(float(rho) - float(self.tube_margin), 0.0)

    def lane_offset(self, states: np.ndarray, rho: float) -> np.ndarray:
        """Offset (3,) [m] of this UAS' lane for a plan of ``states`` and ``rho``."""
        if not self.lanes:
            return np.zeros(3)
        return lane_offset(
            states,
            self.uas_id,
            self.tube_radius(rho),
            self.resolve_delta,
            self.keep_right,
            self.sectors_per_level,
        )

    @property
    def reach(self) -> float:
        """Screening distance [m]: ``resolve_delta`` plus what two UAS close over the horizon.

        Two UAS at ``v_max`` per axis close at most ``2 v_max`` per axis, so a neighbour
        farther than this (inf-norm) at the window's first step cannot come within
        ``resolve_delta`` before its end, whatever either flies.
        """
        return self.resolve_delta + 2.0 * float(self.v_max) * self.horizon * float(self.dt)

    def __post_init__(self) -> None:
        for name in (
            "uas_id",
            "horizon",
            "lead_steps",
            "max_neighbours",
            "return_steps",
            "lag_search_steps",
            "patience_steps",
            "sectors_per_level",
            "hold_backoff",
        ):
            v = getattr(self, name)
            if int(v) != v or v < 1:
                raise ValueError(f"{name} must be an int >= 1, got {v!r}")
        for name in ("repairs", "priority", "cycle_lp_budget"):
            v = getattr(self, name)
            if int(v) != v or (name != "priority" and v < 0):
                raise ValueError(f"{name} must be an int >= 0, got {v!r}")
        v = self.face_restarts
        if int(v) != v or not 0 <= v <= len(RESTARTS):
            raise ValueError(f"face_restarts must be an int in [0, {len(RESTARTS)}], got {v!r}")
        v = float(self.keep_right)
        if not 0.0 <= v <= 1.0:  # also refuses NaN
            raise ValueError(f"keep_right must be in [0, 1], got {self.keep_right!r}")
        for name in ("dt", "delta", "validity_s", "u_max", "v_max", "exit_tube_radius"):
            v = float(getattr(self, name))
            if not np.isfinite(v) or v <= 0.0:
                raise ValueError(f"{name} must be finite and > 0, got {getattr(self, name)!r}")
        for name in (
            "separation_margin",
            "tube_margin",
            "terminal_margin",
            "layer_m",
            "restart_shift_m",
            "silent_after_s",
        ):
            v = float(getattr(self, name))
            if not np.isfinite(v) or v < 0.0:
                raise ValueError(f"{name} must be finite and >= 0, got {getattr(self, name)!r}")
        if self.stop_steps >= self.horizon:
            raise ValueError(
                f"horizon must exceed lead_steps plus the steps to brake from v_max "
                f"({self.stop_steps}), got {self.horizon!r}"
            )
        if self.policy not in ("greedy", "lstm"):
            raise ValueError(f"policy must be 'greedy' or 'lstm', got {self.policy!r}")
        if not isinstance(self.backend, LpBackend):
            object.__setattr__(self, "backend", LpBackend(self.backend))
