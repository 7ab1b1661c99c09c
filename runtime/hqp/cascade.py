"""The cascade: one QP per level, each over the minimisers of the levels above it.

Level k minimises the squared violation ‖w_k‖² of its rows lb ≤ A x ≤ ub (w = A x − proj_[lb,ub](A x))
while every higher level keeps its optimal violation. Every soft level is relaxed with slacks, so
the cascade always has a solution: the hard-constrained optimum when the rows are feasible, the
least-violation compromise when they are not. Hard levels are never relaxed; if they cannot be
met the solve fails. Only the last level carries the damping ε‖x‖² (its x is the answer).

Freezing: after level k, its rows are replaced by lb + w*_k ≤ A x ≤ ub + w*_k; the optimal slack
vector w*_k is unique, so this is exactly the set of minimisers. Equality-only levels are frozen
through an orthonormal basis of their row space (A x = A x*), which stays well posed when rows are
linearly dependent.

Shortcut (``optimistic``): inequality-only levels above an equality level are first assumed
satisfiable and added as hard constraints; if the next QP is feasible that assumption was right
(their optimal violation is 0) and one QP replaced several. Otherwise the cascade goes back and
solves them one by one.
"""
from __future__ import annotations

import numpy as np

from lexstack.runtime.hqp.backends import QPBackend, WarmStart
from lexstack.runtime.hqp.rows import INF, LevelProblem, is_definite, violation
from lexstack.runtime.hqp.violated_set import ViolatedSet
from lexstack.runtime.reductions import any_set

FREEZE_TOL = 1e-7   # widening of frozen inequality bounds (absolute, plus relative to the slack)


class Feasible:
    """The set every remaining level is solved in: x = x0 + Z y (equalities eliminated, Z orthonormal)
    and inequalities lb ≤ A x ≤ ub. The stacked rows and their reduced form are made once while the
    set stays the same (arrays to read, never to write: copies share them)."""

    def __init__(self, n: int):
        self.n = n
        self.x0 = np.zeros(n)
        self.Z = np.eye(n)
        self.identity = True          # Z = I and x0 = 0: no equality eliminated yet
        self._A: list = []
        self._lb: list = []
        self._ub: list = []
        self._stacked: tuple | None = None      # (A, lb, ub) of the inequalities, see stacked
        self._reduced: tuple | None = None      # see reduced

    def copy(self) -> "Feasible":
        c = Feasible.__new__(Feasible)
        c.n, c.x0, c.Z, c.identity = self.n, self.x0, self.Z, self.identity
        c._A, c._lb, c._ub = list(self._A), list(self._lb), list(self._ub)
        c._stacked, c._reduced = self._stacked, self._reduced
        return c

    def add_inequalities(self, A, lb, ub) -> None:
        if A.shape[0]:
            self._A.append(A)
            self._lb.append(lb)
            self._ub.append(ub)
            self._stacked = self._reduced = None

    def stacked(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """The inequalities as one (A, lb, ub)."""
        if self._stacked is None:
            if self._A:
                self._stacked = (np.vstack(self._A), np.concatenate(self._lb), np.concatenate(self._ub))
            else:
                self._stacked = (np.zeros((0, self.n)), np.zeros(0), np.zeros(0))
        return self._stacked

    @property
    def A(self):
        return self.stacked()[0]

    @property
    def lb(self):
        return self.stacked()[1]

    @property
    def ub(self):
        return self.stacked()[2]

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
                self._reduced = None
                return True
        U, s, Vt = np.linalg.svd(AZ, full_matrices=True)
        rank = int(np.sum(s > tol * max(1.0, s[0] if s.size else 1.0)))
        y = Vt[:rank].T @ ((U[:, :rank].T @ r) / s[:rank]) if rank else np.zeros(self.Z.shape[1])
        if np.abs(AZ @ y - r).max(initial=0.0) > 1e-7 * (1 + np.abs(b).max(initial=0.0)):
            return False
        self.x0 = self.x0 + self.Z @ y
        self.Z = self.Z @ Vt[rank:].T
        self.identity = False
        self._reduced = None
        return True

    def reduced(self):
        """Inequalities in y: lb − A x0 ≤ (A Z) y ≤ ub − A x0."""
        if self._reduced is None:
            A, lb, ub = self.stacked()
            if self.identity:
                self._reduced = (A, lb, ub)
            else:
                off = A @ self.x0
                self._reduced = (A @ self.Z, lb - off, ub - off)
        return self._reduced



class Cascade:
    """The cascade of QPs on one backend. :meth:`solve` returns (x, status, message): x None when
    the hard levels cannot be met, status "relaxed" after a numerical stall (else ""); it raises
    QPError when the backend fails. :attr:`solves` counts the QPs of the last :meth:`solve`;
    :attr:`violated_set` solves the levels with more rows to relax than variables."""

    def __init__(self, backend: QPBackend, damping: float, optimistic: bool):
        self.backend = backend
        self.damping = damping
        self.optimistic = optimistic
        self.solves = 0
        self.violated_set = ViolatedSet(backend)

    def solve(self, levels: list[LevelProblem], n: int, trial: bool = True):
        """The hierarchy's solution over ``levels`` (rows that bound nothing already dropped).
        ``trial`` False: the optimistic QP of the last soft level with every inequality level above it
        held hard is known to be infeasible (the caller solved that very QP this tick): not tried."""
        self.solves = 0
        return self._cascade(levels, n, trial)

    def _cascade(self, levels: list[LevelProblem], n: int, trial: bool = True):
        feas = Feasible(n)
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
            is_last = k == last_soft
            if pending and is_last and not trial:
                sol = None
            else:
                held = feas.copy()
                for p in pending:
                    held.add_inequalities(p.A, p.lb, p.ub)
                sol = self._level(level, held, is_last)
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

    def _min_norm(self, feas: Feasible) -> np.ndarray | None:
        """argmin ½‖x‖² over ``feas``."""
        Ai, li, ui = feas.reduced()
        Z, x0 = feas.Z, feas.x0
        r = Z.shape[1]
        self.solves += 1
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

    def _stalled(self, x, feas: Feasible, level: LevelProblem):
        """A QP over a set that contains the previous level's solution reported infeasibility.

        That can only be round-off (the set holds x by construction); the previous
        solution is kept — it is optimal for every level above — and the result says so.
        With no previous solution the hard levels are infeasible.
        """
        if x is None:
            return None, "", f"hard constraints infeasible while solving level '{level.name}'"
        return x, "relaxed", f"numerical stall at level '{level.name}': kept the solution of the level above"

    def _level(self, level: LevelProblem, feas: Feasible, last: bool):
        """Solve one level over ``feas``: returns (x, w) or None if the QP is infeasible.

        Only the last level carries the damping ε‖x‖² (its x is the answer); the others
        need only their optimal slack, which damping would bias, so they are solved
        undamped (semidefinite).
        """
        Ai, li, ui = feas.reduced()
        Z, x0 = feas.Z, feas.x0
        r = Z.shape[1]
        m = level.A.shape[0]
        self.solves += 1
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
                                       definite=last or is_definite(H))
            if not ok:
                return None
            x = y if feas.identity else x0 + Z @ y
            return x, None
        return self._slack_level(level, feas, AZ, eps, last)

    def _slack_level(self, level: LevelProblem, feas: Feasible, AZ: np.ndarray, eps: float, last: bool):
        """An inequality level over ``feas`` in slack form: z = (y, w), min ½‖w‖² + ½ε‖x‖² with
        lb ≤ A x − w ≤ ub — screened. Only the rows in S get a slack; the others are held as hard rows.
        A hard row whose multiplier is 0 at the answer has w = 0 in the whole problem too (its slack's
        multiplier would be w itself), so the answer is the whole problem's once no hard row has a
        multiplier; every row that has one joins S and the QP is solved again. S starts as the rows the
        point x0 misses and the equalities. When those are more than the variables, the violated rows'
        least squares (:class:`~.violated_set.ViolatedSet`) is tried first. A backend that reports no
        multipliers, or a screened QP that is infeasible (its hard rows conflict), solves every row in
        slack form."""
        Ai, li, ui = feas.reduced()
        Z, x0 = feas.Z, feas.x0
        r, m = Z.shape[1], level.A.shape[0]
        off = level.A @ x0
        lb, ub = level.lb - off, level.ub - off
        slack = level.eq | (lb > 0.0) | (ub < 0.0)          # what y = 0 misses
        if not last and not slack.any() and (Ai.shape[0] == 0 or (li.max() <= 0.0 and ui.min() >= 0.0)):
            # y = 0 meets the level and the set it is solved in: its least violation is 0, met at x0 (a
            # level above the last needs no particular minimiser; UR5: the joint limits at rest)
            return x0.copy(), np.zeros(m)
        if int(slack.sum()) > r:
            # more rows to relax than variables (a skin whose cells see an obstacle inside d_min): the
            # same least violation as a least-squares problem in y alone over the violated rows
            before = self.violated_set.solves
            x = self.violated_set.solve(Ai, li, ui, AZ, lb, ub, level.eq, slack, eps, feas, last)
            self.solves += self.violated_set.solves - before
            if x is not None:
                return x, None
        while True:
            start = WarmStart()
            z, ok = self._slack_qp(Ai, li, ui, AZ, lb, ub, level.eq, slack, eps, feas, last, start)
            held = ~slack
            if not held.any():
                break
            if not ok or start.duals is None:
                slack = np.ones(m, bool)                    # every row in slack form, once
            else:
                pulled = np.zeros(m, bool)
                pulled[held] = start.duals[Ai.shape[0] + int(slack.sum()):] != 0.0
                if not pulled.any():
                    break
                slack |= pulled
            self.solves += 1                                # _level counted the first
        if not ok:
            return None
        return x0 + Z @ z[:r], None

    def _slack_qp(self, Ai, li, ui, AZ, lb, ub, eq, slack, eps, feas, last, start):
        """One QP of :meth:`_slack_level`: rows of ``feas`` (Ai, li, ui), the level's ``slack`` rows with
        a slack each, then its other rows held; (z, feasible), the multipliers left in ``start``."""
        r, k = AZ.shape[1], int(slack.sum())
        held = ~slack
        nh = int(held.sum())
        H = np.diag(np.concatenate([np.full(r, eps), np.ones(k)]))
        f = np.concatenate([eps * (feas.Z.T @ feas.x0), np.zeros(k)])
        Az = np.block([[Ai, np.zeros((Ai.shape[0], k))], [AZ[slack], -np.eye(k)], [AZ[held], np.zeros((nh, k))]])
        lz = np.concatenate([li, lb[slack], lb[held]])
        uz = np.concatenate([ui, ub[slack], ub[held]])
        ez = np.concatenate([np.zeros(Ai.shape[0], bool), eq[slack], eq[held]])
        z, ok = self.backend.solve(H, f, Az, lz, uz, ez, definite=last, start=start)
        return z, ok

    def _freeze(self, feas: Feasible, level: LevelProblem, x: np.ndarray, w: np.ndarray | None) -> None:
        """Restrict ``feas`` to the minimisers of ``level`` (its optimal slack ``w``, reached at ``x``)."""
        if level.A.shape[0] == 0:
            return
        if w is None:
            w = violation(level, x)
        eq = level.eq
        if not any_set(eq):
            # an inequality level (a skin's dampers: thousands of rows): its rows as they are, no selection
            feas.add_inequalities(level.A, *frozen_bounds(level.lb, level.ub, w))
            return
        # equality rows (or the whole row space of an equality level): A x = A x*
        feas.add_equalities(level.A[eq], level.A[eq] @ x)
        ineq = ~eq
        if ineq.any():
            feas.add_inequalities(level.A[ineq], *frozen_bounds(level.lb[ineq], level.ub[ineq], w[ineq]))


def frozen_bounds(lb: np.ndarray, ub: np.ndarray, w: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The bounds of inequality rows frozen at their optimal slack ``w``: lb + w ≤ A x ≤ ub + w,
    widened by FREEZE_TOL (absolute, plus relative to the slack); an infinite bound stays infinite."""
    tol = FREEZE_TOL * (1.0 + np.abs(w))
    return np.where(lb > -INF, lb + w - tol, -INF), np.where(ub < INF, ub + w + tol, INF)
