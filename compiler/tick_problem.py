"""What one tick hands the hierarchy solver, and where the compiled function puts it.

:class:`OutputLayout` — the compiled flat function returns one output vector: every level's
rows, then optional blocks (the torque map, the last level's normal equations, its inverse
Cholesky factor) and the checks of the evaluated numbers. The layout is computed once, from the
stack's levels and options, as one value: the flat function assembles its blocks in the
layout's order (:meth:`OutputLayout.assemble` refuses a block it does not know or a missing one),
and the compiled stack and its evaluator read their views of the vector from it. A new output is
one more entry in :meth:`OutputLayout.of` and its expression where the flat function is built.

:class:`TickProblem` — one tick's hierarchy as the solver takes it: the levels' rows, the same
rows stacked, the rows above the last level, the last level's objective in the forms the
compiled function gives it (normal equations, least-distance factor), the checks of the
numbers, and a ``structure`` key. A compiled stack's evaluator owns one and refreshes it in place
at every evaluation (its arrays are views of the output vector); a solver keys what it keeps from
tick to tick on ``structure`` — the shape and the equality marks — never on which arrays it is
handed.
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from .ldp import factor_usable

#: the compiled function returns the inverse Cholesky factor of the last level's objective from this
#: many decision variables on (a humanoid's 50: the solver's own factorisation is most of its setup;
#: an arm's 6: nothing to save)
FACTOR_MIN_VARIABLES = 32


def emits_normal_equations(levels) -> bool:
    """Whether the flat function also returns the last level's normal equations (LᵀL, Lᵀb):
    when that level is soft and all equalities L x = b (a least-squares level), which is the
    objective of the solver's one-QP path. ``levels``: objects with ``hard`` and ``eq``."""
    return bool(levels) and not levels[-1].hard and len(levels[-1].eq) > 0 and all(levels[-1].eq)


def emits_factor(levels, n: int, damping: float) -> bool:
    """Whether the flat function also returns R⁻¹ for H = LᵀL + ε I = RᵀR (ε = ``damping``), the
    last level's objective (:mod:`lexstack.compiler.ldp`): with the normal equations, from
    :data:`FACTOR_MIN_VARIABLES` decision variables on, when ε > 0 makes H definite."""
    return emits_normal_equations(levels) and n >= FACTOR_MIN_VARIABLES and damping > 0


@dataclass(frozen=True)
class Block:
    """One block of the output vector: entries ``start:start + size`` hold an array of ``shape``,
    written column-major (``order`` "F") or — for the stacked A, the symmetric LᵀL and the factor,
    which the flat function writes transposed — read row by row (``order`` "C": what DAQP takes
    unchanged, and row blocks of it are contiguous)."""

    name: str
    start: int
    shape: tuple[int, ...]
    order: str = "F"

    @property
    def size(self) -> int:
        return math.prod(self.shape)

    @property
    def stop(self) -> int:
        return self.start + self.size


#: the blocks a layout can hold, in their order in the output vector, and what each is
BLOCK_DOCS = {
    "A": "every level's A stacked (M×n), row by row",
    "lb": "every level's lower bounds (M,)",
    "ub": "every level's upper bounds (M,)",
    "tau_A": "torque mode: A of τ = A x + b (n_act×n), column-major",
    "tau_b": "torque mode: b of τ = A x + b (n_act,)",
    "normal_H": "the last level's LᵀL (n×n)",
    "normal_g": "the last level's Lᵀb (n,)",
    "factor": "R⁻¹ (n×n, upper triangular) for LᵀL + ε I = RᵀR",
    "factor_linear": "the least-distance linear term −R⁻ᵀLᵀb (n,)",
    "checks": "the sum of every matrix entry, the number of NaN bounds, and (with the factor) its check",
}


@dataclass(frozen=True)
class OutputLayout:
    """Where each block of the flat function's output vector lies (module docstring)."""

    n: int
    #: level k's rows are rows ``row_starts[k]:row_starts[k + 1]`` of the stacked A, lb, ub
    row_starts: tuple[int, ...]
    blocks: tuple[Block, ...]

    @classmethod
    def of(cls, levels, n: int, mode: str, n_act: int, damping: float) -> "OutputLayout":
        """The layout of a stack with these ``levels`` (objects with ``eq``, ``hard`` and ``n_rows``
        or ``len(eq)``), ``n`` decision variables, control ``mode``, ``n_act`` actuated joints and
        the last level's ``damping`` ε."""
        starts = [0]
        for lv in levels:
            starts.append(starts[-1] + len(lv.eq))
        M = starts[-1]
        wanted: list[tuple[str, tuple[int, ...], str]] = [("A", (M, n), "C"), ("lb", (M,), "F"), ("ub", (M,), "F")]
        if mode == "torque":
            wanted += [("tau_A", (n_act, n), "F"), ("tau_b", (n_act,), "F")]
        factor = emits_factor(levels, n, damping)
        if emits_normal_equations(levels):
            wanted += [("normal_H", (n, n), "C"), ("normal_g", (n,), "F")]
            if factor:
                wanted += [("factor", (n, n), "C"), ("factor_linear", (n,), "F")]
        wanted.append(("checks", (3 if factor else 2,), "F"))
        blocks, off = [], 0
        for name, shape, order in wanted:
            blocks.append(Block(name, off, shape, order))
            off += math.prod(shape)
        return cls(n, tuple(starts), tuple(blocks))

    @property
    def size(self) -> int:
        """Entries of the output vector."""
        return self.blocks[-1].stop if self.blocks else 0

    @property
    def n_rows(self) -> int:
        return self.row_starts[-1]

    def has(self, name: str) -> bool:
        return any(b.name == name for b in self.blocks)

    def block(self, name: str) -> Block:
        for b in self.blocks:
            if b.name == name:
                return b
        raise KeyError(f"the output layout has no block '{name}' (it has {', '.join(self.names())})")

    def names(self) -> tuple[str, ...]:
        return tuple(b.name for b in self.blocks)

    def view(self, out: np.ndarray, name: str) -> np.ndarray | None:
        """Block ``name`` of the output vector ``out`` as an array of its shape (a view: no copy);
        None when the layout has no such block."""
        if not self.has(name):
            return None
        b = self.block(name)
        flat = out[b.start:b.stop]
        return flat if len(b.shape) == 1 else flat.reshape(b.shape, order=b.order)

    def assemble(self, pieces: dict) -> list:
        """The blocks' expressions (``pieces``: name -> an expression of the block's size, already
        vectorised column-major) in the layout's order; refuses a missing or an unknown block, or
        one of another size, so the vector and its readers cannot disagree."""
        if set(pieces) != set(self.names()):
            raise ValueError(f"the flat function's blocks {sorted(pieces)} are not the layout's {sorted(self.names())}")
        out = []
        for b in self.blocks:
            expr = pieces[b.name]
            if expr.numel() != b.size:
                raise ValueError(f"block '{b.name}' has {expr.numel()} entries, the layout {b.size}")
            out.append(expr)
        return out


class TickProblem:
    """One tick's hierarchy for the solver (module docstring).

    ``levels``: per level its rows (objects with ``A`` (m×n), ``lb``, ``ub``, ``eq``, ``hard``,
    ``name``); ``stacked``: (A (M×n), lb, ub, eq) of which the levels are consecutive row blocks;
    ``normal``: the last level's (LᵀL (n×n), Lᵀb (n,)) or None; ``factor``: R⁻¹ (n×n) for
    LᵀL + ε I = RᵀR with ε = ``factor_damping``, and ``factor_linear`` −R⁻ᵀLᵀb (n,), or None;
    ``checks``: the compiled function's checks (see :meth:`rows_finite`), None when the numbers
    were not evaluated by a compiled function (:meth:`of_levels`); ``normal_fixed``: LᵀL is a
    constant of the compiled function (its entries written once, never by an evaluation: a posture
    level's constant selection rows), so the same every tick."""

    __slots__ = ("levels", "n", "stacked", "above", "normal", "factor", "factor_linear", "factor_damping",
                 "structure", "normal_fixed", "_checks", "_factor_ok", "_damped")

    def __init__(self, levels: list, n: int, stacked: tuple, normal: tuple | None = None,
                 factor: np.ndarray | None = None, factor_linear: np.ndarray | None = None,
                 factor_damping: float | None = None, checks: np.ndarray | None = None,
                 normal_fixed: bool = False):
        self.levels = levels
        self.n = int(n)
        self.stacked = stacked
        r = sum(lv.A.shape[0] for lv in levels[:-1])
        #: (A, lb, ub, eq) of the rows above the last level: views of ``stacked``
        self.above = tuple(a[:r] for a in stacked)
        self.normal = normal
        self.factor = factor
        self.factor_linear = factor_linear
        self.factor_damping = factor_damping
        self._checks = checks
        self._factor_ok = factor is not None and checks is None and factor_usable(factor)
        self.normal_fixed = bool(normal_fixed) and normal is not None
        self._damped: tuple | None = None          # (ε, LᵀL + ε I) when normal_fixed, see damped_normal
        #: what a solver keys its memory on: n, per level its rows, hardness and equality marks,
        #: and which objective forms exist (the marks are fixed when the problem is made)
        self.structure = (self.n, tuple((lv.A.shape[0], bool(lv.hard), np.asarray(lv.eq, bool).tobytes())
                                        for lv in levels),
                          normal is not None, factor is not None, factor_damping)

    @classmethod
    def of_levels(cls, levels: list, n: int, normal: tuple | None = None, factor: np.ndarray | None = None,
                  factor_linear: np.ndarray | None = None, factor_damping: float | None = None) -> "TickProblem":
        """A problem of levels that no compiled stack evaluated (tests, one's own rows): their rows are
        stacked into one copy; the factor, when given, is checked here."""
        if levels:
            stacked = (np.vstack([lv.A for lv in levels]).reshape(-1, n), np.concatenate([lv.lb for lv in levels]),
                       np.concatenate([lv.ub for lv in levels]),
                       np.concatenate([np.asarray(lv.eq, bool) for lv in levels]))
        else:
            stacked = (np.zeros((0, n)), np.zeros(0), np.zeros(0), np.zeros(0, bool))
        return cls(list(levels), n, stacked, normal, factor, factor_linear, factor_damping)

    def rows_finite(self) -> bool:
        """Every A entry (the torque map's and the normal equations' too) is finite, and no bound is
        NaN (bounds may be ±inf): from the checks the compiled function returns with the rows (the
        entries' sum; a sum that overflows counts as not finite), else from the arrays."""
        checks = self._checks
        if checks is None:
            A, lb, ub, _ = self.stacked
            return bool(np.isfinite(A).all() and not np.isnan(lb).any() and not np.isnan(ub).any())
        return math.isfinite(checks[0]) and checks[1] == 0.0

    def factor_usable(self) -> bool:
        """:attr:`factor` exists and passes :func:`~lexstack.compiler.ldp.factor_check` (finite, R's
        pivots no further apart than its tolerance) for the numbers of this tick."""
        if self._checks is None:
            return self._factor_ok
        return self.factor is not None and self._checks[2] == 1.0

    def damped_normal(self, damping: float, diagonal: np.ndarray) -> np.ndarray:
        """H = LᵀL + ``diagonal`` (n×n: the solver's ε I, ε = ``damping``) of the last level's least
        squares. A new array each call; when :attr:`normal_fixed`, the one array of the first call
        with this ε at every call after (the same numbers: LᵀL never changes). Not to be written."""
        if not self.normal_fixed:
            return np.add(self.normal[0], diagonal)
        kept = self._damped
        if kept is None or kept[0] != damping:
            kept = self._damped = (damping, np.add(self.normal[0], diagonal))
        return kept[1]

    def factor_for(self, damping: float) -> np.ndarray | None:
        """The factor when it is of the objective a solver of this ``damping`` minimises and usable
        this tick, else None (the solver then forms H itself)."""
        if self.factor is None or self.factor_damping != damping or not self.factor_usable():
            return None
        return self.factor

