"""The velocity-damper rows mean what eq. 2.10 says."""
from __future__ import annotations

import numpy as np
import pinocchio as pin
from hypothesis import given, settings, strategies as st

from lexstack.compiler.resolve import resolve
from lexstack.compiler.skin import SkinCell
from lexstack.compiler.stack import compile_spec
from lexstack.dsl import load_spec
from lexstack.dsl.errors import SourceText
from lexstack.dsl.loader import parse_spec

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
def test_damper_rows_are_direction_projected_cell_jacobians(seed):
    """One row per direction a cell casts a ray along (its normal, then its cone's rays): uᵀ J_cell,
    with J_cell the cell point's Jacobian from pinocchio and u the ray's direction turned into the
    world, and the cell's bound K (d − d_min) on each (+inf when it sees nothing)."""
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
    assert all(c.rays == 5 and c.cone > 0 for c in cells)      # the bundled ring has a cone
    row = 0
    for i, cell in enumerate(cells):
        fid = robot.frame_id(cell.link)
        M = data.oMf[fid]
        # Jacobian of the cell point, world aligned: shift the link's frame Jacobian
        J6 = pin.computeFrameJacobian(m, data, q, fid, pin.LOCAL_WORLD_ALIGNED)
        r = M.rotation @ np.array(cell.position)
        Jp = J6[:3] - pin.skew(r) @ J6[3:]
        directions = cell.ray_directions()
        assert len(directions) == cell.rays
        np.testing.assert_allclose(directions[0], cell.normal, atol=1e-12)
        for k, u in enumerate(directions):
            np.testing.assert_allclose(damper.A[row + k], (M.rotation @ np.asarray(u)) @ Jp, atol=1e-10)
            assert damper.lb[row + k] == -np.inf
            if d[i] < cell.range:
                np.testing.assert_allclose(damper.ub[row + k], task.gain * (d[i] - task.d_min), atol=1e-12)
            else:
                assert damper.ub[row + k] == np.inf
        row += cell.rays
    assert row == damper.A.shape[0]


@settings(max_examples=60)
@given(normal=st.lists(st.floats(-1, 1), min_size=3, max_size=3), rays=st.integers(1, 9),
       cone=st.floats(0.05, 1.2))
def test_a_cells_rays_span_its_cone(normal, rays, cone):
    """The directions a cell casts along: its unit normal, then rays − 1 unit directions at the cone's
    angle from it, evenly around it (their sum lies along the normal, and their components across it
    cancel)."""
    n = np.asarray(normal)
    if np.linalg.norm(n) < 0.1:
        n = np.array([0.0, 0.0, 1.0])
    n = n / np.linalg.norm(n)
    cell = SkinCell("skin", 0, "upper_arm_link", (0.0, 0.0, 0.0), tuple(n), 0.06, rays, cone)
    dirs = np.array(cell.ray_directions())
    assert dirs.shape == (rays, 3)
    np.testing.assert_allclose(np.linalg.norm(dirs, axis=1), 1.0, atol=1e-12)
    np.testing.assert_allclose(dirs[0], n, atol=1e-12)
    if rays > 1:
        np.testing.assert_allclose(dirs[1:] @ n, np.cos(cone), atol=1e-9)
        if rays > 2:
            across = dirs[1:] - np.outer(dirs[1:] @ n, n)
            np.testing.assert_allclose(across.sum(axis=0), 0.0, atol=1e-9)


def test_a_satisfied_damper_keeps_the_distance_above_d_min():
    """Integrating ḋ = −nᵀJq̇ at the bound gives d − d_min ≥ (d0 − d_min) e^{−Kt} (eq. 2.9)."""
    spec, robot, st_ = stack()
    task = next(t for t in spec.tasks() if t[1].KIND == "velocity_damper")[1]
    d, dt = 0.059, 0.01
    for _ in range(1000):
        rate = task.gain * (d - task.d_min)          # the largest approach rate allowed
        d -= rate * dt
        assert d > task.d_min


def test_the_default_bounds_the_normal_alone_as_eq_2_10():
    """Without ``along rays`` a cell has one row, its normal's: the first row of each cell's block of
    the ``along rays`` rows, on the same state."""
    spec, robot, with_rays = stack()
    text = (SPECS / "ur5_skin.stack").read_text()
    assert ", along rays)" in text
    normal = compile_spec(parse_spec(SourceText("normal.stack", text.replace(", along rays)", ")")), "stack"), robot)
    rng = np.random.default_rng(3)
    q = rng.uniform(-np.pi, np.pi, 6)
    d = rng.uniform(0.0, 0.08, 8)
    inputs = {"q": q, "v": np.zeros(6), "d_skin": d, "ref_trajectory_q": q, "ref_trajectory_v": np.zeros(6)}
    one, five = normal.evaluate(inputs)[1], with_rays.evaluate(inputs)[1]
    rays = with_rays.cells["skin"][0].rays
    assert one.A.shape == (8, 6) and five.A.shape == (8 * rays, 6)
    np.testing.assert_allclose(one.A, five.A[::rays], atol=1e-12)
    np.testing.assert_array_equal(one.ub, five.ub[::rays])
