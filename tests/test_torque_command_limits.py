"""Torque-mode rows of the limits a robot enforces on the command it receives: ``torque_limits``
with the gravity torques included, excluded or both, and ``velocity_limits`` with a ``horizon``.

The oracle is pinocchio's RNEA on the model of the bundled FR3 with its inertias varied (the
compiled stack reads the controller's model, not the file it came from): τ = RNEA(q, v, v̇) and
g = RNEA(q, 0, 0), computed here for each sample, not through the compiler's records."""
from __future__ import annotations

import numpy as np
import pinocchio as pin
import pytest
from hypothesis import given, settings, strategies as st

import lexstack
from lexstack.runtime.controller import RobotState

from conftest import level_rows

SPEC = """robot fr3
control torque, dt 1 ms
level hard dynamics {{ equations_of_motion() }}
level limits {{
  torque_limits(scale {scale} %, gravity {gravity})
  velocity_limits(scale 90 %{horizon})
}}
level posture(initial, kp 10 /s^2)
"""
GRAVITY = ("included", "excluded", "both")


@pytest.fixture(scope="module")
def controllers(tmp_path_factory):
    """{(gravity, horizon [s] or None): controller}"""
    out = {}
    folder = tmp_path_factory.mktemp("torque_command")
    for gravity in GRAVITY:
        for horizon in (None, 0.05):
            path = folder / f"fr3_{gravity}_{horizon}.stack"
            path.write_text(SPEC.format(scale=80, gravity=gravity,
                                        horizon="" if horizon is None else f", horizon {horizon * 1e3:g} ms"))
            c = lexstack.load(path)
            c.reset(RobotState(np.zeros(7), np.zeros(7)))
            out[gravity, horizon] = c
    return out


def limits_level(c, q, v):
    """(A, lb, ub, names) of the 'limits' level at (q, v), without solving anything."""
    rows, names = level_rows(c, q, v, 1)
    return np.asarray(rows.A), np.asarray(rows.lb).ravel(), np.asarray(rows.ub).ravel(), names


def _state(data, model):
    """(q, v, v̇) from hypothesis' draw: q anywhere in the range, its ends included."""
    lo, hi = model.lowerPositionLimit, model.upperPositionLimit
    u = np.asarray(data.draw(st.lists(st.sampled_from([0.0, 1.0]) | st.floats(0.0, 1.0), min_size=7, max_size=7)))
    q = lo + u * (hi - lo)
    v = np.asarray(data.draw(st.lists(st.floats(-2.6, 2.6), min_size=7, max_size=7)))
    a = np.asarray(data.draw(st.lists(st.floats(-40.0, 40.0), min_size=7, max_size=7)))
    return q, v, a


@settings(max_examples=40, derandomize=True, deadline=None)
@given(data=st.data(), gravity=st.sampled_from(GRAVITY), mass_scale=st.floats(0.7, 1.3))
def test_the_torque_rows_bound_what_the_option_names(controllers, data, gravity, mass_scale):
    """Every torque row's margin (ub − A x and A x − lb) is the limit's margin of τ or τ − g at that
    x, for random states (range ends included), accelerations and a controller model whose link
    masses and inertias are scaled, so a row reading the wrong model term or sign fails."""
    c = controllers[gravity, None]
    model = c.model
    saved = [(model.inertias[i].mass, model.inertias[i].inertia.copy()) for i in range(1, model.njoints)]
    try:
        for i in range(1, model.njoints):
            model.inertias[i].mass *= mass_scale
            model.inertias[i].inertia = model.inertias[i].inertia * mass_scale
        q, v, a = _state(data, model)
        A, lb, ub, names = limits_level(c, q, v)
        oracle = model.createData()
        tau = pin.rnea(model, oracle, q, v, a).copy()
        g = pin.rnea(model, oracle, q, np.zeros(7), np.zeros(7)).copy()
    finally:
        for i, (m, inertia) in enumerate(saved, 1):
            model.inertias[i].mass, model.inertias[i].inertia = m, inertia
    limit = 0.8 * np.asarray(model.effortLimit)
    Ax = A @ a
    expected = {"included": [("", tau)], "excluded": [(" without gravity", tau - g)],
                "both": [("", tau), (" without gravity", tau - g)]}[gravity]
    for suffix, torque in expected:
        for j, joint in enumerate(c.robot.joints):
            r = names.index(f"torque_limits[{joint}{suffix}]")
            assert ub[r] - Ax[r] == pytest.approx(limit[j] - torque[j], abs=1e-7)
            assert Ax[r] - lb[r] == pytest.approx(torque[j] + limit[j], abs=1e-7)
    assert sum(n.startswith("torque_limits[") for n in names) == 7 * len(expected)


@settings(max_examples=40, derandomize=True, deadline=None)
@given(data=st.data(), horizon=st.sampled_from([None, 0.05]))
def test_the_velocity_rows_close_the_gap_over_their_horizon(controllers, data, horizon):
    """v̇ within the velocity rows ⟺ v̇ ≤ (v_max − v)/T and ≥ (−v_max − v)/T with T the horizon
    (one period when unset); at either bound (a vertex) the next velocity v + v̇ dt stays within
    ±v_max from a state within it, and from a state past it the rows ask for a way back."""
    c = controllers["included", horizon]
    model = c.model
    q, v, _ = _state(data, model)
    A, lb, ub, names = limits_level(c, q, v)
    vmax = 0.9 * np.asarray(model.velocityLimit)
    T = horizon if horizon is not None else 1e-3
    for j, joint in enumerate(c.robot.joints):
        r = names.index(f"velocity_limits[{joint}]")
        assert np.flatnonzero(A[r]).tolist() == [j] and A[r, j] == pytest.approx(1.0)
        assert ub[r] == pytest.approx((vmax[j] - v[j]) / T, rel=1e-9, abs=1e-9)
        assert lb[r] == pytest.approx((-vmax[j] - v[j]) / T, rel=1e-9, abs=1e-9)
        for bound in (lb[r], ub[r]):
            after = v[j] + bound * 1e-3
            if abs(v[j]) <= vmax[j]:
                assert abs(after) <= vmax[j] + 1e-9
            else:
                assert abs(after) < abs(v[j])
