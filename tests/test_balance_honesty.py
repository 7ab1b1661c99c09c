"""Balance results say what the bounds held, and inputs that make a bound meaningless are refused.

* scenario model errors outside the robust/chance polytopes: an error at the field, in check and
  in load (or, acknowledged with ``outside_polytopes``, a summary that says ``outside_guarantee``);
* sweeps whose errors the polytopes do not cover, or whose polytopes make the capture-point rows
  unsatisfiable at the initial state: refused before any trial runs;
* the run summary counts the ticks whose command relaxed a capture-point row, and sole slips;
* the simulated floor slips at the friction the controller assumes.
"""
from __future__ import annotations

import dataclasses
from pathlib import Path

import numpy as np
import pytest

import lexstack
from lexstack.dsl.errors import SpecError
from lexstack.runtime.cli import main

from conftest import SPECS

ROBUST = str(SPECS / "talos_robust.stack.yaml")
CLASSIC = str(SPECS / "talos_balance.stack.yaml")
ERRORS = SPECS / "scenarios" / "balance-test2-errors.yaml"
TEST2 = str(SPECS / "scenarios" / "balance-test2.yaml")


def scenario_with(tmp_path: Path, model_errors: str) -> Path:
    text = ERRORS.read_text().replace("model_errors: {mass: 9 %, com: 10 mm, seed: 3}", f"model_errors: {model_errors}")
    assert f"model_errors: {model_errors}" in text
    path = tmp_path / "errors.yaml"
    path.write_text(text)
    return path


@pytest.mark.parametrize("errors, column, phrase", [
    ("{mass: 45 %, com: 10 mm, seed: 3}", 22, "puts the truth up to 81.82% from the controller's estimate, "
                                              "outside polytope 'links' (±10.00%)"),
    ("{mass: 9.5 %, com: 10 mm, seed: 3}", 22, "outside polytope 'links' (±10.00%)"),
    ("{mass: 5 %, com: 11 mm, seed: 3}", 32, "CoM error of 11 mm per axis is outside polytope 'links' (±10 mm)"),
])
def test_scenario_errors_outside_the_polytope_are_refused_at_their_field(tmp_path, capsys, errors, column, phrase):
    path = scenario_with(tmp_path, errors)
    assert main(["check", ROBUST, str(path)]) == 1
    err = capsys.readouterr().err
    assert f"errors.yaml:12:{column}: error:" in err and phrase in err and "^" in err
    assert "Traceback" not in err
    with pytest.raises(SpecError) as exc:
        lexstack.load(ROBUST, scenario=str(path))
    assert phrase in str(exc.value)


def test_errors_inside_the_polytope_and_a_classic_spec_are_accepted(tmp_path, capsys):
    assert main(["check", ROBUST, str(ERRORS)]) == 0                            # 9 % fits ±10 %: 9.09 %
    assert main(["check", CLASSIC, str(scenario_with(tmp_path, "{mass: 45 %, com: 100 mm, seed: 3}"))]) == 0


def test_errors_outside_on_purpose_run_and_say_so(tmp_path):
    path = scenario_with(tmp_path, "{mass: 30 %, com: 10 mm, seed: 3, outside_polytopes: true}")
    assert main(["check", ROBUST, str(path)]) == 0
    from lexstack.runtime.loading import prepare, scenario_model_errors
    from lexstack.runtime.loop import RunOptions, Simulation
    spec, scenario, robot, compiled = prepare(ROBUST, str(path))
    me, ce = scenario_model_errors(robot, scenario)
    s = Simulation(compiled, robot, scenario, RunOptions(clearance=False, detailed_log=False, mass_errors=me,
                                                         com_errors=ce)).run(duration=0.1).summary
    assert s["outside_guarantee"] is True


def test_links_in_no_polytope_are_outside_the_guarantee(tmp_path, capsys):
    text = Path(ROBUST).read_text()
    narrow = text.replace('polytope: {links: ["*"]', 'polytope: {links: ["leg_*"]')
    assert narrow != text
    spec = tmp_path / "legs_only.stack.yaml"
    spec.write_text(narrow)
    assert main(["check", str(spec), str(ERRORS)]) == 1
    err = capsys.readouterr().err
    assert "link(s) with mass" in err and "are in none of its polytopes (links)" in err


def test_a_sweep_whose_polytope_leaves_no_room_at_the_start_is_refused(capsys):
    """At 45 % mass error the robust polytope around the estimate is ±82 %: standing still, the
    first tick cannot keep the capture-point rows. The sweep says so before any trial."""
    args = ["sweep", ROBUST, "--scenario", TEST2, "--trials", "1", "--workers", "1", "--no-progress",
            "--controllers", "robust", "--com-error", "10mm"]
    assert main(args + ["--mass-error", "45%"]) == 2
    err = capsys.readouterr().err
    assert "unsatisfiable at the initial state" in err and "±82% mass" in err and "Traceback" not in err


def test_a_sweep_leaving_links_outside_every_polytope_is_refused(tmp_path):
    from lexstack.runtime.sweep import SweepConfig, SweepError, check_sweep
    text = Path(ROBUST).read_text().replace('polytope: {links: ["*"]', 'polytope: {links: ["arm_*"]')
    spec = tmp_path / "arms_only.stack.yaml"
    spec.write_text(text)
    with pytest.raises(SweepError, match="in none of its polytopes"):
        check_sweep(SweepConfig(str(spec), TEST2, 0.1, 0.01, controllers=("robust",)))


def test_the_summary_counts_relaxed_capture_point_rows_and_slips():
    """The classic controller on test 1 (the far reach) with a model 20 %/40 mm off relaxes its
    capture-point rows before it falls: the summary's count equals the ticks on which the command
    broke a row by more than 1 µm, recomputed from the log, and so does the largest violation; its
    soles slide less than the 5 mm that count as a slip."""
    from lexstack.runtime.loading import prepare, sample_model_errors
    from lexstack.runtime.loop import RunOptions, Simulation
    from lexstack.runtime.sweep import trial_seed
    spec, scenario, robot, compiled = prepare(CLASSIC, str(SPECS / "scenarios" / "balance-test1.yaml"))
    me, ce = sample_model_errors(robot, 0.2, 0.04, trial_seed(0, 5))
    res = Simulation(compiled, robot, scenario, RunOptions(clearance=False, mass_errors=me, com_errors=ce)).run()
    s, log = res.summary, res.log
    viol = np.maximum(log["capture_point_rate"] - log["capture_point_bound"], 0).max(axis=1)
    ok = np.isin(log["status"][: len(viol)], (0, 1))          # ticks with a solution (not fallback)
    assert s["capture_point_violated_ticks"] == int((viol[ok] > 1e-6).sum()) > 0
    assert s["capture_point_max_violation_m"] == pytest.approx(float(viol.max()))
    assert s["fell"] and s["sole_slip_mm"] < 5.0 and s["slipped"] is False


def test_the_floor_slips_at_the_friction_the_controller_assumes(tmp_path):
    """The simulated floor's friction is each sole's mu (0.3), unless the scenario sets its own; at a
    third of it the reach makes the soles slide."""
    from lexstack.dsl.scenario import Floor, load_scenario
    from lexstack.runtime.loading import prepare
    from lexstack.runtime.loop import RunOptions, Simulation
    from lexstack.runtime.world import build_world
    spec, scenario, robot, compiled = prepare(ROBUST, TEST2)
    w = build_world(robot, compiled, scenario)
    floor = w.model.geom("floor").friction[0]
    soles = [w.model.geom(int(g)).friction[0] for g in w.sole_geoms]
    assert floor == pytest.approx(0.3) and soles == pytest.approx([0.3, 0.3])
    slippery = dataclasses.replace(load_scenario(TEST2), floor=Floor(friction=0.1))
    path = tmp_path / "slippery.yaml"
    path.write_text(Path(TEST2).read_text() + "floor: {friction: 0.1}\n")
    assert load_scenario(path).floor == Floor(friction=0.1)                # the YAML section is read
    w = build_world(robot, compiled, slippery)
    assert w.model.geom("floor").friction[0] == pytest.approx(0.1)
    s = Simulation(compiled, robot, slippery, RunOptions(clearance=False, detailed_log=False)).run().summary
    assert s["slipped"] is True and s["sole_slip_mm"] > 5.0


def test_a_friction_fit_is_parsed_and_checked(tmp_path, capsys):
    text = Path(ROBUST).read_text()
    bad = text.replace("friction_cone: {contacts: [left_sole, right_sole]}",
                       "friction_cone: {contacts: [left_sole, right_sole], fit: outer}")
    assert bad != text
    path = tmp_path / "fit.stack.yaml"
    path.write_text(bad)
    assert main(["check", str(path)]) == 1
    err = capsys.readouterr().err
    assert "inscribed" in err and "circumscribed" in err
