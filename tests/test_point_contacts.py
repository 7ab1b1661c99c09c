"""Point contacts (legged robots): the rows mean what they say — 3 contact rows per point equal to
pinocchio's Jacobian, a friction pyramid about the given normal however the foot's frame is
turned — and soles that over-constrain a robot are refused at check. Solo12 stands and rejects a
push; the DAQP setup failure its 6-D soles caused is replayed on the recorded states."""
from __future__ import annotations

import json
import math

import numpy as np
import pinocchio as pin
import pytest
from hypothesis import given, settings, strategies as st

import lexstack
from lexstack.compiler.inputs import TickInputs
from lexstack.compiler.resolve import load_spec_robot
from lexstack.compiler.stack import compile_spec
from lexstack.dsl import load_spec, parse_spec
from lexstack.dsl.errors import SourceText
from lexstack.runtime.cli import main
from lexstack.runtime.controller import Controller, RobotState, StepStatus

from conftest import SPECS

FEET = ("FL", "FR", "HL", "HR")


def solo_spec(normal=(0.0, 0.0, 1.0), mu=0.7, soles=False) -> str:
    """A small Solo12 torque stack: four point contacts (or 6-D triangular soles) and a friction cone."""
    if soles:
        contact = "sole(frame {f}_FOOT, corners [[0.01, 0, 0], [-0.005, 0.008, 0], [-0.005, -0.008, 0]] m, mu {mu})"
    else:
        contact = "point_contact(frame {f}_FOOT, normal [{n}], mu {mu}, radius 1.6 cm)"
    lines = ["robot solo12, base floating", "control torque, dt 2 ms"]
    lines += [f"contact {f} = " + contact.format(f=f, n=", ".join(map(str, normal)), mu=mu) for f in FEET]
    lines += ["level hard dynamics { equations_of_motion([FL, FR, HL, HR]) }",
              "level torque_limits()", "level friction_cone([FL, FR, HL, HR])",
              "level capture_point([FL, FR, HL, HR], margin 1 cm)",
              "level com(initial, kp 100 /s^2, kd 20 /s)", "level posture(initial, kp 50 /s^2)"]
    return "\n".join(lines) + "\n"


_CACHE: dict = {}


def compiled_solo(normal=(0.0, 0.0, 1.0), soles=False):
    key = (tuple(normal), soles)
    if key not in _CACHE:
        spec = parse_spec(SourceText("solo.stack", solo_spec(normal, soles=soles)), "stack")
        robot = load_spec_robot(spec)
        _CACHE[key] = (spec, robot, compile_spec(spec, robot))
    return _CACHE[key]


def standing(robot) -> np.ndarray:
    return robot.posture("standing")


def rows_of(compiled, robot, q, v, kind):
    ti = TickInputs(compiled, robot, None)
    ti.reset(q)
    refs = {"initial": (q[7:], np.zeros(robot.n_actuated))}
    values = ti.values(q, v, {}, refs, {})
    ti.last_values = values
    rows = compiled.evaluate(values)
    out = []
    for li, lv in enumerate(compiled.levels):
        for t in lv.tasks:
            if t.kind == kind:
                r = rows[li]
                out.append((r.A[t.start:t.stop], r.lb[t.start:t.stop], r.ub[t.start:t.stop], t))
    return out[0]


def test_the_text_form_reads_a_point_contact():
    spec = parse_spec(SourceText("s.stack", solo_spec((0, 0.2, 1), mu=0.6)), "stack")
    c = spec.contact("FL")
    assert c.KIND == "point_contact" and c.frame == "FL_FOOT" and c.mu == 0.6 and c.radius == pytest.approx(0.016)
    assert np.allclose(c.unit_normal(), np.array([0, 0.2, 1]) / math.hypot(0.2, 1))
    assert c.corners == ((0.0, 0.0, 0.0),)


def test_a_points_contact_rows_are_its_frames_translational_jacobian():
    """3 rows per point: A on v̇ is pinocchio's world-aligned Jacobian of the foot frame's origin,
    the right side −J̇v (classical acceleration), at a random state."""
    spec, robot, compiled = compiled_solo()
    rng = np.random.default_rng(5)
    q = standing(robot)
    q[7:] += rng.normal(scale=0.1, size=12)
    v = rng.normal(scale=0.3, size=robot.nv)
    A, lb, ub, _ = rows_of(compiled, robot, q, v, "equations_of_motion")
    model, data = robot.model, robot.model.createData()
    pin.forwardKinematics(model, data, q, v, np.zeros(robot.nv))
    pin.computeJointJacobians(model, data, q)
    pin.updateFramePlacements(model, data)
    contact_rows = A[6:]                                     # after the 6 base rows of M v̇ + h = Jᵀf
    assert contact_rows.shape[0] == 3 * len(FEET)
    for k, foot in enumerate(FEET):
        fid = robot.frame_id(f"{foot}_FOOT")
        J = pin.getFrameJacobian(model, data, fid, pin.LOCAL_WORLD_ALIGNED)[:3]
        np.testing.assert_allclose(contact_rows[3 * k: 3 * k + 3, :robot.nv], J, atol=1e-10)
        acc = pin.getFrameClassicalAcceleration(model, data, fid, pin.LOCAL_WORLD_ALIGNED).linear
        np.testing.assert_allclose(ub[6 + 3 * k: 9 + 3 * k], -acc, atol=1e-9)
        np.testing.assert_allclose(contact_rows[3 * k: 3 * k + 3, robot.nv:], 0.0, atol=0)


@settings(max_examples=40, deadline=None)
@given(f=st.tuples(*[st.floats(-30, 30)] * 3), tilt=st.sampled_from([(0.0, 0.0, 1.0), (0.3, -0.2, 1.0),
                                                                      (0.0, -1.0, 1.0)]))
def test_the_pyramid_is_about_the_given_normal(f, tilt):
    """Oracle without the rows' tangents: a force the rows admit is inside the cone about n
    (‖f_t‖ ≤ μ f_n), and a force within the pyramid's inscribed circle (‖f_t‖ ≤ μ cos(π/4) f_n) is
    admitted — whatever the foot frame's rotation (Solo's is 46° from the world's)."""
    spec, robot, compiled = compiled_solo(tilt)
    q = standing(robot)
    A, lb, ub, _ = rows_of(compiled, robot, q, np.zeros(robot.nv), "friction_cone")
    info = compiled.contacts["HL"]
    x = np.zeros(compiled.n)
    x[info.force_start: info.force_start + 3] = f
    k = FEET.index("HL")
    rows = slice(5 * k, 5 * k + 5)                             # 4 faces and the normal row per point
    y = A[rows] @ x
    admitted = bool(np.all(y <= ub[rows] + 1e-9) and np.all(y >= lb[rows] - 1e-9))
    n = np.asarray(tilt) / np.linalg.norm(tilt)
    fn = float(n @ np.asarray(f))
    ft = float(np.linalg.norm(np.asarray(f) - fn * n))
    mu = info.mu
    if admitted:
        assert ft <= mu * fn + 1e-7
    if ft < mu * math.cos(math.pi / 4) * fn - 1e-7:
        assert admitted
    assert A.shape[0] == 5 * len(FEET)


def test_soles_that_over_constrain_the_robot_are_refused_at_check(tmp_path, capsys):
    path = tmp_path / "solo_soles.stack"
    path.write_text(solo_spec(soles=True))
    assert main(["check", str(path)]) == 1
    err = capsys.readouterr().err
    assert "give 24 contact rows but only 18 are independent" in err
    assert "3 joint(s) move (FR_HAA, FR_HFE, FR_KFE)" in err and "point_contact(frame FR_FOOT" in err
    assert "Traceback" not in err
    path.write_text(solo_spec())
    assert main(["check", str(path)]) == 0


# the first two states of a Solo12 run with the triangular 6-D soles above (standing, the feet
# on the floor; then one control period later): DAQP refused the second tick's setup (exit flag -6,
# dependent equalities) and solving the model it had not set up raised "Model has not been set up"
RECORDED_STATES = [
    ([0.0, 0.0, 0.2238336385866711, 0.0, 0.0, 0.0, 1.0, 0.1, 0.8, -1.6, -0.1, 0.8, -1.6, 0.1, -0.8, 1.6, -0.1, -0.8,
      1.6], [0.0] * 18),
    ([2.3273469497539335e-08, -8.119712403195815e-13, 0.2238464228892968, 5.2399344021836525e-11,
      6.958553585567387e-07, 1.5010903451081917e-08, 0.9999999999997577, 0.09968778198363883, 0.7983953959610958,
      -1.5950999682763372, -0.09968785620274784, 0.79839541788222, -1.5950999114682893, 0.0996866118381085,
      -0.7983952106752733, 1.5950949847302123, -0.09968653822169157, -0.7983951894578256, 1.5950950423497887],
     [1.1627838723258724e-05, -4.056649533537991e-10, 0.006392151329030535, 5.239934402184075e-08,
      0.0006958553585567948, 1.5010903451083127e-05, -0.15610900818058976, -0.8023020194521406, 2.4500158618314947,
      0.15607189862608112, -0.8022910588900262, 2.45004426585534, -0.15669408094575324, 0.8023946623633936,
      -2.4525076348938732, 0.15673088915421335, 0.8024052710871935, -2.452478825105631]),
]


def test_the_recorded_solo12_states_fail_cleanly_with_daqp():
    """The stack check refuses is compiled here past check, as an embedding program could: the first
    state solves, the second is infeasible — reported as FAILED with the fallback, and not by an
    exception from DAQP's unset model (``solver_exceptions`` stays 0)."""
    spec, robot, compiled = compiled_solo(soles=True)
    with Controller(compiled, robot, solver="daqp") as controller:
        first = controller.step(RobotState(np.array(RECORDED_STATES[0][0]), np.array(RECORDED_STATES[0][1])))
        second = controller.step(RobotState(np.array(RECORDED_STATES[1][0]), np.array(RECORDED_STATES[1][1])))
        assert first.status == StepStatus.OK
        assert second.status in (StepStatus.FAILED, StepStatus.FALLBACK)
        assert "infeasible" in second.reason and "raised" not in second.reason
        assert controller.counters["solver_exceptions"] == 0
        third = controller.step(RobotState(np.array(RECORDED_STATES[0][0]), np.array(RECORDED_STATES[0][1])))
        assert third.status == StepStatus.OK                       # and the solver is usable again


def test_solo12_stands_and_rejects_two_20_newton_pushes(capsys, tmp_path):
    """The bundled stack and scenario: 10 s, pushed sideways at 3 s and forwards at 6 s (20 N, 0.1 s).
    The push moves the CoM (it did something) and the robot returns; it never falls."""
    spec, scenario = SPECS / "solo12_balance.stack.yaml", SPECS / "scenarios" / "solo12-push.yaml"
    npz = tmp_path / "solo.npz"
    assert main(["run", str(spec), "--scenario", str(scenario), "--json", "--no-progress", "--log", str(npz)]) == 0
    summary = json.loads(capsys.readouterr().out)
    data = np.load(npz)
    t, com = data["t"], data["com_true"]
    assert not summary["fell"] and summary["fallback_ticks"] == 0 and summary["solver_failures"] == 0
    base = com[0]
    before = np.abs(com[(t > 2.0) & (t < 3.0)] - base).max()
    during = np.abs(com[(t > 3.0) & (t < 3.6)] - base).max()
    after = np.abs(com[(t > 5.0) & (t < 6.0)] - base).max()
    assert before < 0.002 and during > 0.02 and after < 0.005, (before, during, after)
    assert summary["task_error_mm"] < 5


def test_a_text_spec_with_point_contacts_loads_through_the_public_api():
    controller = lexstack.load(solo_spec())
    step = controller.step(RobotState(standing(controller.robot), np.zeros(controller.robot.nv)))
    assert step.ok
    assert load_spec(SPECS / "solo12_balance.stack.yaml").contact("HR").KIND == "point_contact"


def test_a_floating_robot_in_velocity_mode_logs_its_base_and_com(tmp_path, capsys):
    """The log's base pose and CoM (not NaN), the CoM checked against pinocchio's for the logged
    base pose and joints."""
    spec = tmp_path / "solo_velocity.stack"
    spec.write_text("robot solo12, base floating\ncontrol velocity, dt 10 ms\n"
                    "reference stand = joint_posture(state standing)\nlevel posture(stand, gain 1 /s)\n")
    npz = tmp_path / "log.npz"
    assert main(["run", str(spec), "--duration", "0.5", "--no-progress", "--log", str(npz)]) == 0
    capsys.readouterr()
    data = np.load(npz)
    base, q, com = data["base"], data["q"], data["com_true"]
    assert np.isfinite(base).all() and np.isfinite(com).all()
    robot = load_spec_robot(load_spec(spec))
    pdata = robot.model.createData()
    for k in (0, len(q) // 2, len(q) - 1):
        full = robot.configuration(q[k], base[k])
        np.testing.assert_allclose(pin.centerOfMass(robot.model, pdata, full)[:2], com[k], atol=1e-9)


def _solo_with_targets(com_target: str, extra: str = "") -> str:
    text = (SPECS / "solo12_balance.stack.yaml").read_text()
    text = text.replace("  base_pose: {frame_target: {relative: true}}",
                        "  base_pose: {frame_target: {relative: true}}\n" + extra)
    return text.replace("com: {target: initial", f"com: {{target: {com_target}")


def test_a_relative_com_target_is_an_offset_from_the_com_at_start(tmp_path, capsys):
    """No scenario: the default fall height follows the robot (3/4 of Solo's 0.23 m base), and the CoM
    moves towards the offset target."""
    spec = tmp_path / "solo_com.stack.yaml"
    spec.write_text(_solo_with_targets("com_goal", "  com_goal: {frame_target: {relative: true, "
                                                   "position: [0.02, 0, 0]}}"))
    log = tmp_path / "log.npz"
    assert main(["run", str(spec), "--duration", "3", "--json", "--no-progress", "--log", str(log)]) == 0
    summary = json.loads(capsys.readouterr().out)
    com = np.load(log)["com_true"]
    assert not summary["fell"]
    assert com[-1, 0] - com[0, 0] > 0.01 and abs(com[-1, 1] - com[0, 1]) < 0.003


def test_a_relative_target_shared_by_tasks_of_different_poses_is_refused(tmp_path, capsys):
    spec = tmp_path / "solo_shared.stack.yaml"
    spec.write_text(_solo_with_targets("base_pose"))
    assert main(["check", "--no-dry-run", str(spec)]) == 1
    err = capsys.readouterr().err
    assert "relative target 'base_pose' is used by tasks that drive different poses (base_link, the CoM)" in err
