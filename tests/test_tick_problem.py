"""The compiled stack's output layout as one value, the tick problem the solver takes (its memory
keyed on the problem's structure, not on which arrays it is handed), and the typed records of
references and contacts a compiled stack carries (saved and loaded as they are)."""
from __future__ import annotations

import casadi as ca
import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from lexstack.compiler.stack import CompiledStack
from lexstack.compiler.stack_records import (ContactRecord, CycleRecord, PlannedRecord, PostureRecord, TargetRecord,
                                             TrajectoryRecord)
from lexstack.compiler.tick_problem import OutputLayout, TickProblem
from lexstack.runtime.controller import RobotState, load
from lexstack.runtime.hqp import HQPSolver, LevelProblem

from conftest import SPECS
from test_balance_properties import random_state, stacks


def test_the_layout_is_the_vector_the_flat_function_fills():
    """Every block of the layout read from the evaluated vector is the named function's output of
    the same parameters (A, bounds, torque map) or what it must be (LᵀL and Lᵀb of the last level
    computed here from its rows, R⁻¹ factorising LᵀL + ε I), on a random Talos state."""
    c = stacks()
    compiled = c["robust"]
    q, v = random_state(c["robot"], 5)
    from lexstack.compiler.inputs import TickInputs
    ti = TickInputs(compiled, c["robot"])
    ti.reset(q)
    refs = {"initial": (c["robot"].posture("half_sitting")[7:], np.zeros(c["robot"].n_actuated))}
    targets = {"target": (np.array([0.4, -0.3, 0.8]), np.eye(3))}
    values = ti.values(q, v, {}, refs, targets)
    ev = compiled.evaluator()
    ev.evaluate(compiled.pack(values))
    named = compiled.function(*[values[p.name] for p in compiled.params])
    layout = compiled.layout
    assert layout.names() == ("A", "lb", "ub", "tau_A", "tau_b", "normal_H", "normal_g", "factor", "factor_linear",
                              "checks")
    k = len(compiled.levels)
    A = np.vstack([np.asarray(named[3 * i]) for i in range(k)])
    np.testing.assert_allclose(layout.view(ev.out, "A"), A, atol=1e-12)
    ub = np.concatenate([np.ravel(named[3 * i + 2]) for i in range(k)])
    np.testing.assert_allclose(layout.view(ev.out, "ub"), ub)
    np.testing.assert_allclose(layout.view(ev.out, "tau_A"), np.asarray(named[3 * k]), atol=1e-12)
    L, b = np.asarray(named[3 * k - 3]), np.ravel(named[3 * k - 2])
    np.testing.assert_allclose(layout.view(ev.out, "normal_H"), L.T @ L, rtol=1e-9, atol=1e-9)
    np.testing.assert_allclose(layout.view(ev.out, "normal_g"), L.T @ b, rtol=1e-9, atol=1e-9)
    R_inv = layout.view(ev.out, "factor")
    H = L.T @ L + compiled.damping * np.eye(compiled.n)
    np.testing.assert_allclose(R_inv.T @ H @ R_inv, np.eye(compiled.n), atol=1e-6)
    assert layout.size == compiled.n_out == ev.out.size
    assert ev.problem.rows_finite() and ev.problem.factor_usable()
    # the stacked A is written row by row: every level's rows, and the rows above the last, are
    # contiguous row blocks of the buffer (what the solver's products and row selections read)
    assert all(lv.A.flags.c_contiguous for lv in ev.levels) and ev.problem.above[0].flags.c_contiguous
    assert np.shares_memory(ev.problem.above[0], ev.out)


@settings(max_examples=200, deadline=None, derandomize=True)
@given(st.lists(st.booleans(), min_size=0, max_size=60), st.integers(min_value=0, max_value=10))
def test_merged_runs_cover_every_varying_entry_and_no_gap_wider_than_allowed(variable, gap):
    """The flat function's runs: every non-constant entry in exactly one run, runs in order and apart
    by more than ``gap`` constants, each run starting and ending on a non-constant entry."""
    from lexstack.compiler.stack import _merged_runs
    v = np.array(variable, dtype=bool)
    starts = np.flatnonzero(v & ~np.r_[False, v[:-1]])
    stops = np.flatnonzero(v & ~np.r_[v[1:], False]) + 1
    runs = _merged_runs(starts, stops, gap)
    covered = np.zeros(v.size, dtype=int)
    for a, b in runs:
        covered[a:b] += 1
        assert v[a] and v[b - 1]
    assert (covered[v] == 1).all() and (covered <= 1).all()
    assert all(c - b > gap for (_, b), (c, _) in zip(runs, runs[1:]))


def test_runs_are_merged_only_when_there_are_many():
    """The 8-cell UR5's non-constant entries come in fewer than MERGE_MIN_RUNS runs: each its own
    output, no constant written by the function (its rows' structural zeros between them); robust Talos's
    come in more, merged to runs more than RUN_GAP constants apart. Either way the rows are the
    evaluator's (the layout tests above)."""
    from lexstack.compiler.stack import MERGE_MIN_RUNS, RUN_GAP
    ur5 = load(SPECS / "ur5_skin.stack").compiled
    assert 4 < len(ur5.flat_runs) <= MERGE_MIN_RUNS
    talos = stacks()["robust"]
    runs = talos.flat_runs
    assert len(runs) > 4 and all(c - b > RUN_GAP for (_, b), (c, _) in zip(runs, runs[1:]))
    # unmerged, the runs hold only the entries the parameters move (152), not the structural zeros
    # between them (the four merged runs wrote 314 entries)
    assert sum(b - a for a, b in ur5.flat_runs) < 200


def test_the_layout_refuses_blocks_it_does_not_hold():
    """A block missing from the flat function's pieces, an extra one or one of another size is an
    error when the function is assembled, not a vector read at the wrong offsets."""
    levels = [LevelProblem(np.zeros((2, 3)), np.zeros(2), np.zeros(2), np.array([True, True]), False, "task")]
    layout = OutputLayout.of(levels, 3, "velocity", 3, 1e-8)
    assert layout.names() == ("A", "lb", "ub", "normal_H", "normal_g", "checks")
    pieces = {b.name: ca.SX.zeros(b.size, 1) for b in layout.blocks}
    assert len(layout.assemble(pieces)) == len(layout.blocks)
    with pytest.raises(ValueError, match="not the layout's"):
        layout.assemble({k: v for k, v in pieces.items() if k != "normal_g"})
    with pytest.raises(ValueError, match="not the layout's"):
        layout.assemble({**pieces, "tau_A": ca.SX.zeros(9, 1)})
    with pytest.raises(ValueError, match="has 5 entries"):
        layout.assemble({**pieces, "lb": ca.SX.zeros(5, 1)})
    with pytest.raises(KeyError, match="no block 'factor'"):
        layout.block("factor")


def _random_levels(rng, n: int, scale: float):
    A1 = rng.normal(size=(12, n))
    centre = A1 @ rng.normal(size=n)
    limits = LevelProblem(A1, centre - scale, centre + scale, np.zeros(12, bool), False, "limits")
    A2 = rng.normal(size=(n, n))
    b2 = A2 @ rng.normal(size=n) * 3
    return [limits, LevelProblem(A2, b2, b2.copy(), np.ones(n, bool), False, "task")]


def test_the_solvers_memory_follows_the_structure_not_the_arrays():
    """One solver handed problems of two structures in turn, each from arrays of its own every
    time (no array is ever the one of before), gives each tick the answer a fresh solver gives."""
    rng = np.random.default_rng(8)
    shared = HQPSolver("daqp", backup=None)
    for tick in range(40):
        n = 6 if tick % 3 else 9
        levels = _random_levels(rng, n, 0.05 + 0.5 * (tick % 4))
        problem = TickProblem.of_levels([LevelProblem(lv.A.copy(), lv.lb.copy(), lv.ub.copy(), lv.eq.copy(), lv.hard,
                                                      lv.name) for lv in levels], n)
        got = shared.solve(problem)
        want = HQPSolver("daqp", backup=None).solve(TickProblem.of_levels(levels, n))
        assert got.status == want.status
        np.testing.assert_allclose(got.x, want.x, atol=1e-8 * (1 + np.abs(want.x).max()))


def test_two_controllers_of_one_stack_share_a_solver_structure_not_its_rows():
    """Two controllers of one compiled stack have tick problems of the same structure but their own
    rows: a solver that keyed its memory on the structure alone would still answer each from its
    own rows (the memory changes the start, never the answer)."""
    a = load("talos_balance.stack.yaml")
    b = load("talos_balance.stack.yaml")
    pa, pb = a.tick_inputs.rows.problem, b.tick_inputs.rows.problem
    assert pa.structure == pb.structure and pa.stacked[0] is not pb.stacked[0]
    q0 = a.robot.posture("half_sitting")
    shared = HQPSolver("daqp", damping=a.compiled.damping, backup=None)
    rng = np.random.default_rng(2)
    for tick in range(6):
        for c, p in ((a, pa), (b, pb)):
            q = q0.copy()
            q[7:] += 0.01 * rng.normal(size=q.size - 7)
            c.step(RobotState(q, np.zeros(c.robot.nv)))
            got = shared.solve(p)
            want = HQPSolver("daqp", damping=a.compiled.damping, backup=None).solve(p)
            assert got.status == want.status
            np.testing.assert_allclose(got.x, want.x, atol=1e-6 * (1 + np.abs(want.x).max()))


def test_references_and_contacts_are_typed_records_saved_as_they_are(tmp_path):
    """Every reference kind and the contacts of a bundled stack are records of their type, and a
    saved stack loads the same records."""
    kinds = {}
    for spec in ("ur5_pickplace.stack", "ur5_pickplace_damper.stack", "fr3_trajectory.stack", "fr3_velocity.stack",
                 "talos_balance.stack.yaml", "solo12_balance.stack.yaml"):
        compiled = load(spec).compiled
        for record in (*compiled.references.values(), *compiled.contacts.values()):
            kinds[type(record)] = record
        compiled.save(tmp_path / spec)
        again = CompiledStack.load(tmp_path / spec)
        assert again.references == compiled.references
        assert again.contacts == compiled.contacts
    assert {PlannedRecord, CycleRecord, TrajectoryRecord, PostureRecord, TargetRecord, ContactRecord} <= set(kinds)
    assert issubclass(PlannedRecord, CycleRecord) and issubclass(CycleRecord, TrajectoryRecord)
    point = [c for c in load("solo12_balance.stack.yaml").compiled.contacts.values() if c.point]
    assert point and all(c.normal is not None and len(c.corners) == 1 for c in point)


def test_a_fixed_normal_equation_is_one_no_evaluation_changes_and_solves_as_a_fresh_one():
    """``normal_fixed`` (LᵀL written once by the compiled function) holds exactly when LᵀL is the same
    for any parameters: on the UR5's posture level (selection rows) it is, on Talos's (the hands'
    and CoM rows) it is not — checked by evaluating random parameter vectors, not by the runs the
    flag is read from. The solver's H made once from it gives the x of an H made every tick."""
    rng = np.random.default_rng(7)
    ur5 = load(SPECS / "ur5_skin.stack").compiled
    talos = stacks()["robust"]
    for compiled, fixed in ((ur5, True), (talos, False)):
        ev = compiled.evaluator()
        assert ev.problem.normal_fixed is fixed
        seen = []
        for _ in range(5):
            ev.evaluate(rng.normal(size=compiled.n_params))
            seen.append(ev.normal[0].copy())
        assert all(np.array_equal(seen[0], H) for H in seen[1:]) is fixed
    ctl = load(SPECS / "ur5_skin.stack")
    q = ctl.robot.neutral()
    ctl.reset(RobotState(q, np.zeros(ctl.robot.nv)))
    problem = ctl.tick_inputs.rows.problem
    for k in range(20):
        ctl.tick_inputs.evaluate(q + rng.normal(scale=0.3, size=q.size), np.zeros(q.size),
                                 {"skin": rng.uniform(0.0, 0.07, 8)}, ctl.references.joint_refs(0.1 * k), {})
        fresh = TickProblem(problem.levels, problem.n, problem.stacked, problem.normal)
        assert not fresh.normal_fixed
        x_kept = HQPSolver("daqp").solve(problem).x
        x_fresh = HQPSolver("daqp").solve(fresh).x
        assert x_kept is not None and np.array_equal(x_kept, x_fresh)


def test_a_parameter_marked_unread_changes_no_row_and_a_read_one_does():
    """CompiledStack.params_read against evaluations: random values in an unread parameter's slot
    leave every output entry as it was, bit for bit; a read one's change some entry (UR5: the joint
    velocities and the trajectory's velocity are unread; Talos: a target's rotation and a velocity)."""
    rng = np.random.default_rng(11)
    ur5 = load(SPECS / "ur5_skin.stack").compiled
    for compiled, unread in ((ur5, {"v", "ref_trajectory_v"}), (stacks()["robust"], None)):
        read = compiled.params_read
        names = {p.name for p, r in zip(compiled.params, read) if not r}
        assert names and (unread is None or names == unread)
        ev = compiled.evaluator()
        base = rng.uniform(-0.5, 0.5, size=compiled.n_params)
        ev.evaluate(base)
        before = ev.out.copy()
        for index, param in enumerate(compiled.params):
            a, b = compiled.param_offsets[param.name]
            changed = False
            for _ in range(3):
                p = base.copy()
                p[a:b] += rng.normal(scale=0.3, size=b - a)
                ev.evaluate(p)
                changed |= not np.array_equal(ev.out, before, equal_nan=True)
            assert changed is read[index], param.name


def test_evaluate_without_the_unread_parameters_gives_the_rows_pack_gives():
    ctl = load(SPECS / "ur5_skin.stack")
    rng = np.random.default_rng(3)
    q = ctl.robot.neutral()
    ctl.reset(RobotState(q, np.zeros(ctl.robot.nv)))
    ti, compiled = ctl.tick_inputs, ctl.compiled
    other = compiled.evaluator()
    for k in range(10):
        args = (q + rng.normal(scale=0.3, size=q.size), rng.normal(size=q.size), {"skin": rng.uniform(0.0, 0.07, 8)},
                {"trajectory": (rng.normal(size=q.size), rng.normal(size=q.size))}, {})
        other.evaluate(ti.pack(*args).copy())
        ti.rows.packed[:] = np.nan           # what evaluate does not fill stays unknown
        ti.evaluate(*args)
        assert np.array_equal(ti.rows.out, other.out)
