"""Planned references: the language, the planner's geometry against MuJoCo, the stall monitor, the
path follower, OMPL's paths against an independent distance oracle, and the replanning runs."""
from __future__ import annotations

import math

import mujoco
import numpy as np
import pytest
from hypothesis import given, settings, strategies as st
from scipy.spatial import ConvexHull

from lexstack.compiler.resolve import resolve
from lexstack.compiler.stack import LevelInfo, LevelRows, TaskRows, compile_spec
from lexstack.compiler.stack_records import PlannedRecord
from lexstack.dsl import SpecError, parse_spec
from lexstack.dsl.errors import Reporter, SourceText
from lexstack.dsl.scenario import parse_scenario
from lexstack.runtime.loading import prepare
from lexstack.runtime.loop import RunOptions, Simulation
from lexstack.runtime.plan_worker import STATES_PER_SECOND
from lexstack.runtime.planning import (LOOKAHEAD_PERIOD, JointPlanner, LinkHulls, PathFollower, PlanningOptions,
                                       SensedObstacles, StallMonitor, damper_active, damper_rows, path_ahead,
                                       shape_points)
from lexstack.runtime.world import build_world

from conftest import SPECS

SCEN = SPECS / "scenarios"

HEAD = """\
robot ur5
control velocity, dt 10 ms
sensor skin = proximity_ring(link upper_arm_link, cells 8, radius 6 cm, at 20 cm, range 6 cm)
"""
LEVELS = """\
level joint_limits(gain 0.2 /s)
level velocity_damper(skin, d_min 58 mm, gain 0.1 /s)
level posture(trajectory, gain 1 /s, feedforward true)
"""
GOAL = "[0, -40, 60, -110, -90, 0] deg"


def _compile(text: str, fmt: str = "stack"):
    src = SourceText("p.stack" if fmt == "stack" else "p.stack.yaml", text)
    spec = parse_spec(src, fmt)
    robot = resolve(spec, Reporter(src))
    return compile_spec(spec, robot, rep=Reporter(src))


# -- the language -----------------------------------------------------------------------------
def test_text_and_yaml_give_the_same_planned_reference():
    text = HEAD + f"reference trajectory = planned(goal {GOAL}, planner rrt_star, stall 2 s, clearance 5 cm, " \
                  f"speed 0.2 rad/s, lead 2 deg, budget 0.5 s, seed 7, progress 1 deg, ahead 20 deg)\n" + LEVELS
    yaml = f"""\
robot: {{model: ur5}}
control: {{mode: velocity, dt: 10 ms}}
sensors:
  skin: {{proximity_ring: {{link: upper_arm_link, cells: 8, radius: 6 cm, at: 20 cm, range: 6 cm}}}}
references:
  trajectory: {{planned: {{goal: "{GOAL}", planner: rrt_star, stall: 2 s, clearance: 5 cm, speed: 0.2 rad/s,
                          lead: 2 deg, budget: 0.5 s, seed: 7, progress: 1 deg, ahead: 20 deg}}}}
stack:
  - joint_limits: {{gain: 0.2 /s}}
  - velocity_damper: {{sensors: [skin], d_min: 58 mm, gain: 0.1 /s}}
  - posture: {{reference: trajectory, gain: 1 /s, feedforward: true}}
"""
    a = _compile(text).references["trajectory"]
    b = _compile(yaml, "yaml").references["trajectory"]
    assert a == b
    assert isinstance(a, PlannedRecord) and a.planner == "rrt_star" and a.seed == 7
    assert a.stall == 2.0 and a.clearance == pytest.approx(0.05) and a.budget == 0.5
    assert a.lead == pytest.approx(math.radians(2)) and a.progress == pytest.approx(math.radians(1))
    assert a.ahead == pytest.approx(math.radians(20))
    default = _compile(HEAD + f"reference trajectory = planned(goal {GOAL})\n" + LEVELS).references["trajectory"]
    assert default.ahead == 0.0                                    # by default only a stall replans
    assert a.goal == pytest.approx(np.radians([0, -40, 60, -110, -90, 0]).tolist())


@pytest.mark.parametrize("reference,at,message", [
    ("planned(planner prm)", "prm", "valid choices: rrt_connect, rrt, rrt_star"),
    ("planned(stall 0 s)", "0 s", "'stall' must be > 0"),
    ("planned(goal [0, 1] rad)", "[0, 1]", "goal has 2 joint values, robot 'ur5' has 6"),
    ("planned(clearance 3 rad)", "3 rad", "an angle, but this parameter is a length"),
    ("planned(ahead 5 cm)", "5 cm", "a length, but this parameter is an angle"),
    ("planned(ahead -5 deg)", "-5 deg", "'ahead' must be ≥ 0 rad, got -5 deg"),
])
def test_bad_planned_references_point_at_the_value(reference, at, message):
    line = f"reference trajectory = {reference}"
    src = SourceText("p.stack", HEAD + line + "\n" + LEVELS)
    with pytest.raises(SpecError) as info:
        spec = parse_spec(src, "stack")
        resolve(spec, Reporter(src))
    d = info.value.first
    assert (d.loc.line, d.loc.column) == (4, line.index(at) + 1), info.value.render()
    assert message in info.value.render()
    assert "Traceback" not in info.value.render()


def test_a_planned_reference_without_a_damper_is_refused():
    text = HEAD + f"reference trajectory = planned(goal {GOAL})\n" \
                  "level joint_limits(gain 0.2 /s)\nlevel posture(trajectory, gain 1 /s)\n"
    with pytest.raises(SpecError) as info:
        _compile(text)
    rendered = info.value.render()
    assert "replans when the tracking stalls" in rendered and "velocity_damper" in rendered
    assert info.value.first.loc.line == 4


@pytest.mark.parametrize("reference", ["cycle()", "planned(cycle true)"])
def test_a_loop_needs_two_waypoints_and_check_says_where(reference):
    from lexstack.compiler.resolve import check_scenario_against
    src = SourceText("loop.stack", HEAD + f"reference trajectory = {reference}\n" + LEVELS)
    spec = parse_spec(src, "stack")
    robot = resolve(spec, Reporter(src))
    text = ("scenario: one\nrobot: ur5\nduration: 1 s\ntrajectory:\n  reference: trajectory\n  waypoints:\n"
            "    - {q: \"[0, -90, 0, -90, 0, 0] deg\"}\n")
    sc_src = SourceText("one.yaml", text)
    rep = Reporter(sc_src)
    check_scenario_against(parse_scenario(sc_src), spec, robot, rep)
    d = rep.diagnostics[0]
    assert (d.loc.line, d.loc.column) == (7, 5) and "needs at least 2, got 1" in d.message


def test_a_planned_reference_needs_a_goal():
    from lexstack.runtime.references import ReferenceSetupError
    from lexstack.runtime.controller import Controller
    compiled = _compile(HEAD + "reference trajectory = planned()\n" + LEVELS)
    _, _, robot, _ = prepare(str(SPECS / "ur5_skin.stack"), None)
    with pytest.raises(ReferenceSetupError, match="has no goal"):
        Controller(compiled, robot).reset(__import__("lexstack").RobotState(np.zeros(6), np.zeros(6)))


# -- geometry ------------------------------------------------------------------------------------
@pytest.fixture(scope="module")
def ur5():
    _, _, robot, compiled = prepare(str(SPECS / "ur5_skin.stack"), None)
    return robot, compiled


@pytest.fixture(scope="module")
def probe_world(ur5):
    """A MuJoCo scene of the UR5 with one 1 mm sphere to move around: the distance oracle."""
    robot, compiled = ur5
    sc = parse_scenario(SourceText("probe.yaml", "scenario: probe\nrobot: ur5\nduration: 1 s\nobstacles:\n"
                                                 "  - sphere: {name: probe, position: '[1, 1, 1] m', radius: 1 mm}\n"))
    w = build_world(robot, compiled, sc)
    moving = [int(g) for g in w.robot_geoms if w.model.body_weldid[w.model.geom_bodyid[g]] != 0]
    return w, int(w.obstacle_geoms[0]), moving


def _true_distance(w, probe, moving, point) -> float:
    w.model.geom_pos[probe] = point
    mujoco.mj_forward(w.model, w.data)
    return min(mujoco.mj_geomDistance(w.model, w.data, g, probe, 1.0, None) for g in moving) + 0.001


def test_the_hull_distance_is_a_lower_bound_of_mujocos_and_close_to_it(ur5, probe_world):
    robot, _ = ur5
    w, probe, moving = probe_world
    hulls = LinkHulls(robot)
    rng = np.random.default_rng(3)
    gaps = []
    for _ in range(40):
        joints = rng.uniform(-math.pi, math.pi, 6)
        q = robot.configuration(joints)
        w.set_state(q)
        centres = w.data.geom_xpos[moving]
        for _ in range(6):
            # around a link: inside it, on it and up to 15 cm off, every direction
            p = centres[rng.integers(len(centres))] + rng.normal(size=3) * rng.uniform(0.0, 0.15)
            truth = _true_distance(w, probe, moving, p)
            bound = hulls.distance_bound(q, p[None, :])
            assert bound <= truth + 1e-6, (joints, p, bound, truth)
            if 0.0 < truth < 0.15:
                gaps.append(truth - bound)
    # conservative, not useless: a few millimetres below the truth near the robot (the facet-plane
    # distance is loosest off a hull's corners: up to ~2 cm)
    assert len(gaps) > 40 and np.median(gaps) < 0.005 and max(gaps) < 0.03


@pytest.mark.parametrize("shape", ["box", "sphere", "capsule", "cylinder"])
def test_primitive_shapes_are_inside_the_hull_of_their_points(shape):
    import coal
    g = {"box": coal.Box(0.2, 0.1, 0.4), "sphere": coal.Sphere(0.07), "capsule": coal.Capsule(0.05, 0.3),
         "cylinder": coal.Cylinder(0.04, 0.2)}[shape]
    hull = ConvexHull(shape_points(g, shape))
    rng = np.random.default_rng(0)
    u = rng.normal(size=(4000, 3))
    u /= np.linalg.norm(u, axis=1, keepdims=True)
    if shape == "box":
        surface = u / np.abs(u / np.array([0.1, 0.05, 0.2])).max(axis=1, keepdims=True)
    elif shape == "sphere":
        surface = 0.07 * u
    elif shape == "capsule":          # coal: halfLength is half the cylinder part, along z
        surface = 0.05 * u + np.sign(u[:, 2:3]) * np.array([0, 0, 0.15])
    else:
        ring = u[:, :2] / np.linalg.norm(u[:, :2], axis=1, keepdims=True)
        surface = np.column_stack([0.04 * ring, rng.uniform(-0.1, 0.1, len(u))])
        surface = np.vstack([surface, np.column_stack([0.04 * ring, np.full(len(u), 0.1)])])
    inside = surface @ hull.equations[:, :3].T + hull.equations[:, 3]
    assert inside.max() <= 1e-9


def test_sensed_points_merge_on_the_grid():
    s = SensedObstacles(voxel=0.01)
    assert s.add(np.array([[0.001, 0.001, 0.001], [0.002, 0.003, 0.004], [0.5, 0.5, 0.5]])) == 2
    assert s.add(np.array([[0.5, 0.5, 0.501]])) == 0 and len(s) == 2
    assert s.points.shape == (2, 3)
    assert s.add(np.array([[-0.001, 0.0, 0.0]])) == 1             # the other side of a grid line
    m = SensedObstacles(voxel=0.01, memory=1.0)
    m.add(np.array([[0.0, 0.0, 0.0], [1.0, 0.0, 0.0]]), t=0.0)
    m.add(np.array([[1.0, 0.0, 0.0]]), t=0.8)                     # seen again: remembered longer
    assert m.forget(1.5) == 1 and np.allclose(m.points, [[1.0, 0.0, 0.0]])


# -- the stall monitor and the path follower ----------------------------------------------------
def test_the_stall_monitor_fires_only_without_progress_while_a_damper_is_active():
    m = StallMonitor(window=1.0, progress=0.01)
    t = np.arange(0.0, 3.0, 0.01)
    fired = [m.stalled(ti, 1.0, True) for ti in t]
    assert not any(fired[:100]) and fired[100]          # 1 s with the distance stuck at 1 rad
    m = StallMonitor(window=1.0, progress=0.01)
    assert not any(m.stalled(ti, 1.0 - 0.02 * ti, True) for ti in t)      # progress: 20 mrad/s
    m = StallMonitor(window=1.0, progress=0.01)
    assert not any(m.stalled(ti, 1.0, (k % 50) != 0) for k, ti in enumerate(t))   # damper released twice a second


def test_the_path_follower_moves_at_its_speed_and_waits_for_the_robot():
    W = np.array([[0.0, 0.0], [1.0, 0.5], [1.0, 1.5]])
    f = PathFollower(W, speed=0.5, lead=0.05)
    assert f.length == pytest.approx(2.0)
    q = W[0].copy()
    for _ in range(100):                         # a robot that sits exactly on the reference
        f.advance(q, 0.01)
        q, v = f.point()
    assert f.s == pytest.approx(0.5) and np.abs(v).max() == pytest.approx(0.5)
    f.advance(q + 0.2, 0.01)                     # the robot is held back: the point waits, v_ref is 0
    q_wait, v_wait = f.point()
    assert f.s == pytest.approx(0.5) and not v_wait.any()
    for _ in range(1000):
        f.advance(f.point()[0], 0.01)
    q_end, v_end = f.point()
    assert np.allclose(q_end, W[-1]) and not v_end.any()


def test_damper_activity_is_read_from_the_rows_at_the_solution():
    info = [LevelInfo("damper", False, (TaskRows("d", "velocity_damper", 0, 2, 1.0, False, "damper", True),),
                      ("d[0]", "d[1]"), (False, False))]
    rows = [LevelRows(np.array([[1.0, 0.0], [0.0, 1.0]]), np.full(2, -1e30), np.array([0.1, 1e30]),
                      np.zeros(2, bool))]
    blocks = damper_rows(info)
    assert blocks == [(0, 0, 2)]
    assert damper_active(blocks, rows, np.array([0.1, 5.0]))           # first row at its bound
    assert not damper_active(blocks, rows, np.array([0.05, 5.0]))      # below it; the second row bounds nothing


# -- OMPL against the oracle ----------------------------------------------------------------------
def _wall(robot):
    """Points on a plate across the straight path of ur5-detour's arm, at the skin ring's height."""
    ys, zs = np.meshgrid(np.linspace(0.11, 0.19, 9), np.linspace(0.075, 0.235, 9))
    return np.column_stack([np.full(ys.size, 0.285), ys.ravel(), zs.ravel()])


def test_the_planned_path_keeps_the_clearance_by_mujocos_distances(ur5, probe_world):
    robot, _ = ur5
    w, probe, moving = probe_world
    start, goal = np.radians([-45, -20, 40, -110, -90, 0]), np.radians([45, -20, 40, -110, -90, 0])
    points = _wall(robot)
    planner = JointPlanner(robot, LinkHulls(robot), "rrt_connect")
    # the straight line runs through the plate
    straight = [robot.configuration(start + s * (goal - start)) for s in np.linspace(0, 1, 41)]
    assert min(LinkHulls(robot).distance_bound(q, points) for q in straight) < 0.0
    result = planner.plan(start, goal, points, 0.04, 5.0, seed=3)
    assert result.reason == "ok", result
    P = result.path
    assert np.allclose(P[0], start) and np.allclose(P[-1], goal)
    again = planner.plan(start, goal, points, 0.04, 5.0, seed=3)
    assert np.array_equal(again.path, P)                      # seeded: the same path
    worst = math.inf
    for a, b in zip(P[:-1], P[1:]):
        for s in np.linspace(0, 1, max(2, int(np.abs(b - a).max() / 0.02) + 1)):
            w.set_state(robot.configuration(a + s * (b - a)))
            for p in points[::3]:
                worst = min(worst, _true_distance(w, probe, moving, p))
    assert worst >= 0.04 - 1e-6, worst


def test_a_goal_next_to_sensed_points_is_reported_blocked(ur5, probe_world):
    robot, _ = ur5
    w, probe, moving = probe_world
    goal = np.radians([45, -20, 40, -110, -90, 0])
    w.set_state(robot.configuration(goal))
    near = w.data.geom_xpos[moving][2] + np.array([0.0, 0.0, 0.0])      # inside a link at the goal
    result = JointPlanner(robot, LinkHulls(robot)).plan(np.zeros(6), goal, near[None, :], 0.03, 1.0, seed=1)
    assert result.reason == "goal_blocked" and result.path is None


# -- replanning runs ------------------------------------------------------------------------------
_runs = {}


def run(spec: str, scenario: str, disable=()):
    key = (spec, scenario, tuple(disable))
    if key not in _runs:
        _, sc, robot, compiled = prepare(str(SPECS / spec), str(SCEN / scenario), disable)
        _runs[key] = Simulation(compiled, robot, sc, RunOptions()).run().summary
    return _runs[key]


def test_replanning_gets_around_the_post_that_stalls_the_reactive_stack():
    reactive = run("ur5_skin.stack", "ur5-detour.yaml")
    assert reactive["contacts"] == 0 and reactive["final_joint_error_rad"] > 0.5      # stuck in front of it
    blind = run("ur5_skin.stack", "ur5-detour.yaml", ("velocity_damper",))
    assert blind["contacts"] > 0                                                       # the straight path hits it
    s = run("ur5_skin_replan.stack", "ur5-detour.yaml")
    assert s["final_joint_error_rad"] < 0.01
    assert s["contacts"] == 0 and s["min_clearance_m"] >= 0.01
    assert s["replans"] >= 1 and s["sensed_points"] > 0
    assert s["solver_failures"] == 0 and s["fallback_ticks"] == 0
    assert all(e["result"] in ("ok", "no_path", "path_invalid", "goal_blocked", "start_blocked")
               for e in s["plan_events"])


def test_replanning_in_test1_finds_the_goal_blocked_and_stays_clear():
    # the thesis' pick pose puts the upper arm inside the box: no path can reach it
    s = run("ur5_skin_replan.stack", "ur5-test1.yaml")
    assert s["contacts"] == 0 and s["min_clearance_m"] > 0.0
    assert s["replans"] == 0 and s["plan_failures"] >= 1
    assert {e["result"] for e in s["plan_events"]} == {"goal_blocked"}
    assert s["final_joint_error_rad"] > 0.1


# -- looking ahead --------------------------------------------------------------------------------
def _arc_point(polyline: np.ndarray, s: float) -> np.ndarray:
    """The oracle: the point at path length s (largest joint per segment, summed) along a polyline."""
    for a, b in zip(polyline[:-1], polyline[1:]):
        span = np.abs(b - a).max()
        if s <= span:
            return a + (b - a) * (s / span if span else 0.0)
        s -= span
    return polyline[-1]


@settings(max_examples=60, deadline=None, derandomize=True)
@given(st.lists(st.lists(st.floats(-3, 3), min_size=3, max_size=3), min_size=1, max_size=6),
       st.floats(0.0, 8.0), st.floats(0.01, 0.5))
def test_the_path_ahead_is_sampled_along_the_polyline_up_to_its_length(vertices, length, step):
    P = np.array(vertices)
    total = float(np.abs(np.diff(P, axis=0)).max(axis=1).sum()) if len(P) > 1 else 0.0
    Q = path_ahead(P, length, step)
    assert np.array_equal(Q[0], P[0])
    assert np.all(np.abs(np.diff(Q, axis=0)).max(axis=1) <= step + 1e-9) if len(Q) > 1 else True
    # every sample is on the polyline, in order, and the last is min(length, total) along it
    along = np.concatenate([[0.0], np.cumsum(np.abs(np.diff(Q, axis=0)).max(axis=1))]) if len(Q) > 1 else [0.0]
    for q, s in zip(Q, along):
        assert np.allclose(q, _arc_point(P, s), atol=1e-9)
    assert along[-1] == pytest.approx(min(length, total), abs=1e-9)


START, LEG_END = np.radians([-45, -20, 40, -110, -90, 0]), np.radians([45, -20, 40, -110, -90, 0])


def _looking(robot, compiled, kind: str, ahead: float, points: np.ndarray):
    from lexstack.runtime.planning import CycleReference, PlannedReference, PlanSettings
    from lexstack.runtime.references import JointTrajectorySequencer
    cfg = PlanSettings(clearance=0.04, budget=5.0, seed=3, stall=1.0, ahead=ahead)
    options = PlanningOptions(clock="modelled", worker="thread")
    if kind == "cycle":
        ref = CycleReference("trajectory", np.array([START, LEG_END]), robot, compiled.cells, compiled.dt,
                             speed=0.5, lead=0.05, settings=cfg, options=options)
    else:
        ref = PlannedReference("trajectory", JointTrajectorySequencer(np.array([0.0, 4.0]), np.array([START, LEG_END])),
                               LEG_END, robot, compiled.cells, compiled.dt, settings=cfg, speed=0.5, lead=0.05,
                               options=options)
    ref.replanner.sensed.add(points, 0.0)
    return ref


def _observe(ref, robot, compiled, t: float) -> float:
    """The reference observes a tick at t; a query it starts is answered and taken at the tick its modelled
    latency has passed (the robot still at START). Returns that tick's time (t when no query started)."""
    quiet = {group: np.full(len(cells), np.inf) for group, cells in compiled.cells.items()}
    replanner = ref.replanner
    ref.observe(t, robot.configuration(START), quiet, False)      # no damper row active: never a stall
    while replanner.scanning and not replanner.busy:              # the check of the path ahead goes on
        ref.observe(t, robot.configuration(START), quiet, False)
    if not replanner.busy:
        return t
    answer = replanner.worker.answer(timeout=300)
    done = t + answer.result.states_checked / STATES_PER_SECOND
    ref.observe(done, robot.configuration(START), quiet, False)
    while replanner.busy:                                         # the switch-time check goes on
        ref.observe(done, robot.configuration(START), quiet, False)
    return done


@pytest.mark.parametrize("kind", ["cycle", "planned"])
def test_a_reference_that_looks_ahead_plans_around_what_blocks_the_path_before_it_stalls(ur5, kind):
    robot, compiled = ur5
    wall = _wall(robot)        # blocks the straight leg from about 12 deg past its start (see the hull bound)
    hulls = LinkHulls(robot)
    pan = (LEG_END - START) / np.abs(LEG_END - START).max()     # the leg turns the base only: 1 rad of path each
    blocked_at = next(k for k in range(91)
                      if hulls.distance_bound(robot.configuration(START + math.radians(k) * pan), wall) < 0.04)
    assert 5 < blocked_at < 30
    # no lookahead, the same horizon over a wall far above the path, or a horizon short of the wall: no query
    for ahead, points in ((0.0, wall), (math.radians(30), wall + [0.0, 0.0, 1.0]),
                          (math.radians(blocked_at - 3), wall)):
        ref = _looking(robot, compiled, kind, ahead, points)
        _observe(ref, robot, compiled, 0.0)
        assert ref.replanner.events == [], (ahead, ref.replanner.events)
    # a horizon past it: a query at once, and the path it follows now keeps the clearance
    ref = _looking(robot, compiled, kind, math.radians(blocked_at + 3), wall)
    _observe(ref, robot, compiled, 0.0)
    (event,) = ref.replanner.events
    assert (event.trigger, event.reason) == ("ahead", "ok")
    P = ref.follower.waypoints
    assert len(P) > 2 and np.allclose(P[0], START) and np.allclose(P[-1], LEG_END)
    assert min(hulls.distance_bound(robot.configuration(q), wall) for q in path_ahead(P, 10.0, 0.01)) >= 0.04


def test_a_failed_lookahead_query_holds_the_check_off_for_the_stall_time(ur5, probe_world):
    robot, compiled = ur5
    w, probe, moving = probe_world
    w.set_state(robot.configuration(LEG_END))
    at_goal = w.data.geom_xpos[moving][2]                      # inside a link at the leg's end: no path
    ref = _looking(robot, compiled, "cycle", math.radians(100), np.vstack([_wall(robot), at_goal]))
    answered = _observe(ref, robot, compiled, 0.0)
    assert [(e.trigger, e.reason) for e in ref.replanner.events] == [("ahead", "goal_blocked")]
    for t in np.arange(0.05, 1.0, 0.05):                       # the path is still blocked, but held off
        _observe(ref, robot, compiled, float(t))
    assert len(ref.replanner.events) == 1
    _observe(ref, robot, compiled, answered + 1.0)             # `stall` after the answer
    assert [(e.trigger, e.reason) for e in ref.replanner.events] == [("ahead", "goal_blocked")] * 2
    # and between two checks, LOOKAHEAD_PERIOD apart, nothing is looked at
    ref = _looking(robot, compiled, "cycle", math.radians(100), np.vstack([_wall(robot), at_goal]))
    ref.replanner._look_after = -math.inf
    _observe(ref, robot, compiled, 0.0)
    ref.replanner._look_after = -math.inf                      # lift the hold: only the period remains
    _observe(ref, robot, compiled, 0.5 * LOOKAHEAD_PERIOD)
    assert len(ref.replanner.events) == 1
    _observe(ref, robot, compiled, LOOKAHEAD_PERIOD)
    assert len(ref.replanner.events) == 2


def test_a_query_searches_near_the_straight_way_first_and_the_wide_box_when_that_has_no_path(
        ur5, probe_world, monkeypatch):
    import pinocchio as pin
    from lexstack.runtime import planning
    robot, _ = ur5
    w, probe, moving = probe_world
    lo, hi = np.minimum(START, LEG_END), np.maximum(START, LEG_END)
    data = robot.model.createData()
    pin.framesForwardKinematics(robot.model, data, robot.configuration(0.5 * (START + LEG_END)))
    forearm = data.oMf[robot.model.getFrameId("forearm_link")].translation
    points = forearm + 0.01 * np.array([[0, 0, 0], [1, 0, 0], [0, 1, 0], [0, 0, 1]])   # in the leg's way
    planner = JointPlanner(robot, LinkHulls(robot))
    boxes = planning.SEARCH_MARGINS

    def plan(margins, seed):
        monkeypatch.setattr(planning, "SEARCH_MARGINS", margins)
        result = planner.plan(START, LEG_END, points, 0.04, 1.0, seed=seed)
        assert result.reason == "ok", result
        P = result.path
        return P, float(np.max(np.maximum(lo - P, P - hi))), float(np.abs(np.diff(P, axis=0)).max(axis=1).sum())

    shorter = 0
    for seed in (1, 2, 3):
        near, reach, length = plan(boxes, seed)
        _, _, wide_length = plan((math.pi / 2,), seed)
        assert reach <= 0.5 + 1e-9                         # found in the narrow box
        assert length <= wide_length + 0.01               # never longer (to within 10 mrad)
        shorter += length < wide_length - 0.1
        for a, b in zip(near[:-1], near[1:]):              # and clear by MuJoCo's distances
            for s in np.linspace(0.0, 1.0, 6):
                w.set_state(robot.configuration(a + s * (b - a)))
                assert min(_true_distance(w, probe, moving, p) for p in points) >= 0.04 - 1e-6
    assert shorter >= 1
    # round the plate the arm must go more than 0.5 rad out of its way: the narrow box spends its
    # budget, and the wide one finds the path
    monkeypatch.setattr(planning, "SEARCH_MARGINS", boxes)
    result = planner.plan(START, LEG_END, _wall(robot), 0.04, 1.0, seed=3)
    assert result.reason == "ok" and result.states_checked > planning.STATES_PER_SECOND
    assert np.max(np.maximum(lo - result.path, result.path - hi)) > 0.5


@settings(max_examples=40, deadline=None, derandomize=True)
@given(st.integers(0, 2**31 - 1), st.sampled_from([0.01, 0.04, 0.2, math.inf]))
def test_the_distance_bound_is_the_smallest_facet_distance_of_the_points_near_each_hull(ur5, seed, cutoff):
    """Against a brute force over every point and every facet plane (the box prefilter must not change it)."""
    robot, _ = ur5
    hulls = LinkHulls(robot)
    rng = np.random.default_rng(seed)
    lo, hi = robot.position_limits()
    q = robot.configuration(rng.uniform(np.maximum(lo, -3), np.minimum(hi, 3)))
    points = rng.uniform([-0.9, -0.9, -0.2], [0.9, 0.9, 1.0], size=(int(rng.integers(1, 400)), 3))
    import pinocchio as pin
    data = robot.model.createData()
    pin.forwardKinematics(robot.model, data, q)
    expected = cutoff
    for h in hulls.hulls:
        M = data.oMi[h.joint]
        local = (points - M.translation) @ M.rotation
        near = np.linalg.norm(local - h.centre, axis=1) < h.radius + min(cutoff, 1e3)
        if near.any():
            signed = (local[near] @ h.planes[:, :3].T + h.planes[:, 3]).max(axis=1)
            expected = min(expected, float(signed.min()))
    assert hulls.distance_bound(q, points, cutoff) == pytest.approx(expected, abs=1e-12)


def test_a_query_gets_the_same_answer_whatever_the_worker_answered_before(ur5):
    """OMPL is seeded before each query: what a planner answered before does not change the next answer."""
    robot, _ = ur5
    points = _wall(robot)
    start, goal = np.radians([-45, -20, 40, -110, -90, 0]), np.radians([45, -20, 40, -110, -90, 0])
    used = JointPlanner(robot, LinkHulls(robot))
    used.plan(start, goal, points, 0.04, 1.0, seed=3)
    used.plan(goal, start, points + [0.0, 0.02, 0.0], 0.04, 1.0, seed=8)
    after = used.plan(start, goal, points, 0.04, 1.0, seed=5)
    fresh = JointPlanner(robot, LinkHulls(robot)).plan(start, goal, points, 0.04, 1.0, seed=5)
    assert after.reason == fresh.reason and after.states_checked == fresh.states_checked
    assert (after.path is None and fresh.path is None) or np.array_equal(after.path, fresh.path)
