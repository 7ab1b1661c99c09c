"""The relaxed tick in two QPs (runtime/hqp/relaxed.py): the least violation of the soft level that
cannot be met, then the one QP with that level frozen there — against the reference cascade on
Clarabel on random stacks, and on relaxed Talos ticks recorded from the noisy balance benchmark."""
from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from hypothesis import given, settings, strategies as st

from lexstack.runtime.hqp import HQPSolver, LevelProblem, violation
from lexstack.runtime.hqp.cascade import FREEZE_TOL
from lexstack.runtime.hqp.daqp_backend import PROXIMAL_MAX_VARIABLES
from lexstack.runtime.hqp.relaxed import MET

DATA = Path(__file__).resolve().parent / "data"


def _squared(level: LevelProblem, x: np.ndarray) -> float:
    w = violation(level, x)
    return float(w @ w)


@st.composite
def one_qp_stacks(draw):
    """Stacks of the one QP's shape — a hard equality level, soft inequality levels, an equality
    task last — whose middle level is infeasible with the levels above it (a row pair that asks
    for a x ≤ lo and a x ≥ hi > lo), so the tick relaxes."""
    rng = np.random.default_rng(draw(st.integers(0, 2**31 - 1)))
    # above DAQP's exact semidefinite size (PROXIMAL_MAX_VARIABLES): below it the cascade is exact and
    # takes the relaxed tick itself (tests/test_hqp.py)
    n = int(rng.integers(PROXIMAL_MAX_VARIABLES + 1, PROXIMAL_MAX_VARIABLES + 9))
    hard_rows = int(rng.integers(0, n - 1))
    A_h = rng.normal(size=(hard_rows, n))
    b_h = A_h @ rng.normal(size=n)
    hard = LevelProblem(A_h, b_h, b_h.copy(), np.ones(hard_rows, bool), True, "hard")
    m1 = int(rng.integers(1, 5))
    A1 = rng.normal(size=(m1, n))
    limits = LevelProblem(A1, -np.abs(rng.normal(size=m1)) - 0.5, np.abs(rng.normal(size=m1)) + 0.5,
                          np.zeros(m1, bool), False, "limits")
    a = rng.normal(size=n)
    gap = float(rng.uniform(0.01, 2.0))
    extra = rng.normal(size=(int(rng.integers(0, 3)), n))
    A2 = np.vstack([a, a, extra])
    lb2 = np.concatenate([[-np.inf, gap], -np.abs(rng.normal(size=len(extra))) - 0.1])
    ub2 = np.concatenate([[0.0, np.inf], np.abs(rng.normal(size=len(extra))) + 0.1])
    conflict = LevelProblem(A2, lb2, ub2, np.zeros(len(A2), bool), False, "conflict")
    m3 = int(rng.integers(1, n + 2))
    A3 = rng.normal(size=(m3, n))
    b3 = rng.normal(size=m3) * 3
    task = LevelProblem(A3, b3, b3.copy(), np.ones(m3, bool), False, "task")
    return n, [hard, limits, conflict, task]


@settings(max_examples=120, deadline=None)
@given(one_qp_stacks())
def test_the_relaxed_tick_meets_the_reference_cascade(case):
    """Every level's squared violation as the reference cascade (Clarabel) gives it, the relaxed
    level's too, the path taken being the two QPs (no cascade), and the status RELAXED."""
    n, levels = case
    solver = HQPSolver("daqp", backup=None)
    got = solver.solve_levels(levels, n)
    ref = HQPSolver("clarabel", optimistic=False, backup=None).solve_levels(levels, n)
    assert ref.x is not None and got.x is not None, got.message
    assert solver.least_violation.solves > 0 and got.status == "relaxed"
    for k, level in enumerate(levels[:-1]):
        a, b = _squared(level, got.x), _squared(level, ref.x)
        assert abs(a - b) <= 1e-4 * b + 1e-7, (level.name, a, b)
    # the last level: within the reference's own accuracy, and no better than the cascade allows
    last_got, last_ref = _squared(levels[-1], got.x), _squared(levels[-1], ref.x)
    assert last_got <= last_ref + 1e-4 * (1 + last_ref), (last_got, last_ref)


@settings(max_examples=40, deadline=None)
@given(one_qp_stacks(), st.integers(0, 3))
def test_a_relaxed_answer_does_not_depend_on_the_ticks_before(case, history):
    """The same relaxed tick solved by a fresh solver and by one that has solved other relaxed and
    feasible ticks before (its warm starts, its one-QP memory, the order of its attempts): the same
    x, to the solvers' accuracy."""
    n, levels = case
    fresh = HQPSolver("daqp", backup=None).solve_levels(levels, n)
    used = HQPSolver("daqp", backup=None)
    rng = np.random.default_rng(history)
    for _ in range(history + 1):
        shifted = [LevelProblem(lv.A + 0.01 * rng.normal(size=lv.A.shape), lv.lb, lv.ub, lv.eq, lv.hard, lv.name)
                   for lv in levels]
        used.solve_levels(shifted, n)
    again = used.solve_levels(levels, n)
    assert fresh.status == again.status
    np.testing.assert_allclose(again.x, fresh.x, atol=1e-5 * (1 + np.abs(fresh.x).max()))


def _recorded(name: str):
    data = np.load(DATA / f"relaxed_talos_{name}.npz")
    problems = []
    j = 0
    while f"p{j}_n" in data:
        levels, k = [], 0
        while f"p{j}_l{k}_A" in data:
            levels.append(LevelProblem(data[f"p{j}_l{k}_A"], data[f"p{j}_l{k}_lb"], data[f"p{j}_l{k}_ub"],
                                       data[f"p{j}_l{k}_eq"], bool(data[f"p{j}_l{k}_hard"][0]),
                                       str(data[f"p{j}_l{k}_name"][0])))
            k += 1
        problems.append((int(data[f"p{j}_n"][0]), levels, float(data[f"p{j}_least_known"][0]),
                         float(data[f"p{j}_cascade"][0])))
        j += 1
    return problems


@pytest.mark.parametrize("name", ["robust", "balance"])
def test_relaxed_talos_ticks_reach_the_least_violation_known(name):
    """Relaxed ticks recorded from the noisy Talos balance run: a typical one (the cascade's median
    miss) and the one the cascade missed most. The rows above the capture-point level are met, and
    every tick's squared violation is within 1 % of the least any of several offline solves found
    (the cascade's: 4-13× on the typical tick, 28,000× and 11,000× on the worst; the unscaled
    refinement's 1.7× and 5,000× there, where it did not finish). On the worst two the refinement
    finds less than that least known, at or under MET (9.9e-11 and 7.8e-11 against 1.1e-10 and
    2.4e-10): the level reads met there, and the tick OK."""
    for n, levels, least, cascade in _recorded(name):
        solver = HQPSolver("daqp", backup=None)
        result = solver.solve_levels(levels, n)
        assert solver.least_violation.solves > 0 and solver.least_violation.refined == 1
        balance = next(k for k, lv in enumerate(levels) if lv.name == "balance")
        for level in levels[:balance]:
            y = level.A @ result.x
            over = np.maximum(y - level.ub, level.lb - y)
            assert over.max() <= 1e-6 * (1 + np.abs(y).max()), level.name
        got = _squared(levels[balance], result.x)
        assert least <= cascade and got <= 1.01 * least, (got, least, cascade)
        assert result.status == ("relaxed" if got > MET else "ok"), (result.status, got)


def test_a_level_met_only_within_met_is_frozen_not_cascaded():
    """Two rows of one level that ask a x ≤ 0 and a x ≥ 1e-6: the least violation, w² = 5e-13, is
    within MET (the level reads met), yet the one QP as it is cannot meet both rows and DAQP proves
    it infeasible. The tick ends in the frozen QP — not in the cascade — at the least violation, with
    the task as the reference cascade (Clarabel) solves it, and status OK."""
    rng = np.random.default_rng(7)
    n = PROXIMAL_MAX_VARIABLES + 2
    # (rows of norm ~0.5: with ~5 the least-violation QP's two near-parallel rows read as infeasible to
    # DAQP, and the cascade takes the tick)
    a = 0.1 * rng.normal(size=n)
    limits = LevelProblem(np.vstack([a, a]), np.array([-np.inf, 1e-6]), np.array([0.0, np.inf]),
                          np.zeros(2, bool), False, "limits")
    A_task = rng.normal(size=(3, n))
    b_task = rng.normal(size=3)
    task = LevelProblem(A_task, b_task, b_task.copy(), np.ones(3, bool), False, "task")
    levels = [limits, task]
    solver = HQPSolver("daqp", backup=None)
    got = solver.solve_levels(levels, n)
    ref = HQPSolver("clarabel", optimistic=False, backup=None).solve_levels(levels, n)
    assert got.status == "ok" and solver.cascade_ticks == 0 and solver.least_violation.solves > 0
    # the least violation is 5e-7 on each row; the frozen rows are widened by FREEZE_TOL
    assert 5e-13 * (1 - 1e-6) <= _squared(limits, got.x) <= 2 * (5e-7 + FREEZE_TOL * (1 + 5e-7)) ** 2
    assert _squared(task, got.x) <= _squared(task, ref.x) + 1e-6 * (1 + _squared(task, ref.x))


@pytest.mark.parametrize("name", ["robust", "balance"])
def test_an_unrefined_violation_costs_one_bounded_attempt(name, monkeypatch):
    """With the refinement unable to finish (1 iteration), every relaxed Talos tick's verdict "not
    met" is uncertain: on a tick the predictor calls relaxed (the least violation first, nothing
    proven infeasible yet) the one QP as it is may then be tried only once from its warm start (a
    proof of infeasibility costs DAQP milliseconds), and when that attempt does not settle the tick the
    level is frozen at the first QP's violation — the rows above it met, the level no better than
    the least violation known and no worse than the first QP found."""
    from lexstack.runtime.hqp import relaxed, solver as solver_module
    monkeypatch.setattr(relaxed, "REFINE_ITERATIONS", 1)
    attempts = []
    single = solver_module.HQPSolver._single_qp

    def recorded(self, problem, t0, bounds=None, once=False, least_distance=True, guess=None, memo=None):
        attempts.append((bounds is None, once))
        return single(self, problem, t0, bounds=bounds, once=once, least_distance=least_distance, guess=guess,
                      memo=memo)
    monkeypatch.setattr(solver_module.HQPSolver, "_single_qp", recorded)
    for n, levels, least, _cascade in _recorded(name):
        attempts.clear()
        solver = HQPSolver("daqp", backup=None)
        first = relaxed.LeastViolation()
        balance = next(k for k, lv in enumerate(levels) if lv.name == "balance")
        above = levels[:balance]
        rows = tuple(np.concatenate([getattr(lv, f) for lv in above]) for f in ("A", "lb", "ub", "eq"))
        w_first = first.solve(solver.backend, rows, levels[balance], balance)
        solver.solve_levels(levels, n)
        # a tick the predictor calls relaxed starts with the least violation, nothing proven infeasible
        solver.predictor.threshold = -np.inf
        attempts.clear()
        result = solver.solve_levels(levels, n)
        assert solver.predictor.predicted
        assert solver.least_violation.unrefined >= 2 and solver.cascade_ticks == 0
        assert attempts and all(once for as_is, once in attempts if as_is), attempts
        assert result.status == "relaxed"
        for level in above:
            y = level.A @ result.x
            assert np.maximum(y - level.ub, level.lb - y).max() <= 1e-6 * (1 + np.abs(y).max()), level.name
        got = _squared(levels[balance], result.x)
        # no worse than the first QP's violation, within the frozen rows' widening (FREEZE_TOL)
        widened = np.abs(w_first) + FREEZE_TOL * (1 + np.abs(w_first))
        assert least * (1 - 1e-6) <= got <= float(widened @ widened), (got, least)


@pytest.mark.parametrize("name", ["robust", "balance"])
def test_the_frozen_qp_started_from_the_least_violation_qps_rows_gives_the_same_x(name):
    """On the recorded relaxed Talos ticks the frozen QP started from the least-violation QP's
    multipliers (relax's guess: its active rows, on their sides) gives the x it gives from nothing,
    and from a guess with every side reversed: a start changes the active-set path, never the
    answer."""
    from lexstack.compiler.tick_problem import TickProblem
    from lexstack.runtime.hqp.relaxed import LeastViolation, relax
    for n, levels, _least, _cascade in _recorded(name):
        problem = TickProblem.of_levels(levels, n)
        frozen = relax(HQPSolver("daqp", backup=None).backend, LeastViolation(), levels, problem.above)
        assert frozen is not None and np.count_nonzero(frozen[3]) > 0
        answers = []
        for guess in (None, frozen[3], -frozen[3]):
            result, _ = HQPSolver("daqp", backup=None)._single_qp(problem, 0.0, bounds=frozen[:2],
                                                                  least_distance=False, guess=guess)
            answers.append(result.x)
        for x in answers[1:]:
            np.testing.assert_allclose(x, answers[0], atol=1e-9 * (1 + np.abs(answers[0]).max()))


def test_a_met_level_whose_attempt_gives_up_is_answered_by_the_one_qp(monkeypatch):
    """Every warm-started attempt at the one QP gives up (1 iteration): a tick whose levels can all be
    met goes to the least-violation QP, which finds them met, and is then answered by the one QP
    solved with H from the least-violation QP's rows — its rows met exactly (not the frozen QP's
    answer, whose rows are widened by FREEZE_TOL), the x a solver without that path gives."""
    from lexstack.runtime.hqp import daqp_backend, solver as solver_module
    monkeypatch.setattr(daqp_backend, "ONCE_ITERATIONS", 1)
    relaxed_ticks = []
    relax = solver_module.relax

    def counted(*args, **kwargs):
        out = relax(*args, **kwargs)
        relaxed_ticks.append(out is not None and not out[2])      # the least violation found every level met
        return out
    monkeypatch.setattr(solver_module, "relax", counted)
    rng = np.random.default_rng(3)
    n, m_hard, m_ineq, m_task = 40, 6, 80, 12
    A_eq, A_in, A_task = rng.normal(size=(m_hard, n)), rng.normal(size=(m_ineq, n)), rng.normal(size=(m_task, n))
    x_feasible = rng.normal(size=n)
    solver = HQPSolver("daqp", backup=None)
    reference = HQPSolver("clarabel", optimistic=False, backup=None)
    for tick in range(30):
        shift = 0.6 * np.sin(0.3 * tick + np.arange(m_ineq))
        centre = A_in @ x_feasible
        lb, ub = centre - 0.2 - np.abs(shift), centre + 0.05 + shift * (shift > 0)
        target = rng.normal(size=m_task) * 3
        levels = [LevelProblem(A_eq, A_eq @ x_feasible, A_eq @ x_feasible, np.ones(m_hard, bool), True, "hard"),
                  LevelProblem(A_in, lb, ub, np.zeros(m_ineq, bool), False, "limits"),
                  LevelProblem(A_task, target, target, np.ones(m_task, bool), False, "task")]
        got = solver.solve_levels(levels, n)
        ref = reference.solve_levels(levels, n)
        assert got.status == "ok" and solver.cascade_ticks == 0
        assert max(np.abs(violation(lv, got.x)).max() for lv in levels[:2]) <= 1e-9
        np.testing.assert_allclose(got.x, ref.x, atol=1e-5 * (1 + np.abs(ref.x).max()))
    assert sum(relaxed_ticks) >= 3, relaxed_ticks
