"""Torque-mode joint limits with ``braking``: the rows keep every joint able to stop at its
limit, so they stay feasible next to acceleration limits of the same size.

The oracle is the discrete double integrator the bounds are written for (q' = q + v dt + ½ a dt²,
v' = v + a dt) and the viability condition v² ≤ 2 b (q_max − q), computed here, not from the
compiler's code."""
from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import example, given, settings, strategies as st

import lexstack
from lexstack.runtime.cli import main
from lexstack.runtime.controller import RobotState

from conftest import level_rows

DT = 0.002
SPEC = """robot: {{model: ur5}}
control: {{mode: torque, dt: 2 ms}}
stack:
  - level: dynamics
    hard: true
    tasks:
      - equations_of_motion: {{}}
  - level: constraints
    tasks:
      - acceleration_limits: {{max: {b} rad/s^2}}
      - joint_limits: {{{braking}}}
  - level: tasks
    tasks:
      - posture: {{reference: initial, kp: 30 /s^2}}
"""
BRAKING = (5.0, 30.0)


@pytest.fixture(scope="module")
def controllers(tmp_path_factory):
    """{(b, with braking): controller} for UR5 torque stacks whose acceleration limit is b."""
    out = {}
    for b in BRAKING:
        for braking in (True, False):
            path = tmp_path_factory.mktemp("braking") / f"ur5_{b:g}_{braking}.stack.yaml"
            path.write_text(SPEC.format(b=b, braking=f"braking: {b} rad/s^2" if braking else ""))
            c = lexstack.load(path)
            c.reset(RobotState(np.zeros(6), np.zeros(6)))
            out[b, braking] = c
    return out


def limit_rows(c, q, v):
    """(lb, ub) of the joint_limits rows for state (q, v), without solving anything."""
    rows, names = level_rows(c, q, v, 1)
    keep = [i for i, n in enumerate(names) if n.startswith("joint_limits[")]
    return rows.lb[keep].copy(), rows.ub[keep].copy()


def viable(q, v, lo, hi, b):
    """The oracle: the joint can still stop inside [lo, hi] decelerating at b."""
    return (q <= hi + 1e-12 and q >= lo - 1e-12 and (v <= 0 or v * v <= 2 * b * (hi - q) + 1e-9)
            and (v >= 0 or v * v <= 2 * b * (q - lo) + 1e-9))


def drive_into_the_limit(c, b, joint, q0, v0, steps):
    """Push one joint towards its upper limit as hard as the rows and |a| ≤ b allow, from (q0, v0);
    returns (smallest interval width met, largest overshoot of the limit)."""
    lo, hi = c.robot.position_limits()
    q, v = np.zeros(6), np.zeros(6)
    q[joint], v[joint] = q0, v0
    width, overshoot = math.inf, -math.inf
    for _ in range(steps):
        lb, ub = limit_rows(c, q, v)
        top, bottom = min(ub[joint], b), max(lb[joint], -b)
        width = min(width, top - bottom)
        a = top if top >= bottom else -b        # no admissible a: brake as hard as allowed
        q[joint] += v[joint] * DT + 0.5 * a * DT * DT
        v[joint] += a * DT
        overshoot = max(overshoot, q[joint] - hi[joint])
    return width, overshoot


@settings(max_examples=40, deadline=None)
@given(st.sampled_from(BRAKING), st.integers(0, 5), st.floats(0.0, 0.5), st.sampled_from([0.0, 0.5, 0.9, 1.0]))
@example(5.0, 0, 0.015625, 0.9)     # rides the viability boundary: the interval closes to round-off there
def test_from_any_viable_state_the_joint_stops_at_its_limit_within_the_acceleration_limit(
        controllers, b, joint, room, speed_fraction):
    """A viable state (room to the limit, speed up to the most that can still stop there — the
    vertex included) keeps an admissible acceleration every tick while being pushed into the limit,
    and never passes it."""
    c = controllers[b, True]
    lo, hi = c.robot.position_limits()
    q0 = hi[joint] - room
    v0 = speed_fraction * math.sqrt(2 * b * room)
    assert viable(q0, v0, lo[joint], hi[joint], b)
    width, overshoot = drive_into_the_limit(c, b, joint, q0, v0, steps=120)
    # on the boundary the admissible interval closes to a point: round-off of the one-step bound
    # (2 (q_max − q − v dt) / dt², a difference of nearly equal positions over dt²) is ~1e-9 rad/s²
    assert width >= -1e-6
    assert overshoot <= 1e-9


def test_the_one_step_bound_alone_runs_out_of_acceleration(controllers):
    """Without braking the same push reaches a tick with no acceleration inside both the limit rows
    and |a| ≤ b: the failure the option exists for (what made a Talos arm joint relax its level)."""
    b = 30.0
    c = controllers[b, False]
    lo, hi = c.robot.position_limits()
    width, _ = drive_into_the_limit(c, b, 0, hi[0] - 0.01, 0.46, steps=60)
    assert width < -1.0


@settings(max_examples=60, deadline=None)
@given(st.sampled_from(BRAKING), st.integers(0, 5), st.floats(-1.0, 1.0), st.floats(-3.0, 3.0))
def test_braking_tightens_the_one_step_rows_up_to_b_and_those_are_the_thesis_ones(controllers, b, joint, s, v_j):
    lo, hi = controllers[b, False].robot.position_limits()
    q, v = np.zeros(6), np.zeros(6)
    q[joint] = s * hi[joint]
    v[joint] = v_j
    lb0, ub0 = limit_rows(controllers[b, False], q, v)
    np.testing.assert_allclose(ub0, 2 * (hi - q - v * DT) / DT ** 2, rtol=1e-12)
    np.testing.assert_allclose(lb0, 2 * (lo - q - v * DT) / DT ** 2, rtol=1e-12)
    lb, ub = limit_rows(controllers[b, True], q, v)
    # tighter than the one-step rows, except where those ask to brake harder than b (a state that
    # cannot be saved at b: past a limit, or too fast): there the row asks for b
    assert np.all(ub <= np.maximum(ub0, -b) + 1e-9) and np.all(lb >= np.minimum(lb0, b) - 1e-9)
    # far from both limits and slow, the viability part bounds nothing tighter than what b allows
    if abs(q[joint]) < 0.5 * hi[joint] and abs(v_j) < 1.0:
        assert ub[joint] > b and lb[joint] < -b


def test_braking_in_velocity_mode_is_an_error_at_the_value(tmp_path, capsys):
    path = tmp_path / "v.stack"
    path.write_text("robot ur5\ncontrol velocity, dt 10 ms\nreference trajectory = joint_trajectory()\n"
                    "level joint_limits(gain 0.2 /s, braking 30 rad/s^2)\nlevel posture(trajectory, gain 1 /s)\n")
    assert main(["check", str(path)]) != 0
    err = capsys.readouterr().err
    assert f"{path}:4:" in err and "braking" in err and "applies in torque mode" in err


@settings(max_examples=80, deadline=None)
@given(st.sampled_from(BRAKING), st.integers(0, 5), st.floats(-1.5, 1.5), st.floats(-200.0, 200.0))
def test_every_row_is_consistent_even_past_a_limit_and_at_any_speed(controllers, b, joint, s, v_j):
    """lb ≤ ub in every state — inside the range, past a limit (after a fall, or round-off), at
    any speed — so the relaxed level always has a solution (a row with lb > ub has none)."""
    c = controllers[b, True]
    lo, hi = c.robot.position_limits()
    q, v = np.zeros(6), np.zeros(6)
    q[joint] = s * hi[joint]
    v[joint] = v_j
    lb, ub = limit_rows(c, q, v)
    assert np.all(lb <= ub)
    # and never asks for more than b of braking: an acceleration limit of b always admits the rows
    # (the state-estimate noise of a joint resting on its limit must not make the level infeasible)
    assert np.all(ub >= -b - 1e-9) and np.all(lb <= b + 1e-9)
    if lo[joint] <= q[joint] <= hi[joint]:       # inside the range the one-step rows bound it unchanged
        lb0, ub0 = limit_rows(controllers[b, False], q, v)
        assert lb[joint] >= min(lb0[joint], b) - 1e-9 and ub[joint] <= max(ub0[joint], -b) + 1e-9
