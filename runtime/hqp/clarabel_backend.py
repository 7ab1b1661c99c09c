"""Clarabel (interior point), the reference backend: its solutions are polished on their active set."""
from __future__ import annotations

import numpy as np

from lexstack.runtime.hqp.backends import QPBackend, QPError, report
from lexstack.runtime.hqp.rows import INF


class ClarabelBackend(QPBackend):
    name = "clarabel"

    def __init__(self):
        import clarabel
        from scipy import sparse
        self._clarabel = clarabel
        self._sparse = sparse

    def solve(self, H, f, A, lb, ub, eq, definite=True, check=True, start=None):
        report(start, None)           # takes no guess, reports no working set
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
