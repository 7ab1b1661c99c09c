"""The least violation of an inequality level as the least squares of the rows it violates: the
cascade's answer for a level with more rows to relax than variables (a skin whose cells see an
obstacle inside d_min), without a slack variable per row (docs/runtime.md, the cascade, item 5)."""
from __future__ import annotations

import numpy as np

from lexstack.runtime.hqp.backends import QPBackend
from lexstack.runtime.reductions import all_set, any_set

#: rounds of the violated-set least squares before the slack form decides
VIOLATED_SET_ROUNDS = 20
#: the line search stops halving a step here (then takes it as it is)
LINE_SEARCH_MIN = 1e-3
#: a round's least squares is definite when its smallest eigenvalue exceeds this part of its largest
#: (the Cholesky test of rows.is_definite, on eigenvalues); smaller ones span its minimisers' set
DEFINITE_RATIO = 1e-10
#: how far outside a feasible-set row the least-norm minimiser may lie and still be taken
INSIDE_TOL = 1e-12


class ViolatedSet:
    """Newton's method on the least violation's objective over a :class:`~.cascade.Feasible` set
    (:meth:`solve`). :attr:`solves` counts the backend's QPs over its life, :attr:`short_steps` the
    iterations whose full step did not lower the violation (the line search shortened it)."""

    def __init__(self, backend: QPBackend):
        self.backend = backend
        self.solves = 0
        self.short_steps = 0

    def solve(self, Ai, li, ui, AZ, lb, ub, eq, violated, eps, feas, last):
        """The slack form's answer without slack variables. The least violation's objective
        F(y) = ½‖(AZ y − b)_V‖² (V the rows violated at y, b the bound each violates; + ½ε‖x‖² on the
        last level) is convex and once differentiable, with that least squares' gradient: y is the
        answer when it minimises the least squares of its own V over the feasible set. Newton's method
        on F: from y, the least squares of V(y) over the feasible set, V taken again at its answer,
        until V repeats itself. It can cycle where the answer has a row exactly at its bound (a kink
        of F: ~1 relaxed tick in 100 of a 320-cell ring): then the least squares of the union of the
        sets in the cycle, whose answer is F's minimiser when every row of the union is at or beyond
        the bound it was violated at (a row at its bound adds nothing to the gradient) and no other
        row is violated. When that fails too, or after VIOLATED_SET_ROUNDS rounds, None: the slack
        form decides. Returns x or None."""
        Z, x0 = feas.Z, feas.x0
        inside = _Inside(Ai, li, ui)
        inequality = ~eq
        upper = ub < 0.0                     # which bound a row of V is violated at (y = 0: x0)
        seen: list[bytes] = []
        sets: list[tuple[np.ndarray, np.ndarray]] = []
        at = np.zeros(Z.shape[1])            # the current point y (y = 0: x0), feasible
        v_at = np.zeros(AZ.shape[0])         # its rows AZ y (each point's rows are evaluated once)
        cost = self.cost(v_at, lb, ub, eq, at, eps, feas)
        for _ in range(VIOLATED_SET_ROUNDS):
            key = violated.tobytes() + upper.tobytes()
            if key in seen:
                return self._union(inside, AZ, lb, ub, eq, sets[seen.index(key):], eps, feas, last)
            seen.append(key)
            sets.append((violated, upper))
            y = self._squares(inside, AZ, lb, ub, eq, violated, upper & inequality, eps, feas, last)
            if y is None:
                return None
            v = AZ @ y
            above, below = _outside(v, lb, ub)
            now = eq | above | below
            if not any_set(now != violated) and not any_set((above & inequality) != (upper & now & inequality)):
                return x0 + Z @ y
            # a full step can overshoot (the least squares of a few rows ignores the rest, which it
            # then violates: 2 rows, then 1,505 on a 1,000-cell ring): halve it until F decreases. The
            # rows are linear in y: along the step they are v_at + t (v − v_at)
            step, new_cost = 1.0, self.cost(v, lb, ub, eq, y, eps, feas)
            while new_cost > cost and step > LINE_SEARCH_MIN:
                step *= 0.5
                new_cost = self.cost(v_at + step * (v - v_at), lb, ub, eq, at + step * (y - at), eps, feas)
            if step < 1.0:
                self.short_steps += 1
                y = at + step * (y - at)
                v = v_at + step * (v - v_at)
                above, below = _outside(v, lb, ub)
                now = eq | above | below
            at, v_at, cost = y, v, new_cost
            violated, upper = now, above
        return None

    @staticmethod
    def cost(v, lb, ub, eq, y, eps, feas) -> float:
        """F(y) = ½‖(AZ y − b)_V(y)‖² + ½ε‖x0 + Z y‖² from the rows v = AZ y: the objective the least
        squares of :meth:`_squares` takes at y, over the rows y violates (equality rows from either
        side)."""
        over = np.maximum(v - ub, lb - v)
        np.maximum(over, 0.0, out=over)
        if any_set(eq):
            over[eq] = np.abs(v - lb)[eq]
        value = 0.5 * float(over @ over)
        if eps:
            x = feas.x0 + feas.Z @ y
            value += 0.5 * eps * float(x @ x)
        return value

    def _squares(self, inside: "_Inside", AZ, lb, ub, eq, violated, toward_upper, eps, feas, last):
        """y minimising the least squares of the rows ``violated`` (each inequality toward its upper
        bound where ``toward_upper``, else toward its lower; equalities, never marked there, toward
        theirs; + ½ε‖x‖² on the last level) over the feasible set (its rows in y: ``inside``); None
        when the backend finds none. The least squares' own least-norm minimiser first: when it lies
        in the feasible set it is a minimiser there (the one a proximal solve from 0 converges to),
        and no QP is needed (UR5: the joint limits rarely hold a round's answer)."""
        Z, x0 = feas.Z, feas.x0
        r = Z.shape[1]
        rows = np.flatnonzero(violated)      # an index array: one selection of AZ, ~5x a boolean mask's speed
        # each row's target bound chosen over all rows, then the violated ones taken: three array
        # operations, not seven on the violated rows
        b = np.where(toward_upper, ub, lb).take(rows)
        AV = AZ.take(rows, axis=0)
        H = AV.T @ AV
        if eps:
            H += eps * np.eye(r)
        f = -AV.T @ b
        if eps:
            f = f + eps * (Z.T @ x0)
        values, vectors = np.linalg.eigh(H)
        top = float(values[-1]) if values.size else 0.0
        definite = values.size == 0 or float(values[0]) > DEFINITE_RATIO * top
        kept = values > DEFINITE_RATIO * top
        y = vectors[:, kept] @ ((vectors[:, kept].T @ -f) / values[kept])
        if inside(y):
            return y
        self.solves += 1
        Ai, li, ui = inside.rows
        y, ok = self.backend.solve(H, f, Ai, li, ui, np.zeros(Ai.shape[0], bool), definite=last or definite)
        return y if ok else None

    def _union(self, inside, AZ, lb, ub, eq, cycle, eps, feas, last):
        """The least squares over the union of a cycle's violated sets (:meth:`solve`):
        x when its answer leaves every row of the union at or beyond the bound it was violated at and
        violates no other row, else None. A row violated at both bounds in the cycle also gives None."""
        union = np.zeros_like(cycle[0][0])
        at_upper = np.zeros_like(union)
        at_lower = np.zeros_like(union)
        for violated, upper in cycle:
            union |= violated
            at_upper |= violated & upper & ~eq
            at_lower |= violated & ~upper & ~eq
        if (at_upper & at_lower).any():
            return None
        y = self._squares(inside, AZ, lb, ub, eq, union, at_upper, eps, feas, last)
        if y is None:
            return None
        v = AZ @ y
        above, below = _outside(v, lb, ub)
        if ((above | below) & ~union).any():
            return None
        tol = 1e-9 * (1.0 + np.abs(v))
        if (at_upper & (v < ub - tol)).any() or (at_lower & (v > lb + tol)).any():
            return None                      # a row of the union back inside the bound it violated
        return feas.x0 + feas.Z @ y


class _Inside:
    """Whether a point y lies in the feasible set's rows li − INSIDE_TOL ≤ Ai y ≤ ui + INSIDE_TOL, for
    the rounds of one solve: the widened bounds made once, one product a point."""

    def __init__(self, Ai: np.ndarray, li: np.ndarray, ui: np.ndarray):
        self.rows = (Ai, li, ui)
        self._lo, self._hi = li - INSIDE_TOL, ui + INSIDE_TOL

    def __call__(self, y: np.ndarray) -> bool:
        Ai = self.rows[0]
        if Ai.shape[0] == 0:
            return True
        s = Ai @ y
        ok = s >= self._lo
        ok &= s <= self._hi
        return all_set(ok)


def _outside(v: np.ndarray, lb: np.ndarray, ub: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Per row, whether v lies above ub and whether below lb, by more than 1e-9 · (1 + |v|)."""
    tol = np.abs(v)                      # 1e-9 (1 + |v|), in place: the same numbers, two arrays fewer
    tol += 1.0
    tol *= 1e-9
    return v > ub + tol, v < lb - tol
