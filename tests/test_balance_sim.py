"""Chapter 3 in simulation: the robust controller balances and reaches; sweeps pair the controllers."""
from __future__ import annotations

import json
from pathlib import Path

import pytest

from lexstack.runtime.cli import main
from lexstack.runtime.loading import prepare
from lexstack.runtime.loop import RunOptions, Simulation
from lexstack.runtime.sweep import (SweepConfig, controller_specs, finished_rows, inputs_digest, read_csv,
                                    summarize, sweep, write_csv)

from conftest import SPECS

ROBUST = str(SPECS / "talos_robust.stack.yaml")
TEST2 = str(SPECS / "scenarios" / "balance-test2.yaml")
TEST1 = str(SPECS / "scenarios" / "balance-test1.yaml")


def test_nominal_robot_reaches_the_test2_target_with_the_robust_controller():
    _, sc, robot, compiled = prepare(ROBUST, TEST2)
    s = Simulation(compiled, robot, sc, RunOptions(clearance=False)).run().summary
    assert s["fell"] is False
    assert s["task_error_mm"] < 20
    assert s["solver_failures"] == 0 and s["fallback_ticks"] == 0


def test_the_logged_controller_capture_point_is_the_true_one_when_the_model_is_exact():
    """balance-test2 has no model errors: the capture point the log gives for the controller's
    model is the simulator's (CoM and CoM velocity of the same state), tick by tick."""
    import numpy as np
    _, sc, robot, compiled = prepare(ROBUST, TEST2)
    log = Simulation(compiled, robot, sc, RunOptions(clearance=False)).run(0.4).log
    est, true = np.asarray(log["cp_est"])[1:], np.asarray(log["cp_true"])[1:]
    assert np.isfinite(est).all() and np.abs(true - true[0]).max() > 1e-4      # the robot moves
    np.testing.assert_allclose(est, true, atol=1e-9)


def test_run_json_reports_balance_fields(capsys):
    assert main(["run", ROBUST, "--scenario", TEST2, "--json", "--no-progress", "--duration", "0.5"]) == 0
    s = json.loads(capsys.readouterr().out)
    for key in ("fell", "fall_time_s", "task_time_s", "task_error_mm", "solver_failures", "fallback_ticks"):
        assert key in s


def test_classic_and_robust_specs_differ_only_in_the_capture_point_bound():
    from lexstack.dsl import load_spec
    spec = load_spec(ROBUST)
    specs = controller_specs(spec, 0.2, 0.04)
    classic, robust = specs["classic"], specs["robust"]
    cp = [t for _, t in classic.tasks() if t.KIND == "capture_point"]
    assert cp and all(not t.robust for t in cp)
    assert robust.uncertainties[0].mass == pytest.approx(0.2 / 0.8) and robust.uncertainties[0].com == 0.04
    assert [t.label for _, t in classic.tasks()] == [t.label for _, t in robust.tasks()]


def test_short_sweep_pairs_the_controllers_on_the_same_errors(tmp_path):
    cfg = SweepConfig(ROBUST, TEST2, 0.1, 0.01)
    rows = sweep(cfg, trials=2, seed=3, workers=1)
    assert [(r["trial"], r["controller"]) for r in rows] == [(0, "classic"), (0, "robust"), (1, "classic"),
                                                              (1, "robust")]
    assert rows[0]["seed"] == rows[1]["seed"] != rows[2]["seed"]
    s = summarize(rows)
    assert set(s) == {"classic", "robust"} and s["robust"]["trials"] == 2

    # the CSV keeps every field and type, so an interrupted `reproduce --resume` can reuse a finished row
    path = tmp_path / "row.csv"
    write_csv(path, rows)
    assert read_csv(path) == rows
    inputs = inputs_digest(ROBUST, TEST2)
    assert {r["inputs"] for r in rows} == {inputs}
    both = ("classic", "robust")
    assert finished_rows(path, 2, 3, 0.1, 0.01, both, inputs) == {c: [r for r in rows if r["controller"] == c]
                                                                  for c in both}
    assert finished_rows(path, 3, 3, 0.1, 0.01, both, inputs) == {}          # more trials asked than stored
    assert finished_rows(path, 2, 4, 0.1, 0.01, both, inputs) == {}          # other seed
    assert finished_rows(path, 2, 3, 0.2, 0.01, both, inputs) == {}          # other error row
    assert finished_rows(path, 2, 3, 0.1, 0.01, both, inputs_digest(ROBUST, TEST1)) == {}   # other scenario
    # a controller with one trial missing is measured again; the complete one is kept
    write_csv(path, rows[:-1])
    assert set(finished_rows(path, 2, 3, 0.1, 0.01, both, inputs)) == {"classic"}
    assert set(finished_rows(path, 2, 3, 0.1, 0.01, ("classic", "robust", "chance"), inputs)) == {"classic"}
    path.write_text(path.read_text().splitlines()[0] + "\n")
    assert finished_rows(path, 2, 3, 0.1, 0.01, both, inputs) == {}          # header only: an aborted write


def test_reproduce_resume_measures_only_the_missing_controllers(tmp_path, monkeypatch, capsys):
    from lexstack.runtime import sweep as sweep_module
    monkeypatch.setattr(sweep_module, "REPRODUCE_ROWS", ((0.1, 0.01),))
    monkeypatch.setattr(sweep_module, "REPRODUCE_TESTS", (("balance-test2", 2, "3.4"),))
    args = ["reproduce", "balance", "--trials", "1", "--workers", "1", "--output", str(tmp_path),
            "--controllers", "classic,robust", "--no-progress"]
    assert main(args) == 0
    row_csv = tmp_path / "balance-trials" / "balance-test2_m10_c10.csv"
    first = read_csv(row_csv)
    assert [r["controller"] for r in first] == ["classic", "robust"]
    write_csv(row_csv, first[:1])                           # as if cut off before robust was written

    measured = []
    real_sweep = sweep_module.sweep

    def recording_sweep(cfg, *a, **k):
        measured.append(cfg.controllers)
        return real_sweep(cfg, *a, **k)
    monkeypatch.setattr(sweep_module, "sweep", recording_sweep)
    assert main(args + ["--resume"]) == 0
    assert measured == [("robust",)]
    assert "1 of 1 rows measured in part" in (tmp_path / "balance-tables.md").read_text()
    again = read_csv(row_csv)
    assert [r["controller"] for r in again] == ["classic", "robust"] and again[0] == first[0]
    assert {k: v for k, v in again[1].items() if k != "wall_s"} == {k: v for k, v in first[1].items()
                                                                    if k != "wall_s"}
    assert main(args + ["--resume"]) == 0                   # now complete: nothing is measured
    assert measured == [("robust",)]
    assert "1 of 1 rows reused" in (tmp_path / "balance-tables.md").read_text()
    assert main(args) == 0                                  # without --resume every controller runs again
    assert measured == [("robust",), ("classic", "robust")]


def test_inputs_digest_follows_the_file_contents(tmp_path):
    spec = tmp_path / "s.stack.yaml"
    spec.write_text(Path(ROBUST).read_text())
    before = inputs_digest(str(spec), TEST2)
    assert before == inputs_digest(str(spec), TEST2)
    spec.write_text(Path(ROBUST).read_text() + "\n# one more line\n")
    assert inputs_digest(str(spec), TEST2) != before


def test_sweep_cli_csv_and_json(tmp_path, capsys):
    out = tmp_path / "sweep.csv"
    assert main(["sweep", ROBUST, "--scenario", TEST2, "--trials", "1", "--mass-error", "10%", "--com-error",
                 "10mm", "--seed", "1", "--workers", "2", "--csv", str(out), "--json", "--no-progress"]) == 0
    report = json.loads(capsys.readouterr().out)
    for c in ("classic", "robust"):
        assert set(report[c]) >= {"falls_pct", "task_time_s", "task_error_mm", "trials"}
    lines = out.read_text().splitlines()
    assert lines[0].startswith("trial,seed,controller,mass_error,com_error,fell,fall_time_s")
    assert len(lines) == 3


def test_sweep_cli_rejects_a_bad_error_unit(capsys):
    assert main(["sweep", ROBUST, "--scenario", TEST2, "--mass-error", "10 m"]) == 2
    assert "is a length, but this parameter is a fraction" in capsys.readouterr().err


def test_sweep_on_a_local_dask_cluster():
    distributed = pytest.importorskip("distributed")
    cluster = distributed.LocalCluster(n_workers=2, threads_per_worker=1, processes=True, host="127.0.0.1",
                                       dashboard_address=None)
    try:
        rows = sweep(SweepConfig(ROBUST, TEST2, 0.1, 0.01), trials=1, seed=5, scheduler=cluster.scheduler_address)
    finally:
        cluster.close()
    local = sweep(SweepConfig(ROBUST, TEST2, 0.1, 0.01), trials=1, seed=5, workers=1)
    assert [(r["controller"], r["seed"], r["fell"]) for r in rows] == \
        [(r["controller"], r["seed"], r["fell"]) for r in local]


@pytest.mark.parametrize("controller, bundled", [("robust-all", "talos_robust_all.stack.yaml"),
                                                 ("chance", "talos_chance.stack.yaml")])
def test_the_bundled_variants_are_the_sweeps_controllers(controller, bundled):
    """What `run` and `bench` show for the bundled variant is what the sweep runs as that controller."""
    from lexstack.dsl import load_spec
    spec = load_spec(ROBUST)
    swept = controller_specs(spec, 0.1, 0.01, ("robust", controller))
    shipped = load_spec(SPECS / bundled)
    assert [t for _, t in swept[controller].tasks()] == [t for _, t in shipped.tasks()]
    assert [t for _, t in swept[controller].tasks()] != [t for _, t in swept["robust"].tasks()]


def test_sweep_rejects_an_unknown_controller(capsys):
    assert main(["sweep", ROBUST, "--scenario", TEST2, "--controllers", "classic,robust-al"]) == 2
    err = capsys.readouterr().err
    assert "unknown controller 'robust-al'" in err and "robust-all" in err


def test_a_fresh_copy_of_a_used_world_runs_a_trial_as_a_newly_built_one():
    """Sweep workers compile the MuJoCo scene once and give each trial World.fresh(): nothing of an
    earlier trial (state, contacts, pushes) may reach the next one."""
    import numpy as np

    from lexstack.runtime.loading import sample_model_errors
    from lexstack.runtime.world import build_world
    spec, scenario, robot, compiled = prepare(str(SPECS / "talos_robust.stack.yaml"),
                                              str(SPECS / "scenarios" / "balance-test1.yaml"), (), False)
    options = [RunOptions(clearance=False, mass_errors=me, com_errors=ce)
               for me, ce in (sample_model_errors(robot, 0.2, 0.04, seed) for seed in (3, 4))]
    template = build_world(robot, compiled, scenario)
    Simulation(compiled, robot, scenario, options[0], world=template.fresh()).run(1.0)     # an earlier trial
    reused = Simulation(compiled, robot, scenario, options[1], world=template.fresh()).run(1.0)
    built = Simulation(compiled, robot, scenario, options[1]).run(1.0)
    for key in ("q", "cmd"):
        np.testing.assert_array_equal(reused.log[key], built.log[key])
    assert reused.summary["ticks"] == built.summary["ticks"] == 500
