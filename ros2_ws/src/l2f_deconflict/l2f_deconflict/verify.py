"""Independent physics check of a result against its scenarios (the spec's result model).

Written from the spec alone, with numpy only: it imports nothing of the pipeline, the model
or the geometry modules, re-simulates the exact zero-order-hold double integrator

    p[k+1] = p[k] + dt * v[k] + dt^2 / 2 * u[k]
    v[k+1] = v[k] + dt * u[k]

from ``x1[:, 0]``, ``x2[:, 0]`` with the result's ``u1``, ``u2`` step by step, and counts a
case as separated only when

1. the re-simulated positions match the result's ``p1``, ``p2`` (within ``tol_m``);
2. each UAS stays in its tube, ``max|p_j,k - planned p_j,k| <= rho_j`` for every k, with
   the result's radii and the scenario file's planned positions;
3. the inputs respect ``|u| <= u_max`` and the re-simulated velocities ``|v| <= v_max``
   (every axis, every step);
4. ``max|p1_k - p2_k| >= delta`` at every step k.

Every comparison allows ``tol_m = 1e-5`` in its own unit (m, m/s^2, m/s): the spec's
tolerance, far above solver round-off (~1e-9) and far below any physical effect.

Agreement "case by case (tolerance 1e-5 m)": besides this verdict the verifier computes
the exact one (checks 2-4 with no allowance, check 1 still within the tolerance). A case
that passes with the allowance but not exactly (e.g. a separation of ``delta - 4e-7`` m)
is *borderline*: a project verdict of either kind agrees with it. A claimed
``separated = True`` disagrees when the case fails with the allowance; a claimed
``False`` disagrees when the case passes exactly.

Command line (exit 0 when every claimed verdict agrees with the re-simulation)::

    python -m l2f_deconflict.verify SCENARIOS.npz RESULT.npz
"""

from __future__ import annotations

import sys
from dataclasses import dataclass
from pathlib import Path

import numpy as np

TOLERANCE = 1e-5
"""Tolerance of every comparison [m, m/s^2 or m/s] (the spec's 1e-5 m)."""


@dataclass(frozen=True)
class CaseVerdict:
    """The verifier's verdict on one case.

    Attributes
    ----------
    index : int
        Case index in the files.
    separated : bool
        True when every check passed.
    position_error_m : float
        Largest ``|p_resimulated - p_reported|`` over both UAS and all steps [m].
    tube_excess_m : float
        Largest ``|p - planned p| - rho`` over both UAS and all steps [m] (<= 0 inside).
    input_excess : float
        Largest ``|u_i| - u_max`` [m/s^2] (<= 0 within bounds).
    velocity_excess : float
        Largest ``|v_i| - v_max`` [m/s] (<= 0 within bounds).
    min_separation_m : float
        Smallest ``max|p1_k - p2_k|`` over k of the re-simulated positions [m].
    reasons : tuple of str
        Human-readable failed checks, empty when separated.
    separated_exact : bool
        Checks 2-4 pass with no allowance (check 1 within the tolerance).
    """

    index: int
    separated: bool
    position_error_m: float
    tube_excess_m: float
    input_excess: float
    velocity_excess: float
    min_separation_m: float
    reasons: tuple[str, ...]
    separated_exact: bool

    @property
    def borderline(self) -> bool:
        """Passes within the tolerance but not exactly: either claimed verdict agrees."""
        return self.separated and not self.separated_exact


@dataclass(frozen=True)
class VerificationReport:
    """Verdicts on every case of a result.

    Attributes
    ----------
    verdicts : tuple of CaseVerdict
        One per case, in file order.
    delta : float
        Minimum separation checked [m].
    tolerance : float
        Tolerance used.
    """

    verdicts: tuple[CaseVerdict, ...]
    delta: float
    tolerance: float

    @property
    def separated(self) -> np.ndarray:
        """(M,) bool verdicts."""
        return np.array([v.separated for v in self.verdicts], dtype=bool)

    @property
    def separation_rate(self) -> float:
        """Fraction of cases that pass every check."""
        return float(np.mean(self.separated))

    @property
    def borderline(self) -> np.ndarray:
        """(M,) bool: cases within the tolerance of a bound (see the module docstring)."""
        return np.array([v.borderline for v in self.verdicts], dtype=bool)

    def disagreements(self, claimed: np.ndarray) -> np.ndarray:
        """Indices where a claimed (M,) bool verdict contradicts the verifier's.

        Claimed True contradicts a case failing with the tolerance; claimed False one
        passing exactly; borderline cases agree with both.
        """
        claimed = np.asarray(claimed, dtype=bool)
        if claimed.shape != (len(self.verdicts),):
            raise ValueError(
                f"claimed verdicts must have shape ({len(self.verdicts)},), got {claimed.shape}"
            )
        exact = np.array([v.separated_exact for v in self.verdicts], dtype=bool)
        return np.flatnonzero((claimed & ~self.separated) | (~claimed & exact))


def _arr(value, name: str, shape: tuple[int, ...]) -> np.ndarray:
    a = np.asarray(value, dtype=np.float64)
    if a.shape != shape:
        raise ValueError(f"{name} must have shape {shape}, got {a.shape}")
    if not np.all(np.isfinite(a)):
        raise ValueError(f"{name} holds a non-finite value")
    return a


def resimulate(x0: np.ndarray, u: np.ndarray, dt: float) -> tuple[np.ndarray, np.ndarray]:
    """Step the ZOH double integrator from ``x0`` (M, 6) with ``u`` (M, N, 3).

    Returns
    -------
    p, v : (M, N+1, 3) arrays of positions [m] and velocities [m/s].
    """
    m, n, _ = u.shape
    p = np.empty((m, n + 1, 3))
    v = np.empty((m, n + 1, 3))
    p[:, 0], v[:, 0] = x0[:, 0:3], x0[:, 3:6]
    for k in range(n):
        p[:, k + 1] = p[:, k] + dt * v[:, k] + 0.5 * dt * dt * u[:, k]
        v[:, k + 1] = v[:, k] + dt * u[:, k]
    return p, v


def verify_arrays(
    *,
    dt: float,
    delta: float,
    x1: np.ndarray,
    x2: np.ndarray,
    p1: np.ndarray,
    p2: np.ndarray,
    u1: np.ndarray,
    u2: np.ndarray,
    rho1: np.ndarray,
    rho2: np.ndarray,
    u_max: float,
    v_max: float,
    tolerance: float = TOLERANCE,
) -> VerificationReport:
    """Check a result case by case (see the module docstring).

    Parameters
    ----------
    dt, delta : float
        Step [s] and minimum separation [m] of the scenario file.
    x1, x2 : (M, N+1, 6) planned states of the scenario file [m, m/s].
    p1, p2 : (M, N+1, 3) reported positions [m].
    u1, u2 : (M, N, 3) reported inputs [m/s^2].
    rho1, rho2 : (M,) tube radii used [m].
    u_max, v_max : float
        Bounds the result claims to enforce [m/s^2, m/s].
    tolerance : float
        Allowance of every comparison.

    Returns
    -------
    VerificationReport
    """
    dt, delta = float(dt), float(delta)
    if not (np.isfinite(dt) and dt > 0.0):
        raise ValueError(f"dt must be finite and > 0, got {dt!r}")
    if not (np.isfinite(delta) and delta > 0.0):
        raise ValueError(f"delta must be finite and > 0, got {delta!r}")
    x1 = np.asarray(x1, dtype=np.float64)
    if x1.ndim != 3 or x1.shape[-1] != 6:
        raise ValueError(f"x1 must have shape (M, N+1, 6), got {x1.shape}")
    m, n1, _ = x1.shape
    x2 = _arr(x2, "x2", (m, n1, 6))
    x1 = _arr(x1, "x1", (m, n1, 6))
    p_rep = (_arr(p1, "p1", (m, n1, 3)), _arr(p2, "p2", (m, n1, 3)))
    u = (_arr(u1, "u1", (m, n1 - 1, 3)), _arr(u2, "u2", (m, n1 - 1, 3)))
    rho = (_arr(rho1, "rho1", (m,)), _arr(rho2, "rho2", (m,)))
    u_max, v_max = float(u_max), float(v_max)

    pos_err = np.zeros(m)
    tube_ex = np.full(m, -np.inf)
    in_ex = np.full(m, -np.inf)
    vel_ex = np.full(m, -np.inf)
    p_sim = []
    for j, x in enumerate((x1, x2)):
        p, v = resimulate(x[:, 0], u[j], dt)
        p_sim.append(p)
        pos_err = np.maximum(pos_err, np.max(np.abs(p - p_rep[j]), axis=(1, 2)))
        dev = np.max(np.abs(p - x[:, :, 0:3]), axis=(1, 2))
        tube_ex = np.maximum(tube_ex, dev - rho[j])
        in_ex = np.maximum(in_ex, np.max(np.abs(u[j]), axis=(1, 2)) - u_max)
        vel_ex = np.maximum(vel_ex, np.max(np.abs(v), axis=(1, 2)) - v_max)
    min_sep = np.min(np.max(np.abs(p_sim[0] - p_sim[1]), axis=-1), axis=-1)

    verdicts = []
    for i in range(m):
        reasons = []
        if pos_err[i] > tolerance:
            reasons.append(f"positions differ from the re-simulation by {pos_err[i]:.3g} m")
        if tube_ex[i] > tolerance:
            reasons.append(f"leaves its tube by {tube_ex[i]:.3g} m")
        if in_ex[i] > tolerance:
            reasons.append(f"input exceeds u_max by {in_ex[i]:.3g} m/s^2")
        if vel_ex[i] > tolerance:
            reasons.append(f"velocity exceeds v_max by {vel_ex[i]:.3g} m/s")
        if min_sep[i] < delta - tolerance:
            reasons.append(f"separation {min_sep[i]:.6g} m < delta {delta:.6g} m")
        verdicts.append(
            CaseVerdict(
                index=i,
                separated=not reasons,
                position_error_m=float(pos_err[i]),
                tube_excess_m=float(tube_ex[i]),
                input_excess=float(in_ex[i]),
                velocity_excess=float(vel_ex[i]),
                min_separation_m=float(min_sep[i]),
                reasons=tuple(reasons),
                separated_exact=bool(
                    not reasons
                    and tube_ex[i] <= 0.0
                    and in_ex[i] <= 0.0
                    and vel_ex[i] <= 0.0
                    and min_sep[i] >= delta
                ),
            )
        )
    return VerificationReport(tuple(verdicts), delta, float(tolerance))


def verify_files(
    scenario_path, result_path, *, tolerance: float = TOLERANCE
) -> tuple[VerificationReport, np.ndarray]:
    """Verify a result file against its scenario file, reading both with ``numpy.load``.

    A result of M cases is checked against the first M cases of the scenario file (what
    ``--limit M`` of the evaluation command runs).

    Returns
    -------
    report : VerificationReport
    claimed : (M,) bool array
        The result file's own ``separated`` verdicts, to compare with
        :meth:`VerificationReport.disagreements`.
    """
    with (
        np.load(Path(scenario_path), allow_pickle=False) as s,
        np.load(Path(result_path), allow_pickle=False) as r,
    ):
        m = r["p1"].shape[0]
        if s["x1"].shape[0] < m:
            raise ValueError(f"result holds {m} cases, scenario file only {s['x1'].shape[0]}")
        report = verify_arrays(
            dt=float(s["dt"]), delta=float(s["delta"]), x1=s["x1"][:m], x2=s["x2"][:m],
            p1=r["p1"], p2=r["p2"], u1=r["u1"], u2=r["u2"], rho1=r["rho1"], rho2=r["rho2"],
            u_max=float(r["u_max"]), v_max=float(r["v_max"]), tolerance=tolerance,
        )  # fmt: skip
        claimed = np.asarray(r["separated"], dtype=bool)
    return report, claimed


def main(argv: list[str] | None = None) -> int:
    """Verify a result file; prints the rates and any disagreement, returns the exit status."""
    args = sys.argv[1:] if argv is None else list(argv)
    if len(args) != 2 or args[0].startswith("-"):
        print("usage: python -m l2f_deconflict.verify SCENARIOS.npz RESULT.npz", file=sys.stderr)
        return 2
    try:
        report, claimed = verify_files(args[0], args[1])
    except (OSError, KeyError, ValueError) as exc:
        print(f"verify: error: {exc}", file=sys.stderr)
        return 2
    dis = report.disagreements(claimed)
    print(
        f"{len(report.verdicts)} cases: claimed separated {claimed.mean():.3f}, verified "
        f"{report.separation_rate:.3f}, borderline {int(report.borderline.sum())}, "
        f"disagreements {dis.size}"
    )
    for i in dis[:20]:
        v = report.verdicts[i]
        print(
            f"  case {i}: claimed {bool(claimed[i])}, verifier {v.separated}: "
            f"{'; '.join(v.reasons) or 'all checks pass'}"
        )
    return 1 if dis.size else 0


if __name__ == "__main__":
    sys.exit(main())
