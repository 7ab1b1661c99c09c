"""DAQP (dense active set), the default backend.

DAQP keeps its model while a QP holds the same rows and updates the data in place (on
least-distance problems), else starts from the held rows' last multipliers. No row ever starts
at an infinite bound (DAQP ends anywhere from there: NaN or a wrong x, with exit flag 1) — a bound
that went from finite to infinite starts that QP afresh — and a started solve that does not end at
a finite optimum is solved again from nothing. Semidefinite QPs: DAQP's proximal-point iterations
up to PROXIMAL_MAX_VARIABLES, a relative Tikhonov term above."""
from __future__ import annotations

import numpy as np

from lexstack.runtime.hqp.backends import QPBackend, QPError, report, startable
from lexstack.runtime.hqp.rows import ACCEPT_TOL, INF, finite, meets_rows

PROXIMAL_MAX_VARIABLES = 24   # semidefinite QPs up to this size are solved exactly (proximal DAQP)
# DAQP eliminates the equality rows before its active set from this many on: the humanoid's one
# QP (18 dynamics and contact equalities, 62 variables) 165 -> 111 µs CPU per solve, same x to 1e-7
EQ_REDUCTION_MIN_ROWS = 6
#: the active-set iterations a kept DAQP model may take in a single warm-started attempt (WarmStart.once)
ONCE_ITERATIONS = 60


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
    def __init__(self, iter_limit: int = 5000):
        """``iter_limit``: DAQP's active-set iterations a solve may take (then it counts as failed and
        the next attempt, regularised, follows)."""
        import daqp
        # settings of every call (never modified: _attempts merges its extras into a new dict)
        self._plain = {"primal_tol": 1e-9, "iter_limit": int(iter_limit), "eps_prox": 0.0}
        self._reducing = {**self._plain, "eq_reduction": 1}
        self._keeping = {**self._plain, "eq_reduction": -1}
        self._daqp = daqp
        self._structure = None      # (eq marks' bytes, least-distance, sense, settings) of the last marks seen
        self._eye = np.eye(0)       # the identity H of least-distance problems, of the last size asked
        # (the warm start's key, A's shape, its infinite bounds, daqp.Model) of the last least-distance
        # problem: see _kept_solve
        self._kept: tuple | None = None

    def _settings(self, eq: np.ndarray, ldp: bool) -> tuple[np.ndarray, dict]:
        """DAQP's sense flags and settings for these equality marks, worked out once while the marks
        stay the same (keyed on their contents). A least-distance problem
        keeps its equalities in the active set: eliminating them first (DAQP's equality reduction)
        costs it more than it saves (Talos, 18 equalities: 23 against 16 µs a solve)."""
        memo = self._structure
        marks = eq.tobytes()
        if memo is not None and memo[0] == marks and memo[1] == ldp:
            return memo[2], memo[3]
        sense = eq.astype(np.intc)
        sense *= 5                               # DAQP: 5 marks an equality row
        if ldp:
            settings = self._keeping
        else:
            settings = self._reducing if np.count_nonzero(eq) >= EQ_REDUCTION_MIN_ROWS else self._plain
        self._structure = (marks, ldp, sense, settings)
        return sense, settings

    def exact_semidefinite(self, n: int) -> bool:
        # the proximal-point iterations converge to an exact minimiser; above their size, a relative
        # Tikhonov term (see the class's attempts)
        return n <= PROXIMAL_MAX_VARIABLES

    def solve_ldp(self, f, A, lb, ub, eq, check=True, start=None):
        # H = I: DAQP sees a diagonal H and skips its Cholesky factorisation
        n = f.shape[0]
        if self._eye.shape[0] != n:
            self._eye = np.eye(n)
        if start is not None and start.key is not None:
            # the fast path of a tick: the kept model (see _kept_solve)
            x, flag, lam = self._kept_solve(f, A, lb, ub, eq, start)
            if flag in (1, 2) and (meets_rows(x, A, lb, ub, ACCEPT_TOL) if check else finite(x)):
                start.duals = lam
                return x, True
            # a started solve can end nowhere, "infeasible" included: solved again from nothing
            self._kept = None
            start.duals = None
            if start.once:
                start.gave_up = True
                return None, False
        return self._solve(self._eye, f, A, lb, ub, eq, True, check, True, start)

    def solve(self, H, f, A, lb, ub, eq, definite=True, check=True, start=None):
        if definite and A.shape[0] and (start is None or start.duals is None):
            # the common cold solve in one DAQP call and its check; anything else it ends in goes on
            # as _solve's first attempt would
            sense, settings = self._settings(eq, False)
            x, _, flag, info = self._daqp.solve(np.ascontiguousarray(H), np.ascontiguousarray(f),
                                                np.ascontiguousarray(A), ub, lb, sense, **settings)
            if (flag == 1 or flag == 2) and (meets_rows(x, A, lb, ub, ACCEPT_TOL) if check else finite(x)):
                if start is not None:
                    start.duals = info["lam"]
                return x, True
            return self._solve(H, f, A, lb, ub, eq, definite, check, False, start, first=(x, flag, info["lam"]))
        return self._solve(H, f, A, lb, ub, eq, definite, check, False, start)

    def definite_solver(self, eq):
        # solve's cold definite path with the sense flags and settings of these marks decided once
        marks = np.array(eq, dtype=bool)
        sense, settings = self._settings(marks, False)
        daqp_solve = self._daqp.solve

        def definite(H, f, A, lb, ub):
            if not A.shape[0]:
                return self.solve(H, f, A, lb, ub, marks)
            A = np.ascontiguousarray(A)
            x, _, flag, info = daqp_solve(H, f, A, ub, lb, sense, **settings)
            if (flag == 1 or flag == 2) and meets_rows(x, A, lb, ub, ACCEPT_TOL):
                return x, True
            return self._solve(H, f, A, lb, ub, marks, True, True, False, None, first=(x, flag, info["lam"]))
        return definite

    def solve_bounded(self, H, f, A, lb, ub, eq, iterations, start=None):
        sense, settings = self._settings(eq, False)
        guess = start.duals if start is not None else None
        extra = {"dual_start": startable(guess, lb, ub)} if guess is not None else {}
        x, _, flag, info = self._daqp.solve(np.ascontiguousarray(H), np.ascontiguousarray(f), np.ascontiguousarray(A),
                                            ub, lb, sense, **{**settings, "iter_limit": int(iterations)}, **extra)
        if flag in (1, 2) and x.shape == f.shape and meets_rows(x, A, lb, ub, ACCEPT_TOL):
            report(start, info["lam"])
            return x
        report(start, None)
        return None

    def _solve(self, H, f, A, lb, ub, eq, definite, check, ldp, start=None, first=None):
        """``first``: (x, exit flag, multipliers) of the cold definite solve :meth:`solve` made already
        (the attempts that follow it start from its outcome)."""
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
            if first is not None:
                x, flag, lam = first
            elif guess is not None:
                x, _, flag, info = self._daqp.solve(np.ascontiguousarray(H), fc, Ac, ub, lb, sense,
                                                    dual_start=startable(guess, lb, ub), **settings)
                lam = info["lam"]
            else:
                x, _, flag, info = self._daqp.solve(np.ascontiguousarray(H), fc, Ac, ub, lb, sense, **settings)
                lam = info["lam"]
            if guess is not None and not (flag in (1, 2) and finite(x)) and start.once:
                start.gave_up = True
                report(start, None)
                return None, False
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
            report(start, lam)
            return x, True
        if flag > 0:
            # a "success" outside a row: once more with a small Tikhonov term, then refused
            x, flag, lam = self._attempts(self._DEFINITE[1:] if definite else self._TIKHONOV[1:],
                                          H, fc, Ac, ub, lb, sense, settings)
            if flag > 0 and meets_rows(x, A, lb, ub, ACCEPT_TOL):
                report(start, lam)
                return x, True
            if flag > 0 and finite(x):
                y = A.dot(x)
                raise QPError(f"DAQP ended {np.maximum(y - ub, lb - y).max():.1e} outside a row with exit flag {flag}")
        report(start, None)
        if flag == -1:
            return None, False
        raise QPError(f"DAQP exit flag {flag}")

    def _kept_solve(self, f, A, lb, ub, eq, start):
        """A least-distance problem on a daqp.Model kept from one call to the next while its rows
        are the same (``start``'s key: a screened QP's while it holds the same rows of the same
        problem structure, and the same shape): its data are updated in place and it starts from the last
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
        if kept is not None and kept[0] == start.key and kept[1] == A.shape and kept[2] == infinite:
            model = kept[3]
            # DAQP's update ignores an array of another shape: the shape is part of the key above
            model.update(f=fc, A=Ac, bupper=ub, blower=lb)
        else:
            sense, settings = self._settings(eq, True)
            model = self._daqp.Model()
            model.settings = settings
            guess = None if start.duals is None else startable(start.duals, lb, ub)
            setup_flag, _ = model.setup(self._eye, fc, Ac, ub, lb, sense, dual_start=guess)
            if setup_flag < 0:
                # DAQP refused the problem at setup (e.g. -6: the equalities and the guess's rows are
                # linearly dependent): nothing is kept, and solving the unset model would raise
                self._kept = None
                return None, int(setup_flag), None
            self._kept = (start.key, A.shape, infinite, model)
        # a single attempt (WarmStart.once) stops early: a warm start that has not ended within
        # ONCE_ITERATIONS is not the usual tick (1-10 iterations on Talos), and the caller has a
        # cheaper way to tell than letting an infeasible QP run to DAQP's verdict
        model.settings = {**self._keeping, "iter_limit": ONCE_ITERATIONS} if start.once else self._keeping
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
