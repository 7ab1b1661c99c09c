"""The distance damper's rows mean what eq. 2.10 says, checked against pinocchio and finite
differences: ub = K (d − d_min), and A q̇ = −ḋ for any joint velocity."""
from __future__ import annotations

import numpy as np
import pinocchio as pin
from hypothesis import given, settings, strategies as st

import lexstack

SPEC = """\
robot ur5
control velocity, dt 10 ms
level self = distance_damper(wrist_3_link, other upper_arm_link, at [0, 0.05, 0] m, other_at [0, 0, 0.2] m,
                             radius 4 cm, other_radius 6 cm, d_min 5 cm, gain 0.5 /s)
level box = distance_damper(forearm_link, other world, at [0, 0, 0.2] m, other_at [0.4, 0.2, 0.3] m,
                            radius 5 cm, other_radius 10 cm, d_min 2 cm, influence 30 cm, gain 1 /s)
level posture(initial, gain 1 /s)
"""
_cache: dict = {}


def controller():
    if "c" not in _cache:
        _cache["c"] = lexstack.load(SPEC)
    return _cache["c"]


def distance(robot, q, link, at, other, other_at, radii):
    """Surface distance of the two spheres, from pinocchio's frame placements (the oracle)."""
    data = robot.model.createData()
    pin.framesForwardKinematics(robot.model, data, q)
    pa = data.oMf[robot.frame_id(link)].act(np.array(at, dtype=float))
    pb = data.oMf[robot.frame_id(other)].act(np.array(other_at, dtype=float))
    return float(np.linalg.norm(pa - pb)) - sum(radii)


CASES = {"self": ("wrist_3_link", [0, 0.05, 0], "upper_arm_link", [0, 0, 0.2], (0.04, 0.06), 0.05, 0.5, None),
         "box": ("forearm_link", [0, 0, 0.2], "world", [0.4, 0.2, 0.3], (0.05, 0.10), 0.02, 1.0, 0.30)}


@settings(max_examples=40)
@given(seed=st.integers(0, 2**31 - 1))
def test_rows_match_pinocchio_and_finite_differences(seed):
    c = controller()
    robot = c.robot
    rng = np.random.default_rng(seed)
    q = rng.uniform(-np.pi, np.pi, 6)
    c.reset(lexstack.RobotState(q, np.zeros(6)))
    step = c.step(lexstack.RobotState(q, np.zeros(6)))
    for li, name in enumerate(("self", "box")):
        link, at, other, other_at, radii, d_min, gain, influence = CASES[name]
        rows = step.levels[li]
        d = distance(robot, q, link, at, other, other_at, radii)
        expected_ub = gain * (d - d_min) if influence is None or d < influence else np.inf
        if np.isfinite(expected_ub):
            assert abs(rows.ub[0] - expected_ub) < 1e-9
        else:
            assert np.isinf(rows.ub[0])
        # A v = −ḋ along any direction v, by central differences of pinocchio's distance
        v = rng.normal(size=6)
        h = 1e-6
        ddot = (distance(robot, pin.integrate(robot.model, q, v * h), link, at, other, other_at, radii)
                - distance(robot, pin.integrate(robot.model, q, -v * h), link, at, other, other_at, radii)) / (2 * h)
        assert abs(rows.A[0] @ v + ddot) < 1e-6 * max(1.0, np.linalg.norm(v))


def test_the_arm_keeps_its_distance_while_its_posture_pulls_it_in():
    """A posture goal that puts the forearm sphere right inside a ball fixed in the world: the
    damper keeps the surfaces d_min apart (first-order damper: it approaches, never crosses)."""
    robot = controller().robot
    start, goal = np.array([0.0, -1.2, 1.2, 0.0, 0.0, 0.0]), np.array([1.2, -1.2, 1.2, 0.0, 0.0, 0.0])
    data = robot.model.createData()
    pin.framesForwardKinematics(robot.model, data, goal)
    ball = data.oMf[robot.frame_id("forearm_link")].act(np.array([0, 0, 0.2]))
    c = lexstack.load("robot ur5\ncontrol velocity, dt 10 ms\n"
                      "level distance_damper(forearm_link, other world, at [0, 0, 0.2] m, "
                      f"other_at [{ball[0]}, {ball[1]}, {ball[2]}] m, radius 5 cm, other_radius 10 cm, "
                      "d_min 2 cm, gain 1 /s)\nlevel posture(initial, gain 1 /s)\n")
    q = start.copy()
    c.reset(lexstack.RobotState(q, np.zeros(6)))
    closest = np.inf
    for _ in range(1000):
        step = c.step(lexstack.RobotState(q, np.zeros(6)), references={"initial": goal})
        q = q + step.command * c.dt
        closest = min(closest, distance(robot, q, "forearm_link", [0, 0, 0.2], "world", ball, (0.05, 0.10)))
    assert distance(robot, start, "forearm_link", [0, 0, 0.2], "world", ball, (0.05, 0.10)) > 0.2
    assert 0.02 - 1e-3 < closest < 0.03                 # it came close, and stopped at d_min
