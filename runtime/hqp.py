"""Strict hierarchical QP (lexicographic least violation), solved as a cascade of QPs.

Semantics (docs/runtime.md, "Hierarchy semantics and solvers"): level k minimises the squared
violation ‖w_k‖² of its rows lb ≤ A x ≤ ub (w = A x − proj_[lb,ub](A x)) while every
higher level keeps its optimal violation. Every soft level is relaxed with slacks,
so the cascade always has a solution: the hard-constrained optimum when the rows
are feasible, the least-violation compromise when they are not. Hard levels are
never relaxed; if they cannot be met the solve fails (the runtime then applies its
safe command). A damping term ε‖x‖² keeps each QP strictly convex.

Freezing: after level k, its rows are replaced by lb + w*_k ≤ A x ≤ ub + w*_k; the
optimal slack vector w*_k is unique, so this is exactly the set of minimisers.
Equality-only levels are frozen through an orthonormal basis of their row space
(A x = A x*), which stays well posed when rows are linearly dependent.

Shortcut: inequality-only levels above an equality level are first assumed
satisfiable and added as hard constraints; if the next QP is feasible that
assumption was right (their optimal violation is 0) and one QP replaced several.
Otherwise the cascade goes back and solves them one by one.

Screening (that one QP): most inequality rows above the last level — joint, velocity, torque
limits — are far from their bounds. The QP is first solved with the equalities and only the
rows that were active at the previous tick; every row left out is then checked at the solution,
and the violated ones are added and the QP solved again. A relaxation whose optimum meets every
row it left out is optimal for the whole problem, so the answer is the same, from a QP of a few
dozen rows instead of a few hundred (a dense active-set solver's setup grows with rows × n²).

Least-distance form (that one QP, when a compiled stack gives R⁻¹ for its objective's H = RᵀR,
see :mod:`lexstack.compiler.ldp`): with u = R x the objective is ½‖u‖² plus a linear term and a
row a x is (a R⁻¹) u, the same value. A dense active-set solver then has no factorisation of its
own to do (DAQP on the humanoid's screened QP: 42 -> 16 µs); the rows it holds are mapped, its
answer u mapped back, and every row is still checked in x.

Warm start (that screened QP): the backend starts from the working set of the last solve. DAQP
keeps its model while the QP holds the same rows and updates the data in place (on least-distance
problems), else starts from the held rows' last multipliers. On the humanoid the active set
barely moves between ticks: DAQP's iterations go from 10 to 1 a tick on Talos balance, and its
setup is saved. No row ever starts at an infinite bound (DAQP ends anywhere from there: NaN or a
wrong x, with exit flag 1) — a bound that went from finite to infinite starts that QP afresh —
and a started solve that does not end at a finite optimum is solved again from nothing.

Backends (same interface, :class:`QPBackend`): DAQP (dense active set, default) and
Clarabel (interior point, reference).
"""
from __future__ import annotations

import abc
import math
import time
from dataclasses import dataclass
from typing import NamedTuple

import numpy as np

from lexstack.compiler.stack import LevelRows
from lexstack.dsl.errors import LexstackError

INF = 1e30          # solvers' infinity
PROXIMAL_MAX_VARIABLES = 24   # semidefinite QPs up to this size are solved exactly (proximal DAQP)
# DAQP eliminates the equality rows before its active set from this many on: the humanoid's one
# QP (18 dynamics and contact equalities, 62 variables) 165 -> 111 µs CPU per solve, same x to 1e-7
EQ_REDUCTION_MIN_ROWS = 6
FREEZE_TOL = 1e-7   # widening of frozen inequality bounds (absolute, plus relative to the slack)
SCREEN_TOL = 1e-9   # a row left out of a screened QP counts as met within this (absolute + relative)
ACTIVE_TOL = 1e-6   # ... and as active within this of a bound (absolute: which rows it holds next, not what it answers)
# DAQP can report success (exit flag 1) from a point outside a row: 6.8e-5 after 241 active-set
# iterations on a random 40-variable QP of 96 rows. Its answers are checked against this
# (absolute + relative), retried once regularised, and refused (QPError) if still outside
ACCEPT_TOL = 1e-7
SCREEN_HOLD = 200   # a row active at one of this many last solves is in the next screened QP
# screening pays where the solver's setup (∝ rows × n²) outweighs its bookkeeping (~15 µs): the
# humanoid's 62 variables × 190 rows, not an arm's 6 × 14 (or 6 × 326: measured slower there)
SCREEN_MIN_VARIABLES = 32
SCREEN_MIN_ROWS = 64


#: one level for one tick: lb ≤ A x ≤ ub; ``eq`` marks equality rows — the compiled stack's own type
LevelProblem = LevelRows


@dataclass
class HQPResult:
    """Solution of one hierarchy solve.

    status: ``ok`` (the rows of every level above the last are met — the last level is an
    objective and is usually not met exactly), ``relaxed`` (a level above the last could
    not be met: the least-violation compromise), ``failed`` (a hard level cannot be met
    or the QP solver failed; ``x`` is None). ``violations`` lists ‖w_k‖² per level.
    """

    x: np.ndarray | None
    status: str
    violations: list[float]
    qp_solves: int
    solve_time: float
    message: str = ""
    stalled: bool = False
    #: why a solve failed: "hard_infeasible" (hard rows cannot be met) or "qp_error" (backend failure)
    reason: str | None = None


class WarmStart:
    """Where a QP's next solve starts: the multipliers ``duals`` (one per row, DAQP's sign: > 0 at
    the upper bound, < 0 at the lower, 0 inactive; None: no guess) of the rows ``rows`` (the
    caller's index of them, or None) at the last solve. A backend reads ``duals`` as its guess
    and leaves its answer's there."""

    __slots__ = ("rows", "duals")

    def __init__(self, rows: np.ndarray | None = None, duals: np.ndarray | None = None):
        self.rows = rows
        self.duals = duals


def _moved(start: WarmStart | None, rows: np.ndarray, m: int) -> np.ndarray | None:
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

    def solve_ldp(self, f, A, lb, ub, eq, check: bool = True,
                  start: WarmStart | None = None) -> tuple[np.ndarray | None, bool]:
        """The least-distance QP min ½‖u‖² + fᵀu s.t. lb ≤ A u ≤ ub (H = I), as :meth:`solve`.
        A backend whose setup factorises H may skip that here."""
        return self.solve(np.eye(f.shape[0]), f, A, lb, ub, eq, True, check, start)


class DaqpBackend(QPBackend):
    name = "daqp"
    least_distance = True

    # semidefinite H: small problems use DAQP's proximal-point iterations, which converge to an
    # exact minimiser; large ones (the humanoid's: ~100 ms that way) a relative Tikhonov term
    # ρ·tr(H)/n, ~0.3 ms and the same optimum to ~1e-12. Each falls back on the other.
    # attempts: (Tikhonov factor ρ or 0, proximal settings), tried in order
    _PROX = ((0.0, {"eps_prox": 1e-3, "eta_prox": 1e-12}), (0.0, {"eps_prox": 1e-2, "eta_prox": 1e-10}))
    _TIKHONOV = ((1e-9, {}), (1e-7, {}))
    _DEFINITE = ((0.0, {}), (1e-7, {}))
    # settings of every call (never modified: _attempts merges its extras into a new dict)
    _PLAIN = {"primal_tol": 1e-9, "iter_limit": 5000, "eps_prox": 0.0}
    _REDUCING = {**_PLAIN, "eq_reduction": 1}
    _KEEPING = {**_PLAIN, "eq_reduction": -1}

    def __init__(self):
        import daqp
        self._daqp = daqp
        self._structure = None      # (eq, least-distance, sense, settings) of the last read-only eq array seen
        self._eye = np.eye(0)       # the identity H of least-distance problems, of the last size asked
        # (read-only eq marks, A's shape, its infinite bounds, daqp.Model) of the last least-distance
        # problem: see _kept_solve
        self._kept: tuple | None = None

    def _settings(self, eq: np.ndarray, ldp: bool) -> tuple[np.ndarray, dict]:
        """DAQP's sense flags and settings for these equality marks. A compiled stack passes the
        same read-only array every tick, so that case is worked out once. A least-distance problem
        keeps its equalities in the active set: eliminating them first (DAQP's equality reduction)
        costs it more than it saves (Talos, 18 equalities: 23 against 16 µs a solve)."""
        memo = self._structure
        if memo is not None and memo[0] is eq and memo[1] == ldp:
            return memo[2], memo[3]
        sense = eq.astype(np.intc)
        sense *= 5                               # DAQP: 5 marks an equality row
        if ldp:
            settings = self._KEEPING
        else:
            settings = self._REDUCING if np.count_nonzero(eq) >= EQ_REDUCTION_MIN_ROWS else self._PLAIN
        if not eq.flags.writeable:
            self._structure = (eq, ldp, sense, settings)
        return sense, settings

    def solve_ldp(self, f, A, lb, ub, eq, check=True, start=None):
        # H = I: DAQP sees a diagonal H and skips its Cholesky factorisation
        n = f.shape[0]
        if self._eye.shape[0] != n:
            self._eye = np.eye(n)
        if start is not None and not eq.flags.writeable:
            # the fast path of a tick: the kept model (see _kept_solve)
            x, flag, lam = self._kept_solve(f, A, lb, ub, eq, start)
            if flag in (1, 2) and (meets_rows(x, A, lb, ub, ACCEPT_TOL) if check else finite(x)):
                start.duals = lam
                return x, True
            # a started solve can end nowhere, "infeasible" included: solved again from nothing
            self._kept = None
            start.duals = None
        return self._solve(self._eye, f, A, lb, ub, eq, True, check, True, start)

    def solve(self, H, f, A, lb, ub, eq, definite=True, check=True, start=None):
        return self._solve(H, f, A, lb, ub, eq, definite, check, False, start)

    def _solve(self, H, f, A, lb, ub, eq, definite, check, ldp, start=None):
        n = H.shape[0]
        if A.shape[0] == 0:
            A = np.zeros((0, n))
        # bounds go in as they are: DAQP reads any bound beyond its infinity (1e30), ±inf included,
        # as no bound (tests/test_hqp.py checks that against clamped bounds)
        sense, settings = self._settings(eq, ldp)
        fc, Ac = np.ascontiguousarray(f), np.ascontiguousarray(A)
        lam = None
        if definite:
            # a start from a working set: the kept model's (least-distance problems on the same
            # rows as the last call), else the rows a guess of the multipliers marks (DAQP's
            # dual_start). The other attempts start from nothing
            guess = start.duals if start is not None else None
            if guess is not None:
                x, _, flag, info = self._daqp.solve(np.ascontiguousarray(H), fc, Ac, ub, lb, sense,
                                                    dual_start=_startable(guess, lb, ub), **settings)
            else:
                x, _, flag, info = self._daqp.solve(np.ascontiguousarray(H), fc, Ac, ub, lb, sense, **settings)
            lam = info["lam"]
            if guess is not None and not (flag in (1, 2) and finite(x)):
                # a started solve can end nowhere, "infeasible" included: solved again from nothing
                x, flag, lam = self._attempts(self._DEFINITE, H, fc, Ac, ub, lb, sense, settings)
            elif flag not in (1, 2, -1):
                x, flag, lam = self._attempts(self._DEFINITE[1:], H, fc, Ac, ub, lb, sense, settings)
        elif n <= PROXIMAL_MAX_VARIABLES:
            x, flag, lam = self._attempts(self._PROX + self._TIKHONOV, H, fc, Ac, ub, lb, sense, settings)
        else:
            x, flag, lam = self._attempts(self._TIKHONOV + self._PROX[:1], H, fc, Ac, ub, lb, sense, settings)
        if flag > 0 and (meets_rows(x, A, lb, ub, ACCEPT_TOL) if check else finite(x)):
            # any success flag (DAQP: > 0; 1 optimal, 2 soft optimal) whose answer meets every row
            _report(start, lam)
            return x, True
        if flag > 0:
            # a "success" outside a row: once more with a small Tikhonov term, then refused
            x, flag, lam = self._attempts(self._DEFINITE[1:] if definite else self._TIKHONOV[1:],
                                          H, fc, Ac, ub, lb, sense, settings)
            if flag > 0 and meets_rows(x, A, lb, ub, ACCEPT_TOL):
                _report(start, lam)
                return x, True
            if flag > 0 and finite(x):
                y = A.dot(x)
                raise QPError(f"DAQP ended {np.maximum(y - ub, lb - y).max():.1e} outside a row with exit flag {flag}")
        _report(start, None)
        if flag == -1:
            return None, False
        raise QPError(f"DAQP exit flag {flag}")

    def _kept_solve(self, f, A, lb, ub, eq, start):
        """A least-distance problem on a daqp.Model kept from one call to the next while its rows
        are the same (the same read-only ``eq`` array, as a screened QP passes while it holds the
        same rows, and the same shape): its data are updated in place and it starts from the last
        solve's working set, which saves DAQP's setup and most of its iterations (Talos balance:
        10 -> 1 a tick). A new structure starts a new model from ``start``'s guess. Returns
        (x, exit flag, multipliers); (None, setup's flag, None) when DAQP refuses the setup.

        No row may start at an infinite bound: DAQP then returns NaN, or on ~1 % of random QPs a
        wrong x, with exit flag 1 (a bound that goes infinite: a skin cell that stops seeing, a
        support polygon with fewer edges). The model's working set held finite bounds at its last
        solve, so the model is kept only while the same bounds are infinite."""
        infinite = (ub >= INF).tobytes() + (lb <= -INF).tobytes()
        kept = self._kept
        fc, Ac = np.ascontiguousarray(f), np.ascontiguousarray(A)
        if kept is not None and kept[0] is eq and kept[1] == A.shape and kept[2] == infinite:
            model = kept[3]
            # DAQP's update ignores an array of another shape: the shape is part of the key above
            model.update(f=fc, A=Ac, bupper=ub, blower=lb)
        else:
            sense, settings = self._settings(eq, True)
            model = self._daqp.Model()
            model.settings = settings
            guess = None if start.duals is None else _startable(start.duals, lb, ub)
            setup_flag, _ = model.setup(self._eye, fc, Ac, ub, lb, sense, dual_start=guess)
            if setup_flag < 0:
                # DAQP refused the problem at setup (e.g. -6: the equalities and the guess's rows are
                # linearly dependent): nothing is kept, and solving the unset model would raise
                self._kept = None
                return None, int(setup_flag), None
            self._kept = (eq, A.shape, infinite, model)
        x, _, flag, info = model.solve()
        return x, flag, info["lam"]

    def _attempts(self, attempts, H, f, A, ub, lb, sense, settings):
        """Try (Tikhonov factor ρ or 0, proximal settings) in order until one ends optimal or
        infeasible; returns the last (x, exit flag, multipliers)."""
        n = H.shape[0]
        for rho, extra in attempts:
            if rho:
                Hk = np.array(H, order="C")
                Hk.flat[::n + 1] += rho * max(1.0, float(np.trace(H)) / max(n, 1))
            else:
                Hk = np.ascontiguousarray(H)
            x, _, flag, info = self._daqp.solve(Hk, f, A, ub, lb, sense, **{**settings, **extra})
            if flag in (1, 2, -1):
                break
        return x, flag, info["lam"]


def _startable(duals: np.ndarray, lb: np.ndarray, ub: np.ndarray) -> np.ndarray:
    """A copy of the guess ``duals`` without the rows it would start at an infinite (or NaN)
    bound: positive names the upper bound, negative the lower (a NaN guess starts nothing)."""
    guess = np.array(duals, dtype=float)
    guess[(guess > 0) & ~(ub < INF)] = 0.0
    guess[(guess < 0) & ~(lb > -INF)] = 0.0
    return guess


def _report(start: WarmStart | None, lam: np.ndarray | None) -> None:
    """Leave a solve's multipliers in the caller's warm start (None when there are none)."""
    if start is not None:
        start.duals = lam


class ClarabelBackend(QPBackend):
    name = "clarabel"

    def __init__(self):
        import clarabel
        from scipy import sparse
        self._clarabel = clarabel
        self._sparse = sparse

    def solve(self, H, f, A, lb, ub, eq, definite=True, check=True, start=None):
        _report(start, None)           # takes no guess, reports no working set
        cl = self._clarabel
        rows_eq = np.where(eq)[0]
        up = np.where(~eq & (ub < INF))[0]
        lo = np.where(~eq & (lb > -INF))[0]
        blocks = [A[rows_eq], A[up], -A[lo]]
        Acat = np.vstack(blocks) if any(len(b) for b in blocks) else np.zeros((0, H.shape[0]))
        b = np.concatenate([lb[rows_eq], ub[up], -lb[lo]])
        cones = []
        if len(rows_eq):
            cones.append(cl.ZeroConeT(len(rows_eq)))
        if len(up) + len(lo):
            cones.append(cl.NonnegativeConeT(len(up) + len(lo)))
        # squared slacks: an objective gap g leaves slacks of order sqrt(g), so ask for tight
        # tolerances first; if the method stalls there, take its default ones
        last_status = ""
        for tol in (1e-11, 1e-8):
            sol = self._run(H, f, Acat, b, cones, tol)
            status = str(sol.status)
            last_status = status
            if status in ("Solved", "AlmostSolved"):
                return self._polish(H, f, Acat, b, len(rows_eq), np.asarray(sol.x)), True
            if "Infeasible" in status:
                return None, False
        raise QPError(f"Clarabel status {last_status}")

    def _run(self, H, f, A, b, cones, tol):
        sp, cl = self._sparse, self._clarabel
        settings = cl.DefaultSettings()
        settings.verbose = False
        settings.tol_gap_abs = tol
        settings.tol_gap_rel = tol
        settings.tol_feas = tol
        solver = cl.DefaultSolver(sp.csc_matrix(np.triu(H)), np.asarray(f, float), sp.csc_matrix(A), b, cones,
                                  settings)
        return solver.solve()

    @staticmethod
    def _polish(H, f, A, b, n_eq, x):
        """Refine an interior-point solution on its active set (as OSQP does): solve the KKT system
        of the rows that are (nearly) tight exactly; keep it only if it is feasible and no worse."""
        r = b - A @ x                      # ≥ 0 for inequalities, 0 for equalities
        tight = np.abs(r) <= 1e-6 * (1.0 + np.abs(b))
        tight[:n_eq] = True
        At, bt = A[tight], b[tight]
        n, m = H.shape[0], At.shape[0]
        K = np.block([[H, At.T], [At, np.zeros((m, m))]])
        rhs = np.concatenate([-f, bt])
        sol = np.linalg.lstsq(K, rhs, rcond=None)[0]
        xp = sol[:n]
        rp = b - A @ xp
        feasible = np.all(np.abs(rp[:n_eq]) <= 1e-9 * (1 + np.abs(b[:n_eq]))) and np.all(rp[n_eq:] >= -1e-9)
        def obj(z):
            return 0.5 * z @ H @ z + f @ z
        if feasible and obj(xp) <= obj(x) + 1e-9 * (1 + abs(obj(x))):
            return xp
        return x


BACKENDS = {"daqp": DaqpBackend, "clarabel": ClarabelBackend}


def make_backend(name: str) -> QPBackend:
    try:
        return BACKENDS[name]()
    except KeyError:
        raise ValueError(f"unknown solver backend '{name}' (choices: {', '.join(BACKENDS)})") from None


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
    operations tell; only the others are looked at row by row."""
    if not finite(x):
        return False
    if A.shape[0] == 0:
        return True
    y = A.dot(x)
    if np.maximum(y - ub, lb - y).max() <= tol:      # False for NaN; tol ≤ tol·(1 + |y|)
        return True
    return bool(np.isfinite(y).all()) and not outside(y, lb, ub, tol).any()


def violation(level: LevelProblem, x: np.ndarray) -> np.ndarray:
    """Signed per-row violation w = A x − proj_[lb, ub](A x)."""
    y = level.A @ x
    return np.maximum(y - level.ub, 0.0) - np.maximum(level.lb - y, 0.0)


def _excess(y: np.ndarray, lb: np.ndarray, ub: np.ndarray) -> np.ndarray:
    """Per row, how far y lies outside [lb, ub]: positive when violated, else minus its distance to
    the nearer bound."""
    return np.maximum(lb - y, y - ub)


def _is_definite(H: np.ndarray, ratio: float = 1e-10) -> bool:
    """H (symmetric PSD) is numerically positive definite: a Cholesky factor exists with no tiny pivot."""
    try:
        L = np.linalg.cholesky(H)
    except np.linalg.LinAlgError:
        return False
    d = np.abs(np.diag(L))
    return bool(d.size == 0 or d.min() ** 2 > ratio * d.max() ** 2)


def _prune(level: LevelProblem) -> LevelProblem:
    """Drop rows that constrain nothing (both bounds infinite)."""
    keep = (level.lb > -INF) | (level.ub < INF)
    if keep.all():
        return level
    return LevelProblem(level.A[keep], level.lb[keep], level.ub[keep], level.eq[keep], level.hard, level.name)


class _Feasible:
    """The set every remaining level is solved in: x = x0 + Z y (equalities eliminated, Z orthonormal)
    and inequalities lb ≤ A x ≤ ub."""

    def __init__(self, n: int):
        self.n = n
        self.x0 = np.zeros(n)
        self.Z = np.eye(n)
        self.identity = True          # Z = I and x0 = 0: no equality eliminated yet
        self._A: list = []
        self._lb: list = []
        self._ub: list = []

    def copy(self) -> "_Feasible":
        c = _Feasible.__new__(_Feasible)
        c.n, c.x0, c.Z, c.identity = self.n, self.x0, self.Z, self.identity
        c._A, c._lb, c._ub = list(self._A), list(self._lb), list(self._ub)
        return c

    def add_inequalities(self, A, lb, ub) -> None:
        if A.shape[0]:
            self._A.append(A)
            self._lb.append(lb)
            self._ub.append(ub)

    @property
    def A(self):
        return np.vstack(self._A) if self._A else np.zeros((0, self.n))

    @property
    def lb(self):
        return np.concatenate(self._lb) if self._lb else np.zeros(0)

    @property
    def ub(self):
        return np.concatenate(self._ub) if self._ub else np.zeros(0)

    def add_equalities(self, A, b, tol: float = 1e-9) -> bool:
        """Restrict to A x = b; False if that is inconsistent with the current equalities."""
        if A.shape[0] == 0 or self.Z.shape[1] == 0:
            return A.shape[0] == 0 or np.allclose(A @ self.x0, b, atol=1e-7 * (1 + np.abs(b).max()))
        AZ = A @ self.Z
        r = b - A @ self.x0
        k, p = AZ.shape
        if k <= p:
            # full row rank (the usual case): a complete QR of (AZ)ᵀ gives both the least-norm
            # solution and the null space, at a fraction of an SVD's cost
            Q, R = np.linalg.qr(AZ.T, mode="complete")
            d = np.abs(np.diag(R[:k, :k]))
            if d.size and d.min() > tol * max(1.0, d.max()):
                y = Q[:, :k] @ np.linalg.solve(R[:k, :k].T, r)
                self.x0 = self.x0 + self.Z @ y
                self.Z = self.Z @ Q[:, k:]
                self.identity = False
                return True
        U, s, Vt = np.linalg.svd(AZ, full_matrices=True)
        rank = int(np.sum(s > tol * max(1.0, s[0] if s.size else 1.0)))
        y = Vt[:rank].T @ ((U[:, :rank].T @ r) / s[:rank]) if rank else np.zeros(self.Z.shape[1])
        if np.abs(AZ @ y - r).max(initial=0.0) > 1e-7 * (1 + np.abs(b).max(initial=0.0)):
            return False
        self.x0 = self.x0 + self.Z @ y
        self.Z = self.Z @ Vt[rank:].T
        self.identity = False
        return True

    def reduced(self):
        """Inequalities in y: lb − A x0 ≤ (A Z) y ≤ ub − A x0."""
        A, lb, ub = self.A, self.lb, self.ub
        if self.identity:
            return A, lb, ub
        off = A @ self.x0
        return A @ self.Z, lb - off, ub - off


class _OneQPShape(NamedTuple):
    """What :meth:`HQPSolver._single_qp` decides once per structure of levels (see there)."""

    levels: list
    stacked: tuple | None
    shape_ok: bool
    screen: bool
    rows_above: tuple | None        # (A, lb, ub, eq) of the rows above the last level, views of ``stacked``
    damping: np.ndarray


class HQPSolver:
    """Cascade solver over a QP backend (see the module docstring for the algorithm)."""

    def __init__(self, backend: str | QPBackend = "daqp", damping: float = 1e-8, optimistic: bool = True,
                 backup: str | None = "clarabel", screening: bool = True):
        self.backend = make_backend(backend) if isinstance(backend, str) else backend
        self.damping = damping
        self.optimistic = optimistic
        #: solve the one-QP path with the previous tick's active rows first (module docstring)
        self.screening = screening
        self._active: np.ndarray | None = None       # per row above the last level: solves since active
        self._warm: WarmStart | None = None          # the rows the last screened QP held, and their multipliers
        self._held: tuple | None = None     # (mask bytes, row indices, read-only eq marks) of the last screened QP
        self.backup = make_backend(backup) if backup is not None and backup != self.backend.name else None
        self.backup_solves = 0       # QPs the main backend failed on and the backup solved (counted, logged)
        self._shape_memo = None

    @property
    def name(self) -> str:
        return self.backend.name

    def forget(self) -> None:
        """Drop everything kept from earlier ticks (the active rows, the warm start, the held QP's
        rows, the one-QP shape): the next solve starts cold. After a backend raised, its kept
        state may be what made it raise."""
        self._active = None
        self._warm = None
        self._held = None
        self._shape_memo = None


    def solve(self, levels: list[LevelProblem], n: int, stacked=None, normal=None, factor=None,
              factor_linear=None) -> HQPResult:
        """The hierarchy's solution. ``stacked`` — optionally (A, lb, ub, eq) of every level's rows
        one after the other, of which ``levels`` are consecutive row blocks (what a compiled stack
        evaluates to): the one-QP path then reads the rows above the last level without copying.
        ``normal`` — optionally (LᵀL, Lᵀb) of the last level's rows L x = b, already computed
        (a compiled stack's :meth:`~lexstack.compiler.stack.CompiledStack.normal_equations`).
        ``factor`` — optionally, with ``normal``, R⁻¹ (n×n upper triangular) for LᵀL + ε I = RᵀR,
        ε this solver's :attr:`damping` (a compiled stack's evaluator's ``factor``, where its
        ``factor_usable``; :func:`lexstack.compiler.ldp.factor_usable` tests another): the one-QP
        path is then solved in least-distance form u = R x (module docstring); ``factor_linear``
        — optionally its linear term −R⁻ᵀLᵀb, already computed (the evaluator's)."""
        t0 = time.perf_counter()
        self._solves = 0
        if self.optimistic:
            fast = self._single_qp(levels, n, t0, stacked, normal, factor, factor_linear)
            if fast is not None:
                return fast
        try:
            x, status, msg = self._cascade([_prune(lv) for lv in levels], n)
        except QPError as exc:
            if self.backup is None:
                return HQPResult(None, "failed", [], self._solves, time.perf_counter() - t0, str(exc),
                                 reason="qp_error")
            # the whole cascade again on the backup backend (a QP failure is rare: cycling or
            # iteration limits of the active set); counted so a run reports it
            main, self.backend = self.backend, self.backup
            try:
                x, status, msg = self._cascade([_prune(lv) for lv in levels], n)
                self.backup_solves += 1
                msg = f"{main.name} failed ({exc}); solved with {self.backup.name}"
            except QPError as exc2:
                return HQPResult(None, "failed", [], self._solves, time.perf_counter() - t0,
                                 f"{exc}; backup {self.backup.name}: {exc2}", reason="qp_error")
            finally:
                self.backend = main
        if x is None:
            return HQPResult(None, "failed", [], self._solves, time.perf_counter() - t0, msg,
                             reason="hard_infeasible")
        viols = []
        for lv in levels:
            w = violation(lv, x)
            viols.append(float(w @ w))
        stalled = status == "relaxed"
        if not status:
            last = max((i for i, lv in enumerate(levels) if not lv.hard), default=-1)
            above = [v for i, v in enumerate(viols) if i != last]
            status = "ok" if all(v <= 1e-10 for v in above) else "relaxed"
        return HQPResult(x, status, viols, self._solves, time.perf_counter() - t0, msg, stalled)

    def _single_qp(self, levels: list[LevelProblem], n: int, t0: float, stacked=None,
                   normal=None, factor=None, factor_linear=None) -> HQPResult | None:
        """The common case in one QP: the last level holds only equalities, every soft level above
        it only inequalities, and they can all be met — then they (and the hard levels) are
        constraints of the last level's least-squares QP. Returns None (go through the cascade)
        when that QP is infeasible or the stack has another shape."""
        if not levels:
            return None
        last = levels[-1]
        above = levels[:-1]
        # the shape test, the row count above the last level and the views of those rows depend only
        # on the levels' structure: a compiled stack passes the same row views (and the same stacked
        # buffers) every tick, so they are decided once
        memo = self._shape_memo
        if memo is None or memo.levels is not levels or memo.stacked is not stacked:
            shape_ok = not (last.hard or not last.eq.all() or any(not lv.hard and lv.eq.any() for lv in above))
            r = sum(lv.A.shape[0] for lv in above)
            rows_above = tuple(a[:r] for a in stacked) if above and stacked is not None else None
            memo = self._shape_memo = _OneQPShape(
                levels, stacked, shape_ok,
                screen=self.screening and n >= SCREEN_MIN_VARIABLES and r >= SCREEN_MIN_ROWS,
                rows_above=rows_above,
                damping=np.diag(np.full(n, self.damping)))      # ε I, added to the last level's normal matrix
        if not memo.shape_ok:
            return None
        if memo.rows_above is not None:
            A, lb, ub, eq = memo.rows_above
        elif above:
            A = np.vstack([lv.A for lv in above]) if len(above) > 1 else above[0].A
            lb = np.concatenate([lv.lb for lv in above]) if len(above) > 1 else above[0].lb
            ub = np.concatenate([lv.ub for lv in above]) if len(above) > 1 else above[0].ub
            eq = np.concatenate([lv.eq for lv in above]) if len(above) > 1 else above[0].eq
        else:
            A, lb, ub, eq = np.zeros((0, n)), np.zeros(0), np.zeros(0), np.zeros(0, dtype=bool)
        # rows that bound nothing (both bounds infinite) stay: the backends ignore them (DAQP reads
        # a bound beyond its infinity as none, Clarabel's cones skip them)
        L, b = last.A, last.lb
        self._solves = 0
        if normal is not None and factor is not None and self.backend.least_distance:
            # least-distance form: u = R x, so ½xᵀHx + fᵀx = ½‖u‖² + (R⁻ᵀf)ᵀu; _one maps rows and answer
            H = None
            if factor_linear is not None:
                f = factor_linear
            else:
                f = normal[1].dot(factor)
                np.negative(f, out=f)
        elif normal is not None:
            factor = None
            H = np.add(normal[0], memo.damping)
            f = np.negative(normal[1])
        else:
            factor = None
            # ndarray.dot rather than @: the same product, with less call overhead on small matrices
            H = L.T.dot(L)
            H += memo.damping
            f = b.dot(L)
            np.negative(f, out=f)
        try:
            if memo.screen:
                x = self._screened(H, f, A, lb, ub, eq, factor)
            else:
                x = self._one(H, f, A, lb, ub, eq, factor=factor)
        except QPError:
            return None
        if x is None:
            return None
        viols = [0.0] * len(above)
        w = L.dot(x)
        w -= b
        viols.append(float(w.dot(w)))
        return HQPResult(x, "ok", viols, self._solves, time.perf_counter() - t0)

    def _one(self, H, f, A, lb, ub, eq, check: bool = True, factor=None, start=None) -> np.ndarray | None:
        """One QP's x, None if infeasible. With ``factor`` R⁻¹ the QP is in least-distance form
        (H is I and ``f`` is already R⁻ᵀf): its rows are A R⁻¹ u, the same values as A x.
        ``start``: the backend's warm start, as :meth:`QPBackend.solve`."""
        self._solves += 1
        if factor is None:
            x, ok = self.backend.solve(H, f, A, lb, ub, eq, check=check, start=start)
            return x if ok else None
        u, ok = self.backend.solve_ldp(f, A.dot(factor), lb, ub, eq, check=check, start=start)
        return factor.dot(u) if ok else None

    def _screened(self, H, f, A, lb, ub, eq, factor=None) -> np.ndarray | None:
        """The QP's solution from the equalities and the rows active at a recent solve, adding the
        rows it violates until it meets them all (see the module docstring); None if infeasible.
        ``factor`` as in :meth:`_one`. The backend starts from the last solve's working set
        (:class:`WarmStart`). Rows that come and go (a foot corner's friction rows) stay in for
        SCREEN_HOLD solves."""
        m = A.shape[0]
        age = self._active
        if age is None or age.shape != (m,):        # no history: every row, and no guess of the multipliers
            age = self._active = np.full(m, SCREEN_HOLD)
            self._warm = None
            use = np.ones(m, dtype=bool)
        else:
            # rows that bound nothing (both bounds infinite) are never active, so they age out too
            use = age < SCREEN_HOLD
            use |= eq
        while True:
            # the rows this QP holds are checked below, with the ones it leaves out. They rarely change
            # from one tick to the next: then their index array and equality marks are the ones of
            # before (the same read-only array, which a backend may key its setup on: DAQP's flags)
            key = use.tobytes()
            last = self._held
            if last is not None and last[0] == key:
                rows, eq_rows = last[1], last[2]
            else:
                rows = use.nonzero()[0]          # one index array for the four row selections
                eq_rows = eq[rows]
                eq_rows.flags.writeable = False
                self._held = (key, rows, eq_rows)
            sub = (H, f, A.take(rows, axis=0), lb[rows], ub[rows], eq_rows)
            # the warm start: the last solve's, on the same rows (the same index array), else its
            # multipliers put on these rows (zero for the ones it did not hold)
            start = self._warm
            if start is None or start.rows is not rows:
                start = self._warm = WarmStart(rows, _moved(start, rows, m))
            x = self._one(*sub, check=False, factor=factor, start=start)
            if x is None:           # a relaxation is infeasible: so is the whole QP
                self._active = None
                return None
            y = A.dot(x)
            over = _excess(y, lb, ub)
            # an answer no row misses by SCREEN_TOL itself needs no row-by-row look (the usual case:
            # then no row misses it relative to 1 + |A x| either)
            if over.max() <= SCREEN_TOL:
                break
            scale = np.abs(y)
            scale += 1.0
            short = over > SCREEN_TOL * scale            # outside(y, lb, ub, SCREEN_TOL)
            if not short.any():
                break
            if (over[use] > ACCEPT_TOL * scale[use]).any():
                # the backend's answer misses a row it was given: solve again the checked way
                # (DAQP: one regularised retry, then QPError)
                x = self._one(*sub, factor=factor, start=start)
                if x is None:
                    self._active = None
                    return None
                y = A.dot(x)
                over = _excess(y, lb, ub)
                scale = np.abs(y)
                scale += 1.0
                short = over > SCREEN_TOL * scale
            missed = short & ~use
            if not missed.any():
                break
            use = use | missed
        # rows within ACTIVE_TOL of a bound are active now (the equalities too, which are held
        # anyway). Only which rows the next QP holds depends on it, never its answer: a row left
        # out that the answer misses is added and the QP solved again
        now = over >= -ACTIVE_TOL
        age += 1
        age[now] = 0
        return x

    # -- the cascade ---------------------------------------------------------------------
    def _cascade(self, levels: list[LevelProblem], n: int):
        feas = _Feasible(n)
        pending: list[LevelProblem] = []
        x = None
        last_soft = max((i for i, lv in enumerate(levels) if not lv.hard), default=-1)
        for k, level in enumerate(levels):
            if level.hard:
                eq = level.eq
                feas.add_inequalities(level.A[~eq], level.lb[~eq], level.ub[~eq])
                if not feas.add_equalities(level.A[eq], level.lb[eq]):
                    return None, "", f"hard level '{level.name}' is infeasible (inconsistent equalities)"
                continue
            if self.optimistic and k != last_soft and not level.eq.any():
                pending.append(level)
                continue
            trial = feas.copy()
            for p in pending:
                trial.add_inequalities(p.A, p.lb, p.ub)
            is_last = k == last_soft
            sol = self._level(level, trial, is_last)
            if sol is None and pending:
                for p in pending:
                    solp = self._level(p, feas, False)
                    if solp is None:
                        return self._stalled(x, feas, p)
                    self._freeze(feas, p, *solp)
                    x = solp[0]
                pending = []
                sol = self._level(level, feas, is_last)
            elif sol is not None:
                if not is_last:
                    for p in pending:   # their optimal violation is zero: freeze them as met
                        self._freeze(feas, p, sol[0], np.zeros(p.A.shape[0]))
                pending = []
            if sol is None:
                return self._stalled(x, feas, level)
            x = sol[0]
            if not is_last:
                self._freeze(feas, level, *sol)
        if x is None or last_soft < 0:
            x = self._min_norm(feas)
            if x is None:
                return None, "", "hard constraints infeasible"
        return x, "", ""

    def _min_norm(self, feas: _Feasible) -> np.ndarray | None:
        """argmin ½‖x‖² over ``feas``."""
        Ai, li, ui = feas.reduced()
        Z, x0 = feas.Z, feas.x0
        r = Z.shape[1]
        self._solves += 1
        if r == 0:
            A, lb, ub = feas.A, feas.lb, feas.ub
            inside = A.shape[0] == 0 or (np.all(A @ x0 >= lb - 1e-9 * (1 + np.abs(lb)))
                                         and np.all(A @ x0 <= ub + 1e-9 * (1 + np.abs(ub))))
            return x0.copy() if inside else None
        f = Z.T @ x0
        y = -f
        if Ai.shape[0] == 0 or (np.all(Ai @ y >= li - 1e-12) and np.all(Ai @ y <= ui + 1e-12)):
            return x0 + Z @ y
        y, ok = self.backend.solve(np.eye(r), f, Ai, li, ui, np.zeros(Ai.shape[0], bool), definite=True)
        return x0 + Z @ y if ok else None

    def _stalled(self, x, feas: _Feasible, level: LevelProblem):
        """A QP over a set that contains the previous level's solution reported infeasibility.

        That can only be round-off (the set holds x by construction); the previous
        solution is kept — it is optimal for every level above — and the result says so.
        With no previous solution the hard levels are infeasible.
        """
        if x is None:
            return None, "", f"hard constraints infeasible while solving level '{level.name}'"
        return x, "relaxed", f"numerical stall at level '{level.name}': kept the solution of the level above"

    def _level(self, level: LevelProblem, feas: _Feasible, last: bool):
        """Solve one level over ``feas``: returns (x, w) or None if the QP is infeasible.

        Only the last level carries the damping ε‖x‖² (its x is the answer); the others
        need only their optimal slack, which damping would bias, so they are solved
        undamped (semidefinite).
        """
        Ai, li, ui = feas.reduced()
        Z, x0 = feas.Z, feas.x0
        r = Z.shape[1]
        m = level.A.shape[0]
        self._solves += 1
        if r == 0:
            x = x0.copy()
            if Ai.shape[0] and (np.any(feas.A @ x < feas.lb - 1e-6) or np.any(feas.A @ x > feas.ub + 1e-6)):
                return None
            return x, violation(level, x)
        AZ = level.A if feas.identity else level.A @ Z
        eps = self.damping if last else 0.0
        if m == 0 or level.eq.all():
            b = level.lb if feas.identity else level.lb - level.A @ x0
            H = AZ.T @ AZ + eps * np.eye(r)
            f = -AZ.T @ b if feas.identity else -AZ.T @ b + eps * (Z.T @ x0)
            # the unconstrained least-squares point first: exact, and usually inside the inequalities
            if eps > 0:
                y = np.linalg.solve(H, -f)
            else:
                y = np.linalg.lstsq(AZ, b, rcond=None)[0] if m else np.zeros(r)
            if Ai.shape[0] == 0 or (np.all(Ai @ y >= li - 1e-12) and np.all(Ai @ y <= ui + 1e-12)):
                return (y if feas.identity else x0 + Z @ y), None
            if m and np.abs(AZ @ y - b).max() <= 1e-10 * (1 + np.abs(b).max()):
                # the equalities are consistent: if they can be met inside the inequalities the
                # level's optimum is exactly zero — check that first, as hard equalities
                exact = feas.copy()
                if exact.add_equalities(level.A, level.lb):
                    xe = self._min_norm(exact)
                    if xe is not None:
                        return xe, None
            y, ok = self.backend.solve(H, f, Ai, li, ui, np.zeros(Ai.shape[0], bool),
                                       definite=last or _is_definite(H))
            if not ok:
                return None
            x = y if feas.identity else x0 + Z @ y
            return x, None
        # slack form: z = (y, w), min ½‖w‖² + ½ε‖x‖², lb ≤ A x − w ≤ ub
        off = level.A @ x0
        H = np.diag(np.concatenate([np.full(r, eps), np.ones(m)]))
        f = np.concatenate([eps * (Z.T @ x0), np.zeros(m)])
        Az = np.block([[Ai, np.zeros((Ai.shape[0], m))], [AZ, -np.eye(m)]])
        lz = np.concatenate([li, level.lb - off])
        uz = np.concatenate([ui, level.ub - off])
        ez = np.concatenate([np.zeros(Ai.shape[0], bool), level.eq])
        z, ok = self.backend.solve(H, f, Az, lz, uz, ez, definite=last)
        if not ok:
            return None
        x = x0 + Z @ z[:r]
        return x, None

    def _freeze(self, feas: _Feasible, level: LevelProblem, x: np.ndarray, w: np.ndarray | None) -> None:
        """Restrict ``feas`` to the minimisers of ``level`` (its optimal slack ``w``, reached at ``x``)."""
        if level.A.shape[0] == 0:
            return
        if w is None:
            w = violation(level, x)
        eq = level.eq
        if eq.any():
            # equality rows (or the whole row space of an equality level): A x = A x*
            feas.add_equalities(level.A[eq], level.A[eq] @ x)
        ineq = ~eq
        if ineq.any():
            wi = w[ineq]
            tol = FREEZE_TOL * (1.0 + np.abs(wi))
            lb = np.where(level.lb[ineq] > -INF, level.lb[ineq] + wi - tol, -INF)
            ub = np.where(level.ub[ineq] < INF, level.ub[ineq] + wi + tol, INF)
            feas.add_inequalities(level.A[ineq], lb, ub)
