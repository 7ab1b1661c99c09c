"""The rows of one level and what is measured on them: the level type, violations, the
tolerances every part of the solver checks its answers with, and the solvers' infinity."""
from __future__ import annotations

import math

import numpy as np

from lexstack.compiler.stack import LevelRows
from lexstack.runtime.reductions import all_set, largest

INF = 1e30          # solvers' infinity
# DAQP can report success (exit flag 1) from a point outside a row: 6.8e-5 after 241 active-set
# iterations on a random 40-variable QP of 96 rows. Its answers are checked against this
# (absolute + relative), retried once regularised, and refused (QPError) if still outside
ACCEPT_TOL = 1e-7

#: one level for one tick: lb ≤ A x ≤ ub; ``eq`` marks equality rows — the compiled stack's own type
LevelProblem = LevelRows


def outside(y: np.ndarray, lb: np.ndarray, ub: np.ndarray, tol: float) -> np.ndarray:
    """Per row, whether the value y misses [lb, ub] by more than tol·(1 + |y|)."""
    slack = tol * (1.0 + np.abs(y))
    return (y > ub + slack) | (y < lb - slack)


def finite(x: np.ndarray) -> bool:
    """Every entry of the vector x is finite (one dot product; entry by entry only when it overflows)."""
    return math.isfinite(x.dot(x)) or bool(np.isfinite(x).all())


def meets_rows(x: np.ndarray, A: np.ndarray, lb: np.ndarray, ub: np.ndarray, tol: float) -> bool:
    """x is finite and no row of A x misses [lb, ub] by more than tol·(1 + |A x|) (as :func:`outside`).

    Written for the tick: most answers miss no row by more than tol itself, which four array
    operations tell; only the others are looked at row by row. A non-finite x needs no test of its
    own when A has rows: every entry of A x is then NaN or ±inf (a NaN entry of x makes every
    product NaN, an infinite one makes each ±inf, or NaN where A has a zero), and no such row passes."""
    if A.shape[0] == 0:
        return finite(x)
    y = A.dot(x)
    if largest(np.maximum(y - ub, lb - y)) <= tol:      # False for NaN; tol ≤ tol·(1 + |y|)
        return True
    return bool(np.isfinite(y).all()) and not outside(y, lb, ub, tol).any()


def violation(level: LevelProblem, x: np.ndarray) -> np.ndarray:
    """Signed per-row violation w = A x − proj_[lb, ub](A x)."""
    y = level.A @ x
    return np.maximum(y - level.ub, 0.0) - np.maximum(level.lb - y, 0.0)


def excess(y: np.ndarray, lb: np.ndarray, ub: np.ndarray) -> np.ndarray:
    """Per row, how far y lies outside [lb, ub]: positive when violated, else minus its distance to
    the nearer bound."""
    return np.maximum(lb - y, y - ub)


def is_definite(H: np.ndarray, ratio: float = 1e-10) -> bool:
    """H (symmetric PSD) is numerically positive definite: a Cholesky factor exists with no tiny pivot."""
    try:
        L = np.linalg.cholesky(H)
    except np.linalg.LinAlgError:
        return False
    d = np.abs(np.diag(L))
    return bool(d.size == 0 or d.min() ** 2 > ratio * d.max() ** 2)


def bounding(A: np.ndarray, lb: np.ndarray, ub: np.ndarray, eq: np.ndarray,
             per_row: np.ndarray | None = None) -> tuple:
    """(A, lb, ub, eq, per_row) without the rows that bound nothing (both bounds infinite: a skin cell
    that sees nothing), the arrays themselves when every row bounds something; ``per_row`` (one value
    a row, e.g. a warm start's multipliers, or None) is selected with them. A dense solver's setup
    grows with its rows: a 1,000-cell skin with a 5-ray cone per cell has 5,000 damper rows, ~850 of
    them finite."""
    keep = lb > -INF
    keep |= ub < INF
    if all_set(keep):
        return A, lb, ub, eq, per_row
    rows = np.flatnonzero(keep)          # one index array for the selections (faster than the mask)
    return (A.take(rows, axis=0), lb.take(rows), ub.take(rows), eq.take(rows),
            None if per_row is None else per_row.take(rows))


def prune(level: LevelProblem) -> LevelProblem:
    """Drop rows that constrain nothing (both bounds infinite): :func:`bounding` of the level's rows."""
    A, lb, ub, eq, _ = bounding(level.A, level.lb, level.ub, level.eq)
    if A is level.A:
        return level
    return LevelProblem(A, lb, ub, eq, level.hard, level.name)
