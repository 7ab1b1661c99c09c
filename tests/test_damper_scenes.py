"""Random scenes, static and moving obstacles around the UR5's skin ring: the velocity damper (with the
obstacles' own motion) never lets a reading fall below d_min − 2 mm while its rows are feasible, and a
run in which it could not keep them says so (relaxed ticks) — never a contact without warning.

A few seeded scenes run in CI; ``pytest -m slow`` runs 200."""
from __future__ import annotations

import numpy as np
import pinocchio as pin
from hypothesis import given, settings
from hypothesis import strategies as st
import pytest

from lexstack.compiler.resolve import resolve
from lexstack.compiler.stack import compile_spec
from lexstack.dsl import parse_spec
from lexstack.dsl.errors import Reporter, SourceText
from lexstack.dsl.scenario import parse_scenario
from lexstack.runtime.loop import RunOptions, Simulation

D_MIN = 0.08
SPEC = f"""\
robot ur5
control velocity, dt 10 ms
sensor skin = proximity_ring(link upper_arm_link, cells 8, radius 6 cm, at 20 cm, range 20 cm, rays 5, cone 22.5 deg)
reference trajectory = joint_trajectory()
level joint_limits(gain 0.2 /s)
level velocity_damper(skin, d_min {D_MIN * 100:g} cm, gain 1 /s, obstacle_speed 0.5 m/s)
level posture(trajectory, gain 1 /s)
"""
HOME = np.radians([0.0, -90.0, 0.0, -90.0, 0.0, 0.0])
_cache = {}


def _stack():
    if "stack" not in _cache:
        src = SourceText("scenes.stack", SPEC)
        spec = parse_spec(src, "stack")
        robot = resolve(spec, Reporter(src))
        compiled = compile_spec(spec, robot, rep=Reporter(src))
        data = robot.model.createData()
        pin.framesForwardKinematics(robot.model, data, robot.configuration(HOME))
        cells = []
        for c in compiled.cells["skin"]:
            M = data.oMf[robot.frame_id(c.link)]
            cells.append((M.rotation @ np.asarray(c.position) + M.translation, M.rotation @ np.asarray(c.normal)))
        _cache["stack"] = (compiled, robot, cells)
    return _cache["stack"]


def _cm(p) -> str:
    return "[" + ", ".join(f"{100 * x:.3f}" for x in p) + "] cm"


def _deg(q) -> str:
    return "[" + ", ".join(f"{x:.4f}" for x in np.degrees(q)) + "] deg"


@st.composite
def scenes(draw):
    """A static sphere off one cell, a sphere that comes at another cell at up to 0.5 m/s and stops
    (possibly inside d_min), and a small joint motion."""
    _, _, cells = _stack()
    k_static, k_moving = draw(st.integers(0, 7)), draw(st.integers(0, 7))
    lateral = st.floats(-0.03, 0.03)
    p, n = cells[k_static]
    r_static = draw(st.floats(0.02, 0.06))
    centre_static = p + n * (r_static + draw(st.floats(0.09, 0.3))) + np.array([0, 0, draw(lateral)])
    p, n = cells[k_moving]
    r_moving = draw(st.floats(0.02, 0.05))
    stop_gap = draw(st.floats(0.0, 0.1))                       # surface-to-cell distance where it stops
    speed = draw(st.floats(0.05, 0.5))
    start = p + n * (r_moving + 0.35)
    stop = p + n * (r_moving + stop_gap)
    start_t = draw(st.floats(0.1, 0.8))
    arrive = start_t + float(np.linalg.norm(stop - start)) / speed
    goal = HOME + np.radians([draw(st.floats(-20, 20)) for _ in range(3)] + [0, 0, 0])
    duration = max(arrive + 0.8, 2.0)
    yaml = f"""\
scenario: scene
robot: ur5
duration: {duration:.3f} s
initial: {{q: "{_deg(HOME)}"}}
trajectory:
  reference: trajectory
  waypoints:
    - {{q: "{_deg(HOME)}"}}
    - {{q: "{_deg(goal)}", duration: 1.5 s}}
obstacles:
  - sphere: {{name: still, position: "{_cm(centre_static)}", radius: {100 * r_static:.3f} cm}}
  - sphere:
      name: coming
      radius: {100 * r_moving:.3f} cm
      position: "{_cm(start)}"
      path:
        - {{time: {start_t:.4f} s, position: "{_cm(start)}"}}
        - {{time: {arrive:.4f} s, position: "{_cm(stop)}"}}
        - {{time: {duration + 1:.4f} s, position: "{_cm(stop)}"}}
"""
    return yaml


def _check(yaml: str) -> None:
    compiled, robot, _ = _stack()
    sc = parse_scenario(SourceText("scene.yaml", yaml))
    s = Simulation(compiled, robot, sc, RunOptions(clearance=False)).run().summary
    assert s["solver_failures"] == 0 and s["fallback_ticks"] == 0, s
    if s["relaxed_ticks"] == 0:
        # the rows held every tick: no reading below d_min − 2 mm, no contact
        assert s["min_distance_m"] >= D_MIN - 0.002, (s["min_distance_m"], yaml)
        assert s["contacts"] == 0, yaml
    # a contact always comes with relaxed ticks: the run said it could not keep the rows
    assert s["contacts"] == 0 or s["relaxed_ticks"] > 0, yaml


@settings(max_examples=4, derandomize=True, deadline=None)
@given(scenes())
def test_random_scenes_keep_d_min_or_report_relaxed(yaml):
    _check(yaml)


@pytest.mark.slow
@settings(max_examples=200, derandomize=True, deadline=None)
@given(scenes())
def test_200_random_scenes_keep_d_min_or_report_relaxed(yaml):
    _check(yaml)
