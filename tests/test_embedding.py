"""lexstack.mujoco: a controller attached to a MuJoCo model its user owns — the state in the
controller's convention (checked against pinocchio's kinematics, not against the converter),
the skin's readings (against ray-sphere geometry), actuators found by their joint, clear errors."""
from __future__ import annotations

import mujoco
import numpy as np
import pinocchio as pin
import pytest

import lexstack
import lexstack.mujoco
from lexstack.mujoco import AttachError

from conftest import SPECS

ARM3 = SPECS / "robots" / "arm3.xml"
# cells on link2 looking back along the arm (their rays cross link3's and link1's capsules) and
# one on link3 looking up
ARM3_SKIN = f"""robot mjcf "{ARM3}"
control velocity, dt 10 ms
sensor eyes = cell_list([cell(link2, position [0.15, 0, 0.04] m, normal [0, 0, 1]),
                         cell(link2, position [0.1, 0, -0.04] m, normal [1, 0, -0.3]),
                         cell(link3, position [0.1, 0, 0.035] m, normal [0, 0, 1])], range 50 cm)
reference goal = joint_posture(q [0.2, 0.3, -0.5] rad)
level joint_limits(gain 0.2 /s)
level velocity_damper(eyes, d_min 3 cm, gain 0.5 /s)
level posture(goal, gain 1 /s)
"""


def _arm3_model(sphere: tuple | None = None, double: bool = False) -> mujoco.MjModel:
    """arm3 as a user would have it: its own file, every geom in group 0 (as the obstacles), its own
    velocity servos (integrated velocity, gravity compensated) named as the user likes."""
    spec = mujoco.MjSpec.from_file(str(ARM3))
    for a in list(spec.actuators):
        spec.delete(a)
    for k, joint in enumerate(("joint1", "joint2", "joint3")):
        servo = spec.add_actuator(name=f"my_servo_{k}", target=joint, trntype=mujoco.mjtTrn.mjTRN_JOINT)
        servo.set_to_intvelocity(kp=300, dampratio=1)
    for body in spec.bodies:
        body.gravcomp = 1.0
    spec.option.integrator = mujoco.mjtIntegrator.mjINT_IMPLICITFAST
    if double:
        spec.add_actuator(name="another", target="joint2", trntype=mujoco.mjtTrn.mjTRN_JOINT).set_to_motor()
    if sphere is not None:
        centre, radius = sphere
        spec.worldbody.add_geom(type=mujoco.mjtGeom.mjGEOM_SPHERE, size=[radius, 0, 0], pos=list(centre))
    return spec.compile()


def _ray_sphere(origin, direction, centre, radius, cutoff) -> float:
    """Distance along a unit ray to a sphere's surface, inf if missed or beyond cutoff (oracle)."""
    oc = origin - centre
    b = float(direction @ oc)
    disc = b * b - (oc @ oc - radius ** 2)
    if disc < 0:
        return np.inf
    t = -b - np.sqrt(disc)
    if t < 0:                                   # from inside: the surface ahead (as MuJoCo's rays)
        t = -b + np.sqrt(disc)
    return t if 0 <= t <= cutoff else np.inf


def test_readings_skip_the_robot_and_see_an_obstacle_where_geometry_says():
    controller = lexstack.load(ARM3_SKIN)
    centre, radius = np.array([0.25, 0.1, 0.55]), 0.12
    model = _arm3_model((centre, radius))
    data = mujoco.MjData(model)
    att = lexstack.mujoco.attach(model, controller)
    assert att.skin.geomgroup.tolist() == [1] * 6          # the robot shares group 0: rays cast past it
    rng = np.random.default_rng(3)
    seen = self_hits = 0
    geomid = np.zeros(1, dtype=np.int32)
    robot_geoms = {g for g in range(model.ngeom) if model.geom_bodyid[g] in att.bodies}
    cells = controller.compiled.cells["eyes"]
    for _ in range(60):
        q = rng.uniform([-3, -2, -2.5], [3, 2, 2.5])
        att.set_state(data, q)
        reading = att.readings(data)["eyes"]
        origins, directions, _ = att.skin.last["eyes"]
        for c, cell in enumerate(cells):
            expected = min(_ray_sphere(origins[c], directions[c, r], centre, radius, cell.range)
                           for r in range(cell.rays))
            assert reading[c] == pytest.approx(expected, abs=1e-9) or (np.isinf(expected) and np.isinf(reading[c]))
            seen += np.isfinite(expected)
            for r in range(cell.rays):
                hit = mujoco.mj_ray(model, data, origins[c], directions[c, r], None, 1, -1, geomid)
                self_hits += 0 <= hit <= cell.range and int(geomid[0]) in robot_geoms
    assert seen > 5 and self_hits > 5        # the sphere was seen, and rays did cross the robot


def test_state_matches_pinocchio_kinematics_for_a_floating_robot():
    """Talos in lexstack's scene: for random base poses, velocities and joints, set_state then
    state gives q, v back, and MuJoCo's link poses and velocities are pinocchio's for that (q, v)."""
    controller = lexstack.load("talos_balance.stack.yaml")
    model = lexstack.mujoco.scene(controller).compile()
    data = mujoco.MjData(model)
    att = lexstack.mujoco.attach(model, controller)
    robot = controller.robot
    pdata = robot.model.createData()
    rng = np.random.default_rng(11)
    link = "arm_left_7_link"
    fid, bid = robot.frame_id(link), mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_BODY, link)
    for _ in range(5):
        q = pin.randomConfiguration(robot.model, -np.ones(robot.nq), np.ones(robot.nq))
        q[:3] = rng.normal(size=3)
        v = rng.normal(size=robot.nv)
        att.set_state(data, q, v)
        state = att.state(data)
        assert np.allclose(state.q[:3], q[:3]) and np.allclose(state.q[7:], q[7:])
        assert abs(abs(state.q[3:7] @ q[3:7]) - 1) < 1e-12
        assert np.allclose(state.v, v, atol=1e-12)
        pin.forwardKinematics(robot.model, pdata, q, v)
        pin.updateFramePlacements(robot.model, pdata)
        assert np.allclose(pdata.oMf[fid].translation, data.xpos[bid], atol=1e-9)
        vel = np.zeros(6)
        mujoco.mj_objectVelocity(model, data, mujoco.mjtObj.mjOBJ_BODY, bid, vel, 0)   # world frame, at its CoM
        twist = pin.getFrameVelocity(robot.model, pdata, fid, pin.LOCAL_WORLD_ALIGNED)
        at_com = twist.linear + np.cross(twist.angular, data.xipos[bid] - data.xpos[bid])
        assert np.allclose(vel[3:], at_com, atol=1e-9) and np.allclose(vel[:3], twist.angular, atol=1e-9)


def test_a_tick_writes_the_command_into_the_joints_actuators():
    controller = lexstack.load(ARM3_SKIN)
    model = _arm3_model()
    data = mujoco.MjData(model)
    att = lexstack.mujoco.attach(model, controller)
    assert [model.actuator(a).name for a in att.actuators] == ["my_servo_0", "my_servo_1", "my_servo_2"]
    step = att.step(data)
    assert step.ok and np.array_equal(data.ctrl[att.actuators], step.command)
    for _ in range(600):                                  # 6 s at gain 1/s
        att.step(data)
        for _ in range(5):
            mujoco.mj_step(model, data)
    assert np.abs(att.state(data).q - [0.2, 0.3, -0.5]).max() < 0.02


def test_a_model_without_the_robot_is_a_clear_error():
    controller = lexstack.load(ARM3_SKIN)
    with pytest.raises(AttachError, match="each joint needs exactly one actuator.*'joint2' \\(2\\)"):
        lexstack.mujoco.attach(_arm3_model(double=True), controller)
    other = mujoco.MjModel.from_xml_string('<mujoco><worldbody><body name="b"><joint name="j"/>'
                                           '<geom size="0.1"/></body></worldbody></mujoco>')
    with pytest.raises(AttachError, match="no joint named joint1, joint2, joint3"):
        lexstack.mujoco.attach(other, controller)
    assert isinstance(AttachError("x"), lexstack.LexstackError)
