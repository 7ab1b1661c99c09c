"""The support polygon's half-planes against an independent convex hull (qhull, through scipy), the
compiled function's own hull against them, and the Talos rows against the soles' hull at each state."""
from __future__ import annotations

import casadi as ca
import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st
from scipy.spatial import ConvexHull

from lexstack.compiler.records import convex_hull, support_polygon
from lexstack.compiler.support_hull import support_half_planes

ROWS = 8
MARGIN = 0.01


@st.composite
def general_points(draw):
    """3–8 points in general position (no three collinear, no duplicates: what qhull agrees on)."""
    seed = draw(st.integers(0, 2**31 - 1))
    k = draw(st.integers(3, ROWS))
    return np.random.default_rng(seed).uniform(-0.3, 0.3, size=(k, 2))


@st.composite
def awkward_points(draw):
    """Points on a coarse grid, with repeats: duplicates and collinear corners, as two feet side by
    side give (a foot's edge lines up with the other's)."""
    seed = draw(st.integers(0, 2**31 - 1))
    k = draw(st.integers(1, 12))
    rng = np.random.default_rng(seed)
    pts = rng.integers(-3, 4, size=(k, 2)) * 0.05
    return np.vstack([pts, pts[: rng.integers(0, k + 1)]])


def rows_of(B, b):
    used = np.isfinite(b)
    return B[used], b[used]


@settings(max_examples=200)
@given(general_points())
def test_the_half_planes_are_the_hull_edges_qhull_finds(pts):
    B, b = support_polygon(pts, MARGIN, ROWS)
    hull = ConvexHull(pts)
    Bu, bu = rows_of(B, b)
    assert len(bu) == len(hull.vertices)                      # one row per edge
    np.testing.assert_allclose(np.linalg.norm(Bu, axis=1), 1.0, rtol=1e-12)
    # every point is inside, shrunk by the margin; each vertex is on exactly two edge lines
    slack = Bu @ pts.T - (bu + MARGIN)[:, None]
    assert slack.max() <= 1e-12
    on = np.abs(slack) <= 1e-12
    assert (on.sum(axis=0)[hull.vertices] == 2).all()
    # the same edges as qhull's facets (its equations are outward unit normals and offsets)
    ours, theirs = np.c_[Bu, bu + MARGIN], np.c_[hull.equations[:, :2], -hull.equations[:, 2]]
    nearest = np.abs(ours[:, None, :] - theirs[None, :, :]).max(axis=2)
    assert nearest.min(axis=1).max() <= 1e-9 and nearest.min(axis=0).max() <= 1e-9
    # the rows follow the hull counter-clockwise from its lowest-x vertex
    vertices = convex_hull(pts)
    np.testing.assert_allclose(vertices[0], pts[np.lexsort((pts[:, 1], pts[:, 0]))[0]])
    area2 = np.sum(vertices[:, 0] * np.roll(vertices[:, 1], -1) - np.roll(vertices[:, 0], -1) * vertices[:, 1])
    assert area2 > 0


@settings(max_examples=200)
@given(awkward_points())
def test_duplicate_and_collinear_corners_give_no_degenerate_row(pts):
    B, b = support_polygon(pts, MARGIN, ROWS)
    assert B.shape == (ROWS, 2) and b.shape == (ROWS,)
    padding = ~np.isfinite(b)
    assert (b[padding] == np.inf).all() and (B[padding] == 0).all()
    Bu, bu = rows_of(B, b)
    if len(bu):
        np.testing.assert_allclose(np.linalg.norm(Bu, axis=1), 1.0, rtol=1e-12)
        assert (Bu @ pts.T - (bu + MARGIN)[:, None]).max() <= 1e-12       # every corner inside
    unique = np.unique(np.round(pts, 12), axis=0)
    if len(unique) >= 3 and np.linalg.matrix_rank(unique[1:] - unique[0]) == 2:
        hull = ConvexHull(unique)
        assert len(bu) == len(hull.vertices)          # collinear corners are no vertices
        assert len(np.unique(np.round(Bu, 9), axis=0)) == len(bu)      # no edge twice


@settings(max_examples=200)
@given(st.one_of(general_points(), awkward_points()), st.sampled_from([0.0, MARGIN]))
def test_the_compiled_hull_is_the_monotone_chains(pts, margin):
    """The support polygon the compiled function builds (compiler/support_hull.py: Jarvis's march in
    branch-free expressions) against the monotone chain above, on points in general position and on
    a grid with duplicates and collinear corners: the same rows in the same order, to 1e-12."""
    rows = max(len(pts), 1)
    x, y = ca.SX.sym("x", len(pts)), ca.SX.sym("y", len(pts))
    B_sx, b_sx = support_half_planes([x[i] for i in range(len(pts))], [y[i] for i in range(len(pts))], margin, rows)
    B, b = (np.array(v) for v in ca.Function("hull", [x, y], [B_sx, b_sx])(pts[:, 0], pts[:, 1]))
    B_ref, b_ref = support_polygon(pts, margin, rows)
    b = b.ravel()
    np.testing.assert_array_equal(np.isfinite(b), np.isfinite(b_ref))
    np.testing.assert_allclose(B, B_ref, atol=1e-12)
    np.testing.assert_allclose(b[np.isfinite(b)], b_ref[np.isfinite(b_ref)], atol=1e-12)


@settings(max_examples=40, deadline=None)
@given(seed=st.integers(0, 2**31 - 1), size=st.sampled_from([1e-4, 1e-3, 1e-2, 0.05]))
def test_the_compiled_rows_bound_the_capture_point_by_the_hull_of_the_soles_now(seed, size):
    """The Talos balance stack's capture-point rows at rest (v = 0: ξ = c), the legs moved by
    ``size`` [rad] per joint: each row's bound is b_i − B_i c_xy with (B, b) the hull of the soles'
    corners where pinocchio puts them at this q (the qhull-checked monotone chain above, the task's
    2 mm margin: tests/capture_point_rows.polygon_at) and c pinocchio's CoM — every tick's own
    polygon, whatever the compiled function saw before."""
    import pinocchio as pin
    from lexstack.compiler.inputs import TickInputs
    from lexstack.compiler.resolve import resolve
    from lexstack.compiler.stack import compile_spec
    from lexstack.dsl import load_spec

    from capture_point_rows import polygon_at
    from conftest import SPECS
    if "stack" not in _talos:
        spec = load_spec(SPECS / "talos_balance.stack.yaml")
        robot = resolve(spec)
        _talos.update(stack=compile_spec(spec, robot), robot=robot, spec=spec)
    compiled, robot = _talos["stack"], _talos["robot"]
    rng = np.random.default_rng(seed)
    q = robot.posture("half_sitting").copy()
    ti = TickInputs(compiled, robot)
    ti.reset(q)
    n = robot.n_actuated
    refs = {"initial": (q[7:], np.zeros(n))}
    targets = {"target": (np.zeros(3), np.eye(3))}
    data = robot.model.createData()
    li, task = next((li, t) for li, lv in enumerate(compiled.levels) for t in lv.tasks if t.kind == "capture_point")
    for _ in range(6):
        q = q.copy()
        q[7:19] += rng.uniform(-size, size, 12)                # the leg joints
        rows = compiled.evaluate(ti.values(q, np.zeros(robot.nv), {}, refs, targets))
        ub = rows[li].ub[task.start:task.stop]
        B, b, _ = polygon_at(compiled, robot.model, q, task.label, _talos["spec"])
        com = pin.centerOfMass(robot.model, data, q)
        np.testing.assert_array_equal(np.isfinite(ub), np.isfinite(b))
        finite = np.isfinite(b)
        assert finite.sum() >= 3
        np.testing.assert_allclose(ub[finite], (b - B @ com[:2])[finite], atol=1e-9)


_talos: dict = {}


def test_the_polygon_rows_of_a_state_do_not_depend_on_the_states_before():
    """The capture-point rows of a state are the same bit for bit whether the controller saw a state
    50 µm away just before or nothing: no memo of the feet's corners (one that reused the polygon
    while they stayed within 0.1 mm changed the command on noisy states)."""
    import pinocchio as pin

    import lexstack
    from lexstack.runtime.controller import RobotState
    from conftest import SPECS

    with lexstack.load(str(SPECS / "talos_balance.stack.yaml")) as warm, \
            lexstack.load(str(SPECS / "talos_balance.stack.yaml")) as fresh:
        robot = warm.robot
        q0 = robot.posture("half_sitting")
        v = np.zeros(robot.nv)
        step = np.zeros(robot.nv)
        step[:3] = (5e-5, -3e-5, 0.0)             # the base (and both soles) 50 µm away
        q1 = pin.integrate(robot.model, q0, step)
        warm.reset(RobotState(q0, v))
        fresh.reset(RobotState(q1, v))
        warm.step(RobotState(q0, v))
        a = warm.step(RobotState(q1, v))
        b = fresh.step(RobotState(q1, v))
        balance = [i for i, lv in enumerate(warm.compiled.levels) if lv.name == "balance"][0]
        for x, y in ((a.levels[balance].A, b.levels[balance].A), (a.levels[balance].ub, b.levels[balance].ub)):
            np.testing.assert_array_equal(x, y)
