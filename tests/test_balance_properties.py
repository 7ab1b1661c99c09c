"""What the chapter 3 rows mean: robust bounds are sound, friction rows are the pyramid,
the equations of motion hold at the solution."""
from __future__ import annotations

import dataclasses
import math

import numpy as np
import pinocchio as pin
from hypothesis import assume, given, settings, strategies as st

from lexstack.compiler.inputs import TickInputs
from lexstack.compiler.resolve import moving_links, resolve
from lexstack.compiler.stack import compile_spec
from lexstack.dsl import load_spec
from lexstack.runtime.hqp import HQPSolver, LevelProblem, violation

from capture_point_rows import polygon_at
from conftest import SPECS

#: the default friction pyramid's faces are μ cos(π/4): its edges lie on the cone (friction_cone fit inscribed)
INSCRIBED = math.cos(math.pi / 4)

_cache = {}


def stacks():
    if not _cache:
        spec = load_spec(SPECS / "talos_robust.stack.yaml")
        robot = resolve(spec)
        classic = dataclasses.replace(spec, levels=tuple(
            dataclasses.replace(lv, tasks=tuple(dataclasses.replace(t, robust=()) if t.KIND == "capture_point" else t
                                                for t in lv.tasks)) for lv in spec.levels), uncertainties=())
        zero = dataclasses.replace(spec, uncertainties=tuple(dataclasses.replace(p, mass=0.0, com=0.0)
                                                             for p in spec.uncertainties))
        _cache.update(spec=spec, classic_spec=classic, robot=robot, robust=compile_spec(spec, robot),
                      classic=compile_spec(classic, robot),
                      zero=compile_spec(zero, robot))
    return _cache


def random_state(robot, seed):
    rng = np.random.default_rng(seed)
    q = robot.posture("half_sitting").copy()
    q[7:] += rng.normal(scale=0.15, size=robot.n_actuated)
    q[:3] += rng.normal(scale=0.02, size=3)
    w = rng.normal(scale=0.05, size=3)
    R = pin.exp3(w)
    q[3:7] = pin.Quaternion(R).coeffs()
    v = rng.normal(scale=0.3, size=robot.nv)
    return q, v


def rows_of(compiled, robot, q, v, kind, model=None):
    ti = TickInputs(compiled, robot, model)
    ti.reset(q)
    n = robot.n_actuated
    refs = {"initial": (q[7:], np.zeros(n))}
    data = robot.model.createData()
    pin.framesForwardKinematics(robot.model, data, q)
    targets = {"target": (data.oMf[robot.frame_id("gripper_right_base_link")].translation + 0.1, np.eye(3))}
    values = ti.values(q, v, {}, refs, targets)
    ti.last_values = values
    rows = compiled.evaluate(values)
    for li, lv in enumerate(compiled.levels):
        for t in lv.tasks:
            if t.kind == kind:
                r = rows[li]
                return r.A[t.start:t.stop].copy(), r.lb[t.start:t.stop].copy(), r.ub[t.start:t.stop].copy(), ti
    raise KeyError(kind)


@settings(max_examples=30)
@given(seed=st.integers(0, 2**31 - 1), draws=st.integers(1, 2**31 - 1))
def test_robust_capture_point_rows_cover_every_parameter_in_the_polytopes(seed, draws):
    c = stacks()
    robot, spec = c["robot"], c["spec"]
    q, v = random_state(robot, seed)
    A_r, _, ub_r, ti = rows_of(c["robust"], robot, q, v, "capture_point")
    A_c, _, ub_c, _ = rows_of(c["classic"], robot, q, v, "capture_point")
    np.testing.assert_allclose(A_r, A_c, atol=1e-12)                 # same D, only the bound moves
    poly = spec.uncertainties[0]
    model = robot.model
    data = model.createData()
    pin.forwardKinematics(model, data, q)
    c_nom = pin.centerOfMass(model, data, q)
    links = set(moving_links(robot).values())
    rng = np.random.default_rng(draws)
    for _ in range(20):
        N, D = np.zeros(3), 0.0
        for j in range(1, model.njoints):
            inertia = model.inertias[j]
            m, lever = inertia.mass, np.asarray(inertia.lever)
            if j in links:
                m = m * (1 + rng.uniform(-poly.mass, poly.mass))
                lever = lever + rng.uniform(-poly.com, poly.com, 3)
            N += m * data.oMi[j].act(lever)
            D += m
        c_true = N / D
        B = polygon_at(c["robust"], model, q, "capture_point")[0]
        # the true row: the classic bound with the true CoM in place of the nominal one
        ub_true = ub_c + B @ (c_nom[:2] - c_true[:2])
        finite = np.isfinite(ub_true)
        assert np.all(ub_r[finite] <= ub_true[finite] + 1e-9)


@settings(max_examples=15)
@given(seed=st.integers(0, 2**31 - 1))
def test_zero_uncertainty_gives_the_classic_rows(seed):
    c = stacks()
    q, v = random_state(c["robot"], seed)
    A0, _, ub0, _ = rows_of(c["zero"], c["robot"], q, v, "capture_point")
    A1, _, ub1, _ = rows_of(c["classic"], c["robot"], q, v, "capture_point")
    np.testing.assert_allclose(A0, A1, atol=1e-12)
    finite = np.isfinite(ub1)
    np.testing.assert_allclose(ub0[finite], ub1[finite], atol=1e-12)


def corner_stacks():
    """The classic and robust stacks with the soles' forces held per corner, as before contacts
    were held as wrenches: each corner's normal force at least 5 N (which a wrench cannot say),
    and the same stacks compiled with corner forces alone (``wrench_contact`` patched off)."""
    if "corners_min_force" not in _cache:
        import lexstack.compiler.lowering as lowering
        c = stacks()
        spec, robot = c["spec"], c["robot"]
        pushed = dataclasses.replace(spec, contacts=tuple(
            dataclasses.replace(ct, min_force=5.0) for ct in spec.contacts))
        _cache["corners_min_force"] = compile_spec(pushed, robot)
        held = lowering.wrench_contact
        lowering.wrench_contact = lambda spec, name: False
        try:
            _cache["corners_robust"] = compile_spec(spec, robot)
        finally:
            lowering.wrench_contact = held
    return _cache["corners_min_force"], _cache["corners_robust"]


@settings(max_examples=200)
@given(f=st.lists(st.floats(-300, 300), min_size=3, max_size=3), seed=st.integers(0, 1000))
def test_friction_rows_admit_exactly_the_forces_in_the_pyramid(f, seed):
    """A contact held per corner (a minimum normal force of 5 N): corner 0's rows admit exactly the
    forces in its pyramid above that force."""
    c = stacks()
    robot = c["robot"]
    compiled = corner_stacks()[0]
    q, v = random_state(robot, seed)
    A, lb, ub, ti = rows_of(compiled, robot, q, v, "friction_cone")
    info = compiled.contacts["left_sole"]
    assert not info.wrench and info.size == 12
    mu = info.mu * INSCRIBED          # the pyramid's faces: inscribed in the cone by default
    x = np.zeros(compiled.n)
    x[info.force_start: info.force_start + 3] = f              # corner 0 of the left sole
    rows = slice(0, 5)                                               # its 4 faces and its normal row
    y = A[rows] @ x
    inside_rows = bool(np.all(y <= ub[rows] + 1e-9) and np.all(y >= lb[rows] - 1e-9))
    R = ti.last_values["left_sole_R"]
    fl = R.T @ np.asarray(f)                                         # in the contact frame
    inside = abs(fl[0]) <= mu * fl[2] + 1e-9 and abs(fl[1]) <= mu * fl[2] + 1e-9 and fl[2] >= 5.0 - 1e-9
    assert inside_rows == inside
    if inside_rows:                                                  # never beyond the true cone
        assert np.hypot(fl[0], fl[1]) <= info.mu * fl[2] + 1e-9


def corner_forces_make(wrench_local, corners, mu, forces=False, slack=0.0):
    """Oracle: whether forces at ``corners`` (contact frame), each in its pyramid |f_x|, |f_y| ≤ μ f_z
    (to within ``slack`` [N]), sum to the wrench (F, Mo about the frame origin), by a linear program
    over the corner forces; with ``forces``, those forces (k·3, contact frame) or None."""
    from scipy.optimize import linprog
    k = len(corners)
    A_eq = np.zeros((6, 3 * k))
    for i, c in enumerate(corners):
        A_eq[:3, 3 * i: 3 * i + 3] = np.eye(3)
        A_eq[3:, 3 * i: 3 * i + 3] = pin.skew(np.asarray(c, dtype=float))
    A_ub = np.zeros((4 * k, 3 * k))
    for i in range(k):
        for j, (a, b) in enumerate(((1, 0), (-1, 0), (0, 1), (0, -1))):
            A_ub[4 * i + j, 3 * i: 3 * i + 3] = (a, b, -mu)
    res = linprog(np.zeros(3 * k), A_ub=A_ub, b_ub=np.full(4 * k, slack), A_eq=A_eq, b_eq=wrench_local,
                  bounds=[(None, None)] * (3 * k), method="highs")
    if forces:
        return res.x if res.status == 0 else None
    return res.status == 0


@settings(max_examples=150)
@given(seed=st.integers(0, 2**31 - 1), scale=st.floats(-0.2, 0.2))
def test_a_wrench_contacts_friction_rows_admit_exactly_what_its_corner_forces_make(seed, scale):
    """The soles are held as wrenches (no minimum force): their friction rows admit a world-frame
    wrench exactly when forces at the four corners, each in its pyramid, make it (a linear program
    over the corner forces, in the sole frame pinocchio gives). The wrenches are drawn on the cone's
    boundary — one to six of its generators, at a corner or along an edge or face — and moved off it
    by ``scale`` along a random direction, so both sides of every face are tried."""
    from lexstack.compiler.wrench_cone import generators
    c = stacks()
    robot, compiled = c["robot"], c["classic"]
    info = compiled.contacts["left_sole"]
    assert info.wrench and info.size == 6
    rng = np.random.default_rng(seed)
    q, v = random_state(robot, seed)
    A, lb, ub, ti = rows_of(compiled, robot, q, v, "friction_cone")
    data = robot.model.createData()
    pin.framesForwardKinematics(robot.model, data, q)
    Rs = data.oMf[robot.frame_id("left_sole_link")].rotation
    corners = np.asarray(info.corners)
    G = generators(corners, info.mu * INSCRIBED, 4)
    picks = rng.choice(len(G), size=rng.integers(1, 7), replace=False)
    w_local = G[picks].T @ rng.uniform(0.1, 1.0, len(picks)) * 400.0
    direction = rng.normal(size=6)
    w_local = w_local + scale * np.linalg.norm(w_local) * direction / np.linalg.norm(direction)
    x = np.zeros(compiled.n)
    s = info.force_start
    x[s: s + 3], x[s + 3: s + 6] = Rs @ w_local[:3], Rs @ w_local[3:]
    rows = slice(0, 16)                                               # the left sole's cone faces
    y = A[rows] @ x
    slack = float(np.max(y - ub[rows]))
    assert np.all(A[16:32] @ x == 0)                                  # the right sole's rows do not see it
    if abs(slack) < 1e-6 * np.linalg.norm(w_local):
        return                                                        # on a face within round-off
    assert (slack <= 0) == corner_forces_make(w_local, corners, info.mu * INSCRIBED)


@settings(max_examples=12, deadline=None)
@given(seed=st.integers(0, 2**31 - 1))
def test_a_wrench_contact_solves_the_hierarchy_its_corner_forces_solve(seed):
    """The robust stack with the soles held as wrenches and as corner forces, on states where every
    level above the last is met: (1) every level's optimal violation is the same; (2) the wrench
    solution, its wrenches split into corner forces by a linear program, meets the corner stack's
    rows with the same violation per level, so it is a solution of the corner stack too.

    Joint torques need not be equal: when the optimum is not unique, the ε-damping ‖x‖² picks one,
    and it sees a sole's force once as a wrench and split among four corners otherwise. So both
    are solved with ε = 1e-13 (by Clarabel: DAQP's active set is not exact on the corner forces'
    nearly singular QP). Where a level above is relaxed, its least-violation compromise depends on
    how its rows are written, and the two write the friction rows differently."""
    c = stacks()
    robot = c["robot"]
    wrench, corners = c["robust"], corner_stacks()[1]
    assert wrench.n == 50 and corners.n == 62
    q, v = random_state(robot, seed)
    v *= 0.2            # slower than random_state's: most of these states leave every level met
    n = robot.n_actuated
    refs = {"initial": (robot.posture("half_sitting")[7:], np.zeros(n))}
    targets = {"target": (np.array([0.4, -0.3, 0.8]), np.eye(3))}
    solved = []
    for compiled in (wrench, corners):
        ti = TickInputs(compiled, robot)
        ti.reset(q)
        values = ti.values(q, v, {}, refs, targets)
        levels = [LevelProblem(r.A.copy(), r.lb.copy(), r.ub.copy(), r.eq, r.hard, r.name)
                  for r in compiled.evaluate(values)]
        res = HQPSolver("clarabel", damping=1e-13).solve_levels(levels, compiled.n)
        # an interior point at ε = 1e-13 can stall where a level's rows leave a single point (a
        # joint that cannot stop before its limit is asked to brake at exactly its acceleration
        # limit): not what this test is about, and DAQP, the runtime's solver, solves those
        assume(res.x is not None or "InsufficientProgress" not in res.message)
        assert res.x is not None, res.message
        solved.append((levels, res, values))
    (lw, rw, vw), (lc, rc, vc) = solved
    assume(rw.status == rc.status == "ok")
    np.testing.assert_allclose(rw.violations, rc.violations, rtol=1e-6, atol=1e-9)
    x = np.zeros(corners.n)
    x[: robot.nv] = rw.x[: robot.nv]
    for name, info in corners.contacts.items():
        s = wrench.contacts[name].force_start
        R = vw[f"{name}_R"]
        local = np.concatenate([R.T @ rw.x[s: s + 3], R.T @ rw.x[s + 3: s + 6]])
        # in the corners' cone: to round-off, for a solution on its faces
        forces = corner_forces_make(local, np.asarray(info.corners), info.mu * INSCRIBED, forces=True,
                                    slack=1e-7 * (1 + np.abs(local).max()))
        assert forces is not None
        for k, f in enumerate(forces.reshape(-1, 3)):
            x[info.force_start + 3 * k: info.force_start + 3 * k + 3] = R @ f
    in_corner_rows = [float(w @ w) for w in (violation(lv, x) for lv in lc)]
    # the split's slack (≤ 1e-7 of the wrench on each pyramid row) shows as ≤ 1e-6 N² in the friction rows
    np.testing.assert_allclose(in_corner_rows, rw.violations, rtol=1e-6, atol=1e-6)


@settings(max_examples=15)
@given(seed=st.integers(0, 2**31 - 1))
def test_equations_of_motion_hold_at_the_solution(seed):
    c = stacks()
    robot, compiled = c["robot"], c["robust"]
    q, v = random_state(robot, seed)
    ti = TickInputs(compiled, robot)
    ti.reset(q)
    n = robot.n_actuated
    refs = {"initial": (robot.posture("half_sitting")[7:], np.zeros(n))}
    targets = {"target": (np.array([0.4, -0.3, 0.8]), np.eye(3))}
    rows = compiled.evaluate(ti.values(q, v, {}, refs, targets))
    levels = [LevelProblem(r.A, r.lb, r.ub, r.eq, r.hard, r.name) for r in rows]
    res = HQPSolver("daqp").solve_levels(levels, compiled.n)
    assert res.x is not None
    At, bt = compiled.command_map()
    tau = At @ res.x + bt
    dv = res.x[: robot.nv]
    model, data = robot.model, robot.model.createData()
    M = pin.crba(model, data, q)
    M = np.triu(M) + np.triu(M, 1).T
    h = pin.nle(model, data, q, v)
    pin.computeJointJacobians(model, data, q)
    pin.framesForwardKinematics(model, data, q)
    generalized = np.concatenate([np.zeros(6), tau])
    for name, info in compiled.contacts.items():
        fid = robot.frame_id(info.frame)
        J6 = pin.getFrameJacobian(model, data, fid, pin.LOCAL_WORLD_ALIGNED)
        assert info.wrench
        generalized += J6.T @ res.x[info.force_start: info.force_start + 6]   # force, moment at the origin
    np.testing.assert_allclose(M @ dv + h, generalized, atol=1e-6 * (1 + np.abs(h).max()))


@settings(max_examples=10)
@given(seed=st.integers(0, 2**31 - 1))
def test_the_com_drift_acceleration_is_pinocchios(seed):
    """CoM J̇v (the capture-point rows' β) is the CoM acceleration at v̇ = 0, read in either order
    with the joints' J̇ (pinocchio's computeAllTerms alone leaves it at 0)."""
    from lexstack.compiler.records import ModelTerm
    c = stacks()
    robot = c["robot"]
    q, v = random_state(robot, seed)
    data = robot.model.createData()
    pin.centerOfMass(robot.model, data, q, v, np.zeros(robot.nv))
    truth = data.acom[0].copy()
    assert np.abs(truth).max() > 1e-3
    for order in (("dJcom_v", "dJ_joints"), ("dJ_joints", "dJcom_v")):
        ti = TickInputs(c["robust"], robot)
        ti.reset(q)
        state = ti._state(q, v, {}, {}, {})
        got = {what: np.array(ModelTerm(what).value(state)) for what in order}
        np.testing.assert_allclose(got["dJcom_v"], truth, atol=1e-10)


@settings(max_examples=10)
@given(seed=st.integers(0, 2**31 - 1))
def test_every_torque_mode_parameter_is_what_computeAllTerms_gives(seed):
    """The tick's rigid-body passes (CRBA, nonlinear effects, kinematics at v̇ = 0, CoM Jacobian)
    give every parameter the value an oracle reads after pinocchio's computeAllTerms (and, for J̇v,
    forward kinematics at v̇ = 0), on a perturbed controller model and a moving, tilted robot."""
    from lexstack.compiler.inputs import perturbed_model
    c = stacks()
    robot, compiled = c["robot"], c["robust"]
    q, v = random_state(robot, seed)
    rng = np.random.default_rng(seed)
    nb = robot.model.njoints - 1
    model = perturbed_model(robot, rng.uniform(-0.2, 0.2, nb), rng.uniform(-0.02, 0.02, (nb, 3)))
    ti = TickInputs(compiled, robot, model)
    ti.reset(q)
    n = robot.n_actuated
    refs = {"initial": (q[7:], np.zeros(n))}
    targets = {"target": (np.array([0.4, -0.3, 0.8]), np.eye(3))}
    got = ti.values(q, v, {}, refs, targets)
    data = model.createData()
    pin.computeAllTerms(model, data, q, v)
    pin.updateFramePlacements(model, data)
    rates = model.createData()
    pin.forwardKinematics(model, rates, q, v, np.zeros(robot.nv))
    pin.updateFramePlacements(model, rates)
    pin.centerOfMass(model, rates, q, v, np.zeros(robot.nv))
    # the frames' Jacobians are built from J_joints inside the compiled function (tests/test_ldp.py)
    want = {"M": np.triu(data.M), "h": data.nle, "com": data.com[0], "J_com": data.Jcom, "dJcom_v": rates.acom[0],
            "J_joints": data.J}
    for side in ("left_sole", "right_sole"):
        fid = robot.frame_id(f"{side}_link")
        want[f"{side}_dJv"] = pin.getFrameClassicalAcceleration(model, rates, fid, pin.LOCAL_WORLD_ALIGNED).vector
        want[f"{side}_p"] = data.oMf[fid].translation
        want[f"{side}_R"] = data.oMf[fid].rotation
    assert np.abs(want["left_sole_dJv"]).max() > 1e-3
    for name, value in want.items():
        have = np.triu(got[name]) if name == "M" else np.asarray(got[name])
        np.testing.assert_allclose(have, value, rtol=1e-12, atol=1e-12, err_msg=name)


def test_the_controllers_rows_read_in_place_are_the_rows_of_the_packed_values():
    """The controller's buffer reads M, h, the CoM terms and frame poses where pinocchio keeps them:
    its rows equal those of every parameter's value packed and evaluated in the stack's own buffer,
    tick after tick, after a reset, and after a change of controller model (new data to bind)."""
    from lexstack.compiler.inputs import perturbed_model
    c = stacks()
    robot, compiled = c["robot"], c["robust"]
    n = robot.n_actuated
    targets = {"target": (np.array([0.4, -0.3, 0.8]), np.eye(3))}
    ti = TickInputs(compiled, robot)
    nb = robot.model.njoints - 1
    rng = np.random.default_rng(5)
    for change in ("start", "reset", "model"):
        if change == "model":
            ti.set_model(perturbed_model(robot, rng.uniform(-0.2, 0.2, nb), rng.uniform(-0.02, 0.02, (nb, 3))))
        q0, _ = random_state(robot, 100)
        ti.reset(q0)
        for seed in range(4):
            q, v = random_state(robot, seed + (10 if change != "start" else 0))
            refs = {"initial": (q[7:] + 0.01, np.zeros(n))}
            ti.evaluate(q, v, {}, refs, targets)
            mine = [a.copy() for a in ti.rows.stacked[:3]] + [ti.rows.normal[0].copy(), ti.rows.command_map()[0]]
            compiled.evaluate(ti.values(q, v, {}, refs, targets))
            packed = list(compiled.stacked_rows()[:3]) + [compiled.normal_equations()[0], compiled.command_map()[0]]
            for a, b in zip(mine, packed):
                np.testing.assert_array_equal(a, b)
        names = {compiled.params[i].name for i in ti.rows.bound}
        assert {"M", "h", "com", "J_com", "left_sole_p", "left_sole_R"} <= names
