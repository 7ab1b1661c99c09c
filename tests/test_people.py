"""People in the cell: the crossing schedule, the cautious hand, and the rows of the industrial baselines."""
from __future__ import annotations

import dataclasses

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from lexstack.compiler.inputs import TickInputs
from lexstack.compiler.resolve import resolve
from lexstack.compiler.stack import compile_spec
from lexstack.dsl import SpecError, parse_spec
from lexstack.dsl.errors import Reporter, SourceText
from lexstack.dsl.scenario import load_scenario, parse_scenario
from lexstack.runtime.loop import RunOptions, Simulation

from conftest import SPECS

CELL = SPECS / "scenarios" / "ur5-cell-20min.yaml"


# -- the crossing schedule -------------------------------------------------------------------------
def test_crossings_stay_in_their_boxes_at_their_speeds_and_repeat():
    sc = load_scenario(CELL)
    hand = sc.obstacles[0]
    path, count = hand.schedule(sc.duration, sc.seed)
    again, _ = hand.schedule(sc.duration, sc.seed)
    other, _ = hand.schedule(sc.duration, sc.seed + 1)
    assert path == again and path != other                        # seeded
    assert path == hand.path                                      # what the scenario loaded
    t = np.array([p.time for p in path])
    P = np.array([p.position for p in path])
    assert (np.diff(t) > 0).all() and t[0] == 0.0
    lo_e, hi_e = np.array(hand.entry_min), np.array(hand.entry_max)
    lo_r, hi_r = np.array(hand.reach_min), np.array(hand.reach_max)
    in_entry = ((P >= lo_e - 1e-12) & (P <= hi_e + 1e-12)).all(axis=1)
    in_reach = ((P >= lo_r - 1e-12) & (P <= hi_r + 1e-12)).all(axis=1)
    assert (in_entry | in_reach).all()
    # every move into the reach box and back out is at a speed in [speed_min, speed_max]
    speeds = [np.linalg.norm(P[k + 1] - P[k]) / (t[k + 1] - t[k]) for k in range(len(t) - 1)
              if in_entry[k] != in_reach[k] or in_entry[k + 1] != in_reach[k + 1]
              if (in_entry[k] and in_reach[k + 1]) or (in_reach[k] and in_entry[k + 1])]
    assert len(speeds) >= 2 * count - 1
    assert min(speeds) >= hand.speed_min - 1e-9 and max(speeds) <= hand.speed_max + 1e-9
    # about 'every' apart, never two at once: 6 s +- 50 % with 4 s dwells gives 7-8 a minute here
    assert 120 <= count <= 200


@settings(max_examples=25, derandomize=True, deadline=None)
@given(every=st.floats(1.0, 20.0), dwell=st.floats(0.0, 5.0), seed=st.integers(0, 1000))
def test_crossings_never_overlap_and_dwell_where_they_reach(every, dwell, seed):
    hand = dataclasses.replace(load_scenario(CELL).obstacles[0], every=every, dwell=dwell, path=())
    path, count = hand.schedule(120.0, seed)
    t = np.array([p.time for p in path])
    assert (np.diff(t) > 0).all()
    # the crossings start no closer than half of 'every' (or the end of the previous one)
    P = np.array([p.position for p in path])
    in_reach = ((P >= np.array(hand.reach_min) - 1e-12) & (P <= np.array(hand.reach_max) + 1e-12)).all(axis=1)
    arrivals = [k for k in range(1, len(P)) if in_reach[k] and not in_reach[k - 1]]
    assert len(arrivals) == count
    for k in arrivals:                  # it stays put for the dwell
        assert np.allclose(P[k], P[k + 1]) and t[k + 1] - t[k] == pytest.approx(max(dwell, 1e-3))


def test_crossings_boxes_must_be_ordered():
    bad = CELL.read_text().replace('entry_max: "[105, 30, 40] cm"', 'entry_max: "[85, 30, 40] cm"')
    with pytest.raises(SpecError) as info:
        parse_scenario(SourceText("bad.yaml", bad))
    assert "'entry_max' must not be below 'entry_min'" in info.value.render()


# -- the cautious hand -------------------------------------------------------------------------------
HOLD = """\
robot ur5
control velocity, dt 10 ms
level joint_limits(gain 0.2 /s)
level posture(initial, gain 1 /s)
"""


def _hand_through_the_arm(halt: str) -> str:
    return f"""\
scenario: hand
robot: ur5
duration: 2 s
seed: 1
initial: {{q: "[0, -90, 0, -90, 0, 0] deg"}}
obstacles:
  - crossings:
      radius: 4 cm
      length: 10 cm
      every: 10 s
      first: 0.1 s
      speed_min: 0.4 m/s
      speed_max: 0.4 m/s
      entry_min: "[60, 13.6, 28.9] cm"
      entry_max: "[60, 13.6, 28.9] cm"
      reach_min: "[0, 13.6, 28.9] cm"
      reach_max: "[0, 13.6, 28.9] cm"
      dwell: 1 s
      halt: {halt}
"""


def test_a_cautious_hand_waits_short_of_the_robot_and_a_careless_one_does_not():
    src = SourceText("hold.stack", HOLD)
    spec = parse_spec(src, "stack")
    robot = resolve(spec, Reporter(src))
    compiled = compile_spec(spec, robot, rep=Reporter(src))
    out = {}
    for halt in ("2 cm", "0 cm"):
        sc = parse_scenario(SourceText("hand.yaml", _hand_through_the_arm(halt)))
        out[halt] = Simulation(compiled, robot, sc, RunOptions()).run().summary
    # its schedule runs it through the upper arm: careless, it touches; cautious, it stops ~2 cm short
    assert out["0 cm"]["contacts"] > 0
    assert out["2 cm"]["contacts"] == 0
    assert 0.02 - 0.0015 <= out["2 cm"]["min_clearance_m"] <= 0.025


# -- what the baselines' rows mean ----------------------------------------------------------------------
BASE = """\
robot ur5
control velocity, dt 10 ms
sensor skin = proximity_ring(link upper_arm_link, cells 8, radius 6 cm, at 20 cm, range 20 cm)
level joint_limits(gain 0.2 /s)
level {task}
level posture(initial, gain 1 /s)
"""
HOME = np.radians([0, -90, 0, -90, 0, 0])


def _rows(task: str, readings: np.ndarray):
    src = SourceText("base.stack", BASE.format(task=task))
    spec = parse_spec(src, "stack")
    robot = resolve(spec, Reporter(src))
    compiled = compile_spec(spec, robot, rep=Reporter(src))
    inputs = TickInputs(compiled, robot)
    q = robot.configuration(HOME)
    inputs.reset(q)
    p = inputs.pack(q, np.zeros(6), {"skin": readings}, {"initial": (HOME, np.zeros(6))}, {})
    rows = compiled.evaluate_flat(p)[1]
    return rows, robot


@pytest.mark.parametrize("nearest,stopped", [(0.05, True), (0.1499, True), (0.1501, False), (np.inf, False)])
def test_protective_stop_rows(nearest, stopped):
    d = np.full(8, np.inf)
    d[3] = nearest
    rows, robot = _rows("protective_stop(skin, distance 15 cm, joint_speed 0.5 rad/s)", d)
    assert np.allclose(rows.A, np.eye(6))
    expected = 0.0 if stopped else 0.5
    assert np.allclose(rows.ub, expected) and np.allclose(rows.lb, -expected)


@settings(max_examples=40, derandomize=True, deadline=None)
@given(nearest=st.one_of(st.floats(0.0, 0.25), st.just(np.inf)), v_h=st.floats(0.1, 2.0),
       t_r=st.floats(0.0, 0.2), t_s=st.floats(0.01, 0.5), z=st.floats(0.0, 0.05))
def test_speed_separation_rows_follow_iso_ts_15066(nearest, v_h, t_r, t_s, z):
    d = np.full(8, np.inf)
    d[5] = nearest
    task = (f"speed_separation(skin, human_speed {v_h!r} m/s, reaction {t_r!r} s, stopping {t_s!r} s, "
            f"uncertainty {z!r} m, robot_speed 0.35 m/s, joint_speed 0.5 rad/s)")
    rows, _ = _rows(task, d)
    # oracle: the largest v_r with S >= S_p(v_r), S the nearest reading (the range when nothing is seen)
    S = min(nearest, 0.2)
    v_allowed = (S - v_h * (t_r + t_s) - z) / (t_r + t_s / 2)
    scale = min(1.0, max(0.0, v_allowed / 0.35))
    assert np.allclose(rows.ub, 0.5 * scale) and np.allclose(rows.lb, -0.5 * scale)
    # and the protective distance holds at the speed the rows allow
    v_r = 0.35 * scale
    if scale > 0:
        assert S >= v_h * (t_r + t_s) + v_r * t_r + v_r * t_s / 2 + z - 1e-9
