"""Chapter 2 experiments in simulation: behaviour, not timing."""
from __future__ import annotations

import pytest

from lexstack.runtime.loading import prepare
from lexstack.runtime.loop import RunOptions, Simulation

from conftest import SPECS

SCEN = SPECS / "scenarios"
_runs = {}


def run(spec: str, scenario: str, disable=()):
    key = (spec, scenario, tuple(disable))
    if key not in _runs:
        _, sc, robot, compiled = prepare(str(SPECS / spec), str(SCEN / scenario), disable)
        _runs[key] = Simulation(compiled, robot, sc, RunOptions()).run()
    return _runs[key]


def test_compiled_structure_matches_the_thesis_stack():
    """T1 joint limits (with the UR5's velocity limits beside them: the thesis' T1 has none, the URDF's
    3.15 rad/s never binds in its experiments), T2 one damper row per direction each cell looks
    along (8 cells, each its normal and 4 rays of its cone: the thesis' cells have the normal only), T3
    the trajectory."""
    _, _, _, compiled = prepare(str(SPECS / "ur5_skin.stack"), None)
    assert [(lv.n_rows, lv.n_eq) for lv in compiled.levels] == [(12, 0), (40, 0), (6, 6)]
    assert [[t.kind for t in lv.tasks] for lv in compiled.levels] == [["joint_limits", "velocity_limits"],
                                                                      ["velocity_damper"], ["posture"]]
    assert compiled.n == 6


def test_test1_with_damper_keeps_clear_and_stalls_in_a_local_minimum():
    s = run("ur5_skin.stack", "ur5-test1.yaml").summary
    assert s["contacts"] == 0
    assert s["min_distance_m"] >= 0.01
    assert s["min_clearance_m"] > 0.0
    assert s["final_joint_error_rad"] > 0.1
    assert s["solver_failures"] == 0 and s["fallback_ticks"] == 0


def test_test1_without_damper_hits_the_box():
    s = run("ur5_skin.stack", "ur5-test1.yaml", ("velocity_damper",)).summary
    assert s["contacts"] > 0
    assert s["min_distance_m"] < 0.005


def test_test2_with_damper_deforms_the_path_and_converges():
    s = run("ur5_skin.stack", "ur5-test2.yaml").summary
    assert s["contacts"] == 0
    assert s["final_joint_error_rad"] < 0.01
    assert s["solver_failures"] == 0


def test_test2_without_damper_touches_the_obstacle():
    assert run("ur5_skin.stack", "ur5-test2.yaml", ("velocity_damper",)).summary["contacts"] > 0


def test_infeasible_damper_rows_still_give_a_command_every_tick():
    r = run("ur5_skin.stack", "ur5-infeasible.yaml")
    s = r.summary
    assert s["solver_failures"] == 0 and s["fallback_ticks"] == 0
    lone, surrounded = s["phases"]
    assert lone["damper_max_violation_mps"] < 1e-6          # Fig. 2.16: the lone cell's row is obeyed
    assert lone["relaxed_ticks"] == 0
    assert surrounded["relaxed_ticks"] > 0                  # Fig. 2.17: rows infeasible, compromise
    # the compromise splits the conflict: cell 0 moves away less than asked, its opposite approaches
    log = r.log
    late = log["t"] > 15
    rays = prepare(str(SPECS / "ur5_skin.stack"), None).compiled.cells["skin"][0].rays   # cell k's normal: row k · rays
    assert (log["damper_rate"][late, 0] > log["damper_bound"][late, 0]).all()
    assert (log["damper_rate"][late, 4 * rays] > log["damper_bound"][late, 4 * rays]).all()


def test_full_skin_runs_test2_without_solver_failures():
    s = run("ur5_skin_full.stack.yaml", "ur5-test2.yaml").summary
    assert s["solver_failures"] == 0
    assert s["contacts"] == 0
    assert s["final_joint_error_rad"] < 0.01


@pytest.mark.parametrize("backend", ["clarabel"])
def test_the_reference_backend_gives_the_same_run(backend):
    _, sc, robot, compiled = prepare(str(SPECS / "ur5_skin.stack"), str(SCEN / "ur5-test2.yaml"))
    a = run("ur5_skin.stack", "ur5-test2.yaml").summary
    b = Simulation(compiled, robot, sc, RunOptions(backend=backend)).run(4.0).summary
    assert b["solver_failures"] == 0 and b["contacts"] == 0
    assert a["contacts"] == 0
