"""Discrete-time Signal Temporal Logic formulas over multi-UAS position signals.

Formulas are frozen dataclasses that compose like stlpy's: ``a & b``, ``a | b``, ``~a``,
``a.eventually(0, 40)``, ``a.always(0, 40)``. Time intervals are in *steps* of the
signal's sampling time ``dt`` (the mission parser converts seconds to steps). A signal
is a position trajectory ``p_{j,k}`` of agents ``j = 0..U-1`` at steps ``k = 0..N``
[m, ENU]; predicates name the agent they read.

Grammar (the paper's, after Raman et al. 2014)::

    phi := InBox(B, j) | Separated(j, j', delta) | ~phi | phi & phi | phi | phi
         | F_[a,b] phi | G_[a,b] phi

Robustness conventions (see :mod:`l2f_planner.robustness`): distances are inf-norm.
``InBox`` is the signed inf-norm distance of ``p_j`` to the boundary of ``B`` (inside > 0);
``Separated`` is ``(|p_j - p_j'|_inf - delta) / 2``, the signed inf-norm distance of the
*joint* signal ``(p_j, p_j')`` to the set where the pair is closer than ``delta``, so that
Corollary 1 (robustness tube) holds for the joint signal as well.
"""

from __future__ import annotations

import math
from collections.abc import Iterator
from dataclasses import dataclass

import numpy as np


def _finite_triple(value, name: str) -> tuple[float, float, float]:
    try:
        arr = np.asarray(value, dtype=float)
    except (TypeError, ValueError):
        raise ValueError(f"{name} must be 3 numbers, got {value!r}") from None
    if arr.shape != (3,) or not np.all(np.isfinite(arr)):
        raise ValueError(f"{name} must be 3 finite numbers, got {value!r}")
    return (float(arr[0]), float(arr[1]), float(arr[2]))


@dataclass(frozen=True)
class Box:
    """Axis-aligned box ``{p : lo <= p <= hi}`` [m, ENU], non-empty on every axis.

    Attributes
    ----------
    lo, hi : tuple of 3 floats
        Lower and upper corners [m]; ``lo < hi`` strictly on every axis.
    """

    lo: tuple[float, float, float]
    hi: tuple[float, float, float]

    def __post_init__(self) -> None:
        lo = _finite_triple(self.lo, "lo")
        hi = _finite_triple(self.hi, "hi")
        for axis, (a, b) in enumerate(zip(lo, hi)):
            if not a < b:
                raise ValueError(
                    f"hi must exceed lo on every axis (empty or inverted box): "
                    f"axis {axis} has lo={a!r}, hi={b!r}"
                )
        object.__setattr__(self, "lo", lo)
        object.__setattr__(self, "hi", hi)

    @property
    def centre(self) -> np.ndarray:
        """(3,) centre [m]."""
        return 0.5 * (np.asarray(self.lo) + np.asarray(self.hi))

    @property
    def half_widths(self) -> np.ndarray:
        """(3,) half side lengths [m]."""
        return 0.5 * (np.asarray(self.hi) - np.asarray(self.lo))

    def signed_distance(self, p: np.ndarray) -> np.ndarray:
        """Signed inf-norm distance to the boundary, inside > 0 [m]; p is (..., 3).

        ``min_i min(p_i - lo_i, hi_i - p_i)``: inside, the distance to the complement;
        outside, minus the inf-norm distance to the box (the same expression covers both).
        """
        p = np.asarray(p, dtype=float)
        return np.minimum(p - np.asarray(self.lo), np.asarray(self.hi) - p).min(axis=-1)


class Formula:
    """Base class of STL formulas; subclasses are frozen dataclasses."""

    def __and__(self, other: Formula) -> And:
        """Conjunction, flattening nested ``And``."""
        return And(_flat(self, And) + _flat(other, And))

    def __or__(self, other: Formula) -> Or:
        """Disjunction, flattening nested ``Or``."""
        return Or(_flat(self, Or) + _flat(other, Or))

    def __invert__(self) -> Not:
        """Negation."""
        return Not(self)

    def eventually(self, a: int, b: int) -> Eventually:
        """``F_[a,b] self``: holds at some step in ``[t+a, t+b]``."""
        return Eventually(self, a, b)

    def always(self, a: int, b: int) -> Always:
        """``G_[a,b] self``: holds at every step in ``[t+a, t+b]``."""
        return Always(self, a, b)

    @property
    def horizon(self) -> int:
        """``hrz(phi)`` [steps]: how far past ``t`` the formula reads the signal."""
        raise NotImplementedError

    def children(self) -> tuple[Formula, ...]:
        """Direct sub-formulas."""
        return ()


def _flat(f: Formula, cls: type) -> tuple[Formula, ...]:
    if not isinstance(f, Formula):
        raise ValueError(f"operand must be a Formula, got {f!r}")
    return f.args if isinstance(f, cls) else (f,)


def _check_agent(agent, name: str) -> int:
    if isinstance(agent, bool) or not isinstance(agent, int | np.integer) or agent < 0:
        raise ValueError(f"{name} must be an int >= 0, got {agent!r}")
    return int(agent)


@dataclass(frozen=True)
class InBox(Formula):
    """Predicate ``p_agent in box``; robustness = signed inf-norm distance (inside > 0)."""

    box: Box
    agent: int = 0

    def __post_init__(self) -> None:
        if not isinstance(self.box, Box):
            raise ValueError(f"box must be a Box, got {self.box!r}")
        object.__setattr__(self, "agent", _check_agent(self.agent, "agent"))

    @property
    def horizon(self) -> int:
        """0: reads the current step only."""
        return 0


@dataclass(frozen=True)
class Separated(Formula):
    """Predicate ``|p_a - p_b|_inf >= delta``; robustness ``(|p_a - p_b|_inf - delta) / 2``."""

    agent_a: int
    agent_b: int
    delta: float

    def __post_init__(self) -> None:
        a = _check_agent(self.agent_a, "agent_a")
        b = _check_agent(self.agent_b, "agent_b")
        if a == b:
            raise ValueError(f"agent_a and agent_b must differ, got {a} twice")
        if not (math.isfinite(self.delta) and self.delta > 0.0):
            raise ValueError(f"delta must be finite and > 0, got {self.delta!r}")
        object.__setattr__(self, "agent_a", a)
        object.__setattr__(self, "agent_b", b)
        object.__setattr__(self, "delta", float(self.delta))

    @property
    def horizon(self) -> int:
        """0: reads the current step only."""
        return 0


@dataclass(frozen=True)
class Not(Formula):
    """Negation; robustness ``-rho(arg)``."""

    arg: Formula

    def __post_init__(self) -> None:
        if not isinstance(self.arg, Formula):
            raise ValueError(f"arg must be a Formula, got {self.arg!r}")

    @property
    def horizon(self) -> int:
        """Horizon of the argument."""
        return self.arg.horizon

    def children(self) -> tuple[Formula, ...]:
        """The argument."""
        return (self.arg,)


@dataclass(frozen=True)
class _NAry(Formula):
    args: tuple[Formula, ...]

    def __post_init__(self) -> None:
        args = tuple(self.args)
        if not args:
            raise ValueError(f"{type(self).__name__} needs at least one argument, got none")
        for i, a in enumerate(args):
            if not isinstance(a, Formula):
                raise ValueError(f"args[{i}] must be a Formula, got {a!r}")
        object.__setattr__(self, "args", args)

    @property
    def horizon(self) -> int:
        """Largest horizon of the arguments."""
        return max(a.horizon for a in self.args)

    def children(self) -> tuple[Formula, ...]:
        """The arguments."""
        return self.args


@dataclass(frozen=True)
class And(_NAry):
    """Conjunction; robustness ``min`` over the arguments."""


@dataclass(frozen=True)
class Or(_NAry):
    """Disjunction; robustness ``max`` over the arguments."""


@dataclass(frozen=True)
class _Temporal(Formula):
    arg: Formula
    a: int
    b: int

    def __post_init__(self) -> None:
        if not isinstance(self.arg, Formula):
            raise ValueError(f"arg must be a Formula, got {self.arg!r}")
        for name in ("a", "b"):
            v = getattr(self, name)
            if isinstance(v, bool) or not isinstance(v, int | np.integer):
                raise ValueError(f"interval bound {name} must be an int [steps], got {v!r}")
        if self.a < 0:
            raise ValueError(f"interval must not be negative, got [{self.a}, {self.b}]")
        if self.b < self.a:
            raise ValueError(f"interval must not be reversed, got [{self.a}, {self.b}]")
        object.__setattr__(self, "a", int(self.a))
        object.__setattr__(self, "b", int(self.b))

    @property
    def horizon(self) -> int:
        """``b + hrz(arg)``."""
        return self.b + self.arg.horizon

    def children(self) -> tuple[Formula, ...]:
        """The argument."""
        return (self.arg,)


@dataclass(frozen=True)
class Eventually(_Temporal):
    """``F_[a,b] arg``; robustness ``max_{t' in [t+a, t+b]} rho(arg, t')``."""


@dataclass(frozen=True)
class Always(_Temporal):
    """``G_[a,b] arg``; robustness ``min_{t' in [t+a, t+b]} rho(arg, t')``."""


def to_rtamt(formula: Formula) -> str:
    """``formula`` in rtamt's discrete-time STL syntax, variables ``p{agent}_{axis}``.

    rtamt (a test and benchmark dependency) is the reference its robustness is checked
    and timed against; :class:`BoxSlot` has no rtamt form.
    """
    f = formula
    if isinstance(f, InBox):
        v = [f"p{f.agent}_{i}" for i in range(3)]
        terms = [f"({v[i]} >= {f.box.lo[i]!r})" for i in range(3)]
        terms += [f"({v[i]} <= {f.box.hi[i]!r})" for i in range(3)]
        return "(" + " and ".join(terms) + ")"
    if isinstance(f, Separated):
        terms = []
        for i in range(3):
            d = f"(p{f.agent_a}_{i} - p{f.agent_b}_{i})"
            terms.append(f"(0.5*{d} >= {0.5 * f.delta!r})")
            terms.append(f"(-0.5*{d} >= {0.5 * f.delta!r})")
        return "(" + " or ".join(terms) + ")"
    if isinstance(f, Not):
        return f"(not {to_rtamt(f.arg)})"
    if isinstance(f, And | Or):
        joiner = " and " if isinstance(f, And) else " or "
        return "(" + joiner.join(to_rtamt(a) for a in f.args) + ")"
    if isinstance(f, Eventually | Always):
        op = "eventually" if isinstance(f, Eventually) else "always"
        return f"({op}[{f.a}:{f.b}] {to_rtamt(f.arg)})"
    raise ValueError(f"formula node {type(f).__name__} has no rtamt form")


def walk(formula: Formula) -> Iterator[Formula]:
    """Pre-order traversal of every node (sub-formula) of ``formula``."""
    stack = [formula]
    while stack:
        node = stack.pop()
        yield node
        stack.extend(reversed(node.children()))


def agents(formula: Formula) -> frozenset[int]:
    """Agent indices the formula's predicates read."""
    out: set[int] = set()
    for node in walk(formula):
        if isinstance(node, InBox):
            out.add(node.agent)
        elif isinstance(node, Separated):
            out.update((node.agent_a, node.agent_b))
    return frozenset(out)


def relabel(formula: Formula, mapping: dict[int, int]) -> Formula:
    """Copy of ``formula`` with every agent index ``j`` replaced by ``mapping[j]``."""
    if isinstance(formula, InBox):
        return InBox(formula.box, mapping[formula.agent])
    if isinstance(formula, Separated):
        return Separated(mapping[formula.agent_a], mapping[formula.agent_b], formula.delta)
    if isinstance(formula, Not):
        return Not(relabel(formula.arg, mapping))
    if isinstance(formula, _NAry):
        return type(formula)(tuple(relabel(a, mapping) for a in formula.args))
    if isinstance(formula, _Temporal):
        return type(formula)(relabel(formula.arg, mapping), formula.a, formula.b)
    raise ValueError(f"unknown formula node {formula!r}")


@dataclass(frozen=True)
class BoxSlot(Formula):
    """``InBox`` whose box is the optimiser parameter ``slot`` (formula skeletons only)."""

    slot: int
    agent: int = 0

    @property
    def horizon(self) -> int:
        """0: reads the current step only."""
        return 0


def lift_boxes(formula: Formula) -> tuple[Formula, tuple[Box, ...]]:
    """Split a formula into its box-free skeleton and its boxes.

    Every ``InBox`` occurrence (pre-order) becomes ``BoxSlot(i, agent)``; two formulas with
    equal skeletons differ only in their boxes and share one compiled optimiser.

    Returns
    -------
    skeleton : Formula
    boxes : tuple of Box, ``boxes[i]`` is the box of slot ``i``.
    """
    boxes: list[Box] = []

    def lift(f: Formula) -> Formula:
        if isinstance(f, InBox):
            boxes.append(f.box)
            return BoxSlot(len(boxes) - 1, f.agent)
        if isinstance(f, Not):
            return Not(lift(f.arg))
        if isinstance(f, _NAry):
            return type(f)(tuple(lift(a) for a in f.args))
        if isinstance(f, _Temporal):
            return type(f)(lift(f.arg), f.a, f.b)
        return f

    skeleton = lift(formula)
    return skeleton, tuple(boxes)
