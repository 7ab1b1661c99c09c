"""The interface every QP backend has (:class:`QPBackend`), the warm start a backend reads and
leaves (:class:`WarmStart`) and the backends' one error class. The backends: DAQP
(:mod:`.daqp_backend`, dense active set, the default) and Clarabel (:mod:`.clarabel_backend`,
interior point, the reference), chosen by name in :mod:`.available`."""
from __future__ import annotations

import abc

import numpy as np

from lexstack.dsl.errors import LexstackError
from lexstack.runtime.hqp.rows import INF


class WarmStart:
    """Where a QP's next solve starts: the multipliers ``duals`` (one per row, DAQP's sign: > 0 at
    the upper bound, < 0 at the lower, 0 inactive; None: no guess) of the rows ``rows`` (the
    caller's index of them, or None) at the last solve. A backend reads ``duals`` as its guess
    and leaves its answer's there. ``once``: a started solve that does not end at an optimum is not
    solved again from nothing; the backend reports it not feasible and sets ``gave_up`` (for a
    caller that has a cheaper way to tell, e.g. the least-violation QP of a relaxed tick).
    ``key``: what the rows are (None: not said) — two solves whose starts have equal keys are of the
    same rows of the same problem structure, so a backend may keep its setup from one to the next."""

    __slots__ = ("rows", "duals", "once", "gave_up", "key")

    def __init__(self, rows: np.ndarray | None = None, duals: np.ndarray | None = None, once: bool = False,
                 key: tuple | None = None):
        self.rows = rows
        self.duals = duals
        self.once = once
        self.gave_up = False
        self.key = key


def moved(start: WarmStart | None, rows: np.ndarray, m: int) -> np.ndarray | None:
    """The multipliers of ``start`` (a solve over other rows of the same m) put on ``rows``: 0 for
    the rows it did not hold; None without any."""
    if start is None or start.duals is None or start.rows is None:
        return None
    every = np.zeros(m)
    every[start.rows] = start.duals
    return every[rows]


class QPError(LexstackError, RuntimeError):
    """The QP backend reported a failure other than infeasibility."""


class QPBackend(abc.ABC):
    """min ½ xᵀHx + fᵀx  s.t.  lb ≤ A x ≤ ub  (rows with ``eq`` are equalities).

    ``solve`` returns (x, feasible) and raises QPError on any other solver failure.
    """

    name = "base"
    #: whether a QP handed over in least-distance form (:meth:`solve_ldp`) saves this backend work
    #: (a dense active-set method's factorisation of H): only then does the solver form one
    least_distance = False

    @abc.abstractmethod
    def solve(self, H, f, A, lb, ub, eq, definite: bool = True, check: bool = True,
              start: WarmStart | None = None) -> tuple[np.ndarray | None, bool]:
        """Solve one dense QP (see the class docstring); ``definite`` False: H is only semidefinite.
        ``check`` False: the caller checks the answer against the rows itself and calls again with
        ``check`` True when it misses one (a backend that checks nothing may ignore it).
        ``start`` — optionally a :class:`WarmStart` of these rows: its ``duals`` are read as a
        guess of the answer's multipliers, and replaced by the answer's (None from a backend that
        reports none). An active-set backend starts from the rows the guess names, or from its own
        working set of the last call on the same rows (DAQP's least-distance problems). The
        start changes how fast the answer comes, not the answer."""

    def definite_solver(self, eq: np.ndarray):
        """A function ``(H, f, A, lb, ub) -> (x, feasible)``: :meth:`solve` of a positive definite QP
        with these equality marks ``eq`` (kept for the function's life), checked, from no start —
        the one QP a small problem's every tick is, made once per problem structure so a tick
        pays for nothing that structure already decided. H and f: C-contiguous float64. Raises
        QPError as :meth:`solve` does. The base class's calls :meth:`solve`."""
        marks = np.array(eq, dtype=bool)

        def definite(H, f, A, lb, ub):
            return self.solve(H, f, A, lb, ub, marks)
        return definite

    def exact_semidefinite(self, n: int) -> bool:
        """Whether this backend solves a semidefinite QP in ``n`` variables (a cascade level's) to an
        exact minimiser rather than a regularised one. Where it does, a relaxed tick's cascade is the
        hierarchy's own answer, in n variables: the least-violation path, a QP in n + rows variables,
        would only cost more (:meth:`HQPSolver._relaxed_qp`). An interior-point method does."""
        return True

    def solve_ldp(self, f, A, lb, ub, eq, check: bool = True,
                  start: WarmStart | None = None) -> tuple[np.ndarray | None, bool]:
        """The least-distance QP min ½‖u‖² + fᵀu s.t. lb ≤ A u ≤ ub (H = I), as :meth:`solve`.
        A backend whose setup factorises H may skip that here."""
        return self.solve(np.eye(f.shape[0]), f, A, lb, ub, eq, True, check, start)

    def solve_bounded(self, H, f, A, lb, ub, eq, iterations: int,
                      start: WarmStart | None = None) -> np.ndarray | None:
        """One attempt at a positive definite QP within ``iterations`` of an iterative method, with no
        retry: x when it ends at an optimum that meets every row (ACCEPT_TOL), else None — for a
        caller that has its own fallback. ``start`` as in :meth:`solve`. A backend with no such
        bound solves as :meth:`solve` does (a failure there is None too)."""
        try:
            x, ok = self.solve(H, f, A, lb, ub, eq, True, True, start)
        except QPError:
            return None
        return x if ok else None


def startable(duals: np.ndarray, lb: np.ndarray, ub: np.ndarray) -> np.ndarray:
    """A copy of the guess ``duals`` without the rows it would start at an infinite (or NaN)
    bound: positive names the upper bound, negative the lower (a NaN guess starts nothing)."""
    guess = np.array(duals, dtype=float)
    guess[(guess > 0) & ~(ub < INF)] = 0.0
    guess[(guess < 0) & ~(lb > -INF)] = 0.0
    return guess


def report(start: WarmStart | None, lam: np.ndarray | None) -> None:
    """Leave a solve's multipliers in the caller's warm start (None when there are none)."""
    if start is not None:
        start.duals = lam
