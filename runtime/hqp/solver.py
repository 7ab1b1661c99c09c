"""The hierarchy solver a controller ticks: one QP when the stack's shape and this tick's rows allow
it, the cascade otherwise, and a second cascade on the backup backend when the first one's
backend fails.

One QP: the last level holds only equalities, every soft level above it only inequalities, and
they can all be met — then they (and the hard levels) are constraints of the last level's
least-squares QP, solved screened on large problems (:mod:`.screened`) and in least-distance form
when the compiled stack gives the factor of its objective. When that QP is infeasible (a soft
level above the last cannot be met) the cascade (:mod:`.cascade`) gives the least-violation
compromise.
"""
from __future__ import annotations

import time
from typing import NamedTuple

import numpy as np

from lexstack.compiler.tick_problem import TickProblem
from lexstack.runtime.hqp.available import make_backend
from lexstack.runtime.hqp.backends import QPBackend, QPError, WarmStart
from lexstack.runtime.hqp.cascade import Cascade
from lexstack.runtime.hqp.predictor import RelaxedPredictor
from lexstack.runtime.hqp.relaxed import LeastViolation, relax
from lexstack.runtime.hqp.result import FailureReason, HQPResult, HQPStatus, status_of
from lexstack.runtime.hqp.rows import LevelProblem, bounding, prune, violation
from lexstack.runtime.hqp.screened import SCREEN_MIN_ROWS, SCREEN_MIN_VARIABLES, ScreenedQP, solve_one


#: the unscreened one QP keeps the rows that bound nothing up to this many rows: DAQP reads them as no
#: bound, and on the UR5's 52 rows (40 of them a skin ring's rows, seeing nothing) 40 such rows cost it
#: 0.4 µs against 3.7 µs to select the others out
BOUNDING_MIN_ROWS = 64


class _OneQPShape(NamedTuple):
    """What the one-QP path decides once per structure of levels (:meth:`HQPSolver._shape`)."""

    key: tuple                      # the problem's structure
    shape_ok: bool
    screen: bool
    damping: np.ndarray
    relaxed_path: bool              # see HQPSolver._relaxed_path
    direct: bool                    # see HQPSolver._direct_qp
    definite: object                # the direct problem's QPBackend.definite_solver, else None


class HQPSolver:
    """The hierarchy's solution a tick (module docstring). ``backup``: the backend a second cascade
    runs on when the main backend fails (counted in :attr:`backup_solves`), None for none."""

    def __init__(self, backend: str | QPBackend = "daqp", damping: float = 1e-8, optimistic: bool = True,
                 backup: str | None = "clarabel", screening: bool = True):
        main = make_backend(backend) if isinstance(backend, str) else backend
        self.damping = damping
        self.optimistic = optimistic
        #: solve the one-QP path with the previous tick's active rows first (:mod:`.screened`)
        self.screening = screening
        self.cascade = Cascade(main, damping, optimistic)
        self.backup_cascade = (Cascade(make_backend(backup), damping, optimistic)
                               if backup is not None and backup != main.name else None)
        self.screened = ScreenedQP()
        self.least_violation = LeastViolation()
        #: which QP a tick tries first, the one QP or the least violation (:mod:`.predictor`)
        self.predictor = RelaxedPredictor()
        self._proved_infeasible = False            # the last one-QP attempt ended in the backend's "infeasible"
        self._one_qp_infeasible = False            # this tick's one QP, with its own bounds, was proved infeasible
        self.backup_solves = 0       # solves the main backend failed and the backup cascade solved
        self.cascade_ticks = 0       # solves that went through the cascade
        self._shape_memo: _OneQPShape | None = None

    @property
    def backend(self) -> QPBackend:
        """The main backend (the one QP and the first cascade)."""
        return self.cascade.backend

    @backend.setter
    def backend(self, backend: QPBackend) -> None:
        self.cascade = Cascade(backend, self.damping, self.optimistic)
        self.forget()

    @property
    def backup(self) -> QPBackend | None:
        return None if self.backup_cascade is None else self.backup_cascade.backend

    @backup.setter
    def backup(self, backend: QPBackend | None) -> None:
        self.backup_cascade = None if backend is None else Cascade(backend, self.damping, self.optimistic)

    @property
    def name(self) -> str:
        return self.backend.name

    def forget(self) -> None:
        """Drop everything kept from earlier ticks (the screened QP's active rows, warm start and
        held rows, the one-QP shape): the next solve starts cold. After a backend raised, its
        kept state may be what made it raise."""
        self.screened.forget()
        self.least_violation.forget()
        self.predictor.forget()
        self._shape_memo = None

    def solve(self, problem: TickProblem) -> HQPResult:
        """The hierarchy's solution of one tick's ``problem`` (a compiled stack's evaluator's
        :attr:`~lexstack.compiler.stack.RowsEvaluator.problem`, or :meth:`TickProblem.of_levels`).
        The one-QP path reads the rows above the last level from its stacked rows without copying,
        and the last level's objective from its normal equations; in least-distance form u = R x
        when its factor is of this solver's :attr:`damping` and usable this tick."""
        t0 = time.perf_counter()
        solves = 0              # QPs so far: the one-QP attempt's count too when the cascade follows
        levels, n = problem.levels, problem.n
        self._one_qp_infeasible = False
        if self.optimistic:
            memo = self._shape(problem)
            if memo.direct:
                fast, solves = self._direct_qp(problem, memo, t0), 1
            elif memo.relaxed_path:
                fast, solves = self._fast(problem, t0, memo)
            else:
                # the one QP alone: a relaxed tick of this problem is the cascade's (_relaxed_path)
                fast, solves = self._single_qp(problem, t0, once=True, memo=memo)
            if fast is not None:
                return fast
        pruned = [prune(lv) for lv in levels]
        self.cascade_ticks += 1
        try:
            # the cascade's optimistic first QP at the last level is the one QP itself: not tried again
            # when this tick proved that infeasible
            x, stall, msg = self.cascade.solve(pruned, n, trial=not self._one_qp_infeasible)
            solves += self.cascade.solves
        except QPError as exc:
            solves += self.cascade.solves
            if self.backup_cascade is None:
                return self._failed(t0, solves, str(exc), FailureReason.QP_ERROR)
            # the whole cascade again on the backup backend (a QP failure is rare: cycling or
            # iteration limits of the active set); counted so a run reports it
            try:
                x, stall, msg = self.backup_cascade.solve(pruned, n, trial=not self._one_qp_infeasible)
            except QPError as exc2:
                return self._failed(t0, solves + self.backup_cascade.solves,
                                    f"{exc}; backup {self.backup.name}: {exc2}", FailureReason.QP_ERROR)
            solves += self.backup_cascade.solves
            self.backup_solves += 1
            msg = f"{self.backend.name} failed ({exc}); solved with {self.backup.name}"
        if x is None:
            return self._failed(t0, solves, msg, FailureReason.HARD_INFEASIBLE)
        rows = [violation(lv, x) for lv in levels]
        viols = [float(w @ w) for w in rows]
        return HQPResult(x, status_of(levels, viols, bool(stall)), viols, solves, time.perf_counter() - t0, msg,
                         bool(stall), row_violations=rows)

    def solve_levels(self, levels: list[LevelProblem], n: int) -> HQPResult:
        """:meth:`solve` of rows no compiled stack evaluated (``levels``: their rows, ``n``: the
        decision variables), through :meth:`TickProblem.of_levels`."""
        return self.solve(TickProblem.of_levels(levels, n))

    def _fast(self, problem: TickProblem, t0: float, memo: _OneQPShape) -> tuple[HQPResult | None, int]:
        """The one QP, or the relaxed tick's two (:mod:`.relaxed`) when it is infeasible; (None, the QPs
        tried) when the cascade must decide. The least violation comes first when the predictor
        (:mod:`.predictor`) expects the tick to relax: proving the one QP infeasible costs more than
        the least-violation QP, and when that finds every level met the one QP follows as on any
        tick — the same QP either way. Only for problems whose relaxed tick takes that path
        (``memo``: the problem's :meth:`_shape`)."""
        predictor = self.predictor
        if predictor.predicts(problem):
            fast, solves = self._relaxed_qp(problem, t0, proven=False, attempted=False)
            attempted = False
        else:
            fast, solves = self._single_qp(problem, t0, once=True, memo=memo)
            attempted = solves > 0
            if fast is None and solves:
                # the one QP was tried and is infeasible (or its warm start ended nowhere, which on
                # Talos is how a relaxed tick shows: proving it costs DAQP ~2 ms): the least-violation
                # QP tells
                fast, more = self._relaxed_qp(problem, t0, proven=self._proved_infeasible, attempted=True)
                solves += more
                if fast is not None:
                    fast.qp_solves = solves         # the attempt's QPs too
        predictor.learn(problem, None if fast is None else fast.x,
                        fast is not None and fast.status is HQPStatus.RELAXED, attempted)
        return fast, solves

    def _relaxed_path(self, problem: TickProblem) -> bool:
        """Whether a relaxed tick of this problem takes the least-violation QP (:meth:`_relaxed_qp`):
        the one QP's shape, above the size the cascade's backend solves exactly."""
        return self._shape(problem).relaxed_path

    def _relaxed_qp(self, problem: TickProblem, t0: float, proven: bool,
                    attempted: bool) -> tuple[HQPResult | None, int]:
        """The relaxed tick in two QPs (:mod:`.relaxed`): the least violation of the level that cannot
        be met, then the one QP with it frozen there (with H: in least-distance form the frozen rows'
        thin band reads as infeasible); the one QP as it is when every level is met, or when the
        verdict "not met" is uncertain and the one QP was not ``proven`` infeasible this tick — it then
        decides; (None, its QPs) when the cascade must decide. ``attempted``: the one QP's warm-started
        attempt was made this tick and ended without an answer (it is not made again)."""
        if not self._relaxed_path(problem):
            # small problems: the cascade is exact there, in n variables — the least violation's QP has
            # one more per row of the relaxed level (a UR5 with 320 skin cells: 0.6 s a tick)
            return None, 0
        levels = problem.levels
        frozen = relax(self.backend, self.least_violation, levels, problem.above)
        solves = self.least_violation.solves
        if frozen is None:
            return None, solves
        if not frozen[2] or (self.least_violation.uncertain and not proven):
            # every level met, or an uncertain "not met": one warm-started attempt at the one QP as on
            # any tick (once), unless this tick made it already — a second from where the first gave
            # up ended without an answer again on 12 of 14 such ticks of a noisy replay (0.2-1.2 ms
            # each). Proving it infeasible from that start costs DAQP 2-6 ms on Talos (a level met
            # only within MET: 3.8 ms, the worst tick of a noisy robust replay).
            result = None
            if not attempted:
                result, more = self._single_qp(problem, t0, once=True)
                solves += more
            if result is None and not frozen[2] and not self._proved_infeasible:
                # every level met and the attempt gave up: the one QP with H from the rows the least-
                # violation QP held active; infeasible there, the level is met only within MET and
                # the frozen QP below ends the tick (status OK)
                result, more = self._single_qp(problem, t0, least_distance=False, guess=frozen[3])
                solves += more
            if result is not None:
                result.qp_solves = solves
                return result, solves
            # an uncertain level whose attempt gave up stays frozen at the violation found (no less
            # than the least; the least-violation QP's x meets the frozen rows)
            if frozen[2] and not self._proved_infeasible:
                self.least_violation.unsettled += 1
        result, more = self._single_qp(problem, t0, bounds=frozen[:2], least_distance=False, guess=frozen[3])
        solves += more
        if result is None:
            return None, solves
        rows = [violation(lv, result.x) for lv in levels]
        viols = [float(w.dot(w)) for w in rows]
        status = status_of(levels, viols, False)
        return HQPResult(result.x, status, viols, solves, time.perf_counter() - t0, row_violations=rows), solves

    @staticmethod
    def _failed(t0: float, solves: int, message: str, reason: FailureReason) -> HQPResult:
        return HQPResult(None, HQPStatus.FAILED, [], solves, time.perf_counter() - t0, message, reason=reason)

    def _shape(self, problem: TickProblem) -> _OneQPShape:
        """Whether the one-QP path applies, whether it is screened, and the damping ε I: they depend
        only on the problem's structure, so they are decided once per :attr:`TickProblem.structure`."""
        memo = self._shape_memo
        if memo is not None and memo.key == problem.structure:
            return memo
        levels, n = problem.levels, problem.n
        above = levels[:-1]
        last = levels[-1] if levels else None
        shape_ok = last is not None and not (last.hard or not last.eq.all()
                                             or any(not lv.hard and lv.eq.any() for lv in above))
        r = problem.above[0].shape[0]
        screen = self.screening and n >= SCREEN_MIN_VARIABLES and r >= SCREEN_MIN_ROWS
        relaxed_path = shape_ok and not self.cascade.backend.exact_semidefinite(n)
        direct = (shape_ok and not screen and not relaxed_path and r <= BOUNDING_MIN_ROWS
                  and problem.normal is not None and problem.factor is None)
        memo = self._shape_memo = _OneQPShape(
            problem.structure, shape_ok, screen, damping=np.diag(np.full(n, self.damping)), relaxed_path=relaxed_path,
            direct=direct, definite=self.cascade.backend.definite_solver(problem.above[3]) if direct else None)
        return memo

    def _direct_qp(self, problem: TickProblem, memo: _OneQPShape, t0: float) -> HQPResult | None:
        """:meth:`_single_qp` of a problem whose shape is ``direct`` (the UR5's): its one QP as it is
        (no screening, no rows dropped, H = LᵀL + ε I from the normal equations), in one call — a small
        problem's tick is mostly such calls. None when it is infeasible (then proved so) or the backend
        failed: the cascade decides."""
        A, lb, ub, _ = problem.above
        self._proved_infeasible = False
        H = problem.damped_normal(self.damping, memo.damping)
        try:
            x, ok = memo.definite(H, np.negative(problem.normal[1]), A, lb, ub)
        except QPError:
            return None
        if not ok:
            self._proved_infeasible = self._one_qp_infeasible = True
            return None
        return _met(problem, x, 1, t0)

    def _single_qp(self, problem: TickProblem, t0: float, bounds=None, once: bool = False,
                   least_distance: bool = True, guess: np.ndarray | None = None,
                   memo: _OneQPShape | None = None) -> tuple[HQPResult | None, int]:
        """The common case in one QP (module docstring), and the QPs it took (0: the stack has another
        shape). The result is None when that QP is infeasible or not tried. ``bounds``: (lb, ub) of the
        rows above the last level in place of theirs (the relaxed tick's frozen levels). ``once``: a
        warm start that ends nowhere gives None at once (the least-violation QP then tells).
        ``least_distance`` False: the objective's H, not its factor. ``guess``: the multipliers (one
        per row above the last level) to start from instead of the last solve's. ``memo``: this
        problem's :meth:`_shape`, when the caller has it."""
        if memo is None:
            memo = self._shape(problem)
        if not memo.shape_ok:
            return None, 0
        A, lb, ub, eq = problem.above
        if bounds is not None:
            lb, ub = bounds
        # rows that bound nothing (both bounds infinite): the screened QP leaves them out by their
        # age, the unscreened one drops them when it has more than BOUNDING_MIN_ROWS (rows.bounding:
        # a backend's setup grows with its rows; below that, dropping costs more than it saves)
        factor = problem.factor_for(self.damping) if least_distance else None
        H, f, factor = self._objective(problem, memo.damping, factor)
        screened = memo.screen
        self._proved_infeasible = False
        try:
            if screened:
                x = self.screened.solve(self.backend, H, f, A, lb, ub, eq, factor, once, problem.structure, guess)
            else:
                if A.shape[0] > BOUNDING_MIN_ROWS:
                    *kept, guessed = bounding(A, lb, ub, eq, guess)
                else:
                    kept, guessed = (A, lb, ub, eq), guess
                start = None if guessed is None else WarmStart(None, guessed)
                x = solve_one(self.backend, H, f, *kept, factor=factor, start=start)
            # infeasible by the backend's verdict, not a warm start given up on
            self._proved_infeasible = x is None and not (screened and self.screened.gave_up)
            if bounds is None and self._proved_infeasible:
                self._one_qp_infeasible = True
        except QPError:
            # what the screened QP kept (its rows, its warm start) may be what failed: the next
            # QP of this tick or the next tick starts cold
            self.screened.forget()
            x = None
        solves = self.screened.solves if screened else 1
        if x is None:
            return None, solves
        return _met(problem, x, solves, t0), solves

    def _objective(self, problem: TickProblem, damping, factor):
        """(H, f, factor) of the last level's least squares ½‖L x − b‖² + ½ε‖x‖² (``damping``: ε I):
        in least-distance form (H None, f = −R⁻ᵀLᵀb) when the factor is given and the backend gains
        from it, else H = LᵀL + ε I from the problem's normal equations when it has them
        (:meth:`TickProblem.damped_normal`), else from L."""
        normal = problem.normal
        if normal is not None and factor is not None and self.backend.least_distance:
            if problem.factor_linear is not None:
                return None, problem.factor_linear, factor
            f = normal[1].dot(factor)
            np.negative(f, out=f)
            return None, f, factor
        if normal is not None:
            return problem.damped_normal(self.damping, damping), np.negative(normal[1]), None
        # ndarray.dot rather than @: the same product, with less call overhead on small matrices
        L, b = problem.levels[-1].A, problem.levels[-1].lb
        H = L.T.dot(L)
        H += damping
        f = b.dot(L)
        np.negative(f, out=f)
        return H, f, None


def _met(problem: TickProblem, x: np.ndarray, solves: int, t0: float) -> HQPResult:
    """The one QP's answer x as a result: every level above the last met, the last's ‖L x − b‖²."""
    last = problem.levels[-1]
    w = last.A.dot(x)
    w -= last.lb
    return HQPResult(x, HQPStatus.OK, [0.0] * (len(problem.levels) - 1) + [float(w.dot(w))], solves,
                     time.perf_counter() - t0)
