"""``velocity_damper(..., unseen_speed V)``: a cell that sees nothing may approach along its rows at
no more than V (compiler/tasks/velocity_damper.py). Checked on the commanded velocities against the
cells' motion by finite differences of their world positions (an oracle that shares no code with the
rows), and in a loop of this file's own in front of a wall the cells see late."""
from __future__ import annotations

import math

import numpy as np
import pinocchio as pin
import pytest
from hypothesis import given, settings, strategies as st

import lexstack
from lexstack.runtime.controller import RobotState, StepStatus

RANGE, D_MIN, GAIN, DT = 0.06, 0.058, 0.1, 0.01
Q0 = np.array([0.0, -1.2, 1.0, -1.4, -1.57, 0.0])

SPEC = """\
robot ur5
control velocity, dt 10 ms
sensor skin = proximity_ring(link upper_arm_link, cells 8, radius 6 cm, at 20 cm, range 6 cm,
                             rays 5, cone 22.5 deg)
reference goal = joint_posture(q [{goal}] rad)
level joint_limits {{ joint_limits(gain 0.2 /s), velocity_limits() }}
level velocity_damper(skin, d_min 58 mm, gain 0.1 /s, along rays{unseen})
level posture(goal, gain 2 /s)
"""


def _controller(tmp_path, goal: np.ndarray, unseen: float | None):
    text = SPEC.format(goal=", ".join(f"{g:.6f}" for g in goal),
                       unseen="" if unseen is None else f", unseen_speed {unseen} m/s")
    path = tmp_path / f"unseen_{unseen}.stack"
    path.write_text(text)
    return lexstack.load(str(path))


def _cells(c):
    return c.compiled.cells["skin"]


def _world_rays(robot, data, cell, q):
    """(the cell's world position (3,), its ray directions in the world (k, 3)) at q."""
    pin.framesForwardKinematics(robot.model, data, q)
    M = data.oMf[robot.model.getFrameId(cell.link)]
    return M.rotation @ np.asarray(cell.position) + M.translation, np.asarray(cell.ray_directions()) @ M.rotation.T


def _approach_rates(robot, cell, q, qdot, h=1e-7):
    """Per ray direction of ``cell``, the rate [m/s] at which the cell moves along it under qdot
    (finite differences of its world position)."""
    data = robot.model.createData()
    p0, rays = _world_rays(robot, data, cell, q)
    p1, _ = _world_rays(robot, data, cell, pin.integrate(robot.model, q, qdot * h))
    return rays @ ((p1 - p0) / h)


def _toward(robot, cell, q, distance):
    """A joint posture that moves ``cell`` ``distance`` [m] along its outward normal from q (the
    Jacobian of its position by finite differences, least squares)."""
    data = robot.model.createData()
    p0, rays = _world_rays(robot, data, cell, q)
    J = np.zeros((3, robot.model.nv))
    for j in range(robot.model.nv):
        dq = np.zeros(robot.model.nv)
        dq[j] = 1e-6
        J[:, j] = (_world_rays(robot, data, cell, pin.integrate(robot.model, q, dq))[0] - p0) / 1e-6
    return q + np.linalg.lstsq(J, distance * rays[0], rcond=None)[0]


@settings(max_examples=12, deadline=None)
@given(st.sampled_from([0.02, 0.05]), st.integers(0, 7), st.sampled_from([None, 0.03, 0.045]))
def test_a_cell_that_sees_nothing_approaches_at_most_the_unseen_speed(tmp_path_factory, speed, pulled, seen_at):
    """The posture pulls cell ``pulled`` out along its normal (without unseen_speed, some cell that
    sees nothing then moves along one of its rays at 0.12-0.35 m/s); cell (pulled + 4) % 8 (the far
    side) sees something at ``seen_at`` or nothing. Every cell that sees nothing moves along each of
    its rays at no more than ``speed``, and one of them at that speed (the bound is what holds the
    arm back); without unseen_speed at more than twice that."""
    tmp_path = tmp_path_factory.mktemp("unseen")
    probe = _controller(tmp_path, Q0, None)
    robot = probe.robot
    cells = _cells(probe)
    goal = _toward(robot, cells[pulled], Q0, 0.2)
    readings = np.full(8, math.inf)
    far = (pulled + 4) % 8
    if seen_at is not None:
        readings[far] = seen_at
    fastest = {}
    for unseen in (speed, None):
        c = _controller(tmp_path, goal, unseen)
        step = c.step(RobotState(Q0, np.zeros(6)), {"skin": readings})
        assert step.status is StepStatus.OK
        rates = {i: _approach_rates(robot, cell, Q0, step.command) for i, cell in enumerate(cells)}
        fastest[unseen] = max(rates[i].max() for i in range(8) if not readings[i] < RANGE)
        if unseen is not None:
            for i in range(8):
                if not readings[i] < RANGE:
                    assert rates[i].max() <= speed * (1 + 1e-6) + 1e-9, (i, rates[i])
            if seen_at is not None:
                assert rates[far].max() <= GAIN * (seen_at - D_MIN) + 1e-9
    assert fastest[speed] == pytest.approx(speed, rel=1e-6)
    assert fastest[None] > 2 * speed


def _wall_readings(robot, data, cells, q, wall_point, wall_normal):
    """Per cell, the nearest distance [m] along its rays to the plane through ``wall_point`` with unit
    normal ``wall_normal`` (pointing at the arm), inf beyond the range: what the cell reads."""
    out = np.full(len(cells), math.inf)
    for i, cell in enumerate(cells):
        p, rays = _world_rays(robot, data, cell, q)
        gap = float(wall_normal @ (p - wall_point))          # the cell's height above the plane
        facing = -(rays @ wall_normal)                        # how squarely each ray meets it
        hits = [gap / f for f in facing if f > 1e-9 and gap >= 0.0]
        if gap < 0.0:
            out[i] = 0.0
        elif hits and min(hits) < cell.range:
            out[i] = min(hits)
    return out


@pytest.mark.parametrize("lag", [1, 3])
def test_a_wall_seen_late_is_met_at_the_unseen_speed(tmp_path, lag):
    """A loop of this file's own (q ← q + dt q̇): the posture pulls cell 0 out along its normal at
    up to 0.4 m/s toward a wall 10 cm away, the readings (exact, of the rays' hits on the wall) reach
    the controller ``lag`` ticks late. With unseen_speed 0.05 m/s the cell comes no nearer than the
    range less what 0.05 m/s covers in lag + 1 ticks; without it, the wall is first seen from farther
    in and the cell ends nearer."""
    probe = _controller(tmp_path, Q0, None)
    robot, cells = probe.robot, _cells(probe)
    data = robot.model.createData()
    p0, rays = _world_rays(robot, data, cells[0], Q0)
    wall_normal = -rays[0]
    wall_point = p0 + 0.10 * rays[0]
    goal = _toward(robot, cells[0], Q0, 0.2)
    closest = {}
    for unseen in (0.05, None):
        c = _controller(tmp_path, goal, unseen)
        q = Q0.copy()
        late = [np.full(8, math.inf)] * lag
        nearest = math.inf
        for k in range(150):
            true = _wall_readings(robot, data, cells, q, wall_point, wall_normal)
            nearest = min(nearest, float(true.min()))
            late.append(true)
            step = c.step(RobotState(q, np.zeros(6)), {"skin": late.pop(0)}, time_s=k * DT)
            assert step.status is StepStatus.OK
            q = pin.integrate(robot.model, q, step.command * DT)
        closest[unseen] = nearest
    assert closest[0.05] >= RANGE - 0.05 * (lag + 1) * DT - 1e-4, closest
    assert closest[None] < closest[0.05] - 0.002, closest
