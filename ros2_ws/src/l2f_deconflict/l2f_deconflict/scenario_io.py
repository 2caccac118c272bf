"""Reading, validating and writing the two-UAS scenario and result files.

Implements the shared format (``docs/file-formats.md``) exactly:

* scenario file (``.npz``): ``dt`` float (), ``delta`` float (), ``x1``, ``x2`` float64
  (M, N+1, 6), ``rho1``, ``rho2`` float64 (M,); any other key is carried in
  :attr:`ScenarioSet.extras` and otherwise ignored;
* result file (``.npz``): ``p1``, ``p2`` float64 (M, N+1, 3), ``u1``, ``u2`` float64
  (M, N, 3), ``separated`` bool (M,), ``time_s`` float64 (M,), ``rho1``, ``rho2``
  float64 (M,), ``u_max`` float (), ``v_max`` float (), ``policy`` str (); exactly these
  keys are written.

Every reader validates everything and raises ``ValueError`` naming the key and the
offending value; writers go through a temporary file in the target folder and an atomic
rename, so a crash never leaves a half-written file behind.
"""

from __future__ import annotations

import contextlib
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from l2f_core.files import atomic_savez, open_npz, read_key
from l2f_deconflict.case import ConflictCase

SCENARIO_KEYS = ("dt", "delta", "x1", "x2", "rho1", "rho2")
"""Keys every scenario file holds."""

RESULT_KEYS = (
    "p1",
    "p2",
    "u1",
    "u2",
    "separated",
    "time_s",
    "rho1",
    "rho2",
    "u_max",
    "v_max",
    "policy",
)
"""Keys of a result file, exactly."""


# --------------------------------------------------------------------------- validation


def _check_float_scalar(value, key: str, *, positive: bool) -> float:
    arr = np.asarray(value)
    if arr.shape != ():
        raise ValueError(f"{key} must be a scalar (shape ()), got shape {arr.shape}")
    if arr.dtype.kind != "f":
        raise ValueError(f"{key} must have a float dtype, got {arr.dtype} (value {arr!r})")
    v = float(arr)
    if not np.isfinite(v):
        raise ValueError(f"{key} must be finite, got {v!r}")
    if positive and v <= 0.0:
        raise ValueError(f"{key} must be > 0, got {v!r}")
    return v


def _check_array(value, key: str, shape: tuple[int | None, ...], dtype) -> np.ndarray:
    arr = np.asarray(value)
    if arr.dtype != np.dtype(dtype):
        raise ValueError(f"{key} must have dtype {np.dtype(dtype)}, got {arr.dtype}")
    if arr.ndim != len(shape) or any(w is not None and g != w for g, w in zip(arr.shape, shape)):
        want = tuple("*" if w is None else w for w in shape)
        raise ValueError(f"{key} must have shape {want}, got {arr.shape}")
    if arr.dtype.kind == "f" and not np.all(np.isfinite(arr)):
        bad = tuple(int(i) for i in np.argwhere(~np.isfinite(arr))[0])
        raise ValueError(f"{key} holds a non-finite value {arr[bad]!r} at index {bad}")
    arr = np.array(arr, copy=True)
    arr.setflags(write=False)
    return arr


def _check_nonnegative(arr: np.ndarray, key: str) -> None:
    if np.any(arr < 0.0):
        i = int(np.argmax(arr < 0.0))
        raise ValueError(f"{key} must be >= 0, got {float(arr[i])!r} at case {i}")


# --------------------------------------------------------------------------- scenario set


@dataclass(frozen=True, eq=False)  # arrays: compare fields explicitly
class ScenarioSet:
    """A set of M two-UAS conflicts in the shared scenario format.

    Attributes
    ----------
    dt : float
        Sampling time [s].
    delta : float
        Minimum separation (inf-norm) [m].
    x1, x2 : (M, N+1, 6) float64 arrays
        Planned states ``[px, py, pz, vx, vy, vz]`` of UAS 1 and 2 [m, m/s, ENU].
    rho1, rho2 : (M,) float64 arrays
        Robustness-tube radii (inf-norm) of each planned trajectory [m].
    extras : dict of str to array
        Every other key of the file (e.g. ``family``, ``seed``), ignored by the core.
    """

    dt: float
    delta: float
    x1: np.ndarray
    x2: np.ndarray
    rho1: np.ndarray
    rho2: np.ndarray
    extras: dict[str, np.ndarray] = field(default_factory=dict)

    def __post_init__(self) -> None:
        object.__setattr__(self, "dt", _check_float_scalar(self.dt, "dt", positive=True))
        object.__setattr__(self, "delta", _check_float_scalar(self.delta, "delta", positive=True))
        x1 = _check_array(self.x1, "x1", (None, None, 6), np.float64)
        x2 = _check_array(self.x2, "x2", (None, None, 6), np.float64)
        if x1.shape != x2.shape:
            raise ValueError(f"x1 shape {x1.shape} differs from x2 shape {x2.shape}")
        m, n1, _ = x1.shape
        if m == 0:
            raise ValueError("x1 holds no case (M = 0)")
        if n1 < 2:
            raise ValueError(f"x1 must hold at least 2 steps (N+1 >= 2), got {n1}")
        rho1 = _check_array(self.rho1, "rho1", (m,), np.float64)
        rho2 = _check_array(self.rho2, "rho2", (m,), np.float64)
        _check_nonnegative(rho1, "rho1")
        _check_nonnegative(rho2, "rho2")
        extras = {}
        for key, value in dict(self.extras).items():
            if key in SCENARIO_KEYS:
                raise ValueError(f"extras key {key!r} collides with a scenario-file key")
            extras[str(key)] = np.asarray(value)
        for name, arr in (("x1", x1), ("x2", x2), ("rho1", rho1), ("rho2", rho2)):
            object.__setattr__(self, name, arr)
        object.__setattr__(self, "extras", extras)

    @property
    def n_cases(self) -> int:
        """Number of cases M."""
        return int(self.x1.shape[0])

    @property
    def n_steps(self) -> int:
        """Horizon N (each look-ahead has N+1 states)."""
        return int(self.x1.shape[1] - 1)

    def case(self, i: int) -> ConflictCase:
        """Case ``i`` as the deconfliction core takes it."""
        if not -self.n_cases <= int(i) < self.n_cases:
            raise ValueError(f"case index {i!r} out of range for {self.n_cases} cases")
        return ConflictCase(
            x1=self.x1[i],
            x2=self.x2[i],
            rho1=float(self.rho1[i]),
            rho2=float(self.rho2[i]),
            delta=self.delta,
            dt=self.dt,
        )

    def subset(self, indices) -> ScenarioSet:
        """The cases at ``indices`` (a sequence of ints or a slice), extras kept as is."""
        idx = np.arange(self.n_cases)[indices] if isinstance(indices, slice) else indices
        idx = np.asarray(idx, dtype=int).reshape(-1)
        return ScenarioSet(
            self.dt, self.delta, self.x1[idx], self.x2[idx], self.rho1[idx],
            self.rho2[idx], self.extras,
        )  # fmt: skip

    def with_rho(self, rho1: float | np.ndarray, rho2: float | np.ndarray) -> ScenarioSet:
        """The same cases with tube radii replaced (scalars broadcast to every case) [m]."""
        r1 = np.broadcast_to(np.asarray(rho1, dtype=np.float64), (self.n_cases,))
        r2 = np.broadcast_to(np.asarray(rho2, dtype=np.float64), (self.n_cases,))
        return ScenarioSet(self.dt, self.delta, self.x1, self.x2, r1, r2, self.extras)

    def with_rho_over_delta(self, ratio: float) -> ScenarioSet:
        """The same cases with both radii set to ``ratio * delta``."""
        r = float(ratio)
        if not np.isfinite(r) or r < 0.0:
            raise ValueError(f"rho/delta must be finite and >= 0, got {ratio!r}")
        return self.with_rho(r * self.delta, r * self.delta)


def non_conflicting_indices(scenarios: ScenarioSet) -> np.ndarray:
    """Indices of the cases that are no conflict (the spec requires every case to be one).

    A case is a conflict when some step ``k`` of the planned positions has
    ``max|p1_k - p2_k| < delta`` (Definition 1 of the paper, as the spec states it).

    Returns
    -------
    (K,) int array of case indices, empty when every case is a conflict.
    """
    sep = np.max(np.abs(scenarios.x1[:, :, 0:3] - scenarios.x2[:, :, 0:3]), axis=-1)
    return np.flatnonzero(~np.any(sep < scenarios.delta, axis=-1))


def load_scenarios(path) -> ScenarioSet:
    """Read and validate a scenario file.

    Parameters
    ----------
    path : str or Path
        A ``.npz`` file in the shared scenario format.

    Returns
    -------
    ScenarioSet

    Raises
    ------
    ValueError
        Unreadable file, missing key, wrong dtype or shape, non-finite value,
        ``dt <= 0``, ``delta <= 0``, ``rho < 0``, no case, or ``x1``/``x2`` mismatch;
        the message names the key and the value.
    """
    with open_npz(path) as data:
        if "x1" not in data.files and {"uas_ids", "positions"} <= set(data.files):
            raise ValueError(
                f"file {str(path)!r} is a plan file (uas_ids, positions, ...), not a two-UAS "
                f"conflict scenario file ({', '.join(SCENARIO_KEYS)})"
            )
        core = {key: read_key(data, key, path) for key in SCENARIO_KEYS}
        extras = {}
        for key in data.files:
            if key in SCENARIO_KEYS:
                continue
            # The spec says readers ignore other keys: one we cannot read is dropped.
            with contextlib.suppress(ValueError):
                extras[key] = data[key]
    return ScenarioSet(extras=extras, **core)


def save_scenarios(path, scenarios: ScenarioSet) -> Path:
    """Write ``scenarios`` (and its extras) to ``path`` atomically; returns the path."""
    arrays = {
        "dt": np.float64(scenarios.dt),
        "delta": np.float64(scenarios.delta),
        "x1": scenarios.x1,
        "x2": scenarios.x2,
        "rho1": scenarios.rho1,
        "rho2": scenarios.rho2,
    }
    arrays.update(scenarios.extras)
    return atomic_savez(path, arrays)


# --------------------------------------------------------------------------- results


@dataclass(frozen=True, eq=False)
class ResultSet:
    """Collision-avoidance results for M cases, in the shared result format.

    Attributes
    ----------
    p1, p2 : (M, N+1, 3) float64 arrays
        Positions after collision avoidance, produced by ``u1``, ``u2`` [m, ENU].
    u1, u2 : (M, N, 3) float64 arrays
        Acceleration inputs [m/s^2, ENU].
    separated : (M,) bool array
        The project's own verdict per case.
    time_s : (M,) float64 array
        Wall clock of conflict resolution + CA-MPC per case, no I/O [s].
    rho1, rho2 : (M,) float64 arrays
        Tube radii actually used [m].
    u_max, v_max : float
        Input [m/s^2] and velocity [m/s] bounds enforced, max over axes.
    policy : str
        Conflict-resolution policy name.
    """

    p1: np.ndarray
    p2: np.ndarray
    u1: np.ndarray
    u2: np.ndarray
    separated: np.ndarray
    time_s: np.ndarray
    rho1: np.ndarray
    rho2: np.ndarray
    u_max: float
    v_max: float
    policy: str

    def __post_init__(self) -> None:
        p1 = _check_array(self.p1, "p1", (None, None, 3), np.float64)
        m, n1, _ = p1.shape
        if m == 0:
            raise ValueError("p1 holds no case (M = 0)")
        if n1 < 2:
            raise ValueError(f"p1 must hold at least 2 steps (N+1 >= 2), got {n1}")
        p2 = _check_array(self.p2, "p2", (m, n1, 3), np.float64)
        u1 = _check_array(self.u1, "u1", (m, n1 - 1, 3), np.float64)
        u2 = _check_array(self.u2, "u2", (m, n1 - 1, 3), np.float64)
        separated = _check_array(self.separated, "separated", (m,), np.bool_)
        time_s = _check_array(self.time_s, "time_s", (m,), np.float64)
        _check_nonnegative(time_s, "time_s")
        rho1 = _check_array(self.rho1, "rho1", (m,), np.float64)
        rho2 = _check_array(self.rho2, "rho2", (m,), np.float64)
        _check_nonnegative(rho1, "rho1")
        _check_nonnegative(rho2, "rho2")
        u_max = _check_float_scalar(self.u_max, "u_max", positive=True)
        v_max = _check_float_scalar(self.v_max, "v_max", positive=True)
        policy = np.asarray(self.policy)
        if policy.shape != () or policy.dtype.kind != "U" or not str(policy):
            raise ValueError(f"policy must be a non-empty str (shape ()), got {self.policy!r}")
        for name, arr in (
            ("p1", p1), ("p2", p2), ("u1", u1), ("u2", u2), ("separated", separated),
            ("time_s", time_s), ("rho1", rho1), ("rho2", rho2),
        ):  # fmt: skip
            object.__setattr__(self, name, arr)
        object.__setattr__(self, "u_max", u_max)
        object.__setattr__(self, "v_max", v_max)
        object.__setattr__(self, "policy", str(policy))

    @property
    def n_cases(self) -> int:
        """Number of cases M."""
        return int(self.p1.shape[0])

    @property
    def separation_rate(self) -> float:
        """Fraction of cases the project reports as separated."""
        return float(np.mean(self.separated))


def save_results(path, results: ResultSet) -> Path:
    """Write ``results`` to ``path`` atomically with exactly the spec's keys and dtypes."""
    arrays = {
        "p1": results.p1,
        "p2": results.p2,
        "u1": results.u1,
        "u2": results.u2,
        "separated": results.separated,
        "time_s": results.time_s,
        "rho1": results.rho1,
        "rho2": results.rho2,
        "u_max": np.float64(results.u_max),
        "v_max": np.float64(results.v_max),
        "policy": np.array(results.policy),
    }
    return atomic_savez(path, arrays)


def load_results(path) -> ResultSet:
    """Read and validate a result file; ``ValueError`` names the bad key and value."""
    with open_npz(path) as data:
        arrays = {key: read_key(data, key, path) for key in RESULT_KEYS}
    return ResultSet(**arrays)
