"""The cascade's least violation of an inequality level with more rows to relax than variables
(runtime/hqp/violated_set.py): the least squares over the violated rows,
against the slack form solved whole by an interior-point method, on random levels whose rows are
mostly violated at the start; and the structure that keeps a skin of hundreds of cells cheap —
on a relaxed UR5 tick with a 320-cell ring no QP has a variable per row, and a small problem's
relaxed tick is the cascade's (exact at that size), not the least-violation QP's."""
from __future__ import annotations

import math

import numpy as np
import pytest

import lexstack
from lexstack.compiler.tick_problem import TickProblem
from lexstack.runtime.controller import RobotState
from lexstack.runtime.hqp import HQPSolver, LevelProblem, violation
from lexstack.runtime.hqp import cascade as cascade_module
from lexstack.runtime.hqp import violated_set as violated_set_module
from lexstack.runtime.hqp.available import make_backend

from conftest import SPECS


def _squared(level, x):
    w = violation(level, x)
    return float(w @ w)


def _case(seed: int):
    """n variables in a box (hard), a soft level of m rows of which most ask for what the box cannot
    give (a x ≤ ub with ub below what any x in the box reaches on some rows), a least-squares task."""
    rng = np.random.default_rng(seed)
    n = int(rng.integers(2, 8))
    m = int(rng.integers(n + 1, 120))
    box = LevelProblem(np.vstack([np.eye(n), np.eye(n)]), np.concatenate([np.full(n, -1.0), np.full(n, -np.inf)]),
                       np.concatenate([np.full(n, np.inf), np.full(n, 1.0)]), np.zeros(2 * n, bool), True, "box")
    A = rng.normal(size=(m, n))
    reach = np.abs(A).sum(axis=1)                          # the most a x can be over the box
    ub = rng.uniform(-1.5, 0.5, size=m) * reach            # many below -reach: unmeetable
    two_sided = rng.random(m) < 0.2
    lb = np.where(two_sided, ub - rng.uniform(0.1, 1.0, m) * reach, -np.inf)
    soft = LevelProblem(A, lb, ub, np.zeros(m, bool), False, "soft")
    T = rng.normal(size=(n, n))
    t = rng.normal(size=n)
    task = LevelProblem(T, t, t.copy(), np.ones(n, bool), False, "task")
    return n, [box, soft, task]


def _oracle(n, box, soft):
    """min ½‖w‖² over the box and lb ≤ A x − w ≤ ub, whole, by Clarabel (interior point)."""
    m = soft.A.shape[0]
    H = np.diag(np.concatenate([np.zeros(n), np.ones(m)]))
    A = np.block([[box.A, np.zeros((box.A.shape[0], m))], [soft.A, -np.eye(m)]])
    z, ok = make_backend("clarabel").solve(H, np.zeros(n + m), A, np.concatenate([box.lb, soft.lb]),
                                           np.concatenate([box.ub, soft.ub]),
                                           np.zeros(A.shape[0], bool), definite=False)
    assert ok
    return _squared(soft, z[:n])


def test_the_violated_set_least_squares_is_the_slack_forms_answer(monkeypatch):
    """200 seeded random levels: the cascade's ‖w‖² of the soft level equals the interior-point
    oracle's to 1e-6 (relative), the box is met, and the violated-set iteration settles (no slack
    form) on at least 95 % of them; the task's residual is no worse than the slack form's own where
    that one ends (DAQP's slack form, semidefinite in n + m variables, fails on some), whose ‖w‖² is the
    oracle's too (the slack form screened: rows held inside their bounds until their multiplier says
    otherwise)."""
    settled = compared = relaxed = 0
    calls = []
    slack_qp = cascade_module.Cascade._slack_qp

    def counted(self, *args):
        calls.append(1)
        return slack_qp(self, *args)
    monkeypatch.setattr(cascade_module.Cascade, "_slack_qp", counted)
    for seed in range(200):
        n, levels = _case(seed)
        box, soft, task = levels
        calls.clear()
        got = HQPSolver("daqp", optimistic=False, backup=None).solve_levels(levels, n)
        settled += not calls
        assert got.x is not None
        relaxed += got.status == "relaxed"
        assert np.all(got.x >= -1 - 1e-9) and np.all(got.x <= 1 + 1e-9)
        want = _oracle(n, box, soft)
        assert abs(_squared(soft, got.x) - want) <= 1e-6 * (1 + want), (seed, _squared(soft, got.x), want)
        with monkeypatch.context() as m:
            m.setattr(violated_set_module, "VIOLATED_SET_ROUNDS", 0)       # the slack form alone
            slack = HQPSolver("daqp", optimistic=False, backup=None).solve_levels(levels, n)
        if slack.x is not None:      # the slack form whole is semidefinite in n + m variables: it can fail
            compared += 1
            assert abs(_squared(soft, slack.x) - want) <= 1e-6 * (1 + want), seed     # the screened slack form too
            assert _squared(task, got.x) <= _squared(task, slack.x) + 1e-6 * (1 + _squared(task, slack.x)), seed
    assert settled >= 190, settled
    assert compared >= 100 and relaxed >= 150, (compared, relaxed)


def _ring(cells: int, along: str = "rays"):
    text = (SPECS / "ur5_skin.stack").read_text().replace("cells 8,", f"cells {cells},", 1)
    if along == "normal":
        text = text.replace(", along rays)", ")", 1)
    return lexstack.load(text)


@pytest.mark.parametrize("along", ["normal", "rays"])
def test_a_relaxed_tick_of_a_320_cell_ring_has_no_variable_per_row(monkeypatch, along):
    """40 seeded random ticks of a 320-cell ring (the scaling benchmark's: q inside the joint limits,
    a joint reference 0.2 rad off, an obstacle 45-58 mm from the ring seen by the cells within 60°
    of it, a third of which relax the damper level), its damper rows along each cell's normal or
    along each of its 5 rays. No QP of a tick has more than 6 + 24 variables: the least-violation QP
    of a relaxed tick would have one per damper row (6 + 320 or 6 + 1,600), the slack form one per
    violated row (6 + 100 and more) — where the least squares over the violated rows cycles (the
    union of the cycle's sets settles it) or overshoots (the line search keeps it going down)."""
    sizes = []
    daqp_class = make_backend("daqp").__class__
    backend_solve, bounded = daqp_class.solve, daqp_class.solve_bounded

    def recorded(self, H, *args, **kwargs):
        sizes.append(H.shape[0])
        return backend_solve(self, H, *args, **kwargs)

    def recorded_bounded(self, H, *args, **kwargs):
        sizes.append(H.shape[0])
        return bounded(self, H, *args, **kwargs)
    monkeypatch.setattr(daqp_class, "solve", recorded)
    monkeypatch.setattr(daqp_class, "solve_bounded", recorded_bounded)
    c = _ring(320, along)
    robot = c.robot
    rng = np.random.default_rng(0)
    lo, hi = (np.asarray(x, dtype=float) for x in robot.position_limits())
    lo, hi = np.where(np.isfinite(lo), lo, -math.pi), np.where(np.isfinite(hi), hi, math.pi)
    margin = 0.1 * (hi - lo)
    th = 2 * math.pi * np.arange(320) / 320
    relaxed = big = 0
    for k in range(40):
        q = rng.uniform(lo + margin, hi - margin)
        if k == 0:
            c.reset(RobotState(q, np.zeros(6)))
        ref = np.clip(q + rng.normal(0, 0.2, q.size), lo, hi)
        th0, d0 = rng.uniform(0, 2 * math.pi), rng.uniform(0.045, 0.058)
        dth = np.abs((th - th0 + math.pi) % (2 * math.pi) - math.pi)
        d = np.full(320, math.inf)
        seen = dth < math.pi / 3
        d[seen] = d0 / np.cos(dth[seen])
        d[d >= 0.06] = math.inf
        sizes.clear()
        step = c.step(RobotState(q, np.zeros(6)), {"skin": d}, {"trajectory": ref}, time_s=k * c.dt)
        relaxed += step.status.name == "RELAXED"
        big += max(sizes) > 30          # the slack form decided
    assert relaxed >= 5 and c.solver.least_violation.solves == 0, relaxed
    assert big == 0, big


@pytest.mark.parametrize("n", [3, 24])
def test_a_small_problems_relaxed_tick_is_the_cascades(n):
    """Up to DAQP's exact semidefinite size the cascade takes a relaxed tick (its levels are exact
    there, in n variables); the least-violation QP is not tried."""
    rng = np.random.default_rng(n)
    a = rng.normal(size=n)
    conflict = LevelProblem(np.vstack([a, a]), np.array([-np.inf, 1.0]), np.array([0.0, np.inf]),
                            np.zeros(2, bool), False, "conflict")
    T = rng.normal(size=(n, n))
    t = rng.normal(size=n)
    solver = HQPSolver("daqp", backup=None)
    got = solver.solve_levels([conflict, LevelProblem(T, t, t.copy(), np.ones(n, bool), False, "task")], n)
    assert got.status == "relaxed" and solver.cascade_ticks == 1 and solver.least_violation.solves == 0
    assert _squared(conflict, got.x) == pytest.approx(0.5, rel=1e-6)


def _retreat_case(seed: int):
    """n variables in a box, a soft level of 100-600 rows that each ask to move away along a direction
    near one common direction (the cells of a ring around an obstacle), a least-squares task."""
    rng = np.random.default_rng(seed)
    n, m = int(rng.integers(2, 7)), int(rng.integers(100, 600))
    box = LevelProblem(np.vstack([np.eye(n), np.eye(n)]), np.concatenate([np.full(n, -1.0), np.full(n, -np.inf)]),
                       np.concatenate([np.full(n, np.inf), np.full(n, 1.0)]), np.zeros(2 * n, bool), True, "box")
    d0 = rng.normal(size=n)
    d0 /= np.linalg.norm(d0)
    A = d0 + rng.uniform(0.2, 1.5) * rng.normal(size=(m, n))
    A /= np.linalg.norm(A, axis=1, keepdims=True)
    ub = -rng.uniform(0.0, rng.uniform(0.5, 3.0), m)
    soft = LevelProblem(A, np.full(m, -np.inf), ub, np.zeros(m, bool), False, "soft")
    T = rng.normal(size=(n, n))
    t = rng.normal(size=n)
    return n, [box, soft, LevelProblem(T, t, t.copy(), np.ones(n, bool), False, "task")]


def test_a_violated_set_step_that_overshoots_is_shortened_to_the_same_answer():
    """300 seeded levels of rows that ask to move away along nearby directions: on some (6 of these
    300) the least squares of the few rows a step leaves violated goes far enough to violate many
    others (on a 1,000-cell ring: 2 rows, then 1,505, and 200 ms in the slack form); the line search
    shortens those steps. Where it did, the least violation is the interior-point oracle's."""
    shortened = 0
    for seed in range(300):
        n, levels = _retreat_case(seed)
        solver = HQPSolver("daqp", optimistic=False, backup=None)
        got = solver.solve_levels(levels, n)
        if not solver.cascade.violated_set.short_steps:
            continue
        shortened += 1
        box, soft, _ = levels
        want = _oracle(n, box, soft)
        assert abs(_squared(soft, got.x) - want) <= 1e-6 * (1 + want), (seed, _squared(soft, got.x), want)
        assert np.all(got.x >= -1 - 1e-9) and np.all(got.x <= 1 + 1e-9)
    assert shortened >= 5, shortened


def test_a_relaxed_small_tick_takes_no_qp_twice_and_its_rounds_mostly_none():
    """On the random relaxed levels above, solved the way a tick solves them (the one QP first): the
    cascade does not solve again the one QP the tick just proved infeasible, and the violated set's
    rounds take a QP only when their least-norm point leaves the box — the same x as a cascade that
    tries everything (to 1e-9), in fewer QPs."""
    backend_calls = []
    daqp = make_backend("daqp")
    kinds = (type(daqp).solve, type(daqp).solve_ldp)

    def counting(method):
        def wrapped(self, *args, **kwargs):
            backend_calls.append(1)
            return method(self, *args, **kwargs)
        return wrapped
    rounds = saved = 0
    squares = violated_set_module.ViolatedSet._squares
    for seed in range(60):
        n, levels = _case(seed)
        solver = HQPSolver("daqp", backup=None)
        with pytest.MonkeyPatch.context() as mp:
            mp.setattr(type(daqp), "solve", counting(kinds[0]))
            mp.setattr(type(daqp), "solve_ldp", counting(kinds[1]))
            counted_rounds = []
            mp.setattr(violated_set_module.ViolatedSet, "_squares",
                       lambda self, *a: (counted_rounds.append(1), squares(self, *a))[1])
            backend_calls.clear()
            got = solver.solve_levels(levels, n)
            ours = len(backend_calls)
            rounds += len(counted_rounds)
            saved += len(counted_rounds) - (solver.cascade.violated_set.solves)
            backend_calls.clear()
            full = HQPSolver("daqp", backup=None)
            full._single_qp(TickProblem.of_levels(levels, n), 0.0, once=True)
            x_full, _, _ = full.cascade.solve(levels, n, trial=True)
            theirs = len(backend_calls)
        if got.status != "relaxed":
            continue
        assert ours < theirs, (seed, ours, theirs)
        np.testing.assert_allclose(got.x, x_full, atol=1e-9 * (1 + np.abs(x_full).max()))
    assert rounds > 0 and saved > 0.5 * rounds, (rounds, saved)
