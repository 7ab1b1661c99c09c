"""Robots other than the thesis' two: continuous joints (nq ≠ nv), COLLADA meshes, a 9-joint arm."""
from __future__ import annotations

import json
import subprocess

import numpy as np
import pinocchio as pin
import pytest

import lexstack
from lexstack.compiler.robots import load_robot
from lexstack.runtime.loading import prepare
from lexstack.runtime.loop import RunOptions, Simulation

KINOVA = """\
robot kinova
control velocity, dt 10 ms
reference goal = joint_posture(q [-3.0, 3.0, 1.0, 3.0, 1.0, -3.0] rad)
level joint_limits(gain 0.2 /s)
level posture(goal, gain 1 /s)
"""


def wrapped(a):
    return np.arctan2(np.sin(a), np.cos(a))


def test_continuous_joints_map_between_angles_and_cos_sin():
    robot = load_robot("kinova")
    assert (robot.nq, robot.nv, robot.n_actuated) == (9, 6, 6)
    assert list(robot.continuous) == [True, False, False, True, False, True]
    angles = np.array([3.0, 1.0, 2.0, -3.1, 1.5, 0.2])
    q = robot.configuration(angles)
    assert np.allclose(robot.joint_positions(q), angles)
    # the same configuration as pinocchio builds it: compare a frame placement
    data = robot.model.createData()
    pin.framesForwardKinematics(robot.model, data, q)
    qq = pin.neutral(robot.model)
    for i, name in enumerate(robot.joints):
        jid = robot.model.getJointId(name)
        j = robot.model.joints[jid]
        if j.nq == 2:
            qq[j.idx_q:j.idx_q + 2] = np.cos(angles[i]), np.sin(angles[i])
        else:
            qq[j.idx_q] = angles[i]
    d2 = robot.model.createData()
    pin.framesForwardKinematics(robot.model, d2, qq)
    fid = robot.frame_id(robot.links[-1])
    assert np.allclose(data.oMf[fid].homogeneous, d2.oMf[fid].homogeneous)
    lo, hi = robot.position_limits()
    assert np.isinf(lo[robot.continuous]).all() and np.isfinite(lo[~robot.continuous]).all()


def test_posture_takes_the_short_way_round_a_continuous_joint():
    """From 3.0 rad to −3.0 rad is 0.28 rad through ±π, not 6 rad back through 0."""
    c = lexstack.load(KINOVA)
    robot = c.robot
    assert c.levels[0].n_rows == 3                      # joint limits: only the 3 limited joints
    q = robot.configuration(np.array([3.0, 3.0, 1.0, -3.0, 1.0, 3.0]))
    first = c.step(lexstack.RobotState(q, np.zeros(6)))
    assert first.command[0] > 0 and first.command[3] < 0 and first.command[5] > 0     # each through ±π
    for _ in range(600):
        step = c.step(lexstack.RobotState(q, np.zeros(6)))
        q = pin.integrate(robot.model, q, step.command * c.dt)
    goal = np.array([-3.0, 3.0, 1.0, 3.0, 1.0, -3.0])
    assert np.abs(wrapped(robot.joint_positions(q) - goal)).max() < 1e-2


def test_kinova_runs_in_mujoco_with_its_collada_meshes(tmp_path):
    scenario = tmp_path / "kinova.yaml"
    scenario.write_text("scenario: kinova-wrap\nrobot: kinova\nduration: 3 s\n"
                        "initial: {q: [3.0, 3.0, 1.0, -3.0, 1.0, 3.0]}\n")
    spec, sc, robot, compiled = prepare(KINOVA, scenario)
    sim = Simulation(compiled, robot, sc, RunOptions(clearance=False))
    assert sim.world.robot_geoms.size > 0                # the .dae collision meshes became geoms
    start = np.array([3.0, 3.0, 1.0, -3.0, 1.0, 3.0])
    sim.world.set_state(robot.configuration(start))
    q, _ = sim.world.state()
    assert q.shape == (9,) and np.allclose(robot.joint_positions(q), start)
    s = sim.run(3.0).summary
    # 0.28 rad through ±π on joints 1, 4 and 6 (not 6 rad back through 0), joint 2 already there
    # (0.28 e^{-3} = 0.014 rad for the ideal first-order decay; the velocity servo lags a little)
    assert s["fallback_ticks"] == 0 and s["final_joint_error_rad"] < 0.05


@pytest.mark.parametrize("spec", ["kinova", "panda"])
def test_lexstack_run_on_other_arms(tmp_path, spec):
    text = KINOVA if spec == "kinova" else (
        "robot panda\ncontrol velocity, dt 10 ms\n"
        "reference goal = joint_posture(q [0.3, -0.5, 0, -2.0, 0, 1.6, 0.8, 0.02, 0.02] rad)\n"
        "level joint_limits(gain 0.2 /s)\nlevel posture(goal, gain 1 /s)\n")
    path = tmp_path / f"{spec}.stack"
    path.write_text(text)
    proc = subprocess.run(["lexstack", "run", str(path), "--duration", "6", "--json", "--no-progress"],
                          capture_output=True, text=True, timeout=300)
    assert proc.returncode == 0, proc.stderr
    s = json.loads(proc.stdout)
    assert s["ticks"] == 600 and s["fallback_ticks"] == 0 and s["final_joint_error_rad"] < 0.1


def test_an_mjcf_arm_runs_end_to_end():
    """specs/arm3_mjcf.stack: pinocchio reads the MJCF for the controller, MuJoCo the same file for
    the world; both agree on where the tool is, and the arm reaches its posture goal."""
    import mujoco
    from conftest import SPECS
    spec, sc, robot, compiled = prepare(SPECS / "arm3_mjcf.stack")
    assert robot.format == "mjcf" and robot.joints == ["joint1", "joint2", "joint3"]
    sim = Simulation(compiled, robot, sc, RunOptions(clearance=False))
    q = np.array([0.7, -0.4, 1.1])
    sim.world.set_state(q)
    data = robot.model.createData()
    pin.framesForwardKinematics(robot.model, data, q)
    tool = sim.world.data.xpos[mujoco.mj_name2id(sim.world.model, mujoco.mjtObj.mjOBJ_BODY, "tool")]
    np.testing.assert_allclose(data.oMf[robot.frame_id("tool")].translation, tool, atol=1e-9)
    s = sim.run(6.0).summary
    assert s["fallback_ticks"] == 0 and s["final_joint_error_rad"] < 0.01
    assert s["distance_max_violation_mps"] < 1e-9


def test_the_robot_keyword_decides_the_format(tmp_path):
    """An MJCF file named .urdf is still read as MJCF under `robot mjcf`, and rejected under `robot urdf`."""
    from conftest import SPECS
    import shutil
    shutil.copy(SPECS / "robots" / "arm3.xml", tmp_path / "arm.urdf")
    ok = "robot mjcf \"arm.urdf\"\ncontrol velocity, dt 10 ms\nlevel joint_limits(gain 1 /s)\n"
    (tmp_path / "ok.stack").write_text(ok)
    assert lexstack.load(tmp_path / "ok.stack").joints == ("joint1", "joint2", "joint3")
    (tmp_path / "bad.stack").write_text(ok.replace("robot mjcf", "robot urdf"))
    with pytest.raises(lexstack.SpecError, match="bad.stack:1"):
        lexstack.load(tmp_path / "bad.stack")


PANDA_NAMED = """\
robot panda
control velocity, dt 10 ms
reference path = joint_trajectory([waypoint(panda_joint4 -2.0, panda_joint6 1.6),
                                   waypoint(panda_joint1 30 deg, panda_finger_joint1 0.03, duration 2 s)])
level joint_limits(gain 0.2 /s)
level posture(path, gain 2 /s)
"""


def test_waypoints_can_name_joints_and_keep_the_others():
    from lexstack.dsl import parse_spec, to_text, to_yaml
    from lexstack.dsl.errors import SourceText
    spec = parse_spec(SourceText("p.stack", PANDA_NAMED), "stack")
    w0, w1 = spec.references[0].waypoints
    assert w0.joints == (("panda_joint4", -2.0), ("panda_joint6", 1.6)) and not w0.q
    # both forms write them back as they were read
    assert parse_spec(SourceText("p.stack.yaml", to_yaml(spec)), "yaml") == spec
    assert parse_spec(SourceText("p.stack", to_text(spec)), "stack") == spec
    c = lexstack.load(PANDA_NAMED)
    start = np.array([0.1, 0.2, 0.3, -1.0, 0.4, 1.0, 0.5, 0.01, 0.02])
    c.reset(lexstack.RobotState(c.robot.configuration(start), np.zeros(9)))
    points = c.references.trajectories["path"].points
    expected0 = start.copy()
    expected0[[3, 5]] = -2.0, 1.6
    expected1 = expected0.copy()
    expected1[[0, 7]] = np.radians(30), 0.03
    np.testing.assert_allclose(points, [expected0, expected1])


@pytest.mark.parametrize("old,new,line,message", [
    ("panda_joint1 30 deg", "panda_jiont1 30 deg", 4, "unknown joint 'panda_jiont1' in waypoint 1"),
    ("waypoint(panda_joint4", "waypoint([0, 0, 0, 0, 0, 0, 0, 0, 0], panda_joint4", 3, "not both"),
])
def test_named_waypoint_errors(tmp_path, old, new, line, message):
    path = tmp_path / "bad.stack"
    path.write_text(PANDA_NAMED.replace(old, new))
    with pytest.raises(lexstack.SpecError) as info:
        lexstack.load(path)
    d = info.value.first
    assert message in d.message and d.loc.line == line, info.value.render()
    if "jiont" in message:
        assert "panda_joint1" in (d.hint or "")
