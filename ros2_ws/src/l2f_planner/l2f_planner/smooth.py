"""Smooth STL robustness (Pant, Abbas & Mangharam, CCTA 2017): log-sum-exp soft min / max.

With sharpness ``k > 0`` [1/m]::

    softmax_k(x_1..x_m) =  (1/k) log sum_i exp( k x_i)   in [max x,  max x + log(m)/k]
    softmin_k(x_1..x_m) = -(1/k) log sum_i exp(-k x_i)   in [min x - log(m)/k,  min x]

Every min / max of the exact semantics (:mod:`l2f_planner.robustness`), the six face
margins of a box and of a separation cube included, is replaced by its soft version.
Both soft operators are 1-Lipschitz in the inf-norm of their arguments, so the error
against the exact robustness is at most the sum over the formula's levels of
``log(m)/k`` (:func:`smooth_error_bound`); it vanishes as ``k -> inf``. A larger ``k``
tracks the exact robustness more closely but makes the optimiser's landscape stiffer.

One recursion serves two back ends: numpy (vectorised over a batch; used by tests) and
CasADi ``SX`` (the optimiser's objective). Only the steps the evaluation at ``t = 0`` reads
are built.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence

import casadi as ca
import numpy as np
from scipy.special import logsumexp

from l2f_planner.robustness import as_signal, check_signal
from l2f_planner.stl import (
    Always,
    And,
    BoxSlot,
    Eventually,
    Formula,
    InBox,
    Not,
    Or,
    Separated,
)


def _check_sharpness(k: float) -> float:
    if not (math.isfinite(k) and k > 0.0):
        raise ValueError(f"sharpness must be finite and > 0, got {k!r}")
    return float(k)


class _Backend:
    """Soft operators and signal access for one back end."""

    def __init__(self, k: float, coord: Callable, box: Callable, softmax: Callable):
        self.k = k
        self.coord = coord  # (agent, t) -> sequence of 3 scalars (numbers, arrays or SX)
        self.box = box  # node -> (lo, hi), each a sequence of 3 scalars
        self._softmax = softmax  # list of scalars, k -> soft max

    def smax(self, xs: Sequence):
        return xs[0] if len(xs) == 1 else self._softmax(list(xs), self.k)

    def smin(self, xs: Sequence):
        return xs[0] if len(xs) == 1 else -self._softmax([-x for x in xs], self.k)


_MIN_NODES = (And, Always, InBox, BoxSlot)
_MAX_NODES = (Or, Eventually)


def _kind(f: Formula) -> str | None:
    """``"min"`` / ``"max"`` for a node that is one soft min / max of its terms, else None."""
    if isinstance(f, _MIN_NODES):
        return "min"
    if isinstance(f, _MAX_NODES):
        return "max"
    if isinstance(f, Not):
        inner = _kind(f.arg)
        return {"min": "max", "max": "min"}.get(inner)
    return None


def _terms(f: Formula, t: int, be: _Backend, memo: dict, kind: str, sign: float) -> list:
    """Terms of the soft ``kind`` operator of ``sign * f`` at ``t``, nested ones merged.

    ``softmin(softmin(a), b) = softmin(a, b)`` exactly for log-sum-exp (likewise max), so a
    chain of same-kind operators is one log-sum-exp over all their terms: fewer logs and
    exps in the optimiser's objective and its derivatives, the same value. Temporal
    operators nested in one of the same kind are not merged (their windows overlap and the
    merged list would repeat terms); they enter as one term.
    """
    if isinstance(f, Not):
        return _terms(f.arg, t, be, memo, kind, -sign)
    own = _kind(f) if sign > 0 else {"min": "max", "max": "min"}.get(_kind(f))
    if own != kind:
        return [sign * _rob(f, t, be, memo)]
    if isinstance(f, InBox | BoxSlot):
        p = be.coord(f.agent, t)
        lo, hi = be.box(f)
        return [sign * (p[i] - lo[i]) for i in range(3)] + [
            sign * (hi[i] - p[i]) for i in range(3)
        ]
    if isinstance(f, And | Or):
        return [x for a in f.args for x in _terms(a, t, be, memo, kind, sign)]
    out = []  # Eventually / Always
    for s in range(t + f.a, t + f.b + 1):
        if isinstance(f.arg, Eventually | Always) and _kind(f.arg) == _kind(f):
            out.append(sign * _rob(f.arg, s, be, memo))
        else:
            out.extend(_terms(f.arg, s, be, memo, kind, sign))
    return out


def _rob(f: Formula, t: int, be: _Backend, memo: dict):
    key = (id(f), t)
    if key in memo:
        return memo[key]
    kind = _kind(f)
    if kind == "min":
        out = be.smin(_terms(f, t, be, memo, "min", 1.0))
    elif kind == "max":
        out = be.smax(_terms(f, t, be, memo, "max", 1.0))
    elif isinstance(f, Separated):
        pa, pb = be.coord(f.agent_a, t), be.coord(f.agent_b, t)
        z = [pa[i] - pb[i] for i in range(3)]
        out = 0.5 * (be.smax(z + [-zi for zi in z]) - f.delta)
    elif isinstance(f, Not):
        out = -_rob(f.arg, t, be, memo)
    else:
        raise ValueError(f"cannot evaluate formula node {f!r}")
    memo[key] = out
    return out


def _np_softmax(xs: list, k: float) -> np.ndarray:
    return logsumexp(k * np.stack(np.broadcast_arrays(*xs), axis=-1), axis=-1) / k


def smooth_robustness(formula: Formula, positions, sharpness: float) -> float | np.ndarray:
    """Smooth robustness at ``t = 0`` in numpy [m].

    Parameters
    ----------
    formula : Formula
        With ``InBox`` predicates (not skeleton slots).
    positions : (N+1, 3) or (..., U, N+1, 3) array [m]
    sharpness : float
        Log-sum-exp sharpness ``k`` [1/m], > 0.

    Returns
    -------
    float for a single signal, else an array of the batch shape.
    """
    k = _check_sharpness(sharpness)
    p = as_signal(positions)
    check_signal(formula, p, 0)

    def coord(agent: int, t: int):
        q = p[..., agent, t, :]
        return [q[..., 0], q[..., 1], q[..., 2]]

    def box(node):
        if not isinstance(node, InBox):
            raise ValueError(f"numpy smooth robustness needs InBox predicates, got {node!r}")
        return node.box.lo, node.box.hi

    out = _rob(formula, 0, _Backend(k, coord, box, _np_softmax), {})
    out = np.asarray(out, dtype=float)
    return float(out) if out.ndim == 0 else out


def _ca_softmax(xs: list, k: float):
    return ca.logsumexp(k * ca.vertcat(*xs)) / k


def smooth_robustness_casadi(
    formula: Formula, positions: Sequence, boxes: Callable, sharpness: float
) -> ca.SX:
    """Smooth robustness at ``t = 0`` as a CasADi expression.

    Parameters
    ----------
    formula : Formula
        ``InBox`` or ``BoxSlot`` predicates.
    positions : sequence over agents of (N+1, 3) ``ca.SX`` [m]
    boxes : callable
        ``boxes(node) -> (lo, hi)`` for each predicate node, sequences of 3 scalars (floats
        or symbols; a skeleton's ``BoxSlot`` reads its box from the parameter vector).
    sharpness : float
        Log-sum-exp sharpness ``k`` [1/m], > 0.
    """
    k = _check_sharpness(sharpness)

    def coord(agent: int, t: int):
        q = positions[agent]
        return [q[t, 0], q[t, 1], q[t, 2]]

    return _rob(formula, 0, _Backend(k, coord, boxes, _ca_softmax), {})


def smooth_robustness_casadi_shifted(
    formula: Formula, positions: Sequence, boxes: Callable, sharpness: float
) -> tuple[ca.SX, ca.SX, ca.SX]:
    """Smooth robustness with a parameter as the shift of every log-sum-exp.

    ``(1/k) log sum_i exp(k x_i) = c + (1/k) log sum_i exp(k (x_i - c))`` for any ``c``.
    :func:`smooth_robustness_casadi` takes ``c = max_i x_i`` (``casadi.logsumexp``), which
    never overflows, but the ``fmax`` chains in ``c`` make the Hessian about three times
    longer. Here each ``c`` is a symbol that the caller sets, once per start, to the
    maxima at the initial guess (``shift_values``): the value is the same, the derivatives
    are plain exponentials, and the exponents stay within ``k`` times the distance the
    iterate moves from that guess (overflow needs ``k * 700 / k`` = 700 / ``k`` metres,
    70 m at ``k`` = 10).

    Parameters
    ----------
    As :func:`smooth_robustness_casadi`.

    Returns
    -------
    rho : ca.SX
        The smooth robustness, a function of the positions, the boxes and ``shifts``.
    shifts : ca.SX
        (S, 1) symbols, one per log-sum-exp of ``rho`` [m].
    shift_values : ca.SX
        (S, 1) maxima of each log-sum-exp's arguments (stable, ``casadi.logsumexp``
        inside), a function of the positions and boxes only [m].
    """
    k = _check_sharpness(sharpness)

    def coord(agent: int, t: int):
        q = positions[agent]
        return [q[t, 0], q[t, 1], q[t, 2]]

    symbols, maxima = [], []

    def shifted(xs: list, k: float):
        c = ca.SX.sym(f"c{len(symbols)}")
        symbols.append(c)
        return c + ca.log(ca.sum1(ca.exp(k * (ca.vertcat(*xs) - c)))) / k

    def recording(xs: list, k: float):
        x = ca.vertcat(*xs)
        maxima.append(ca.mmax(x))
        return ca.logsumexp(k * x) / k

    rho = _rob(formula, 0, _Backend(k, coord, boxes, shifted), {})
    _rob(formula, 0, _Backend(k, coord, boxes, recording), {})
    if len(maxima) != len(symbols):  # both passes make the same calls in the same order
        raise RuntimeError("shift bookkeeping mismatch")
    return rho, ca.vertcat(*symbols), ca.vertcat(*maxima)


def smooth_error_bound(formula: Formula, sharpness: float) -> float:
    """Upper bound on ``|smooth - exact|`` at ``t = 0`` [m] (sum of ``log(m)/k`` per level)."""
    k = _check_sharpness(sharpness)

    def bound(f: Formula) -> float:
        if isinstance(f, InBox | BoxSlot):
            return math.log(6) / k
        if isinstance(f, Separated):
            return 0.5 * math.log(6) / k
        if isinstance(f, Not):
            return bound(f.arg)
        if isinstance(f, And | Or):
            m = len(f.args)
            return (math.log(m) / k if m > 1 else 0.0) + max(bound(a) for a in f.args)
        if isinstance(f, Eventually | Always):
            m = f.b - f.a + 1
            return (math.log(m) / k if m > 1 else 0.0) + bound(f.arg)
        raise ValueError(f"cannot bound formula node {f!r}")

    return bound(formula)
