"""One QP, and the same QP screened: solved with its equalities and the rows that were active at a
recent tick, the rows it left out checked at its answer.

Most inequality rows above a stack's last level — joint, velocity, torque limits — are far from
their bounds. The QP is first solved with the equalities and only the rows that were active at
the previous tick; every row left out is then checked at the solution, and the violated ones are
added and the QP solved again. A relaxation whose optimum meets every row it left out is optimal
for the whole problem, so the answer is the same, from a QP of a few dozen rows instead of a few
hundred (a dense active-set solver's setup grows with rows × n²).

Least-distance form: with R⁻¹ (``factor``) for the objective's H = RᵀR and u = R x, the objective
is ½‖u‖² plus a linear term and a row a x is (a R⁻¹) u, the same value; the rows are mapped, the
answer u mapped back, and every row is still checked in x.

The memory (:class:`ScreenedQP`) is keyed on what it remembers, never on object identity: it is
of one problem structure (:attr:`~lexstack.compiler.tick_problem.TickProblem.structure`; another
one starts it afresh), the held rows are known by their mask's bytes, and the warm start carries
both as its key (a backend may keep its setup while the key stays the same).
"""
from __future__ import annotations

import numpy as np

from lexstack.runtime.hqp.backends import QPBackend, WarmStart, moved
from lexstack.runtime.hqp.rows import ACCEPT_TOL, excess
from lexstack.runtime.reductions import any_set, largest

SCREEN_TOL = 1e-9   # a row left out of a screened QP counts as met within this (absolute + relative)
ACTIVE_TOL = 1e-6   # ... and as active within this of a bound (absolute: which rows it holds next, not what it answers)
SCREEN_HOLD = 200   # a row active at one of this many last solves is in the next screened QP
# screening pays where the solver's setup (∝ rows × n²) outweighs its bookkeeping (~15 µs): the
# humanoid's 62 variables × 190 rows, not an arm's 6 × 14 (or 6 × 326: measured slower there)
SCREEN_MIN_VARIABLES = 32
SCREEN_MIN_ROWS = 64


def solve_one(backend: QPBackend, H, f, A, lb, ub, eq, check: bool = True, factor=None,
              start: WarmStart | None = None) -> np.ndarray | None:
    """One QP's x, None if infeasible. With ``factor`` R⁻¹ the QP is in least-distance form (H is
    unused and ``f`` is already R⁻ᵀf): its rows are A R⁻¹ u, the same values as A x. ``start``:
    the backend's warm start, as :meth:`QPBackend.solve`."""
    if factor is None:
        x, ok = backend.solve(H, f, A, lb, ub, eq, check=check, start=start)
        return x if ok else None
    u, ok = backend.solve_ldp(f, A.dot(factor), lb, ub, eq, check=check, start=start)
    return factor.dot(u) if ok else None


class ScreenedQP:
    """The screened QP's memory from one tick to the next, for one problem structure: per row,
    solves since it was last active; the rows the last QP held (their mask's bytes, index array and
    equality marks); and the warm start taken on them."""

    def __init__(self):
        self.structure: tuple | None = None  # the problem structure the memory is of
        self.age: np.ndarray | None = None
        self.warm: WarmStart | None = None
        self.held: tuple | None = None       # (mask bytes, row indices, eq marks)
        self.solves = 0                      # QPs of the last solve
        self.gave_up = False                 # the last solve gave up on its warm start (``once``)

    def forget(self) -> None:
        """The next solve starts cold (all rows, no guess of the multipliers)."""
        self.age = self.warm = self.held = self.structure = None

    def solve(self, backend: QPBackend, H, f, A, lb, ub, eq, factor=None, once: bool = False,
              structure: tuple | None = None, guess: np.ndarray | None = None) -> np.ndarray | None:
        """The QP's solution from the equalities and the rows active at a recent solve, adding the
        rows it violates until it meets them all; None if infeasible. ``factor`` as in
        :func:`solve_one`. Rows that come and go (a foot corner's friction rows) stay in for
        SCREEN_HOLD solves. ``once``: a warm-started solve that does not end at an optimum gives
        None at once (:class:`WarmStart`), the memory kept. ``structure``: what the rows are (the
        tick problem's structure); None names no structure, and nothing is kept for the next solve.
        ``guess``: multipliers of all m rows (DAQP's sign) to start from in place of the last solve's
        (on the rows the screening holds)."""
        self.solves = 0
        self.gave_up = False
        use = self._held_rows(eq, structure, guess)
        while True:
            sub, start = self._sub_problem(use, H, f, A, lb, ub, eq)
            start.once, start.gave_up = once, False
            self.solves += 1
            x = solve_one(backend, *sub, check=False, factor=factor, start=start)
            if x is None and start.gave_up:
                self.gave_up = True
                return None
            if x is None:           # a relaxation is infeasible: so is the whole QP
                self.age = None
                return None
            y, over, short = shortfall(A, x, lb, ub)
            if short is not None and (over[use] > ACCEPT_TOL * (np.abs(y[use]) + 1.0)).any():
                # the backend's answer misses a row it was given: solve again the checked way
                # (DAQP: one regularised retry, then QPError)
                self.solves += 1
                x = solve_one(backend, *sub, factor=factor, start=start)
                if x is None:
                    self.age = None
                    return None
                y, over, short = shortfall(A, x, lb, ub)
            missed = None if short is None else short & ~use
            if missed is None or not any_set(missed):
                break
            use = use | missed
        # rows within ACTIVE_TOL of a bound are active now (the equalities too, which are held
        # anyway). Only which rows the next QP holds depends on it, never its answer: a row left
        # out that the answer misses is added and the QP solved again
        self.age += 1
        self.age[over >= -ACTIVE_TOL] = 0
        return x

    def _held_rows(self, eq: np.ndarray, structure: tuple | None, guess: np.ndarray | None) -> np.ndarray:
        """The rows the first QP of a solve holds (a mask over the ``eq`` marks' m rows): the
        equalities and the rows active at one of the last SCREEN_HOLD solves of this structure (every
        row without that history), and the rows ``guess`` holds active; the warm start set from the
        guess, when given."""
        m = eq.shape[0]
        if structure is None or structure != self.structure:
            self.forget()
            self.structure = structure
        if self.age is None or self.age.shape != (m,):    # no history: every row, and no guess
            self.age = np.full(m, SCREEN_HOLD)
            self.warm = None
            use = np.ones(m, dtype=bool)
        else:
            # rows that bound nothing (both bounds infinite) are never active, so they age out too
            use = self.age < SCREEN_HOLD
            use |= eq
        if guess is not None:
            # the rows the guess holds active are held too, from a working set of the rows the
            # screening's history holds: a guess comes from another QP's answer on these rows (the
            # relaxed tick's least violation), whose active rows that history may not know, and
            # whose other rows are a poorer start (noisy Talos replay: a median 13 -> 82 iterations
            # with them, against one QP a tick instead of up to 7)
            self.warm = WarmStart(np.arange(m), np.where(use, guess, 0.0))
            use = use | (guess != 0.0)
        return use

    def _sub_problem(self, use: np.ndarray, H, f, A, lb, ub, eq):
        """The QP on the rows ``use`` marks, and its warm start. The rows rarely change from one tick
        to the next: then their index array and equality marks are the ones of before, and so is the
        start, whose key (the structure and the mask) lets a backend keep its setup; else the last
        multipliers are put on these rows (zero for the ones it did not hold)."""
        mask = use.tobytes()
        if self.held is not None and self.held[0] == mask:
            rows, eq_rows = self.held[1], self.held[2]
        else:
            rows = use.nonzero()[0]          # one index array for the four row selections
            eq_rows = eq[rows]
            self.held = (mask, rows, eq_rows)
        start = self.warm
        key = None if self.structure is None else (self.structure, mask)
        if start is None or start.key != key or key is None:
            start = self.warm = WarmStart(rows, moved(start, rows, A.shape[0]), key=key)
        return (H, f, A.take(rows, axis=0), lb[rows], ub[rows], eq_rows), start


def shortfall(A, x, lb, ub):
    """(A x, how far each row of it lies outside [lb, ub], the rows that miss it by more than
    SCREEN_TOL·(1 + |A x|)) — the last None when none does (the usual case: an answer no row
    misses by SCREEN_TOL itself needs no row-by-row look)."""
    y = A.dot(x)
    over = excess(y, lb, ub)
    if largest(over) <= SCREEN_TOL:
        return y, over, None
    scale = np.abs(y)
    scale += 1.0
    short = over > SCREEN_TOL * scale
    return y, over, (short if any_set(short) else None)
