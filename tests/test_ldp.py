"""The last level's objective in least-distance form: the compiled inverse Cholesky factor, the
frame Jacobians' structural zeros it relies on, and the solver's use of it."""
from __future__ import annotations

import casadi as ca
import numpy as np
import pytest
from hypothesis import given, settings, strategies as st

from lexstack.compiler import lowering, records
from lexstack.compiler.inputs import TickInputs
from lexstack.compiler.ldp import FACTOR_PIVOT_RATIO, factor_check, factor_usable, inverse_cholesky_factor
from lexstack.compiler.stack import compile_spec
from lexstack.compiler.tick_problem import TickProblem
from lexstack.runtime.hqp import HQPSolver, LevelProblem

from test_balance_properties import random_state, stacks


@settings(max_examples=80, deadline=None)
@given(seed=st.integers(0, 2**31 - 1), n=st.integers(1, 14), m=st.integers(0, 10),
       density=st.sampled_from([0.05, 0.3, 1.0]), eps=st.sampled_from([1e-12, 1e-8, 1e-3, 1.0]),
       scale=st.sampled_from([1e-3, 1.0, 1e3]))
def test_the_factor_is_the_inverse_of_numpys_cholesky_factor(seed, n, m, density, eps, scale):
    """R⁻¹ of H = LᵀL + ε I for a structurally sparse L (symbols where the mask is set), against
    numpy's Cholesky factor of the evaluated H: from rank-deficient LᵀL with ε 1e-12 to dense."""
    rng = np.random.default_rng(seed)
    mask = rng.random((m, n)) < density
    L = ca.SX(m, n)
    symbols = []
    for r, c in zip(*np.nonzero(mask)):
        s = ca.SX.sym(f"l{r}_{c}")
        L[r, c] = s
        symbols.append(s)
    H = ca.mtimes(L.T, L) + eps * ca.SX.eye(n)
    X = inverse_cholesky_factor(H)
    f = ca.Function("f", [ca.vertcat(*symbols) if symbols else ca.SX(0, 1)], [ca.densify(X), ca.densify(H)])
    Xv, Hv = (np.array(a) for a in f(rng.normal(scale=scale, size=len(symbols))))
    assert np.all(np.tril(Xv, -1) == 0.0), "R⁻¹ is upper triangular"
    oracle = np.linalg.inv(np.linalg.cholesky(Hv).T)
    cond = np.linalg.cond(Hv)
    np.testing.assert_allclose(Xv, oracle, atol=1e-13 * cond * np.abs(oracle).max())
    np.testing.assert_allclose(Xv.T @ Hv @ Xv, np.eye(n), atol=1e-12 * cond)


def test_a_non_square_matrix_is_refused():
    with pytest.raises(ValueError, match="square"):
        inverse_cholesky_factor(ca.SX.sym("H", 2, 3))


def _pinocchios_frame_jacobians(monkeypatch):
    """Frame Jacobians read whole from pinocchio's getFrameJacobian (a parameter per frame)."""
    def read(self, frame, p):           # p unused: pinocchio's Jacobian is whole
        return self.param(f"frame_{frame}_J", 6, self.nv, records.FrameQuantity(frame, "J"), f"Jacobian of {frame}")
    monkeypatch.setattr(lowering.LoweringContext, "frame_jacobian", read)


@pytest.mark.parametrize("seed", [0, 1, 2])
@pytest.mark.parametrize("spec_name", ["robust", "classic"])
def test_frame_jacobians_built_from_the_joints_give_pinocchios_rows(seed, spec_name, monkeypatch):
    """The torque stack whose frame Jacobians are built from the joints' world Jacobians (with
    structural zeros off the frame's chain) gives the rows of one that reads each frame's Jacobian
    from pinocchio's getFrameJacobian, on random states: a wrong lever arm or a missed joint of
    the support would change the contact and reach rows."""
    c = stacks()
    robot, spec = c["robot"], c["spec"]
    built = c[spec_name]
    _pinocchios_frame_jacobians(monkeypatch)
    whole = compile_spec(spec if spec_name == "robust" else c["classic_spec"], robot)
    assert built.flat.n_instructions() < whole.flat.n_instructions()
    assert not any(p.name.endswith("_J") and p.name != "J_com" for p in built.params)
    got = []
    for compiled in (built, whole):
        _, rows = _tick(compiled, robot, seed, 1.0)
        got.append([(r.A.copy(), r.lb.copy(), r.ub.copy()) for r in rows])
    for a, b in zip(*got):
        for x, y in zip(a, b):
            np.testing.assert_allclose(x, y, rtol=1e-10, atol=1e-10)


def _tick(compiled, robot, seed, v_scale=0.2):
    q, v = random_state(robot, seed)
    v *= v_scale
    n = robot.n_actuated
    refs = {"initial": (robot.posture("half_sitting")[7:], np.zeros(n))}
    targets = {"target": (np.array([0.4, -0.3, 0.8]), np.eye(3))}
    ti = TickInputs(compiled, robot)
    ti.reset(q)
    rows = ti.evaluate(q, v, {}, refs, targets)
    return ti.rows, rows


@settings(max_examples=10, deadline=None)
@given(seed=st.integers(0, 2**31 - 1))
def test_the_compiled_factor_factorises_the_last_levels_objective(seed):
    """The evaluator's R⁻¹ against numpy's Cholesky factor of LᵀL + ε I, L the last level's rows
    as evaluated on a random Talos state (not the compiled normal equations: an oracle of its own)."""
    c = stacks()
    ev, rows = _tick(c["robust"], c["robot"], seed)
    assert ev.factor is not None and ev.factor.flags.c_contiguous and ev.factor_usable()
    L = rows[-1].A
    H = L.T @ L + c["robust"].damping * np.eye(L.shape[1])
    oracle = np.linalg.inv(np.linalg.cholesky(H).T)
    np.testing.assert_allclose(ev.factor, oracle, atol=1e-9 * np.abs(oracle).max())
    assert factor_usable(ev.factor)


@settings(max_examples=15, deadline=None)
@given(seed=st.integers(0, 2**31 - 1), v_scale=st.sampled_from([0.0, 0.2, 1.0]))
def test_the_least_distance_form_gives_the_hierarchys_solution(seed, v_scale):
    """DAQP on the least-distance form (u = R x) and DAQP on H give the same status, and where one QP
    solves the hierarchy the same x and violations, and Clarabel on the levels alone the same
    optimum; states with v × 1 relax a level. A relaxed tick's answer is compared with the exact
    cascade in tests/test_relaxed_tick.py: here only its hard levels, which every path meets (the
    frozen one QP's thin band can read infeasible from one start and not from another, and the
    cascade then answers: the two forms need not agree there)."""
    c = stacks()
    compiled = c["robust"]
    ev, rows = _tick(compiled, c["robot"], seed, v_scale)
    eps = compiled.damping
    ldp = HQPSolver("daqp", damping=eps, backup=None)
    plain = HQPSolver("daqp", damping=eps, backup=None)
    oracle = HQPSolver("clarabel", damping=eps, backup=None)
    a = ldp.solve(ev.problem)
    b = plain.solve(TickProblem(rows, compiled.n, ev.stacked, ev.normal))
    copies = [LevelProblem(r.A.copy(), r.lb.copy(), r.ub.copy(), r.eq, r.hard, r.name) for r in rows]
    o = oracle.solve_levels(copies, compiled.n)
    assert a.status == b.status == o.status
    if a.status == "ok":
        np.testing.assert_allclose(a.x, b.x, atol=1e-6 * (1 + np.abs(b.x).max()))
        np.testing.assert_allclose(a.violations, b.violations, rtol=1e-6, atol=1e-9)
        # one QP, which the least-distance form solves: Clarabel's optimum of the last level (its x
        # is not compared: ε 1e-8 leaves directions whose x an interior-point tolerance does not fix)
        np.testing.assert_allclose(a.violations, o.violations, rtol=1e-6, atol=1e-9)
    else:
        for result in (a, b):
            assert all(v <= 1e-10 for v, r in zip(result.violations, rows) if r.hard)


def _factors_at_the_edges(n):
    """Factors on either side of the pivot test: (R⁻¹, usable)."""
    edge = 1.0 / np.sqrt(FACTOR_PIVOT_RATIO)
    out = []
    for scale, usable in ((0.99, True), (1.01, False)):     # 1 / R_00 against the others' 1
        X = np.eye(n)
        X[0, 0] = edge * scale
        out.append((X, usable))
    for value in (np.nan, np.inf, 0.0, -1.0):
        X = np.eye(n)
        X[n // 2, n // 2] = value
        out.append((X, False))
    X = np.eye(n)
    X[0, n - 1] = np.nan                                    # an entry off the diagonal
    out.append((X, False))
    X = np.triu(np.random.default_rng(0).normal(size=(n, n))) + 3 * np.eye(n)
    out.append((X, True))
    return out


def test_the_compiled_factor_check_is_the_numeric_one_at_the_edges():
    """factor_check (the compiled function's flag) and factor_usable (numpy) accept and refuse the
    same factors: the pivot ratio just inside and outside the tolerance, NaN, ±inf, 0 and negative
    pivots, a NaN off the diagonal."""
    n = 5
    X = ca.SX.sym("X", n, n)
    check = ca.Function("check", [X], [factor_check(X)])
    for value, usable in _factors_at_the_edges(n):
        assert factor_usable(value) is usable
        assert float(check(value)) == (1.0 if usable else 0.0)


def test_a_factor_that_fails_its_check_is_not_handed_to_the_solver(monkeypatch):
    """A stack whose damping is too small for a factor with pivots within the tolerance: the
    evaluator says so, and the controller solves with H (no factor), as a solver without one."""
    import dataclasses
    from lexstack.runtime.controller import Controller, RobotState
    c = stacks()
    spec = dataclasses.replace(c["spec"], control=dataclasses.replace(c["spec"].control, damping=1e-200))
    compiled = compile_spec(spec, c["robot"])
    controller = Controller(compiled, c["robot"])
    given = []
    solve = controller.solver.solve
    monkeypatch.setattr(controller.solver, "solve",
                        lambda problem: given.append(problem.factor_for(controller.solver.damping)) or solve(problem))
    q, v = random_state(c["robot"], 4)
    controller.step(RobotState(q, 0.2 * v))
    assert controller.tick_inputs.rows.factor is not None and not controller.tick_inputs.rows.factor_usable()
    assert given == [None]
    q, v = random_state(c["robot"], 4)
    usual = Controller(c["robust"], c["robot"])
    usual.step(RobotState(q, 0.2 * v))
    assert usual.tick_inputs.rows.factor_usable()


def test_the_solver_takes_the_factor_it_is_given():
    """The least-distance path is the one taken: a factor of another H (the identity) changes x."""
    c = stacks()
    compiled = c["robust"]
    ev, rows = _tick(compiled, c["robot"], 3)
    n = compiled.n
    want = HQPSolver("daqp", damping=compiled.damping, backup=None).solve(ev.problem)
    wrong = HQPSolver("daqp", damping=compiled.damping, backup=None).solve(
        TickProblem(rows, n, ev.stacked, ev.normal, np.eye(n), None, compiled.damping))
    assert np.abs(wrong.x - want.x).max() > 1e-3 * (1 + np.abs(want.x).max())


@pytest.mark.parametrize("spec_name", ["talos_robust.stack.yaml", "ur5_skin.stack.yaml"])
def test_the_flat_functions_runs_and_constants_are_the_named_functions_rows(spec_name):
    """The flat function returns only the non-constant entries, each run where it goes, over
    constants written once: on random parameters its rows are the named function's (which is
    built from the same expressions without that split), twice in a row (the constants stay)."""
    from conftest import SPECS
    from lexstack.compiler.resolve import resolve
    from lexstack.dsl import load_spec
    spec = load_spec(SPECS / spec_name)
    compiled = compile_spec(spec, resolve(spec))
    assert sum(b - a for a, b in compiled.flat_runs) < compiled.n_out
    assert np.count_nonzero(compiled.flat_constants) > 0
    rng = np.random.default_rng(5)
    for _ in range(2):
        p = rng.normal(size=compiled.n_params)
        rows = compiled.evaluate_flat(p)
        args = [p[a:b].reshape((slot.rows, slot.cols), order="F")
                for slot, (a, b) in ((slot, compiled.param_offsets[slot.name]) for slot in compiled.params)]
        named = compiled.function.call(args)
        for k, r in enumerate(rows):
            np.testing.assert_array_equal(r.A, np.asarray(named[3 * k]))
            np.testing.assert_array_equal(r.lb, np.asarray(named[3 * k + 1]).ravel())
            np.testing.assert_array_equal(r.ub, np.asarray(named[3 * k + 2]).ravel())


@pytest.mark.parametrize("spec_name", ["robust", "classic"])
def test_the_warm_started_solve_follows_a_drifting_state(spec_name):
    """One solver over 25 ticks of a drifting Talos state (the least-distance form, its daqp.Model
    kept from tick to tick and started from its last working set) gives each tick the x of a
    fresh solver on H, and the multipliers it keeps per row make x a KKT point of the rows above
    the last level: (LᵀL + εI) x − Lᵀb + Aᵀλ = 0, λ > 0 only at an upper bound, λ < 0 at a lower."""
    c = stacks()
    compiled, robot = c[spec_name], c["robot"]
    q0, v0 = random_state(robot, 11)
    v0 *= 0.1
    n_act = robot.n_actuated
    refs = {"initial": (robot.posture("half_sitting")[7:], np.zeros(n_act))}
    targets = {"target": (np.array([0.4, -0.3, 0.8]), np.eye(3))}
    ti = TickInputs(compiled, robot)
    ti.reset(q0)
    eps = compiled.damping
    warm = HQPSolver("daqp", damping=eps, backup=None)
    kept, checked = 0, 0
    for k in range(25):
        q, v = q0.copy(), v0.copy()
        q[7:] += 0.004 * k * np.sin(np.arange(n_act))
        v[6:] += 0.05 * np.cos(0.4 * k + np.arange(n_act))
        rows = ti.evaluate(q, v, {}, refs, targets)
        ev = ti.rows
        model = warm.backend._kept[3] if warm.backend._kept is not None else None
        a = warm.solve(ev.problem)
        b = HQPSolver("daqp", damping=eps, backup=None).solve(TickProblem(rows, compiled.n, ev.stacked, ev.normal))
        assert a.status == b.status
        np.testing.assert_allclose(a.x, b.x, atol=1e-6 * (1 + np.abs(b.x).max()))
        kept += model is not None and warm.backend._kept is not None and warm.backend._kept[3] is model
        if a.status != "ok" or warm.screened.warm is None or warm.screened.warm.duals is None:
            continue
        L, target = rows[-1].A, rows[-1].lb
        above = ev.stacked[0].shape[0] - L.shape[0]          # the rows above the last level
        A, lb, ub, eq = (r[:above] for r in ev.stacked)
        lam, x = np.zeros(above), a.x
        lam[warm.screened.warm.rows] = warm.screened.warm.duals
        residual = (L.T @ (L @ x - target) + eps * x + A.T @ lam)
        assert np.abs(residual).max() <= 1e-6 * (1 + np.abs(L.T @ target).max())
        y = A @ x
        scale = 1.0 + np.abs(y)
        assert not ((lam > 0) & ~eq & (ub - y > 1e-6 * scale)).any()
        assert not ((lam < 0) & ~eq & (y - lb > 1e-6 * scale)).any()
        checked += 1
    assert kept >= 10, "the model must be kept across ticks for this test to mean anything"
    assert checked >= 10
