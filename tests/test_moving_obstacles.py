"""Moving obstacles: the damper's estimate of an obstacle's own approach, and a hand that comes at the arm."""
from __future__ import annotations

import math

import numpy as np
import pinocchio as pin
import pytest

from lexstack.compiler.inputs import TickInputs
from lexstack.compiler.resolve import resolve
from lexstack.compiler.stack import compile_spec
from lexstack.dsl import parse_spec
from lexstack.dsl.errors import Reporter, SourceText
from lexstack.dsl.scenario import parse_scenario
from lexstack.runtime.loop import RunOptions, Simulation

SPEC = """\
robot ur5
control velocity, dt 10 ms
sensor skin = proximity_ring(link upper_arm_link, cells 8, radius 6 cm, at 20 cm, range 20 cm, rays 5, cone 22.5 deg)
level joint_limits(gain 0.2 /s)
level velocity_damper(skin, d_min 8 cm, gain 1 /s, obstacle_speed {speed})
level posture(initial, gain 1 /s)
"""
HOME = np.radians([0, -90, 0, -90, 0, 0])


def _compiled(speed: str):
    src = SourceText("moving.stack", SPEC.format(speed=speed))
    spec = parse_spec(src, "stack")
    robot = resolve(spec, Reporter(src))
    return compile_spec(spec, robot, rep=Reporter(src)), robot


def _cell_normal_rate(robot, cell, q, v, h=1e-6) -> float:
    """nᵀ v_cell by finite differences of the cell's world position (an oracle that shares no code)."""
    data = robot.model.createData()

    def world(qq):
        pin.framesForwardKinematics(robot.model, data, qq)
        M = data.oMf[robot.frame_id(cell.link)]
        return M.rotation @ np.asarray(cell.position) + M.translation, M.rotation @ np.asarray(cell.normal)

    p0, n0 = world(q)
    p1, _ = world(pin.integrate(robot.model, q, v * h))
    return float(n0 @ (p1 - p0) / h)


@pytest.mark.parametrize("robot_speed,obstacle_speed", [(0.0, 0.3), (0.4, 0.0), (0.4, 0.3), (-0.4, 0.3),
                                                        (0.4, -0.2), (1.5, 0.5)])
def test_the_approach_estimate_removes_the_robots_own_motion(robot_speed, obstacle_speed):
    """Cell 0 moves along its normal at some rate and the obstacle comes at it (or leaves):
    the estimate is the obstacle's part only, and 0 when it recedes."""
    compiled, robot = _compiled("0.5 m/s")
    inputs = TickInputs(compiled, robot)
    q = robot.configuration(HOME)
    inputs.reset(q)
    cell = compiled.cells["skin"][0]
    v = np.zeros(6)
    v[1] = robot_speed / 0.2           # shoulder lift: cell 0 (20 cm out) moves along its normal
    rate = _cell_normal_rate(robot, cell, q, v)
    assert rate == pytest.approx(robot_speed, rel=1e-3)
    dt = compiled.dt
    refs = {"initial": (HOME, np.zeros(6))}
    far = np.full(8, np.inf)
    d0 = far.copy()
    d0[0] = 0.15
    first = inputs.values(q, v, {"skin": d0}, refs, {})["approach_skin"]
    assert first[0] == -0.5 and not first[1:].any()              # just seen: assumed to come at 0.5 m/s
    d1 = d0.copy()
    d1[0] = d0[0] - (rate + obstacle_speed) * dt                 # both close the gap
    second = inputs.values(q, v, {"skin": d1}, refs, {})["approach_skin"]
    assert second[0] == pytest.approx(-max(obstacle_speed, 0.0), abs=1e-5)
    inputs.reset(q)                                              # a new run forgets the readings
    assert inputs.values(q, v, {"skin": d1}, refs, {})["approach_skin"][0] == -0.5


def _hand(speed: float) -> str:
    """A vertical capsule (radius 4 cm) that comes at cell 0 along its normal at ``speed`` and stops 3 cm
    from it."""
    arrive = 0.2 + 0.32 / speed
    return f"""\
scenario: hand
robot: ur5
duration: 3 s
initial: {{q: "[0, -90, 0, -90, 0, 0] deg"}}
obstacles:
  - capsule:
      name: hand
      radius: 4 cm
      length: 20 cm
      position: "[45, 13.6, 28.9] cm"
      path:
        - {{time: 0.2 s, position: "[45, 13.6, 28.9] cm"}}
        - {{time: {arrive:.4f} s, position: "[13, 13.6, 28.9] cm"}}
        - {{time: 3 s, position: "[13, 13.6, 28.9] cm"}}
"""


@pytest.mark.parametrize("hand_speed", [0.2, 0.5])
def test_an_approaching_hand_is_kept_beyond_d_min_less_1_cm(hand_speed):
    sc = parse_scenario(SourceText("hand.yaml", _hand(hand_speed)))
    out = {}
    for speed in ("0 m/s", "0.5 m/s"):
        compiled, robot = _compiled(speed)
        out[speed] = Simulation(compiled, robot, sc, RunOptions()).run().summary
    moving, static = out["0.5 m/s"], out["0 m/s"]
    assert moving["min_distance_m"] >= 0.08 - 0.01, moving
    assert moving["contacts"] == 0 and moving["solver_failures"] == 0 and moving["fallback_ticks"] == 0
    # the thesis' damper (static obstacles) only slows the robot's own approach: the hand gets close
    assert static["min_distance_m"] < 0.08 - 0.03, static
    assert math.isfinite(moving["min_clearance_m"]) and moving["min_clearance_m"] > static["min_clearance_m"]
