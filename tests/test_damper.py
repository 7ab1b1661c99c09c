"""The velocity-damper rows mean what eq. 2.10 says."""
from __future__ import annotations

import numpy as np
import pinocchio as pin
from hypothesis import given, settings, strategies as st

from lexstack.compiler.resolve import resolve
from lexstack.compiler.stack import compile_spec
from lexstack.dsl import load_spec

from conftest import SPECS

_state = {}


def stack():
    if not _state:
        spec = load_spec(SPECS / "ur5_skin.stack")
        robot = resolve(spec)
        _state["spec"], _state["robot"], _state["stack"] = spec, robot, compile_spec(spec, robot)
    return _state["spec"], _state["robot"], _state["stack"]


@settings(max_examples=40)
@given(seed=st.integers(0, 2**31 - 1))
def test_damper_rows_are_normal_projected_cell_jacobians(seed):
    spec, robot, st_ = stack()
    rng = np.random.default_rng(seed)
    q = rng.uniform(-np.pi, np.pi, 6)
    cells = st_.cells["skin"]
    d = rng.uniform(0.0, 0.08, len(cells))
    d[rng.random(len(cells)) < 0.3] = np.inf      # nothing seen
    rows = st_.evaluate({"q": q, "v": np.zeros(6), "d_skin": d, "ref_trajectory_q": q,
                         "ref_trajectory_v": np.zeros(6)})
    damper = rows[1]
    task = next(t for t in spec.tasks() if t[1].KIND == "velocity_damper")[1]
    m = robot.model
    data = m.createData()
    pin.framesForwardKinematics(m, data, q)
    for i, cell in enumerate(cells):
        fid = robot.frame_id(cell.link)
        M = data.oMf[fid]
        point_frame = pin.SE3(np.eye(3), np.array(cell.position))
        # Jacobian of the cell point, world aligned: shift the link's frame Jacobian
        J6 = pin.computeFrameJacobian(m, data, q, fid, pin.LOCAL_WORLD_ALIGNED)
        r = M.rotation @ np.array(cell.position)
        Jp = J6[:3] - pin.skew(r) @ J6[3:]
        n = M.rotation @ np.array(cell.normal)
        np.testing.assert_allclose(damper.A[i], n @ Jp, atol=1e-10)
        assert damper.lb[i] == -np.inf
        if d[i] < cell.range:
            np.testing.assert_allclose(damper.ub[i], task.gain * (d[i] - task.d_min), atol=1e-12)
        else:
            assert damper.ub[i] == np.inf
        del point_frame


def test_a_satisfied_damper_keeps_the_distance_above_d_min():
    """Integrating ḋ = −nᵀJq̇ at the bound gives d − d_min ≥ (d0 − d_min) e^{−Kt} (eq. 2.9)."""
    spec, robot, st_ = stack()
    task = next(t for t in spec.tasks() if t[1].KIND == "velocity_damper")[1]
    d, dt = 0.059, 0.01
    for _ in range(1000):
        rate = task.gain * (d - task.d_min)          # the largest approach rate allowed
        d -= rate * dt
        assert d > task.d_min
