"""CasADi kinematics equal pinocchio's and finite differences."""
from __future__ import annotations

import casadi as ca
import numpy as np
import pinocchio as pin
import pytest
from hypothesis import given, settings, strategies as st

from lexstack.compiler.kinematics import SymbolicKinematics, log3
from lexstack.compiler.robots import load_robot

ROBOTS = {"ur5": (False, ["tool0", "upper_arm_link", "wrist_2_link"]),
          "talos": (True, ["gripper_right_base_link", "left_sole_link", "head_2_link"])}
_cache = {}


def functions(name):
    if name not in _cache:
        floating, frames = ROBOTS[name]
        robot = load_robot(name, floating=floating)
        kin = SymbolicKinematics(robot)
        v = ca.SX.sym("v", robot.nv)
        outs = []
        for f in frames:
            pose = kin.frame_pose(f)
            outs += [kin.at_zero(pose.p), kin.at_zero(pose.R), kin.jacobian(pose.p), kin.bias_acceleration(pose.p, v)]
        com = kin.com()
        outs += [kin.at_zero(com), kin.jacobian(com)]
        _cache[name] = (robot, frames, ca.Function("k", [kin.q, v], outs))
    return _cache[name]


def random_state(robot, seed):
    rng = np.random.default_rng(seed)
    m = robot.model
    if robot.floating:
        q = pin.randomConfiguration(m)
        q[:3] = rng.normal(size=3)
    else:
        lo, hi = robot.position_limits()
        q = rng.uniform(np.maximum(lo, -np.pi), np.minimum(hi, np.pi))
    return q, rng.normal(size=m.nv)


@pytest.mark.parametrize("name", sorted(ROBOTS))
@settings(max_examples=25)
@given(seed=st.integers(0, 2**31 - 1))
def test_frames_jacobians_and_bias_match_pinocchio(name, seed):
    robot, frames, f = functions(name)
    q, v = random_state(robot, seed)
    out = [np.array(o) for o in f(q, v)]
    m = robot.model
    d = m.createData()
    pin.forwardKinematics(m, d, q, v, np.zeros(m.nv))
    pin.updateFramePlacements(m, d)
    for i, fr in enumerate(frames):
        p, R, J, b = out[4 * i: 4 * i + 4]
        fid = robot.frame_id(fr)
        np.testing.assert_allclose(p.ravel(), d.oMf[fid].translation, atol=1e-10)
        np.testing.assert_allclose(R, d.oMf[fid].rotation, atol=1e-10)
        Jp = pin.computeFrameJacobian(m, d, q, fid, pin.LOCAL_WORLD_ALIGNED)[:3]
        np.testing.assert_allclose(J, Jp, atol=1e-10)
        acc = pin.getFrameClassicalAcceleration(m, d, fid, pin.LOCAL_WORLD_ALIGNED).linear
        np.testing.assert_allclose(b.ravel(), acc, atol=1e-9)
    c, Jc = out[-2:]
    np.testing.assert_allclose(c.ravel(), pin.centerOfMass(m, d, q), atol=1e-10)
    np.testing.assert_allclose(Jc, pin.jacobianCenterOfMass(m, d, q), atol=1e-10)


@pytest.mark.parametrize("name", sorted(ROBOTS))
@settings(max_examples=15)
@given(seed=st.integers(0, 2**31 - 1))
def test_jacobians_match_finite_differences(name, seed):
    robot, frames, f = functions(name)
    q, _ = random_state(robot, seed)
    zero = np.zeros(robot.nv)
    out = f(q, zero)
    h = 1e-6
    for i in range(len(frames)):
        J = np.array(out[4 * i + 2])
        for k in range(robot.nv):
            dv = np.zeros(robot.nv)
            dv[k] = h
            qp = pin.integrate(robot.model, q, dv)
            qm = pin.integrate(robot.model, q, -dv)
            fd = (np.array(f(qp, zero)[4 * i]) - np.array(f(qm, zero)[4 * i])).ravel() / (2 * h)
            np.testing.assert_allclose(J[:, k], fd, atol=1e-6)


@settings(max_examples=50)
@given(st.lists(st.floats(-3.0, 3.0), min_size=3, max_size=3))
def test_log3_inverts_the_exponential(w):
    w = np.array(w)
    if np.linalg.norm(w) > np.pi - 1e-3:
        w = w / np.linalg.norm(w) * (np.pi - 1e-3)
    R = pin.exp3(w)
    got = np.array(ca.Function("l", [], [log3(ca.SX(ca.DM(R)))])()["o0"]).ravel()
    np.testing.assert_allclose(got, w, atol=1e-6)
