"""Hierarchy semantics of the HQP solver (docs/runtime.md): strict priorities, slack relaxation."""
from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings, strategies as st

from lexstack.runtime.hqp import HQPSolver, LevelProblem, violation

SOLVERS = {"daqp": HQPSolver("daqp", backup=None), "clarabel": HQPSolver("clarabel", backup=None),
           "daqp-cascade": HQPSolver("daqp", optimistic=False, backup=None)}
#: how exactly each backend meets feasible rows: DAQP (active set) to 1e-6; Clarabel (interior point
#: on squared slacks — an objective gap g leaves slacks of order sqrt(g) — polished on the active
#: set, which does not always succeed) to 5e-4
ROW_TOL = {"daqp": 1e-6, "daqp-cascade": 1e-6, "clarabel": 5e-4}


@st.composite
def stacks(draw, feasible=False):
    seed = draw(st.integers(0, 2**31 - 1))
    rng = np.random.default_rng(seed)
    n = int(rng.integers(2, 7))
    x_star = rng.normal(size=n)
    levels = []
    for _ in range(int(rng.integers(1, 5))):
        m = int(rng.integers(1, 6))
        A = rng.normal(size=(m, n))
        kind = rng.choice(["eq", "ineq", "mixed"])
        eq = np.ones(m, bool) if kind == "eq" else np.zeros(m, bool) if kind == "ineq" else rng.random(m) < 0.5
        centre = A @ x_star if feasible else rng.normal(size=m) * 2
        lo = centre - np.abs(rng.normal(size=m)) * (0 if feasible else 1)
        hi = centre + np.abs(rng.normal(size=m))
        if feasible:
            lo = np.minimum(lo, centre)
        lb = np.where(eq, centre, lo)
        ub = np.where(eq, centre, hi)
        one_sided = ~eq & (rng.random(m) < 0.3)
        lb = np.where(one_sided, -np.inf, lb)
        levels.append(LevelProblem(A, lb, ub, eq, False, f"L{len(levels)}"))
    return n, levels


def total(level, x):
    w = violation(level, x)
    return float(w @ w)


@settings(max_examples=150)
@given(stacks(feasible=True))
def test_feasible_hierarchy_is_satisfied(case):
    """Every level above the last within the backend's tolerance; the last one also within the
    bias of its damping ε‖x‖²: a consistent system keeps a residual of at most ½·sqrt(ε)·‖x‖."""
    n, levels = case
    for name, solver in SOLVERS.items():
        res = solver.solve_levels(levels, n)
        assert res.x is not None, name
        for k, lv in enumerate(levels):
            w = violation(lv, res.x)
            scale = 1 + np.abs(lv.ub[np.isfinite(lv.ub)]).max(initial=1)
            tol = ROW_TOL[name] * scale
            if k == len(levels) - 1:
                tol += 0.5 * np.sqrt(solver.damping) * np.linalg.norm(res.x) * np.linalg.norm(lv.A, 2)
            assert np.abs(w).max() <= tol, (name, lv.name, np.abs(w).max(), tol)


@settings(max_examples=150)
@given(stacks())
def test_lower_levels_never_degrade_higher_ones(case):
    n, levels = case
    for name, solver in SOLVERS.items():
        full = solver.solve_levels(levels, n)
        assert full.x is not None, name
        for k in range(len(levels)):
            alone = solver.solve_levels(levels[: k + 1], n)
            best = total(levels[k], alone.x)
            got = total(levels[k], full.x)
            rel = 1e-6 if name != "clarabel" else 1e-4    # interior point: see ROW_TOL
            assert got <= best + rel * (1 + best), (name, k, got, best)


@settings(max_examples=150)
@given(stacks())
def test_backends_agree(case):
    """Same violations per level; on the last level the damping ε‖x‖² may add up to ε‖x*‖²."""
    n, levels = case
    ref = SOLVERS["daqp-cascade"].solve_levels(levels, n)
    slack = 1e-8 * (1 + float(ref.x @ ref.x))
    for name in ("daqp", "clarabel"):
        res = SOLVERS[name].solve_levels(levels, n)
        assert res.x is not None, (name, res.message)
        for k, lv in enumerate(levels):
            a, b = total(lv, res.x), total(lv, ref.x)
            extra = slack if k == len(levels) - 1 else 0.0
            assert abs(a - b) <= 1e-2 * abs(b) + 1e-6 + extra, (name, lv.name, a, b)


def test_conflicting_inequalities_give_the_least_squares_compromise():
    # x <= 1 and x >= 2 in one level: the compromise is x = 1.5 (thesis §2.5.2)
    A = np.array([[1.0], [1.0]])
    level = LevelProblem(A, np.array([-np.inf, 2.0]), np.array([1.0, np.inf]), np.zeros(2, bool))
    follow = LevelProblem(np.array([[1.0]]), np.array([5.0]), np.array([5.0]), np.ones(1, bool))
    for name, solver in SOLVERS.items():
        res = solver.solve_levels([level, follow], 1)
        assert res.status == "relaxed", name
        assert res.x[0] == pytest.approx(1.5, abs=1e-6), name


def test_priority_is_strict_not_weighted():
    # level 1 wants x0 = 0; level 2 wants x0 = 1000: level 2 must not move x0 at all
    l1 = LevelProblem(np.array([[1.0, 0.0]]), np.zeros(1), np.zeros(1), np.ones(1, bool))
    l2 = LevelProblem(np.array([[1.0, 0.0], [0.0, 1.0]]), np.array([1000.0, 3.0]), np.array([1000.0, 3.0]),
                      np.ones(2, bool))
    for name, solver in SOLVERS.items():
        res = solver.solve_levels([l1, l2], 2)
        assert abs(res.x[0]) < 1e-8 and res.x[1] == pytest.approx(3.0, abs=1e-5), name


def test_infeasible_hard_level_fails_and_says_so():
    hard = LevelProblem(np.array([[1.0], [1.0]]), np.array([1.0, 2.0]), np.array([1.0, 2.0]), np.ones(2, bool),
                        hard=True)
    soft = LevelProblem(np.array([[1.0]]), np.zeros(1), np.zeros(1), np.ones(1, bool))
    for name, solver in SOLVERS.items():
        res = solver.solve_levels([hard, soft], 1)
        assert res.x is None and res.status == "failed" and res.message, name


@settings(max_examples=60)
@given(st.integers(0, 2**31 - 1))
def test_screened_single_qp_equals_the_full_one_over_a_drifting_sequence(seed):
    """Screening (the previous solves' active rows first, violated rows added) gives the same x as
    solving every row, tick after tick, while the bounds drift so rows enter and leave the active
    set — including rows that were left out and are violated by the relaxation."""
    rng = np.random.default_rng(seed)
    n, m_hard, m_ineq, m_task = 40, 6, 80, 12           # large enough to be screened (SCREEN_MIN_*)
    A_eq, A_in, A_task = rng.normal(size=(m_hard, n)), rng.normal(size=(m_ineq, n)), rng.normal(size=(m_task, n))
    x_feasible = rng.normal(size=n)
    screened, full = HQPSolver("daqp", backup=None), HQPSolver("daqp", screening=False)
    # a second oracle: DAQP on all rows can itself end ~1e-5 outside a row on some of these random
    # QPs (hundreds of active-set iterations: the backend then refuses the answer and the full
    # solver's backup, Clarabel, solves it), and Clarabel ends ~1e-6 above the optimum; the
    # screened answer must meet every row and be as good as the better of the two
    oracle = HQPSolver("clarabel", backup=None, screening=False)

    def rows_missed(x, levels):
        return max(np.abs(violation(lv, x)).max() for lv in levels[:2])

    def objective(x, levels):
        w = levels[2].A @ x - levels[2].lb
        return w @ w
    left_out_violated = 0
    for tick in range(40):
        shift = 0.6 * np.sin(0.3 * tick + np.arange(m_ineq))        # bounds drift through x_feasible
        centre = A_in @ x_feasible
        lb = np.where(np.arange(m_ineq) % 3 == 0, -np.inf, centre - 0.2 - np.abs(shift))
        ub = centre + 0.05 + shift * (shift > 0)
        ub[np.arange(m_ineq) % 7 == 0] = np.inf     # rows that bound nothing (a cell that sees nothing)
        target = rng.normal(size=m_task) * 3
        levels = [LevelProblem(A_eq, A_eq @ x_feasible, A_eq @ x_feasible, np.ones(m_hard, bool), True, "hard"),
                  LevelProblem(A_in, lb, ub, np.zeros(m_ineq, bool), False, "limits"),
                  LevelProblem(A_task, target, target, np.ones(m_task, bool), False, "task")]
        a, b, c = screened.solve_levels(levels, n), full.solve_levels(levels, n), oracle.solve_levels(levels, n)
        assert a.status == b.status == c.status
        assert rows_missed(a.x, levels) <= 1e-9
        best = min(objective(x, levels) for x in (b.x, c.x) if rows_missed(x, levels) <= 1e-9)
        assert objective(a.x, levels) <= best + 1e-9 * (1 + best)
        if rows_missed(b.x, levels) <= 1e-9:
            np.testing.assert_allclose(a.x, b.x, atol=1e-6 * (1 + np.abs(b.x).max()))
        left_out_violated += a.qp_solves > 1
    assert left_out_violated > 0, "the sequence never exercised adding a violated row"


def test_small_problems_are_not_screened():
    """An arm's QP (6 variables) is solved whole: screening would cost more than it saves."""
    rng = np.random.default_rng(1)
    solver = HQPSolver("daqp", backup=None)
    A = rng.normal(size=(100, 6))
    levels = [LevelProblem(A, -np.ones(100), np.ones(100), np.zeros(100, bool), False, "limits"),
              LevelProblem(np.eye(6), np.full(6, 5.0), np.full(6, 5.0), np.ones(6, bool), False, "task")]
    solver.solve_levels(levels, 6)
    assert solver.screened.age is None


@pytest.mark.parametrize("x,accepted", [(np.array([0.5, 0.5]), True), (np.array([2.0, 0.0]), False)])
def test_an_unlisted_positive_daqp_flag_is_taken_only_when_its_answer_meets_the_rows(x, accepted):
    """DAQP documents > 0 as success; a flag other than 1 and 2 is accepted only after checking the rows."""
    from lexstack.runtime.hqp import DaqpBackend, QPError

    class FlagFour:
        @staticmethod
        def solve(*args, **kwargs):
            return x, 0.0, 4, {"lam": np.zeros(args[2].shape[0])}
    backend = DaqpBackend()
    backend._daqp = FlagFour
    A, lb, ub, eq = np.array([[1.0, 1.0]]), np.array([-np.inf]), np.array([1.0]), np.zeros(1, bool)
    if accepted:
        got, ok = backend.solve(np.eye(2), np.zeros(2), A, lb, ub, eq)
        assert ok and np.allclose(got, x)
    else:
        with pytest.raises(QPError, match="exit flag 4"):
            backend.solve(np.eye(2), np.zeros(2), A, lb, ub, eq)


class _ScriptedDaqp:
    """Stands in for the daqp module: each call returns the next (x, exit flag) of ``answers``
    (the last one repeats) and counts the calls."""

    def __init__(self, answers):
        self.answers, self.calls = list(answers), 0

    def solve(self, *args, **kwargs):
        x, flag = self.answers[min(self.calls, len(self.answers) - 1)]
        self.calls += 1
        return np.asarray(x, float), 0.0, flag, {"lam": np.zeros(args[2].shape[0])}


def test_a_daqp_success_outside_a_row_is_retried_then_refused_and_the_backup_solves_it():
    """DAQP can say "optimal" (flag 1) from a point outside a row; such an answer is never used."""
    from lexstack.runtime.hqp import DaqpBackend, QPError
    A, lb, ub, eq = np.array([[1.0, 1.0]]), np.array([-np.inf]), np.array([1.0]), np.zeros(1, bool)
    H, f = np.eye(2), -np.array([2.0, 2.0])                  # optimum (0.5, 0.5) on the row
    outside_x, inside_x = [1.0, 1.0 + 1e-5], [0.5, 0.5]       # 1e-5 beyond ub: well past the tolerance
    backend = DaqpBackend()
    backend._daqp = _ScriptedDaqp([(outside_x, 1), (inside_x, 1)])
    x, ok = backend.solve(H, f, A, lb, ub, eq)
    assert ok and np.allclose(x, inside_x) and backend._daqp.calls == 2
    backend._daqp = _ScriptedDaqp([(outside_x, 1)])
    with pytest.raises(QPError, match="outside a row with exit flag 1"):
        backend.solve(H, f, A, lb, ub, eq)
    backend._daqp = _ScriptedDaqp([([0.5, 0.5 + 1e-9], 1)])  # within the tolerance: taken at once
    assert backend.solve(H, f, A, lb, ub, eq)[1] and backend._daqp.calls == 1
    # through the hierarchy: the tick is solved by the backup backend, and counted
    solver = HQPSolver(backend, backup="clarabel")
    backend._daqp = _ScriptedDaqp([(outside_x, 1)])
    levels = [LevelProblem(A, lb, ub, eq, False, "limit"),
              LevelProblem(np.eye(2), np.array([2.0, 2.0]), np.array([2.0, 2.0]), np.ones(2, bool), False, "task")]
    result = solver.solve_levels(levels, 2)
    assert result.status == "ok" and solver.backup_solves == 1
    np.testing.assert_allclose(result.x, inside_x, atol=1e-6)


@settings(max_examples=60, deadline=None)
@given(st.integers(0, 2**31 - 1), st.integers(2, 12), st.integers(1, 30))
def test_daqp_reads_infinite_bounds_as_no_bound(seed, n, m):
    """The backend hands ±inf bounds to DAQP as they are: the answer must be the one with the
    bounds clamped to DAQP's own infinity (1e30), on QPs with active rows and unbounded sides."""
    import daqp

    from lexstack.runtime.hqp import DaqpBackend
    rng = np.random.default_rng(seed)
    G = rng.normal(size=(n, n))
    H = G @ G.T + 0.1 * np.eye(n)
    f = rng.normal(size=n) * 5
    A = rng.normal(size=(m, n))
    lb = np.where(rng.random(m) < 0.5, -np.inf, -rng.random(m))
    ub = np.where(rng.random(m) < 0.5, np.inf, rng.random(m))
    ub[rng.random(m) < 0.2] = np.inf
    eq = np.zeros(m, bool)
    x, ok = DaqpBackend().solve(H, f, A, lb, ub, eq)
    xc, _, flag, _ = daqp.solve(H, f, A, np.minimum(ub, 1e30), np.maximum(lb, -1e30), np.zeros(m, np.intc),
                                primal_tol=1e-9)
    assert ok and flag in (1, 2)
    np.testing.assert_allclose(x, xc, atol=1e-9)
    assert np.all(A @ x <= ub + 1e-7) and np.all(A @ x >= lb - 1e-7)


def test_the_daqp_setup_is_keyed_on_the_equality_marks_contents():
    """The sense flags are worked out once per set of marks, by their contents: changing the same
    array in place changes which rows are equalities, and an equal copy reuses the setup."""
    from lexstack.runtime.hqp import DaqpBackend
    backend = DaqpBackend()
    H, f = np.eye(2), np.zeros(2)
    A, lb, ub = np.array([[1.0, 0.0]]), np.array([1.0]), np.array([2.0])
    eq = np.ones(1, bool)
    x, _ = backend.solve(H, f, A, lb, lb, eq)
    assert x[0] == pytest.approx(1.0)
    eq[0] = False           # the same array, now an inequality: -1 ≤ x0 ≤ 2 leaves the minimum-norm x0 = 0
    x, _ = backend.solve(H, f, A, np.array([-1.0]), ub, eq)
    assert x[0] == pytest.approx(0.0, abs=1e-12)
    marks = np.ones(1, bool)
    backend.solve(H, f, A, lb, lb, marks)
    sense = backend._structure[2]
    x, _ = backend.solve(H, f, A, np.array([0.5]), np.array([0.5]), marks.copy())
    assert x[0] == pytest.approx(0.5) and backend._structure[2] is sense


def test_the_kept_daqp_model_follows_the_warm_starts_key():
    """A least-distance model is kept while the warm start's key stays the same, and a new key
    (other rows, another structure) or none starts afresh; every answer is a cold solve's."""
    from lexstack.runtime.hqp import DaqpBackend, WarmStart
    rng = np.random.default_rng(4)
    backend, cold = DaqpBackend(), DaqpBackend()
    n, m = 6, 9
    eq = np.zeros(m, bool)
    models = []
    for key in ("a", "a", "b", None, "b"):
        A, f = rng.normal(size=(m, n)), rng.normal(size=n)
        lb, ub = -np.abs(rng.normal(size=m)) - 0.1, np.abs(rng.normal(size=m)) + 0.1
        start = WarmStart(np.arange(m), key=None if key is None else ("structure", key))
        x, ok = backend.solve_ldp(f, A, lb, ub, eq, start=start)
        want, ok_cold = cold.solve_ldp(f, A, lb, ub, eq)
        assert ok and ok_cold
        np.testing.assert_allclose(x, want, atol=1e-8)
        models.append(None if backend._kept is None else backend._kept[3])
    assert models[1] is models[0]                       # same key: the model kept
    assert models[2] is not models[1]                   # new key: a new model
    assert models[3] is models[2]                       # no key: nothing kept or replaced
    assert models[4] is models[2]


def test_a_screened_qp_checks_the_rows_it_holds_too():
    """The screened one-QP path checks the backend's answer itself, against the rows it left out
    and the rows it gave the backend: an answer outside one of the latter is solved again the
    checked way (DAQP's regularised retry), and refused if it stays outside."""
    from lexstack.runtime.hqp import SCREEN_MIN_ROWS, SCREEN_MIN_VARIABLES, DaqpBackend
    n, m = SCREEN_MIN_VARIABLES, SCREEN_MIN_ROWS
    A = np.vstack([np.r_[1.0, 1.0, np.zeros(n - 2)], np.eye(n)[np.arange(m - 1) % n]])
    lb, ub = np.r_[-np.inf, np.full(m - 1, -10.0)], np.r_[1.0, np.full(m - 1, 10.0)]
    target = np.full(n, 2.0)
    levels = [LevelProblem(A, lb, ub, np.zeros(m, bool), False, "limits"),
              LevelProblem(np.eye(n), target, target, np.ones(n, bool), False, "task")]
    inside_x = np.r_[0.5, 0.5, np.full(n - 2, 2.0)]          # the optimum: on the first row
    outside_x = np.r_[1.0, 1.0 + 1e-5, np.full(n - 2, 2.0)]  # 1e-5 beyond that row's bound
    backend = DaqpBackend()
    solver = HQPSolver(backend, backup="clarabel")
    assert solver._shape_memo is None
    backend._daqp = _ScriptedDaqp([(outside_x, 1), (outside_x, 1), (inside_x, 1)])
    result = solver.solve_levels(levels, n)
    assert solver._shape_memo.screen, "the QP must take the screened path for this test"
    assert result.status == "ok" and backend._daqp.calls == 3 and solver.backup_solves == 0
    np.testing.assert_allclose(result.x, inside_x)
    backend._daqp = _ScriptedDaqp([(outside_x, 1)])         # never inside: the backup solves the tick
    result = solver.solve_levels(levels, n)
    assert result.status == "ok" and solver.backup_solves == 1
    np.testing.assert_allclose(result.x, inside_x, atol=1e-6)


def _kkt_residuals(H, f, A, lb, ub, eq, x, lam):
    """How far (x, λ) is from the KKT point of min ½xᵀHx + fᵀx s.t. lb ≤ A x ≤ ub (DAQP's sign
    convention: λ > 0 holds the upper bound, λ < 0 the lower): stationarity, and the largest
    multiplier on a row away from the bound its sign names (complementarity)."""
    y = A @ x
    stationarity = np.abs(H @ x + f + A.T @ lam).max()
    scale = 1.0 + np.abs(y)
    off_upper = (lam > 0) & ~eq & (ub - y > 1e-7 * scale)
    off_lower = (lam < 0) & ~eq & (y - lb > 1e-7 * scale)
    return stationarity, np.abs(lam[off_upper | off_lower]).max(initial=0.0)


@settings(max_examples=80, deadline=None)
@given(seed=st.integers(0, 2**31 - 1), n=st.integers(2, 14), m=st.integers(1, 30), n_eq=st.integers(0, 3),
       guess=st.sampled_from(["none", "zeros", "answer", "random", "every_row", "wrong_sides"]),
       least_distance=st.booleans())
def test_a_guess_of_the_multipliers_changes_no_answer(seed, n, m, n_eq, guess, least_distance):
    """DAQP started from a guessed working set (``duals``) ends at the same x as from nothing, and
    writes multipliers that make x a KKT point — for guesses that are right, empty, random, that
    hold every row (more than n, infeasible together) or name the wrong bound of each row,
    infinite ones included (DAQP itself ends anywhere from a row held at an infinite bound)."""
    from lexstack.runtime.hqp import DaqpBackend, WarmStart
    rng = np.random.default_rng(seed)
    n_eq = min(n_eq, n - 1, m)
    if least_distance:
        H = np.eye(n)
    else:
        G = rng.normal(size=(n, n))
        H = G @ G.T + 0.1 * np.eye(n)
    f = rng.normal(size=n) * 5
    A = rng.normal(size=(m, n))
    centre = A @ rng.normal(size=n)                      # a point inside every row: feasible
    lb, ub = centre - rng.random(m), centre + rng.random(m)
    lb[rng.random(m) < 0.3] = -np.inf
    eq = np.zeros(m, bool)
    eq[:n_eq] = True
    lb[eq] = ub[eq] = centre[eq]
    solve = (lambda B, w: B.solve_ldp(f, A, lb, ub, eq, start=w)) if least_distance else \
        (lambda B, w: B.solve(H, f, A, lb, ub, eq, start=w))
    cold = WarmStart()
    x0, ok0 = solve(DaqpBackend(), cold)
    assert ok0
    answer = cold.duals
    duals = {"none": None, "zeros": np.zeros(m), "answer": answer.copy(), "random": rng.normal(size=m),
             "every_row": np.ones(m), "wrong_sides": -answer}[guess]
    warm = WarmStart(None, duals)
    x, ok = solve(DaqpBackend(), warm)
    assert ok
    np.testing.assert_allclose(x, x0, atol=1e-8 * (1 + np.abs(x0).max()))
    for lam in (answer, warm.duals):
        stationarity, misplaced = _kkt_residuals(H, f, A, lb, ub, eq, x, lam)
        assert stationarity <= 1e-7 * (1 + np.abs(f).max() + np.abs(H @ x).max())
        assert misplaced <= 1e-9
    # a backend that takes no guess (Clarabel) reports none
    from lexstack.runtime.hqp import ClarabelBackend
    none = WarmStart(None, np.ones(m))
    ClarabelBackend().solve(H, f, A, lb, ub, eq, start=none)
    assert none.duals is None


def test_a_kept_daqp_model_follows_its_data():
    """Least-distance problems whose warm start keeps one key go to one daqp.Model that is
    updated in place and starts from its last working set: each answer must be the one a fresh
    solve gives, while f, A and both bounds drift, through an infeasible problem and back, and
    when the bounds the working set holds go infinite (a row that stops bounding: DAQP would
    return NaN or a wrong x from that working set) and come back."""
    from lexstack.runtime.hqp import DaqpBackend, WarmStart
    rng = np.random.default_rng(3)
    n, m = 12, 20
    eq = np.zeros(m, bool)
    eq[:2] = True
    kept, models = DaqpBackend(), []
    start = WarmStart(None, np.zeros(m), key=("one structure", "the same rows"))
    A0, f0, x_in = rng.normal(size=(m, n)), rng.normal(size=n) * 4, rng.normal(size=n)
    for tick in range(30):
        A = A0 + 0.05 * np.sin(tick + np.arange(m * n)).reshape(m, n)
        f = f0 + np.cos(0.7 * tick) * rng.normal(size=n)
        centre = A @ x_in
        lb, ub = centre - 0.3 - 0.2 * np.sin(tick + np.arange(m)), centre + 0.1 + 0.1 * np.cos(tick + np.arange(m))
        lb[eq] = ub[eq] = centre[eq]
        infeasible = tick == 17
        if infeasible:                  # two rows that cannot both hold
            A[5], lb[5], ub[5] = A[4], ub[4] + 1.0, ub[4] + 2.0
        if tick in (8, 24):             # every bound the last solve held, gone
            ub[(start.duals > 0) & ~eq] = np.inf
            lb[(start.duals < 0) & ~eq] = -np.inf
        x, ok = kept.solve_ldp(f, A, lb, ub, eq, start=start)
        x_fresh, ok_fresh = DaqpBackend().solve_ldp(f, A, lb, ub, eq.copy())
        assert ok == ok_fresh == (not infeasible)
        if ok:
            np.testing.assert_allclose(x, x_fresh, atol=1e-9 * (1 + np.abs(x_fresh).max()))
            stationarity, misplaced = _kkt_residuals(np.eye(n), f, A, lb, ub, eq, x, start.duals)
            assert stationarity <= 1e-8 * (1 + np.abs(f).max()) and misplaced <= 1e-9
            if not models or models[-1] is not kept._kept[3]:
                models.append(kept._kept[3])
        else:
            assert kept._kept is None and start.duals is None
            start.duals = np.zeros(m)
    # a model until tick 8, from 8, from 9 (the bounds back), from 18 (after the infeasible one), 24, 25
    assert len(models) == 6


def test_a_guess_that_names_infinite_bounds_is_not_started_there():
    """From a working set that holds a row at an infinite bound DAQP ends anywhere — NaN, and on
    about 1 % of these random QPs a finite wrong x with exit flag 1. The backend never starts a
    row there: each of 1,000 random guesses (a third of the lower bounds infinite) gives the
    answer from nothing."""
    from lexstack.runtime.hqp import DaqpBackend, WarmStart
    backend = DaqpBackend()
    for seed in range(1000):
        rng = np.random.default_rng(seed)
        n, m = int(rng.integers(2, 15)), int(rng.integers(1, 31))
        G = rng.normal(size=(n, n))
        H = G @ G.T + 0.1 * np.eye(n) if seed % 2 else np.eye(n)
        f, A = rng.normal(size=n) * 5, rng.normal(size=(m, n))
        centre = A @ rng.normal(size=n)
        lb, ub = centre - rng.random(m), centre + rng.random(m)
        lb[rng.random(m) < 0.3] = -np.inf
        eq = np.zeros(m, bool)
        x0, ok0 = backend.solve(H, f, A, lb, ub, eq)
        x, ok = backend.solve(H, f, A, lb, ub, eq, start=WarmStart(None, rng.normal(size=m)))
        assert ok and ok0
        np.testing.assert_allclose(x, x0, atol=1e-8 * (1 + np.abs(x0).max()), err_msg=f"seed {seed}")


@settings(max_examples=150, deadline=None, derandomize=True)
@given(st.integers(0, 2**31 - 1), st.sampled_from(["daqp", "clarabel"]),
       st.sampled_from(["feasible", "infeasible", "no_rows", "bound_nothing"]))
def test_a_backends_definite_solver_is_its_solve(seed, name, case):
    """QPBackend.definite_solver (the direct one-QP path's call, its equality marks fixed once) gives
    what solve gives on the same positive definite QP: the same x and verdict — feasible ones,
    infeasible ones (two rows that contradict), no rows, rows that bound nothing."""
    from lexstack.runtime.hqp.available import make_backend
    rng = np.random.default_rng(seed)
    n = int(rng.integers(1, 8))
    m = 0 if case == "no_rows" else int(rng.integers(1, 12))
    G = rng.normal(size=(n, n))
    H = G @ G.T + 0.1 * np.eye(n)
    f = rng.normal(size=n)
    A = rng.normal(size=(m, n))
    x0 = rng.normal(size=n)
    eq = rng.random(m) < 0.2
    lb = np.where(eq, A @ x0, A @ x0 - rng.uniform(0, 1, m))
    ub = np.where(eq, A @ x0, A @ x0 + rng.uniform(0, 1, m) * (rng.random(m) < 0.7))
    lb[~eq & (rng.random(m) < 0.3)] = -np.inf
    if case == "infeasible":
        A = np.vstack([A, A[:1]])
        lb, ub, eq = np.r_[lb, ub[0] + 1.0], np.r_[ub, np.inf], np.r_[eq, False]
    elif case == "bound_nothing":
        lb[~eq], ub[~eq] = -np.inf, np.inf
    backend = make_backend(name)
    x, ok = backend.solve(H, f, A, lb, ub, eq)
    y, ok_direct = make_backend(name).definite_solver(eq)(H, f, A, lb, ub)
    assert ok_direct == ok == (case != "infeasible")
    if ok:
        np.testing.assert_array_equal(y, x)
