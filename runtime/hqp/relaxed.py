"""The relaxed tick in two QPs: the least violation of the level that cannot be met, then the one QP
with that level frozen at it (docs/runtime.md, "The relaxed tick").

When the one QP (:mod:`.solver`) is infeasible, a soft inequality level above the last cannot be
met together with the levels above it. Its least violation comes from one QP in (x, w):

    min ½ c ‖w‖² + ½ δ ‖x‖²   s.t.  the rows of the levels above,  lb ≤ A x − w ≤ ub

centred at 0, as the cascade's terms are: a tick's answer never depends on the ticks before it.
The violation w* of the strict hierarchy is unique. δ/c = 1e-10 is cheap (a few dozen active-set
iterations) and tells a met level (its violation is never less than w*), but otherwise pulls x
toward 0 at the cost of w — the variables are torques and forces of hundreds while w is a
fraction of a millimetre. So a level it finds violated is refined in the variables scaled by that
first answer, x̃ = x / s and w̃ = w / ‖w₁‖∞ (s per variable: |x₁| floored at a tenth of its
largest), where δ/c = 1e-6 is both well conditioned and small: on the 66 relaxed ticks of a noisy
Talos robust replay no worse than the earlier refinement (δ/c = 1e-14 unscaled) on any, 2.5 %
less ‖w‖² at the median, in at most 87 active-set iterations where that one cycled on one tick
in five. The level is then frozen as the cascade freezes it (lb + w* ≤ A x ≤ ub + w*, widened by
FREEZE_TOL) and the one QP solved again with it, started from the rows the least-violation QP held
active, on the sides it held them (the frozen rows where the slack rows pressed): on the same
noisy replay its active-set iterations fell from a median 47 to 16 (p90 126 → 117).

The deepest soft inequality level is tried first, with every level above it as hard rows: when
that QP is feasible those levels are met (their optimal violation is 0). When it is not, the
levels are taken one by one from the top. Any QP of this path that is infeasible or fails sends
the tick to the cascade.
"""
from __future__ import annotations

import numpy as np

from lexstack.runtime.hqp.backends import QPBackend, WarmStart
from lexstack.runtime.hqp.cascade import frozen_bounds
from lexstack.runtime.hqp.rows import LevelProblem, violation
from lexstack.runtime.hqp.screened import ACTIVE_TOL, SCREEN_HOLD, shortfall
from lexstack.runtime.reductions import any_set

#: the least-violation QP's weights: c on the slacks' squares and δ on x's, first at
#: δ/c = 1e-10 (a few dozen active-set iterations; w* to ~3× its least squared norm on Talos), then
#: refined at δ/c = 1e-6 in the variables scaled by the first answer (module docstring), within
#: REFINE_ITERATIONS (else the first answer stays)
FIRST_WEIGHTS = (1e4, 1e-6)
REFINED_WEIGHTS = (1.0, 1e-6)
FIRST_ITERATIONS = 1000
REFINE_ITERATIONS = 200
#: the refinement's scale of a variable is its first value's size, floored at this part of the largest
SCALE_FLOOR = 0.1
#: a level's least violation ‖w*‖² at most this is "met" (as the hierarchy's status reads it)
MET = 1e-10


class LeastViolation:
    """The least-violation QPs of a stack's soft inequality levels (module docstring). Counts the
    solves of the last call, and over its life how many least violations were refined and how many
    kept the first QP's answer (the refinement ran out of iterations: ``uncertain``)."""

    def __init__(self):
        self._duals: dict[int, np.ndarray] = {}     # per level: the first QP's multipliers at its last solve
        self._age: dict[int, np.ndarray] = {}       # per level: per row, solves since it was last active
        self.solves = 0
        self.refined = 0
        self.unrefined = 0
        #: relaxed ticks whose unrefined verdict "not met" neither the one QP's bounded attempt settled
        #: (it gave up) nor its proof: the level froze at the first QP's violation (HQPSolver)
        self.unsettled = 0
        #: the last call's verdict "not met" rests on a least violation that was not refined: the first
        #: QP's damping can report a violation where none is needed (its x is pulled toward 0)
        self.uncertain = False
        #: the multipliers (DAQP's sign) of the rows of the last answer's QP: the rows above its level,
        #: then the level's own (the frozen QP's start: relax)
        self.duals: np.ndarray | None = None

    def forget(self) -> None:
        self._duals.clear()
        self._age.clear()

    def solve(self, backend: QPBackend, rows: tuple, level: LevelProblem, k: int):
        """w* of ``level`` (the k-th) under ``rows`` (A, lb, ub, eq) of the levels above it, met as
        hard rows; None when those rows cannot be met (or the backend failed)."""
        A, lb, ub, eq = rows
        n, m, r = A.shape[1], level.A.shape[0], A.shape[0]
        Az = np.zeros((r + m, n + m))
        Az[:r, :n] = A
        Az[r:, :n] = level.A
        Az[r:, n:] = -np.eye(m)
        lz = np.concatenate([lb, level.lb])
        uz = np.concatenate([ub, level.ub])
        ez = np.concatenate([eq, level.eq])
        last = self._duals.get(k)
        start = WarmStart(None, last if last is not None and last.shape == (r + m,) else None)
        # screened: the level's rows, the equalities and the rows above active at one of the last
        # SCREEN_HOLD solves (every row the first time), rows left out that the answer misses added
        age = self._age.get(k)
        use = np.ones(r + m, bool) if age is None or age.shape != (r + m,) else (age < SCREEN_HOLD) | ez
        use[r:] = True
        z, use, over = self._weighted(backend, FIRST_WEIGHTS, n, Az, lz, uz, ez, FIRST_ITERATIONS, start, use)
        if z is None and start.duals is not None:
            start = WarmStart()          # a start that ends nowhere: once more from nothing, every row
            z, use, over = self._weighted(backend, FIRST_WEIGHTS, n, Az, lz, uz, ez, FIRST_ITERATIONS, start,
                                          np.ones(r + m, bool))
        if z is None:
            self._duals.pop(k, None)
            self._age.pop(k, None)
            return None
        self._duals[k] = start.duals
        age = np.zeros(r + m) if age is None or age.shape != (r + m,) else age + 1
        age[over >= -ACTIVE_TOL] = 0
        self._age[k] = age
        self.duals = start.duals
        w = violation(level, z[:n])
        if float(w @ w) <= MET:        # met: so is the least violation (it is no larger)
            return w
        refining = WarmStart()
        refined, _, _ = self._weighted(backend, REFINED_WEIGHTS, n, Az, lz, uz, ez, REFINE_ITERATIONS, refining,
                                       use, refinement_scale(z[:n], w))
        if refined is not None:
            self.refined += 1
            self.duals = refining.duals
            z = refined
        else:
            self.unrefined += 1
            self.uncertain = True
        return violation(level, z[:n])

    def _weighted(self, backend, weights, n, Az, lz, uz, ez, iterations, start, use, scale=None):
        """min ½ c‖w‖² + ½ δ‖x‖² over the rows, (c, δ) = ``weights``, x the first n of z = (x, w),
        screened: solved on the rows ``use`` marks, every row left out that the answer misses added
        and the QP solved again (an answer that meets the rows left out is the whole QP's; the rule
        of :func:`~.screened.shortfall`). With ``scale`` (shape (n + m,), positive) the QP is posed in
        z̃ = z / scale, the weights applying to z̃. ``start`` holds the multipliers of every row.
        (z or None, the rows used, how far each row lies outside its bounds at z.)"""
        c, delta = weights
        m = Az.shape[1] - n
        H = np.diag(np.concatenate([np.full(n, delta), np.full(m, c)]))
        f = np.zeros(n + m)
        posed = Az if scale is None else Az * scale      # the columns of z̃
        duals = start.duals
        while True:
            rows = np.nonzero(use)[0]
            sub = WarmStart(None, None if duals is None else duals[rows])
            self.solves += 1
            z = backend.solve_bounded(H, f, posed[rows], lz[rows], uz[rows], ez[rows], iterations, sub)
            if z is not None and scale is not None:
                z = z * scale
            if z is None:
                start.duals = None
                return None, use, None
            duals = np.zeros(Az.shape[0])
            if sub.duals is not None:
                duals[rows] = sub.duals
            _, over, short = shortfall(Az, z, lz, uz)
            missed = None if short is None else short & ~use
            if missed is None or not any_set(missed):
                start.duals = duals
                return z, use, over
            use = use | missed


def refinement_scale(x: np.ndarray, w: np.ndarray) -> np.ndarray:
    """The scale (shape (n + m,)) of z = (x, w) the refinement is posed in: per variable |x_i| of the
    first answer floored at SCALE_FLOOR of its largest (1 when x is 0), and the first violation's
    largest |w_i| for every slack (w ≠ 0 here: the level was found violated)."""
    size = np.abs(x)
    floor = SCALE_FLOOR * float(size.max(initial=0.0))
    sx = np.maximum(size, floor if floor > 0.0 else 1.0)
    return np.concatenate([sx, np.full(w.shape[0], float(np.abs(w).max()))])


def relax(solver_backend: QPBackend, least: LeastViolation, levels: list[LevelProblem],
          rows: tuple) -> tuple[np.ndarray, np.ndarray, bool, np.ndarray] | None:
    """The bounds (lb, ub) of ``rows`` — the rows above the last level, the levels' blocks one after
    the other — with every soft level whose least violation was sought frozen at it (a met one within
    MET), whether any could not be met, and a start for the frozen QP: per row the multiplier
    (DAQP's sign) of the last least-violation QP that held it (0 for rows none held); None when
    this path cannot tell (the cascade then takes the tick). The deepest soft level is tried first,
    every level above it as hard rows; when that fails, each from the top."""
    above = levels[:-1]
    starts = np.cumsum([0] + [lv.A.shape[0] for lv in above])
    soft = [k for k, lv in enumerate(above) if not lv.hard]
    if not soft:
        return None
    A, lb, ub, eq = rows
    lb, ub = lb.copy(), ub.copy()
    guess = np.zeros(A.shape[0])
    least.solves = 0
    least.uncertain = False

    def freeze(k: int) -> bool | None:
        s, e = starts[k], starts[k + 1]
        w = least.solve(solver_backend, (A[:s], lb[:s], ub[:s], eq[:s]), above[k], k)
        if w is None:
            return None
        # the level's rows sit at the side of the band they pressed against as slack rows: so does
        # the frozen row (lb + w* ≤ A x ≤ ub + w*), and the rows above keep their sides
        guess[:e] = least.duals if least.duals is not None and least.duals.shape == (e,) else 0.0
        # a met level is frozen at its violation too (within MET): the frozen QP then admits what the
        # least-violation QP's x does, when the one QP as it is cannot settle the tick (HQPSolver)
        lb[s:e], ub[s:e] = frozen_bounds(above[k].lb, above[k].ub, w)
        return float(w @ w) > MET

    relaxed = freeze(soft[-1])
    if relaxed is None:
        relaxed = False
        for k in soft:
            done = freeze(k)
            if done is None:
                return None
            relaxed |= done
    return lb, ub, relaxed, guess
